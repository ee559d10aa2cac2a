//! Why an action failed: one typed reason per way an action can fail. A failure is an outcome
//! of a step, not an error of the API; the world is left exactly as it was before the action.

use super::catalog::ObjectId;
use super::states::TargetState;

/// The typed reason an action failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Failure {
    /// The object cannot be picked, carried or pushed.
    #[error("{} is not movable", .0.name())]
    NotMovable(ObjectId),
    /// The target has no surface or interior to place things on.
    #[error("{} has no surface to place things on", .0.name())]
    NotASurface(ObjectId),
    /// The target's top is uneven (fruit, bottles): placing onto it is refused.
    #[error("{} has an uneven top; nothing can be placed on it", .0.name())]
    UnevenTop(ObjectId),
    /// Both parameters name the same object.
    #[error("an action cannot use {} on itself", .0.name())]
    SameObject(ObjectId),
    /// The object does not have that state (e.g. `changeState(apple, open)`).
    #[error("{} cannot be set to {}", .0.name(), .1.name())]
    InvalidState(ObjectId, TargetState),
    /// Only the stool can be climbed.
    #[error("{} cannot be climbed; only the stool can", .0.name())]
    NotClimbable(ObjectId),
    /// Only dirt can be cleaned.
    #[error("{} is not dirty and cannot be cleaned", .0.name())]
    NotCleanable(ObjectId),
    /// Only glue and tape can be applied.
    #[error("{} cannot be applied; use glue or tape", .0.name())]
    NotApplicable(ObjectId),
    /// Only paper takes glue or tape and sticks to a wall.
    #[error("{} is not stickable", .0.name())]
    NotStickable(ObjectId),
    /// Things can only be stuck to the walls.
    #[error("{} is not a wall", .0.name())]
    NotAWall(ObjectId),
    /// The target has no place to push towards (the floor and the walls are everywhere).
    #[error("{} is not a place to push towards", .0.name())]
    NoPushTarget(ObjectId),
    /// The gripper already holds something else.
    #[error("the hand is full: drop {} first", .0.name())]
    HandFull(ObjectId),
    /// The object is not in the gripper.
    #[error("{} is not held", .0.name())]
    NotHeld(ObjectId),
    /// The object is already in the gripper.
    #[error("{} is already held", .0.name())]
    AlreadyHeld(ObjectId),
    /// The object is out of reach from where the robot stands.
    #[error("{} is {distance:.2} m away, beyond the 2 m reach: move to it first", object.name())]
    TooFar {
        /// The object.
        object: ObjectId,
        /// Its horizontal distance from the robot.
        distance: f32,
    },
    /// The object is too high above the robot.
    #[error("{} is {height:.2} m above the robot: climb the stool or hold the stick", object.name())]
    TooHigh {
        /// The object.
        object: ObjectId,
        /// How far above the robot's base it is.
        height: f32,
    },
    /// The object is too far below the robot (it stands on the stool).
    #[error("{} is {depth:.2} m below the robot: climb down first", object.name())]
    TooLow {
        /// The object.
        object: ObjectId,
        /// How far below the robot's base it is.
        depth: f32,
    },
    /// The robot stands on the stool and the object is more than 2 m away.
    #[error("the robot is on the stool and {} is out of reach: climb down first", .0.name())]
    OnStool(ObjectId),
    /// The robot is standing on the object.
    #[error("the robot is standing on {}", .0.name())]
    StandingOnIt(ObjectId),
    /// climbDown needs the robot on the stool.
    #[error("the robot is not on the stool")]
    NotOnStool,
    /// climbUp while already up.
    #[error("the robot is already on the stool")]
    AlreadyOnStool,
    /// The stool must stand on the floor to be climbed.
    #[error("the stool is not standing on the floor")]
    StoolNotOnFloor,
    /// The object is inside, or the target is, a closed fridge or cupboard.
    #[error("{} is closed: open it first", .0.name())]
    ContainerClosed(ObjectId),
    /// The target is outside the house and the door is closed.
    #[error("{} is outside and the door is closed: open the door first", .0.name())]
    DoorClosed(ObjectId),
    /// The object does not fit on or in the target.
    #[error("{} does not fit on or in {}", object.name(), target.name())]
    TargetTooSmall {
        /// The object to place.
        object: ObjectId,
        /// The target.
        target: ObjectId,
    },
    /// Every spot on the target is taken.
    #[error("there is no free spot on or in {}", .0.name())]
    NoFreeSpot(ObjectId),
    /// Releasing the object here would put it inside something else.
    #[error("no room to release {} here (it would overlap {})", object.name(), blocked_by.name())]
    NoRoomToDrop {
        /// The held object.
        object: ObjectId,
        /// What it would overlap.
        blocked_by: ObjectId,
    },
    /// The target rests on or in the object, which must move first.
    #[error("{} rests on {}; move it first", target.name(), object.name())]
    TargetRestsOnObject {
        /// The object to move.
        object: ObjectId,
        /// The target resting on it.
        target: ObjectId,
    },
    /// The object already has the requested state.
    #[error("{} is already {}", .0.name(), .1.name())]
    AlreadyInState(ObjectId, TargetState),
    /// clean needs a mop, sponge or vacuum in the gripper.
    #[error("nothing to clean with: hold the mop, the sponge or the vacuum")]
    NoCleaner,
    /// The dirt was already cleaned.
    #[error("{} is already clean", .0.name())]
    AlreadyClean(ObjectId),
    /// Glue or tape was already applied.
    #[error("{} is already sticky", .0.name())]
    AlreadySticky(ObjectId),
    /// stick needs glue or tape applied first.
    #[error("{} is not sticky: apply glue or tape first", .0.name())]
    NotSticky(ObjectId),
    /// The paper is already on the wall.
    #[error("{} is already stuck to the wall", .0.name())]
    AlreadyStuck(ObjectId),
    /// A push stopped before reaching its target.
    #[error("{} was blocked by {} {short_by:.2} m short of {}", object.name(), blocked_by.map(|b| b.name()).unwrap_or("something"), target.name())]
    Blocked {
        /// The pushed object.
        object: ObjectId,
        /// The target it was pushed towards.
        target: ObjectId,
        /// What stopped it, when it touched one object.
        blocked_by: Option<ObjectId>,
        /// The horizontal gap left to the target.
        short_by: f32,
    },
}

impl Failure {
    /// The code of [`Failure::Blocked`], the failure planners look for (a push that another
    /// object stopped).
    pub const BLOCKED: &'static str = "blocked";

    /// A stable snake_case code for counting failures by reason (JSON keys, the wire).
    pub fn code(&self) -> &'static str {
        match self {
            Failure::NotMovable(_) => "not_movable",
            Failure::NotASurface(_) => "not_a_surface",
            Failure::UnevenTop(_) => "uneven_top",
            Failure::SameObject(_) => "same_object",
            Failure::InvalidState(..) => "invalid_state",
            Failure::NotClimbable(_) => "not_climbable",
            Failure::NotCleanable(_) => "not_cleanable",
            Failure::NotApplicable(_) => "not_applicable",
            Failure::NotStickable(_) => "not_stickable",
            Failure::NotAWall(_) => "not_a_wall",
            Failure::NoPushTarget(_) => "no_push_target",
            Failure::HandFull(_) => "hand_full",
            Failure::NotHeld(_) => "not_held",
            Failure::AlreadyHeld(_) => "already_held",
            Failure::TooFar { .. } => "too_far",
            Failure::TooHigh { .. } => "too_high",
            Failure::TooLow { .. } => "too_low",
            Failure::OnStool(_) => "on_stool",
            Failure::StandingOnIt(_) => "standing_on_it",
            Failure::NotOnStool => "not_on_stool",
            Failure::AlreadyOnStool => "already_on_stool",
            Failure::StoolNotOnFloor => "stool_not_on_floor",
            Failure::ContainerClosed(_) => "container_closed",
            Failure::DoorClosed(_) => "door_closed",
            Failure::TargetTooSmall { .. } => "target_too_small",
            Failure::NoFreeSpot(_) => "no_free_spot",
            Failure::NoRoomToDrop { .. } => "no_room_to_drop",
            Failure::TargetRestsOnObject { .. } => "target_rests_on_object",
            Failure::AlreadyInState(..) => "already_in_state",
            Failure::NoCleaner => "no_cleaner",
            Failure::AlreadyClean(_) => "already_clean",
            Failure::AlreadySticky(_) => "already_sticky",
            Failure::NotSticky(_) => "not_sticky",
            Failure::AlreadyStuck(_) => "already_stuck",
            Failure::Blocked { .. } => Failure::BLOCKED,
        }
    }

    /// Whether this failure follows from the object types alone, so that the action can never
    /// execute in any state (the action space filters these out).
    pub fn is_static(&self) -> bool {
        matches!(
            self,
            Failure::NotMovable(_)
                | Failure::NotASurface(_)
                | Failure::UnevenTop(_)
                | Failure::SameObject(_)
                | Failure::InvalidState(..)
                | Failure::NotClimbable(_)
                | Failure::NotCleanable(_)
                | Failure::NotApplicable(_)
                | Failure::NotStickable(_)
                | Failure::NotAWall(_)
                | Failure::NoPushTarget(_)
                | Failure::TargetTooSmall { .. }
        )
    }
}
