//! Plan generation (paper Algorithm 2) for many tasks at once.
//!
//! Every plan of every task in a wave runs in its own clone of its task's start state on the
//! server. The plans advance in lockstep: each round encodes the current states of all active
//! plans in one batch, picks one action per plan, and executes them all with one BatchStep
//! (which the server runs in parallel). A plan's choosers:
//! - a candidate set of size i with early stop N*: execute the candidate with the highest APN
//!   score that has not been executed since the set was made; once more than N* selections
//!   were made from it (Algorithm 2's `select_num > N*`), or every candidate has been executed,
//!   make the set again from the current state;
//! - all actions: the APN's own choice, part by part (name, then object 1, object 2, state,
//!   each the most probable among the executable actions that agree with the parts chosen so
//!   far). This is also the BC baseline, run alone.
//!
//! A plan stops at the goal (success), at an action that fails (error) or after `max_steps`
//! (incorrect). A task succeeds if any of its plans reached the goal; otherwise it is an error
//! if any plan's action failed, otherwise incorrect.
//!
//! Beyond the paper, `skip_failed` lets a plan go on after a failed action: a failure leaves the
//! world as it was, so the plan makes its next choice from the same state, never an action that
//! already failed there. Every attempt counts toward `max_steps`, and such a plan ends at the
//! goal, at the step limit, or (error) when every choice left in its state has failed.

use std::collections::HashSet;

use anyhow::Result;
use burn::prelude::*;
use serde::{Deserialize, Serialize};
use tal_proto::v1 as pb;
use tal_server::scene::ActionSpace;

use super::cag::Cag;
use crate::env::Environment;
use crate::learn::afe::Afe;
use crate::learn::apn::Apn;
use crate::learn::featurize::{GraphBatch, NodeStats};
use crate::learn::parts::{PART_OFFSETS, PARTS_LEN, parts, score};

/// How a task or a plan ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// The goal was reached.
    Success,
    /// The step limit was reached first.
    Incorrect,
    /// An action failed.
    Error,
}

/// The task's outcome from its plans' (see the module comment).
pub fn task_outcome(plans: impl IntoIterator<Item = Outcome>) -> Outcome {
    let mut outcome = Outcome::Incorrect;
    for p in plans {
        match p {
            Outcome::Success => return Outcome::Success,
            Outcome::Error => outcome = Outcome::Error,
            Outcome::Incorrect => {}
        }
    }
    outcome
}

/// How one plan chooses its actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Chooser {
    /// A candidate set of `size` actions, made again after more than `early_stop` selections.
    Candidates {
        /// i, the set's size.
        size: usize,
        /// N*: the set is made again once more selections than this were made from it (`usize::MAX`: only when exhausted).
        early_stop: usize,
    },
    /// The APN part by part over every executable action.
    AllActions,
}

impl Chooser {
    /// The candidate set's size (0 for the all-actions plan).
    pub fn size(&self) -> usize {
        match self {
            Chooser::Candidates { size, .. } => *size,
            Chooser::AllActions => 0,
        }
    }

    /// `i/N*` or `all`, as the results name it.
    pub fn label(&self) -> String {
        match self {
            Chooser::Candidates {
                size,
                early_stop: usize::MAX,
            } => format!("{size}/-"),
            Chooser::Candidates { size, early_stop } => format!("{size}/{early_stop}"),
            Chooser::AllActions => "all".to_string(),
        }
    }
}

/// The paper's MCAS: seven (size, early stop) pairs.
pub const PAPER_MCAS: [(usize, usize); 7] = [
    (5, 2),
    (10, 5),
    (15, 5),
    (20, 5),
    (20, 10),
    (30, 5),
    (30, 10),
];

/// How to plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanConfig {
    /// One plan per chooser, side by side.
    pub choosers: Vec<Chooser>,
    /// Order candidates by the APN's score (false: in index order, an ablation).
    pub use_apn: bool,
    /// Steps before a plan is stopped as incorrect (paper: 60).
    pub max_steps: usize,
    /// Go on after a failed action (see the module comment); the paper stops the plan.
    pub skip_failed: bool,
}

impl PlanConfig {
    /// BC: the APN's own choice, part by part, alone.
    pub fn bc() -> PlanConfig {
        PlanConfig {
            choosers: vec![Chooser::AllActions],
            use_apn: true,
            max_steps: 60,
            skip_failed: false,
        }
    }
}

/// The trained networks a planner consults, without autodiff.
pub struct Policy {
    /// The AFE, for task features.
    pub afe: Afe,
    /// The statistics the AFE's inputs are standardised with.
    pub afe_inputs: NodeStats,
    /// The APN, for scores.
    pub apn: Apn,
    /// The statistics the APN's inputs are standardised with.
    pub apn_inputs: NodeStats,
    /// Candidate generation over the AFE's bank (needed by candidate choosers only).
    pub cag: Option<Cag>,
    space: ActionSpace,
    /// Every executable action with its four parts.
    executable: Vec<(u32, [usize; 4])>,
}

impl Policy {
    /// A policy of these networks.
    pub fn new(afe: (Afe, NodeStats), apn: (Apn, NodeStats), cag: Option<Cag>) -> Policy {
        let space = ActionSpace::new();
        let executable = space
            .executable()
            .iter()
            .map(|&a| (a, parts(&space, a)))
            .collect();
        Policy {
            afe: afe.0,
            afe_inputs: afe.1,
            apn: apn.0,
            apn_inputs: apn.1,
            cag,
            space,
            executable,
        }
    }

    /// The action whose parts are, block by block, the most probable among the executable
    /// actions (except `excluded`) that agree with the parts already chosen; `None` when every
    /// action is excluded.
    pub fn part_by_part(&self, row: &[f32], excluded: &HashSet<u32>) -> Option<u32> {
        let offsets = PART_OFFSETS;
        let mut left: Vec<&(u32, [usize; 4])> = self
            .executable
            .iter()
            .filter(|a| !excluded.contains(&a.0))
            .collect();
        for b in 0..4 {
            let best = left.iter().map(|a| a.1[b]).max_by(|&x, &y| {
                row[offsets[b] + x]
                    .total_cmp(&row[offsets[b] + y])
                    .then(y.cmp(&x))
            });
            left.retain(|a| Some(a.1[b]) == best);
        }
        left.first().map(|a| a.0)
    }

    fn parts_of(&self, action: u32) -> [usize; 4] {
        parts(&self.space, action)
    }
}

/// One task to plan: where it starts and what it must reach.
pub struct TaskStart<'a> {
    /// The start state's snapshot.
    pub start: &'a [u8],
    /// The goal state's snapshot.
    pub goal: &'a [u8],
    /// The start state's observation.
    pub start_graph: &'a pb::SceneGraph,
    /// The goal state's observation.
    pub goal_graph: &'a pb::SceneGraph,
}

/// What one plan did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanRecord {
    /// The chooser's label (`5/2`, `all`).
    pub chooser: String,
    /// How it ended.
    pub outcome: Outcome,
    /// The actions that succeeded, in order.
    pub actions: Vec<u32>,
    /// The failed action's reason code, when it ended in error.
    pub failure: Option<String>,
}

/// What one task's plans did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskPlans {
    /// The task's outcome.
    pub outcome: Outcome,
    /// Every plan, in chooser order.
    pub plans: Vec<PlanRecord>,
    /// Actions simulated over all plans (failed ones included).
    pub simulated: usize,
}

struct Plan {
    task: usize,
    chooser: Chooser,
    instance: u64,
    current: pb::SceneGraph,
    candidates: Vec<u32>,
    executed: HashSet<u32>,
    /// Actions that failed in the current state (only with `skip_failed`).
    failed_here: HashSet<u32>,
    since_made: usize,
    actions: Vec<u32>,
    simulated: usize,
    end: Option<(Outcome, Option<String>)>,
}

impl Plan {
    fn new(task: usize, chooser: Chooser, instance: u64, current: pb::SceneGraph) -> Plan {
        Plan {
            task,
            chooser,
            instance,
            current,
            candidates: Vec::new(),
            executed: HashSet::new(),
            failed_here: HashSet::new(),
            since_made: 0,
            actions: Vec::new(),
            simulated: 0,
            end: None,
        }
    }

    fn needs_candidates(&self) -> bool {
        match self.chooser {
            Chooser::AllActions => false,
            Chooser::Candidates { early_stop, .. } => {
                self.candidates.is_empty()
                    || self.since_made > early_stop
                    || self.candidates.iter().all(|a| self.executed.contains(a))
            }
        }
    }
}

fn rows(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32 outputs")
}

/// Plans every task of `tasks` with `config`, all at once (see the module comment). Uses
/// `bases`, one instance per task, and destroys the clones it makes.
pub fn plan_wave(
    env: &mut dyn Environment,
    policy: &Policy,
    bases: &[u64],
    tasks: &[TaskStart],
    config: &PlanConfig,
) -> Result<Vec<TaskPlans>> {
    anyhow::ensure!(
        bases.len() >= tasks.len(),
        "{} base instances for {} tasks",
        bases.len(),
        tasks.len()
    );
    anyhow::ensure!(
        policy.cag.is_some() || config.choosers.iter().all(|c| *c == Chooser::AllActions),
        "candidate sets need an action-feature bank"
    );
    let device = policy.apn.devices()[0].clone();
    let batch = |graphs: Vec<&pb::SceneGraph>, stats: &NodeStats| {
        GraphBatch::new(graphs, stats).to_tensors(&device)
    };
    let goals: Vec<&pb::SceneGraph> = tasks.iter().map(|t| t.goal_graph).collect();
    let apn_goals = policy.apn.encode(&batch(goals.clone(), &policy.apn_inputs));
    let afe_goals = policy.afe.encode(&batch(goals, &policy.afe_inputs));
    let mut plans: Vec<Plan> = Vec::new();
    for (k, task) in tasks.iter().enumerate() {
        env.restore(bases[k], task.start)?;
        env.set_goal(bases[k], task.goal)?;
        for &chooser in &config.choosers {
            plans.push(Plan::new(
                k,
                chooser,
                env.clone_instance(bases[k])?,
                task.start_graph.clone(),
            ));
        }
    }
    loop {
        let active: Vec<usize> = (0..plans.len())
            .filter(|&p| plans[p].end.is_none())
            .collect();
        if active.is_empty() {
            break;
        }
        let index = |ids: &[usize]| {
            Tensor::<1, Int>::from_data(
                TensorData::new(
                    ids.iter()
                        .map(|&p| plans[p].task as i64)
                        .collect::<Vec<_>>(),
                    [ids.len()],
                ),
                &device,
            )
        };
        let current = batch(
            active.iter().map(|&p| &plans[p].current).collect(),
            &policy.apn_inputs,
        );
        let scores = rows(policy.apn.probabilities(
            policy.apn.encode(&current),
            apn_goals.clone().select(0, index(&active)),
        ));
        let renew: Vec<usize> = active
            .iter()
            .copied()
            .filter(|&p| plans[p].needs_candidates())
            .collect();
        if !renew.is_empty() {
            let from = batch(
                renew.iter().map(|&p| &plans[p].current).collect(),
                &policy.afe_inputs,
            );
            let features = policy.afe.features(
                policy.afe.encode(&from),
                afe_goals.clone().select(0, index(&renew)),
            );
            let cag = policy.cag.as_ref().expect("checked above");
            let largest = renew
                .iter()
                .map(|&p| plans[p].chooser.size())
                .max()
                .unwrap_or(0);
            for (ranked, &p) in cag
                .candidates_many(&rows(features), largest)
                .into_iter()
                .zip(&renew)
            {
                let plan = &mut plans[p];
                plan.candidates = ranked.into_iter().take(plan.chooser.size()).collect();
                plan.executed.clear();
                plan.since_made = 0;
            }
        }
        let mut stepping = Vec::with_capacity(active.len());
        let mut steps = Vec::with_capacity(active.len());
        for (k, &p) in active.iter().enumerate() {
            let row = &scores[k * PARTS_LEN..(k + 1) * PARTS_LEN];
            let plan = &mut plans[p];
            let action = match plan.chooser {
                Chooser::AllActions => policy.part_by_part(row, &plan.failed_here),
                Chooser::Candidates { .. } => {
                    let open =
                        plan.candidates.iter().copied().filter(|a| {
                            !plan.executed.contains(a) && !plan.failed_here.contains(a)
                        });
                    if config.use_apn {
                        open.max_by(|&x, &y| {
                            score(row, policy.parts_of(x))
                                .total_cmp(&score(row, policy.parts_of(y)))
                                .then(y.cmp(&x))
                        })
                    } else {
                        open.into_iter().next()
                    }
                }
            };
            match action {
                Some(action) => {
                    stepping.push(p);
                    steps.push((plan.instance, action));
                }
                // Only with skip_failed: every choice left here has failed.
                None => plan.end = Some((Outcome::Error, Some("every_choice_failed".to_string()))),
            }
        }
        for (&p, ((_, action), result)) in stepping
            .iter()
            .zip(steps.iter().zip(env.batch_step(&steps)?))
        {
            let plan = &mut plans[p];
            plan.simulated += 1;
            plan.executed.insert(*action);
            plan.since_made += 1;
            if result.ok {
                plan.actions.push(*action);
                plan.current = result.observation;
                plan.failed_here.clear();
                if result.goal_reached == Some(true) {
                    plan.end = Some((Outcome::Success, None));
                    continue;
                }
            } else if config.skip_failed {
                plan.failed_here.insert(*action);
            } else {
                plan.end = Some((Outcome::Error, Some(result.failure)));
                continue;
            }
            if plan.simulated >= config.max_steps {
                plan.end = Some((Outcome::Incorrect, None));
            }
        }
    }
    let mut out: Vec<TaskPlans> = (0..tasks.len())
        .map(|_| TaskPlans {
            outcome: Outcome::Incorrect,
            plans: Vec::new(),
            simulated: 0,
        })
        .collect();
    for plan in plans {
        env.destroy(plan.instance)?;
        let (outcome, failure) = plan.end.expect("every plan ended");
        let task = &mut out[plan.task];
        task.simulated += plan.simulated;
        task.plans.push(PlanRecord {
            chooser: plan.chooser.label(),
            outcome,
            actions: plan.actions,
            failure,
        });
    }
    for task in &mut out {
        task.outcome = task_outcome(task.plans.iter().map(|p| p.outcome));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_task_succeeds_if_any_plan_does_else_errs_if_any_action_failed() {
        use Outcome::*;
        assert_eq!(task_outcome([Error, Incorrect, Success]), Success);
        assert_eq!(task_outcome([Incorrect, Error, Incorrect]), Error);
        assert_eq!(task_outcome([Incorrect, Incorrect]), Incorrect);
        assert_eq!(task_outcome([]), Incorrect);
    }

    /// Tiny untrained networks and no bank: enough for the all-actions chooser.
    fn untrained_policy() -> Policy {
        use crate::learn::gnn::EncoderConfig;
        use crate::learn::models::ModelConfig;
        let device = Device::flex();
        let config = ModelConfig {
            encoder: EncoderConfig {
                hidden: 8,
                ..EncoderConfig::default()
            },
            node_dim: 2,
            up: vec![8],
            relu_up: false,
            feature: 8,
            down: vec![8],
            proposal: vec![8],
            head_hidden: 8,
        };
        let stats = NodeStats::identity();
        Policy::new(
            (Afe::new(&config, &device), stats.clone()),
            (Apn::new(&config, &device), stats),
            None,
        )
    }

    fn plan(chooser: Chooser) -> Plan {
        Plan::new(0, chooser, 1, pb::SceneGraph::default())
    }

    #[test]
    fn the_all_actions_plan_chooses_part_by_part_among_executable_actions() {
        use tal_server::scene::Action;
        let policy = untrained_policy();
        let space = ActionSpace::new();
        let want = |text: &str| space.id_of(&Action::parse(text).unwrap());
        // The row puts its highest scores on pushTo, then tape, then orange (and on "none" state).
        let target = parts(&space, want("pushTo(tape, orange)"));
        let mut row = vec![0.01f32; PARTS_LEN];
        let mut offset = 0;
        for (b, &class) in target.iter().enumerate() {
            row[offset + class] = 0.9;
            offset += crate::learn::parts::PART_SIZES[b];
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

    fn catalog_index(name: &str) -> usize {
        tal_server::scene::ObjectId::from_name(name)
            .expect("a catalog name")
            .index()
    }

    #[test]
    fn a_set_is_made_again_after_early_stop_selections_or_when_exhausted() {
        let mut p = plan(Chooser::Candidates {
            size: 3,
            early_stop: 2,
        });
        assert!(p.needs_candidates(), "no set yet");
        p.candidates = vec![4, 5, 6];
        assert!(!p.needs_candidates());
        p.executed.insert(4);
        p.since_made = 1;
        assert!(!p.needs_candidates());
        p.since_made = 2;
        assert!(
            !p.needs_candidates(),
            "N* selections made: Algorithm 2 makes one more"
        );
        p.since_made = 3;
        assert!(p.needs_candidates(), "more than N* selections made");
        let mut q = plan(Chooser::Candidates {
            size: 2,
            early_stop: usize::MAX,
        });
        q.candidates = vec![1, 2];
        q.executed.extend([1]);
        q.since_made = 50;
        assert!(
            !q.needs_candidates(),
            "without early stop only an exhausted set is made again"
        );
        q.executed.insert(2);
        assert!(q.needs_candidates());
        assert!(!plan(Chooser::AllActions).needs_candidates());
        assert_eq!(
            Chooser::Candidates {
                size: 20,
                early_stop: 10
            }
            .label(),
            "20/10"
        );
    }

    /// An environment in which every action fails: enough to watch what a plan does after a
    /// failure. It records the actions it was asked to execute.
    struct FailingEnv {
        graph: pb::SceneGraph,
        next: u64,
        asked: Vec<(u64, u32)>,
    }

    impl Environment for FailingEnv {
        fn actions(&self) -> &[crate::env::ActionEntry] {
            &[]
        }
        fn create(&mut self, _seed: u64) -> Result<(u64, pb::SceneGraph)> {
            self.next += 1;
            Ok((self.next, self.graph.clone()))
        }
        fn step(&mut self, instance: u64, action_id: u32) -> Result<crate::env::StepResult> {
            Ok(self.batch_step(&[(instance, action_id)])?.remove(0))
        }
        fn batch_step(&mut self, steps: &[(u64, u32)]) -> Result<Vec<crate::env::StepResult>> {
            self.asked.extend_from_slice(steps);
            let failed = crate::env::StepResult {
                ok: false,
                failure: "blocked".into(),
                observation: self.graph.clone(),
                goal_reached: Some(false),
            };
            Ok(steps.iter().map(|_| failed.clone()).collect())
        }
        fn clone_instance(&mut self, _instance: u64) -> Result<u64> {
            Ok(self.create(0)?.0)
        }
        fn snapshot(&mut self, _instance: u64) -> Result<Vec<u8>> {
            Ok(Vec::new())
        }
        fn restore(&mut self, _instance: u64, _bytes: &[u8]) -> Result<()> {
            Ok(())
        }
        fn set_goal(&mut self, _instance: u64, _goal: &[u8]) -> Result<()> {
            Ok(())
        }
        fn destroy(&mut self, _instance: u64) -> Result<()> {
            Ok(())
        }
        fn describe(&self) -> String {
            "an environment where every action fails".into()
        }
        fn connect_another(&self) -> Result<Box<dyn Environment + Send>> {
            anyhow::bail!("one connection only")
        }
    }

    #[test]
    fn a_failed_action_ends_the_plan_unless_skip_failed_which_never_retries_it_in_that_state() {
        let policy = untrained_policy();
        let graph = tal_server::service::convert::graph_to_proto(
            &tal_server::scene::Scene::new(0).observe(),
        );
        let task = TaskStart {
            start: &[],
            goal: &[],
            start_graph: &graph,
            goal_graph: &graph,
        };
        let plan = |skip_failed: bool| {
            let mut env = FailingEnv {
                graph: graph.clone(),
                next: 0,
                asked: Vec::new(),
            };
            let config = PlanConfig {
                max_steps: 5,
                skip_failed,
                ..PlanConfig::bc()
            };
            let mut out = plan_wave(
                &mut env,
                &policy,
                &[0],
                std::slice::from_ref(&task),
                &config,
            )
            .unwrap();
            (out.remove(0), env.asked)
        };
        let (paper, paper_asked) = plan(false);
        assert_eq!(
            (paper.outcome, paper.simulated, paper_asked.len()),
            (Outcome::Error, 1, 1),
            "the paper's rule: the first failure ends it"
        );
        assert_eq!(paper.plans[0].failure.as_deref(), Some("blocked"));
        let (skipping, asked) = plan(true);
        assert_eq!(
            (skipping.outcome, skipping.simulated),
            (Outcome::Incorrect, 5),
            "failed attempts count toward the step limit"
        );
        assert!(skipping.plans[0].actions.is_empty());
        let tried: HashSet<u32> = asked.iter().map(|a| a.1).collect();
        assert_eq!(
            tried.len(),
            5,
            "never the same failed action twice in one state: {asked:?}"
        );
        assert_eq!(asked[0], paper_asked[0], "the first choice is the paper's");
    }
}
