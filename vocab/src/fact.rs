//! Facts a person can write about the house, in the very text the scene graph's facts are
//! printed in (`tal-scene observe`): `milk Inside fridge`, `robot Close couch`, `fridge is Close`,
//! `light is Off`, each optionally negated (`not book On table`). A goal may be a few such facts
//! instead of a whole goal state (issue 19): the server checks only them, and the agent plans
//! towards a state where they hold.
//!
//! The server and the agent both parse and check facts with this module, against whatever graph
//! type they hold (the [`FactSource`] trait), so they cannot disagree on what a fact means.

use std::fmt;

use crate::catalog::{OBJECTS, ObjectId, ROBOT_NAME};
use crate::states::{Relation, STATE_NAMES, State};

/// The robot's node index in a scene graph (after the 35 objects).
pub const ROBOT_NODE: usize = OBJECTS.len();

/// What a fact says of its subject.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Predicate {
    /// An edge `subject relation target`.
    Relation {
        /// The edge's relation.
        relation: Relation,
        /// The edge's target node.
        target: usize,
    },
    /// `subject is State`.
    State(State),
}

/// One fact, positive or negated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Fact {
    /// The node the fact is about (an object's index, or [`ROBOT_NODE`]).
    pub subject: usize,
    /// What it says.
    pub predicate: Predicate,
    /// False for `not ...`: the fact must not hold.
    pub holds: bool,
}

/// A graph facts can be checked against: the scene library's graph and the wire message both
/// implement it.
pub trait FactSource {
    /// Whether the graph has the edge `from relation to`.
    fn has_edge(&self, from: usize, relation: Relation, to: usize) -> bool;
    /// Whether `node` has `state`.
    fn has_state(&self, node: usize, state: State) -> bool;
}

/// Why a text is not a fact; each message names the word to fix.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ParseFactError {
    /// The text has the wrong shape.
    #[error(
        "`{0}` is not a fact: write `A Relation B` (Relation one of Close, Inside, On, Stuck) or `A is State`, optionally after `not`"
    )]
    Shape(String),
    /// A word that should name an object or the robot does not.
    #[error("`{text}`: `{word}` is not an object of the house nor `robot`")]
    UnknownObject {
        /// The fact's text.
        text: String,
        /// The bad word.
        word: String,
    },
    /// The middle word is neither a relation nor `is`.
    #[error("`{text}`: `{word}` is not a relation (Close, Inside, On, Stuck) nor `is`")]
    UnknownRelation {
        /// The fact's text.
        text: String,
        /// The bad word.
        word: String,
    },
    /// The last word of an `is` fact is not a state the house changes.
    #[error(
        "`{text}`: `{word}` is not a state the house changes ({})",
        changeable_state_names()
    )]
    UnknownState {
        /// The fact's text.
        text: String,
        /// The bad word.
        word: String,
    },
    /// An edge from a node to itself.
    #[error("`{text}`: an object cannot be {relation} itself")]
    SameObject {
        /// The fact's text.
        text: String,
        /// The relation.
        relation: &'static str,
    },
}

/// States that can change in the house and so can be asked for: the factory states (Welded,
/// Drilled, ...) never change, and Same/Different_Height follow the robot's height (the
/// scene graph's printed facts leave them out for the same reason).
pub fn changeable_state(state: State) -> bool {
    (state as usize) < State::Welded as usize
}

fn changeable_state_names() -> String {
    STATE_NAMES[..State::Welded as usize].join(", ")
}

fn states() -> impl Iterator<Item = State> {
    use State::*;
    [
        Outside, Inside, On, Off, Close, Open, Up, Down, Sticky, NonSticky, Dirty, Clean, Grabbed,
        Free,
    ]
    .into_iter()
}

/// A node's name: an object's, or `robot`.
pub fn node_name(node: usize) -> &'static str {
    ObjectId::from_index(node).map_or(ROBOT_NAME, ObjectId::name)
}

/// The node called `name` (an object or `robot`), ignoring case.
pub fn node_from_name(name: &str) -> Option<usize> {
    let name = name.to_ascii_lowercase();
    if name == ROBOT_NAME {
        return Some(ROBOT_NODE);
    }
    ObjectId::from_name(&name).map(ObjectId::index)
}

impl Fact {
    /// Parses one fact (see the module comment); words may be in any case.
    pub fn parse(text: &str) -> Result<Fact, ParseFactError> {
        let mut words: Vec<&str> = text.split_whitespace().collect();
        let holds = !words.first().is_some_and(|w| w.eq_ignore_ascii_case("not"));
        if !holds {
            words.remove(0);
        }
        let &[subject, middle, last] = words.as_slice() else {
            return Err(ParseFactError::Shape(text.trim().to_string()));
        };
        let text = text.trim().to_string();
        let node = |word: &str| {
            node_from_name(word).ok_or_else(|| ParseFactError::UnknownObject {
                text: text.clone(),
                word: word.to_string(),
            })
        };
        let subject = node(subject)?;
        let predicate = if middle.eq_ignore_ascii_case("is") {
            let state = states()
                .find(|s| s.name().eq_ignore_ascii_case(last))
                .ok_or_else(|| ParseFactError::UnknownState {
                    text: text.clone(),
                    word: last.to_string(),
                })?;
            Predicate::State(state)
        } else {
            let relation = Relation::ALL
                .into_iter()
                .find(|r| r.name().eq_ignore_ascii_case(middle))
                .ok_or_else(|| ParseFactError::UnknownRelation {
                    text: text.clone(),
                    word: middle.to_string(),
                })?;
            let target = node(last)?;
            if target == subject {
                return Err(ParseFactError::SameObject {
                    text,
                    relation: relation.name(),
                });
            }
            Predicate::Relation { relation, target }
        };
        Ok(Fact {
            subject,
            predicate,
            holds,
        })
    }

    /// Parses every text, or fails at the first bad one, naming its position (`facts[1]`).
    pub fn parse_all<S: AsRef<str>>(texts: &[S]) -> Result<Vec<Fact>, (usize, ParseFactError)> {
        texts
            .iter()
            .enumerate()
            .map(|(i, t)| Fact::parse(t.as_ref()).map_err(|e| (i, e)))
            .collect()
    }

    /// Whether the fact is true in `graph`.
    pub fn is_true_in(&self, graph: &impl FactSource) -> bool {
        let present = match self.predicate {
            Predicate::Relation { relation, target } => {
                graph.has_edge(self.subject, relation, target)
            }
            Predicate::State(state) => graph.has_state(self.subject, state),
        };
        present == self.holds
    }

    /// The nodes the fact names (its subject and, for an edge, its target).
    pub fn nodes(&self) -> impl Iterator<Item = usize> {
        let target = match self.predicate {
            Predicate::Relation { target, .. } => Some(target),
            Predicate::State(_) => None,
        };
        std::iter::once(self.subject).chain(target)
    }
}

/// The canonical text, which [`Fact::parse`] reads back.
impl fmt::Display for Fact {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.holds {
            f.write_str("not ")?;
        }
        let subject = node_name(self.subject);
        match self.predicate {
            Predicate::Relation { relation, target } => {
                write!(f, "{subject} {} {}", relation.name(), node_name(target))
            }
            Predicate::State(state) => write!(f, "{subject} is {}", state.name()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A graph of explicit edges and states.
    struct Graph {
        edges: Vec<(usize, Relation, usize)>,
        states: Vec<(usize, State)>,
    }

    impl FactSource for Graph {
        fn has_edge(&self, from: usize, relation: Relation, to: usize) -> bool {
            self.edges.contains(&(from, relation, to))
        }
        fn has_state(&self, node: usize, state: State) -> bool {
            self.states.contains(&(node, state))
        }
    }

    fn id(name: &str) -> usize {
        node_from_name(name).unwrap()
    }

    #[test]
    fn facts_parse_in_the_scene_graphs_own_text_and_print_back() {
        for text in [
            "milk Inside fridge",
            "robot Close couch",
            "fridge is Close",
            "light is Off",
            "not book On table",
            "paper Stuck walls",
            "big-tray On table2",
        ] {
            assert_eq!(Fact::parse(text).unwrap().to_string(), text);
        }
        let fact = Fact::parse("  NOT Milk inside FRIDGE ").unwrap();
        assert_eq!(fact.to_string(), "not milk Inside fridge");
        assert!(!fact.holds);
        assert_eq!(
            fact.predicate,
            Predicate::Relation {
                relation: Relation::Inside,
                target: id("fridge")
            }
        );
        assert_eq!(Fact::parse("robot is Up").unwrap().subject, ROBOT_NODE);
    }

    #[test]
    fn a_bad_fact_is_refused_naming_the_bad_word() {
        let err = |t: &str| Fact::parse(t).unwrap_err().to_string();
        assert!(err("milk Insde fridge").contains("`Insde` is not a relation"));
        assert!(err("milkk Inside fridge").contains("`milkk` is not an object"));
        assert!(err("milk Inside fridgee").contains("`fridgee` is not an object"));
        assert!(err("light is Of").contains("`Of` is not a state"));
        assert!(err("table is Welded").contains("`Welded` is not a state the house changes"));
        assert!(err("robot is Same_Height").contains("`Same_Height`"));
        assert!(err("milk On milk").contains("cannot be On itself"));
        for shape in [
            "",
            "not",
            "milk Inside",
            "milk is in the fridge",
            "not not milk On table",
        ] {
            assert!(
                err(shape).contains("is not a fact"),
                "{shape}: {}",
                err(shape)
            );
        }
        let (at, _) = Fact::parse_all(&["light is Off", "light is Dim"]).unwrap_err();
        assert_eq!(at, 1);
    }

    #[test]
    fn a_fact_is_checked_against_a_graph_and_negation_inverts_it() {
        let graph = Graph {
            edges: vec![(id("milk"), Relation::Inside, id("fridge"))],
            states: vec![(id("light"), State::Off)],
        };
        let holds = |t: &str| Fact::parse(t).unwrap().is_true_in(&graph);
        assert!(holds("milk Inside fridge"));
        assert!(!holds("not milk Inside fridge"));
        assert!(!holds("fridge Inside milk"), "edges are directed");
        assert!(holds("light is Off"));
        assert!(!holds("light is On"));
        assert!(holds("not book On table"));
        let nodes: Vec<usize> = Fact::parse("milk Inside fridge").unwrap().nodes().collect();
        assert_eq!(nodes, vec![id("milk"), id("fridge")]);
    }
}
