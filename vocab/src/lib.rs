//! tal-vocab: what the house *is*, as opposed to what it does. The object table, the states and
//! relations a scene graph speaks of, the 11 actions with their ids, texts and static rules
//! (those that depend only on what an action's objects are, and so decide which actions exist
//! in the action space), why an action fails, and the seeded RNG.
//!
//! The server's scene (physics, the dynamic rules and effects of actions) and the agent (the
//! networks' one-hot parts, exploration's draws) both depend on this crate and on nothing of
//! each other's for these tables. An agent talking to a remote server checks that the server's
//! action space (`GetActionSpace`) is this crate's, so a server of another build is refused
//! rather than misread.
//!
//! - [`catalog`]: the 35 objects (sizes, masses, affordances, places, support regions) and the
//!   robot.
//! - [`states`]: the paper's 28 states and the four relations.
//! - [`action`]: [`Action`], [`ActionKind`], [`ActionSpace`]: names, typed parameters, text, ids,
//!   static rules.
//! - [`fact`]: [`Fact`], a fact a person writes about the house (`milk Inside fridge`), parsed
//!   and checked the same way by the server and the agent.
//! - [`failure`]: [`Failure`], why an action failed, with its stable reason code.
//! - [`rng`]: [`SceneRng`](rng::SceneRng), the seeded generator every random choice draws from.

#![deny(missing_docs)]

pub mod action;
pub mod catalog;
pub mod fact;
pub mod failure;
pub mod rng;
pub mod states;

pub use action::{Action, ActionKind, ActionSpace, Param, ParseActionError, TargetState};
pub use catalog::{OBJECTS, ObjectId, ROBOT_NAME};
pub use fact::{Fact, FactSource, ParseFactError, Predicate};
pub use failure::Failure;
pub use states::{Relation, STATE_NAMES, State};
