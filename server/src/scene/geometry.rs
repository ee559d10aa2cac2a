//! Geometric questions about the current world, answered with Rapier's query pipeline and
//! parry's shapes: object bounds and gaps, overlaps at a hypothetical pose, free spots for
//! placing, what an object rests on, and whether a point is inside a container.

use rapier3d::parry::bounding_volume::{Aabb, BoundingVolume};
use rapier3d::prelude::*;

use super::catalog::{ObjectId, Region};
use super::shapes::object_parts;
use super::world::{Scene, yaw_rotation};

/// Grid step of the free-spot search, metres.
const SPOT_STEP: f32 = 0.05;
/// A placed object is released this far above the surface and falls onto it.
pub const RELEASE_HEIGHT: f32 = 0.005;
/// How far apart two parts may be and still be in contact, when asking what an object rests
/// on. Measured over random walks (the `supports_by_contacts` example), parts at rest on
/// another overlap by 0 to 3 mm, and the nearest that do not touch are 12 mm apart (an object
/// on a tray, over the floor under the tray).
pub const SUPPORT_GAP: f32 = 0.006;

impl Scene {
    /// The AABB of an object's enabled colliders (both bodies of an enclosure); for the dirt,
    /// its stain. `None` for nothing enabled (a held object).
    pub fn aabb(&self, o: ObjectId) -> Option<Aabb> {
        let bodies = self.bodies[o.index()];
        let mut result: Option<Aabb> = None;
        for h in [bodies.main, bodies.door].into_iter().flatten() {
            let body = &self.physics.bodies[h];
            if !body.is_enabled() {
                continue;
            }
            for &c in body.colliders() {
                let aabb = self.physics.colliders[c].compute_aabb();
                result = Some(result.map_or(aabb, |r| r.merged(&aabb)));
            }
        }
        if bodies.main.is_none() && bodies.door.is_none() {
            let half = o.spec().half_extents();
            let p = self.position(o);
            let h = Vector::new(half[0], half[1], half[2]);
            result = Some(Aabb::new(p - h, p + h));
        }
        result
    }

    /// The first object whose colliders would overlap `o`'s parts placed at `pose`, ignoring
    /// `o` itself and disabled colliders.
    pub(crate) fn first_overlap(&self, o: ObjectId, pose: &Pose) -> Option<ObjectId> {
        let skip = o.index() as u128;
        let keep = move |_: ColliderHandle, c: &Collider| c.is_enabled() && c.user_data != skip;
        let filter = QueryFilter::default().predicate(&keep);
        object_parts(o).iter().find_map(|(local, shape)| {
            let at = *pose * *local;
            self.physics
                .intersect_shape(at, shape.as_ref(), filter)
                .find_map(|(_, c)| ObjectId::from_index(c.user_data as usize))
        })
    }

    /// A free spot for `o` on or in `t`: the first grid point, nearest the region centre first,
    /// where `o` released just above the surface touches nothing. Regions are tried in catalog
    /// order; `max_surface_z` excludes regions out of the robot's reach.
    pub(crate) fn free_spot(
        &self,
        o: ObjectId,
        t: ObjectId,
        max_surface_z: f32,
    ) -> Result<Pose, SpotError> {
        let t_pose = self.pose(t);
        if (t_pose.rotation * Vector::Z).z < 0.95 {
            return Err(SpotError::NoFreeSpot); // the surface is not level (a tilted or stuck paper)
        }
        let half = o.spec().half_extents();
        let mut reachable = false;
        for region in t.spec().supports {
            let surface =
                t_pose * Vector::new(region.centre[0], region.centre[1], region.centre[2]);
            if surface.z > max_surface_z {
                continue;
            }
            reachable = true;
            if 2.0 * half[2] > region.clearance {
                continue;
            }
            for turned in [false, true] {
                let (hx, hy) = if turned {
                    (half[1], half[0])
                } else {
                    (half[0], half[1])
                };
                if let Some(pose) = self.spot_in_region(o, &t_pose, region, hx, hy, half[2], turned)
                {
                    return Ok(pose);
                }
            }
        }
        Err(if reachable {
            SpotError::NoFreeSpot
        } else {
            SpotError::OutOfReach
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn spot_in_region(
        &self,
        o: ObjectId,
        t_pose: &Pose,
        region: &Region,
        hx: f32,
        hy: f32,
        hz: f32,
        turned: bool,
    ) -> Option<Pose> {
        let (ax, ay) = (region.half[0] - hx, region.half[1] - hy);
        if ax < 0.0 || ay < 0.0 {
            return None;
        }
        let grid = |a: f32| -> Vec<f32> {
            let n = (a / SPOT_STEP) as i32;
            let mut v: Vec<f32> = (-n..=n).map(|i| i as f32 * SPOT_STEP).collect();
            v.sort_by(|p, q| p.abs().total_cmp(&q.abs()));
            v
        };
        let (xs, ys) = (grid(ax), grid(ay));
        let mut offsets: Vec<(f32, f32)> = xs
            .iter()
            .flat_map(|&x| ys.iter().map(move |&y| (x, y)))
            .collect();
        offsets.sort_by(|p, q| (p.0 * p.0 + p.1 * p.1).total_cmp(&(q.0 * q.0 + q.1 * q.1)));
        let yaw = if turned {
            core::f32::consts::FRAC_PI_2
        } else {
            0.0
        };
        let rotation = t_pose.rotation * yaw_rotation(yaw);
        offsets.into_iter().find_map(|(dx, dy)| {
            let local = Vector::new(
                region.centre[0] + dx,
                region.centre[1] + dy,
                region.centre[2] + hz + RELEASE_HEIGHT,
            );
            let pose = Pose::from_parts(*t_pose * local, rotation);
            self.first_overlap(o, &pose).is_none().then_some(pose)
        })
    }

    /// What `o` rests on: the objects one of whose parts touches one of `o`'s from below, by
    /// parry's exact contact query on the current poses: within [`SUPPORT_GAP`], and either the
    /// contact normal from `o` within 45° of straight down or the other part's top level with
    /// the bottom of `o`'s part (within the same gap). Empty for held objects.
    ///
    /// Before 2026-12-17 this was a thin probe under the middle of the object's bounding box,
    /// which also caught what lay on the floor between a chair's legs (`chair On cube_gray`)
    /// or beside a rod lying diagonally. Not Rapier's own contact manifolds either: a sleeping
    /// body keeps those of its last awake update (distances of 12 mm for a cube at rest on the
    /// floor), and an object on a thin tray has manifolds with the floor under the tray within
    /// the 2 cm prediction distance (`cargo run --release -p tal-server --example
    /// supports_by_contacts` counts how often they disagree with this answer).
    pub fn supports_of(&self, o: ObjectId) -> Vec<ObjectId> {
        let Some(body) = self.main_body(o) else {
            return Vec::new();
        };
        let body = &self.physics.bodies[body];
        if !body.is_enabled() {
            return Vec::new();
        }
        let skip = o.index() as u128;
        let keep = move |_: ColliderHandle, c: &Collider| c.is_enabled() && c.user_data != skip;
        let mut found: Vec<ObjectId> = Vec::new();
        for &handle in body.colliders() {
            let part = &self.physics.colliders[handle];
            let own = part.compute_aabb();
            let (near, bottom) = (own.loosened(SUPPORT_GAP), own.mins.z);
            for (_, other) in self
                .physics
                .intersect_aabb_conservative(near, QueryFilter::default().predicate(&keep))
            {
                let touch = rapier3d::parry::query::contact(
                    part.position(),
                    part.shape(),
                    other.position(),
                    other.shape(),
                    SUPPORT_GAP,
                );
                let Ok(Some(touch)) = touch else { continue };
                // Under it: the contact normal points down, or (an edge resting on an edge,
                // whose normal parry may give sideways) the other part's top is level with
                // this part's bottom.
                let level = (other.compute_aabb().maxs.z - bottom).abs() <= SUPPORT_GAP;
                if touch.normal1.z < -core::f32::consts::FRAC_1_SQRT_2 || level {
                    found.extend(ObjectId::from_index(other.user_data as usize));
                }
            }
        }
        found.sort();
        found.dedup();
        found
    }

    /// What Rapier's solver says `o` rests on: the objects with a contact manifold whose normal
    /// points up into `o` (within 45° of vertical) and that has a point nearer than `max_dist`.
    /// A cross-check for [`Scene::supports_of`] (the support test and the
    /// `supports_by_contacts` example); stale for sleeping bodies, see there.
    pub fn manifold_supports_of(&self, o: ObjectId, max_dist: f32) -> Vec<ObjectId> {
        let Some(body) = self.main_body(o) else {
            return Vec::new();
        };
        let physics = &self.physics;
        let mut found = Vec::new();
        for &handle in physics.bodies[body].colliders() {
            for pair in physics.narrow_phase.contact_pairs_with(handle) {
                // Manifold normals point from collider1 to collider2.
                let (other, sign) = if pair.collider1 == handle {
                    (pair.collider2, -1.0)
                } else {
                    (pair.collider1, 1.0)
                };
                let Some(x) = physics
                    .colliders
                    .get(other)
                    .filter(|c| c.is_enabled())
                    .and_then(|c| ObjectId::from_index(c.user_data as usize))
                else {
                    continue;
                };
                let upward = pair.manifolds().iter().any(|m| {
                    sign * m.data.normal.z > core::f32::consts::FRAC_1_SQRT_2
                        && m.points.iter().any(|p| p.dist < max_dist)
                });
                if upward && x != o {
                    found.push(x);
                }
            }
        }
        found.sort();
        found.dedup();
        found
    }

    /// Whether a point is inside one of the container's interior regions (its support regions,
    /// extruded up by their clearance) at the container's current pose.
    pub fn point_inside(&self, point: Vector, container: ObjectId) -> bool {
        let pose = self.pose(container);
        let local = pose.inverse_transform_point(point);
        container.spec().supports.iter().any(|r| {
            (local.x - r.centre[0]).abs() <= r.half[0]
                && (local.y - r.centre[1]).abs() <= r.half[1]
                && local.z >= r.centre[2]
                && local.z <= r.centre[2] + r.clearance
        })
    }
}

/// Why no spot was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum SpotError {
    /// Every reachable region is full.
    NoFreeSpot,
    /// Every region is higher than the robot reaches.
    OutOfReach,
}

/// Horizontal gap between two AABBs (0 when their footprints overlap).
pub fn xy_gap(a: &Aabb, b: &Aabb) -> f32 {
    let dx = (a.mins.x - b.maxs.x).max(b.mins.x - a.maxs.x).max(0.0);
    let dy = (a.mins.y - b.maxs.y).max(b.mins.y - a.maxs.y).max(0.0);
    libm::sqrtf(dx * dx + dy * dy)
}

/// 3-D gap between two AABBs (0 when they overlap).
pub fn gap(a: &Aabb, b: &Aabb) -> f32 {
    let d = |lo1: f32, hi1: f32, lo2: f32, hi2: f32| (lo1 - hi2).max(lo2 - hi1).max(0.0);
    let dx = d(a.mins.x, a.maxs.x, b.mins.x, b.maxs.x);
    let dy = d(a.mins.y, a.maxs.y, b.mins.y, b.maxs.y);
    let dz = d(a.mins.z, a.maxs.z, b.mins.z, b.maxs.z);
    libm::sqrtf(dx * dx + dy * dy + dz * dz)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::catalog;

    /// The case the bounding-box probe got wrong: a cube on the floor between a chair's legs.
    #[test]
    fn a_cube_between_the_chairs_legs_does_not_carry_the_chair() {
        let mut scene = Scene::new(0);
        let (chair, cube, floor) = (
            catalog::id("chair"),
            catalog::id("cube_gray"),
            catalog::id("floor"),
        );
        let under = scene.position(chair);
        let half = cube.spec().half_extents();
        let body = scene.main_body(cube).expect("the cube has a body");
        let b = &mut scene.physics.bodies[body];
        b.set_translation(Vector::new(under.x, under.y, half[2] + 0.001), true);
        b.set_linvel(Vector::ZERO, true);
        scene.settle();
        let (chair_box, cube_box) = (scene.aabb(chair).unwrap(), scene.aabb(cube).unwrap());
        assert!(
            xy_gap(&chair_box, &cube_box) == 0.0 && cube_box.maxs.z < chair_box.mins.z + 0.3,
            "the cube lies under the chair's seat, inside its footprint"
        );
        assert_eq!(scene.supports_of(chair), vec![floor]);
        assert_eq!(scene.supports_of(cube), vec![floor]);
        assert!(!scene.observe().facts().contains("chair On cube_gray"));
    }
}
