//! The training samples that learning derives from a dataset's tasks (paper §III-B, §III-D,
//! §IV-B-1): triplets [s1, a12, s2, a23, s3] of consecutive actions for the Action Feature
//! Extractor, (s_i, s_g) → a_i for the Action Proposal Network, and rewarded transitions
//! (s_i, a_i, r_i, s_{i+1}; s_g) for CQL's fixed replay buffer, and (s_g; s_{i-4}, a_{i-4}, ...,
//! s_i) → a_i for the Plan Transformer. States are knowledge-graph node ids; the graphs come from
//! the knowledge graph.

use serde::{Deserialize, Serialize};

use crate::harness::dataset::Task;

/// Two consecutive actions and the three states around them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Triplet {
    /// The state before the first action.
    pub s1: i64,
    /// The first action.
    pub a12: u32,
    /// The state between them.
    pub s2: i64,
    /// The second action.
    pub a23: u32,
    /// The state after the second action.
    pub s3: i64,
}

/// A sample labelled with the action the dataset's plan takes: what the action-scoring networks
/// (the APN, CQL's Q-network, the Plan Transformer) are measured against.
pub trait Labelled {
    /// The data's action.
    fn action(&self) -> u32;
}

/// A state on the way to a goal and the action the plan takes there.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProposalSample {
    /// The current state.
    pub current: i64,
    /// The task's goal state.
    pub goal: i64,
    /// The action the plan takes in the current state.
    pub action: u32,
}

/// One step of a path towards a goal, as an offline-RL replay buffer holds it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// The state the action is taken in.
    pub current: i64,
    /// The action.
    pub action: u32,
    /// The state it led to.
    pub next: i64,
    /// The goal of the episode.
    pub goal: i64,
    /// The paper's Eq. 16 reward of reaching `next` ([`COMPLETION_REWARD`], [`PROGRESS_REWARD`] or 0).
    pub reward: f32,
    /// Whether `next` is the goal (the episode ends there).
    pub done: bool,
}

/// A state on the way to a goal with the last states and actions that led there, as the Plan
/// Transformer's prompt holds them, and the action the plan takes.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlanStep {
    /// The goal state.
    pub goal: i64,
    /// The last states of the path, oldest first, the current one last.
    pub states: Vec<i64>,
    /// The actions between them (one fewer).
    pub actions: Vec<u32>,
    /// The action the plan takes in the current state.
    pub action: u32,
}

/// The Plan Transformer's samples of one task, each with at most `context` states: towards the
/// path's last state, or (`every_goal`) towards every later state of the path, as the APN's.
pub fn plan_steps(task: &Task, every_goal: bool, context: usize) -> Vec<PlanStep> {
    let first_goal = if every_goal { 1 } else { task.length };
    (first_goal..=task.length)
        .flat_map(|j| {
            (0..j).map(move |i| {
                let from = (i + 1).saturating_sub(context.max(1));
                PlanStep {
                    goal: task.nodes[j],
                    states: task.nodes[from..=i].to_vec(),
                    actions: task.action_ids[from..i].to_vec(),
                    action: task.action_ids[i],
                }
            })
        })
        .collect()
}

/// Eq. 16's reward for completing the task.
pub const COMPLETION_REWARD: f32 = 100.0;
/// Eq. 16's reward for a state closer to the goal (L1) than every earlier state of the episode.
pub const PROGRESS_REWARD: f32 = 1.0;

/// The transitions of one task towards its goal, or (`every_goal`) towards every later state of
/// its path as well, as the APN's samples are. `distance(i, j)` is the L1 distance between the
/// path's states i and j. Each goal is an episode from the path's start: a step is rewarded
/// [`COMPLETION_REWARD`] when it reaches the goal, [`PROGRESS_REWARD`] when it comes closer to
/// the goal than the start and every state before it, and 0 otherwise (paper Eq. 16).
pub fn transitions(
    task: &Task,
    every_goal: bool,
    distance: impl Fn(usize, usize) -> f32,
) -> Vec<Transition> {
    let first_goal = if every_goal { 1 } else { task.length };
    let mut out = Vec::new();
    for j in first_goal..=task.length {
        let goal = task.nodes[j];
        let mut closest = distance(0, j);
        for i in 0..j {
            let next = task.nodes[i + 1];
            let done = next == goal;
            let d = distance(i + 1, j);
            let reward = if done {
                COMPLETION_REWARD
            } else if d < closest {
                PROGRESS_REWARD
            } else {
                0.0
            };
            closest = closest.min(d);
            out.push(Transition {
                current: task.nodes[i],
                action: task.action_ids[i],
                next,
                goal,
                reward,
                done,
            });
            if done {
                break;
            }
        }
    }
    out
}

/// Up to a horizon of consecutive transitions of one episode, TD-MPC2's training unit: its
/// model is rolled out along them from the first state.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// The transitions, in order; each starts where the one before ended, towards one goal.
    pub steps: Vec<Transition>,
}

impl Labelled for Segment {
    fn action(&self) -> u32 {
        self.steps[0].action
    }
}

/// One segment from each transition of `transitions` (episodes laid out one after another, as
/// [`transitions`] gives them): it and the next ones of its episode, at most `horizon` in all.
pub fn segments(transitions: &[Transition], horizon: usize) -> Vec<Segment> {
    (0..transitions.len())
        .map(|k| {
            let mut steps = vec![transitions[k]];
            while steps.len() < horizon {
                let (last, at) = (steps[steps.len() - 1], k + steps.len());
                match transitions.get(at) {
                    Some(&t) if continues(&last, &t) => steps.push(t),
                    _ => break,
                }
            }
            Segment { steps }
        })
        .collect()
}

/// Whether `b` is the transition after `a` in one episode.
fn continues(a: &Transition, b: &Transition) -> bool {
    !a.done && a.goal == b.goal && a.next == b.current
}

/// A transition with the transitions before it in its episode, Meta-DT's training unit.
#[derive(Clone, Debug, PartialEq)]
pub struct History {
    /// The transitions, oldest first, the sample's own last.
    pub steps: Vec<Transition>,
    /// The return to go from each step: its reward and those after it in the episode.
    pub returns: Vec<f32>,
}

impl History {
    /// The sample's own transition.
    pub fn current(&self) -> &Transition {
        self.steps
            .last()
            .expect("a history holds its own transition")
    }
}

impl Labelled for History {
    fn action(&self) -> u32 {
        self.current().action
    }
}

/// One history for each transition of `transitions` (episodes laid out one after another, as
/// [`transitions`] gives them): it and up to `before` transitions before it in its episode.
pub fn histories(transitions: &[Transition], before: usize) -> Vec<History> {
    let n = transitions.len();
    let mut to_go = vec![0.0f32; n];
    for k in (0..n).rev() {
        let later = match transitions.get(k + 1) {
            Some(next) if continues(&transitions[k], next) => to_go[k + 1],
            _ => 0.0,
        };
        to_go[k] = transitions[k].reward + later;
    }
    (0..n)
        .map(|k| {
            let mut first = k;
            while first > 0
                && k - first < before
                && continues(&transitions[first - 1], &transitions[first])
            {
                first -= 1;
            }
            History {
                steps: transitions[first..=k].to_vec(),
                returns: to_go[first..=k].to_vec(),
            }
        })
        .collect()
}

/// The AFE triplets of one task: one per pair of consecutive actions (none for a one-action task).
pub fn triplets(task: &Task) -> Vec<Triplet> {
    (0..task.length.saturating_sub(1))
        .map(|i| Triplet {
            s1: task.nodes[i],
            a12: task.action_ids[i],
            s2: task.nodes[i + 1],
            a23: task.action_ids[i + 1],
            s3: task.nodes[i + 2],
        })
        .collect()
}

/// The APN samples of one task: one per action of its plan.
pub fn proposals(task: &Task) -> Vec<ProposalSample> {
    (0..task.length)
        .map(|i| ProposalSample {
            current: task.nodes[i],
            goal: task.goal_node,
            action: task.action_ids[i],
        })
        .collect()
}

/// The APN samples of one task with every later state of its path as a goal: (s_i, s_j) → a_i
/// for all i < j (the task's own samples are those with j the last state).
pub fn proposals_to_every_state(task: &Task) -> Vec<ProposalSample> {
    (0..task.length)
        .flat_map(|i| {
            (i + 1..=task.length).map(move |j| ProposalSample {
                current: task.nodes[i],
                goal: task.nodes[j],
                action: task.action_ids[i],
            })
        })
        .collect()
}

/// APN samples towards goals farther than any training path reaches, made from the training
/// split's own transitions: they link up where one path passes through a state another path
/// starts from or reaches. For every state of `tasks`, and every distance d from 2 to
/// `max_length` actions along those transitions, one state at exactly that distance (seeded
/// choice) is a goal, labelled with the first action of a shortest way there (ties: the path
/// found first, in the order of `tasks`). Pairs the paths themselves already hold
/// ([`proposals_to_every_state`]) are left out. No state or transition outside `tasks` is used.
pub fn stitched_proposals(tasks: &[Task], max_length: usize, seed: u64) -> Vec<ProposalSample> {
    use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
    let mut next: BTreeMap<i64, Vec<(i64, u32)>> = BTreeMap::new();
    let mut held = HashSet::new();
    for t in tasks {
        for i in 0..t.length {
            let out = next.entry(t.nodes[i]).or_default();
            if !out.iter().any(|&(n, _)| n == t.nodes[i + 1]) {
                out.push((t.nodes[i + 1], t.action_ids[i]));
            }
        }
        held.extend(
            proposals_to_every_state(t)
                .iter()
                .map(|p| (p.current, p.goal)),
        );
    }
    let mut rng = tal_vocab::rng::SceneRng::new(seed);
    let mut samples = Vec::new();
    for &source in next.keys() {
        // Breadth first: each state's distance and the first action of the way it was found.
        let mut first: HashMap<i64, (usize, u32)> = HashMap::from([(source, (0, 0))]);
        let mut by_distance: Vec<Vec<i64>> = vec![Vec::new(); max_length + 1];
        let mut queue = VecDeque::from([source]);
        while let Some(n) = queue.pop_front() {
            let (d, a0) = first[&n];
            if d == max_length {
                continue;
            }
            for &(m, a) in next.get(&n).map_or(&[][..], Vec::as_slice) {
                if let std::collections::hash_map::Entry::Vacant(e) = first.entry(m) {
                    e.insert((d + 1, if d == 0 { a } else { a0 }));
                    by_distance[d + 1].push(m);
                    queue.push_back(m);
                }
            }
        }
        for goals in by_distance.iter().skip(2) {
            let fresh: Vec<i64> = goals
                .iter()
                .copied()
                .filter(|g| !held.contains(&(source, *g)))
                .collect();
            if !fresh.is_empty() {
                let goal = fresh[rng.below(fresh.len())];
                samples.push(ProposalSample {
                    current: source,
                    goal,
                    action: first[&goal].1,
                });
            }
        }
    }
    samples
}

/// Every task's triplets, in order.
pub fn all_triplets(tasks: &[Task]) -> Vec<Triplet> {
    tasks.iter().flat_map(triplets).collect()
}

/// Every task's APN samples, in order.
pub fn all_proposals(tasks: &[Task]) -> Vec<ProposalSample> {
    tasks.iter().flat_map(proposals).collect()
}

impl Labelled for ProposalSample {
    fn action(&self) -> u32 {
        self.action
    }
}

impl Labelled for Transition {
    fn action(&self) -> u32 {
        self.action
    }
}

impl Labelled for PlanStep {
    fn action(&self) -> u32 {
        self.action
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(nodes: Vec<i64>, action_ids: Vec<u32>) -> Task {
        Task {
            id: "t".into(),
            length: action_ids.len(),
            start_node: nodes[0],
            goal_node: *nodes.last().unwrap(),
            actions: action_ids.iter().map(|a| format!("a{a}")).collect(),
            nodes,
            action_ids,
        }
    }

    #[test]
    fn segments_follow_one_episode_and_stop_at_its_goal_or_the_horizon() {
        // Towards every later state: episodes to 9, to 12, to 30, laid one after another.
        let t = task(vec![4, 9, 12, 30], vec![7, 8, 9]);
        let all = transitions(&t, true, |i, j| (j as f32 - i as f32).abs());
        let segs = segments(&all, 2);
        assert_eq!(segs.len(), all.len(), "one from each transition");
        let path = |s: &Segment| -> Vec<(i64, i64, i64)> {
            s.steps
                .iter()
                .map(|x| (x.current, x.next, x.goal))
                .collect()
        };
        // The one-step episode to 9 ends there; the next segment starts the episode to 12.
        assert_eq!(path(&segs[0]), [(4, 9, 9)]);
        assert_eq!(path(&segs[1]), [(4, 9, 12), (9, 12, 12)]);
        assert_eq!(path(&segs[2]), [(9, 12, 12)]);
        // The episode to 30: cut at the horizon, then shorter towards its end.
        assert_eq!(path(&segs[3]), [(4, 9, 30), (9, 12, 30)]);
        assert_eq!(path(&segs[5]), [(12, 30, 30)]);
        assert!(segs.iter().all(|s| s.action() == s.steps[0].action));
    }

    #[test]
    fn a_three_action_task_gives_two_triplets_and_three_proposals() {
        let t = task(vec![4, 9, 12, 30], vec![7, 8, 9]);
        assert_eq!(
            triplets(&t),
            vec![
                Triplet {
                    s1: 4,
                    a12: 7,
                    s2: 9,
                    a23: 8,
                    s3: 12
                },
                Triplet {
                    s1: 9,
                    a12: 8,
                    s2: 12,
                    a23: 9,
                    s3: 30
                }
            ]
        );
        assert_eq!(
            proposals(&t),
            vec![
                ProposalSample {
                    current: 4,
                    goal: 30,
                    action: 7
                },
                ProposalSample {
                    current: 9,
                    goal: 30,
                    action: 8
                },
                ProposalSample {
                    current: 12,
                    goal: 30,
                    action: 9
                }
            ]
        );
    }

    #[test]
    fn every_later_state_of_a_path_is_a_goal_for_its_first_action() {
        let t = task(vec![4, 9, 12], vec![7, 8]);
        let p = |current, goal, action| ProposalSample {
            current,
            goal,
            action,
        };
        assert_eq!(
            proposals_to_every_state(&t),
            vec![p(4, 9, 7), p(4, 12, 7), p(9, 12, 8)]
        );
    }

    #[test]
    fn stitched_samples_link_paths_through_shared_states_and_use_nothing_else() {
        // 1 -a10-> 2 -a20-> 3 in one path, 3 -a30-> 4 -a40-> 5 in another, 2 -a50-> 6 in a third.
        let paths = [
            task(vec![1, 2, 3], vec![10, 20]),
            task(vec![3, 4, 5], vec![30, 40]),
            task(vec![2, 6], vec![50]),
        ];
        let mut got = stitched_proposals(&paths, 4, 7);
        got.sort_by_key(|p| (p.current, p.goal));
        let p = |current, goal, action| ProposalSample {
            current,
            goal,
            action,
        };
        // From 1: at distance 2 lie 3 (held by the first path) and 6 (new); at 3 lies 4, at 4
        // lies 5. From 2: at 2 lies 4, at 3 lies 5. From 3, 5 is held; 4, 5, 6 lead nowhere.
        assert_eq!(
            got,
            vec![
                p(1, 4, 10),
                p(1, 5, 10),
                p(1, 6, 10),
                p(2, 4, 20),
                p(2, 5, 20)
            ]
        );
        assert_eq!(
            stitched_proposals(&paths, 4, 7),
            stitched_proposals(&paths, 4, 7)
        );
        assert!(
            stitched_proposals(&paths, 1, 7).is_empty(),
            "a path of one step is held"
        );
    }

    #[test]
    fn histories_keep_the_steps_before_in_their_episode_and_the_returns_to_go() {
        let t = task(vec![1, 2, 3, 4], vec![10, 20, 30]);
        // Every goal: episodes towards 2, 3 and 4, each from the start.
        let all = transitions(&t, true, |i, j| (j as f32 - i as f32).abs());
        let h = histories(&all, 1);
        assert_eq!(h.len(), all.len());
        let shape: Vec<(usize, i64, u32)> = h
            .iter()
            .map(|x| (x.steps.len(), x.current().goal, x.action()))
            .collect();
        assert_eq!(
            shape,
            vec![
                (1, 2, 10),
                (1, 3, 10),
                (2, 3, 20),
                (1, 4, 10),
                (2, 4, 20),
                (2, 4, 30)
            ],
            "a new episode starts without history; at most one transition before"
        );
        // Towards 4: progress, progress, completion.
        let last = &h[5];
        assert_eq!(last.steps[0].action, 20);
        assert_eq!(
            last.returns,
            vec![PROGRESS_REWARD + COMPLETION_REWARD, COMPLETION_REWARD]
        );
        assert_eq!(
            h[3].returns,
            vec![2.0 * PROGRESS_REWARD + COMPLETION_REWARD]
        );
    }

    #[test]
    fn plan_steps_keep_the_last_states_and_the_actions_between_them() {
        let t = task(vec![1, 2, 3, 4], vec![10, 20, 30]);
        let step = |goal, states: &[i64], actions: &[u32], action| PlanStep {
            goal,
            states: states.to_vec(),
            actions: actions.to_vec(),
            action,
        };
        assert_eq!(
            plan_steps(&t, false, 2),
            vec![
                step(4, &[1], &[], 10),
                step(4, &[1, 2], &[10], 20),
                step(4, &[2, 3], &[20], 30)
            ],
            "a context of two states drops the oldest"
        );
        let every = plan_steps(&t, true, 5);
        assert_eq!(every.len(), 1 + 2 + 3, "towards states 1, 2 and 3");
        assert_eq!(every[0], step(2, &[1], &[], 10));
        assert_eq!(every[5], step(4, &[1, 2, 3], &[10, 20], 30));
    }

    #[test]
    fn a_one_action_task_has_no_triplet_and_counts_add_up() {
        let one = task(vec![0, 1], vec![5]);
        assert!(triplets(&one).is_empty());
        assert_eq!(
            proposals(&one),
            vec![ProposalSample {
                current: 0,
                goal: 1,
                action: 5
            }]
        );
        let tasks = vec![one, task(vec![2, 3, 4, 5, 6], vec![1, 2, 3, 4])];
        assert_eq!(all_triplets(&tasks).len(), 3);
        assert_eq!(all_proposals(&tasks).len(), 5);
    }
}
