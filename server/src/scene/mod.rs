//! The house scene: the 35 objects and the robot of design.md §3, simulated with Rapier3d.
//! Nothing here knows about networking.
//!
//! - From `tal-vocab`, re-exported: [`catalog`], the object table (sizes, masses, affordances,
//!   places, support regions); [`Action`] and [`ActionSpace`]: names, typed parameters, text,
//!   ids, static rules; [`Failure`]: why an action failed; [`states`]; [`rng`].
//! - [`Scene`] (`world.rs`): one instance; reset, clone, settle. `spawn.rs`: seeded noise.
//! - `actions/`: the 11 actions' dynamic rules and effects, one file per family.
//! - `geometry.rs`: bounds, overlaps, free spots, supports, interiors.
//! - [`SceneGraph`] (`graph.rs`): the observation. [`Goal`] (`goal.rs`): the goal check.
//! - `snapshot.rs`: versioned, sealed bytes of a whole instance.

// The house's vocabulary (objects, states, actions and their static rules, the RNG) is its own
// crate, shared with the agent; re-exported here so the scene's paths stay as they were.
pub use tal_vocab::{action, catalog, fact, failure, rng, states};

mod actions;
pub mod geometry;
pub mod goal;
pub mod graph;
pub mod random_walk;
mod shapes;
pub mod snapshot;
mod spawn;
mod world;

pub use action::{Action, ActionKind, ActionSpace, Param, ParseActionError, TargetState};
pub use actions::{MAX_ACTION_TICKS, PUSH_ARRIVED, StepOutcome};
pub use catalog::{ObjectId, ROBOT_NAME};
pub use failure::Failure;
pub use goal::{Goal, GoalReport, Mismatch, TaskGoal, goal_reached};
pub use graph::{Edge, Node, SceneGraph};
pub use snapshot::SnapshotError;
pub use states::{Relation, STATE_NAMES, State};
pub use world::{RobotPose, SETTLE_CAP, Scene, SymbolicState, TICK_SECONDS};
