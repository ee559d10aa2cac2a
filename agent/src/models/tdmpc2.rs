//! TD-MPC2 (Hansen et al. 2024; paper §IV-B-2), the model-based baseline: a latent world model
//! learned from the training split's rewarded transitions, planned in with MPPI
//! (`methods/tdmpc2.rs`). This file holds the networks and their losses; `train.rs` feeds them.
//!
//! The parts, as the official implementation's (LayerNorm + Mish after every hidden layer):
//! - encoder z = SimNorm(MLP(E(s))), with E the APN's [`StateEncoder`] (the same GNN as the other
//!   baselines) and SimNorm a softmax over groups of 8 numbers;
//! - latent dynamics z' = SimNorm(MLP(z ‖ a)), with a the action's four one-hot parts;
//! - reward R(z, g, a) and an ensemble of Q-functions Q_i(z, g, a), each a distribution over
//!   101 bins in symlog space on [−10, 10] (discrete regression with two-hot targets);
//! - the policy prior π(z, g): four blocks of logits, the action's four parts as CQL's (the
//!   TAL paper's first adaptation); its "mean" is the four blocks' probabilities.
//!
//! The goal: the TAL paper's tasks are goal-conditioned, so the goal state's latent g (the same
//! encoder) is an input of the reward, the values and the policy; the dynamics do not need it.
//!
//! One loss over a segment of up to [`HORIZON`] consecutive transitions of one episode (the
//! official defaults): 20 · consistency + 0.1 · reward + 0.1 · value, each step weighted by
//! ρ^t (ρ = 0.5) and divided by the horizon, **plus** the policy prior's loss in the same
//! backward pass (the TAL paper's third adaptation; the official implementation updates the
//! policy apart). The policy's loss is −Q(z, g, π)/S − 10⁻⁴ · entropy on the rolled-out
//! latents (detached) with the Q-functions' weights held fixed, plus the cross-entropy of its
//! four blocks against the data's action: the paper's second adaptation, the prior's mean
//! constrained towards the data action. That cross-entropy is taken on the latents themselves,
//! not detached, so it trains the encoder too: with the prior on detached latents only, one
//! epoch on Dataset-I left the prior's top-1 at 0.15 % and the consistency loss at 3·10⁻⁵ (the
//! latent had collapsed: the rewards, mostly 0, are all the encoder learned from). Departures, said where they are made: the target
//! network is a copy every `target_update` steps instead of a Polyak average with τ = 0.01
//! (both take about a hundred steps to follow), the value scale S is the batch's 5–95 %
//! percentile range instead of a running one, and the policy maximises the value in symlog
//! space (monotone in the value itself).

use burn::nn::{Initializer, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{mish, softmax};

use super::encoder::{ModelConfig, StateEncoder};
use super::featurize::GraphTensors;
use super::parts::{PARTS_LEN, block_log_softmax, block_softmax};

/// Transitions a training segment spans (the official horizon).
pub const HORIZON: usize = 3;
/// ρ, the weight of each further step of a segment.
pub const RHO: f32 = 0.5;
/// The range of the bins, in symlog space.
pub const SYMLOG_RANGE: (f32, f32) = (-10.0, 10.0);
/// Coefficients of the consistency, reward and value losses (official defaults).
pub const COEFFICIENTS: (f32, f32, f32) = (20.0, 0.1, 0.1);
/// The policy's entropy bonus (official default).
pub const ENTROPY_COEFFICIENT: f32 = 1e-4;

/// TD-MPC2's shape.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TdMpcShape {
    /// Size of the latent state (official: 512; 128 here, see [`TdMpcShape::default`]).
    pub latent: usize,
    /// Width of every hidden layer (official: 512).
    pub hidden: usize,
    /// Q-functions in the ensemble (official: 5).
    pub q_functions: usize,
    /// Bins of the reward's and the values' distributions (official: 101).
    pub bins: usize,
    /// SimNorm's group size (official: 8).
    pub simnorm_group: usize,
}

impl Default for TdMpcShape {
    /// The official structure at a quarter of its latent and half its width: planning runs
    /// 6 × 512 × 3 latent steps for every action, and at the official sizes that is about 0.6 s
    /// of these two cores per action, an hour for Dataset-I's test split; at these it is
    /// a sixth of that.
    fn default() -> Self {
        TdMpcShape {
            latent: 128,
            hidden: 256,
            q_functions: 5,
            bins: 101,
            simnorm_group: 8,
        }
    }
}

/// Linear layers with LayerNorm and Mish after each but the last (the official `mlp`); the
/// last layer starts at zero when asked (the official reward and Q heads do).
#[derive(Module, Debug)]
pub struct NormedMlp {
    layers: Vec<Linear>,
    norms: Vec<LayerNorm>,
}

impl NormedMlp {
    /// Layers of the given sizes.
    pub fn new(sizes: &[usize], zero_last: bool, device: &Device) -> NormedMlp {
        let last = sizes.len() - 2;
        let layers = sizes
            .windows(2)
            .enumerate()
            .map(|(i, w)| {
                let config = LinearConfig::new(w[0], w[1]);
                if i == last && zero_last {
                    config.with_initializer(Initializer::Zeros).init(device)
                } else {
                    config.init(device)
                }
            })
            .collect();
        let norms = sizes[1..sizes.len() - 1]
            .iter()
            .map(|&n| LayerNormConfig::new(n).init(device))
            .collect();
        NormedMlp { layers, norms }
    }

    /// The MLP's output.
    pub fn forward(&self, mut x: Tensor<2>) -> Tensor<2> {
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if let Some(norm) = self.norms.get(i) {
                x = mish(norm.forward(x));
            }
        }
        x
    }
}

/// TD-MPC2's networks.
#[derive(Module, Debug)]
pub struct TdMpc2 {
    encoder: StateEncoder,
    to_latent: NormedMlp,
    dynamics: NormedMlp,
    reward: NormedMlp,
    policy: NormedMlp,
    qs: Vec<NormedMlp>,
    group: usize,
    bins: usize,
}

impl TdMpc2 {
    /// Freshly initialised networks.
    pub fn new(config: &ModelConfig, device: &Device) -> TdMpc2 {
        let s = &config.tdmpc2;
        let (l, h) = (s.latent, s.hidden);
        assert!(
            l.is_multiple_of(s.simnorm_group),
            "the latent is whole SimNorm groups"
        );
        let head = [2 * l + PARTS_LEN, h, h, s.bins];
        TdMpc2 {
            encoder: StateEncoder::new(config, device),
            to_latent: NormedMlp::new(&[StateEncoder::width(config), h, l], false, device),
            dynamics: NormedMlp::new(&[l + PARTS_LEN, h, h, l], false, device),
            reward: NormedMlp::new(&head, true, device),
            policy: NormedMlp::new(&[2 * l, h, h, PARTS_LEN], false, device),
            qs: (0..s.q_functions)
                .map(|_| NormedMlp::new(&head, true, device))
                .collect(),
            group: s.simnorm_group,
            bins: s.bins,
        }
    }

    /// Latent states of encoded graphs.
    pub fn encode(&self, g: &GraphTensors) -> Tensor<2> {
        self.simnorm(self.to_latent.forward(self.encoder.forward(g)))
    }

    /// The latent state after action `a` (rows of four one-hot parts, or their relaxation).
    pub fn next(&self, z: Tensor<2>, a: Tensor<2>) -> Tensor<2> {
        self.simnorm(self.dynamics.forward(Tensor::cat(vec![z, a], 1)))
    }

    /// The reward's logits over the bins.
    pub fn reward_logits(&self, z: Tensor<2>, g: Tensor<2>, a: Tensor<2>) -> Tensor<2> {
        self.reward.forward(Tensor::cat(vec![z, g, a], 1))
    }

    /// Every Q-function's logits over the bins.
    pub fn q_logits(&self, z: Tensor<2>, g: Tensor<2>, a: Tensor<2>) -> Vec<Tensor<2>> {
        let x = Tensor::cat(vec![z, g, a], 1);
        self.qs.iter().map(|q| q.forward(x.clone())).collect()
    }

    /// The Q-functions with their weights held fixed: gradients reach their inputs only
    /// (what the policy's loss differentiates through).
    pub fn fixed_q_logits(&self, z: Tensor<2>, g: Tensor<2>, a: Tensor<2>) -> Vec<Tensor<2>> {
        let x = Tensor::cat(vec![z, g, a], 1);
        self.qs
            .iter()
            .map(|q| q.clone().no_grad().forward(x.clone()))
            .collect()
    }

    /// The policy prior's four blocks of logits.
    pub fn policy_logits(&self, z: Tensor<2>, g: Tensor<2>) -> Tensor<2> {
        self.policy.forward(Tensor::cat(vec![z, g], 1))
    }

    /// The expected values [n, 1], in symlog space, of distributions over the bins.
    pub fn expected_symlog(&self, logits: Tensor<2>) -> Tensor<2> {
        let device = logits.device();
        let centres = Tensor::<1>::from_data(
            TensorData::new(bin_centres(self.bins), [self.bins]),
            &device,
        )
        .unsqueeze_dim::<2>(0);
        (softmax(logits, 1) * centres).sum_dim(1)
    }

    /// Each row's expected value (real, not symlog), as numbers.
    pub fn expected_values(&self, logits: Tensor<2>) -> Vec<f32> {
        self.expected_symlog(logits)
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32 values")
            .into_iter()
            .map(symexp)
            .collect()
    }

    fn simnorm(&self, x: Tensor<2>) -> Tensor<2> {
        let [n, l] = x.dims();
        softmax(x.reshape([n, l / self.group, self.group]), 2).reshape([n, l])
    }
}

/// sign(x) · ln(1 + |x|).
pub fn symlog(x: f32) -> f32 {
    x.signum() * x.abs().ln_1p()
}

/// The inverse of [`symlog`].
pub fn symexp(x: f32) -> f32 {
    x.signum() * x.abs().exp_m1()
}

/// The bins' centres in symlog space, evenly spread over [`SYMLOG_RANGE`].
pub fn bin_centres(bins: usize) -> Vec<f32> {
    let (lo, hi) = SYMLOG_RANGE;
    let step = (hi - lo) / (bins - 1) as f32;
    (0..bins).map(|k| lo + k as f32 * step).collect()
}

/// Two-hot targets [values.len() × bins]: symlog(v) clamped to the range, split between its
/// two nearest bins in proportion to closeness (their expectation is symlog(v) exactly).
pub fn two_hot(values: &[f32], bins: usize) -> Vec<f32> {
    let (lo, hi) = SYMLOG_RANGE;
    let step = (hi - lo) / (bins - 1) as f32;
    let mut out = vec![0.0; values.len() * bins];
    for (row, &v) in values.iter().enumerate() {
        let position = (symlog(v).clamp(lo, hi) - lo) / step;
        let below = (position.floor() as usize).min(bins - 1);
        let up = position - below as f32;
        out[row * bins + below] += 1.0 - up;
        if below + 1 < bins {
            out[row * bins + below + 1] += up;
        }
    }
    out
}

/// The mean over rows of −Σ target · log softmax(logits), rows weighted by `mask` [n, 1] (1 for
/// a real step of a segment, 0 for padding).
pub fn soft_cross_entropy(logits: Tensor<2>, targets: Tensor<2>, mask: Tensor<2>) -> Tensor<1> {
    let per_row = (burn::tensor::activation::log_softmax(logits, 1) * targets)
        .sum_dim(1)
        .neg();
    masked_mean(per_row, mask)
}

/// The mean of `per_row` [n, 1] over the rows whose `mask` is 1.
pub fn masked_mean(per_row: Tensor<2>, mask: Tensor<2>) -> Tensor<1> {
    let real = mask.clone().sum().clamp_min(1.0);
    (per_row * mask).sum() / real
}

/// One training segment's inputs, step by step, as tensors (padding repeats a segment's last
/// step and is masked out).
pub struct SegmentInputs {
    /// Latents of the segments' first states [B, L] (with gradients).
    pub first: Tensor<2>,
    /// Per step, the latents of the states reached [B, L] (with gradients; the consistency
    /// target detaches them).
    pub reached: Vec<Tensor<2>>,
    /// The goals' latents [B, L].
    pub goal: Tensor<2>,
    /// Per step, the data's actions as four one-hot parts [B, PARTS_LEN].
    pub actions: Vec<Tensor<2>>,
    /// Per step, the rewards.
    pub rewards: Vec<Vec<f32>>,
    /// Per step, the TD targets' bootstrap values: γ (1 − done) · min of two target Q-functions
    /// at the state reached with the target policy's action (0 after a goal).
    pub bootstrap: Vec<Vec<f32>>,
    /// Per step, 1 for a real step, 0 for padding [B, 1].
    pub mask: Vec<Tensor<2>>,
}

/// The loss terms of one batch of segments.
pub struct SegmentLoss {
    /// What is minimised.
    pub total: Tensor<1>,
    /// ‖d(z_t, a_t) − sg(z_{t+1})‖², ρ-weighted, per horizon step.
    pub consistency: Tensor<1>,
    /// The reward's cross-entropy.
    pub reward: Tensor<1>,
    /// The Q-functions' cross-entropy, mean over the ensemble.
    pub value: Tensor<1>,
    /// The policy's value and entropy term.
    pub policy: Tensor<1>,
    /// The policy's cross-entropy against the data's action.
    pub prior: Tensor<1>,
    /// The policy prior's four blocks' probabilities at each segment's first state [B, PARTS_LEN].
    pub first_probabilities: Tensor<2>,
}

impl TdMpc2 {
    /// The loss of a batch of segments (see the module comment).
    pub fn segment_loss(&self, x: SegmentInputs) -> SegmentLoss {
        let device = x.first.device();
        let horizon = x.actions.len();
        let bins = self.bins;
        let (c_cons, c_rew, c_val) = COEFFICIENTS;
        let zero = || Tensor::<1>::zeros([1], &device);
        let (mut consistency, mut reward, mut value, mut policy, mut prior) =
            (zero(), zero(), zero(), zero(), zero());
        let mut z = x.first;
        let mut first_probabilities = None;
        for t in 0..horizon {
            let weight = RHO.powi(t as i32);
            let (a, mask) = (x.actions[t].clone(), x.mask[t].clone());
            let n = mask.dims()[0];
            let targets = |values: Vec<f32>| {
                Tensor::<2>::from_data(TensorData::new(two_hot(&values, bins), [n, bins]), &device)
            };
            // The policy on this step's latent, detached, with the values' weights fixed.
            let (zd, gd) = (z.clone().detach(), x.goal.clone().detach());
            let logits = self.policy_logits(zd.clone(), gd.clone());
            let probabilities = block_softmax(logits.clone());
            // The pull towards the data's action also trains the encoder (adaptation (c): one
            // backward pass for every loss): the value term alone would leave the latent free
            // to forget what tells actions apart.
            let attached = self.policy_logits(z.clone(), x.goal.clone());
            if t == 0 {
                first_probabilities = Some(block_softmax(attached.clone()));
            }
            let fixed = self.fixed_q_logits(zd, gd, probabilities.clone());
            let q = fixed
                .into_iter()
                .map(|l| self.expected_symlog(l))
                .reduce(|s, v| s + v)
                .expect("at least one Q-function")
                .div_scalar(self.qs.len() as f32);
            let scale = percentile_range(
                &q.clone()
                    .detach()
                    .into_data()
                    .try_to_vec::<f32>()
                    .expect("f32"),
            );
            let log_p = block_log_softmax(logits);
            let entropy = (probabilities * log_p).sum_dim(1).neg();
            let objective = q.div_scalar(scale).neg() - entropy.mul_scalar(ENTROPY_COEFFICIENT);
            policy = policy + masked_mean(objective, mask.clone()).mul_scalar(weight);
            let pulled = (block_log_softmax(attached) * a.clone()).sum_dim(1).neg();
            prior = prior + masked_mean(pulled, mask.clone()).mul_scalar(weight);
            // The model's predictions along the segment.
            reward = reward
                + soft_cross_entropy(
                    self.reward_logits(z.clone(), x.goal.clone(), a.clone()),
                    targets(x.rewards[t].clone()),
                    mask.clone(),
                )
                .mul_scalar(weight);
            let td: Vec<f32> = x.rewards[t]
                .iter()
                .zip(&x.bootstrap[t])
                .map(|(r, b)| r + b)
                .collect();
            let td = targets(td);
            for q in self.q_logits(z.clone(), x.goal.clone(), a.clone()) {
                value = value
                    + soft_cross_entropy(q, td.clone(), mask.clone())
                        .mul_scalar(weight / self.qs.len() as f32);
            }
            z = self.next(z, a);
            let gap = (z.clone() - x.reached[t].clone().detach())
                .powi_scalar(2)
                .mean_dim(1);
            consistency = consistency + masked_mean(gap, mask).mul_scalar(weight);
        }
        let per_step = 1.0 / horizon.max(1) as f32;
        let (consistency, reward, value, policy, prior) = (
            consistency.mul_scalar(per_step),
            reward.mul_scalar(per_step),
            value.mul_scalar(per_step),
            policy.mul_scalar(per_step),
            prior.mul_scalar(per_step),
        );
        let total = consistency.clone().mul_scalar(c_cons)
            + reward.clone().mul_scalar(c_rew)
            + value.clone().mul_scalar(c_val)
            + policy.clone()
            + prior.clone();
        SegmentLoss {
            total,
            consistency,
            reward,
            value,
            policy,
            prior,
            first_probabilities: first_probabilities.expect("a segment has a step"),
        }
    }
}

/// The values' 95th minus 5th percentile, at least 1 (TD-MPC2's scale of the policy's
/// objective, over the batch).
pub fn percentile_range(values: &[f32]) -> f32 {
    if values.is_empty() {
        return 1.0;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f32::total_cmp);
    let at = |q: f32| sorted[((sorted.len() - 1) as f32 * q).round() as usize];
    (at(0.95) - at(0.05)).max(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::encoder::test_support::{one_object_changed, small};
    use crate::models::featurize::GraphBatch;
    use crate::models::parts::{one_hot, parts, right_in_every_block};
    use burn::optim::{AdamConfig, GradientsParams};
    use tal_vocab::ActionSpace;

    #[test]
    fn two_hot_targets_expect_the_symlog_value_and_symexp_inverts_symlog() {
        let bins = 101;
        let centres = bin_centres(bins);
        for v in [0.0f32, 1.0, 100.0, 101.0, -3.5, 0.37] {
            let row = two_hot(&[v], bins);
            assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-6);
            assert!(row.iter().filter(|&&w| w > 0.0).count() <= 2);
            let expected: f32 = row.iter().zip(&centres).map(|(w, c)| w * c).sum();
            assert!((expected - symlog(v)).abs() < 1e-5, "{v}: {expected}");
            assert!((symexp(symlog(v)) - v).abs() < 1e-3 * v.abs().max(1.0));
        }
        // Beyond the range: the last bin.
        let row = two_hot(&[1e9], bins);
        assert_eq!(row[bins - 1], 1.0);
    }

    #[test]
    fn simnorm_makes_each_group_a_distribution() {
        let device = Device::flex();
        let mut config = small();
        config.tdmpc2.latent = 16;
        let model = TdMpc2::new(&config, &device);
        let x = Tensor::<2>::random(
            [3, 16],
            burn::tensor::Distribution::Normal(0.0, 3.0),
            &device,
        );
        let z = model.simnorm(x).into_data().try_to_vec::<f32>().unwrap();
        for group in z.chunks(8) {
            assert!((group.iter().sum::<f32>() - 1.0).abs() < 1e-5);
            assert!(group.iter().all(|&p| p > 0.0));
        }
    }

    #[test]
    fn a_tiny_model_learns_a_two_step_episode_its_rewards_and_its_actions() {
        // base --a--> changed --b--> base again, towards the goal `base`: the first step earns
        // nothing, the second completes the task (Eq. 16's 100).
        let device = Device::flex().autodiff();
        device.seed(21);
        let space = ActionSpace::new();
        let (base, changed) = one_object_changed();
        let stats = crate::models::encoder::test_support::change_stats(&base, &changed);
        let other = &changed[0].1;
        let g = GraphBatch::tensors([&base, other], &stats, &device);
        let (a, b) = (space.executable()[5], space.executable()[300]);
        let one_hot_row = |x: u32| {
            Tensor::<2>::from_data(TensorData::new(one_hot(&space, x), [1, PARTS_LEN]), &device)
        };
        let mut model = TdMpc2::new(&small(), &device);
        let mut optim = AdamConfig::new().init();
        let mask = || Tensor::<2>::ones([1, 1], &device);
        let inputs = |m: &TdMpc2| {
            let z = m.encode(&g);
            let (zb, zo) = (z.clone().narrow(0, 0, 1), z.narrow(0, 1, 1));
            SegmentInputs {
                first: zb.clone(),
                reached: vec![zo, zb.clone()],
                goal: zb,
                actions: vec![one_hot_row(a), one_hot_row(b)],
                rewards: vec![vec![0.0], vec![100.0]],
                bootstrap: vec![vec![0.0], vec![0.0]],
                mask: vec![mask(), mask()],
            }
        };
        let first = model.segment_loss(inputs(&model));
        let start = (
            first.consistency.into_scalar::<f32>(),
            first.prior.into_scalar::<f32>(),
        );
        for _ in 0..200 {
            let loss = model.segment_loss(inputs(&model));
            let grads = GradientsParams::from_grads(loss.total.backward(), &model);
            model = optim.step(3e-3, model, grads);
        }
        let end = model.segment_loss(inputs(&model));
        assert!(end.prior.into_scalar::<f32>() < 0.2 * start.1);
        assert!(end.consistency.into_scalar::<f32>() < start.0);
        let p: Vec<f32> = end.first_probabilities.into_data().try_to_vec().unwrap();
        assert!(
            right_in_every_block(&p, parts(&space, a)),
            "the prior names a"
        );
        // The reward model: nothing for a at base, the completion for b after it.
        let x = inputs(&model);
        let after_a = model.next(x.first.clone(), x.actions[0].clone());
        let rewards = |z: Tensor<2>, act: Tensor<2>| {
            model.expected_values(model.reward_logits(z, x.goal.clone(), act))[0]
        };
        assert!(rewards(x.first.clone(), x.actions[0].clone()) < 10.0);
        assert!(rewards(after_a, x.actions[1].clone()) > 50.0);
    }

    #[test]
    fn the_policy_loss_moves_the_policy_but_never_the_q_functions() {
        let device = Device::flex().autodiff();
        let config = small();
        let model = TdMpc2::new(&config, &device);
        let l = config.tdmpc2.latent;
        let z = Tensor::<2>::random(
            [4, l],
            burn::tensor::Distribution::Uniform(0.0, 1.0),
            &device,
        );
        let p = block_softmax(model.policy_logits(z.clone(), z.clone()));
        let q: Tensor<2> = model.fixed_q_logits(z.clone(), z, p).remove(0);
        let grads = q.sum().backward();
        let first_q = &model.qs[0].layers[0].weight;
        let first_policy = &model.policy.layers[0].weight;
        assert!(
            first_q.val().grad(&grads).is_none(),
            "the values' weights are fixed"
        );
        assert!(
            first_policy.val().grad(&grads).is_some(),
            "the policy learns through them"
        );
    }
}
