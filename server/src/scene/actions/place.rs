//! pickNplaceAonB: pick an object (unless held) and place it on or in the target.

use super::*;
use crate::scene::catalog::ObjectId;
use crate::scene::failure::Failure;
use crate::scene::geometry::SpotError;
use crate::scene::world::Scene;

impl Scene {
    pub(super) fn pick_and_place(&mut self, o: ObjectId, t: ObjectId) -> Result<(), Failure> {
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
}
