//! moveTo, pick and drop: the robot drives to an object, takes it, lets it go.

use super::*;
use crate::scene::catalog::ObjectId;
use crate::scene::failure::Failure;
use crate::scene::world::Scene;

impl Scene {
    /// moveTo's preconditions for reaching `o` at height `z`.
    pub(super) fn check_move_to(&self, o: ObjectId, z: f32) -> Result<(), Failure> {
        if self.state.on_stool && self.planar_distance(self.position(o)) > REACH {
            return Err(Failure::OnStool(o));
        }
        self.check_height(o, z, MOVE_HEIGHT)
    }

    pub(super) fn move_to(&mut self, o: ObjectId) {
        let pose = self.standoff_pose(o, &self.state.robot);
        self.set_robot(pose);
    }

    pub(super) fn check_pick(&self, o: ObjectId) -> Result<(), Failure> {
        self.check_graspable(o)?;
        let p = self.position(o);
        let distance = self.planar_distance(p);
        if distance > REACH {
            return Err(Failure::TooFar {
                object: o,
                distance,
            });
        }
        self.check_height(o, p.z, PICK_HEIGHT)
    }

    pub(super) fn drop_held(&mut self, o: ObjectId) -> Result<(), Failure> {
        if self.state.held != Some(o) {
            return Err(Failure::NotHeld(o));
        }
        let pose = self.gripper_pose(o, &self.state.robot);
        if let Some(blocked_by) = self.first_overlap(o, &pose) {
            return Err(Failure::NoRoomToDrop {
                object: o,
                blocked_by,
            });
        }
        self.release(o, pose);
        Ok(())
    }
}
