//! Exploration end to end through the `tal-agent` binary and its embedded server: the same
//! flags give the same knowledge graph; a run killed at any moment and started again ends
//! exactly like an uninterrupted one; a resume with other settings is refused; exports parse.

use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

mod support;

use support::{agent, agent_command, agent_output, fresh_dir};
use tal_agent::harness::kg::KnowledgeGraph;

fn explore(dir: &Path, rounds: u32) -> serde_json::Value {
    let out = agent(&[
        "explore",
        "--out",
        dir.to_str().unwrap(),
        "--rounds",
        &rounds.to_string(),
        "--seed",
        "3",
        "--json",
    ]);
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

/// Everything that must match between two runs: edges, and each node's facts.
fn contents(dir: &Path) -> (Vec<tal_agent::harness::kg::Edge>, Vec<String>) {
    let kg = KnowledgeGraph::open(&dir.join("kg.sqlite")).unwrap();
    (kg.edges().unwrap(), kg.facts().unwrap())
}

#[test]
fn the_same_flags_give_the_same_knowledge_graph_and_stats_add_up() {
    let (a, b) = (fresh_dir("same-a"), fresh_dir("same-b"));
    let stats = explore(&a, 25);
    explore(&b, 25);
    assert_eq!(contents(&a), contents(&b));
    let (edges, facts) = contents(&a);
    assert_eq!(stats["states"].as_i64().unwrap() as usize, facts.len());
    assert_eq!(stats["edges"].as_u64().unwrap() as usize, edges.len());
    assert_eq!(
        facts.len(),
        edges.len() + 1,
        "a node per success, plus the initial one"
    );
    assert!(stats["distinct_actions"].as_u64().unwrap() > 20);
    assert!(stats["wall_secs"].as_f64().unwrap() > 0.0);
    let by_action: u64 = stats["by_action"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(by_action as usize, edges.len());
    // Every edge leaves a node that existed before it, and the first round starts at node 0.
    assert_eq!(edges[0].from, 0);
    assert!(edges.iter().all(|e| e.from < e.to));
    for file in ["stats.json", "actions.svg", "objects.svg"] {
        assert!(std::fs::metadata(a.join(file)).unwrap().len() > 0, "{file}");
    }
    assert!(
        std::fs::read_to_string(a.join("actions.svg"))
            .unwrap()
            .contains("<svg")
    );
    for dir in [a, b] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn a_killed_run_resumes_to_the_same_knowledge_graph() {
    let (whole, killed) = (fresh_dir("whole"), fresh_dir("killed"));
    explore(&whole, 120);
    // Kill it a few times at arbitrary moments, then let it finish.
    for delay_ms in [300, 500, 700] {
        let mut child = agent_command(&[
            "explore",
            "--out",
            killed.to_str().unwrap(),
            "--rounds",
            "120",
            "--seed",
            "3",
            "--json",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
        std::thread::sleep(Duration::from_millis(delay_ms));
        let _ = child.kill();
        child.wait().unwrap();
    }
    let partial = KnowledgeGraph::open(&killed.join("kg.sqlite"))
        .map(|kg| kg.finished_rounds().unwrap())
        .unwrap_or(0);
    explore(&killed, 120);
    assert_eq!(
        contents(&killed),
        contents(&whole),
        "resumed after {partial} rounds"
    );
    // Extending a finished run with more rounds continues it.
    let more = explore(&killed, 130);
    assert_eq!(more["rounds"], 130);
    for dir in [whole, killed] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn resuming_with_other_settings_is_refused_and_exports_are_written() {
    let dir = fresh_dir("refuse");
    explore(&dir, 5);
    let out = agent_output(&[
        "explore",
        "--out",
        dir.to_str().unwrap(),
        "--rounds",
        "5",
        "--seed",
        "4",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("other settings") && err.contains("\"seed\":3") && err.contains("--out"),
        "{err}"
    );
    for (format, file, marker) in [
        ("dot", "kg.dot", "digraph"),
        ("graphml", "kg.graphml", "<graphml"),
    ] {
        let out = agent_output(&[
            "kg",
            "export",
            "--run",
            dir.to_str().unwrap(),
            "--format",
            format,
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = std::fs::read_to_string(dir.join(file)).unwrap();
        assert!(
            text.starts_with(marker) || text.contains(marker),
            "{format}"
        );
        assert!(text.contains("n0"), "{format} names the initial node");
    }
    let out = agent_output(&[
        "kg",
        "export",
        "--run",
        "/nonexistent/run",
        "--format",
        "dot",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("`tal-agent explore --out /nonexistent/run` makes it")
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_run_of_another_house_is_refused_on_resume() {
    let dir = fresh_dir("house");
    explore(&dir, 2);
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    let ours = info["scene_fingerprint"].as_str().unwrap().to_string();
    assert_eq!(ours.len(), 8, "8 hex digits from GetServerInfo: {info}");
    assert_eq!(info["format_version"], 1);
    let resume = || {
        let out = agent_output(&[
            "explore",
            "--out",
            dir.to_str().unwrap(),
            "--rounds",
            "3",
            "--seed",
            "3",
        ]);
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    // The knowledge graph's own record of the house.
    let kg = rusqlite::Connection::open(dir.join("kg.sqlite")).unwrap();
    let set = |value: &str| {
        kg.execute(
            "UPDATE meta SET value = ?1 WHERE key = 'scene_fingerprint'",
            [value],
        )
        .unwrap()
    };
    set("deadbeef");
    let (code, err) = resume();
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("scene fingerprint deadbeef") && err.contains(&ours),
        "{err}"
    );
    set(&ours);
    // run.json's.
    let text = std::fs::read_to_string(dir.join("run.json")).unwrap();
    std::fs::write(dir.join("run.json"), text.replace(&ours, "deadbeef")).unwrap();
    let (code, err) = resume();
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("run.json") && err.contains("deadbeef"),
        "{err}"
    );
    std::fs::write(dir.join("run.json"), text).unwrap();
    let (code, err) = resume();
    assert_eq!(code, Some(0), "the same house resumes: {err}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_remote_server_with_a_token_gives_the_same_graph_as_the_embedded_one() {
    use tal_server::service::{RunningServer, ServerConfig};
    let server = RunningServer::start(ServerConfig {
        token: Some("agent-secret".into()),
        ..ServerConfig::local()
    })
    .await
    .unwrap();
    let (remote, embedded) = (fresh_dir("remote"), fresh_dir("embedded"));
    let url = server.url();
    let r = remote.clone();
    let out = tokio::task::spawn_blocking(move || {
        agent_command(&[
            "explore",
            "--out",
            r.to_str().unwrap(),
            "--rounds",
            "15",
            "--seed",
            "3",
            "--json",
            "--server",
            &url,
        ])
        .env("TAL_TOKEN", "agent-secret")
        .output()
        .unwrap()
    })
    .await
    .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let url = server.url();
    let refused = tokio::task::spawn_blocking(move || {
        agent_command(&[
            "explore",
            "--out",
            "/tmp/never",
            "--rounds",
            "1",
            "--server",
            &url,
        ])
        .env_remove("TAL_TOKEN")
        .output()
        .unwrap()
    })
    .await
    .unwrap();
    assert_eq!(refused.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains("needs a token"),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    let e = embedded.clone();
    tokio::task::spawn_blocking(move || explore(&e, 15))
        .await
        .unwrap();
    assert_eq!(contents(&remote), contents(&embedded));
    assert_eq!(
        server.core().live_instances(),
        0,
        "the agent destroys what it creates"
    );
    server.shutdown().await;
    for dir in [remote, embedded] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn output_into_a_pipe_closed_before_the_end_ends_quietly() {
    // `tal-agent explore … | head -0`: the reader is gone before the first line is printed.
    let dir = fresh_dir("closed-pipe");
    let mut child = agent_command(&["explore", "--out", dir.to_str().unwrap(), "--rounds", "5"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("tal-agent starts");
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
    // The work was done and saved before the print that met the closed pipe.
    assert!(std::fs::metadata(dir.join("stats.json")).unwrap().len() > 0);
}
