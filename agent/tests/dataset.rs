//! Datasets end to end through the `tal-agent` binary: a small exploration, both dataset kinds,
//! the counts as JSON, every test task replaying to its goal, and bad inputs refused clearly.

use std::path::{Path, PathBuf};

mod support;

use support::{agent, agent_output, fresh_dir};
use tal_agent::harness::dataset;
use tal_agent::harness::run_dir::RunDir;

fn explored(name: &str) -> PathBuf {
    let dir = fresh_dir(name);
    agent(&[
        "explore",
        "--out",
        dir.to_str().unwrap(),
        "--rounds",
        "80",
        "--json",
    ]);
    dir
}

fn json(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn run(dir: &Path) -> &str {
    dir.to_str().unwrap()
}

#[test]
fn both_kinds_are_sampled_counted_and_replay_to_their_goals() {
    let dir = explored("kinds");
    let counts = json(&agent_output(&[
        "dataset",
        "--run",
        run(&dir),
        "--kind",
        "1",
        "--per-length",
        "10",
        "--max-length",
        "5",
        "--json",
    ]));
    for l in 1..=5 {
        let key = l.to_string();
        assert_eq!(
            (
                counts["train"][&key].as_u64(),
                counts["val"][&key].as_u64(),
                counts["test"][&key].as_u64()
            ),
            (Some(6), Some(2), Some(2))
        );
    }
    let tasks = dataset::load(&RunDir::new(&dir), "I", "test").unwrap();
    assert_eq!(tasks.len(), 10);
    for t in &tasks {
        assert_eq!(
            (t.nodes.len(), t.action_ids.len(), t.actions.len()),
            (t.length + 1, t.length, t.length)
        );
        assert_eq!(
            (t.nodes[0], *t.nodes.last().unwrap()),
            (t.start_node, t.goal_node)
        );
    }
    let check = agent_output(&[
        "check-dataset",
        "--run",
        run(&dir),
        "--dataset",
        "I",
        "--split",
        "test",
    ]);
    assert!(
        check.status.success(),
        "{}{}",
        String::from_utf8_lossy(&check.stdout),
        String::from_utf8_lossy(&check.stderr)
    );
    assert!(
        String::from_utf8_lossy(&check.stdout).contains("10/10 tasks of I/test reach their goal")
    );

    let small_two = [
        "--kind",
        "2",
        "--train-per-length",
        "8",
        "--eval-per-length",
        "3",
        "--max-length",
        "6",
    ];
    let with = |extra: &[&'static str]| -> Vec<String> {
        ["dataset", "--run", run(&dir)]
            .iter()
            .chain(&small_two)
            .chain(extra)
            .map(|s| s.to_string())
            .collect()
    };
    let counts = json(&agent_output(&with(&["--json"])));
    assert_eq!(
        counts["train"]
            .as_object()
            .unwrap()
            .keys()
            .collect::<Vec<_>>(),
        ["1", "2", "3"]
    );
    assert_eq!(counts["val"]["6"], 3);
    assert_eq!(counts["test"]["4"], 3);
    let val = dataset::load(&RunDir::new(&dir), "II", "val").unwrap();
    let test = dataset::load(&RunDir::new(&dir), "II", "test").unwrap();
    assert!(val.iter().all(|v| {
        test.iter()
            .all(|t| t.id != v.id && (t.start_node, t.goal_node) != (v.start_node, v.goal_node))
    }));
    // The same flags sample the same dataset.
    let again = agent_output(&with(&["--name", "II-again"]));
    assert!(again.status.success());
    assert_eq!(
        dataset::load(&RunDir::new(&dir), "II-again", "val")
            .unwrap()
            .iter()
            .map(|t| &t.nodes)
            .collect::<Vec<_>>(),
        val.iter().map(|t| &t.nodes).collect::<Vec<_>>()
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_inputs_are_clear_errors() {
    let missing = agent_output(&["dataset", "--run", "/nonexistent/run", "--kind", "1"]);
    assert_eq!(missing.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(
        stderr
            .contains("kg.sqlite is missing; `tal-agent explore --out /nonexistent/run` makes it"),
        "{stderr}"
    );

    let foreign = fresh_dir("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    rusqlite::Connection::open(foreign.join("kg.sqlite"))
        .unwrap()
        .execute_batch("CREATE TABLE x (y INTEGER);")
        .unwrap();
    let out = agent_output(&["dataset", "--run", run(&foreign), "--kind", "1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("not a knowledge graph of format version 1 (found none)"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&foreign).unwrap();

    let dir = explored("bad");
    rusqlite::Connection::open(dir.join("kg.sqlite"))
        .unwrap()
        .execute(
            "UPDATE meta SET value = '99' WHERE key = 'format_version'",
            [],
        )
        .unwrap();
    let out = agent_output(&["dataset", "--run", run(&dir), "--kind", "1"]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("format version 1 (found 99)"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    rusqlite::Connection::open(dir.join("kg.sqlite"))
        .unwrap()
        .execute(
            "UPDATE meta SET value = '1' WHERE key = 'format_version'",
            [],
        )
        .unwrap();

    let out = agent_output(&[
        "dataset",
        "--run",
        run(&dir),
        "--kind",
        "1",
        "--max-length",
        "400",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no path of length 400"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = agent_output(&["dataset", "--run", run(&dir), "--kind", "3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--kind"));
    let out = agent_output(&["check-dataset", "--run", run(&dir), "--dataset", "nope"]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("is missing; `tal-agent dataset --run "),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(dir).unwrap();
}
