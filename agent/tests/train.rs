//! Training end to end through the `tal-agent` binary on a small run: both networks train on a
//! small Dataset-I, and their histories and best checkpoints are written.

use std::process::Command;

fn agent(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_tal-agent")).args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

#[test]
fn a_small_model_trains_and_keeps_its_history_and_best_checkpoint() {
    let dir = std::env::temp_dir().join(format!("tal-train-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = dir.to_str().unwrap();
    agent(&["explore", "--out", run, "--rounds", "60", "--json"]);
    agent(&["dataset", "--run", run, "--kind", "1", "--per-length", "10", "--max-length", "3"]);
    let out = agent(&["train", "--run", run, "--dataset", "I", "--epochs", "2", "--hidden", "16", "--feature", "64"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("afe:     2") && text.contains("apn:     2"), "{text}");
    let models = dir.join("models").join("I");
    for name in ["afe", "apn"] {
        let csv = std::fs::read_to_string(models.join(format!("{name}_history.csv"))).unwrap();
        let rows: Vec<&str> = csv.lines().collect();
        assert_eq!(rows[0], "epoch,train_loss,val_loss,val_accuracy,secs");
        assert_eq!(rows.len(), 3, "{csv}");
        let loss: f32 = rows[1].split(',').nth(1).unwrap().parse().unwrap();
        assert!(loss.is_finite() && loss > 0.0);
        assert!(std::fs::read_to_string(models.join(format!("{name}_history.svg"))).unwrap().contains("<svg"));
        let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(models.join(format!("{name}.json"))).unwrap()).unwrap();
        assert_eq!(meta["format_version"], 1);
        assert!(std::fs::metadata(models.join(format!("{name}.bpk"))).unwrap().len() > 1000);
    }
    std::fs::remove_dir_all(dir).unwrap();
}
