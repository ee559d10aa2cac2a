//! What an exploration reached: states, edges, distinct actions, counts per action name and per
//! object, failures by reason, wall time; saved as JSON and drawn as bar charts (paper Fig. 9).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::Result;
use serde::Serialize;

use tal_vocab::{ActionSpace, Param};

use crate::harness::files::write_atomic;
use crate::harness::kg::KnowledgeGraph;
use crate::harness::plot::bar_chart;

/// The statistics of a knowledge graph.
#[derive(Clone, Debug, Serialize)]
pub struct ExploreStats {
    /// Nodes (reached states, the initial one included).
    pub states: i64,
    /// Edges (successful actions).
    pub edges: usize,
    /// Different actions among the edges.
    pub distinct_actions: usize,
    /// Rounds finished.
    pub rounds: u32,
    /// Wall time of the rounds, seconds.
    pub wall_secs: f64,
    /// Edges per action name.
    pub by_action: BTreeMap<String, u64>,
    /// Edges per object (each object parameter of the action counts).
    pub by_object: BTreeMap<String, u64>,
    /// Failed attempts per reason code.
    pub failures_by_reason: BTreeMap<String, u64>,
}

/// An action's name and object parameters, from the action space: `pushTo(box, stick)` →
/// (`pushTo`, [box, stick]); the state of `changeState(fridge, open)` is not an object.
pub fn name_and_objects(space: &ActionSpace, action_id: u32) -> (&'static str, Vec<&'static str>) {
    let a = space
        .get(action_id)
        .expect("knowledge-graph edges hold ids of the action space");
    let mut objects = vec![a.object.name()];
    if let Param::Object(t) = a.second {
        objects.push(t.name());
    }
    (a.kind.name(), objects)
}

impl ExploreStats {
    /// Computes them from the knowledge graph.
    pub fn of(kg: &KnowledgeGraph) -> Result<ExploreStats> {
        let edges = kg.edges()?;
        let space = ActionSpace::new();
        let mut by_action = BTreeMap::new();
        let mut by_object = BTreeMap::new();
        for e in &edges {
            let (name, objects) = name_and_objects(&space, e.action_id);
            *by_action.entry(name.to_string()).or_insert(0) += 1;
            for o in objects {
                *by_object.entry(o.to_string()).or_insert(0) += 1;
            }
        }
        Ok(ExploreStats {
            states: kg.node_count()?,
            edges: edges.len(),
            distinct_actions: edges
                .iter()
                .map(|e| e.action_id)
                .collect::<BTreeSet<_>>()
                .len(),
            rounds: kg.finished_rounds()?,
            wall_secs: kg.explore_secs()?,
            by_action,
            by_object,
            failures_by_reason: kg.failures_by_reason()?,
        })
    }

    /// Writes `stats.json`, `actions.svg` and `objects.svg` into `dir`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        write_atomic(
            &dir.join("stats.json"),
            serde_json::to_string_pretty(self)?.as_bytes(),
        )?;
        bar_chart(
            &dir.join("actions.svg"),
            "Successful actions per action name",
            &self.by_action,
        )?;
        bar_chart(
            &dir.join("objects.svg"),
            "Interactions per object",
            &self.by_object,
        )?;
        Ok(())
    }

    /// A readable summary.
    pub fn summary(&self) -> String {
        let top = |m: &BTreeMap<String, u64>, n: usize| {
            let mut v: Vec<_> = m.iter().collect();
            v.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
            v.into_iter()
                .take(n)
                .map(|(k, c)| format!("{k} {c}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "{} states, {} edges, {} distinct actions, {} rounds in {:.1} s\nactions: {}\nobjects (top 10): {}\nfailures (top 6): {}",
            self.states,
            self.edges,
            self.distinct_actions,
            self.rounds,
            self.wall_secs,
            top(&self.by_action, 11),
            top(&self.by_object, 10),
            top(&self.failures_by_reason, 6)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::name_and_objects;
    use tal_vocab::{Action, ActionSpace};

    #[test]
    fn actions_give_their_name_and_objects() {
        let space = ActionSpace::new();
        let parts =
            |text: &str| name_and_objects(&space, space.id_of(&Action::parse(text).unwrap()));
        assert_eq!(
            parts("pushTo(box, stick)"),
            ("pushTo", vec!["box", "stick"])
        );
        assert_eq!(
            parts("changeState(fridge, open)"),
            ("changeState", vec!["fridge"])
        );
        assert_eq!(parts("climbUp(stool)"), ("climbUp", vec!["stool"]));
    }
}
