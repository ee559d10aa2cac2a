//! clean: remove dirt with the held cleaning agent.

use crate::scene::catalog::{ObjectId, affordance::*};
use crate::scene::failure::Failure;
use crate::scene::world::Scene;

impl Scene {
    pub(super) fn clean(&mut self, dirt: ObjectId) -> Result<(), Failure> {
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
}
