//! Goals a person writes as facts (issue 19): `milk Inside fridge`, `fridge is Close`, `not
//! light is On`. The server checks such a goal as written (`GoalSpec::Facts`); but TAL's
//! networks compare two *states*, so a planner also needs a goal state to aim at. It is found in
//! the knowledge graph: of the states exploration reached where every fact holds, the one whose
//! facts differ least from the start's (the symmetric difference of the two fact sets; ties to
//! the earliest node). Such a state changes what the facts ask and as little else as
//! exploration allows, so the features of (start, goal) are mostly those of the wanted change.
//!
//! A household task suite (`agent/tasks/household.txt`) is a text file of `name: fact; fact`
//! lines, `#` starting a comment.

use std::collections::BTreeSet;
use std::path::Path;

use anyhow::{Context, Result, bail};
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

    /// Whether every fact holds (see [`FactTask::unmet`]).
    pub fn holds_in(&self, has_line: impl Fn(&str) -> bool) -> bool {
        self.parsed.iter().all(|f| has_line(&line_of(f)) == f.holds)
    }
}

/// The goal state chosen for a fact task.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GoalChoice {
    /// The knowledge-graph node.
    pub node: i64,
    /// Facts in which it differs from the start.
    pub differing_facts: usize,
    /// Nodes where every fact holds.
    pub satisfying_nodes: usize,
}

/// The goal state for `task` from `start` (see the module comment), given every node's facts
/// (one per line, by node id); `None` when no node satisfies the task.
pub fn choose_goal_state(
    task: &FactTask,
    start: &BTreeSet<String>,
    nodes: &[String],
) -> Option<GoalChoice> {
    let mut best: Option<GoalChoice> = None;
    let mut satisfying = 0;
    for (id, lines) in nodes.iter().enumerate() {
        let facts: BTreeSet<&str> = lines.lines().collect();
        if !task.holds_in(|line| facts.contains(line)) {
            continue;
        }
        satisfying += 1;
        let shared = facts.iter().filter(|f| start.contains(**f)).count();
        let differing = facts.len() + start.len() - 2 * shared;
        if best.as_ref().is_none_or(|b| differing < b.differing_facts) {
            best = Some(GoalChoice {
                node: id as i64,
                differing_facts: differing,
                satisfying_nodes: 0,
            });
        }
    }
    best.map(|b| GoalChoice {
        satisfying_nodes: satisfying,
        ..b
    })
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
    fn the_goal_state_is_the_satisfying_node_that_differs_least_from_the_start() {
        let task = FactTask::new("t", &["milk Inside fridge".into()]).unwrap();
        let start = set(&["milk On table", "light is On", "robot Close table"]);
        let nodes = vec![
            "milk On table\nlight is On\nrobot Close table".to_string(),
            "milk Inside fridge\nlight is Off".to_string(),
            "milk Inside fridge\nlight is On\nrobot Close fridge".to_string(),
            "milk Inside fridge\nlight is On\nrobot Close table".to_string(),
        ];
        let choice = choose_goal_state(&task, &start, &nodes).unwrap();
        assert_eq!(
            choice,
            GoalChoice {
                node: 3,
                differing_facts: 2,
                satisfying_nodes: 3
            }
        );
        let never = FactTask::new("t", &["milk Inside box".into()]).unwrap();
        assert_eq!(choose_goal_state(&never, &start, &nodes), None);
    }

    #[test]
    fn the_household_suite_parses_and_bad_lines_are_named() {
        let suite = load_suite(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/household.txt"))
            .unwrap();
        assert!(suite.len() >= 20, "{} tasks", suite.len());
        let dir = std::env::temp_dir().join(format!("tal-suite-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("bad.txt");
        std::fs::write(&bad, "# a comment\nok: light is Off\nbad: light is Dim\n").unwrap();
        let err = format!("{:#}", load_suite(&bad).unwrap_err());
        assert!(err.contains("bad.txt:3") && err.contains("`Dim`"), "{err}");
        std::fs::write(&bad, "no colon here\n").unwrap();
        let err = format!("{:#}", load_suite(&bad).unwrap_err());
        assert!(err.contains("bad.txt:1") && err.contains("name: fact"), "{err}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
