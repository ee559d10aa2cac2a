//! Goals a person writes as facts (issue 19): `milk Inside fridge`, `fridge is Close`, `not
//! light is On`. The server checks such a goal as written (`GoalSpec::Facts`); but TAL's
//! networks compare two *states*, so a planner also needs a goal state to aim at. It is
//! *composed* from the knowledge graph: the start's graph, with each object whose facts are
//! unmet taken, node and edges, from the known state nearest the start (fewest differing facts)
//! where that object's facts hold. The AFE compares states object by object, so the features of
//! such a graph are those of the asked-for changes and nothing else; the server still checks the
//! facts themselves. It also composes what exploration never did together ("three cubes in the
//! box" when it only ever put one there at a time), which is what TAL is for. Measured on the
//! household suite, composing beats taking the nearest known state where every fact holds
//! (TAL 14 of 24 tasks against 9, TAL+ 15 against 12): a whole known state carries every other
//! change its exploration made, and the planners then reproduce those too. When some object's
//! facts never held in any known state, there is nothing to aim at, and the task is reported as
//! such.
//!
//! A household task suite (`agent/tasks/household.txt`) is a text file of `name: fact; fact`
//! lines, `#` starting a comment.

use std::collections::BTreeSet;
use std::path::Path;

use anyhow::{Context, Result, bail};
use tal_server::scene::SceneGraph;
use tal_vocab::Fact;

/// One task given as facts.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FactTask {
    /// Its name (a suite line's, or `goal` for `solve --goal`).
    pub name: String,
    /// The facts, as canonical text (what the server is sent).
    pub facts: Vec<String>,
    parsed: Vec<Fact>,
}

/// A fact's positive form's text: the line a state's facts hold when it is present.
fn line_of(fact: &Fact) -> String {
    Fact {
        holds: true,
        ..*fact
    }
    .to_string()
}

impl FactTask {
    /// The task of these fact texts, each parsed (the error names the bad one and its word).
    pub fn new(name: &str, texts: &[String]) -> Result<FactTask> {
        anyhow::ensure!(!texts.is_empty(), "task {name}: it has no facts");
        let parsed = texts
            .iter()
            .map(|t| Fact::parse(t).with_context(|| format!("task {name}")))
            .collect::<Result<Vec<_>>>()?;
        Ok(FactTask {
            name: name.to_string(),
            facts: parsed.iter().map(Fact::to_string).collect(),
            parsed,
        })
    }

    /// The facts that do not hold in a state whose fact lines `has_line` answers for
    /// (`SceneGraph::facts`, or a knowledge-graph node's facts column): a positive fact's
    /// canonical text is exactly its line there.
    pub fn unmet(&self, has_line: impl Fn(&str) -> bool) -> Vec<String> {
        self.parsed
            .iter()
            .filter(|f| has_line(&line_of(f)) != f.holds)
            .map(Fact::to_string)
            .collect()
    }

    fn of(facts: &[Fact]) -> FactTask {
        FactTask {
            name: String::new(),
            facts: facts.iter().map(Fact::to_string).collect(),
            parsed: facts.to_vec(),
        }
    }

    /// Whether every fact holds (see [`FactTask::unmet`]).
    pub fn holds_in(&self, has_line: impl Fn(&str) -> bool) -> bool {
        self.parsed.iter().all(|f| has_line(&line_of(f)) == f.holds)
    }
}

/// The goal state a planner aims at for a fact task.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalState {
    /// The start's graph with each object whose facts are unmet taken, node and edges, from the
    /// known state nearest the start where that object's facts hold.
    Composed {
        /// (scene-graph node of the object, knowledge-graph node it is taken from), in the
        /// facts' order.
        parts: Vec<(usize, i64)>,
    },
    /// Exploration never reached a state where these facts (of one object) hold together.
    Unknown {
        /// The facts.
        facts: Vec<String>,
    },
}

/// The known node nearest `start` (fewest differing facts; ties to the earliest) where every
/// fact of `facts` holds.
fn nearest_node(facts: &FactTask, start: &BTreeSet<String>, nodes: &[String]) -> Option<i64> {
    let mut best: Option<(i64, usize)> = None;
    for (id, lines) in nodes.iter().enumerate() {
        let have: BTreeSet<&str> = lines.lines().collect();
        if !facts.holds_in(|line| have.contains(line)) {
            continue;
        }
        let shared = have.iter().filter(|f| start.contains(**f)).count();
        let differing = have.len() + start.len() - 2 * shared;
        if best.is_none_or(|(_, d)| differing < d) {
            best = Some((id as i64, differing));
        }
    }
    best.map(|(node, _)| node)
}

/// The goal state for `task` from `start` (see the module comment), given every known node's
/// facts (one per line, by node id).
pub fn choose_goal_state(task: &FactTask, start: &BTreeSet<String>, nodes: &[String]) -> GoalState {
    // Compose: the facts still unmet at the start, object by object.
    let unmet: Vec<Fact> = task
        .parsed
        .iter()
        .filter(|f| !FactTask::of(&[**f]).holds_in(|l| start.contains(l)))
        .copied()
        .collect();
    let mut subjects: Vec<usize> = unmet.iter().map(|f| f.subject).collect();
    subjects.dedup();
    let mut seen = BTreeSet::new();
    subjects.retain(|s| seen.insert(*s));
    let mut parts = Vec::new();
    for subject in subjects {
        let group: Vec<Fact> = unmet
            .iter()
            .filter(|f| f.subject == subject)
            .copied()
            .collect();
        match nearest_node(&FactTask::of(&group), start, nodes) {
            Some(node) => parts.push((subject, node)),
            None => {
                return GoalState::Unknown {
                    facts: group.iter().map(Fact::to_string).collect(),
                };
            }
        }
    }
    GoalState::Composed { parts }
}

/// The start's graph with each part's node, and every edge touching it, taken from its known
/// state (see [`GoalState::Composed`]).
pub fn compose(start: &SceneGraph, parts: &[(usize, &SceneGraph)]) -> SceneGraph {
    let mut goal = start.clone();
    for &(node, source) in parts {
        goal.nodes[node] = source.nodes[node].clone();
        goal.edges.retain(|e| e.from != node && e.to != node);
        goal.edges.extend(
            source
                .edges
                .iter()
                .filter(|e| e.from == node || e.to == node),
        );
    }
    goal.edges.sort();
    goal.edges.dedup();
    goal
}

/// Reads a suite of fact tasks (`name: fact; fact` per line).
pub fn load_suite(path: &Path) -> Result<Vec<FactTask>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut tasks: Vec<FactTask> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let at = || format!("{}:{}", path.display(), n + 1);
        let Some((name, facts)) = line.split_once(':') else {
            bail!("{}: expected `name: fact; fact`", at());
        };
        let name = name.trim();
        if tasks.iter().any(|t| t.name == name) {
            bail!("{}: a second task called {name}", at());
        }
        let texts: Vec<String> = facts
            .split(';')
            .map(str::trim)
            .filter(|f| !f.is_empty())
            .map(String::from)
            .collect();
        tasks.push(FactTask::new(name, &texts).with_context(at)?);
    }
    anyhow::ensure!(!tasks.is_empty(), "{} has no tasks", path.display());
    Ok(tasks)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(lines: &[&str]) -> BTreeSet<String> {
        lines.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_fact_task_holds_where_its_lines_are_and_negations_are_absent() {
        let task = FactTask::new(
            "t",
            &["Milk inside FRIDGE".into(), "not light is On".into()],
        )
        .unwrap();
        assert_eq!(task.facts, vec!["milk Inside fridge", "not light is On"]);
        let state = set(&["milk Inside fridge", "light is Off"]);
        assert!(task.holds_in(|l| state.contains(l)));
        let lit = set(&["milk Inside fridge", "light is On"]);
        assert_eq!(task.unmet(|l| lit.contains(l)), vec!["not light is On"]);
        let err = FactTask::new("t", &["milk Insde fridge".into()]).unwrap_err();
        assert!(format!("{err:#}").contains("`Insde`"), "{err:#}");
    }

    #[test]
    fn each_unmet_objects_part_comes_from_the_nearest_state_where_its_facts_hold() {
        let start = set(&["milk On table", "light is On", "robot Close table"]);
        let nodes = vec![
            "milk On table\nlight is On\nrobot Close table".to_string(),
            "milk Inside fridge\nlight is Off".to_string(),
            "milk Inside fridge\nlight is On\nrobot Close fridge".to_string(),
            "milk Inside fridge\nlight is On\nrobot Close table".to_string(),
            "robot Close fridge\nlight is Off".to_string(),
        ];
        let milk = tal_vocab::fact::node_from_name("milk").unwrap();
        let robot = tal_vocab::fact::node_from_name("robot").unwrap();
        let task = FactTask::new("t", &["milk Inside fridge".into()]).unwrap();
        assert_eq!(
            choose_goal_state(&task, &start, &nodes),
            GoalState::Composed {
                parts: vec![(milk, 3)]
            },
            "node 3 differs from the start in two facts, nodes 1 and 2 in more"
        );
        // The light's fact already holds at the start and needs no part.
        let both = FactTask::new(
            "t",
            &[
                "milk Inside fridge".into(),
                "robot Close fridge".into(),
                "light is On".into(),
            ],
        )
        .unwrap();
        assert_eq!(
            choose_goal_state(&both, &start, &nodes),
            GoalState::Composed {
                parts: vec![(milk, 3), (robot, 2)]
            }
        );
        let never = FactTask::new("t", &["milk Inside box".into()]).unwrap();
        assert_eq!(
            choose_goal_state(&never, &start, &nodes),
            GoalState::Unknown {
                facts: vec!["milk Inside box".into()]
            }
        );
    }

    #[test]
    fn a_composed_goal_takes_each_objects_node_and_edges_from_its_state() {
        use tal_server::scene::{Relation, Scene};
        let start = Scene::new(0).observe();
        let mut scene = Scene::new(0);
        for text in ["moveTo(book)", "pickNplaceAonB(book, table2)"] {
            let action = tal_vocab::Action::parse(text).unwrap();
            assert!(scene.step(&action).result.is_ok(), "{text}");
        }
        let moved = scene.observe();
        let book = tal_vocab::fact::node_from_name("book").unwrap();
        let table2 = tal_vocab::fact::node_from_name("table2").unwrap();
        let goal = compose(&start, &[(book, &moved)]);
        assert!(goal.has(book, Relation::On, table2) && !start.has(book, Relation::On, table2));
        assert_eq!(goal.nodes[book], moved.nodes[book]);
        let robot = tal_vocab::fact::ROBOT_NODE;
        assert_eq!(
            goal.nodes[robot], start.nodes[robot],
            "the robot stays where it started"
        );
        assert!(
            goal.edges.windows(2).all(|w| w[0] < w[1]),
            "sorted, no duplicates"
        );
    }

    #[test]
    fn the_household_suite_parses_and_bad_lines_are_named() {
        let suite =
            load_suite(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/household.txt")).unwrap();
        assert!(suite.len() >= 20, "{} tasks", suite.len());
        let dir = std::env::temp_dir().join(format!("tal-suite-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("bad.txt");
        std::fs::write(&bad, "# a comment\nok: light is Off\nbad: light is Dim\n").unwrap();
        let err = format!("{:#}", load_suite(&bad).unwrap_err());
        assert!(err.contains("bad.txt:3") && err.contains("`Dim`"), "{err}");
        std::fs::write(&bad, "no colon here\n").unwrap();
        let err = format!("{:#}", load_suite(&bad).unwrap_err());
        assert!(
            err.contains("bad.txt:1") && err.contains("name: fact"),
            "{err}"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }
}
