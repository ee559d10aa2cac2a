//! Conversions between the scene library's types and the `tal.v1` messages. Scene graphs that
//! come in from clients (goals, task starts) are validated here, so the rest of the service
//! only ever sees graphs of this house.

use tal_proto::v1 as pb;

use super::error::ServiceError;
use crate::scene::{
    Action, ActionSpace, Edge, GoalReport, Node, ObjectId, Param, ROBOT_NAME, Relation, STATE_NAMES, SceneGraph, StepOutcome,
    TargetState,
};

/// Nodes in every scene graph: the 35 objects, then the robot.
const NODES: usize = 36;

/// The scene graph as a message.
pub fn graph_to_proto(graph: &SceneGraph) -> pb::SceneGraph {
    pb::SceneGraph {
        nodes: graph
            .nodes
            .iter()
            .map(|n| pb::Node {
                name: n.name.clone(),
                state_bits: n.states.iter().enumerate().fold(0, |bits, (i, &on)| bits | ((on as u32) << i)),
                size: n.size.to_vec(),
                position: n.position.to_vec(),
                orientation: n.orientation.to_vec(),
            })
            .collect(),
        edges: graph
            .edges
            .iter()
            .map(|e| pb::Edge { from: e.from as u32, to: e.to as u32, relation: relation_to_proto(e.relation) as i32 })
            .collect(),
    }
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

fn floats<const N: usize>(field: &'static str, node: usize, what: &str, values: &[f32]) -> Result<[f32; N], ServiceError> {
    let array: [f32; N] = values.try_into().map_err(|_| ServiceError::BadObservation {
        field,
        problem: format!("node {node} ({}): {what} has {} values, expected {N}", node_name(node), values.len()),
    })?;
    if let Some(v) = array.iter().find(|v| !v.is_finite()) {
        return Err(ServiceError::BadObservation { field, problem: format!("node {node} ({}): {what} has {v}", node_name(node)) });
    }
    Ok(array)
}

/// A scene graph from a message, checked to be a graph of this house: 36 nodes with the
/// catalog's names in order, 3/3/4 finite floats each, known states, edges between nodes.
pub fn graph_from_proto(field: &'static str, graph: &pb::SceneGraph) -> Result<SceneGraph, ServiceError> {
    let bad = |problem: String| ServiceError::BadObservation { field, problem };
    if graph.nodes.len() != NODES {
        return Err(bad(format!("has {} nodes; a scene graph of the house has {NODES} (35 objects, then the robot)", graph.nodes.len())));
    }
    let mut nodes = Vec::with_capacity(NODES);
    for (i, n) in graph.nodes.iter().enumerate() {
        if n.name != node_name(i) {
            return Err(bad(format!("node {i} is named {:?}; node {i} of the house is {:?}", n.name, node_name(i))));
        }
        if n.state_bits >> STATE_NAMES.len() != 0 {
            return Err(bad(format!("node {i} ({}): state_bits {:#x} sets bits above the 28 states", n.name, n.state_bits)));
        }
        nodes.push(Node {
            name: n.name.clone(),
            states: std::array::from_fn(|s| n.state_bits & (1 << s) != 0),
            size: floats(field, i, "size", &n.size)?,
            position: floats(field, i, "position", &n.position)?,
            orientation: floats(field, i, "orientation", &n.orientation)?,
        });
    }
    let mut edges = Vec::with_capacity(graph.edges.len());
    for (k, e) in graph.edges.iter().enumerate() {
        let relation = match pb::Relation::try_from(e.relation) {
            Ok(pb::Relation::Close) => Relation::Close,
            Ok(pb::Relation::Inside) => Relation::Inside,
            Ok(pb::Relation::On) => Relation::On,
            Ok(pb::Relation::Stuck) => Relation::Stuck,
            Ok(pb::Relation::Unspecified) | Err(_) => return Err(bad(format!("edge {k} has relation {}, not CLOSE/INSIDE/ON/STUCK", e.relation))),
        };
        if e.from as usize >= NODES || e.to as usize >= NODES {
            return Err(bad(format!("edge {k} goes from node {} to node {}; nodes run from 0 to {}", e.from, e.to, NODES - 1)));
        }
        edges.push(Edge { from: e.from as usize, to: e.to as usize, relation });
    }
    edges.sort();
    edges.dedup();
    Ok(SceneGraph { nodes, edges })
}

/// The action a request names, by id or by text.
pub fn action_from_proto(space: &ActionSpace, action: Option<&pb::ActionRef>) -> Result<Action, ServiceError> {
    match action.and_then(|a| a.action.as_ref()) {
        None => Err(ServiceError::MissingField("action (an id or a text)")),
        Some(pb::action_ref::Action::Id(id)) => {
            space.get(*id).ok_or(ServiceError::ActionIdOutOfRange { id: *id, enumerated: space.enumerated() as u32 })
        }
        Some(pb::action_ref::Action::Text(text)) => {
            Action::parse(text).map_err(|error| ServiceError::BadActionText { text: text.clone(), error })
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
    pb::ActionInfo { id, name: a.kind.name().to_string(), object: a.object.name().to_string(), target, state: state as i32, text: a.text() }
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
        Err(f) => (failure_reason(f.code()), f.code().to_string(), f.to_string()),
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
        escaped: outcome.escaped.iter().map(|o| o.name().to_string()).collect(),
    }
}

/// The wire enum of a failure code: `too_far` is `FAILURE_REASON_TOO_FAR`. The scene's
/// `Failure::code` is the one exhaustive list; a test checks that the proto knows every code.
pub fn failure_reason(code: &str) -> pb::FailureReason {
    pb::FailureReason::from_str_name(&format!("FAILURE_REASON_{}", code.to_ascii_uppercase())).unwrap_or(pb::FailureReason::Unspecified)
}

/// A goal report as a message.
pub fn goal_status(report: &GoalReport, task_objects: &[String]) -> pb::GoalStatus {
    pb::GoalStatus {
        reached: report.reached,
        mismatches: report.mismatches.iter().map(|m| pb::Mismatch { object: m.object().to_string(), message: m.to_string() }).collect(),
        task_objects: task_objects.to_vec(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    #[test]
    fn graphs_round_trip_exactly() {
        let graph = Scene::new(3).observe();
        assert_eq!(graph_from_proto("g", &graph_to_proto(&graph)).unwrap(), graph);
    }

    #[test]
    fn foreign_graphs_are_refused_with_the_bad_part_named() {
        let good = graph_to_proto(&Scene::new(3).observe());
        let mut g = good.clone();
        g.nodes.pop();
        assert!(graph_from_proto("goal", &g).unwrap_err().to_string().contains("has 35 nodes"));
        let mut g = good.clone();
        g.nodes[4].name = "unicorn".into();
        let e = graph_from_proto("goal", &g).unwrap_err().to_string();
        assert!(e.starts_with("goal: node 4 is named \"unicorn\"") && e.contains("\"paper\""), "{e}");
        let mut g = good.clone();
        g.nodes[2].position = vec![0.0, f32::NAN, 0.0];
        assert!(graph_from_proto("goal", &g).unwrap_err().to_string().contains("position has NaN"));
        let mut g = good.clone();
        g.nodes[2].orientation.pop();
        assert!(graph_from_proto("goal", &g).unwrap_err().to_string().contains("orientation has 3 values, expected 4"));
        let mut g = good.clone();
        g.edges[0].to = 99;
        assert!(graph_from_proto("goal", &g).unwrap_err().to_string().contains("to node 99"));
        let mut g = good;
        g.edges[0].relation = 0;
        assert!(graph_from_proto("goal", &g).unwrap_err().to_string().contains("relation 0"));
    }

    #[test]
    fn every_failure_seen_on_a_random_walk_has_its_wire_reason() {
        use crate::scene::random_walk::{WalkConfig, random_walk};
        let mut seen = std::collections::BTreeSet::new();
        let cfg = WalkConfig { seed: 5, actions: 400, check_every: 0, ..WalkConfig::default() };
        random_walk(&cfg, |_, outcome, _| {
            if let Err(f) = &outcome.result {
                seen.insert(f.code());
            }
        });
        assert!(seen.len() >= 8, "the walk should meet many reasons: {seen:?}");
        for code in seen {
            let reason = failure_reason(code);
            assert_ne!(reason, pb::FailureReason::Unspecified, "{code} is missing from FailureReason in scene.proto");
            assert_eq!(reason.as_str_name(), format!("FAILURE_REASON_{}", code.to_ascii_uppercase()));
        }
    }
}
