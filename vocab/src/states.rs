//! The paper's 28 object states (Table I), in the order of TANGO's state vector, and the
//! relations that label scene-graph edges.

/// Names of the 28 states, in multi-hot order.
pub const STATE_NAMES: [&str; 28] = [
    "Outside",
    "Inside",
    "On",
    "Off",
    "Close",
    "Open",
    "Up",
    "Down",
    "Sticky",
    "Non_Sticky",
    "Dirty",
    "Clean",
    "Grabbed",
    "Free",
    "Welded",
    "Not_Welded",
    "Drilled",
    "Not_Drilled",
    "Driven",
    "Not_Driven",
    "Fueled",
    "Not_Fueled",
    "Cut",
    "Not_Cut",
    "Painted",
    "Not_Painted",
    "Different_Height",
    "Same_Height",
];

/// One of the 28 states; its discriminant is its index in the multi-hot vector.
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum State {
    Outside = 0,
    Inside,
    On,
    Off,
    Close,
    Open,
    Up,
    Down,
    Sticky,
    NonSticky,
    Dirty,
    Clean,
    Grabbed,
    Free,
    Welded,
    NotWelded,
    Drilled,
    NotDrilled,
    Driven,
    NotDriven,
    Fueled,
    NotFueled,
    Cut,
    NotCut,
    Painted,
    NotPainted,
    DifferentHeight,
    SameHeight,
}

impl State {
    /// The state's name as printed in facts and listed by `info`.
    pub fn name(self) -> &'static str {
        STATE_NAMES[self as usize]
    }
}

/// The four edge relations of the scene graph.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Relation {
    /// Near each other (see `graph.rs` for the rule).
    Close,
    /// The source's centre is inside one of the target container's interiors.
    Inside,
    /// The source rests on the target.
    On,
    /// The source is stuck to the target (paper on the wall).
    Stuck,
}

impl Relation {
    /// Every relation, in edge-type order.
    pub const ALL: [Relation; 4] = [
        Relation::Close,
        Relation::Inside,
        Relation::On,
        Relation::Stuck,
    ];

    /// The relation's name as printed in facts.
    pub fn name(self) -> &'static str {
        match self {
            Relation::Close => "Close",
            Relation::Inside => "Inside",
            Relation::On => "On",
            Relation::Stuck => "Stuck",
        }
    }
}

/// The states `changeState` can set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub enum TargetState {
    /// Open a door.
    Open,
    /// Close a door.
    Close,
    /// Switch on.
    On,
    /// Switch off.
    Off,
}

impl TargetState {
    /// All four, in parameter order.
    pub const ALL: [TargetState; 4] = [
        TargetState::Open,
        TargetState::Close,
        TargetState::On,
        TargetState::Off,
    ];

    /// The name used in action texts.
    pub fn name(self) -> &'static str {
        match self {
            TargetState::Open => "open",
            TargetState::Close => "close",
            TargetState::On => "on",
            TargetState::Off => "off",
        }
    }

    /// The state named so in action texts.
    pub fn from_name(name: &str) -> Option<TargetState> {
        TargetState::ALL.into_iter().find(|s| s.name() == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enum_order_matches_names() {
        assert_eq!(State::SameHeight as usize, 27);
        assert_eq!(State::Grabbed.name(), "Grabbed");
        assert_eq!(State::NonSticky.name(), "Non_Sticky");
        assert_eq!(State::DifferentHeight.name(), "Different_Height");
    }
}
