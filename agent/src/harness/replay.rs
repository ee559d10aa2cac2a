//! Replaying tasks in the environment: restore the start node's snapshot, set the goal node's
//! snapshot as the goal, execute the plan, and check the goal. A dataset whose tasks do not
//! replay to their goals is not one learning or evaluation can trust.

use anyhow::Result;

use crate::harness::dataset::Task;
use crate::harness::env::{Environment, GoalSpec};
use crate::harness::kg::KnowledgeGraph;

/// How one task's replay ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Replay {
    /// The task.
    pub id: String,
    /// Every action succeeded and the goal check passed at the end.
    pub reached: bool,
    /// The first action that failed, with its reason, if one did.
    pub failed: Option<(String, String)>,
}

/// Replays one task on `instance`.
pub fn replay(
    env: &mut dyn Environment,
    kg: &KnowledgeGraph,
    instance: u64,
    task: &Task,
) -> Result<Replay> {
    env.restore(instance, &kg.snapshot(task.start_node)?)?;
    env.set_goal(instance, GoalSpec::Snapshot(&kg.snapshot(task.goal_node)?))?;
    let mut reached = false;
    for (id, text) in task.action_ids.iter().zip(&task.actions) {
        let step = env.step(instance, *id)?;
        if !step.ok {
            return Ok(Replay {
                id: task.id.clone(),
                reached: false,
                failed: Some((text.clone(), step.failure)),
            });
        }
        reached = step.reached();
    }
    Ok(Replay {
        id: task.id.clone(),
        reached,
        failed: None,
    })
}
