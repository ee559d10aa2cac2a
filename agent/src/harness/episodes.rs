//! A dataset split's paths as offline-RL episodes, for tools outside this project: one JSON
//! line per task, towards its goal, with the states as knowledge-graph nodes, the actions, and
//! the paper's Eq. 16 rewards exactly as CQL's replay buffer has them (the same code, the same
//! L1 distance over node features scaled by the training split's typical changes).
//! `clients/python`'s `python -m tal_gym.minari_export` turns these lines into a Minari dataset.

use serde::{Deserialize, Serialize};
use tal_vocab::ActionSpace;

use crate::harness::dataset::Task;
use crate::models::featurize::NodeStats;
use crate::models::train::Graphs;

/// One task's path as an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// The task's id in its split.
    pub task: String,
    /// The states, knowledge-graph nodes: the start, then the state after each action (one more
    /// than the actions).
    pub nodes: Vec<i64>,
    /// The goal state's node.
    pub goal: i64,
    /// The actions' ids in the action space.
    pub action_ids: Vec<u32>,
    /// The actions as text (what `tal_gym`'s `action_id(text)` takes).
    pub actions: Vec<String>,
    /// Each action's index among the executable actions (the `Discrete` action of `tal/House-v0`).
    pub action_indices: Vec<usize>,
    /// Each step's Eq. 16 reward: 100 on reaching the goal, 1 closer than every earlier state, 0.
    pub rewards: Vec<f32>,
    /// Each step's termination: whether it reached the goal (the last one does).
    pub terminations: Vec<bool>,
}

/// The episodes of `tasks`, each towards its own goal, rewarded with `stats` (the training
/// split's).
pub fn episodes(tasks: &[Task], graphs: &Graphs, stats: &NodeStats) -> Vec<Episode> {
    let space = ActionSpace::new();
    let index: std::collections::HashMap<u32, usize> = space
        .executable()
        .iter()
        .enumerate()
        .map(|(i, &a)| (a, i))
        .collect();
    tasks
        .iter()
        .map(|task| {
            let steps = graphs.rewarded(task, false, stats);
            let n = steps.len();
            Episode {
                task: task.id.clone(),
                nodes: task.nodes[..=n].to_vec(),
                goal: task.goal_node,
                action_ids: steps.iter().map(|s| s.action).collect(),
                actions: task.actions[..n].to_vec(),
                action_indices: steps.iter().map(|s| index[&s.action]).collect(),
                rewards: steps.iter().map(|s| s.reward).collect(),
                terminations: steps.iter().map(|s| s.done).collect(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::harness::samples::{COMPLETION_REWARD, PROGRESS_REWARD};
    use crate::models::encoder::test_support::one_object_changed;

    #[test]
    fn an_episode_ends_at_its_goal_with_the_completion_reward_and_indexes_executable_actions() {
        let (base, changed) = one_object_changed();
        let space = ActionSpace::new();
        let a = [space.executable()[5], space.executable()[9]];
        let mut map = std::collections::HashMap::new();
        map.insert(0, changed[0].1.clone());
        map.insert(1, changed[1].1.clone());
        map.insert(2, base.clone());
        let graphs = Graphs::from_map(map);
        let task = Task {
            id: "t".into(),
            length: 2,
            start_node: 0,
            goal_node: 2,
            nodes: vec![0, 1, 2],
            action_ids: a.to_vec(),
            actions: a.iter().map(|&x| space.get(x).unwrap().text()).collect(),
        };
        let stats = graphs.training_stats(std::slice::from_ref(&task));
        let e = &episodes(&[task], &graphs, &stats)[0];
        assert_eq!(e.nodes, vec![0, 1, 2]);
        assert_eq!(e.action_indices, vec![5, 9]);
        assert_eq!(e.terminations, vec![false, true]);
        assert_eq!(e.rewards[1], COMPLETION_REWARD);
        assert!([0.0, PROGRESS_REWARD].contains(&e.rewards[0]));
    }
}
