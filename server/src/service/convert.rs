//! Conversions between the scene library's types and the `tal.v1` messages. Scene graphs that
//! come in from clients (goals, task starts) are validated here, so the rest of the service
//! only ever sees graphs of this house. Rust clients use [`graph_from_proto`] to get the
//! scene library's [`SceneGraph`] (with its `facts()`) back from an observation.

use tal_proto::v1 as pb;

use super::error::ServiceError;
use crate::scene::{
    Action, ActionSpace, Edge, GoalReport, Mismatch, Node, ObjectId, Param, ROBOT_NAME, Relation,
    STATE_NAMES, SceneGraph, StepOutcome, TargetState,
};
use tal_vocab::Fact;

/// Nodes in every scene graph: the 35 objects, then the robot.
const NODES: usize = 36;

/// The scene graph as a message (packed columns, node names implied by the order).
pub fn graph_to_proto(graph: &SceneGraph) -> pb::SceneGraph {
    let n = graph.nodes.len();
    let mut g = pb::SceneGraph {
        state_bits: Vec::with_capacity(n),
        sizes: Vec::with_capacity(3 * n),
        positions: Vec::with_capacity(3 * n),
        orientations: Vec::with_capacity(4 * n),
        edge_from: Vec::with_capacity(graph.edges.len()),
        edge_to: Vec::with_capacity(graph.edges.len()),
        edge_relation: Vec::with_capacity(graph.edges.len()),
    };
    for node in &graph.nodes {
        g.state_bits.push(
            node.states
                .iter()
                .enumerate()
                .fold(0, |bits, (i, &on)| bits | ((on as u32) << i)),
        );
        g.sizes.extend(node.size);
        g.positions.extend(node.position);
        g.orientations.extend(node.orientation);
    }
    for e in &graph.edges {
        g.edge_from.push(e.from as u32);
        g.edge_to.push(e.to as u32);
        g.edge_relation.push(relation_to_proto(e.relation) as i32);
    }
    g
}

fn relation_to_proto(r: Relation) -> pb::Relation {
    match r {
        Relation::Close => pb::Relation::Close,
        Relation::Inside => pb::Relation::Inside,
        Relation::On => pb::Relation::On,
        Relation::Stuck => pb::Relation::Stuck,
    }
}

fn node_name(index: usize) -> &'static str {
    ObjectId::from_index(index).map_or(ROBOT_NAME, ObjectId::name)
}

/// A scene graph from a message, checked to be a graph of this house: 36 nodes with 3/3/4
/// finite floats each and known states, edges of known relations between nodes.
pub fn graph_from_proto(
    field: &'static str,
    graph: &pb::SceneGraph,
) -> Result<SceneGraph, ServiceError> {
    let bad = |problem: String| ServiceError::BadObservation { field, problem };
    let columns = [
        ("state_bits", graph.state_bits.len(), 1),
        ("sizes", graph.sizes.len(), 3),
        ("positions", graph.positions.len(), 3),
        ("orientations", graph.orientations.len(), 4),
    ];
    for (name, len, per_node) in columns {
        if len != NODES * per_node {
            return Err(bad(format!(
                "{name} has {len} values; a scene graph of the house has {NODES} nodes (35 objects, then the robot) with {per_node} each"
            )));
        }
    }
    let finite = |name: &str, values: &[f32], per_node: usize| match values
        .iter()
        .position(|v| !v.is_finite())
    {
        Some(k) => Err(bad(format!(
            "{name}: node {} ({}) has {}",
            k / per_node,
            node_name(k / per_node),
            values[k]
        ))),
        None => Ok(()),
    };
    finite("sizes", &graph.sizes, 3)?;
    finite("positions", &graph.positions, 3)?;
    finite("orientations", &graph.orientations, 4)?;
    let mut nodes = Vec::with_capacity(NODES);
    for (i, &bits) in graph.state_bits.iter().enumerate() {
        if bits >> STATE_NAMES.len() != 0 {
            return Err(bad(format!(
                "state_bits of node {i} ({}) is {bits:#x}, which sets bits above the 28 states",
                node_name(i)
            )));
        }
        let column = |values: &[f32], per_node: usize, k: usize| values[per_node * i + k];
        nodes.push(Node {
            name: node_name(i).to_string(),
            states: std::array::from_fn(|s| bits & (1 << s) != 0),
            size: std::array::from_fn(|k| column(&graph.sizes, 3, k)),
            position: std::array::from_fn(|k| column(&graph.positions, 3, k)),
            orientation: std::array::from_fn(|k| column(&graph.orientations, 4, k)),
        });
    }
    let edges_len = graph.edge_from.len();
    if graph.edge_to.len() != edges_len || graph.edge_relation.len() != edges_len {
        return Err(bad(format!(
            "edge_from, edge_to and edge_relation must have one value per edge; they have {}, {} and {}",
            edges_len,
            graph.edge_to.len(),
            graph.edge_relation.len()
        )));
    }
    let mut edges = Vec::with_capacity(edges_len);
    for k in 0..edges_len {
        let (from, to, relation) = (
            graph.edge_from[k] as usize,
            graph.edge_to[k] as usize,
            graph.edge_relation[k],
        );
        let relation = match pb::Relation::try_from(relation) {
            Ok(pb::Relation::Close) => Relation::Close,
            Ok(pb::Relation::Inside) => Relation::Inside,
            Ok(pb::Relation::On) => Relation::On,
            Ok(pb::Relation::Stuck) => Relation::Stuck,
            Ok(pb::Relation::Unspecified) | Err(_) => {
                return Err(bad(format!(
                    "edge {k} has relation {relation}, not CLOSE/INSIDE/ON/STUCK"
                )));
            }
        };
        if from >= NODES || to >= NODES {
            return Err(bad(format!(
                "edge {k} goes from node {from} to node {to}; nodes run from 0 to {}",
                NODES - 1
            )));
        }
        edges.push(Edge { from, to, relation });
    }
    edges.sort();
    edges.dedup();
    Ok(SceneGraph { nodes, edges })
}

/// The longest action text the server reads (the longest action's is 40 bytes, and a test
/// keeps this at least four times that, so spacing variations fit). Longer texts are refused before they are parsed, so no
/// error message echoes more than this.
pub const MAX_ACTION_TEXT_BYTES: usize = 256;

/// The action an `ActionRef` names (by id, or by a text of at most [`MAX_ACTION_TEXT_BYTES`]).
pub fn action_from_proto(
    space: &ActionSpace,
    action: Option<&pb::ActionRef>,
) -> Result<Action, ServiceError> {
    match action.and_then(|a| a.action.as_ref()) {
        None => Err(ServiceError::MissingField("action (an id or a text)")),
        Some(pb::action_ref::Action::Id(id)) => {
            space.get(*id).ok_or(ServiceError::ActionIdOutOfRange {
                id: *id,
                enumerated: space.enumerated() as u32,
            })
        }
        Some(pb::action_ref::Action::Text(text)) if text.len() > MAX_ACTION_TEXT_BYTES => {
            Err(ServiceError::ActionTextTooLong {
                bytes: text.len(),
                max: MAX_ACTION_TEXT_BYTES,
            })
        }
        Some(pb::action_ref::Action::Text(text)) => {
            Action::parse(text).map_err(|error| ServiceError::BadActionText {
                text: text.clone(),
                error,
            })
        }
    }
}

/// One action of the action space as a message.
pub fn action_info(space: &ActionSpace, id: u32) -> pb::ActionInfo {
    let a = space.get(id).expect("ids come from the space");
    let (target, state) = match a.second {
        Param::None => (String::new(), pb::TargetState::Unspecified),
        Param::Object(t) => (t.name().to_string(), pb::TargetState::Unspecified),
        Param::State(s) => (String::new(), target_state_to_proto(s)),
    };
    pb::ActionInfo {
        id,
        name: a.kind.name().to_string(),
        object: a.object.name().to_string(),
        target,
        state: state as i32,
        text: a.text(),
    }
}

fn target_state_to_proto(s: TargetState) -> pb::TargetState {
    match s {
        TargetState::Open => pb::TargetState::Open,
        TargetState::Close => pb::TargetState::Close,
        TargetState::On => pb::TargetState::On,
        TargetState::Off => pb::TargetState::Off,
    }
}

/// A step's outcome as a message.
pub fn outcome_to_proto(space: &ActionSpace, outcome: &StepOutcome) -> pb::Outcome {
    let (failure, failure_code, failure_message) = match &outcome.result {
        Ok(()) => (pb::FailureReason::Unspecified, String::new(), String::new()),
        Err(f) => (
            failure_reason(f.code()),
            f.code().to_string(),
            f.to_string(),
        ),
    };
    pb::Outcome {
        action_id: space.id_of(&outcome.action),
        action_text: outcome.action.text(),
        ok: outcome.result.is_ok(),
        failure: failure as i32,
        failure_code,
        failure_message,
        settle_ticks: outcome.ticks,
        still: outcome.still,
        escaped: outcome
            .escaped
            .iter()
            .map(|o| o.name().to_string())
            .collect(),
    }
}

/// The wire enum of a failure code: `too_far` is `FAILURE_REASON_TOO_FAR`. The scene's
/// `Failure::code` is the one exhaustive list; a test checks that the proto knows every code.
pub fn failure_reason(code: &str) -> pb::FailureReason {
    pb::FailureReason::from_str_name(&format!("FAILURE_REASON_{}", code.to_ascii_uppercase()))
        .unwrap_or(pb::FailureReason::Unspecified)
}

/// A goal report as a message.
pub fn goal_status(report: &GoalReport, task_objects: &[String]) -> pb::GoalStatus {
    pb::GoalStatus {
        reached: report.reached,
        mismatches: report
            .mismatches
            .iter()
            .map(|m| pb::Mismatch {
                object: m.object().to_string(),
                message: m.to_string(),
                reference: match m {
                    Mismatch::Distance { reference, .. } => reference.clone(),
                    _ => String::new(),
                },
            })
            .collect(),
        task_objects: task_objects.to_vec(),
        unmet_facts: report
            .mismatches
            .iter()
            .filter_map(|m| match m {
                Mismatch::Fact { fact, .. } => Some(fact.clone()),
                _ => None,
            })
            .collect(),
    }
}

/// Most facts one goal may have.
pub const MAX_GOAL_FACTS: usize = 64;
/// Longest fact text, in bytes (the longest fact is under 40); longer ones are refused unread.
pub const MAX_FACT_BYTES: usize = 128;

/// The facts of a fact goal, or why they are refused (naming the fact and the bad word).
pub fn goal_facts_from_proto(goal: &pb::GoalFacts) -> Result<Vec<Fact>, ServiceError> {
    let bad = |problem: String| ServiceError::BadGoalFacts { problem };
    if goal.facts.is_empty() {
        return Err(bad("it has no facts; give at least one".into()));
    }
    if goal.facts.len() > MAX_GOAL_FACTS {
        return Err(bad(format!(
            "it has {} facts, more than {MAX_GOAL_FACTS}",
            goal.facts.len()
        )));
    }
    if let Some((i, text)) = goal
        .facts
        .iter()
        .enumerate()
        .find(|(_, t)| t.len() > MAX_FACT_BYTES)
    {
        return Err(bad(format!(
            "facts[{i}] is {} bytes; a fact is at most {MAX_FACT_BYTES}",
            text.len()
        )));
    }
    Fact::parse_all(&goal.facts).map_err(|(i, error)| bad(format!("facts[{i}]: {error}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_overlong_action_text_is_refused_unread_and_not_echoed() {
        let space = ActionSpace::new();
        let longest = (0..space.enumerated() as u32)
            .filter_map(|id| space.get(id))
            .map(|a| a.text().len())
            .max()
            .unwrap();
        assert!(
            4 * longest <= MAX_ACTION_TEXT_BYTES,
            "longest action text: {longest} bytes"
        );
        let text = |t: String| pb::ActionRef {
            action: Some(pb::action_ref::Action::Text(t)),
        };
        let huge = text(format!("pick({})", "x".repeat(5 << 20)));
        let error = action_from_proto(&space, Some(&huge)).unwrap_err();
        assert!(matches!(error, ServiceError::ActionTextTooLong { .. }));
        let message = tonic::Status::from(error).message().to_string();
        assert!(
            message.len() < 200 && message.contains("5242886 bytes"),
            "{message}"
        );
        let bad = text(format!("pick({})", "y".repeat(MAX_ACTION_TEXT_BYTES - 6)));
        let message = tonic::Status::from(action_from_proto(&space, Some(&bad)).unwrap_err())
            .message()
            .to_string();
        assert!(
            message.len() < 4 * MAX_ACTION_TEXT_BYTES,
            "a parse error echoes a bounded text: {message}"
        );
    }
    use crate::scene::Scene;

    #[test]
    fn graphs_round_trip_exactly() {
        let graph = Scene::new(3).observe();
        assert_eq!(
            graph_from_proto("g", &graph_to_proto(&graph)).unwrap(),
            graph
        );
    }

    #[test]
    fn foreign_graphs_are_refused_with_the_bad_part_named() {
        let good = graph_to_proto(&Scene::new(3).observe());
        let refusal = |edit: &dyn Fn(&mut pb::SceneGraph)| {
            let mut g = good.clone();
            edit(&mut g);
            graph_from_proto("goal", &g).unwrap_err().to_string()
        };
        let e = refusal(&|g| {
            g.state_bits.pop();
        });
        assert!(
            e.starts_with("goal: state_bits has 35 values") && e.contains("36 nodes"),
            "{e}"
        );
        let e = refusal(&|g| g.positions[7] = f32::NAN);
        assert!(e.contains("positions: node 2 (door) has NaN"), "{e}");
        let e = refusal(&|g| {
            g.orientations.pop();
        });
        assert!(e.contains("orientations has 143 values"), "{e}");
        let e = refusal(&|g| g.state_bits[4] = 1 << 30);
        assert!(
            e.contains("node 4 (cupboard)") && e.contains("above the 28 states"),
            "{e}"
        );
        let e = refusal(&|g| g.edge_to[0] = 99);
        assert!(e.contains("to node 99"), "{e}");
        let e = refusal(&|g| g.edge_relation[0] = 0);
        assert!(e.contains("relation 0"), "{e}");
        let e = refusal(&|g| {
            g.edge_to.pop();
        });
        assert!(e.contains("one value per edge"), "{e}");
    }

    #[test]
    fn every_failure_seen_on_a_random_walk_has_its_wire_reason() {
        use crate::scene::random_walk::{WalkConfig, random_walk};
        let mut seen = std::collections::BTreeSet::new();
        let cfg = WalkConfig {
            seed: 5,
            actions: 400,
            check_every: 0,
            ..WalkConfig::default()
        };
        random_walk(&cfg, |_, outcome, _| {
            if let Err(f) = &outcome.result {
                seen.insert(f.code());
            }
        });
        assert!(
            seen.len() >= 8,
            "the walk should meet many reasons: {seen:?}"
        );
        for code in seen {
            let reason = failure_reason(code);
            assert_ne!(
                reason,
                pb::FailureReason::Unspecified,
                "{code} is missing from FailureReason in scene.proto"
            );
            assert_eq!(
                reason.as_str_name(),
                format!("FAILURE_REASON_{}", code.to_ascii_uppercase())
            );
        }
    }
}
