//! Solving tasks given as facts (issue 19), the way a robot would: from one start state, each
//! task's goal state is chosen in the knowledge graph (`fact_goal.rs`), the method's plans run
//! side by side in clones on the server (`lockstep.rs`, the server checking the facts), and the
//! plan found is then executed step by step in an instance of its own, each step's outcome and
//! the facts still unmet recorded. What is reported is what that execution did.

use std::collections::HashMap;

use anyhow::Result;
use serde::Serialize;
use tal_proto::v1 as pb;
use tal_server::scene::SceneGraph;
use tal_server::service::convert::{graph_from_proto, graph_to_proto};

use super::env::{Environment, GoalSpec};
use super::fact_goal::{FactTask, GoalState, choose_goal_state, compose};
use super::kg::KnowledgeGraph;
use super::lockstep::{Outcome, PlanRecord, PlanRules, TaskPlans, TaskStart, plan_tasks};
use crate::methods::Method;

/// Where the tasks start.
pub struct Start {
    /// The start state's snapshot bytes.
    pub snapshot: Vec<u8>,
    /// Its scene graph.
    pub graph: pb::SceneGraph,
}

impl Start {
    /// The start read back from snapshot bytes, restored into a scratch instance.
    pub fn from_snapshot(env: &mut dyn Environment, snapshot: Vec<u8>) -> Result<Start> {
        let scratch = env.create(0)?.0;
        let graph = env
            .restore(scratch, &snapshot)
            .and_then(|()| env.observe(scratch));
        env.destroy(scratch)?;
        Ok(Start {
            snapshot,
            graph: graph?,
        })
    }
}

/// One executed step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExecutedStep {
    /// The action's text.
    pub action: String,
    /// Whether it succeeded.
    pub ok: bool,
    /// Its failure's reason code, empty when ok.
    pub failure: String,
    /// The facts not yet holding after it.
    pub unmet: Vec<String>,
}

/// How one fact task went.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Solution {
    /// The task's name.
    pub task: String,
    /// Its facts.
    pub facts: Vec<String>,
    /// The facts unmet at the start.
    pub unmet_at_start: Vec<String>,
    /// The goal state planned towards.
    pub goal: GoalState,
    /// Whether the executed plan left every fact holding.
    pub solved: bool,
    /// The executed plan's steps.
    pub steps: Vec<ExecutedStep>,
    /// The chooser whose plan was executed (`5/2`, `all`), if any.
    pub chooser: Option<String>,
    /// When no plan reached the facts: how the executed one ended in the clones (its failed
    /// action's reason code, or `step_limit`).
    pub plan_ended: Option<String>,
    /// Actions simulated while planning (every plan, failed actions included).
    pub simulated_actions: usize,
}

/// Solves every task from `start` with `method` under `rules`, `wave` tasks planned side by
/// side.
pub fn solve(
    env: &mut dyn Environment,
    kg: &KnowledgeGraph,
    method: &mut dyn Method,
    start: &Start,
    tasks: &[FactTask],
    rules: &PlanRules,
    wave: usize,
) -> Result<Vec<Solution>> {
    let start_scene = graph_from_proto("start", &start.graph)?;
    let start_facts = start_scene.facts();
    let nodes = kg.facts()?;
    let mut solutions: Vec<Solution> = tasks
        .iter()
        .map(|t| {
            let unmet = t.unmet(|line| start_facts.contains(line));
            Solution {
                task: t.name.clone(),
                facts: t.facts.clone(),
                solved: unmet.is_empty(),
                unmet_at_start: unmet,
                goal: choose_goal_state(t, &start_facts, &nodes),
                steps: Vec::new(),
                chooser: None,
                plan_ended: None,
                simulated_actions: 0,
            }
        })
        .collect();
    // Only tasks that are not done already and have a state to aim at are planned.
    let todo: Vec<usize> = (0..tasks.len())
        .filter(|&k| {
            !solutions[k].solved && !matches!(solutions[k].goal, GoalState::Unknown { .. })
        })
        .collect();
    let goals: Vec<pb::SceneGraph> = todo
        .iter()
        .map(|&k| goal_graph(kg, &start_scene, &solutions[k].goal))
        .collect::<Result<_>>()?;
    let bases: Vec<u64> = (0..wave.min(todo.len()).max(1))
        .map(|_| Ok(env.create(0)?.0))
        .collect::<Result<_>>()?;
    for (chunk, chunk_goals) in todo.chunks(wave).zip(goals.chunks(wave)) {
        let starts: Vec<TaskStart> = chunk
            .iter()
            .zip(chunk_goals)
            .map(|(&k, goal)| TaskStart {
                start: &start.snapshot,
                goal: GoalSpec::Facts(&tasks[k].facts),
                start_graph: &start.graph,
                goal_graph: goal,
            })
            .collect();
        let most_live = env.max_instances();
        let planned = plan_tasks(env, method, &bases, &starts, rules, most_live)?;
        for (&k, plans) in chunk.iter().zip(planned) {
            let plan = chosen_plan(&plans);
            let solution = &mut solutions[k];
            solution.simulated_actions = plans.simulated;
            solution.chooser = Some(plan.chooser.clone());
            solution.plan_ended = match plan.outcome {
                Outcome::Success => None,
                Outcome::Incorrect => Some("step_limit".into()),
                Outcome::Error => plan.failure.clone(),
            };
            // A plan that failed is executed up to and with its failing action, which shows why.
            let actions: Vec<u32> = plan
                .actions
                .iter()
                .copied()
                .chain(plan.failed_action)
                .collect();
            solution.steps = execute(env, bases[0], start, &tasks[k], &actions)?;
            solution.solved = solution.steps.last().is_some_and(|s| s.unmet.is_empty());
        }
    }
    for b in bases {
        env.destroy(b)?;
    }
    Ok(solutions)
}

/// The graph of a goal state.
fn goal_graph(kg: &KnowledgeGraph, start: &SceneGraph, goal: &GoalState) -> Result<pb::SceneGraph> {
    match goal {
        GoalState::Composed { parts } => {
            let sources: Vec<(usize, SceneGraph)> = parts
                .iter()
                .map(|&(object, node)| Ok((object, graph_from_proto("goal", &kg.graph(node)?)?)))
                .collect::<Result<_>>()?;
            let parts: Vec<(usize, &SceneGraph)> = sources.iter().map(|(o, g)| (*o, g)).collect();
            Ok(graph_to_proto(&compose(start, &parts)))
        }
        GoalState::Unknown { .. } => anyhow::bail!("no goal state to plan towards"),
    }
}

/// The plan to execute: the shortest that reached the goal, else the first plan.
fn chosen_plan(plans: &TaskPlans) -> &PlanRecord {
    plans
        .plans
        .iter()
        .filter(|p| p.outcome == Outcome::Success)
        .min_by_key(|p| p.actions.len())
        .unwrap_or(&plans.plans[0])
}

/// Executes `actions` from the start on `instance`, with the task's facts as its goal.
fn execute(
    env: &mut dyn Environment,
    instance: u64,
    start: &Start,
    task: &FactTask,
    actions: &[u32],
) -> Result<Vec<ExecutedStep>> {
    env.restore(instance, &start.snapshot)?;
    env.set_goal(instance, GoalSpec::Facts(&task.facts))?;
    let texts: HashMap<u32, String> = env
        .actions()
        .iter()
        .map(|a| (a.id, a.text.clone()))
        .collect();
    let text = |id: u32| texts.get(&id).cloned().unwrap_or_else(|| id.to_string());
    let mut steps = Vec::with_capacity(actions.len());
    for &id in actions {
        let r = env.step(instance, id)?;
        let reached = r.reached();
        steps.push(ExecutedStep {
            action: text(id),
            ok: r.ok,
            failure: r.failure,
            unmet: r.goal.map(|g| g.unmet_facts).unwrap_or_default(),
        });
        if !r.ok || reached {
            break;
        }
    }
    Ok(steps)
}
