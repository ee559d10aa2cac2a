//! TD-MPC2 (paper §IV-B-2), the model-based baseline, in two forms:
//! - `tdmpc2`: each action chosen by MPPI in the learned latent model (`models/tdmpc2.rs`);
//! - `tdmpc2-nompc` (the paper's ‡ column): the policy prior alone, the executable action with
//!   the highest sum of its four parts' probabilities (the prior's mean projected to the
//!   nearest executable action: with four one-hot blocks, the nearest is the largest sum).
//!
//! MPPI with discrete actions. The official MPPI moves a Gaussian over continuous actions; ours
//! are one of a few hundred executable actions, so MPPI here keeps, for each of the horizon's
//! steps, a categorical distribution over the executable actions (the cross-entropy method over
//! categoricals). Each iteration samples 512 action sequences (24 of them rolled out with the
//! policy prior, the others from the distributions), rolls each out in the latent model and
//! scores it Σ γ^t R(z_t, g, a_t) + γ^H · mean_i Q_i(z_H, g, π(z_H, g)); the 64 best, weighted
//! by exp(0.5 · (score − best)), give each step's new distribution, mixed 9 : 1 with the old
//! one. After 6 iterations the plan takes the most probable first action (the official
//! evaluation takes the mean's first action; this is its discrete counterpart). The first
//! distributions are the prior's at the current state, half mixed with the uniform one; the
//! official warm start from the previous step's plan is left out, since a lockstep round holds
//! no memory per plan. Sampling is seeded by the current state and the goal, so the same models
//! give the same plans.

use std::collections::HashSet;

use anyhow::Result;
use burn::prelude::*;
use tal_proto::v1 as pb;
use tal_vocab::ActionSpace;
use tal_vocab::rng::SceneRng;

use super::bc::{ALL_ACTIONS, best_executable, highest_sum, rows, task_index};
use super::{
    LoadContext, Method, MethodEntry, PlanView, SharedStates, load_network, state_key,
    takes_no_options,
};
use crate::models::featurize::{GraphBatch, NodeStats};
use crate::models::parts::{PART_OFFSETS, PARTS_LEN, block_softmax, executable_parts};
use crate::models::tdmpc2::TdMpc2;

/// TD-MPC2 with MPPI in the registry.
pub const ENTRY: MethodEntry = MethodEntry {
    name: "tdmpc2",
    about: "TD-MPC2 (model-based RL): MPPI in its learned latent model",
    variant: |options| takes_no_options("tdmpc2", options),
    load: |cx| load(cx, Some(Mppi::default())),
};

/// TD-MPC2's policy prior alone in the registry.
pub const NO_MPC_ENTRY: MethodEntry = MethodEntry {
    name: "tdmpc2-nompc",
    about: "TD-MPC2 without planning: its policy prior's most probable executable action",
    variant: |options| takes_no_options("tdmpc2-nompc", options),
    load: |cx| load(cx, None),
};

fn load(cx: &LoadContext, mppi: Option<Mppi>) -> Result<Box<dyn Method>> {
    let (model, meta) = load_network::<TdMpc2>(cx)?;
    Ok(Box::new(TdMpcPolicy::new(
        model,
        meta.inputs,
        meta.config.gamma,
        mppi,
    )))
}

/// MPPI's settings (the official defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mppi {
    /// Steps of each sequence.
    pub horizon: usize,
    /// Rounds of sampling and refitting.
    pub iterations: usize,
    /// Sequences per iteration, the prior's included.
    pub samples: usize,
    /// Sequences rolled out with the policy prior.
    pub policy_samples: usize,
    /// The best sequences that refit the distributions.
    pub elites: usize,
    /// Sharpness of the elites' weights.
    pub temperature: f32,
    /// The old distribution's share after a refit.
    pub keep: f32,
}

impl Default for Mppi {
    fn default() -> Self {
        Mppi {
            horizon: 3,
            iterations: 6,
            samples: 512,
            policy_samples: 24,
            elites: 64,
            temperature: 0.5,
            keep: 0.1,
        }
    }
}

/// TD-MPC2's networks with the latents of a wave's goals.
pub struct TdMpcPolicy {
    model: TdMpc2,
    inputs: NodeStats,
    gamma: f32,
    mppi: Option<Mppi>,
    device: Device,
    executable: Vec<(u32, [usize; 4])>,
    goals: Option<(Tensor<2>, Vec<u64>)>,
}

impl TdMpcPolicy {
    /// A planner with these networks; MPPI when `mppi` is set, the prior alone otherwise.
    pub fn new(model: TdMpc2, inputs: NodeStats, gamma: f32, mppi: Option<Mppi>) -> TdMpcPolicy {
        TdMpcPolicy {
            device: model.devices()[0].clone(),
            model,
            inputs,
            gamma,
            mppi,
            executable: executable_parts(&ActionSpace::new()),
            goals: None,
        }
    }

    /// Rows of four one-hot parts for `actions` (indices into the executable actions).
    fn one_hots(&self, actions: impl Iterator<Item = usize>) -> Tensor<2> {
        let mut data = Vec::new();
        for a in actions {
            let mut row = [0.0f32; PARTS_LEN];
            for (b, &p) in self.executable[a].1.iter().enumerate() {
                row[PART_OFFSETS[b] + p] = 1.0;
            }
            data.extend_from_slice(&row);
        }
        let n = data.len() / PARTS_LEN;
        Tensor::from_data(TensorData::new(data, [n, PARTS_LEN]), &self.device)
    }

    /// For each row of four blocks' probabilities, the distribution over the executable actions
    /// that the blocks give (an action's probability is the product of its parts').
    fn over_executable(&self, probabilities: &[f32]) -> Vec<Vec<f32>> {
        probabilities
            .chunks(PARTS_LEN)
            .map(|row| {
                let mut p: Vec<f32> = self
                    .executable
                    .iter()
                    .map(|(_, parts)| {
                        (0..4)
                            .map(|b| row[PART_OFFSETS[b] + parts[b]])
                            .product::<f32>()
                    })
                    .collect();
                normalise(&mut p);
                p
            })
            .collect()
    }

    /// The prior's distributions over the executable actions at latents `z` towards `g`.
    fn prior(&self, z: Tensor<2>, g: Tensor<2>) -> Vec<Vec<f32>> {
        self.over_executable(&rows(block_softmax(self.model.policy_logits(z, g))))
    }

    /// MPPI from latents `z` [P, L] towards `g` [P, L]: each pair's final distribution over the
    /// executable actions for the first step. `rngs` holds one generator per pair.
    fn plan(&self, z: Tensor<2>, g: Tensor<2>, rngs: &mut [SceneRng], m: &Mppi) -> Vec<Vec<f32>> {
        let pairs = rngs.len();
        let count = self.executable.len();
        let uniform = 1.0 / count as f32;
        let mut dists: Vec<Vec<Vec<f32>>> = self
            .prior(z.clone(), g.clone())
            .into_iter()
            .map(|p| {
                let first: Vec<f32> = p.iter().map(|x| 0.5 * x + 0.5 * uniform).collect();
                vec![first; m.horizon]
            })
            .collect();
        let n = m.samples;
        let repeat = |t: &Tensor<2>, k: usize| {
            let index: Vec<usize> = (0..pairs).flat_map(|p| std::iter::repeat_n(p, k)).collect();
            t.clone()
                .select(0, task_index(index.into_iter(), &self.device))
        };
        let (z_all, g_all) = (repeat(&z, n), repeat(&g, n));
        let (z_pi, g_pi) = (repeat(&z, m.policy_samples), repeat(&g, m.policy_samples));
        for _ in 0..m.iterations {
            // Sequences step by step (`steps[t][pair * n + k]`), each pair's the prior's
            // rollouts first, then draws from its distributions.
            let mut steps = vec![vec![0usize; pairs * n]; m.horizon];
            let mut zp = z_pi.clone();
            for step in steps.iter_mut() {
                let prior = self.prior(zp.clone(), g_pi.clone());
                let mut chosen = Vec::with_capacity(prior.len());
                for (row, p) in prior.iter().enumerate() {
                    let pair = row / m.policy_samples;
                    let a = draw(p, &mut rngs[pair]);
                    step[pair * n + row % m.policy_samples] = a;
                    chosen.push(a);
                }
                zp = self.model.next(zp, self.one_hots(chosen.into_iter()));
            }
            for (pair, rng) in rngs.iter_mut().enumerate() {
                for k in m.policy_samples..n {
                    for (step, dist) in steps.iter_mut().zip(&dists[pair]) {
                        step[pair * n + k] = draw(dist, rng);
                    }
                }
            }
            let scores = self.returns(z_all.clone(), g_all.clone(), &steps);
            for (pair, dist) in dists.iter_mut().enumerate() {
                let own = &scores[pair * n..(pair + 1) * n];
                let mut order: Vec<usize> = (0..n).collect();
                order.sort_by(|&a, &b| own[b].total_cmp(&own[a]).then(a.cmp(&b)));
                let elites = &order[..m.elites.min(n)];
                let best = own[elites[0]];
                let weights: Vec<f32> = elites
                    .iter()
                    .map(|&e| (m.temperature * (own[e] - best)).exp())
                    .collect();
                let total: f32 = weights.iter().sum();
                for (old_step, step) in dist.iter_mut().zip(&steps) {
                    let mut refit = vec![0.0f32; count];
                    for (&e, w) in elites.iter().zip(&weights) {
                        refit[step[pair * n + e]] += w / total;
                    }
                    for (old, new) in old_step.iter_mut().zip(refit) {
                        *old = m.keep * *old + (1.0 - m.keep) * new;
                    }
                }
            }
        }
        dists.into_iter().map(|mut d| d.swap_remove(0)).collect()
    }

    /// Each sequence's return in the latent model (`steps[t]` holds every sequence's action t):
    /// discounted rewards, then the discounted value of the last latent with the prior's action.
    fn returns(&self, mut z: Tensor<2>, g: Tensor<2>, steps: &[Vec<usize>]) -> Vec<f32> {
        let mut total = vec![0.0f32; steps.first().map_or(0, Vec::len)];
        let mut discount = 1.0;
        for step in steps {
            let a = self.one_hots(step.iter().copied());
            let r = self.model.expected_values(self.model.reward_logits(
                z.clone(),
                g.clone(),
                a.clone(),
            ));
            total
                .iter_mut()
                .zip(r)
                .for_each(|(x, r)| *x += discount * r);
            z = self.model.next(z, a);
            discount *= self.gamma;
        }
        let action = block_softmax(self.model.policy_logits(z.clone(), g.clone()));
        // The mean of the whole ensemble: the official planner averages two members drawn at
        // random per call, the same expectation with noise (and a draw to seed) added.
        let q = self.model.q_logits(z, g, action);
        let members = q.len() as f32;
        for logits in q {
            let v = self.model.expected_values(logits);
            total
                .iter_mut()
                .zip(v)
                .for_each(|(x, v)| *x += discount * v / members);
        }
        total
    }
}

/// Scales `p` to sum to 1 (uniform when it sums to nothing).
fn normalise(p: &mut [f32]) {
    let total: f32 = p.iter().sum();
    if total > 0.0 && total.is_finite() {
        p.iter_mut().for_each(|x| *x /= total);
    } else {
        let u = 1.0 / p.len() as f32;
        p.iter_mut().for_each(|x| *x = u);
    }
}

/// An index drawn from the distribution `p`.
fn draw(p: &[f32], rng: &mut SceneRng) -> usize {
    let mut u = rng.uniform() * p.iter().sum::<f32>();
    for (k, &x) in p.iter().enumerate() {
        if u < x {
            return k;
        }
        u -= x;
    }
    p.len() - 1
}

impl Method for TdMpcPolicy {
    fn plan_labels(&self) -> Vec<String> {
        vec![ALL_ACTIONS.to_string()]
    }

    fn begin_wave(&mut self, goals: &[&pb::SceneGraph]) -> Result<()> {
        let graphs = GraphBatch::tensors(goals.iter().copied(), &self.inputs, &self.device);
        let keys = goals.iter().map(|g| state_key(g)).collect();
        self.goals = Some((self.model.encode(&graphs), keys));
        Ok(())
    }

    fn next_actions(&mut self, plans: &[PlanView]) -> Result<Vec<Option<u32>>> {
        let (goals, keys) = self.goals.clone().expect("begin_wave before next_actions");
        let shared = SharedStates::of(plans);
        let distinct = &shared.distinct;
        let z = self.model.encode(&GraphBatch::tensors(
            distinct.iter().map(|p| p.current),
            &self.inputs,
            &self.device,
        ));
        let g = goals.select(0, task_index(distinct.iter().map(|p| p.task), &self.device));
        let rows_per_pair: Vec<f32> = match &self.mppi {
            // The prior's four blocks: the action with the highest sum is the nearest to its mean.
            None => rows(block_softmax(self.model.policy_logits(z, g))),
            Some(m) => {
                let mut rngs: Vec<SceneRng> = distinct
                    .iter()
                    .map(|p| SceneRng::new(state_key(p.current) ^ keys[p.task].rotate_left(29)))
                    .collect();
                // Each pair's row: the first step's probability of each executable action.
                self.plan(z, g, &mut rngs, m).concat()
            }
        };
        let rows = shared.expand(&rows_per_pair);
        let width = rows.len() / plans.len().max(1);
        Ok(plans
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let row = &rows[k * width..(k + 1) * width];
                match self.mppi {
                    None => highest_sum(&self.executable, row, p.failed_here),
                    Some(_) => most_probable(&self.executable, row, p.failed_here),
                }
            })
            .collect())
    }
}

/// The executable action (except `excluded`) of highest probability in `row`, one number per
/// executable action (ties: the lower id).
fn most_probable(
    executable: &[(u32, [usize; 4])],
    row: &[f32],
    excluded: &HashSet<u32>,
) -> Option<u32> {
    best_executable(executable, excluded, |k| row[k])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::methods::MethodOptions;
    use crate::models::encoder::test_support::small;

    fn policy(mppi: Option<Mppi>) -> TdMpcPolicy {
        let device = Device::flex();
        device.seed(3);
        TdMpcPolicy::new(
            TdMpc2::new(&small(), &device),
            NodeStats::identity(),
            0.99,
            mppi,
        )
    }

    #[test]
    fn mppi_returns_a_distribution_over_executable_actions_and_the_same_for_the_same_seed() {
        let p = policy(None);
        let m = Mppi {
            samples: 32,
            policy_samples: 4,
            elites: 8,
            iterations: 2,
            ..Mppi::default()
        };
        let l = small().tdmpc2.latent;
        let z = Tensor::<2>::random(
            [2, l],
            burn::tensor::Distribution::Uniform(0.0, 1.0),
            &p.device,
        );
        let plan = |seed| {
            let mut rngs = vec![SceneRng::new(seed), SceneRng::new(seed + 1)];
            p.plan(z.clone(), z.clone(), &mut rngs, &m)
        };
        let first = plan(7);
        assert_eq!(first.len(), 2);
        for d in &first {
            assert_eq!(d.len(), p.executable.len());
            assert!((d.iter().sum::<f32>() - 1.0).abs() < 1e-3);
        }
        assert_eq!(first, plan(7), "seeded");
        let chosen = most_probable(&p.executable, &first[0], &HashSet::new()).unwrap();
        assert!(
            ActionSpace::new().executable().contains(&chosen),
            "an executable action"
        );
        let excluded = HashSet::from([chosen]);
        assert_ne!(
            most_probable(&p.executable, &first[0], &excluded),
            Some(chosen)
        );
    }

    #[test]
    fn draws_follow_their_distribution_and_a_distribution_of_nothing_is_uniform() {
        let mut rng = SceneRng::new(1);
        let p = [0.0, 0.75, 0.25];
        let draws: Vec<usize> = (0..400).map(|_| draw(&p, &mut rng)).collect();
        assert!(draws.iter().all(|&d| d != 0));
        let ones = draws.iter().filter(|&&d| d == 1).count();
        assert!((250..350).contains(&ones), "{ones}");
        let mut zero = [0.0f32; 4];
        normalise(&mut zero);
        assert_eq!(zero, [0.25; 4]);
    }

    #[test]
    fn tdmpc2_takes_no_options() {
        assert_eq!(
            (ENTRY.variant)(&MethodOptions::default()).unwrap().name,
            "tdmpc2"
        );
        assert_eq!(
            (NO_MPC_ENTRY.variant)(&MethodOptions::default())
                .unwrap()
                .name,
            "tdmpc2-nompc"
        );
        let mut options = MethodOptions::default();
        options.ablations.no_apn = true;
        assert!((ENTRY.variant)(&options).is_err());
    }
}
