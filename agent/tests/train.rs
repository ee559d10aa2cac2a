//! Training end to end through the `tal-agent` binary on a small run: both networks (and the
//! CQL, PT and TD-MPC2 baselines, and a retrained ablation) train on a small Dataset-I, their histories, best checkpoints and
//! action-feature bank are written, and the checkpoints give the same validation figures when
//! loaded by a fresh process.

mod support;

use support::{agent, agent_output, fresh_dir};

#[test]
fn a_small_model_trains_keeps_its_best_checkpoint_and_reloads_to_the_same_figures() {
    let dir = fresh_dir("train");
    let run = dir.to_str().unwrap();
    agent(&["explore", "--out", run, "--rounds", "60", "--json"]);
    agent(&[
        "dataset",
        "--run",
        run,
        "--kind",
        "1",
        "--per-length",
        "10",
        "--max-length",
        "3",
    ]);
    let small = ["--epochs", "2", "--hidden", "16", "--feature", "64"];
    let out = agent(
        &[
            &["train", "--run", run, "--dataset", "I", "--seed", "3"][..],
            &small,
        ]
        .concat(),
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("afe:     2")
            && text.contains("apn:     2")
            && text.contains("majority class"),
        "{text}"
    );
    let models = dir.join("models").join("I").join("seed-3");
    for name in ["afe", "apn"] {
        let csv = std::fs::read_to_string(models.join(format!("{name}_history.csv"))).unwrap();
        let rows: Vec<&str> = csv.lines().collect();
        let header = if name == "afe" {
            "epoch,train_loss,cls,cosine,additivity,feature_norm,val_loss,val_accuracy,selection,secs"
        } else {
            "epoch,train_loss,cls,val_loss,val_accuracy,selection,secs"
        };
        assert_eq!(rows[0], header, "each loss term logged on its own");
        assert_eq!(rows.len(), 3, "{csv}");
        let loss: f32 = rows[1].split(',').nth(1).unwrap().parse().unwrap();
        assert!(loss.is_finite() && loss > 0.0);
        assert!(
            std::fs::read_to_string(models.join(format!("{name}_history.svg")))
                .unwrap()
                .contains("<svg")
        );
        let meta: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(models.join(format!("{name}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(meta["format_version"], 3);
        assert_eq!(meta["config"]["seed"], 3);
        assert_eq!(
            meta["selected_by"],
            if name == "afe" {
                "cag_recall_at_10"
            } else {
                "top1"
            }
        );
        assert_eq!(
            meta["inputs"]["change"].as_array().unwrap().len(),
            meta["inputs"]["mean"].as_array().unwrap().len()
        );
        assert!(
            std::fs::metadata(models.join(format!("{name}.bpk")))
                .unwrap()
                .len()
                > 1000
        );
    }
    assert!(
        std::fs::metadata(models.join("bank.bin")).unwrap().len() > 64 * 4,
        "one 64-number feature per known action at least"
    );

    // The figures train printed, recomputed from the files by another process.
    let trained: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(models.join("validation.json")).unwrap())
            .unwrap();
    let validate_models = |extra: &[&str]| -> serde_json::Value {
        let head = [
            "validate",
            "--run",
            run,
            "--dataset",
            "I",
            "--seed",
            "3",
            "--json",
        ];
        let out = agent(&[&head[..], extra].concat());
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let validate = || validate_models(&[]);
    let bank = std::fs::read(models.join("bank.bin")).unwrap();
    let fresh = validate();
    assert_eq!(fresh, trained);
    assert!(
        std::fs::read(models.join("bank.bin")).unwrap() == bank,
        "validate writes again the bank that training wrote, byte for byte"
    );
    assert!(
        fresh["cag_means_recall_at_10"].as_f64().is_some(),
        "the paper's bank is measured beside ours: {fresh}"
    );

    // A bank of an older format is refused with the way to rebuild it, which gives the bank
    // that training wrote, byte for byte.
    let mut old = bank.clone();
    old[0] = 2; // the format version, bincode's first varint
    std::fs::write(models.join("bank.bin"), &old).unwrap();
    let refused = agent_output(&[
        "eval",
        "--run",
        run,
        "--dataset",
        "I",
        "--seeds",
        "3",
        "--limit",
        "1",
    ]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && stderr.contains("`tal-agent validate`"),
        "{stderr}"
    );
    validate();
    assert_eq!(std::fs::read(models.join("bank.bin")).unwrap(), bank);
    for key in [
        "afe_val_accuracy",
        "afe_val_name",
        "afe_val_object",
        "afe_val_second",
        "afe_val_state",
        "afe_val_baseline",
        "cag_recall_at_1",
        "cag_recall_at_5",
        "cag_recall_at_10",
        "cag_recall_at_30",
        "apn_val_top1",
        "apn_val_top5",
        "apn_val_name",
        "apn_val_object",
        "apn_val_second",
        "apn_val_state",
        "apn_val_baseline",
        "additivity_cos",
    ] {
        let v = fresh[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing: {fresh}"));
        assert!((-1.0..=1.0).contains(&v), "{key} = {v}");
    }

    // Training again with the same seed gives the same losses and figures (the burnpack bytes
    // differ: they carry freshly drawn parameter ids).
    let losses = || -> Vec<String> {
        let csv = std::fs::read_to_string(models.join("apn_history.csv")).unwrap();
        csv.lines()
            .map(|l| l.rsplit_once(',').unwrap().0.to_string())
            .collect()
    };
    let first = losses();
    let train_with = |model: &str, more: &[&str]| {
        agent(
            &[
                &[
                    "train",
                    "--run",
                    run,
                    "--dataset",
                    "I",
                    "--seed",
                    "3",
                    "--model",
                    model,
                ][..],
                &small,
                more,
            ]
            .concat(),
        )
    };
    let train_only = |model: &str| train_with(model, &[]);
    let out = train_only("apn");
    assert_eq!(losses(), first, "same seed, same training");
    let again: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(models.join("validation.json")).unwrap())
            .unwrap();
    assert_eq!(again["apn_val_top1"], trained["apn_val_top1"]);
    // The AFE was not trained again: its figures are kept, not measured a second time, and a
    // fresh process measuring everything gives them again.
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("figures of afe kept"), "{text}");
    assert_eq!(again["measured"]["afe"], trained["measured"]["afe"]);
    assert_ne!(
        again["measured"]["apn"], trained["measured"]["apn"],
        "a retrained APN has new weights bytes, so it is measured again"
    );
    assert_eq!(validate(), again);

    // The CQL baseline trains into the same folder, beside TAL's networks, and is validated
    // with them.
    let out = train_only("cql");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("cql:     2") && text.contains("CQL top-1"),
        "{text}"
    );
    let csv = std::fs::read_to_string(models.join("cql_history.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(
        rows[0],
        "epoch,train_loss,td,conservative,data_value,val_loss,val_accuracy,selection,secs"
    );
    assert_eq!(rows.len(), 3, "{csv}");
    let conservative: f32 = rows[1].split(',').nth(3).unwrap().parse().unwrap();
    assert!(conservative > 0.0, "a real conservative term: {csv}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(models.join("cql.json")).unwrap()).unwrap();
    assert_eq!(
        (meta["model"].as_str(), meta["selected_by"].as_str()),
        (Some("cql"), Some("top1"))
    );
    assert_eq!(meta["config"]["cql_alpha"], 100.0);
    let with_cql: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(models.join("validation.json")).unwrap())
            .unwrap();
    let top1 = with_cql["cql_val_top1"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&top1));
    assert_eq!(with_cql["apn_val_top1"], trained["apn_val_top1"]);
    assert_eq!(validate(), with_cql);

    // So does the Plan Transformer.
    let out = train_only("pt");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("pt:     2") && text.contains("PT top-1") && text.contains("CQL top-1"),
        "{text}"
    );
    let csv = std::fs::read_to_string(models.join("pt_history.csv")).unwrap();
    assert!(
        csv.starts_with("epoch,train_loss,cls,val_loss") && csv.lines().count() == 3,
        "{csv}"
    );
    let with_pt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(models.join("validation.json")).unwrap())
            .unwrap();
    let top1 = with_pt["pt_val_top1"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&top1) && with_pt["pt_val_top5"].as_f64().unwrap() >= top1);
    assert_eq!(with_pt["cql_val_top1"], with_cql["cql_val_top1"]);
    assert_eq!(validate(), with_pt);

    // TD-MPC2 too: each of its loss terms logged, its prior validated, and both of its
    // methods plan with it against an embedded server.
    let out = train_only("tdmpc2");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("tdmpc2:     2") && text.contains("TD-MPC2 prior top-1"),
        "{text}"
    );
    let csv = std::fs::read_to_string(models.join("tdmpc2_history.csv")).unwrap();
    assert!(
        csv.starts_with("epoch,train_loss,consistency,reward,value,policy,prior,val_loss")
            && csv.lines().count() == 3,
        "{csv}"
    );
    let with_tdmpc2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(models.join("validation.json")).unwrap())
            .unwrap();
    let top1 = with_tdmpc2["tdmpc2_val_top1"].as_f64().unwrap();
    assert!(
        (0.0..=1.0).contains(&top1) && with_tdmpc2["tdmpc2_val_top5"].as_f64().unwrap() >= top1
    );
    assert_eq!(validate(), with_tdmpc2);

    // Meta-DT: its context model first (the reward decoder's accuracy beside the majority
    // class), then its decision transformer over it, validated and planning like the others;
    // its batches drawn path by path, the option recorded with the weights.
    let out = train_with("metadt", &["--metadt-paths-per-batch", "2"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("metadt_context:     2")
            && text.contains("metadt:     2")
            && text.contains("Meta-DT reward decoder accuracy")
            && text.contains("Meta-DT top-1"),
        "{text}"
    );
    let csv = std::fs::read_to_string(models.join("metadt_context_history.csv")).unwrap();
    assert!(
        csv.starts_with("epoch,train_loss,reward,val_loss") && csv.lines().count() == 3,
        "{csv}"
    );
    let csv = std::fs::read_to_string(models.join("metadt_history.csv")).unwrap();
    assert!(
        csv.starts_with("epoch,train_loss,cls,val_loss") && csv.lines().count() == 3,
        "{csv}"
    );
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(models.join("metadt.json")).unwrap())
            .unwrap();
    assert_eq!(saved["config"]["metadt_paths_per_batch"], 2, "{saved}");
    let with_metadt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(models.join("validation.json")).unwrap())
            .unwrap();
    for key in [
        "metadt_reward_accuracy",
        "metadt_reward_baseline",
        "metadt_val_top1",
    ] {
        let x = with_metadt[key].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&x), "{key}: {with_metadt}");
    }
    assert!(
        with_metadt["metadt_val_top5"].as_f64().unwrap()
            >= with_metadt["metadt_val_top1"].as_f64().unwrap()
    );
    assert_eq!(
        with_metadt["tdmpc2_val_top1"],
        with_tdmpc2["tdmpc2_val_top1"]
    );
    assert_eq!(validate(), with_metadt);
    for method in ["tdmpc2", "tdmpc2-nompc", "metadt"] {
        let out = agent(&[
            "eval",
            "--run",
            run,
            "--dataset",
            "I",
            "--method",
            method,
            "--seeds",
            "3",
            "--split",
            "val",
            "--limit",
            "3",
            "--json",
        ]);
        let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(summary["method"], method);
        let rates = ["R_S", "R_I", "R_E"].map(|k| summary[k].as_f64().unwrap());
        assert!(
            (rates.iter().sum::<f64>() - 100.0).abs() < 1e-6,
            "{summary}"
        );
    }

    // A retrained ablation goes beside the main models and leaves them as they were.
    let main_afe = std::fs::read(models.join("afe.bpk")).unwrap();
    let out = agent(
        &[
            &[
                "train",
                "--run",
                run,
                "--dataset",
                "I",
                "--seed",
                "3",
                "--cls-only",
            ][..],
            &small,
        ]
        .concat(),
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("afe:     2") && !text.contains("apn:"),
        "the AFE alone: {text}"
    );
    let ablation = models.join("cls-only");
    assert!(ablation.join("afe.json").exists() && ablation.join("bank.bin").exists());
    assert!(
        !ablation.join("apn.json").exists(),
        "the main APN serves it"
    );
    assert_eq!(std::fs::read(models.join("afe.bpk")).unwrap(), main_afe);
    // `validate --cls-only` measures the ablation's own models, and writes its bank again.
    let ablation_bank = std::fs::read(ablation.join("bank.bin")).unwrap();
    let ablation_figures = std::fs::read_to_string(ablation.join("validation.json")).unwrap();
    assert_eq!(
        validate_models(&["--cls-only"]),
        serde_json::from_str::<serde_json::Value>(&ablation_figures).unwrap()
    );
    assert!(std::fs::read(ablation.join("bank.bin")).unwrap() == ablation_bank);
    let out = agent(&[
        "eval",
        "--run",
        run,
        "--dataset",
        "I",
        "--seeds",
        "3",
        "--split",
        "val",
        "--limit",
        "3",
        "--cls-only",
        "--json",
    ]);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["method"], "tal-cls-only");
    let out = agent_output(&[
        "eval",
        "--run",
        run,
        "--dataset",
        "I",
        "--seeds",
        "3",
        "--split",
        "val",
        "--mlp",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("seed-3/mlp") && err.contains("--mlp"),
        "says how to train the missing ablation: {err}"
    );

    // A checkpoint of another format is refused with what to do.
    let meta = models.join("afe.json");
    let text = std::fs::read_to_string(&meta)
        .unwrap()
        .replace("\"format_version\": 3", "\"format_version\": 1");
    std::fs::write(&meta, text).unwrap();
    let out = agent_output(&["validate", "--run", run, "--dataset", "I", "--seed", "3"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("checkpoint format 1") && err.contains("retrain"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}
