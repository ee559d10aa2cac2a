//! The 11 actions: their preconditions (checked before anything moves, so a failed action
//! changes nothing) and their effects, which physics carries out.
//!
//! Reach rules follow TANGO (tango-home-scene.md §4.2): the robot reaches 2 m horizontally; an
//! object more than 1 m above the robot's base needs the stool (or the stick in hand, which
//! adds 1 m); picking allows 1.2 m. The robot's base teleports to a stand-off pose and has no
//! collider, so it never blocks or carries anything.

use rapier3d::prelude::*;
use serde::Serialize;

use super::action::{Action, ActionKind, Param, TargetState};
use super::catalog::{self, ObjectId, affordance::*};
use super::failure::Failure;
use super::geometry::{SpotError, xy_gap};
use super::world::{RobotPose, Scene, door_pose, door_spec, yaw_rotation};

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
/// Pushing speed and acceleration (gentle enough that friction carries what rests on top).
const PUSH_SPEED: f32 = 3.0;
const PUSH_ACCEL: f32 = 6.0;
/// A push has arrived when the pushed object's footprint is this close to the target's.
pub const PUSH_ARRIVED: f32 = 0.05;
/// A push that gains less than this over [`PUSH_WINDOW`] ticks is blocked.
const PUSH_PROGRESS: f32 = 0.01;
const PUSH_WINDOW: u32 = 12;
/// At most this many ticks of pushing (5 s).
const PUSH_CAP: u32 = 300;
/// Ticks a door takes to swing.
const DOOR_TICKS: u32 = 30;
/// Where a stuck paper hangs: on the west wall's inner face (TANGO's stuck pose (-3, 3, 1)).
const STUCK_AT: [f32; 3] = [-3.389, 3.0, 1.0];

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

    fn holding_stick(&self) -> bool {
        self.state.held == Some(catalog::id("stick"))
    }

    fn planar_distance(&self, point: Vector) -> f32 {
        let r = self.state.robot.position;
        libm::hypotf(point.x - r[0], point.y - r[1])
    }

    /// The height rules of moveTo for a point at height `z` belonging to `o`.
    fn check_height(&self, o: ObjectId, z: f32, limit: f32) -> Result<(), Failure> {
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

    /// moveTo's preconditions for reaching `o` at height `z`.
    fn check_move_to(&self, o: ObjectId, z: f32) -> Result<(), Failure> {
        if self.state.on_stool && self.planar_distance(self.position(o)) > REACH {
            return Err(Failure::OnStool(o));
        }
        self.check_height(o, z, MOVE_HEIGHT)
    }

    /// Where the robot stands to work on `o`: `standoff` metres from it on the line from the
    /// robot, inside the house, facing it. On the stool the robot only turns.
    fn standoff_pose(&self, o: ObjectId, from: &RobotPose) -> RobotPose {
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

    fn move_to(&mut self, o: ObjectId) {
        let pose = self.standoff_pose(o, &self.state.robot);
        self.set_robot(pose);
    }

    /// Moves the base; a held object goes with the gripper.
    fn set_robot(&mut self, pose: RobotPose) {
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
    fn closed_enclosure_around(&self, o: ObjectId) -> Option<ObjectId> {
        let p = self.position(o);
        ["fridge", "cupboard"]
            .map(catalog::id)
            .into_iter()
            .find(|&e| e != o && self.is_closed(e) == Some(true) && self.point_inside(p, e))
    }

    /// Things outside the house are reached through the door only when it is open.
    fn check_through_door(&self, o: ObjectId) -> Result<(), Failure> {
        let outside = self.position(o).x > EAST_WALL;
        if outside && self.is_closed(catalog::id("door")) == Some(true) {
            return Err(Failure::DoorClosed(o));
        }
        Ok(())
    }

    /// What must hold to get `o` into the gripper, apart from distance and height.
    fn check_graspable(&self, o: ObjectId) -> Result<(), Failure> {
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

    fn check_pick(&self, o: ObjectId) -> Result<(), Failure> {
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

    /// moveTo plus the grasp conditions: what pickNplaceAonB, apply and stick need of the
    /// object they first pick (skipped when it is already held).
    fn check_fetch(&self, o: ObjectId) -> Result<(), Failure> {
        if self.state.held == Some(o) {
            return Ok(());
        }
        self.check_graspable(o)?;
        self.check_move_to(o, self.position(o).z)
    }

    /// Moves to `o` if it is not held, and takes it.
    fn fetch(&mut self, o: ObjectId) {
        if self.state.held != Some(o) {
            self.move_to(o);
            self.take(o);
        }
    }

    /// Takes `o` into the gripper: its body leaves the simulation and follows the gripper;
    /// what rested on it is woken and falls.
    fn take(&mut self, o: ObjectId) {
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
    fn release(&mut self, o: ObjectId, pose: Pose) {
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
    fn wake_around(&mut self, o: ObjectId) {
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

    fn drop_held(&mut self, o: ObjectId) -> Result<(), Failure> {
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

    fn pick_and_place(&mut self, o: ObjectId, t: ObjectId) -> Result<(), Failure> {
        self.check_fetch(o)?;
        if self.state.held == Some(t) {
            return Err(Failure::HandFull(t));
        }
        if self.supports_of(t).contains(&o) {
            return Err(Failure::TargetRestsOnObject {
                object: o,
                target: t,
            });
        }
        if self.state.on_stool && self.planar_distance(self.position(t)) > REACH {
            return Err(Failure::OnStool(t));
        }
        if self.is_closed(t) == Some(true) {
            return Err(Failure::ContainerClosed(t));
        }
        if let Some(e) = self.closed_enclosure_around(t) {
            return Err(Failure::ContainerClosed(e));
        }
        self.check_through_door(t)?;
        let reach = self.state.robot.position[2]
            + MOVE_HEIGHT
            + if self.holding_stick() {
                STICK_BONUS
            } else {
                0.0
            };
        let spot = self.free_spot(o, t, reach).map_err(|e| match e {
            SpotError::NoFreeSpot => Failure::NoFreeSpot(t),
            SpotError::OutOfReach => Failure::TooHigh {
                object: t,
                height: self.position(t).z - self.state.robot.position[2],
            },
        })?;
        self.fetch(o);
        self.move_to(t);
        self.release(o, spot);
        Ok(())
    }

    fn push_to(&mut self, o: ObjectId, t: ObjectId) -> Result<(), Failure> {
        if let Some(h) = self.state.held {
            return Err(Failure::HandFull(h));
        }
        if self.state.on_stool {
            return Err(Failure::OnStool(o));
        }
        if o == catalog::id("paper") && self.state.paper_stuck {
            return Err(Failure::AlreadyStuck(o));
        }
        if let Some(e) = self.closed_enclosure_around(o) {
            return Err(Failure::ContainerClosed(e));
        }
        self.check_through_door(o)?;
        self.check_move_to(o, self.position(o).z)?;
        let saved = self.clone();
        self.move_to(o);
        let body = self.main_body(o).expect("movable objects have bodies");
        let target_box = self.aabb(t).expect("push targets have bounds");
        let goal = self.position(t);
        let mut speed = 0.0f32;
        let mut last_distance = f32::INFINITY;
        let mut arrived = false;
        for tick in 0..PUSH_CAP {
            let here = self.position(o);
            let own = self.aabb(o).expect("pushed objects are enabled");
            if xy_gap(&own, &target_box) <= PUSH_ARRIVED {
                arrived = true;
                break;
            }
            let (dx, dy) = (goal.x - here.x, goal.y - here.y);
            let distance = libm::hypotf(dx, dy);
            if tick % PUSH_WINDOW == 0 {
                if last_distance - distance < PUSH_PROGRESS {
                    break;
                }
                last_distance = distance;
            }
            speed = (speed + PUSH_ACCEL * super::world::TICK_SECONDS).min(PUSH_SPEED);
            let b = &mut self.physics.bodies[body];
            let vz = b.linvel().z;
            b.set_linvel(
                Vector::new(dx / distance * speed, dy / distance * speed, vz),
                true,
            );
            self.tick();
        }
        let b = &mut self.physics.bodies[body];
        let vz = b.linvel().z;
        b.set_linvel(Vector::new(0.0, 0.0, vz), true);
        self.settle();
        let own = self.aabb(o).expect("pushed objects are enabled");
        let short_by = xy_gap(&own, &target_box);
        if !arrived && short_by > PUSH_ARRIVED {
            let blocked_by = self.blocker(o, goal);
            let (ticks, settled) = (self.state.ticks, self.settled);
            *self = saved;
            (self.state.ticks, self.settled) = (ticks, settled); // the simulated time was spent, even if rolled back
            return Err(Failure::Blocked {
                object: o,
                target: t,
                blocked_by,
                short_by,
            });
        }
        self.move_to(o);
        Ok(())
    }

    /// The object touching `o` on its side towards `goal`, if one is within 2 cm.
    fn blocker(&self, o: ObjectId, goal: Vector) -> Option<ObjectId> {
        let own = self.aabb(o)?;
        let here = self.position(o);
        let supports = self.supports_of(o);
        ObjectId::all()
            .filter(|&x| x != o && !supports.contains(&x))
            .filter_map(|x| self.aabb(x).map(|b| (x, b)))
            .filter(|(_, b)| super::geometry::gap(&own, b) < 0.02)
            .filter(|(_, b)| {
                let c = b.center();
                (c.x - here.x) * (goal.x - here.x) + (c.y - here.y) * (goal.y - here.y) > 0.0
            })
            .min_by(|a, b| {
                super::geometry::gap(&own, &a.1).total_cmp(&super::geometry::gap(&own, &b.1))
            })
            .map(|(x, _)| x)
    }

    fn climb_up(&mut self, stool: ObjectId) -> Result<(), Failure> {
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

    fn climb_down(&mut self, stool: ObjectId) -> Result<(), Failure> {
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

    fn clean(&mut self, dirt: ObjectId) -> Result<(), Failure> {
        if self.state.dirt_clean {
            return Err(Failure::AlreadyClean(dirt));
        }
        if !self.state.held.is_some_and(|h| h.has(CLEANING_AGENT)) {
            return Err(Failure::NoCleaner);
        }
        self.check_move_to(dirt, self.position(dirt).z)?;
        self.move_to(dirt);
        self.state.dirt_clean = true;
        Ok(())
    }

    fn change_state(&mut self, o: ObjectId, s: TargetState) -> Result<(), Failure> {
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
    fn swing_door(&mut self, o: ObjectId, open: bool) {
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

    fn apply(&mut self, a: ObjectId, p: ObjectId) -> Result<(), Failure> {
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

    fn stick(&mut self, p: ObjectId) -> Result<(), Failure> {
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
