//! One instance of the house: the Rapier world, the symbolic state physics has nothing to say
//! about, and the stepping loop that runs the world until it is still.

use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::catalog::{BodyKind, DoorSpec, OBJECTS, ObjectId, ROBOT_START};
use super::rng::SceneRng;
use super::shapes::{door_shape, object_parts};

/// Physics tick: Rapier's default 60 Hz.
pub const TICK_SECONDS: f32 = 1.0 / 60.0;
/// The world counts as still when no awake body moved more than this over a window...
pub const STILL_DISPLACEMENT: f32 = 0.0005;
/// ... and no awake body turned more than this (radians) over the window.
pub const STILL_ROTATION: f32 = 0.002;
/// The window, in ticks.
pub const STILL_WINDOW: u32 = 5;
/// At most this many ticks are spent settling after one action (10 simulated seconds).
pub const SETTLE_CAP: u32 = 600;
/// Objects are expected inside this box; one that leaves it is reported.
pub const WORLD_MIN: [f32; 3] = [-3.6, -5.1, -0.5];
/// Upper corner of the world box.
pub const WORLD_MAX: [f32; 3] = [5.6, 5.1, 3.0];
/// Gravity as in TANGO.
pub const GRAVITY: f32 = -10.0;

/// The robot's base pose. The base is kinematic and has no collider (TANGO's base ignores
/// collisions too), so it never pushes objects or stops them falling.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotPose {
    /// Position of the base (z is 0 on the floor, the stool's top when on the stool).
    pub position: [f32; 3],
    /// Heading about z, radians, 0 = facing +x.
    pub yaw: f32,
}

/// The state physics has nothing to say about (design.md §3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SymbolicState {
    /// Where the robot stands.
    pub robot: RobotPose,
    /// The robot stands on the stool.
    pub on_stool: bool,
    /// What the gripper holds.
    pub held: Option<ObjectId>,
    /// The light is on (it starts on).
    pub light_on: bool,
    /// The dirt was cleaned.
    pub dirt_clean: bool,
    /// Glue or tape was applied to the paper.
    pub paper_sticky: bool,
    /// The paper is stuck to the wall.
    pub paper_stuck: bool,
    /// The seed of the last reset.
    pub seed: u64,
    /// The instance's random number generator.
    pub rng: SceneRng,
    /// Actions executed since the last reset (failed ones included).
    pub actions: u64,
    /// Physics ticks simulated since the last reset.
    pub ticks: u64,
}

/// The Rapier bodies of one object.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectBodies {
    /// The object's body (its shell, for enclosures); none for the dirt.
    pub main: Option<RigidBodyHandle>,
    /// The kinematic door panel of the door, the fridge and the cupboard.
    pub door: Option<RigidBodyHandle>,
}

/// One house instance.
pub struct Scene {
    pub(crate) physics: PhysicsWorld,
    pub(crate) bodies: Vec<ObjectBodies>,
    pub(crate) state: SymbolicState,
    /// Whether every settle since the last step began ended still (not at the cap). Scratch,
    /// not part of a snapshot.
    pub(crate) settled: bool,
}

impl Clone for Scene {
    /// An in-memory copy that steps bit-identically to the original. Rapier's pipelines hold
    /// only scratch space, so the copy gets fresh ones (see env-server-anchors.md §4.2).
    fn clone(&self) -> Scene {
        let p = &self.physics;
        let physics = PhysicsWorld {
            gravity: p.gravity,
            integration_parameters: p.integration_parameters,
            physics_pipeline: PhysicsPipeline::new(),
            collision_pipeline: CollisionPipeline::new(),
            islands: p.islands.clone(),
            broad_phase: p.broad_phase.clone(),
            narrow_phase: p.narrow_phase.clone(),
            bodies: p.bodies.clone(),
            colliders: p.colliders.clone(),
            impulse_joints: p.impulse_joints.clone(),
            multibody_joints: p.multibody_joints.clone(),
            soft_bodies: p.soft_bodies.clone(),
            ccd_solver: CCDSolver::new(),
        };
        Scene {
            physics,
            bodies: self.bodies.clone(),
            state: self.state.clone(),
            settled: self.settled,
        }
    }
}

/// Sets the house's gravity and solver settings. A reset uses them, and so does a restore, so
/// that no snapshot brings its own (a snapshot of this house holds exactly these anyway).
pub(crate) fn set_house_parameters(physics: &mut PhysicsWorld) {
    physics.gravity = Vector::new(0.0, 0.0, GRAVITY);
    physics.integration_parameters = IntegrationParameters {
        dt: TICK_SECONDS,
        // Rapier reuses a contact pair's manifold while the two colliders moved less than this
        // relative to each other since its last full update (default 5 cm). At 5 cm an object
        // whose support was pushed a few centimetres away stayed up on the stale manifold, in
        // the air: 104 object-states resting on nothing over four walks of 1500 actions,
        // against 1 (a tray wedged between two walls) at 2 mm, for about 15 % fewer settled
        // actions per second (see the support test and README's *Benchmarks*).
        normalized_contact_recycle_distance: 0.002,
        ..IntegrationParameters::default()
    };
}

impl Scene {
    /// A fresh house, reset with `seed`.
    pub fn new(seed: u64) -> Scene {
        let mut scene = Scene {
            physics: PhysicsWorld::new(),
            bodies: Vec::new(),
            state: initial_state(seed),
            settled: true,
        };
        scene.reset(seed);
        scene
    }

    /// Rebuilds the world-0 layout, adds the seeded spawn noise and lets it settle. The same
    /// seed gives the same world, bit for bit. Returns the ticks spent settling.
    pub fn reset(&mut self, seed: u64) -> u32 {
        let mut state = initial_state(seed);
        let mut physics = PhysicsWorld::new();
        set_house_parameters(&mut physics);
        let positions = super::spawn::noisy_positions(&mut state.rng);
        let bodies = OBJECTS
            .iter()
            .zip(positions)
            .enumerate()
            .map(|(i, (spec, position))| {
                insert_object(
                    &mut physics,
                    ObjectId::from_index(i).expect("a table index"),
                    spec.body,
                    position,
                )
            })
            .collect();
        *self = Scene {
            physics,
            bodies,
            state,
            settled: true,
        };
        let ticks = self.settle();
        self.state.ticks = 0;
        ticks
    }

    /// The symbolic part of the state.
    pub fn state(&self) -> &SymbolicState {
        &self.state
    }

    /// The Rapier world, for read-only queries.
    pub fn physics(&self) -> &PhysicsWorld {
        &self.physics
    }

    /// The current pose of an object: its body's, or for the dirt its catalog pose.
    pub fn pose(&self, o: ObjectId) -> Pose {
        match self.bodies[o.index()].main.or(self.bodies[o.index()].door) {
            Some(h) => *self.physics.bodies[h].position(),
            None => Pose::from_translation(vec3(o.spec().position)),
        }
    }

    /// The current position of an object's origin.
    pub fn position(&self, o: ObjectId) -> Vector {
        self.pose(o).translation
    }

    /// The handle of the object's main body.
    pub(crate) fn main_body(&self, o: ObjectId) -> Option<RigidBodyHandle> {
        self.bodies[o.index()].main
    }

    /// Whether the door of a door, fridge or cupboard is at its closed pose (1 cm, 0.01 rad).
    pub fn is_closed(&self, o: ObjectId) -> Option<bool> {
        let door = door_spec(o)?;
        let h = self.bodies[o.index()].door?;
        let pose = self.physics.bodies[h].position();
        let closed = door_pose(&door, 0.0);
        let moved = (pose.translation - closed.translation).length();
        let turned = pose.rotation.angle_between(closed.rotation);
        Some(moved < 0.01 && turned < 0.01)
    }

    /// Steps the world once.
    pub(crate) fn tick(&mut self) {
        self.physics.step();
        self.state.ticks += 1;
    }

    /// Steps until every awake dynamic body is still over a window of ticks (or all sleep),
    /// at most [`SETTLE_CAP`] ticks. Returns the ticks used.
    pub(crate) fn settle(&mut self) -> u32 {
        let mut ticks = 0;
        let mut before = self.awake_poses();
        while !before.is_empty() && ticks < SETTLE_CAP {
            for _ in 0..STILL_WINDOW {
                self.tick();
            }
            ticks += STILL_WINDOW;
            let now = self.awake_poses();
            let still = now
                .iter()
                .all(|(h, pose)| match before.iter().find(|(b, _)| b == h) {
                    Some((_, old)) => {
                        (pose.translation - old.translation).length() < STILL_DISPLACEMENT
                            && pose.rotation.angle_between(old.rotation) < STILL_ROTATION
                    }
                    None => false,
                });
            if still {
                return ticks;
            }
            before = now;
        }
        self.settled &= before.is_empty();
        ticks
    }

    fn awake_poses(&self) -> Vec<(RigidBodyHandle, Pose)> {
        self.physics
            .bodies
            .iter()
            .filter(|(_, b)| b.is_dynamic() && b.is_enabled() && !b.is_sleeping())
            .map(|(h, b)| (h, *b.position()))
            .collect()
    }

    /// Wakes every body and steps once: the benchmark's baseline cost of a physics tick.
    #[doc(hidden)]
    pub fn bench_tick_all_awake(&mut self) {
        self.physics.wake_up_all(true);
        self.physics.step();
    }

    /// Objects whose origin is outside the world box, or not finite.
    pub fn escaped(&self) -> Vec<ObjectId> {
        ObjectId::all()
            .filter(|&o| {
                let p = self.position(o);
                !p.is_finite() || (0..3).any(|k| p[k] < WORLD_MIN[k] || p[k] > WORLD_MAX[k])
            })
            .collect()
    }
}

fn initial_state(seed: u64) -> SymbolicState {
    SymbolicState {
        robot: RobotPose {
            position: ROBOT_START,
            yaw: 0.0,
        },
        on_stool: false,
        held: None,
        light_on: true,
        dirt_clean: false,
        paper_sticky: false,
        paper_stuck: false,
        seed,
        rng: SceneRng::new(seed),
        actions: 0,
        ticks: 0,
    }
}

/// Converts a catalog triple.
pub(crate) fn vec3(v: [f32; 3]) -> Vector {
    Vector::new(v[0], v[1], v[2])
}

/// A rotation about z.
pub(crate) fn yaw_rotation(yaw: f32) -> Rotation {
    Rotation::from_rotation_z(yaw)
}

/// The door spec of a door, fridge or cupboard.
pub(crate) fn door_spec(o: ObjectId) -> Option<DoorSpec> {
    match o.spec().body {
        BodyKind::Door(d) | BodyKind::Enclosure(d) => Some(d),
        _ => None,
    }
}

/// The panel's pose after turning `fraction` (0 = closed, 1 = open) of the way about its hinge.
pub(crate) fn door_pose(door: &DoorSpec, fraction: f32) -> Pose {
    let angle = door.open_yaw * fraction;
    let hinge = Vector::new(door.hinge[0], door.hinge[1], door.closed_centre[2]);
    let arm = vec3(door.closed_centre) - hinge;
    let rotation = yaw_rotation(angle);
    Pose::from_parts(hinge + rotation * arm, rotation)
}

fn insert_object(
    physics: &mut PhysicsWorld,
    o: ObjectId,
    kind: BodyKind,
    position: Vector,
) -> ObjectBodies {
    let spec = o.spec();
    let tag = o.index() as u128;
    let mut bodies = ObjectBodies {
        main: None,
        door: None,
    };
    let builder = match kind {
        BodyKind::Ghost | BodyKind::Door(_) => None,
        BodyKind::Fixed | BodyKind::Enclosure(_) => Some(RigidBodyBuilder::fixed()),
        BodyKind::Dynamic => {
            // Rapier has no rolling resistance: angular damping stands in for it, so a pushed
            // apple stops rolling within seconds instead of crossing the house.
            // CCD only for the thin objects that could tunnel through a 2 cm plate in one tick.
            let thin = spec.half_extents().iter().any(|&h| h < 0.03);
            let b = RigidBodyBuilder::dynamic()
                .ccd_enabled(thin)
                .angular_damping(3.0)
                .linear_damping(0.1);
            Some(if spec.upright { b.lock_rotations() } else { b })
        }
    };
    if let Some(builder) = builder {
        let handle = physics
            .bodies
            .insert(builder.translation(position).user_data(tag).build());
        let parts = object_parts(o);
        let volume: f32 = parts
            .iter()
            .map(|(_, s)| s.mass_properties(1.0).mass())
            .sum();
        for (local, shape) in parts {
            let collider = ColliderBuilder::new(shape.clone())
                .position(*local)
                .density(if kind == BodyKind::Dynamic {
                    spec.mass / volume
                } else {
                    1.0
                })
                .friction(0.7)
                .user_data(tag);
            physics
                .colliders
                .insert_with_parent(collider, handle, &mut physics.bodies);
        }
        bodies.main = Some(handle);
    }
    if let BodyKind::Door(door) | BodyKind::Enclosure(door) = kind {
        let body = RigidBodyBuilder::kinematic_position_based()
            .pose(door_pose(&door, 0.0))
            .user_data(tag)
            .build();
        let handle = physics.bodies.insert(body);
        let (local, shape) = door_shape(&door);
        physics.colliders.insert_with_parent(
            ColliderBuilder::new(shape)
                .position(local)
                .friction(0.7)
                .user_data(tag),
            handle,
            &mut physics.bodies,
        );
        if matches!(kind, BodyKind::Door(_)) {
            bodies.main = Some(handle);
        }
        bodies.door = Some(handle);
    }
    bodies
}
