//! The methods, one file each, behind the one small trait the harness plans with.
//!
//! The harness (`harness/lockstep.rs`) runs every plan of a wave of tasks in its own clone of
//! its task's start state and advances them all in lockstep: each round it asks the method for
//! the next action of every unfinished plan, executes them all with one BatchStep, and stops a
//! plan at the goal, at a failed action or at the step limit. A method only chooses actions.
//!
//! Adding a method: a file here with a type that implements [`Method`] and a `pub const ENTRY:
//! MethodEntry`, and one line in [`METHODS`]. `tal-agent eval --method NAME` then plans with it,
//! and its results go to `RUN_DIR/eval/DATASET/NAME.jsonl` beside the others.
//!
//! - `bc.rs`: behaviour cloning, the APN's own choice part by part (paper §IV-B-5).
//! - `tal.rs`: TAL (paper §III-C, Algorithm 2): candidate sets from the AFE's features ordered
//!   by the APN, several sets side by side (MCAS), plus BC's all-actions plan.
//! - `tal_plus.rs`: TAL+ (beyond the paper): TAL's networks guiding a beam search in clones
//!   (`harness/search.rs`); such a method answers [`Method::search`] and the harness searches.
//! - `cql.rs`: conservative Q-learning, the offline-RL baseline (paper §IV-B-1): the executable
//!   action with the highest summed value.
//! - `tdmpc2.rs`: TD-MPC2, the model-based baseline (paper §IV-B-2): MPPI over categorical
//!   distributions in its learned latent model, or (`tdmpc2-nompc`) its policy prior alone.
//! - `pt.rs`: the Plan Transformer, the imitation baseline with a memory (paper §IV-B-4): the
//!   goal and the plan's last steps in, BC's part-by-part choice out.
//! - `metadt.rs`: Meta-DT, the offline meta-RL baseline (paper §IV-B-3): PT's inputs with each
//!   step's return to go and the context its world model infers, BC's choice out.

use std::collections::HashSet;

use anyhow::{Context, Result, bail, ensure};
use tal_proto::v1 as pb;

use crate::harness::run_dir::RunDir;
use crate::harness::search::{Guide, SearchBudget};
use crate::models::checkpoint::{self, CheckpointMeta, Checkpointed};

pub mod bc;
pub mod cql;
pub mod metadt;
pub mod pt;
pub mod tal;
pub mod tal_plus;
pub mod tdmpc2;

/// Every method `tal-agent eval --method` knows, by name.
pub const METHODS: &[MethodEntry] = &[
    tal::ENTRY,
    bc::ENTRY,
    tal_plus::ENTRY,
    cql::ENTRY,
    pt::ENTRY,
    tdmpc2::ENTRY,
    tdmpc2::NO_MPC_ENTRY,
    metadt::ENTRY,
];

/// One plan of a wave, as a method sees it when it chooses the plan's next action.
#[derive(Clone, Copy)]
pub struct PlanView<'a> {
    /// The plan's index in the wave: task `plan / plans_per_task`, plan label `plan % plans_per_task`.
    pub plan: usize,
    /// Its task's index in the wave.
    pub task: usize,
    /// The plan's current state.
    pub current: &'a pb::SceneGraph,
    /// Actions that already failed in this state (with `--skip-failed` only): never choose them.
    pub failed_here: &'a HashSet<u32>,
}

/// The distinct (task, current state) pairs of a round's plans. A task's plans start in one
/// state and, choosing the same actions, stay in the same states (clones step bit-identically),
/// so the networks need each pair once: a method computes its rows for [`SharedStates::distinct`]
/// and [`SharedStates::expand`] gives every plan its pair's rows.
pub struct SharedStates<'a> {
    /// The first plan of each pair, in the order the pairs first appear.
    pub distinct: Vec<PlanView<'a>>,
    /// Each plan's pair, an index into `distinct`.
    pair_of: Vec<usize>,
}

impl<'a> SharedStates<'a> {
    /// The pairs of `plans`.
    pub fn of(plans: &[PlanView<'a>]) -> SharedStates<'a> {
        let mut distinct: Vec<PlanView<'a>> = Vec::new();
        let mut by_key: std::collections::HashMap<(usize, u64), Vec<usize>> = Default::default();
        let pair_of = plans
            .iter()
            .map(|p| {
                let same = by_key.entry((p.task, state_key(p.current))).or_default();
                match same.iter().find(|&&d| distinct[d].current == p.current) {
                    Some(&d) => d,
                    None => {
                        distinct.push(*p);
                        same.push(distinct.len() - 1);
                        distinct.len() - 1
                    }
                }
            })
            .collect();
        SharedStates { distinct, pair_of }
    }

    /// `rows` (one row per distinct pair, row after row) as one row per plan, in plan order.
    pub fn expand(&self, rows: &[f32]) -> Vec<f32> {
        let width = rows.len() / self.distinct.len().max(1);
        self.pair_of
            .iter()
            .flat_map(|&d| &rows[d * width..(d + 1) * width])
            .copied()
            .collect()
    }
}

/// A hash of every number of a scene graph (pairs are confirmed by comparing the graphs).
pub(crate) fn state_key(g: &pb::SceneGraph) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    g.state_bits.hash(&mut h);
    for x in g.sizes.iter().chain(&g.positions).chain(&g.orientations) {
        x.to_bits().hash(&mut h);
    }
    g.edge_from.hash(&mut h);
    g.edge_to.hash(&mut h);
    g.edge_relation.hash(&mut h);
    h.finish()
}

/// A planning method: what the harness calls to plan a wave of tasks.
pub trait Method: Send {
    /// The plans each task runs side by side, by label (`5/2`, `all`), in order.
    fn plan_labels(&self) -> Vec<String>;

    /// A new wave of tasks, given their goal states in task order. The wave's plans are numbered
    /// task by task, each task's in [`Method::plan_labels`]'s order.
    fn begin_wave(&mut self, goals: &[&pb::SceneGraph]) -> Result<()>;

    /// The next action of each of `plans` (the wave's unfinished plans), in their order; `None`
    /// for a plan that has no choice left.
    fn next_actions(&mut self, plans: &[PlanView]) -> Result<Vec<Option<u32>>>;

    /// A method that searches in clones instead (TAL+): its guide and budget. The harness then
    /// never calls [`Method::begin_wave`] or [`Method::next_actions`].
    fn search(&mut self) -> Option<(&mut dyn Guide, SearchBudget)> {
        None
    }

    /// The format of the action-feature bank its plans read ([`tal::bank::BANK_VERSION`]),
    /// `None` for a method without one. Each result line records it, so that `eval
    /// --keep-seeds` never mixes plans read off different banks under one variant's name.
    fn bank_version(&self) -> Option<u32> {
        None
    }
}

/// Options of `tal-agent eval` that a method may take; a method refuses those it does not.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct MethodOptions {
    /// TAL's ablations that need no retraining.
    pub ablations: tal::Ablations,
    /// TAL's MCAS as (size, early stop) pairs; `None`: the paper's seven.
    pub mcas: Option<Vec<(usize, usize)>>,
    /// How TAL ranks candidates by the APN's part probabilities.
    pub score: tal::CandidateScore,
    /// How TAL's CAG reads the action-feature bank.
    pub bank: tal::cag::BankReading,
    /// TAL+'s search limits.
    pub search: SearchBudget,
    /// Meta-DT's return to go at a plan's first step, in Eq. 16's rewards (`None`: the
    /// training split's highest).
    pub initial_return: Option<u32>,
}

/// What the results of a method with some options are called, and how they are summarized.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Variant {
    /// The method's name and its options' tags (`tal`, `tal-no-apn`, `bc`).
    pub name: String,
    /// Each plan alone, the best reported (TAL's no-MCAS ablation); otherwise a task succeeds
    /// when any of its plans does.
    pub best_single_plan: bool,
}

/// The variant of a method that takes no options (its name), or an error naming what it refuses.
pub fn takes_no_options(method: &str, options: &MethodOptions) -> Result<Variant> {
    ensure!(
        *options == MethodOptions::default(),
        "--method {method} takes none of TAL's options (--mcas, --score, --bank, --no-apn, --no-mcas, --no-early-stop, --no-pca, --no-all, --cls-only, --mlp), TAL+'s (--beam, --branch, --budget) nor Meta-DT's (--initial-return)"
    );
    Ok(Variant {
        name: method.into(),
        best_single_plan: false,
    })
}

/// A baseline's own network `M` of one seed, with its description, or an error that says how to
/// train it (`tal-agent train --model NAME`).
pub fn load_network<M: Checkpointed>(cx: &LoadContext) -> Result<(M, CheckpointMeta)> {
    let dir = cx.run.require_models(cx.dataset, cx.seed)?;
    ensure!(
        checkpoint::exists::<M>(&dir),
        "{}: no {} network; run `tal-agent train --run {} --dataset {} --seed {} --model {}`",
        dir.display(),
        M::NAME,
        cx.run.root().display(),
        cx.dataset,
        cx.seed,
        M::NAME
    );
    checkpoint::load::<M>(&dir, &burn::prelude::Device::flex())
        .with_context(|| format!("the {} network of seed {}", M::NAME, cx.seed))
}

/// A method's models, from the run folder.
pub struct LoadContext<'a> {
    /// The run folder.
    pub run: &'a RunDir,
    /// The dataset whose models are loaded.
    pub dataset: &'a str,
    /// The models' seed.
    pub seed: u64,
    /// The options, already accepted by [`MethodEntry::variant`].
    pub options: &'a MethodOptions,
}

/// A method as the harness finds it by name.
pub struct MethodEntry {
    /// The name `--method` takes, and the first part of its results' names.
    pub name: &'static str,
    /// One line for `--help`.
    pub about: &'static str,
    /// The variant of these options, or an error naming an option the method does not take.
    pub variant: fn(&MethodOptions) -> Result<Variant>,
    /// The method with one seed's models.
    pub load: fn(&LoadContext) -> Result<Box<dyn Method>>,
}

/// The method called `name`.
pub fn find(name: &str) -> Result<&'static MethodEntry> {
    match METHODS.iter().find(|m| m.name == name) {
        Some(m) => Ok(m),
        None => bail!(
            "--method {name}: no such method; the methods are {}",
            names().join(", ")
        ),
    }
}

/// The methods' names, in [`METHODS`]'s order.
pub fn names() -> Vec<&'static str> {
    METHODS.iter().map(|m| m.name).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_sharing_a_task_and_a_state_are_computed_once_and_each_gets_its_rows() {
        let start = pb::SceneGraph {
            state_bits: vec![1, 2],
            positions: vec![0.5; 6],
            ..Default::default()
        };
        let mut moved = start.clone();
        moved.positions[4] += 1e-6;
        let none = HashSet::new();
        let view = |plan, task, current| PlanView {
            plan,
            task,
            current,
            failed_here: &none,
        };
        // Plans 0, 1 and 3 share task 0's start; plan 2 moved; plan 4 is another task's.
        let plans = [
            view(0, 0, &start),
            view(1, 0, &start),
            view(2, 0, &moved),
            view(3, 0, &start),
            view(4, 1, &start),
        ];
        let shared = SharedStates::of(&plans);
        let firsts: Vec<usize> = shared.distinct.iter().map(|p| p.plan).collect();
        assert_eq!(firsts, [0, 2, 4]);
        // Two numbers per distinct pair come back as two per plan.
        let rows = [10.0, 11.0, 20.0, 21.0, 40.0, 41.0];
        assert_eq!(
            shared.expand(&rows),
            [10.0, 11.0, 10.0, 11.0, 20.0, 21.0, 10.0, 11.0, 40.0, 41.0]
        );
    }

    #[test]
    fn methods_are_found_by_name_and_an_unknown_one_is_refused_with_the_list() {
        assert_eq!(find("bc").unwrap().name, "bc");
        let err = find("dqn").err().unwrap().to_string();
        assert!(
            err.contains("--method dqn") && err.contains("tal, bc, tal-plus, cql, pt"),
            "{err}"
        );
        let mut seen = HashSet::new();
        assert!(
            METHODS.iter().all(|m| seen.insert(m.name)),
            "names are unique"
        );
    }
}
