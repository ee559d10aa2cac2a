//! The whole pipeline, `tal-agent run --scale smoke`, end to end on a fresh folder: every stage
//! writes its artifacts, evaluation lines and summaries have the promised fields, the same
//! seed gives the same plans, and bad evaluation flags are refused by name.

mod support;

use support::{agent, agent_output, fresh_dir};

use tal_agent::methods::tal::bank::BANK_VERSION;

#[test]
fn the_smoke_run_goes_end_to_end_and_plans_reproducibly() {
    let dir = fresh_dir("pipeline");
    let run = dir.to_str().unwrap();
    let out = agent(&["run", "--out", run, "--scale", "smoke"]);
    let text = String::from_utf8_lossy(&out.stdout);
    for stage in [
        "$ tal-agent explore",
        "$ tal-agent dataset",
        "$ tal-agent train",
        "$ tal-agent eval",
        "$ tal-agent report",
    ] {
        assert!(text.contains(stage), "{stage} missing from:\n{text}");
    }
    // The run records its finished stages; --resume skips them and runs the rest.
    let log = dir.join("stages.jsonl");
    let finished = std::fs::read_to_string(&log).unwrap();
    let stages = finished.lines().count();
    assert_eq!(stages, text.matches("$ tal-agent ").count(), "{finished}");
    let out = agent(&["run", "--out", run, "--scale", "smoke", "--resume"]);
    let again = String::from_utf8_lossy(&out.stdout);
    assert_eq!(again.matches(": skipped)").count(), stages, "{again}");
    let kept: String = finished
        .lines()
        .take(stages - 2)
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&log, &kept).unwrap();
    let stopped = agent_output(&[
        "run",
        "--out",
        run,
        "--scale",
        "smoke",
        "--resume",
        "--stop-after",
        "0",
    ]);
    let err = String::from_utf8_lossy(&stopped.stderr);
    assert!(
        !stopped.status.success()
            && err.contains(&format!("with {} of {stages} stages finished", stages - 2))
            && err.contains("--resume to go on"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&log).unwrap(), kept, "nothing ran");
    let out = agent(&["run", "--out", run, "--scale", "smoke", "--resume"]);
    let again = String::from_utf8_lossy(&out.stdout);
    assert_eq!(again.matches(": skipped)").count(), stages - 2, "{again}");
    assert!(
        again.contains("finished before and skipped)") && again.contains("wrote "),
        "the last two stages ran again: {again}"
    );
    assert_eq!(
        std::fs::read_to_string(&log).unwrap().lines().count(),
        stages
    );
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        report.contains("## Dataset-I")
            && report.contains("## Dataset-II")
            && report.contains("| TAL | 0 |")
            && report.contains("| CQL | 0 |")
            && report.contains("| PT | 0 |"),
        "{report}"
    );
    assert!(
        std::fs::read_to_string(dir.join("report_success_by_length.svg"))
            .unwrap()
            .contains("<svg")
    );

    for dataset in ["I", "II"] {
        let tasks = std::fs::read_to_string(dir.join("datasets").join(dataset).join("test.jsonl"))
            .unwrap()
            .lines()
            .count();
        for method in ["tal", "bc", "cql", "pt"] {
            let results = dir.join("eval").join(dataset);
            let lines: Vec<serde_json::Value> =
                std::fs::read_to_string(results.join(format!("{method}.jsonl")))
                    .unwrap()
                    .lines()
                    .map(|l| serde_json::from_str(l).unwrap())
                    .collect();
            assert_eq!(
                lines.len(),
                tasks,
                "{dataset} {method}: one line per task and seed"
            );
            for l in &lines {
                let outcome = l["outcome"].as_str().unwrap();
                assert!(["success", "incorrect", "error"].contains(&outcome));
                let plans = l["plans"].as_array().unwrap();
                assert_eq!(
                    plans.len(),
                    if method == "tal" { 8 } else { 1 },
                    "seven candidate sets and all actions, or BC's (CQL's, PT's) one"
                );
                let any = |o: &str| plans.iter().any(|p| p["outcome"] == o);
                let expected = if any("success") {
                    "success"
                } else if any("error") {
                    "error"
                } else {
                    "incorrect"
                };
                assert_eq!(outcome, expected, "the outcome rule: {l}");
                assert!(
                    l["simulated_actions"].as_u64().unwrap()
                        >= l["executed_steps"].as_u64().unwrap()
                );
                assert!(l["plan"].as_array().unwrap().len() <= 60);
            }
            let summary: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(results.join(format!("{method}.summary.json"))).unwrap(),
            )
            .unwrap();
            let sum: f64 = ["R_S", "R_I", "R_E"]
                .iter()
                .map(|k| summary[k].as_f64().unwrap())
                .sum();
            assert!((sum - 100.0).abs() < 1e-6, "{summary}");
            assert!(!summary["by_length"].as_object().unwrap().is_empty());
            let simulated: u64 = lines
                .iter()
                .map(|l| l["simulated_actions"].as_u64().unwrap())
                .sum();
            assert!(
                (summary["simulated_actions_per_task"].as_f64().unwrap()
                    - simulated as f64 / lines.len() as f64)
                    .abs()
                    < 1e-9,
                "the summary's simulated actions per task are the lines' mean: {summary}"
            );
        }
    }

    // The same models and tasks give the same plans.
    let before = std::fs::read(dir.join("eval/I/tal.jsonl")).unwrap();
    let out = agent(&[
        "eval",
        "--run",
        run,
        "--dataset",
        "I",
        "--method",
        "tal",
        "--json",
    ]);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["method", "R_S", "R_I", "R_E", "by_length"] {
        assert!(summary.get(key).is_some(), "{key} missing from {summary}");
    }
    assert!(
        std::fs::read(dir.join("eval/I/tal.jsonl")).unwrap() == before,
        "same seed, same plans"
    );

    // Every summary eval wrote is what its lines give: written again from them, unchanged.
    let refreshed = agent(&["summarize", "--run", run, "--dataset", "I"]);
    let refreshed = String::from_utf8(refreshed.stdout).unwrap();
    assert_eq!(refreshed.lines().count(), 4, "{refreshed}");
    assert!(
        refreshed.lines().all(|l| l.ends_with(": unchanged")),
        "{refreshed}"
    );

    // The validation split's results go beside the test split's, never over them.
    agent(&[
        "eval",
        "--run",
        run,
        "--dataset",
        "I",
        "--split",
        "val",
        "--limit",
        "4",
        "--json",
    ]);
    let val = std::fs::read_to_string(dir.join("eval/I/val/tal.summary.json")).unwrap();
    assert!(val.contains("\"split\": \"val\""), "{val}");
    assert!(
        std::fs::read(dir.join("eval/I/tal.jsonl")).unwrap() == before,
        "evaluating on val left the test split's lines alone"
    );

    // Ablations run without retraining and are named by their flags.
    agent(&[
        "eval",
        "--run",
        run,
        "--dataset",
        "I",
        "--no-apn",
        "--no-pca",
        "--json",
    ]);
    assert!(dir.join("eval/I/tal-no-apn-no-pca.summary.json").exists());

    // TAL+ searches in clones within its budget, one executed plan per task, reproducibly.
    // Waves of two, planned one at a time and then three at once on their own threads.
    let plus = |lanes: &str| {
        agent(&[
            "eval",
            "--run",
            run,
            "--dataset",
            "I",
            "--method",
            "tal-plus",
            "--budget",
            "150",
            "--wave",
            "2",
            "--lanes",
            lanes,
            "--json",
        ]);
        std::fs::read_to_string(dir.join("eval/I/tal-plus-8x6-150.jsonl")).unwrap()
    };
    let searched = plus("1");
    for line in searched.lines() {
        let l: serde_json::Value = serde_json::from_str(line).unwrap();
        assert!(l["simulated_actions"].as_u64().unwrap() <= 150, "{l}");
        let plans = l["plans"].as_array().unwrap();
        assert!(plans.len() == 1 && plans[0]["chooser"] == "search", "{l}");
    }
    assert_eq!(
        plus("3"),
        searched,
        "same seed, same search, whatever the lanes"
    );

    // A task written as facts, from a state the knowledge graph knows: two facts that the
    // first such state of exploration added to the start's. Solved or not, the executed steps say where the facts stand.
    let kg = tal_agent::harness::kg::KnowledgeGraph::open(&dir.join("kg.sqlite")).unwrap();
    let facts = kg.facts().unwrap();
    let start: std::collections::BTreeSet<&str> = facts[0].lines().collect();
    let new: Vec<&str> = facts
        .iter()
        .map(|node| {
            node.lines()
                .filter(|f| !start.contains(f))
                .take(2)
                .collect::<Vec<&str>>()
        })
        .find(|new| new.len() == 2)
        .expect("exploration reached a state two facts away");
    for method in ["tal", "tal-plus"] {
        let out = agent(&[
            "solve", "--run", run, "--method", method, "--goal", new[0], "--goal", new[1], "--json",
        ]);
        let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(s["facts"], serde_json::json!(new), "{s}");
        assert!(
            !s["goal"]["composed"]["parts"]
                .as_array()
                .unwrap()
                .is_empty(),
            "{s}"
        );
        let steps = s["steps"].as_array().unwrap();
        assert!(steps.len() <= 60, "{s}");
        let solved = steps
            .last()
            .is_some_and(|l| l["unmet"].as_array().unwrap().is_empty());
        assert_eq!(s["solved"], solved, "{s}");
        if s["plan_ended"] != serde_json::Value::Null && s["plan_ended"] != "step_limit" {
            let last = steps.last().expect("the failing action is executed");
            assert!(
                last["ok"] == false && last["failure"] == s["plan_ended"],
                "{s}"
            );
        }
        let out = agent(&[
            "solve", "--run", run, "--method", method, "--goal", new[0], "--goal", new[1],
        ]);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            text.contains("planning towards") && text.contains("solved"),
            "{text}"
        );
    }
    let suite = concat!(env!("CARGO_MANIFEST_DIR"), "/tasks/household.txt");
    let out = agent(&["solve", "--run", run, "--suite", suite, "--json"]);
    let lines = String::from_utf8_lossy(&out.stdout).lines().count();
    let tasks = tal_agent::harness::fact_goal::load_suite(std::path::Path::new(suite)).unwrap();
    assert_eq!(lines, tasks.len(), "one line per suite task");
    let bad = agent_output(&["solve", "--run", run, "--goal", "book Onn table2"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && err.contains("--goal") && err.contains("`Onn`"),
        "{err}"
    );

    // Seeds plan side by side, each on its own connection: a second seed with the same models
    // plans exactly as the first did alone, and --keep-seeds adds a seed without planning the
    // others again.
    let models = dir.join("models/I");
    std::fs::create_dir_all(models.join("seed-1")).unwrap();
    for file in std::fs::read_dir(models.join("seed-0")).unwrap() {
        let file = file.unwrap().path();
        std::fs::copy(&file, models.join("seed-1").join(file.file_name().unwrap())).unwrap();
    }
    agent(&["eval", "--run", run, "--dataset", "I", "--seeds", "0,1"]);
    let both = std::fs::read(dir.join("eval/I/tal.jsonl")).unwrap();
    let of_seed = |bytes: &[u8], seed: u64| -> Vec<serde_json::Value> {
        let lines = std::str::from_utf8(bytes)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap());
        lines
            .filter(|l| l["seed"] == seed)
            .map(|mut l| {
                l.as_object_mut().unwrap().remove("seed");
                l
            })
            .collect()
    };
    assert_eq!(
        of_seed(&both, 0),
        of_seed(&before, 0),
        "seed 0 beside seed 1 plans as it did alone"
    );
    assert_eq!(
        of_seed(&both, 1),
        of_seed(&before, 0),
        "the same models plan the same on either thread"
    );
    let plan_1_keep_0 = [
        "eval",
        "--run",
        run,
        "--dataset",
        "I",
        "--seeds",
        "1",
        "--keep-seeds",
    ];
    let out = agent(&[&plan_1_keep_0[..], &["--json"]].concat());
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["seeds"], serde_json::json!([0, 1]), "{summary}");
    assert!(
        std::fs::read(dir.join("eval/I/tal.jsonl")).unwrap() == both,
        "seed 0 kept, seed 1 planned again the same"
    );

    // An evaluation cut off goes on from its journal: stopped after each lane's first wave,
    // then resumed, it writes the lines of one that never stopped, and the journal goes.
    let bc = |extra: &[&str]| {
        let base = ["eval", "--run", run, "--dataset", "I", "--method", "bc"];
        let lanes = ["--seeds", "0,1", "--lanes", "1"];
        agent_output(&[&base[..], &lanes, extra].concat())
    };
    let stderr = |out: &std::process::Output| String::from_utf8_lossy(&out.stderr).to_string();
    let whole = bc(&["--wave", "2"]);
    assert!(whole.status.success(), "{}", stderr(&whole));
    let results = dir.join("eval/I/bc.jsonl");
    let uninterrupted = std::fs::read(&results).unwrap();
    let journal = dir.join("eval/I/bc.journal.jsonl");
    assert!(
        !journal.exists(),
        "an evaluation that ends deletes its journal"
    );
    let stopped = bc(&["--wave", "2", "--stop-after", "0"]);
    assert!(
        !stopped.status.success() && stderr(&stopped).contains("with 4 of 12 task plans done"),
        "{}",
        stderr(&stopped)
    );
    assert_eq!(
        std::fs::read_to_string(&journal).unwrap().lines().count(),
        3,
        "the header and one wave of each seed's lane"
    );
    assert!(
        std::fs::read(&results).unwrap() == uninterrupted,
        "a stopped evaluation writes no results"
    );
    for (extra, says) in [
        (&["--wave", "2"][..], "add --resume to go on"),
        (&["--wave", "3", "--resume"][..], "--wave 2, not 3"),
        (
            &["--wave", "2", "--resume", "--max-steps", "9"][..],
            "--max-steps 60",
        ),
    ] {
        let out = bc(extra);
        assert!(
            !out.status.success() && stderr(&out).contains(says),
            "{extra:?}: {}",
            stderr(&out)
        );
    }
    let resumed = bc(&["--wave", "2", "--resume"]);
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert!(
        String::from_utf8_lossy(&resumed.stdout)
            .contains("4 of the task plans came from the journal"),
        "{}",
        String::from_utf8_lossy(&resumed.stdout)
    );
    assert!(
        std::fs::read(&results).unwrap() == uninterrupted,
        "the resumed evaluation's lines are the uninterrupted one's"
    );
    assert!(!journal.exists());
    let timing: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("eval/I/bc.timing.json")).unwrap()).unwrap();
    assert_eq!(timing["resumed_tasks"], 4, "{timing}");
    assert_eq!(timing["tasks_planned"], 12, "{timing}");

    // Bad flags are refused by name and write nothing.
    let every_method = format!(
        "[possible values: {}]",
        tal_agent::methods::names().join(", ")
    );
    for (args, says) in [
        (vec!["--seeds", "0,0"], "twice"),
        (
            vec!["--seeds", "1", "--keep-seeds", "--max-steps", "30"],
            "--max-steps",
        ),
        (
            vec!["--seeds", "1", "--keep-seeds", "--limit", "1"],
            "--limit",
        ),
        (vec!["--mcas", "5"], "SIZE/EARLY_STOP"),
        (
            vec!["--method", "bc", "--no-apn"],
            "--method bc takes none of TAL's options",
        ),
        (
            vec!["--method", "dqn"],
            // Every registered method, so that a new one needs no edit here.
            &every_method,
        ),
        (
            vec!["--method", "tal", "--beam", "3"],
            "TAL+'s (--method tal-plus), not TAL's",
        ),
        (
            vec!["--method", "tal-plus", "--no-pca"],
            "--method tal-plus takes --beam",
        ),
        (vec!["--seeds", "7"], "`tal-agent train --run"),
        (vec!["--max-steps", "0"], "--max-steps"),
    ] {
        let out = agent_output(&[&["eval", "--run", run, "--dataset", "I"][..], &args].concat());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(says),
            "{args:?}: {err}"
        );
    }
    assert!(
        std::fs::read(dir.join("eval/I/tal.jsonl")).unwrap() == both,
        "refused evaluations leave the results as they were"
    );

    // TAL lines from before the bank recorded its format read another bank: never kept.
    let old_bank: String = of_seed(&both, 0)
        .into_iter()
        .map(|mut l| {
            assert_eq!(
                l["bank_version"], BANK_VERSION,
                "TAL lines record their bank: {l}"
            );
            l.as_object_mut().unwrap().remove("bank_version");
            l["seed"] = 0.into();
            format!("{l}\n")
        })
        .collect();
    std::fs::write(dir.join("eval/I/tal.jsonl"), &old_bank).unwrap();
    let out = agent_output(&plan_1_keep_0);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && err.contains(&format!(
                "action-feature bank format (none recorded, where these models' bank has {BANK_VERSION})"
            )),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("eval/I/tal.jsonl")).unwrap(),
        old_bank,
        "the refused evaluation left the old lines as they were"
    );
    std::fs::remove_dir_all(dir).unwrap();
}
