//! Rapier shapes for the catalog's parts, built once and shared by the colliders of every
//! instance and by the geometric queries (free spots, room to drop).

use std::sync::LazyLock;

use rapier3d::prelude::*;

use super::catalog::{DoorSpec, OBJECTS, ObjectId, Part};

/// An object's parts as (pose in the body frame, shape).
pub type PartShapes = Vec<(Pose, SharedShape)>;

static PART_SHAPES: LazyLock<Vec<PartShapes>> = LazyLock::new(|| {
    OBJECTS
        .iter()
        .map(|o| match o.body {
            super::catalog::BodyKind::Door(door) => vec![door_shape(&door)],
            _ => o.parts.iter().map(part_shape).collect(),
        })
        .collect()
});

/// The collision parts of an object's main body (its shell, for enclosures; its panel, for the
/// house door).
pub fn object_parts(o: ObjectId) -> &'static PartShapes {
    &PART_SHAPES[o.index()]
}

/// The shape of a door panel, centred on its body.
pub fn door_shape(door: &DoorSpec) -> (Pose, SharedShape) {
    (
        Pose::IDENTITY,
        SharedShape::cuboid(door.half[0], door.half[1], door.half[2]),
    )
}

fn part_shape(part: &Part) -> (Pose, SharedShape) {
    match *part {
        Part::Cuboid { centre, half } => (
            Pose::from_translation(Vector::new(centre[0], centre[1], centre[2])),
            SharedShape::cuboid(half[0], half[1], half[2]),
        ),
        Part::Ball { radius } => (Pose::IDENTITY, SharedShape::ball(radius)),
        // Rapier's cylinders stand along y; turn them to stand along z.
        Part::Cylinder {
            half_height,
            radius,
        } => (
            Pose::from_rotation(Rotation::from_rotation_x(core::f32::consts::FRAC_PI_2)),
            SharedShape::cylinder(half_height, radius),
        ),
    }
}
