//! pushTo: push an object along its support until it is next to the target; a push that
//! stops gaining is blocked and rolled back.

use rapier3d::prelude::*;

use crate::scene::catalog::{self, ObjectId};
use crate::scene::failure::Failure;
use crate::scene::geometry::xy_gap;
use crate::scene::world::Scene;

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
const _: () = assert!(PUSH_CAP + crate::scene::SETTLE_CAP <= super::MAX_ACTION_TICKS);

impl Scene {
    pub(super) fn push_to(&mut self, o: ObjectId, t: ObjectId) -> Result<(), Failure> {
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
            speed = (speed + PUSH_ACCEL * crate::scene::world::TICK_SECONDS).min(PUSH_SPEED);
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
    pub(super) fn blocker(&self, o: ObjectId, goal: Vector) -> Option<ObjectId> {
        let own = self.aabb(o)?;
        let here = self.position(o);
        let supports = self.supports_of(o);
        ObjectId::all()
            .filter(|&x| x != o && !supports.contains(&x))
            .filter_map(|x| self.aabb(x).map(|b| (x, b)))
            .filter(|(_, b)| crate::scene::geometry::gap(&own, b) < 0.02)
            .filter(|(_, b)| {
                let c = b.center();
                (c.x - here.x) * (goal.x - here.x) + (c.y - here.y) * (goal.y - here.y) > 0.0
            })
            .min_by(|a, b| {
                crate::scene::geometry::gap(&own, &a.1)
                    .total_cmp(&crate::scene::geometry::gap(&own, &b.1))
            })
            .map(|(x, _)| x)
    }
}
