//! The observation: a scene graph with one node per object plus the robot, and directed
//! Close / Inside / On / Stuck edges computed from the physical world.
//!
//! Rules (thresholds are constants below):
//! - **On(A, B)**: A is enabled and dynamic, B is not a container holding A, and a thin probe
//!   under the middle of A's bottom face (half its footprint, 1.5 cm deep) touches B. Resting
//!   on the floor counts (`book On floor` after a fall).
//! - **Inside(A, B)**: B is a container (fridge, cupboard, box, dumpster) and A's centre lies
//!   in one of B's interiors (its support regions extruded by their clearance) at B's pose.
//! - **Close(A, B)**, both directions: neither is the floor or the walls and their AABBs are
//!   within [`CLOSE_GAP`]; for the robot, the other object's centre is within the arm's 2 m
//!   horizontal reach.
//! - **Stuck(paper, walls)**: the paper is stuck to the wall.
//!
//! States: Inside/Outside by the node's centre against the house's inner walls; On/Off for
//! the light; Open/Close from the door panel's pose; Up/Down for the robot (on the stool or
//! not); Sticky/Non_Sticky for the paper; Dirty/Clean for the dirt; Grabbed/Free for movable
//! objects; Same_Height/Different_Height for every node (more than 1 m from the robot's base
//! height is different). The factory states (Welded, Drilled, ...) are never set in the house.

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};

use super::actions::{EAST_WALL, REACH};
use super::catalog::{self, ObjectId, ROBOT_NAME, ROBOT_SIZE, affordance::*};
use super::geometry::gap;
use super::states::{Relation, STATE_NAMES, State};
use super::world::Scene;

/// Two objects are Close when their AABBs are within this distance, metres.
pub const CLOSE_GAP: f32 = 0.3;
/// A node more than this above or below the robot's base is at a different height.
pub const HEIGHT_DIFFERENCE: f32 = 1.0;
/// The robot's node index.
pub use tal_vocab::fact::ROBOT_NODE;

/// One node of the scene graph.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// Object name, or `robot`.
    pub name: String,
    /// The 28-state multi-hot, in [`STATE_NAMES`] order.
    pub states: [bool; 28],
    /// Size (x, y, z) of the object's collision box in its own frame.
    pub size: [f32; 3],
    /// Position of the object's origin (its box centre).
    pub position: [f32; 3],
    /// Orientation quaternion (x, y, z, w).
    pub orientation: [f32; 4],
}

/// One directed edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Edge {
    /// Source node index.
    pub from: usize,
    /// Target node index.
    pub to: usize,
    /// The relation.
    pub relation: Relation,
}

/// The scene graph: 35 object nodes in catalog order, then the robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneGraph {
    /// Nodes, indexed by [`ObjectId`], then [`ROBOT_NODE`].
    pub nodes: Vec<Node>,
    /// Edges, sorted.
    pub edges: Vec<Edge>,
}

impl SceneGraph {
    /// Whether the graph has this edge.
    pub fn has(&self, from: usize, relation: Relation, to: usize) -> bool {
        self.edges
            .binary_search(&Edge { from, to, relation })
            .is_ok()
    }

    /// Whether a node has a state.
    pub fn state(&self, node: usize, state: State) -> bool {
        self.nodes[node].states[state as usize]
    }

    /// The graph as readable facts: `book On table2` for edges, `fridge is Open` for the
    /// states that can change (Same/Different_Height and the constant ones are left out).
    pub fn facts(&self) -> BTreeSet<String> {
        let mut facts: BTreeSet<String> = self
            .edges
            .iter()
            .map(|e| {
                format!(
                    "{} {} {}",
                    self.nodes[e.from].name,
                    e.relation.name(),
                    self.nodes[e.to].name
                )
            })
            .collect();
        for node in &self.nodes {
            for (i, &on) in node.states.iter().enumerate() {
                if on && !matches!(i, 26 | 27) {
                    facts.insert(format!("{} is {}", node.name, STATE_NAMES[i]));
                }
            }
        }
        facts
    }
}

impl tal_vocab::FactSource for SceneGraph {
    fn has_edge(&self, from: usize, relation: Relation, to: usize) -> bool {
        self.has(from, relation, to)
    }
    fn has_state(&self, node: usize, state: State) -> bool {
        self.state(node, state)
    }
}

impl Scene {
    /// Observes the scene graph of the current state.
    pub fn observe(&self) -> SceneGraph {
        let robot_z = self.state.robot.position[2];
        let mut nodes: Vec<Node> = ObjectId::all().map(|o| self.node(o, robot_z)).collect();
        nodes.push(self.robot_node());
        let mut edges = Vec::new();
        let skip_close = [catalog::id("floor"), catalog::id("walls")];
        let boxes: Vec<_> = ObjectId::all().map(|o| self.aabb(o)).collect();
        for a in ObjectId::all() {
            for b in ObjectId::all().filter(|&b| b > a) {
                if skip_close.contains(&a) || skip_close.contains(&b) {
                    continue;
                }
                if let (Some(x), Some(y)) = (&boxes[a.index()], &boxes[b.index()])
                    && gap(x, y) <= CLOSE_GAP
                {
                    edges.push(Edge {
                        from: a.index(),
                        to: b.index(),
                        relation: Relation::Close,
                    });
                    edges.push(Edge {
                        from: b.index(),
                        to: a.index(),
                        relation: Relation::Close,
                    });
                }
            }
        }
        let r = self.state.robot.position;
        for o in ObjectId::all().filter(|o| !skip_close.contains(o)) {
            let p = self.position(o);
            if libm::hypotf(p.x - r[0], p.y - r[1]) <= REACH {
                edges.push(Edge {
                    from: ROBOT_NODE,
                    to: o.index(),
                    relation: Relation::Close,
                });
                edges.push(Edge {
                    from: o.index(),
                    to: ROBOT_NODE,
                    relation: Relation::Close,
                });
            }
        }
        let containers: Vec<ObjectId> = ObjectId::all().filter(|o| o.has(CONTAINER)).collect();
        for a in ObjectId::all().filter(|&a| a.spec().body == catalog::BodyKind::Dynamic) {
            if self.state.held == Some(a) {
                continue;
            }
            let centre = self.position(a);
            let inside: Vec<ObjectId> = containers
                .iter()
                .copied()
                .filter(|&c| c != a && self.point_inside(centre, c))
                .collect();
            for &c in &inside {
                edges.push(Edge {
                    from: a.index(),
                    to: c.index(),
                    relation: Relation::Inside,
                });
            }
            for b in self
                .supports_of(a)
                .into_iter()
                .filter(|b| !inside.contains(b))
            {
                edges.push(Edge {
                    from: a.index(),
                    to: b.index(),
                    relation: Relation::On,
                });
            }
        }
        if self.state.paper_stuck {
            let (p, w) = (catalog::id("paper"), catalog::id("walls"));
            edges.push(Edge {
                from: p.index(),
                to: w.index(),
                relation: Relation::Stuck,
            });
        }
        edges.sort();
        edges.dedup();
        SceneGraph { nodes, edges }
    }

    fn node(&self, o: ObjectId, robot_z: f32) -> Node {
        let pose = self.pose(o);
        let p = pose.translation;
        let q = pose.rotation;
        let mut states = [false; 28];
        let mut set = |s: State| states[s as usize] = true;
        let outside = p.x > EAST_WALL || p.x < -EAST_WALL || p.y.abs() > 4.9;
        set(if outside {
            State::Outside
        } else {
            State::Inside
        });
        if o.has(SWITCHABLE) {
            set(if self.state.light_on {
                State::On
            } else {
                State::Off
            });
        }
        if let Some(closed) = self.is_closed(o) {
            set(if closed { State::Close } else { State::Open });
        }
        if o.has(STICKABLE) {
            set(if self.state.paper_sticky {
                State::Sticky
            } else {
                State::NonSticky
            });
        }
        if o.has(IS_DIRTY) {
            set(if self.state.dirt_clean {
                State::Clean
            } else {
                State::Dirty
            });
        }
        if o.has(MOVABLE) {
            set(if self.state.held == Some(o) {
                State::Grabbed
            } else {
                State::Free
            });
        }
        set(height_state(p.z, robot_z));
        let half = o.spec().half_extents();
        Node {
            name: o.name().to_string(),
            states,
            size: [2.0 * half[0], 2.0 * half[1], 2.0 * half[2]],
            position: [p.x, p.y, p.z],
            orientation: [q.x, q.y, q.z, q.w],
        }
    }

    fn robot_node(&self) -> Node {
        let r = &self.state.robot;
        let mut states = [false; 28];
        states[State::Inside as usize] = true;
        states[if self.state.on_stool {
            State::Up
        } else {
            State::Down
        } as usize] = true;
        states[State::Free as usize] = true;
        states[State::SameHeight as usize] = true;
        let q = super::world::yaw_rotation(r.yaw);
        Node {
            name: ROBOT_NAME.to_string(),
            states,
            size: ROBOT_SIZE,
            position: r.position,
            orientation: [q.x, q.y, q.z, q.w],
        }
    }
}

fn height_state(z: f32, robot_z: f32) -> State {
    if (z - robot_z).abs() > HEIGHT_DIFFERENCE {
        State::DifferentHeight
    } else {
        State::SameHeight
    }
}
