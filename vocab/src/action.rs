//! Actions: the 11 action names with typed parameters, their canonical text form and its
//! parser, the rules that make an action impossible in every state, and the enumerated action
//! space with stable ids.

use super::catalog::{self, OBJECTS, ObjectId, affordance::*};
use super::failure::Failure;
pub use super::states::TargetState;

/// The 11 action names of the paper, in its order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub enum ActionKind {
    /// Push an object along its support until it is next to the target.
    PushTo,
    /// Pick an object and place it on or in the target.
    PickNPlaceAonB,
    /// Drive to a stand-off pose facing the object.
    MoveTo,
    /// Release the held object where the gripper is.
    Drop,
    /// Take an object within reach into the gripper.
    Pick,
    /// Climb onto the stool.
    ClimbUp,
    /// Climb down from the stool.
    ClimbDown,
    /// Clean dirt with the held cleaning agent.
    Clean,
    /// Open or close a door, switch the light on or off.
    ChangeState,
    /// Apply glue or tape to the paper.
    Apply,
    /// Stick the sticky paper to the wall.
    Stick,
}

/// What an action's parameters are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signature {
    /// One object.
    Object,
    /// Two objects.
    ObjectObject,
    /// An object and a state.
    ObjectState,
}

impl ActionKind {
    /// All 11, in the paper's order.
    pub const ALL: [ActionKind; 11] = [
        ActionKind::PushTo,
        ActionKind::PickNPlaceAonB,
        ActionKind::MoveTo,
        ActionKind::Drop,
        ActionKind::Pick,
        ActionKind::ClimbUp,
        ActionKind::ClimbDown,
        ActionKind::Clean,
        ActionKind::ChangeState,
        ActionKind::Apply,
        ActionKind::Stick,
    ];

    /// The name used in action texts.
    pub fn name(self) -> &'static str {
        match self {
            ActionKind::PushTo => "pushTo",
            ActionKind::PickNPlaceAonB => "pickNplaceAonB",
            ActionKind::MoveTo => "moveTo",
            ActionKind::Drop => "drop",
            ActionKind::Pick => "pick",
            ActionKind::ClimbUp => "climbUp",
            ActionKind::ClimbDown => "climbDown",
            ActionKind::Clean => "clean",
            ActionKind::ChangeState => "changeState",
            ActionKind::Apply => "apply",
            ActionKind::Stick => "stick",
        }
    }

    /// The kinds of its parameters.
    pub fn signature(self) -> Signature {
        match self {
            ActionKind::PushTo
            | ActionKind::PickNPlaceAonB
            | ActionKind::Apply
            | ActionKind::Stick => Signature::ObjectObject,
            ActionKind::ChangeState => Signature::ObjectState,
            _ => Signature::Object,
        }
    }

    fn from_name(name: &str) -> Option<ActionKind> {
        ActionKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// The second parameter of an action.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub enum Param {
    /// No second parameter.
    None,
    /// A second object.
    Object(ObjectId),
    /// A state.
    State(TargetState),
}

/// One action: a name plus one or two parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub struct Action {
    /// The action name.
    pub kind: ActionKind,
    /// The first parameter, always an object.
    pub object: ObjectId,
    /// The second parameter, if the signature has one.
    pub second: Param,
}

/// Why an action text could not be parsed; each variant names the bad part.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ParseActionError {
    /// The text is not of the form `name(arg, ...)`.
    #[error("action text {0:?} is not of the form name(arg) or name(arg, arg)")]
    Syntax(String),
    /// The name is none of the 11.
    #[error("unknown action name {name:?}; expected one of {}", ActionKind::ALL.map(|k| k.name()).join(", "))]
    UnknownName {
        /// The bad name.
        name: String,
    },
    /// Wrong number of parameters for this action.
    #[error("{action} takes {expected} parameter(s), got {got}")]
    Arity {
        /// The action name.
        action: &'static str,
        /// How many it takes.
        expected: usize,
        /// How many were given.
        got: usize,
    },
    /// A parameter names no object.
    #[error("parameter {position} of {action}: unknown object {name:?}")]
    UnknownObject {
        /// The action name.
        action: &'static str,
        /// 1 or 2.
        position: usize,
        /// The bad name.
        name: String,
    },
    /// The state parameter is not open, close, on or off.
    #[error("parameter 2 of changeState: unknown state {name:?}; expected open, close, on or off")]
    UnknownState {
        /// The bad name.
        name: String,
    },
}

impl Action {
    /// An action on one object.
    pub fn one(kind: ActionKind, object: ObjectId) -> Action {
        Action {
            kind,
            object,
            second: Param::None,
        }
    }

    /// An action on two objects.
    pub fn two(kind: ActionKind, object: ObjectId, target: ObjectId) -> Action {
        Action {
            kind,
            object,
            second: Param::Object(target),
        }
    }

    /// The canonical text, e.g. `pickNplaceAonB(book, table2)`.
    pub fn text(&self) -> String {
        match self.second {
            Param::None => format!("{}({})", self.kind.name(), self.object.name()),
            Param::Object(t) => {
                format!("{}({}, {})", self.kind.name(), self.object.name(), t.name())
            }
            Param::State(s) => {
                format!("{}({}, {})", self.kind.name(), self.object.name(), s.name())
            }
        }
    }

    /// Parses the canonical text (spaces around names are ignored).
    pub fn parse(text: &str) -> Result<Action, ParseActionError> {
        let syntax = || ParseActionError::Syntax(text.to_string());
        let trimmed = text.trim();
        let open = trimmed.find('(').ok_or_else(syntax)?;
        let args = trimmed[open + 1..].strip_suffix(')').ok_or_else(syntax)?;
        let name = trimmed[..open].trim();
        let kind = ActionKind::from_name(name).ok_or_else(|| ParseActionError::UnknownName {
            name: name.to_string(),
        })?;
        let args: Vec<&str> = args.split(',').map(str::trim).collect();
        let expected = if kind.signature() == Signature::Object {
            1
        } else {
            2
        };
        if args.len() != expected || args.iter().any(|a| a.is_empty()) {
            let got = args.iter().filter(|a| !a.is_empty()).count();
            return Err(ParseActionError::Arity {
                action: kind.name(),
                expected,
                got,
            });
        }
        let object_at = |position: usize| {
            ObjectId::from_name(args[position - 1]).ok_or_else(|| ParseActionError::UnknownObject {
                action: kind.name(),
                position,
                name: args[position - 1].to_string(),
            })
        };
        let object = object_at(1)?;
        let second = match kind.signature() {
            Signature::Object => Param::None,
            Signature::ObjectObject => Param::Object(object_at(2)?),
            Signature::ObjectState => {
                Param::State(TargetState::from_name(args[1]).ok_or_else(|| {
                    ParseActionError::UnknownState {
                        name: args[1].to_string(),
                    }
                })?)
            }
        };
        Ok(Action {
            kind,
            object,
            second,
        })
    }

    /// The second object, for two-object actions.
    pub fn target(&self) -> Option<ObjectId> {
        match self.second {
            Param::Object(t) => Some(t),
            _ => None,
        }
    }

    /// The failure this action meets in every state because of what its objects are, if any.
    /// The executor checks this first, and the action space drops the actions that fail it.
    pub fn static_check(&self) -> Result<(), Failure> {
        let o = self.object;
        let target = self.target();
        if target == Some(o) {
            return Err(Failure::SameObject(o));
        }
        match self.kind {
            ActionKind::MoveTo => Ok(()),
            ActionKind::Pick | ActionKind::Drop => movable(o),
            ActionKind::PushTo => {
                movable(o)?;
                let t = target.expect("pushTo has a target");
                if t == catalog::id("floor") || t == catalog::id("walls") {
                    return Err(Failure::NoPushTarget(t));
                }
                Ok(())
            }
            ActionKind::PickNPlaceAonB => {
                movable(o)?;
                let t = target.expect("pickNplaceAonB has a target");
                if t.has(UNEVEN_TOP) {
                    return Err(Failure::UnevenTop(t));
                }
                if t.spec().supports.is_empty() {
                    return Err(Failure::NotASurface(t));
                }
                if !fits_somewhere(o, t) {
                    return Err(Failure::TargetTooSmall {
                        object: o,
                        target: t,
                    });
                }
                Ok(())
            }
            ActionKind::ClimbUp | ActionKind::ClimbDown => {
                if o == catalog::id("stool") {
                    Ok(())
                } else {
                    Err(Failure::NotClimbable(o))
                }
            }
            ActionKind::Clean => {
                if o.has(IS_DIRTY) {
                    Ok(())
                } else {
                    Err(Failure::NotCleanable(o))
                }
            }
            ActionKind::ChangeState => {
                let Param::State(s) = self.second else {
                    unreachable!("changeState has a state")
                };
                let ok = match s {
                    TargetState::Open | TargetState::Close => o.has(CAN_OPEN),
                    TargetState::On | TargetState::Off => o.has(SWITCHABLE),
                };
                if ok {
                    Ok(())
                } else {
                    Err(Failure::InvalidState(o, s))
                }
            }
            ActionKind::Apply => {
                if !o.has(CAN_APPLY) {
                    return Err(Failure::NotApplicable(o));
                }
                let p = target.expect("apply has a target");
                if p.has(STICKABLE) {
                    Ok(())
                } else {
                    Err(Failure::NotStickable(p))
                }
            }
            ActionKind::Stick => {
                if !o.has(STICKABLE) {
                    return Err(Failure::NotStickable(o));
                }
                let w = target.expect("stick has a target");
                if w == catalog::id("walls") {
                    Ok(())
                } else {
                    Err(Failure::NotAWall(w))
                }
            }
        }
    }
}

impl std::fmt::Display for Action {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text())
    }
}

fn movable(o: ObjectId) -> Result<(), Failure> {
    if o.has(MOVABLE) {
        Ok(())
    } else {
        Err(Failure::NotMovable(o))
    }
}

/// Whether `o` fits on or in one of `t`'s support regions, upright, in either of the two
/// horizontal orientations aligned with `t`.
fn fits_somewhere(o: ObjectId, t: ObjectId) -> bool {
    let half = o.spec().half_extents();
    t.spec().supports.iter().any(|r| {
        let fits_height = 2.0 * half[2] <= r.clearance;
        let straight = half[0] <= r.half[0] && half[1] <= r.half[1];
        let turned = half[1] <= r.half[0] && half[0] <= r.half[1];
        fits_height && (straight || turned)
    })
}

/// Every combination of action names and typed parameters, with stable ids, and the subset
/// that can execute in some state.
pub struct ActionSpace {
    all: Vec<Action>,
    executable: Vec<u32>,
}

impl ActionSpace {
    /// Enumerates the space. Ids are positions in a fixed order (action name, then object 1,
    /// then object 2 or state), so they never change while the catalog does not.
    pub fn new() -> ActionSpace {
        let mut all = Vec::new();
        for kind in ActionKind::ALL {
            for o in ObjectId::all() {
                match kind.signature() {
                    Signature::Object => all.push(Action::one(kind, o)),
                    Signature::ObjectObject => {
                        all.extend(ObjectId::all().map(|t| Action::two(kind, o, t)))
                    }
                    Signature::ObjectState => all.extend(TargetState::ALL.map(|s| Action {
                        kind,
                        object: o,
                        second: Param::State(s),
                    })),
                }
            }
        }
        let executable = (0..all.len() as u32)
            .filter(|&i| all[i as usize].static_check().is_ok())
            .collect();
        ActionSpace { all, executable }
    }

    /// How many actions were enumerated.
    pub fn enumerated(&self) -> usize {
        self.all.len()
    }

    /// The ids of the actions that can execute in some state, ascending.
    pub fn executable(&self) -> &[u32] {
        &self.executable
    }

    /// The action with this id.
    pub fn get(&self, id: u32) -> Option<Action> {
        self.all.get(id as usize).copied()
    }

    /// The id of an action.
    pub fn id_of(&self, action: &Action) -> u32 {
        // The enumeration order is arithmetic, so the id is computed rather than searched.
        let n = OBJECTS.len() as u32;
        let mut base = 0u32;
        for kind in ActionKind::ALL {
            let per_object = match kind.signature() {
                Signature::Object => 1,
                Signature::ObjectObject => n,
                Signature::ObjectState => TargetState::ALL.len() as u32,
            };
            if kind == action.kind {
                let second = match action.second {
                    Param::None => 0,
                    Param::Object(t) => t.0 as u32,
                    Param::State(s) => s as u32,
                };
                return base + action.object.0 as u32 * per_object + second;
            }
            base += n * per_object;
        }
        unreachable!("every kind is in ActionKind::ALL")
    }
}

impl Default for ActionSpace {
    fn default() -> Self {
        ActionSpace::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trips_for_every_action() {
        let space = ActionSpace::new();
        for id in 0..space.enumerated() as u32 {
            let a = space.get(id).unwrap();
            assert_eq!(Action::parse(&a.text()).unwrap(), a);
            assert_eq!(space.id_of(&a), id);
        }
    }

    #[test]
    fn parse_examples_and_errors_name_the_bad_part() {
        let a = Action::parse(" pickNplaceAonB( book ,table2 ) ").unwrap();
        assert_eq!(a.text(), "pickNplaceAonB(book, table2)");
        assert_eq!(
            Action::parse("changeState(fridge, open)").unwrap().second,
            Param::State(TargetState::Open)
        );
        let e = Action::parse("fly(book)").unwrap_err();
        assert!(e.to_string().contains("\"fly\""), "{e}");
        let e = Action::parse("pick(unicorn)").unwrap_err();
        assert!(
            matches!(e, ParseActionError::UnknownObject { position: 1, .. }),
            "{e}"
        );
        let e = Action::parse("pushTo(book, moon)").unwrap_err();
        assert!(
            e.to_string().contains("parameter 2") && e.to_string().contains("moon"),
            "{e}"
        );
        let e = Action::parse("changeState(fridge, ajar)").unwrap_err();
        assert!(e.to_string().contains("ajar"), "{e}");
        assert!(matches!(
            Action::parse("pick(book, table)").unwrap_err(),
            ParseActionError::Arity {
                expected: 1,
                got: 2,
                ..
            }
        ));
        assert!(matches!(
            Action::parse("pick book").unwrap_err(),
            ParseActionError::Syntax(_)
        ));
        assert!(matches!(
            Action::parse("pickNplaceAonB(book,)").unwrap_err(),
            ParseActionError::Arity { .. }
        ));
    }

    #[test]
    fn executable_filter_uses_the_static_rules() {
        let space = ActionSpace::new();
        assert_eq!(space.enumerated(), 35 * 35 * 4 + 35 * 6 + 35 * 4);
        let exec: Vec<String> = space
            .executable()
            .iter()
            .map(|&i| space.get(i).unwrap().text())
            .collect();
        assert!(exec.contains(&"pickNplaceAonB(book, table2)".to_string()));
        assert!(exec.contains(&"changeState(fridge, open)".to_string()));
        assert!(!exec.contains(&"changeState(apple, open)".to_string()));
        assert!(!exec.contains(&"pickNplaceAonB(book, apple)".to_string()));
        assert!(
            !exec.contains(&"pickNplaceAonB(box, cube_red)".to_string()),
            "a box does not fit on a cube"
        );
        assert!(exec.contains(&"stick(paper, walls)".to_string()));
        assert!(exec.len() < space.enumerated() / 2);
    }
}
