//! The goal check of paper §IV-A (after TANGO): only task-related objects are compared (those
//! whose states, supports or places differ between the task's start and its goal); each is
//! compared against a reference object, with a distance threshold that depends on the kind of
//! action that moved it, inferred from what changed; symbolic facts must match exactly.
//!
//! | what changed between start and goal | kind | reference | threshold |
//! |---|---|---|---|
//! | the robot moved | moveTo | the object nearest the robot in the goal | 0.5 m |
//! | the object is held in the goal | pick | none (the robot's check covers it) | – |
//! | its On/Inside/Stuck targets changed | place, drop, stick | its first support in the goal | 0.3 m |
//! | it moved, same supports | push | the object nearest it in the goal | 0.5 m |
//! | only a state changed (door, light, dirt) | changeState, clean, apply | none | – |
//!
//! States compared are all 28 except Same/Different_Height (which depend on the robot's height).
//!
//! A goal may instead be a few facts a person writes (`milk Inside fridge`, `not light is On`;
//! issue 19): [`TaskGoal::Facts`] checks exactly those, and its task-related objects are the
//! facts' subjects.

use serde::{Deserialize, Serialize};

use super::graph::{ROBOT_NODE, SceneGraph};
use super::states::{Relation, STATE_NAMES, State};
use tal_vocab::Fact;

/// A node counts as moved when its position changed more than this between start and goal.
pub const MOVED: f32 = 0.05;
/// Threshold for the robot.
pub const ROBOT_THRESHOLD: f32 = 0.5;
/// Threshold for an object whose support changed.
pub const PLACED_THRESHOLD: f32 = 0.3;
/// Threshold for an object that moved on the same support.
pub const PUSHED_THRESHOLD: f32 = 0.5;

/// The kind of action that made a task-related object differ.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChangeKind {
    /// The robot moved.
    MoveTo,
    /// The object is held in the goal.
    Pick,
    /// Its supports changed.
    Place,
    /// It moved on the same supports.
    Push,
    /// Only its states changed.
    State,
}

/// One task-related node and how it is checked.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskObject {
    /// Node index.
    pub node: usize,
    /// Node name.
    pub name: String,
    /// What changed.
    pub kind: ChangeKind,
    /// The node its position is measured from, if the kind has one.
    pub reference: Option<usize>,
    /// Largest allowed error of its offset from the reference, metres.
    pub threshold: f32,
}

/// Why the goal is not reached for one object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, thiserror::Error)]
pub enum Mismatch {
    /// A state differs.
    #[error("{object}: should {} {state}", if *expected { "be" } else { "not be" })]
    State {
        /// Object name.
        object: String,
        /// State name.
        state: String,
        /// Whether the goal has it.
        expected: bool,
    },
    /// An On/Inside/Stuck edge differs.
    #[error("{object}: should {}have `{object} {relation} {target}`", if *expected { "" } else { "not " })]
    Relation {
        /// Object name.
        object: String,
        /// Relation name.
        relation: String,
        /// Target name.
        target: String,
        /// Whether the goal has it.
        expected: bool,
    },
    /// Too far from where it should be relative to its reference.
    #[error(
        "{object}: {distance:.2} m from its goal place relative to {reference} (threshold {threshold:.2} m)"
    )]
    Distance {
        /// Object name.
        object: String,
        /// Reference name.
        reference: String,
        /// Error of the offset.
        distance: f32,
        /// Allowed error.
        threshold: f32,
    },
    /// A fact of a fact goal does not hold.
    #[error("{object}: `{fact}` does not hold")]
    Fact {
        /// The fact's subject.
        object: String,
        /// The fact, as canonical text.
        fact: String,
    },
}

impl Mismatch {
    /// The object that does not match.
    pub fn object(&self) -> &str {
        match self {
            Mismatch::State { object, .. }
            | Mismatch::Relation { object, .. }
            | Mismatch::Distance { object, .. }
            | Mismatch::Fact { object, .. } => object,
        }
    }
}

/// The result of a goal check.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalReport {
    /// Every task-related object matches.
    pub reached: bool,
    /// Everything that does not match, object by object.
    pub mismatches: Vec<Mismatch>,
}

/// A task: the goal graph and the task-related objects found by comparing it with the start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// The goal scene graph.
    pub graph: SceneGraph,
    /// The task-related objects.
    pub objects: Vec<TaskObject>,
}

fn compared_state(i: usize) -> bool {
    i != State::DifferentHeight as usize && i != State::SameHeight as usize
}

fn support_edges(g: &SceneGraph, node: usize) -> Vec<(Relation, usize)> {
    g.edges
        .iter()
        .filter(|e| e.from == node && e.relation != Relation::Close)
        .map(|e| (e.relation, e.to))
        .collect()
}

fn position(g: &SceneGraph, node: usize) -> [f32; 3] {
    g.nodes[node].position
}

fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    libm::sqrtf((0..3).map(|k| (a[k] - b[k]) * (a[k] - b[k])).sum())
}

/// The node nearest `node` in `g` that is neither the floor (0), the walls (1) nor `node`.
fn nearest(g: &SceneGraph, node: usize) -> Option<usize> {
    (2..g.nodes.len())
        .filter(|&n| n != node && n != ROBOT_NODE)
        .min_by(|&a, &b| {
            distance(position(g, a), position(g, node))
                .total_cmp(&distance(position(g, b), position(g, node)))
        })
}

impl Goal {
    /// Finds the task-related objects of going from `start` to `goal`.
    pub fn new(start: &SceneGraph, goal: &SceneGraph) -> Goal {
        let mut objects = Vec::new();
        for node in 0..goal.nodes.len() {
            let states_differ = (0..28).any(|i| {
                compared_state(i) && start.nodes[node].states[i] != goal.nodes[node].states[i]
            });
            let supports_differ = support_edges(start, node) != support_edges(goal, node);
            let moved = distance(position(start, node), position(goal, node)) > MOVED;
            let (kind, reference, threshold) = if node == ROBOT_NODE {
                if !moved && !states_differ {
                    continue;
                }
                (ChangeKind::MoveTo, nearest(goal, node), ROBOT_THRESHOLD)
            } else if goal.state(node, State::Grabbed) && (states_differ || moved) {
                (ChangeKind::Pick, None, 0.0)
            } else if supports_differ {
                let reference = support_edges(goal, node).first().map(|&(_, to)| to);
                (ChangeKind::Place, reference, PLACED_THRESHOLD)
            } else if moved && goal.nodes[node].states[State::Free as usize] {
                (ChangeKind::Push, nearest(goal, node), PUSHED_THRESHOLD)
            } else if states_differ {
                (ChangeKind::State, None, 0.0)
            } else {
                continue;
            };
            objects.push(TaskObject {
                node,
                name: goal.nodes[node].name.clone(),
                kind,
                reference,
                threshold,
            });
        }
        Goal {
            graph: goal.clone(),
            objects,
        }
    }

    /// Checks `current` against the goal.
    pub fn check(&self, current: &SceneGraph) -> GoalReport {
        let goal = &self.graph;
        let mut mismatches = Vec::new();
        for t in &self.objects {
            let (cur, want) = (&current.nodes[t.node], &goal.nodes[t.node]);
            for i in (0..28).filter(|&i| compared_state(i) && cur.states[i] != want.states[i]) {
                mismatches.push(Mismatch::State {
                    object: t.name.clone(),
                    state: STATE_NAMES[i].to_string(),
                    expected: want.states[i],
                });
            }
            let (have, need) = (support_edges(current, t.node), support_edges(goal, t.node));
            for &(relation, to) in need.iter().filter(|e| !have.contains(e)) {
                mismatches.push(relation_mismatch(goal, t, relation, to, true));
            }
            for &(relation, to) in have.iter().filter(|e| !need.contains(e)) {
                mismatches.push(relation_mismatch(goal, t, relation, to, false));
            }
            if let Some(r) = t.reference {
                let offset = |g: &SceneGraph| {
                    let (a, b) = (position(g, t.node), position(g, r));
                    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
                };
                let error = distance(offset(current), offset(goal));
                if error > t.threshold {
                    mismatches.push(Mismatch::Distance {
                        object: t.name.clone(),
                        reference: goal.nodes[r].name.clone(),
                        distance: error,
                        threshold: t.threshold,
                    });
                }
            }
        }
        GoalReport {
            reached: mismatches.is_empty(),
            mismatches,
        }
    }
}

fn relation_mismatch(
    g: &SceneGraph,
    t: &TaskObject,
    relation: Relation,
    to: usize,
    expected: bool,
) -> Mismatch {
    Mismatch::Relation {
        object: t.name.clone(),
        relation: relation.name().to_string(),
        target: g.nodes[to].name.clone(),
        expected,
    }
}

/// What a task must reach: a goal state (the paper's tasks) or a set of facts.
#[derive(Clone, Debug, PartialEq)]
pub enum TaskGoal {
    /// A goal state, checked on its task-related objects.
    State(Goal),
    /// Facts, each checked as written.
    Facts(Vec<Fact>),
}

impl TaskGoal {
    /// Checks `current` against the goal.
    pub fn check(&self, current: &SceneGraph) -> GoalReport {
        match self {
            TaskGoal::State(goal) => goal.check(current),
            TaskGoal::Facts(facts) => {
                let mismatches: Vec<Mismatch> = facts
                    .iter()
                    .filter(|f| !f.is_true_in(current))
                    .map(|f| Mismatch::Fact {
                        object: current.nodes[f.subject].name.clone(),
                        fact: f.to_string(),
                    })
                    .collect();
                GoalReport {
                    reached: mismatches.is_empty(),
                    mismatches,
                }
            }
        }
    }

    /// The task-related objects' names: those that differ between start and goal state, or the
    /// facts' subjects (each once, in the facts' order).
    pub fn task_objects(&self) -> Vec<String> {
        match self {
            TaskGoal::State(goal) => goal.objects.iter().map(|o| o.name.clone()).collect(),
            TaskGoal::Facts(facts) => {
                let mut names: Vec<String> = Vec::new();
                for f in facts {
                    let name = tal_vocab::fact::node_name(f.subject);
                    if !names.iter().any(|n| n == name) {
                        names.push(name.to_string());
                    }
                }
                names
            }
        }
    }
}

/// Whether `current` reaches the goal of the task that goes from `start` to `goal`.
pub fn goal_reached(current: &SceneGraph, start: &SceneGraph, goal: &SceneGraph) -> GoalReport {
    Goal::new(start, goal).check(current)
}
