//! `tal-agent run`: the whole method on an embedded server, as the sequence of the commands a
//! user would type (each printed before it runs), so that every stage of a run can be repeated
//! or changed by hand; a run cut off goes on with `--resume` from the stages it finished.

use crate::commands::stdout::outln;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use serde::{Deserialize, Serialize};
use tal_agent::harness::files::write_atomic;
use tal_agent::harness::run_dir::RunDir;

/// How big a run is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Scale {
    /// Seconds: a short exploration, small datasets, tiny networks. It checks that every stage
    /// works (what CI runs); its rates mean nothing.
    Smoke,
    /// About 5 minutes on two cores: the paper's exploration and networks, a third of
    /// Dataset-I (100 tasks per length), one AFE epoch and two APN epochs, TAL and BC on its 200
    /// test tasks. Enough to see TAL ahead of BC; Dataset-II is left out.
    Demo,
    /// The paper's sizes: 600 rounds, Datasets I and II in full, the default networks; the
    /// CQL and PT baselines beside TAL and BC (as at `smoke`).
    Paper,
}

/// What a scale runs for one dataset: the `dataset` stage's flags and the `train` stage's.
struct DatasetStages {
    name: &'static str,
    kind: &'static str,
    dataset: &'static [&'static str],
    train: &'static [&'static str],
}

/// The flags a scale adds to each stage's command line, the datasets it runs, and whether it
/// trains and evaluates the baselines with networks of their own (CQL, PT) beside TAL and BC.
struct StageFlags {
    explore: &'static [&'static str],
    datasets: &'static [DatasetStages],
    baselines: bool,
}

/// Which methods a run trains and evaluates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Methods {
    /// The scale's own: TAL and BC, with CQL and PT beside them at the smoke and paper scales.
    Scale,
    /// Every row of the paper's Tables II–V: TAL, BC, CQL, PT, TD-MPC2 with and without MPC,
    /// Meta-DT, and TAL's seven ablations (the two that need networks of their own are trained too).
    All,
}

/// The baselines with networks of their own: the name `train --model` takes, and the
/// `eval --method`s that plan with that network.
const OWN_NETWORKS: [(&str, &[&str]); 4] = [
    ("cql", &["cql"]),
    ("pt", &["pt"]),
    ("tdmpc2", &["tdmpc2", "tdmpc2-nompc"]),
    ("metadt", &["metadt"]),
];

/// The baselines left to `--methods all`: the slowest to train (Meta-DT) or to plan with (TD-MPC2).
const ONLY_IN_ALL: [&str; 2] = ["tdmpc2", "metadt"];

/// TAL's ablations as `eval` switches (paper Tables III and V), and the two of them whose
/// networks `train` makes with the same switch.
const ABLATIONS: [&str; 7] = [
    "--cls-only",
    "--mlp",
    "--no-apn",
    "--no-mcas",
    "--no-early-stop",
    "--no-pca",
    "--no-all",
];
const RETRAINED_ABLATIONS: [&str; 2] = ["--cls-only", "--mlp"];

/// The command lines of a run at `scale` into `out`, with models for `seeds`; `stitch` > 0
/// passes `--stitch` to the training of TAL's networks (the APN's, and so BC's, samples; the
/// baselines keep their own).
pub fn stages(
    out: &Path,
    scale: Scale,
    methods: Methods,
    seeds: &[u64],
    stitch: usize,
) -> Vec<Vec<String>> {
    let run = out.display().to_string();
    let seed_list = seeds
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()
        .join(",");
    // Training lengths per dataset: Dataset-II's training split is a quarter of Dataset-I's
    // (2400 short paths), so at the paper's scale its networks take more passes over it in
    // about the same time. Its APN takes ten: on validation its top-1 rose from 36.0 and 35.2 %
    // with five to 38.6 and 38.2 % (seeds 0 and 1), and the whole training still took 1133 and
    // 1067 s of issue 14's 1200 here (README, *Learning*). TD-MPC2 takes ten: after five
    // its prior's validation top-1 was 7.9 % and still rising (seed 0, the whole split), after
    // ten 23.1 %, at about a minute an epoch alone (README, *TD-MPC2*).
    let flags = match scale {
        Scale::Smoke => StageFlags {
            explore: &["--rounds", "60"],
            datasets: &[
                DatasetStages {
                    name: "I",
                    kind: "1",
                    dataset: &["--per-length", "10", "--max-length", "3"],
                    train: &["--epochs", "2", "--hidden", "16", "--feature", "64"],
                },
                DatasetStages {
                    name: "II",
                    kind: "2",
                    dataset: &[
                        "--train-per-length",
                        "15",
                        "--train-max-length",
                        "2",
                        "--eval-per-length",
                        "5",
                        "--max-length",
                        "4",
                    ],
                    train: &["--epochs", "2", "--hidden", "16", "--feature", "64"],
                },
            ],
            baselines: true,
        },
        Scale::Demo => StageFlags {
            explore: &[],
            datasets: &[DatasetStages {
                name: "I",
                kind: "1",
                dataset: &["--per-length", "100"],
                train: &[
                    "--afe-epochs",
                    "1",
                    "--apn-epochs",
                    "2",
                    "--val-subsample",
                    "500",
                ],
            }],
            baselines: false,
        },
        Scale::Paper => StageFlags {
            explore: &[],
            datasets: &[
                DatasetStages {
                    name: "I",
                    kind: "1",
                    dataset: &[],
                    train: &[],
                },
                DatasetStages {
                    name: "II",
                    kind: "2",
                    dataset: &[],
                    train: &[
                        "--afe-epochs",
                        "7",
                        "--apn-epochs",
                        "10",
                        "--cql-epochs",
                        "5",
                        "--pt-epochs",
                        "5",
                        "--tdmpc2-epochs",
                        "10",
                        "--metadt-context-epochs",
                        "3",
                        "--metadt-epochs",
                        "5",
                    ],
                },
            ],
            baselines: true,
        },
    };
    let line = |head: &[&str], tail: &[&str]| {
        head.iter()
            .chain(tail)
            .map(|s| s.to_string())
            .collect::<Vec<String>>()
    };
    let mut lines = vec![line(&["explore", "--out", &run], flags.explore)];
    for d in flags.datasets {
        lines.push(line(
            &["dataset", "--run", &run, "--kind", d.kind],
            d.dataset,
        ));
    }
    let up_to = stitch.to_string();
    let stitched: &[&str] = if stitch > 0 {
        &["--stitch", &up_to]
    } else {
        &[]
    };
    let all = methods == Methods::All;
    let own: Vec<(&str, &[&str])> = OWN_NETWORKS
        .into_iter()
        .filter(|(model, _)| all || (flags.baselines && !ONLY_IN_ALL.contains(model)))
        .collect();
    for d in flags.datasets {
        for seed in seeds {
            let seed = seed.to_string();
            let train = ["train", "--run", &run, "--dataset", d.name, "--seed", &seed];
            lines.push(line(&train, &[d.train, stitched].concat()));
            for (model, _) in &own {
                lines.push(line(&train, &[d.train, &["--model", model]].concat()));
            }
            if all {
                for switch in RETRAINED_ABLATIONS {
                    lines.push(line(&train, &[d.train, stitched, &[switch]].concat()));
                }
            }
        }
        let eval = |method: &str, switch: &[&str]| {
            let head = [
                "eval",
                "--run",
                &run,
                "--dataset",
                d.name,
                "--method",
                method,
                "--seeds",
                &seed_list,
            ];
            line(&head, switch)
        };
        let planners = ["tal", "bc"]
            .into_iter()
            .chain(own.iter().flat_map(|(_, methods)| methods.iter().copied()));
        for method in planners {
            lines.push(eval(method, &[]));
        }
        if all {
            for switch in ABLATIONS {
                lines.push(eval("tal", &[switch]));
            }
        }
    }
    lines.push(line(&["report", "--run", &run], &[]));
    lines
}

/// A stage that ended, as `OUT/stages.jsonl` records it for `run --resume`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct FinishedStage {
    /// Its command line, without `tal-agent`.
    args: Vec<String>,
    /// How long it took.
    secs: f64,
}

/// How many of `stages`, from the first, `finished` holds in the same order with the same
/// command lines: the stages a resumed run skips. After the first that differs everything runs
/// again, since its inputs may have changed.
fn finished_prefix(stages: &[Vec<String>], finished: &[FinishedStage]) -> usize {
    stages
        .iter()
        .zip(finished)
        .take_while(|(args, done)| **args == done.args)
        .count()
}

/// The stages a run into `path` records as finished (none where there is no record).
fn read_finished(path: &Path) -> Result<Vec<FinishedStage>> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    text.lines()
        .enumerate()
        .map(|(n, line)| {
            serde_json::from_str(line).with_context(|| {
                format!(
                    "{}:{}: not a finished stage; delete the file to run every stage again",
                    path.display(),
                    n + 1
                )
            })
        })
        .collect()
}

fn write_finished(path: &Path, finished: &[FinishedStage]) -> Result<()> {
    let mut text = String::new();
    for stage in finished {
        text.push_str(&serde_json::to_string(stage)?);
        text.push('\n');
    }
    write_atomic(path, text.as_bytes())
}

/// Runs every stage in order, stopping at the first that fails, and prints each stage's time.
/// Each stage that ends is recorded in `OUT/stages.jsonl`; with `resume`, the stages recorded
/// there with today's command lines are skipped, and the evaluations go on from their journals
/// (`eval --resume`), so that a run cut off goes on from where it stopped. With `stop_after`,
/// no stage starts once that many seconds have passed, and an evaluation under way then stops
/// after its waves under way (`eval --stop-after`); other stages run to their end.
pub fn run_all(
    out: &Path,
    scale: Scale,
    methods: Methods,
    seeds: &[u64],
    stitch: usize,
    resume: bool,
    stop_after: Option<u64>,
) -> Result<()> {
    anyhow::ensure!(!seeds.is_empty(), "--seeds must name at least one seed");
    let started = Instant::now();
    let stages = stages(out, scale, methods, seeds, stitch);
    let log = RunDir::new(out).stages_log();
    let mut finished = if resume {
        read_finished(&log)?
    } else {
        Vec::new()
    };
    let skipped = finished_prefix(&stages, &finished);
    finished.truncate(skipped);
    let mut times: Vec<(String, f64, bool)> = Vec::new();
    for (i, args) in stages.iter().enumerate() {
        outln!("\n$ tal-agent {}", args.join(" "));
        if i < skipped {
            outln!("(finished before, in {:.1} s: skipped)", finished[i].secs);
            times.push((stage_name(args), finished[i].secs, true));
            continue;
        }
        let is_eval = args[0] == "eval";
        let left = stop_after.map(|limit| limit.saturating_sub(started.elapsed().as_secs()));
        if left == Some(0) {
            anyhow::bail!(
                "stopped by --stop-after {} s before `tal-agent {}`, with {i} of {} stages finished (in {}): run the same command with --resume to go on",
                stop_after.unwrap_or_default(),
                args.join(" "),
                stages.len(),
                log.display()
            );
        }
        let mut command = args.clone();
        if is_eval && resume {
            command.push("--resume".into());
        }
        if let (true, Some(left)) = (is_eval, left) {
            command.extend(["--stop-after".to_string(), left.to_string()]);
        }
        let cli =
            crate::Cli::try_parse_from(std::iter::once("tal-agent".to_string()).chain(command))
                .with_context(|| format!("the {} stage's command line", args[0]))?;
        let stage = Instant::now();
        crate::dispatch(cli.command)
            .with_context(|| format!("stage `tal-agent {}`", args.join(" ")))?;
        let secs = stage.elapsed().as_secs_f64();
        times.push((stage_name(args), secs, false));
        finished.push(FinishedStage {
            args: args.clone(),
            secs,
        });
        write_finished(&log, &finished)?;
    }
    outln!("\nstage times:");
    for (name, secs, earlier) in &times {
        let when = if *earlier { " (an earlier run)" } else { "" };
        outln!("  {secs:7.1} s  {name}{when}");
    }
    let earlier: f64 = times.iter().filter(|t| t.2).map(|t| t.1).sum();
    let before = if skipped > 0 {
        format!(" ({skipped} stages, {earlier:.0} s, finished before and skipped)")
    } else {
        String::new()
    };
    outln!(
        "the whole run took {:.0} s{before}; the report is {}/report.md",
        started.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

/// A stage's command without the run folder, e.g. `train --dataset I --seed 0`.
fn stage_name(args: &[String]) -> String {
    let mut words = Vec::new();
    let mut skip = false;
    for a in args {
        if skip {
            skip = false;
        } else if a == "--run" || a == "--out" {
            skip = true;
        } else {
            words.push(a.as_str());
        }
    }
    words.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_run_skips_the_finished_stages_up_to_the_first_that_differs() {
        let stages = stages(Path::new("r"), Scale::Smoke, Methods::Scale, &[0], 0);
        let done = |args: &Vec<String>| FinishedStage {
            args: args.clone(),
            secs: 1.0,
        };
        let all: Vec<FinishedStage> = stages.iter().map(done).collect();
        assert_eq!(finished_prefix(&stages, &all), stages.len());
        assert_eq!(finished_prefix(&stages, &all[..3]), 3);
        assert_eq!(finished_prefix(&stages, &[]), 0);
        let mut changed = all.clone();
        changed[2].args.push("--epochs".into());
        assert_eq!(
            finished_prefix(&stages, &changed),
            2,
            "a stage whose command changed runs again, and every one after it"
        );
        let other_scale = self::stages(Path::new("r"), Scale::Demo, Methods::Scale, &[0], 0);
        let demo: Vec<FinishedStage> = other_scale.iter().map(done).collect();
        assert!(
            finished_prefix(&stages, &demo) < 2,
            "another scale's stages are not these"
        );
    }

    #[test]
    fn each_scale_runs_its_datasets_and_ends_with_the_report() {
        let names = |scale| -> Vec<String> {
            stages(Path::new("r"), scale, Methods::Scale, &[0, 1], 0)
                .iter()
                .map(|a| stage_name(a))
                .collect()
        };
        let demo = names(Scale::Demo);
        assert_eq!(demo.first().map(String::as_str), Some("explore"));
        assert_eq!(demo.last().map(String::as_str), Some("report"));
        assert!(
            demo.iter().all(|s| !s.contains("II")),
            "the demo leaves Dataset-II out: {demo:?}"
        );
        assert_eq!(
            demo.iter().filter(|s| s.starts_with("train")).count(),
            2,
            "one per seed"
        );
        assert!(
            demo.contains(&"eval --dataset I --method bc --seeds 0,1".to_string()),
            "{demo:?}"
        );
        assert!(
            demo.iter().all(|s| !s.contains("--model")
                && !OWN_NETWORKS
                    .iter()
                    .any(|(m, _)| s.contains(&format!("--method {m}")))),
            "{demo:?}"
        );
        for scale in [Scale::Smoke, Scale::Paper] {
            let all = names(scale);
            for expected in [
                "eval --dataset II --method tal --seeds 0,1",
                "eval --dataset II --method cql --seeds 0,1",
                "eval --dataset II --method pt --seeds 0,1",
            ] {
                assert!(all.contains(&expected.to_string()), "{all:?}");
            }
            for (model, _) in &OWN_NETWORKS[..2] {
                assert_eq!(
                    all.iter()
                        .filter(|s| s.ends_with(&format!("--model {model}")))
                        .count(),
                    4,
                    "{model} trained per dataset and seed: {all:?}"
                );
            }
            for model in ONLY_IN_ALL {
                assert!(
                    all.iter().all(|s| !s.contains(&format!("--model {model}"))
                        && !s.contains(&format!("--method {model}"))),
                    "{model} left to --methods all"
                );
            }
        }
    }

    #[test]
    fn all_methods_train_and_evaluate_every_row_of_the_papers_tables() {
        let lines: Vec<String> = stages(Path::new("r"), Scale::Paper, Methods::All, &[0, 1, 2], 0)
            .iter()
            .map(|a| stage_name(a))
            .collect();
        for dataset in ["I", "II"] {
            let trains = |tail: &str| {
                lines
                    .iter()
                    .filter(|s| {
                        s.starts_with(&format!("train --dataset {dataset} ")) && s.ends_with(tail)
                    })
                    .count()
            };
            for tail in [
                "--model tdmpc2",
                "--model metadt",
                "--model cql",
                "--model pt",
                "--cls-only",
                "--mlp",
            ] {
                assert_eq!(trains(tail), 3, "{tail} per seed on {dataset}: {lines:?}");
            }
            for method in ["tal", "bc", "cql", "pt", "tdmpc2", "tdmpc2-nompc", "metadt"] {
                let want = format!("eval --dataset {dataset} --method {method} --seeds 0,1,2");
                assert!(lines.contains(&want), "{want}: {lines:?}");
            }
            for switch in ABLATIONS {
                let want = format!("eval --dataset {dataset} --method tal --seeds 0,1,2 {switch}");
                assert!(lines.contains(&want), "{want}");
            }
        }
        assert_eq!(lines.last().map(String::as_str), Some("report"));
    }

    #[test]
    fn stitching_reaches_the_training_of_tals_networks_only() {
        let lines = stages(Path::new("r"), Scale::Paper, Methods::Scale, &[0], 10);
        let trains: Vec<String> = lines
            .iter()
            .filter(|a| a[0] == "train")
            .map(|a| a.join(" "))
            .collect();
        assert_eq!(trains.len(), 6, "{trains:?}");
        for t in &trains {
            assert_eq!(t.ends_with("--stitch 10"), !t.contains("--model"), "{t}");
        }
        assert!(
            stages(Path::new("r"), Scale::Paper, Methods::Scale, &[0], 0)
                .iter()
                .all(|a| !a.contains(&"--stitch".to_string())),
            "off by default"
        );
    }
}
