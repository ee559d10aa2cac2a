//! climbUp and climbDown: onto the stool and off it.

use super::*;
use crate::scene::catalog::{self, ObjectId};
use crate::scene::failure::Failure;
use crate::scene::world::{RobotPose, Scene};

impl Scene {
    pub(super) fn climb_up(&mut self, stool: ObjectId) -> Result<(), Failure> {
        if self.state.on_stool {
            return Err(Failure::AlreadyOnStool);
        }
        if self.state.held == Some(stool) {
            return Err(Failure::HandFull(stool));
        }
        if self.supports_of(stool) != [catalog::id("floor")] {
            return Err(Failure::StoolNotOnFloor);
        }
        let p = self.position(stool);
        let top = p.z + stool.spec().half_extents()[2];
        let yaw = self.state.robot.yaw;
        self.set_robot(RobotPose {
            position: [p.x, p.y, top],
            yaw,
        });
        self.state.on_stool = true;
        Ok(())
    }

    pub(super) fn climb_down(&mut self, stool: ObjectId) -> Result<(), Failure> {
        if !self.state.on_stool {
            return Err(Failure::NotOnStool);
        }
        // TANGO steps 1.7 m off the stool towards the middle of the room.
        let p = self.position(stool);
        let y = if p.y < 0.0 { p.y + 1.7 } else { p.y - 1.7 };
        let yaw = libm::atan2f(p.y - y, 0.0);
        self.state.on_stool = false;
        self.set_robot(RobotPose {
            position: [p.x.clamp(ROBOT_BOUNDS[0], ROBOT_BOUNDS[1]), y, 0.0],
            yaw,
        });
        Ok(())
    }
}
