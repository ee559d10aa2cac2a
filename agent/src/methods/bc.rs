//! BC, behaviour cloning (paper §IV-B-5): the APN alone. Each plan takes the APN's own choice
//! for (current state, goal), part by part: the most probable action name, then object 1,
//! object 2 and state, each the most probable among the executable actions that agree with the
//! parts chosen so far.
//!
//! [`ApnPolicy`] is that choice with the APN's inputs, and TAL uses it too: its all-actions plan
//! is BC's plan, and its candidate sets are ordered by the same scores. CQL plans with it as
//! well, its network's outputs read as values ([`Outputs::Values`]).

use std::collections::HashSet;

use anyhow::{Context, Result};
use burn::prelude::*;
use tal_proto::v1 as pb;
use tal_vocab::ActionSpace;

use super::{
    LoadContext, Method, MethodEntry, MethodOptions, PlanView, SharedStates, Variant,
    takes_no_options,
};
use crate::models::apn::Apn;
use crate::models::checkpoint;
use crate::models::featurize::{GraphBatch, NodeStats};
use crate::models::parts::{PART_OFFSETS, PARTS_LEN, executable_parts, parts, score};

/// BC in the registry.
pub const ENTRY: MethodEntry = MethodEntry {
    name: "bc",
    about: "behaviour cloning: the APN's own choice, part by part",
    variant,
    load,
};

fn variant(options: &MethodOptions) -> Result<Variant> {
    takes_no_options("bc", options)
}

fn load(cx: &LoadContext) -> Result<Box<dyn Method>> {
    Ok(Box::new(Bc {
        apn: ApnPolicy::load(cx)?,
    }))
}

/// The BC method: one plan per task, the APN's choice.
pub struct Bc {
    apn: ApnPolicy,
}

impl Method for Bc {
    fn plan_labels(&self) -> Vec<String> {
        vec![ALL_ACTIONS.to_string()]
    }

    fn begin_wave(&mut self, goals: &[&pb::SceneGraph]) -> Result<()> {
        self.apn.begin_wave(goals);
        Ok(())
    }

    fn next_actions(&mut self, plans: &[PlanView]) -> Result<Vec<Option<u32>>> {
        let scores = self.apn.scores(plans);
        Ok(plans
            .iter()
            .enumerate()
            .map(|(k, p)| {
                self.apn
                    .part_by_part(ApnPolicy::row(&scores, k), p.failed_here)
            })
            .collect())
    }
}

/// The label of the plan that chooses among all executable actions.
pub const ALL_ACTIONS: &str = "all";

/// What the network's four blocks of outputs are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outputs {
    /// Logits, each block's softmax a distribution over its part (the APN).
    Probabilities,
    /// Values, as they are (CQL's Q-tables).
    Values,
}

/// The APN of one seed, with the encodings of a wave's goals.
pub struct ApnPolicy {
    apn: Apn,
    outputs: Outputs,
    inputs: NodeStats,
    device: Device,
    space: ActionSpace,
    /// Every executable action with its four parts.
    executable: Vec<(u32, [usize; 4])>,
    /// The APN's encodings of the wave's goals, one row per task.
    goals: Option<Tensor<2>>,
}

impl ApnPolicy {
    /// The APN saved with one seed's models.
    pub fn load(cx: &LoadContext) -> Result<ApnPolicy> {
        ApnPolicy::load_from(&cx.run.require_models(cx.dataset, cx.seed)?, cx.seed)
    }

    /// The APN saved in `dir` (seed `seed`'s models, or a retrained ablation's).
    pub fn load_from(dir: &std::path::Path, seed: u64) -> Result<ApnPolicy> {
        let (apn, meta) = checkpoint::load::<Apn>(dir, &Device::flex())
            .with_context(|| format!("the models of seed {seed}"))?;
        Ok(ApnPolicy::new(apn, meta.inputs))
    }

    /// A policy of this APN, whose inputs are standardised with `inputs`.
    pub fn new(apn: Apn, inputs: NodeStats) -> ApnPolicy {
        ApnPolicy::reading(apn, inputs, Outputs::Probabilities)
    }

    /// A policy of a network of the APN's shape whose outputs are `outputs`.
    pub fn reading(apn: Apn, inputs: NodeStats, outputs: Outputs) -> ApnPolicy {
        let space = ActionSpace::new();
        let executable = executable_parts(&space);
        ApnPolicy {
            device: apn.devices()[0].clone(),
            apn,
            outputs,
            inputs,
            space,
            executable,
            goals: None,
        }
    }

    /// Encodes a wave's goals, once for all its rounds.
    pub fn begin_wave(&mut self, goals: &[&pb::SceneGraph]) {
        self.goals = Some(self.apn.encode(&self.batch(goals.to_vec())));
    }

    /// The APN's probabilities (or the values) for each plan, [`PARTS_LEN`] numbers per plan
    /// in order. Plans that share a task and a state are computed once ([`SharedStates`]).
    pub fn scores(&self, plans: &[PlanView]) -> Vec<f32> {
        let goals = self.goals.clone().expect("begin_wave before next_actions");
        let shared = SharedStates::of(plans);
        let plans = &shared.distinct;
        let current = self
            .apn
            .encode(&self.batch(plans.iter().map(|p| p.current).collect()));
        let goals = goals.select(0, task_index(plans.iter().map(|p| p.task), &self.device));
        shared.expand(&rows(match self.outputs {
            Outputs::Probabilities => self.apn.probabilities(current, goals),
            Outputs::Values => self.apn.logits(current, goals),
        }))
    }

    /// The executable action (except `excluded`) with the highest sum of its four parts' scores
    /// (ties: the lower id); `None` when every action is excluded.
    pub fn highest_sum(&self, row: &[f32], excluded: &HashSet<u32>) -> Option<u32> {
        highest_sum(&self.executable, row, excluded)
    }

    /// Up to `n` executable actions that `wanted` accepts, not in `excluded`, by the sum of
    /// their four parts' scores, highest first (ties: the lower id).
    pub fn best_where(
        &self,
        row: &[f32],
        n: usize,
        excluded: &[u32],
        wanted: impl Fn(&tal_vocab::Action) -> bool,
    ) -> Vec<u32> {
        let mut scored: Vec<(f32, u32)> = self
            .executable
            .iter()
            .filter(|(a, _)| !excluded.contains(a))
            .filter(|(a, _)| self.space.get(*a).is_some_and(|x| wanted(&x)))
            .map(|&(a, parts)| (score(row, parts), a))
            .collect();
        scored.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
        scored.into_iter().take(n).map(|(_, a)| a).collect()
    }

    /// Every executable action that `wanted` accepts, by ascending id.
    pub fn executable_where(
        &self,
        wanted: impl Fn(&tal_vocab::Action) -> bool,
    ) -> Vec<(u32, tal_vocab::Action)> {
        self.executable
            .iter()
            .filter_map(|&(a, _)| self.space.get(a).filter(|x| wanted(x)).map(|x| (a, x)))
            .collect()
    }

    /// Plan `k`'s row of `scores`.
    pub fn row(scores: &[f32], k: usize) -> &[f32] {
        &scores[k * PARTS_LEN..(k + 1) * PARTS_LEN]
    }

    /// The action whose parts are, block by block, the most probable among the executable
    /// actions (except `excluded`) that agree with the parts already chosen; `None` when every
    /// action is excluded.
    pub fn part_by_part(&self, row: &[f32], excluded: &HashSet<u32>) -> Option<u32> {
        part_by_part(&self.executable, row, excluded)
    }

    /// The action an id names in the action space (`None` for an id outside it).
    pub fn action(&self, action: u32) -> Option<tal_vocab::Action> {
        self.space.get(action)
    }

    /// An action's four parts.
    pub fn parts_of(&self, action: u32) -> [usize; 4] {
        parts(&self.space, action)
    }

    fn batch(&self, graphs: Vec<&pb::SceneGraph>) -> crate::models::featurize::GraphTensors {
        GraphBatch::tensors(graphs, &self.inputs, &self.device)
    }
}

#[cfg(test)]
impl ApnPolicy {
    /// A tiny untrained APN: enough for the part-by-part rule.
    pub(crate) fn untrained() -> ApnPolicy {
        let config = crate::models::encoder::test_support::small();
        ApnPolicy::new(Apn::new(&config, &Device::flex()), NodeStats::identity())
    }
}

#[cfg(test)]
impl Bc {
    /// BC with a tiny untrained APN, for tests of the harness.
    pub(crate) fn untrained() -> Bc {
        Bc {
            apn: ApnPolicy::untrained(),
        }
    }
}

/// The action among `executable` (with their parts), except `excluded`, with the highest sum
/// of its four parts' scores in `row` (ties: the lower id); `None` when every action is excluded.
pub fn highest_sum(
    executable: &[(u32, [usize; 4])],
    row: &[f32],
    excluded: &HashSet<u32>,
) -> Option<u32> {
    best_executable(executable, excluded, |k| score(row, executable[k].1))
}

/// The action among `executable`, except `excluded`, whose `value` (of its index in
/// `executable`) is highest (ties: the lower id); `None` when every action is excluded.
pub fn best_executable(
    executable: &[(u32, [usize; 4])],
    excluded: &HashSet<u32>,
    value: impl Fn(usize) -> f32,
) -> Option<u32> {
    executable
        .iter()
        .enumerate()
        .filter(|(_, a)| !excluded.contains(&a.0))
        .map(|(k, a)| (value(k), a.0))
        .max_by(|x, y| x.0.total_cmp(&y.0).then(y.1.cmp(&x.1)))
        .map(|(_, id)| id)
}

/// BC's choice among `executable` actions (with their parts), except `excluded`: block by
/// block, the most probable part among the actions that agree with the parts already chosen
/// (ties: the lower class); `None` when every action is excluded.
pub fn part_by_part(
    executable: &[(u32, [usize; 4])],
    row: &[f32],
    excluded: &HashSet<u32>,
) -> Option<u32> {
    let mut left: Vec<&(u32, [usize; 4])> = executable
        .iter()
        .filter(|a| !excluded.contains(&a.0))
        .collect();
    for b in 0..4 {
        let best = left.iter().map(|a| a.1[b]).max_by(|&x, &y| {
            row[PART_OFFSETS[b] + x]
                .total_cmp(&row[PART_OFFSETS[b] + y])
                .then(y.cmp(&x))
        });
        left.retain(|a| Some(a.1[b]) == best);
    }
    left.first().map(|a| a.0)
}

/// Plans' tasks, as an index into a wave's per-task rows.
pub fn task_index(tasks: impl Iterator<Item = usize>, device: &Device) -> Tensor<1, Int> {
    let tasks: Vec<i64> = tasks.map(|t| t as i64).collect();
    let n = tasks.len();
    Tensor::<1, Int>::from_data(TensorData::new(tasks, [n]), device)
}

/// A network output's numbers, row after row.
pub fn rows(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32 outputs")
}

#[cfg(test)]
mod tests {
    use super::*;
    use tal_vocab::Action;

    fn catalog_index(name: &str) -> usize {
        tal_vocab::ObjectId::from_name(name)
            .expect("a catalog name")
            .index()
    }

    #[test]
    fn the_all_actions_plan_chooses_part_by_part_among_executable_actions() {
        let policy = ApnPolicy::untrained();
        let space = ActionSpace::new();
        let want = |text: &str| space.id_of(&Action::parse(text).unwrap());
        // The row puts its highest scores on pushTo, then tape, then orange (and on "none" state).
        let target = parts(&space, want("pushTo(tape, orange)"));
        let mut row = vec![0.01f32; PARTS_LEN];
        for (b, &class) in target.iter().enumerate() {
            row[PART_OFFSETS[b] + class] = 0.9;
        }
        let none = HashSet::new();
        assert_eq!(
            policy.part_by_part(&row, &none),
            Some(want("pushTo(tape, orange)"))
        );
        // An excluded action (one that failed in this state) is passed over for the next best.
        let failed = HashSet::from([want("pushTo(tape, orange)")]);
        let next = policy.part_by_part(&row, &failed).unwrap();
        assert_ne!(next, want("pushTo(tape, orange)"));
        assert_eq!(
            parts(&space, next)[..2],
            target[..2],
            "still pushTo(tape, ...)"
        );
        // A most probable object that no action of the chosen name takes is passed over: the
        // choice stays among executable actions.
        let mut row = vec![0.0f32; PARTS_LEN];
        let pick = parts(&space, want("pick(milk)"));
        row[pick[0]] = 1.0;
        row[PART_OFFSETS[1] + catalog_index("floor")] = 1.0;
        row[PART_OFFSETS[1] + pick[1]] = 0.5;
        assert_eq!(policy.part_by_part(&row, &none), Some(want("pick(milk)")));
        let everything: HashSet<u32> = space.executable().iter().copied().collect();
        assert_eq!(policy.part_by_part(&row, &everything), None);
    }

    #[test]
    fn bc_takes_none_of_tals_options() {
        assert_eq!(variant(&MethodOptions::default()).unwrap().name, "bc");
        let mut options = MethodOptions::default();
        options.ablations.no_apn = true;
        assert!(
            variant(&options)
                .unwrap_err()
                .to_string()
                .contains("--method bc")
        );
        let options = MethodOptions {
            mcas: Some(vec![(5, 2)]),
            ..MethodOptions::default()
        };
        assert!(variant(&options).is_err());
    }
}
