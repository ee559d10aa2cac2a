//! changeState: open or close a door (its panel swings kinematically), switch the light.

use crate::scene::action::TargetState;
use crate::scene::catalog::{self, ObjectId};
use crate::scene::failure::Failure;
use crate::scene::world::{Scene, door_pose, door_spec};

/// Ticks a door takes to swing.
const DOOR_TICKS: u32 = 30;
const _: () = assert!(DOOR_TICKS + crate::scene::SETTLE_CAP <= super::MAX_ACTION_TICKS);

impl Scene {
    pub(super) fn change_state(&mut self, o: ObjectId, s: TargetState) -> Result<(), Failure> {
        if let Some(h) = self.state.held.filter(|&h| h != catalog::id("stick")) {
            return Err(Failure::HandFull(h));
        }
        let already = match s {
            TargetState::On => self.state.light_on,
            TargetState::Off => !self.state.light_on,
            TargetState::Open => self.is_closed(o) == Some(false),
            TargetState::Close => self.is_closed(o) == Some(true),
        };
        if already {
            return Err(Failure::AlreadyInState(o, s));
        }
        self.check_move_to(o, self.position(o).z)?;
        self.move_to(o);
        match s {
            TargetState::On | TargetState::Off => self.state.light_on = s == TargetState::On,
            TargetState::Open | TargetState::Close => self.swing_door(o, s == TargetState::Open),
        }
        Ok(())
    }

    /// Swings a door panel kinematically about its hinge; what it meets is pushed by physics,
    /// and a container's contents stay where they are.
    pub(super) fn swing_door(&mut self, o: ObjectId, open: bool) {
        let door = door_spec(o).expect("static_check: only doors open");
        let handle = self.bodies[o.index()].door.expect("doors have panels");
        self.wake_around(o);
        for i in 1..=DOOR_TICKS {
            let f = i as f32 / DOOR_TICKS as f32;
            let fraction = if open { f } else { 1.0 - f };
            self.physics.bodies[handle].set_next_kinematic_position(door_pose(&door, fraction));
            self.tick();
        }
        self.settle();
    }
}
