//! The object table of the house: every object's name, affordances, collision parts, world-0
//! pose, mass and the regions other objects can be placed on or inside.
//!
//! Values follow `shared/reference/tango-home-scene.md` (world 0). Where TANGO's meshes are
//! missing or only visual we use boxes with the reference sizes; departures are noted inline and
//! in the README. All lengths are metres, masses kilograms; z points up. An object's pose is the
//! pose of its body origin, which is the centre of its collision AABB in world 0.

/// Index of one of the 35 objects, in the paper's vocabulary order (see [`OBJECTS`]). Ids come
/// from names, [`ObjectId::from_index`] or the catalog, so they are always in range; the one
/// place they are deserialized, a snapshot's symbolic state, is checked on restore.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
pub struct ObjectId(pub(crate) u8);

impl ObjectId {
    /// The object at this index of the table (its node index), if there is one.
    pub fn from_index(index: usize) -> Option<ObjectId> {
        (index < OBJECTS.len()).then_some(ObjectId(index as u8))
    }
    /// The object's index in the table, which is also its scene-graph node index.
    pub fn index(self) -> usize {
        self.0 as usize
    }
    /// The object's spec in the table.
    pub fn spec(self) -> &'static ObjectSpec {
        &OBJECTS[self.0 as usize]
    }
    /// The object's name as used in action texts and scene graphs.
    pub fn name(self) -> &'static str {
        self.spec().name
    }
    /// Looks an object up by name.
    pub fn from_name(name: &str) -> Option<ObjectId> {
        OBJECTS
            .iter()
            .position(|o| o.name == name)
            .map(|i| ObjectId(i as u8))
    }
    /// Every object, in table order.
    pub fn all() -> impl Iterator<Item = ObjectId> {
        (0..OBJECTS.len() as u8).map(ObjectId)
    }
    /// Whether the object has an affordance.
    pub fn has(self, affordance: u16) -> bool {
        self.spec().affordances & affordance != 0
    }
}

/// The robot's node name in scene graphs (it is node number 35, after the objects).
pub const ROBOT_NAME: &str = "robot";

/// Affordance bits (TANGO's `properties`, plus `UNEVEN_TOP` for the paper's rule that nothing
/// is placed on fruit, bottles and other uneven tops).
pub mod affordance {
    /// Can be picked, carried, pushed and dropped.
    pub const MOVABLE: u16 = 1 << 0;
    /// Things can be placed on it (it has support regions).
    pub const SURFACE: u16 = 1 << 1;
    /// Things can be placed inside it (its support regions are interiors).
    pub const CONTAINER: u16 = 1 << 2;
    /// Has a door that opens and closes.
    pub const CAN_OPEN: u16 = 1 << 3;
    /// Can be switched on and off.
    pub const SWITCHABLE: u16 = 1 << 4;
    /// Glue or tape makes it sticky; a sticky one can be stuck to a wall.
    pub const STICKABLE: u16 = 1 << 5;
    /// Can be applied to a stickable object (glue, tape).
    pub const CAN_APPLY: u16 = 1 << 6;
    /// Cleans dirt while held.
    pub const CLEANING_AGENT: u16 = 1 << 7;
    /// Can be cleaned.
    pub const IS_DIRTY: u16 = 1 << 8;
    /// Has an uneven top: placing onto it is refused.
    pub const UNEVEN_TOP: u16 = 1 << 9;
}
use affordance::*;

/// How an object exists in the physics world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BodyKind {
    /// Never moves (house, furniture).
    Fixed,
    /// Moved by physics.
    Dynamic,
    /// A fixed hollow shell with a kinematic door panel (fridge, cupboard).
    Enclosure(DoorSpec),
    /// Only a kinematic door panel (the house door).
    Door(DoorSpec),
    /// No collider at all (the dirt stain is visual only in TANGO too).
    Ghost,
}

/// A door panel that swings about a vertical hinge between its closed and open poses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DoorSpec {
    /// Panel half extents.
    pub half: [f32; 3],
    /// Panel centre when closed.
    pub closed_centre: [f32; 3],
    /// The hinge line's (x, y).
    pub hinge: [f32; 2],
    /// Yaw the panel turns through from closed to open (radians, counter-clockwise positive).
    pub open_yaw: f32,
}

/// One convex collision part, placed relative to the body origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Part {
    /// A box.
    #[allow(missing_docs)]
    Cuboid { centre: [f32; 3], half: [f32; 3] },
    /// A ball at the origin.
    #[allow(missing_docs)]
    Ball { radius: f32 },
    /// An upright cylinder (axis z) at the origin.
    #[allow(missing_docs)]
    Cylinder { half_height: f32, radius: f32 },
}

const fn cub(cx: f32, cy: f32, cz: f32, hx: f32, hy: f32, hz: f32) -> Part {
    Part::Cuboid {
        centre: [cx, cy, cz],
        half: [hx, hy, hz],
    }
}

/// A horizontal rectangle of the object (in its body frame) that supports placed objects, with
/// the free height above it. For containers the same boxes define what is `Inside`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    /// Centre of the rectangle (x, y) and the height of the supporting surface (z).
    pub centre: [f32; 3],
    /// Half extents of the rectangle in x and y.
    pub half: [f32; 2],
    /// Free height above the surface (a shelf's spacing; open tops use [`OPEN_TOP`]).
    pub clearance: f32,
}

/// Clearance of an open top: how high above it a placed object may be released from.
pub const OPEN_TOP: f32 = 0.6;

const fn reg(cx: f32, cy: f32, z: f32, hx: f32, hy: f32, clearance: f32) -> Region {
    Region {
        centre: [cx, cy, z],
        half: [hx, hy],
        clearance,
    }
}

/// Everything the scene needs to know about one object.
#[derive(Clone, Copy, Debug)]
pub struct ObjectSpec {
    /// Name in the paper's vocabulary.
    pub name: &'static str,
    /// How it exists in the physics world.
    pub body: BodyKind,
    /// Bits from [`affordance`].
    pub affordances: u16,
    /// Collision parts relative to the body origin (the shell, for enclosures).
    pub parts: &'static [Part],
    /// Body origin in world 0, before spawn noise.
    pub position: [f32; 3],
    /// Mass of a dynamic body (ignored for the others).
    pub mass: f32,
    /// How far from the object the robot stops when it moves to it (TANGO's `tolerance`).
    pub standoff: f32,
    /// Gets N(0, 0.05²) noise on x and y at reset (TANGO's `noise` constraint).
    pub noise: bool,
    /// Kept upright (TANGO's keep-horizontal flag): all rotations are locked.
    pub upright: bool,
    /// Where things can be placed; for containers these are interiors.
    pub supports: &'static [Region],
}

const fn obj(
    name: &'static str,
    body: BodyKind,
    affordances: u16,
    parts: &'static [Part],
    position: [f32; 3],
) -> ObjectSpec {
    ObjectSpec {
        name,
        body,
        affordances,
        parts,
        position,
        mass: 0.0,
        standoff: 1.0,
        noise: false,
        upright: false,
        supports: &[],
    }
}

impl ObjectSpec {
    const fn mass(mut self, mass: f32) -> Self {
        self.mass = mass;
        self
    }
    const fn standoff(mut self, standoff: f32) -> Self {
        self.standoff = standoff;
        self
    }
    const fn noisy(mut self) -> Self {
        self.noise = true;
        self
    }
    const fn upright(mut self) -> Self {
        self.upright = true;
        self
    }
    const fn supports(mut self, supports: &'static [Region]) -> Self {
        self.supports = supports;
        self
    }

    /// Half extents of the object's collision AABB in its body frame (the node `size` / 2).
    /// Enclosures count their shell only; the ghost dirt uses its stain size.
    pub fn half_extents(&self) -> [f32; 3] {
        match self.body {
            BodyKind::Door(door) => door.half,
            BodyKind::Ghost => [0.5, 0.5, 0.005],
            _ => {
                let mut half = [0.0f32; 3];
                for part in self.parts {
                    let (c, h) = part_bounds(part);
                    for k in 0..3 {
                        half[k] = half[k].max(c[k].abs() + h[k]);
                    }
                }
                half
            }
        }
    }

    /// Whether things placed on it end up inside it rather than on it.
    pub fn is_container(&self) -> bool {
        self.affordances & CONTAINER != 0
    }
}

/// Centre and half extents of a part.
pub fn part_bounds(part: &Part) -> ([f32; 3], [f32; 3]) {
    match *part {
        Part::Cuboid { centre, half } => (centre, half),
        Part::Ball { radius } => ([0.0; 3], [radius; 3]),
        Part::Cylinder {
            half_height,
            radius,
        } => ([0.0; 3], [radius, radius, half_height]),
    }
}

const TABLE_PARTS: &[Part] = &[
    cub(0.0, 0.0, 0.2875, 0.75, 0.5, 0.025),
    cub(0.7, 0.45, -0.025, 0.025, 0.025, 0.2875),
    cub(-0.7, 0.45, -0.025, 0.025, 0.025, 0.2875),
    cub(0.7, -0.45, -0.025, 0.025, 0.025, 0.2875),
    cub(-0.7, -0.45, -0.025, 0.025, 0.025, 0.2875),
];
const TABLE_TOP: &[Region] = &[reg(0.0, 0.0, 0.3125, 0.75, 0.5, OPEN_TOP)];

const TRAY_PARTS: &[Part] = &[
    cub(0.0, 0.0, -0.0125, 0.12, 0.215, 0.0075),
    cub(0.115, 0.0, 0.0, 0.005, 0.215, 0.02),
    cub(-0.115, 0.0, 0.0, 0.005, 0.215, 0.02),
    cub(0.0, 0.21, 0.0, 0.12, 0.005, 0.02),
    cub(0.0, -0.21, 0.0, 0.12, 0.005, 0.02),
];
const TRAY_TOP: &[Region] = &[reg(0.0, 0.0, -0.005, 0.11, 0.205, OPEN_TOP)];

const CUBE_PARTS: &[Part] = &[cub(0.0, 0.0, 0.0, 0.0375, 0.0375, 0.0375)];
const CUBE_TOP: &[Region] = &[reg(0.0, 0.0, 0.0375, 0.0375, 0.0375, OPEN_TOP)];

/// Bottles stand upright; TANGO's lie on their side. Upright bottles have a narrow, uneven top.
const BOTTLE_PARTS: &[Part] = &[Part::Cylinder {
    half_height: 0.26,
    radius: 0.07,
}];
/// Fruit are balls of about TANGO's measured 0.1 m.
const FRUIT_PARTS: &[Part] = &[Part::Ball { radius: 0.05 }];

const DOOR_SPEC: DoorSpec = DoorSpec {
    half: [0.04, 0.5, 0.8],
    closed_centre: [3.45, 4.0, 0.8],
    hinge: [3.45, 4.5],
    open_yaw: core::f32::consts::FRAC_PI_2,
};
const FRIDGE_DOOR: DoorSpec = DoorSpec {
    half: [0.36, 0.02, 0.54],
    closed_centre: [-2.5, 4.28, 0.54],
    hinge: [-2.86, 4.28],
    open_yaw: -core::f32::consts::FRAC_PI_2,
};
const CUPBOARD_DOOR: DoorSpec = DoorSpec {
    half: [0.5, 0.02, 0.75],
    closed_centre: [-2.5, -4.18, 0.75],
    hinge: [-3.0, -4.18],
    open_yaw: core::f32::consts::FRAC_PI_2,
};

/// The 35 objects, in the paper's order (Table I).
pub static OBJECTS: [ObjectSpec; 35] = [
    // Floor slab: top at z = 0, reaching out through the doorway to the dumpster area.
    obj(
        "floor",
        BodyKind::Fixed,
        0,
        &[cub(0.0, 0.0, 0.0, 4.5, 5.0, 0.1)],
        [1.0, 0.0, -0.1],
    ),
    // House shell: 0.1 m walls, 2 m high, the doorway in the east wall at y 3.5..4.5, z < 1.6.
    obj(
        "walls",
        BodyKind::Fixed,
        SURFACE,
        &[
            cub(-3.45, 0.0, 0.0, 0.05, 5.0, 1.0),
            cub(3.45, -0.75, 0.0, 0.05, 4.25, 1.0),
            cub(3.45, 4.75, 0.0, 0.05, 0.25, 1.0),
            cub(3.45, 4.0, 0.8, 0.05, 0.5, 0.2),
            cub(0.0, 4.95, 0.0, 3.4, 0.05, 1.0),
            cub(0.0, -4.95, 0.0, 3.4, 0.05, 1.0),
        ],
        [0.0, 0.0, 1.0],
    ),
    obj(
        "door",
        BodyKind::Door(DOOR_SPEC),
        CAN_OPEN,
        &[],
        DOOR_SPEC.closed_centre,
    ),
    // Fridge shell: x -2.86..-2.14, y 4.30..4.70, z 0..1.08, opening facing -y, shelf at 0.41.
    obj(
        "fridge",
        BodyKind::Enclosure(FRIDGE_DOOR),
        CONTAINER | CAN_OPEN,
        &[
            cub(0.0, 0.175, 0.0, 0.36, 0.025, 0.54),
            cub(-0.335, 0.0, 0.0, 0.025, 0.2, 0.54),
            cub(0.335, 0.0, 0.0, 0.025, 0.2, 0.54),
            cub(0.0, 0.0, -0.515, 0.36, 0.2, 0.025),
            cub(0.0, 0.0, 0.515, 0.36, 0.2, 0.025),
            cub(0.0, -0.025, -0.115, 0.31, 0.175, 0.015),
        ],
        [-2.5, 4.5, 0.54],
    )
    .standoff(1.1)
    .supports(&[
        reg(0.0, -0.025, -0.49, 0.31, 0.175, 0.36),
        reg(0.0, -0.025, -0.10, 0.31, 0.175, 0.59),
    ]),
    // Cupboard shell: x -3.0..-2.0, y -4.70..-4.20, z 0..1.5, opening facing +y, shelf at 0.55.
    obj(
        "cupboard",
        BodyKind::Enclosure(CUPBOARD_DOOR),
        CONTAINER | CAN_OPEN,
        &[
            cub(0.0, -0.225, 0.0, 0.5, 0.025, 0.75),
            cub(-0.475, 0.0, 0.0, 0.025, 0.25, 0.75),
            cub(0.475, 0.0, 0.0, 0.025, 0.25, 0.75),
            cub(0.0, 0.0, -0.725, 0.5, 0.25, 0.025),
            cub(0.0, 0.0, 0.725, 0.5, 0.25, 0.025),
            cub(0.0, 0.025, -0.18, 0.45, 0.225, 0.02),
        ],
        [-2.5, -4.45, 0.75],
    )
    .standoff(1.2)
    .supports(&[
        reg(0.0, 0.025, -0.70, 0.45, 0.225, 0.50),
        reg(0.0, 0.025, -0.16, 0.45, 0.225, 0.86),
    ]),
    // Tables: 1.5 x 1.0 tops at z 0.625, moved 0.1 m off the walls they overlapped in TANGO.
    obj(
        "table",
        BodyKind::Fixed,
        SURFACE,
        TABLE_PARTS,
        [0.0, 4.4, 0.3125],
    )
    .standoff(1.5)
    .supports(TABLE_TOP),
    obj(
        "table2",
        BodyKind::Fixed,
        SURFACE,
        TABLE_PARTS,
        [-1.0, -4.4, 0.3125],
    )
    .supports(TABLE_TOP),
    // Couch: a seat at 0.45 m and a backrest on the wall side, x 1.98..3.0, y -4.2..-1.8.
    obj(
        "couch",
        BodyKind::Fixed,
        SURFACE,
        &[
            cub(-0.1, 0.0, -0.245, 0.41, 1.2, 0.225),
            cub(0.41, 0.0, 0.0, 0.1, 1.2, 0.47),
        ],
        [2.49, -3.0, 0.47],
    )
    .supports(&[reg(-0.1, 0.0, -0.02, 0.41, 1.2, OPEN_TOP)]),
    obj(
        "book",
        BodyKind::Dynamic,
        MOVABLE | SURFACE,
        &[cub(0.0, 0.0, 0.0, 0.11, 0.125, 0.02)],
        [0.0, 4.2, 0.645],
    )
    .mass(2.0)
    .standoff(1.2)
    .noisy()
    .upright()
    .supports(&[reg(0.0, 0.0, 0.02, 0.11, 0.125, OPEN_TOP)]),
    obj(
        "paper",
        BodyKind::Dynamic,
        MOVABLE | SURFACE | STICKABLE,
        &[cub(0.0, 0.0, 0.0, 0.185, 0.255, 0.01)],
        [-1.4, -4.4, 0.635],
    )
    .mass(0.7)
    .supports(&[reg(0.0, 0.0, 0.01, 0.185, 0.255, OPEN_TOP)]),
    obj(
        "cube_gray",
        BodyKind::Dynamic,
        MOVABLE | SURFACE,
        CUBE_PARTS,
        [-0.5, 4.2, 0.6625],
    )
    .mass(2.0)
    .noisy()
    .upright()
    .supports(CUBE_TOP),
    obj(
        "cube_green",
        BodyKind::Dynamic,
        MOVABLE | SURFACE,
        CUBE_PARTS,
        [-0.5, 4.3, 0.6625],
    )
    .mass(1.0)
    .noisy()
    .upright()
    .supports(CUBE_TOP),
    obj(
        "cube_red",
        BodyKind::Dynamic,
        MOVABLE | SURFACE,
        CUBE_PARTS,
        [-0.5, 4.4, 0.6625],
    )
    .mass(1.0)
    .noisy()
    .upright()
    .supports(CUBE_TOP),
    // Trays use TANGO's measured 0.24 x 0.43 collision size, as plates with 4 cm rims.
    obj(
        "tray",
        BodyKind::Dynamic,
        MOVABLE | SURFACE,
        TRAY_PARTS,
        [0.5, 4.5, 0.645],
    )
    .mass(2.18)
    .noisy()
    .upright()
    .supports(TRAY_TOP),
    obj(
        "tray2",
        BodyKind::Dynamic,
        MOVABLE | SURFACE,
        TRAY_PARTS,
        [-0.5, -4.5, 0.645],
    )
    .mass(2.18)
    .noisy()
    .upright()
    .supports(TRAY_TOP),
    // big-tray is not movable in TANGO: a fixed 0.6 m plate with rims on the floor.
    obj(
        "big-tray",
        BodyKind::Fixed,
        SURFACE,
        &[
            cub(0.0, 0.0, -0.05, 0.3, 0.3, 0.02),
            cub(0.29, 0.0, 0.0, 0.01, 0.3, 0.07),
            cub(-0.29, 0.0, 0.0, 0.01, 0.3, 0.07),
            cub(0.0, 0.29, 0.0, 0.3, 0.01, 0.07),
            cub(0.0, -0.29, 0.0, 0.3, 0.01, 0.07),
        ],
        [2.5, 1.2, 0.07],
    )
    .supports(&[reg(0.0, 0.0, -0.03, 0.28, 0.28, OPEN_TOP)]),
    obj(
        "bottle_blue",
        BodyKind::Dynamic,
        MOVABLE | UNEVEN_TOP,
        BOTTLE_PARTS,
        [1.0, -4.0, 0.26],
    )
    .mass(1.03)
    .noisy()
    .upright(),
    obj(
        "bottle_gray",
        BodyKind::Dynamic,
        MOVABLE | UNEVEN_TOP,
        BOTTLE_PARTS,
        [1.2, -4.0, 0.26],
    )
    .mass(1.03)
    .noisy()
    .upright(),
    obj(
        "bottle_red",
        BodyKind::Dynamic,
        MOVABLE | UNEVEN_TOP,
        BOTTLE_PARTS,
        [1.4, -4.0, 0.26],
    )
    .mass(1.03)
    .noisy()
    .upright(),
    // Chair: seat at 0.47 m on four legs, backrest on its +x side. 5 kg, not TANGO's 0.1 kg: at
    // 0.1 kg anything placed on it (20x heavier) makes the contact solver jitter.
    obj(
        "chair",
        BodyKind::Dynamic,
        MOVABLE | SURFACE,
        &[
            cub(0.0, 0.0, -0.1, 0.34, 0.365, 0.025),
            cub(0.31, 0.335, -0.335, 0.025, 0.025, 0.21),
            cub(-0.31, 0.335, -0.335, 0.025, 0.025, 0.21),
            cub(0.31, -0.335, -0.335, 0.025, 0.025, 0.21),
            cub(-0.31, -0.335, -0.335, 0.025, 0.025, 0.21),
            cub(0.315, 0.0, 0.235, 0.025, 0.365, 0.31),
        ],
        [1.2, 4.5, 0.545],
    )
    .mass(5.0)
    .standoff(1.2)
    .noisy()
    .upright()
    .supports(&[reg(-0.025, 0.0, -0.075, 0.315, 0.365, OPEN_TOP)]),
    // The stick is a 1 m rod lying on the floor.
    obj(
        "stick",
        BodyKind::Dynamic,
        MOVABLE,
        &[cub(0.0, 0.0, 0.0, 0.5, 0.02, 0.02)],
        [2.7, 0.0, 0.02],
    )
    .mass(1.0)
    .standoff(1.3),
    // Box: an open-top 0.5 x 0.5 x 0.4 bin with 2 cm walls.
    obj(
        "box",
        BodyKind::Dynamic,
        MOVABLE | CONTAINER,
        &[
            cub(0.0, 0.0, -0.19, 0.25, 0.25, 0.01),
            cub(0.24, 0.0, 0.0, 0.01, 0.25, 0.2),
            cub(-0.24, 0.0, 0.0, 0.01, 0.25, 0.2),
            cub(0.0, 0.24, 0.0, 0.25, 0.01, 0.2),
            cub(0.0, -0.24, 0.0, 0.25, 0.01, 0.2),
        ],
        [-3.0, 0.0, 0.2],
    )
    .mass(1.99)
    .noisy()
    .upright()
    .supports(&[reg(0.0, 0.0, -0.18, 0.23, 0.23, 0.38)]),
    obj(
        "apple",
        BodyKind::Dynamic,
        MOVABLE | UNEVEN_TOP,
        FRUIT_PARTS,
        [-1.0, -4.5, 0.675],
    )
    .mass(5.0)
    .standoff(1.2)
    .noisy(),
    obj(
        "orange",
        BodyKind::Dynamic,
        MOVABLE | UNEVEN_TOP,
        FRUIT_PARTS,
        [-1.0, -4.7, 0.675],
    )
    .mass(5.0)
    .standoff(1.4)
    .noisy(),
    // Dumpster: outside the house, an open bin x 4.05..4.96, y 3.14..4.46, 0.64 m high.
    obj(
        "dumpster",
        BodyKind::Fixed,
        CONTAINER,
        &[
            cub(0.0, 0.0, -0.305, 0.455, 0.66, 0.015),
            cub(0.44, 0.0, 0.0, 0.015, 0.66, 0.32),
            cub(-0.44, 0.0, 0.0, 0.015, 0.66, 0.32),
            cub(0.0, 0.645, 0.0, 0.455, 0.015, 0.32),
            cub(0.0, -0.645, 0.0, 0.455, 0.015, 0.32),
        ],
        [4.505, 3.8, 0.32],
    )
    .standoff(0.5)
    .supports(&[reg(0.0, 0.0, -0.29, 0.425, 0.63, 0.61)]),
    obj(
        "light",
        BodyKind::Fixed,
        SWITCHABLE,
        &[cub(0.0, 0.0, 0.0, 0.08, 0.03, 0.145)],
        [2.0, 4.87, 0.67],
    )
    .standoff(1.5),
    obj(
        "milk",
        BodyKind::Dynamic,
        MOVABLE,
        &[cub(0.0, 0.0, 0.0, 0.05, 0.05, 0.15)],
        [-2.5, 4.5, 1.23],
    )
    .mass(5.0)
    .noisy()
    .upright(),
    // Shelf: a plinth, a middle board and a top board between side panels, open towards -x.
    obj(
        "shelf",
        BodyKind::Fixed,
        SURFACE,
        &[
            cub(0.0, 0.0, -0.525, 0.19, 0.6, 0.075),
            cub(-0.0175, 0.0, 0.015, 0.1725, 0.57, 0.015),
            cub(0.0, 0.0, 0.585, 0.19, 0.6, 0.015),
            cub(0.0, 0.585, 0.0, 0.19, 0.015, 0.6),
            cub(0.0, -0.585, 0.0, 0.19, 0.015, 0.6),
            cub(0.175, 0.0, 0.0, 0.015, 0.57, 0.6),
        ],
        [3.08, 2.4, 0.6],
    )
    .supports(&[
        reg(-0.0175, 0.0, -0.45, 0.1725, 0.57, 0.45),
        reg(-0.0175, 0.0, 0.03, 0.1725, 0.57, 0.54),
        reg(0.0, 0.0, 0.6, 0.19, 0.6, OPEN_TOP),
    ]),
    obj(
        "glue",
        BodyKind::Dynamic,
        MOVABLE | CAN_APPLY,
        &[cub(0.0, 0.0, 0.0, 0.035, 0.03, 0.07)],
        [0.7, 4.4, 0.695],
    )
    .mass(5.0)
    .noisy(),
    obj(
        "tape",
        BodyKind::Dynamic,
        MOVABLE | CAN_APPLY,
        &[cub(0.0, 0.0, 0.0, 0.06, 0.06, 0.015)],
        [0.2, 4.4, 0.64],
    )
    .mass(5.0)
    .standoff(1.2)
    .noisy(),
    obj(
        "stool",
        BodyKind::Dynamic,
        MOVABLE | SURFACE,
        &[cub(0.0, 0.0, 0.0, 0.135, 0.135, 0.2)],
        [0.2, -4.4, 0.2],
    )
    .mass(1.99)
    .upright()
    .supports(&[reg(0.0, 0.0, 0.2, 0.135, 0.135, OPEN_TOP)]),
    // Mop: a head on the floor and a 1.2 m handle, standing.
    obj(
        "mop",
        BodyKind::Dynamic,
        MOVABLE | CLEANING_AGENT,
        &[
            cub(0.0, 0.0, -0.6, 0.15, 0.05, 0.025),
            cub(0.0, 0.0, 0.025, 0.015, 0.015, 0.6),
        ],
        [-1.5, 4.0, 0.625],
    )
    .mass(0.2)
    .upright(),
    obj(
        "sponge",
        BodyKind::Dynamic,
        MOVABLE | CLEANING_AGENT,
        &[cub(0.0, 0.0, 0.0, 0.05, 0.03, 0.02)],
        [2.5, 1.2, 0.06],
    )
    .mass(0.99)
    .standoff(0.8)
    .noisy()
    .upright(),
    obj(
        "vacuum",
        BodyKind::Dynamic,
        MOVABLE | CLEANING_AGENT,
        &[cub(0.0, 0.0, 0.0, 0.14, 0.56, 0.175)],
        [2.5, -0.8, 0.175],
    )
    .mass(0.99)
    .standoff(0.8)
    .noisy()
    .upright(),
    // The dirt stain has no collider (as in TANGO); it is a 1 m patch on the floor.
    obj("dirt", BodyKind::Ghost, IS_DIRTY, &[], [-2.5, -0.8, 0.005]).standoff(1.5),
];

/// The robot starts at the origin facing +x (TANGO's husky).
pub const ROBOT_START: [f32; 3] = [0.0, 0.0, 0.0];
/// The robot's footprint and height, for its node `size`.
pub const ROBOT_SIZE: [f32; 3] = [1.0, 0.67, 0.5];

/// Looks an object up by a name written in code (panics on a typo: use
/// [`ObjectId::from_name`] for names that come from input).
pub fn id(name: &str) -> ObjectId {
    match ObjectId::from_name(name) {
        Some(id) => id,
        None => panic!("no object named {name} in the catalog"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thirty_five_unique_names_in_paper_order() {
        let names: Vec<_> = OBJECTS.iter().map(|o| o.name).collect();
        assert_eq!(names.len(), 35);
        assert_eq!(names[0], "floor");
        assert_eq!(names[34], "dirt");
        let mut sorted = names.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), 35);
    }

    #[test]
    fn dynamic_objects_have_mass_and_movability() {
        for o in &OBJECTS {
            if o.body == BodyKind::Dynamic {
                assert!(o.mass > 0.0, "{} has no mass", o.name);
                assert!(
                    o.affordances & MOVABLE != 0,
                    "{} is dynamic but not movable",
                    o.name
                );
            }
        }
    }

    #[test]
    fn supports_fit_inside_their_objects() {
        for o in &OBJECTS {
            let half = o.half_extents();
            for r in o.supports {
                assert!(
                    r.centre[0].abs() + r.half[0] <= half[0] + 1e-4,
                    "{} support too wide",
                    o.name
                );
                assert!(
                    r.centre[1].abs() + r.half[1] <= half[1] + 1e-4,
                    "{} support too deep",
                    o.name
                );
            }
        }
    }
}
