//! Seeded spawn noise for reset: TANGO adds N(0, 0.05²) to x and y of its `noise` objects.
//! A draw that would make two objects overlap, or move an object off the part it stands on,
//! is drawn again (up to 20 times, then the nominal place is kept), so a reset never starts
//! with interpenetrating bodies that physics would fling apart.

use rapier3d::prelude::Vector;

use super::catalog::{BodyKind, OBJECTS, ObjectId, part_bounds};
use super::rng::SceneRng;

/// Standard deviation of the spawn noise, metres.
pub const SPAWN_NOISE: f32 = 0.05;
const TRIES: usize = 20;
/// Objects may not be closer than this when spawned.
const GAP: f32 = 0.003;

type Aabb = ([f32; 3], [f32; 3]);

/// The world-0 positions with noise added, one per object in table order.
pub fn noisy_positions(rng: &mut SceneRng) -> Vec<Vector> {
    let mut positions: Vec<Vector> = OBJECTS
        .iter()
        .map(|o| Vector::from_array(o.position))
        .collect();
    for o in ObjectId::all().filter(|o| o.spec().noise) {
        let nominal = positions[o.index()];
        let support = support_part(o, nominal, &positions);
        for _ in 0..TRIES {
            let candidate =
                nominal + Vector::new(rng.normal(SPAWN_NOISE), rng.normal(SPAWN_NOISE), 0.0);
            let supported = support.is_none_or(|(lo, hi)| {
                (0..2).all(|k| candidate[k] > lo[k] + 0.02 && candidate[k] < hi[k] - 0.02)
            });
            if supported && !overlaps_any(o, candidate, &positions) {
                positions[o.index()] = candidate;
                break;
            }
        }
    }
    positions
}

/// World AABBs of an object's parts with its origin at `at` (identity rotation, as spawned).
fn part_aabbs(o: ObjectId, at: Vector) -> Vec<Aabb> {
    let spec = o.spec();
    let parts = spec.parts.iter().map(|p| {
        let (c, h) = part_bounds(p);
        aabb(at + Vector::from_array(c), h)
    });
    match spec.body {
        BodyKind::Ghost => Vec::new(),
        BodyKind::Door(door) | BodyKind::Enclosure(door) => parts
            .chain([aabb(Vector::from_array(door.closed_centre), door.half)])
            .collect(),
        BodyKind::Fixed | BodyKind::Dynamic => parts.collect(),
    }
}

fn aabb(centre: Vector, half: [f32; 3]) -> Aabb {
    let lo = [centre.x - half[0], centre.y - half[1], centre.z - half[2]];
    let hi = [centre.x + half[0], centre.y + half[1], centre.z + half[2]];
    (lo, hi)
}

fn overlaps_any(o: ObjectId, at: Vector, positions: &[Vector]) -> bool {
    let mine = part_aabbs(o, at);
    ObjectId::all().filter(|&other| other != o).any(|other| {
        part_aabbs(other, positions[other.index()]).iter().any(|b| {
            mine.iter().any(|m| {
                (0..3).all(|k| m.0[k] < b.1[k] + GAP && b.0[k] < m.1[k] + GAP) && !resting_on(m, b)
            })
        })
    })
}

/// Touching only through `m`'s bottom face on `b`'s top (standing on it) is not an overlap.
fn resting_on(m: &Aabb, b: &Aabb) -> bool {
    (m.0[2] - b.1[2]).abs() < 0.005 || (b.0[2] - m.1[2]).abs() < 0.005
}

/// The footprint of the part an object stands on at its nominal place, if any.
fn support_part(
    o: ObjectId,
    nominal: Vector,
    positions: &[Vector],
) -> Option<([f32; 3], [f32; 3])> {
    let bottom = nominal.z - o.spec().half_extents()[2];
    ObjectId::all()
        .filter(|&other| other != o)
        .flat_map(|other| part_aabbs(other, positions[other.index()]))
        .filter(|b| {
            (b.1[2] - bottom).abs() < 0.015
                && (0..2).all(|k| nominal[k] > b.0[k] && nominal[k] < b.1[k])
        })
        .max_by(|a, b| a.1[2].total_cmp(&b.1[2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nominal_layout_has_no_overlaps_and_noise_is_seeded() {
        let nominal: Vec<Vector> = OBJECTS
            .iter()
            .map(|o| Vector::from_array(o.position))
            .collect();
        for o in ObjectId::all().filter(|o| o.spec().body == BodyKind::Dynamic) {
            assert!(
                !overlaps_any(o, nominal[o.index()], &nominal),
                "{} overlaps in world 0",
                o.name()
            );
        }
        let a = noisy_positions(&mut SceneRng::new(3));
        let b = noisy_positions(&mut SceneRng::new(3));
        let c = noisy_positions(&mut SceneRng::new(4));
        assert_eq!(a, b);
        assert_ne!(a, c);
        let book = ObjectId::from_name("book").unwrap();
        let table = ObjectId::from_name("table").unwrap();
        assert_ne!(a[book.index()], nominal[book.index()]);
        assert_eq!(
            a[table.index()],
            nominal[table.index()],
            "fixed furniture gets no noise"
        );
    }
}
