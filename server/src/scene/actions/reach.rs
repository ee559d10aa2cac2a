//! The robot's reach and grip, which several actions share: the height rules, where the
//! robot stands to work on an object, the door to the outside, and taking an object into the
//! gripper or releasing it.

use rapier3d::prelude::*;

use super::*;
use crate::scene::catalog::{self, ObjectId};
use crate::scene::failure::Failure;
use crate::scene::world::{RobotPose, Scene, yaw_rotation};

impl Scene {
    pub(super) fn holding_stick(&self) -> bool {
        self.state.held == Some(catalog::id("stick"))
    }

    pub(super) fn planar_distance(&self, point: Vector) -> f32 {
        let r = self.state.robot.position;
        libm::hypotf(point.x - r[0], point.y - r[1])
    }

    /// The height rules of moveTo for a point at height `z` belonging to `o`.
    pub(super) fn check_height(&self, o: ObjectId, z: f32, limit: f32) -> Result<(), Failure> {
        let dz = z - self.state.robot.position[2];
        let limit = limit
            + if self.holding_stick() {
                STICK_BONUS
            } else {
                0.0
            };
        if dz > limit {
            return Err(Failure::TooHigh {
                object: o,
                height: dz,
            });
        }
        if dz < -MAX_DEPTH {
            return Err(Failure::TooLow {
                object: o,
                depth: -dz,
            });
        }
        Ok(())
    }

    /// Where the robot stands to work on `o`: `standoff` metres from it on the line from the
    /// robot, inside the house, facing it. On the stool the robot only turns.
    pub(super) fn standoff_pose(&self, o: ObjectId, from: &RobotPose) -> RobotPose {
        let target = self.position(o);
        let mut position = from.position;
        if !self.state.on_stool {
            let (dx, dy) = (from.position[0] - target.x, from.position[1] - target.y);
            let len = libm::hypotf(dx, dy);
            let (ux, uy) = if len > 1e-3 {
                (dx / len, dy / len)
            } else {
                (-1.0, 0.0)
            };
            let d = o.spec().standoff;
            position[0] = (target.x + ux * d).clamp(ROBOT_BOUNDS[0], ROBOT_BOUNDS[1]);
            position[1] = (target.y + uy * d).clamp(ROBOT_BOUNDS[2], ROBOT_BOUNDS[3]);
        }
        let yaw = libm::atan2f(target.y - position[1], target.x - position[0]);
        RobotPose { position, yaw }
    }

    /// Moves the base; a held object goes with the gripper.
    pub(super) fn set_robot(&mut self, pose: RobotPose) {
        self.state.robot = pose;
        if let Some(h) = self.state.held {
            let grip = self.gripper_pose(h, &pose);
            let body = self.main_body(h).expect("held objects have bodies");
            self.physics.bodies[body].set_position(grip, false);
        }
    }

    /// Where a held object is: ahead of the base, clear of it, its centre 0.9 m up.
    pub(crate) fn gripper_pose(&self, o: ObjectId, robot: &RobotPose) -> Pose {
        let half = o.spec().half_extents();
        let ahead = 0.5 + half[0].max(half[1]);
        let (s, c) = (libm::sinf(robot.yaw), libm::cosf(robot.yaw));
        let p = robot.position;
        let z = p[2] + GRIP_HEIGHT.max(half[2] + 0.3);
        Pose::from_parts(
            Vector::new(p[0] + c * ahead, p[1] + s * ahead, z),
            yaw_rotation(robot.yaw),
        )
    }

    /// The closed fridge or cupboard whose interior holds `o`'s centre, if any.
    pub(super) fn closed_enclosure_around(&self, o: ObjectId) -> Option<ObjectId> {
        let p = self.position(o);
        ["fridge", "cupboard"]
            .map(catalog::id)
            .into_iter()
            .find(|&e| e != o && self.is_closed(e) == Some(true) && self.point_inside(p, e))
    }

    /// Things outside the house are reached through the door only when it is open.
    pub(super) fn check_through_door(&self, o: ObjectId) -> Result<(), Failure> {
        let outside = self.position(o).x > EAST_WALL;
        if outside && self.is_closed(catalog::id("door")) == Some(true) {
            return Err(Failure::DoorClosed(o));
        }
        Ok(())
    }

    /// What must hold to get `o` into the gripper, apart from distance and height.
    pub(super) fn check_graspable(&self, o: ObjectId) -> Result<(), Failure> {
        match self.state.held {
            Some(h) if h == o => return Err(Failure::AlreadyHeld(o)),
            Some(h) => return Err(Failure::HandFull(h)),
            None => {}
        }
        if self.state.on_stool && o == catalog::id("stool") {
            return Err(Failure::StandingOnIt(o));
        }
        if let Some(e) = self.closed_enclosure_around(o) {
            return Err(Failure::ContainerClosed(e));
        }
        self.check_through_door(o)
    }

    /// moveTo plus the grasp conditions: what pickNplaceAonB, apply and stick need of the
    /// object they first pick (skipped when it is already held).
    pub(super) fn check_fetch(&self, o: ObjectId) -> Result<(), Failure> {
        if self.state.held == Some(o) {
            return Ok(());
        }
        self.check_graspable(o)?;
        self.check_move_to(o, self.position(o).z)
    }

    /// Moves to `o` if it is not held, and takes it.
    pub(super) fn fetch(&mut self, o: ObjectId) {
        if self.state.held != Some(o) {
            self.move_to(o);
            self.take(o);
        }
    }

    /// Takes `o` into the gripper: its body leaves the simulation and follows the gripper;
    /// what rested on it is woken and falls.
    pub(super) fn take(&mut self, o: ObjectId) {
        self.wake_around(o);
        let body = self.main_body(o).expect("movable objects have bodies");
        if o == catalog::id("paper") && self.state.paper_stuck {
            self.state.paper_stuck = false;
            self.physics.bodies[body].set_body_type(RigidBodyType::Dynamic, true);
        }
        let grip = self.gripper_pose(o, &self.state.robot);
        let b = &mut self.physics.bodies[body];
        b.set_enabled(false);
        b.set_position(grip, false);
        self.state.held = Some(o);
        self.settle();
    }

    /// Puts the held `o` back into the simulation at `pose`, at rest, and settles.
    pub(super) fn release(&mut self, o: ObjectId, pose: Pose) {
        let body = self.main_body(o).expect("movable objects have bodies");
        let b = &mut self.physics.bodies[body];
        b.set_position(pose, false);
        b.set_linvel(Vector::ZERO, false);
        b.set_angvel(Vector::ZERO, false);
        b.set_enabled(true);
        b.wake_up(true);
        self.state.held = None;
        self.settle();
    }

    /// Wakes every body whose AABB comes within 5 cm of `o`'s, so that nothing keeps resting on
    /// a body that is taken away or moved.
    pub(super) fn wake_around(&mut self, o: ObjectId) {
        let Some(aabb) = self.aabb(o) else { return };
        let probe = aabb.loosened(0.05);
        let bodies: Vec<RigidBodyHandle> = self
            .physics
            .intersect_aabb_conservative(probe, QueryFilter::only_dynamic())
            .filter_map(|(_, c)| c.parent())
            .collect();
        for h in bodies {
            self.physics.bodies[h].wake_up(true);
        }
    }
}
