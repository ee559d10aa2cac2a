//! The 11 actions: their preconditions (checked before anything moves, so a failed action
//! changes nothing) and their effects, which physics carries out, one file per family of
//! actions, each with its dynamic rules and its effect together. The static rules (those that
//! depend only on what an action's objects are, and so decide which actions exist) are the
//! vocabulary's, `tal_vocab::action`, checked first.
//!
//! - `mod.rs`: [`Scene::step`], the dispatch, and the reach constants every action shares;
//! - `reach.rs`: the robot's reach and grip (heights, stand-off poses, taking and releasing);
//! - `move_pick.rs`: moveTo, pick, drop; `place.rs`: pickNplaceAonB; `push.rs`: pushTo;
//! - `climb.rs`: climbUp, climbDown; `clean.rs`: clean; `door.rs`: changeState (doors, light);
//! - `apply_stick.rs`: apply and stick (glue or tape on the paper, the paper on the wall).
//!
//! Reach rules follow TANGO (tango-home-scene.md §4.2): the robot reaches 2 m horizontally; an
//! object more than 1 m above the robot's base needs the stool (or the stick in hand, which
//! adds 1 m); picking allows 1.2 m. The robot's base teleports to a stand-off pose and has no
//! collider, so it never blocks or carries anything.

use serde::Serialize;

use super::action::{Action, ActionKind, Param};
use super::catalog::ObjectId;
use super::failure::Failure;
use super::world::{SETTLE_CAP, Scene};

mod apply_stick;
mod clean;
mod climb;
mod door;
mod move_pick;
mod place;
mod push;
mod reach;

pub use push::PUSH_ARRIVED;

/// Horizontal reach of the arm from the base, metres.
pub const REACH: f32 = 2.0;
/// How far above the base the robot reaches when moving to an object.
pub const MOVE_HEIGHT: f32 = 1.0;
/// How far above the base the robot reaches when picking.
pub const PICK_HEIGHT: f32 = 1.2;
/// Extra height the stick gives.
pub const STICK_BONUS: f32 = 1.0;
/// How far below the base the robot reaches (it stands on the stool).
pub const MAX_DEPTH: f32 = 0.7;
/// Height of a held object's centre above the base.
const GRIP_HEIGHT: f32 = 0.9;
/// The robot stays this far inside the house walls.
const ROBOT_BOUNDS: [f32; 4] = [-3.0, 3.0, -4.4, 4.4];
/// Inner face of the east wall: beyond it is outside.
pub const EAST_WALL: f32 = 3.4;
/// The most physics ticks one action simulates: two settles (a pick-and-place, an apply or a
/// stick settles after taking the object and again after releasing it). A push's motion and
/// its settle, and a door's swing and its settle, stay below it (checked where they are
/// defined), so every request's work is bounded by it.
pub const MAX_ACTION_TICKS: u32 = 2 * SETTLE_CAP;

/// What one step did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepOutcome {
    /// The action.
    pub action: Action,
    /// Ok, or why it failed (the world is then as it was).
    #[serde(serialize_with = "serialize_result")]
    pub result: Result<(), Failure>,
    /// Physics ticks the action took, settling included.
    pub ticks: u32,
    /// Objects that ended outside the world box.
    pub escaped: Vec<ObjectId>,
    /// Whether the world ended still (settling did not run into its cap).
    pub still: bool,
}

fn serialize_result<S: serde::Serializer>(
    r: &Result<(), Failure>,
    s: S,
) -> Result<S::Ok, S::Error> {
    match r {
        Ok(()) => s.serialize_none(),
        Err(f) => s.serialize_some(f.code()),
    }
}

impl Scene {
    /// Executes one action. A failed precondition leaves the world exactly as it was; so does
    /// a push that is blocked on its way (the world is rolled back).
    pub fn step(&mut self, action: &Action) -> StepOutcome {
        let ticks_before = self.state.ticks;
        self.settled = true;
        let result = action.static_check().and_then(|()| self.execute(action));
        self.state.actions += 1;
        let ticks = (self.state.ticks - ticks_before) as u32;
        StepOutcome {
            action: *action,
            result,
            ticks,
            escaped: self.escaped(),
            still: self.settled,
        }
    }

    fn execute(&mut self, a: &Action) -> Result<(), Failure> {
        let o = a.object;
        match (a.kind, a.second) {
            (ActionKind::MoveTo, _) => {
                self.check_move_to(o, self.position(o).z)?;
                self.move_to(o);
                Ok(())
            }
            (ActionKind::Pick, _) => {
                self.check_pick(o)?;
                self.take(o);
                Ok(())
            }
            (ActionKind::Drop, _) => self.drop_held(o),
            (ActionKind::PickNPlaceAonB, Param::Object(t)) => self.pick_and_place(o, t),
            (ActionKind::PushTo, Param::Object(t)) => self.push_to(o, t),
            (ActionKind::ClimbUp, _) => self.climb_up(o),
            (ActionKind::ClimbDown, _) => self.climb_down(o),
            (ActionKind::Clean, _) => self.clean(o),
            (ActionKind::ChangeState, Param::State(s)) => self.change_state(o, s),
            (ActionKind::Apply, Param::Object(p)) => self.apply(o, p),
            (ActionKind::Stick, Param::Object(_)) => self.stick(o),
            _ => unreachable!("static_check guarantees the signature"),
        }
    }
}
