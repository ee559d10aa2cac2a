//! Plans of many tasks at once, in lockstep clones (the loop every method is evaluated by).
//!
//! Every plan of every task in a wave runs as if in its own clone of its task's start state on
//! the server: plans at one instance that choose one action share the step, and a clone is made
//! when they part (`StepGroup`). Each round asks the method for the next action of every
//! unfinished plan (one call, so a method batches its network passes), and executes them all
//! with one BatchStep (which the server runs in parallel). A method's plans per task are its
//! [`Method::plan_labels`].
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
use serde::{Deserialize, Serialize};
use tal_proto::v1 as pb;

use crate::harness::env::{Environment, GoalSpec};
use crate::methods::{Method, PlanView};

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

/// The harness's rules for every plan, whatever the method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlanRules {
    /// Steps before a plan is stopped as incorrect (paper: 60).
    pub max_steps: usize,
    /// Go on after a failed action (see the module comment); the paper stops the plan.
    pub skip_failed: bool,
}

impl Default for PlanRules {
    fn default() -> Self {
        PlanRules {
            max_steps: 60,
            skip_failed: false,
        }
    }
}

/// One task to plan: where it starts and what it must reach.
pub struct TaskStart<'a> {
    /// The start state's snapshot.
    pub start: &'a [u8],
    /// What the server checks the goal by: the goal state's snapshot, or facts.
    pub goal: GoalSpec<'a>,
    /// The start state's observation.
    pub start_graph: &'a pb::SceneGraph,
    /// The goal state's observation (for a fact goal, a state where the facts hold, which the
    /// method plans towards).
    pub goal_graph: &'a pb::SceneGraph,
}

/// The failure code of a `skip_failed` plan whose every choice in its state has failed: its
/// end, though no one action was refused.
pub const EVERY_CHOICE_FAILED: &str = "every_choice_failed";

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
    /// The action that failed, when it ended in error.
    #[serde(default)]
    pub failed_action: Option<u32>,
}

/// What one task's plans did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskPlans {
    /// The task's outcome.
    pub outcome: Outcome,
    /// Every plan, in chooser order.
    pub plans: Vec<PlanRecord>,
    /// Actions simulated over all plans (failed ones included), each plan's counted.
    pub simulated: usize,
    /// Steps the server ran for them: plans in one state that chose one action shared a step
    /// (`StepGroup`). Not saved with the results.
    #[serde(skip)]
    pub stepped: usize,
}

/// The plans that share an instance (so a state) and chose the same action this round: they
/// share one step. A task's plans start in one clone and often choose alike for a while (on
/// 120 Dataset-I validation tasks, 1.6 plan actions per step); a clone is made only when plans
/// at one instance part ways.
struct StepGroup {
    instance: u64,
    action: u32,
    plans: Vec<usize>,
}

impl StepGroup {
    /// Puts plan `p`, at `instance` and choosing `action`, into its group.
    fn join(groups: &mut Vec<StepGroup>, instance: u64, action: u32, p: usize) {
        match groups
            .iter_mut()
            .find(|g| g.instance == instance && g.action == action)
        {
            Some(g) => g.plans.push(p),
            None => groups.push(StepGroup {
                instance,
                action,
                plans: vec![p],
            }),
        }
    }

    /// Copy on write: the first group at an instance keeps it; every other group at it gets a
    /// clone, all made before anything steps (clones continue bit-identically, so a plan's
    /// outcome is the one it would have had in a clone of its own).
    fn copy_on_write(
        groups: &mut [StepGroup],
        env: &mut dyn Environment,
        instances: &mut Vec<u64>,
    ) -> Result<()> {
        let mut kept = HashSet::new();
        for group in groups {
            if !kept.insert(group.instance) {
                group.instance = env.clone_instance(group.instance)?;
                instances.push(group.instance);
            }
        }
        Ok(())
    }
}

struct Plan {
    task: usize,
    label: String,
    instance: u64,
    current: pb::SceneGraph,
    /// Actions that failed in the current state (only with `skip_failed`).
    failed_here: HashSet<u32>,
    actions: Vec<u32>,
    simulated: usize,
    end: Option<(Outcome, Option<String>)>,
    failed_action: Option<u32>,
}

/// Plans a wave of tasks with `method`: by a search in clones if the method searches (TAL+,
/// `search.rs`, which keeps to `most_live` instances at once, its share of the server's),
/// else in lockstep ([`plan_wave`]).
pub fn plan_tasks(
    env: &mut dyn Environment,
    method: &mut dyn Method,
    bases: &[u64],
    tasks: &[TaskStart],
    rules: &PlanRules,
    most_live: usize,
) -> Result<Vec<TaskPlans>> {
    match method.search() {
        Some((guide, budget)) => super::search::search_wave(
            env,
            guide,
            bases,
            tasks,
            &budget,
            rules.max_steps,
            most_live,
        ),
        None => plan_wave(env, method, bases, tasks, rules),
    }
}

/// Plans every task of `tasks` with `method` under `rules`, all at once (see the module
/// comment). Uses `bases`, one instance per task, and destroys the clones it makes.
pub fn plan_wave(
    env: &mut dyn Environment,
    method: &mut dyn Method,
    bases: &[u64],
    tasks: &[TaskStart],
    rules: &PlanRules,
) -> Result<Vec<TaskPlans>> {
    anyhow::ensure!(
        bases.len() >= tasks.len(),
        "{} base instances for {} tasks",
        bases.len(),
        tasks.len()
    );
    let labels = method.plan_labels();
    anyhow::ensure!(!labels.is_empty(), "the method makes no plans");
    method.begin_wave(&tasks.iter().map(|t| t.goal_graph).collect::<Vec<_>>())?;
    let mut plans: Vec<Plan> = Vec::new();
    let mut task_steps = vec![0; tasks.len()];
    // Every instance the wave makes, destroyed at its end.
    let mut instances: Vec<u64> = Vec::new();
    for (k, task) in tasks.iter().enumerate() {
        env.restore(bases[k], task.start)?;
        env.set_goal(bases[k], task.goal)?;
        // A task's plans start in one clone, and share it until they choose different actions.
        let instance = env.clone_instance(bases[k])?;
        instances.push(instance);
        for label in &labels {
            plans.push(Plan {
                task: k,
                label: label.clone(),
                instance,
                current: task.start_graph.clone(),
                failed_here: HashSet::new(),
                actions: Vec::new(),
                simulated: 0,
                end: None,
                failed_action: None,
            });
        }
    }
    loop {
        let active: Vec<usize> = (0..plans.len())
            .filter(|&p| plans[p].end.is_none())
            .collect();
        if active.is_empty() {
            break;
        }
        let views: Vec<PlanView> = active
            .iter()
            .map(|&p| PlanView {
                plan: p,
                task: plans[p].task,
                current: &plans[p].current,
                failed_here: &plans[p].failed_here,
            })
            .collect();
        let chosen = method.next_actions(&views)?;
        anyhow::ensure!(
            chosen.len() == active.len(),
            "the method chose {} actions for {} plans",
            chosen.len(),
            active.len()
        );
        let mut groups: Vec<StepGroup> = Vec::new();
        for (&p, action) in active.iter().zip(chosen) {
            match action {
                Some(action) => StepGroup::join(&mut groups, plans[p].instance, action, p),
                // Only with skip_failed: every choice left here has failed.
                None => {
                    plans[p].end = Some((Outcome::Error, Some(EVERY_CHOICE_FAILED.to_string())))
                }
            }
        }
        StepGroup::copy_on_write(&mut groups, env, &mut instances)?;
        let steps: Vec<(u64, u32)> = groups.iter().map(|g| (g.instance, g.action)).collect();
        for (group, result) in groups.iter().zip(env.batch_step(&steps)?) {
            task_steps[plans[group.plans[0]].task] += 1;
            for &p in &group.plans {
                let plan = &mut plans[p];
                plan.instance = group.instance;
                plan.simulated += 1;
                if result.ok {
                    plan.actions.push(group.action);
                    plan.current = result.observation.clone();
                    plan.failed_here.clear();
                    if result.reached() {
                        plan.end = Some((Outcome::Success, None));
                        continue;
                    }
                } else if rules.skip_failed {
                    plan.failed_here.insert(group.action);
                } else {
                    plan.end = Some((Outcome::Error, Some(result.failure.clone())));
                    plan.failed_action = Some(group.action);
                    continue;
                }
                if plan.simulated >= rules.max_steps {
                    plan.end = Some((Outcome::Incorrect, None));
                }
            }
        }
    }
    for instance in instances {
        env.destroy(instance)?;
    }
    let mut out: Vec<TaskPlans> = task_steps
        .into_iter()
        .map(|stepped| TaskPlans {
            outcome: Outcome::Incorrect,
            plans: Vec::new(),
            simulated: 0,
            stepped,
        })
        .collect();
    for plan in plans {
        let (outcome, failure) = plan.end.expect("every plan ended");
        let task = &mut out[plan.task];
        task.simulated += plan.simulated;
        task.plans.push(PlanRecord {
            chooser: plan.label,
            outcome,
            actions: plan.actions,
            failure,
            failed_action: plan.failed_action,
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
    use crate::harness::env::{EnvError, GoalCheck, Result as EnvResult};

    #[test]
    fn a_task_succeeds_if_any_plan_does_else_errs_if_any_action_failed() {
        use Outcome::*;
        assert_eq!(task_outcome([Error, Incorrect, Success]), Success);
        assert_eq!(task_outcome([Incorrect, Error, Incorrect]), Error);
        assert_eq!(task_outcome([Incorrect, Incorrect]), Incorrect);
        assert_eq!(task_outcome([]), Incorrect);
    }

    /// An environment whose actions end by a rule (`outcome`: ok, goal reached) and never change
    /// the observation: enough to watch what plans do. It records the steps it was asked for,
    /// the clones it made and the instances destroyed.
    struct ScriptedEnv {
        graph: pb::SceneGraph,
        outcome: fn(u32) -> (bool, bool),
        next: u64,
        asked: Vec<(u64, u32)>,
        clones: usize,
        destroyed: Vec<u64>,
    }

    impl ScriptedEnv {
        fn new(graph: pb::SceneGraph, outcome: fn(u32) -> (bool, bool)) -> ScriptedEnv {
            ScriptedEnv {
                graph,
                outcome,
                next: 0,
                asked: Vec::new(),
                clones: 0,
                destroyed: Vec::new(),
            }
        }
    }

    impl Environment for ScriptedEnv {
        fn actions(&self) -> &[crate::harness::env::ActionEntry] {
            &[]
        }
        fn create(&mut self, _seed: u64) -> EnvResult<(u64, pb::SceneGraph)> {
            self.next += 1;
            Ok((self.next, self.graph.clone()))
        }
        fn step(
            &mut self,
            instance: u64,
            action_id: u32,
        ) -> EnvResult<crate::harness::env::StepResult> {
            Ok(self.batch_step(&[(instance, action_id)])?.remove(0))
        }
        fn batch_step(
            &mut self,
            steps: &[(u64, u32)],
        ) -> EnvResult<Vec<crate::harness::env::StepResult>> {
            self.asked.extend_from_slice(steps);
            Ok(steps
                .iter()
                .map(|&(_, action)| {
                    let (ok, goal) = (self.outcome)(action);
                    crate::harness::env::StepResult {
                        ok,
                        failure: if ok { String::new() } else { "blocked".into() },
                        observation: self.graph.clone(),
                        goal: Some(crate::harness::env::GoalCheck {
                            reached: goal,
                            mismatches: (!goal) as usize,
                            ..Default::default()
                        }),
                    }
                })
                .collect())
        }
        fn clone_instance(&mut self, _instance: u64) -> EnvResult<u64> {
            self.clones += 1;
            Ok(self.create(0)?.0)
        }
        fn snapshot(&mut self, _instance: u64) -> EnvResult<Vec<u8>> {
            Ok(Vec::new())
        }
        fn restore(&mut self, _instance: u64, _bytes: &[u8]) -> EnvResult<()> {
            Ok(())
        }
        fn observe(&mut self, _instance: u64) -> EnvResult<pb::SceneGraph> {
            Ok(self.graph.clone())
        }
        fn set_goal(&mut self, _instance: u64, _goal: GoalSpec) -> EnvResult<GoalCheck> {
            Ok(GoalCheck::default())
        }
        fn destroy(&mut self, instance: u64) -> EnvResult<()> {
            self.destroyed.push(instance);
            Ok(())
        }
        fn scene_fingerprint(&self) -> String {
            "00000000".into()
        }
        fn max_instances(&self) -> usize {
            usize::MAX
        }
        fn describe(&self) -> String {
            "a scripted environment".into()
        }
        fn connect_another(&self) -> EnvResult<Box<dyn Environment + Send>> {
            Err(EnvError::Unsupported("one connection only".into()))
        }
    }

    fn house() -> pb::SceneGraph {
        tal_server::service::convert::graph_to_proto(&tal_server::scene::Scene::new(0).observe())
    }

    fn task(graph: &pb::SceneGraph) -> TaskStart<'_> {
        TaskStart {
            start: &[],
            goal: GoalSpec::Snapshot(&[]),
            start_graph: graph,
            goal_graph: graph,
        }
    }

    /// Plans that follow fixed scripts of actions, one script per plan.
    struct Scripted {
        scripts: Vec<Vec<u32>>,
        rounds: Vec<usize>,
    }

    impl Method for Scripted {
        fn plan_labels(&self) -> Vec<String> {
            (0..self.scripts.len()).map(|k| k.to_string()).collect()
        }
        fn begin_wave(&mut self, _goals: &[&pb::SceneGraph]) -> Result<()> {
            Ok(())
        }
        fn next_actions(&mut self, plans: &[PlanView]) -> Result<Vec<Option<u32>>> {
            Ok(plans
                .iter()
                .map(|p| {
                    self.rounds[p.plan] += 1;
                    self.scripts[p.plan].get(self.rounds[p.plan] - 1).copied()
                })
                .collect())
        }
    }

    #[test]
    fn plans_share_a_step_while_they_choose_alike_and_a_clone_when_they_part() {
        let graph = house();
        // Action 7 reaches the goal, 99 fails, the rest succeed.
        let mut env = ScriptedEnv::new(graph.clone(), |a| (a != 99, a == 7));
        let mut method = Scripted {
            scripts: vec![vec![1, 2, 7], vec![1, 2, 3, 3, 3], vec![1, 4, 99]],
            rounds: vec![0; 3],
        };
        let rules = PlanRules {
            max_steps: 5,
            skip_failed: false,
        };
        let out = plan_wave(&mut env, &mut method, &[0], &[task(&graph)], &rules)
            .unwrap()
            .remove(0);
        let ends: Vec<(Outcome, Vec<u32>, Option<u32>)> = out
            .plans
            .iter()
            .map(|p| (p.outcome, p.actions.clone(), p.failed_action))
            .collect();
        assert_eq!(
            ends,
            [
                (Outcome::Success, vec![1, 2, 7], None),
                (Outcome::Incorrect, vec![1, 2, 3, 3, 3], None),
                (Outcome::Error, vec![1, 4], Some(99)),
            ],
            "each plan's own outcome, as in a clone of its own"
        );
        assert_eq!(out.outcome, Outcome::Success);
        // Rounds: {1} for all three; {2, 2} and {4}; {7} and {3} at one instance, {99}; {3}; {3}.
        assert_eq!((out.simulated, out.stepped), (11, 8));
        let steps: Vec<usize> = env.asked.iter().map(|a| a.1 as usize).collect();
        assert_eq!(steps, [1, 2, 4, 7, 3, 99, 3, 3]);
        assert_eq!(env.clones, 3, "the task's clone, then one per parting");
        let mut destroyed = env.destroyed.clone();
        destroyed.sort_unstable();
        destroyed.dedup();
        assert_eq!(destroyed.len(), 3, "every clone destroyed once");
        // The parted plans stepped in their own instances.
        let at = |action: u32| env.asked.iter().find(|a| a.1 == action).unwrap().0;
        assert_ne!(at(4), at(2));
        assert_ne!(at(7), at(3));
        assert_eq!(at(99), at(4));
    }

    #[test]
    fn a_failed_action_ends_the_plan_unless_skip_failed_which_never_retries_it_in_that_state() {
        let graph = house();
        let task = task(&graph);
        // One network for both runs (an untrained APN is initialised at random).
        let mut bc = crate::methods::bc::Bc::untrained();
        let mut plan = |skip_failed: bool| {
            // Every action fails.
            let mut env = ScriptedEnv::new(graph.clone(), |_| (false, false));
            let rules = PlanRules {
                max_steps: 5,
                skip_failed,
            };
            let mut out =
                plan_wave(&mut env, &mut bc, &[0], std::slice::from_ref(&task), &rules).unwrap();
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
