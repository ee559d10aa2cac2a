//! apply and stick: glue or tape onto the paper, then the sticky paper onto the wall.

use rapier3d::prelude::*;

use crate::scene::catalog::{self, ObjectId};
use crate::scene::failure::Failure;
use crate::scene::world::{RobotPose, Scene};

/// Where a stuck paper hangs: on the west wall's inner face (TANGO's stuck pose (-3, 3, 1)).
const STUCK_AT: [f32; 3] = [-3.389, 3.0, 1.0];

impl Scene {
    pub(super) fn apply(&mut self, a: ObjectId, p: ObjectId) -> Result<(), Failure> {
        if self.state.paper_sticky {
            return Err(Failure::AlreadySticky(p));
        }
        self.check_fetch(a)?;
        if let Some(e) = self.closed_enclosure_around(p) {
            return Err(Failure::ContainerClosed(e));
        }
        // Where the robot will stand at the paper, and so where it lets go of the glue.
        let at_a = if self.state.held == Some(a) {
            self.state.robot
        } else {
            self.standoff_pose(a, &self.state.robot)
        };
        let at_p = self.standoff_pose(p, &at_a);
        let release = self.gripper_pose(a, &at_p);
        if let Some(blocked_by) = self.first_overlap(a, &release) {
            return Err(Failure::NoRoomToDrop {
                object: a,
                blocked_by,
            });
        }
        self.check_move_to(p, self.position(p).z)?;
        self.fetch(a);
        self.set_robot(at_p);
        self.release(a, release);
        self.state.paper_sticky = true;
        Ok(())
    }

    pub(super) fn stick(&mut self, p: ObjectId) -> Result<(), Failure> {
        if self.state.paper_stuck {
            return Err(Failure::AlreadyStuck(p));
        }
        if !self.state.paper_sticky {
            return Err(Failure::NotSticky(p));
        }
        if self.state.on_stool {
            return Err(Failure::OnStool(catalog::id("walls")));
        }
        self.check_fetch(p)?;
        let pose = Pose::from_parts(
            Vector::new(STUCK_AT[0], STUCK_AT[1], STUCK_AT[2]),
            Rotation::from_rotation_y(core::f32::consts::FRAC_PI_2),
        );
        if let Some(blocked_by) = self.first_overlap(p, &pose) {
            return Err(Failure::NoRoomToDrop {
                object: p,
                blocked_by,
            });
        }
        self.fetch(p);
        self.set_robot(RobotPose {
            position: [STUCK_AT[0] + 1.4, STUCK_AT[1], 0.0],
            yaw: core::f32::consts::PI,
        });
        let body = self.main_body(p).expect("paper has a body");
        self.physics.bodies[body].set_body_type(RigidBodyType::Fixed, false);
        self.state.paper_stuck = true;
        self.release(p, pose);
        Ok(())
    }
}
