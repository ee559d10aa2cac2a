//! `tal-agent run`: the whole method on an embedded server, as the sequence of the commands a
//! user would type (each printed before it runs), so that every stage of a run can be repeated
//! or changed by hand.

use std::path::Path;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};

/// How big a run is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Scale {
    /// A few minutes: a short exploration, small datasets, tiny networks, one seed. What CI runs.
    Smoke,
    /// The paper's sizes: 600 rounds, Datasets I and II in full, the default networks.
    Paper,
}

/// The flags a scale adds to each stage's command line.
struct StageFlags {
    explore: &'static [&'static str],
    dataset_one: &'static [&'static str],
    dataset_two: &'static [&'static str],
    train_one: &'static [&'static str],
    train_two: &'static [&'static str],
}

/// The command lines of a run at `scale` into `out`, with models for `seeds`.
pub fn stages(out: &Path, scale: Scale, seeds: &[u64]) -> Vec<Vec<String>> {
    let run = out.display().to_string();
    let seed_list = seeds
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()
        .join(",");
    // Training lengths per dataset: Dataset-II's training split is a quarter of Dataset-I's
    // (2400 short paths), so its networks take more passes over it in about the same time.
    let flags = match scale {
        Scale::Smoke => StageFlags {
            explore: &["--rounds", "60"],
            dataset_one: &["--per-length", "10", "--max-length", "3"],
            dataset_two: &[
                "--train-per-length",
                "15",
                "--train-max-length",
                "2",
                "--eval-per-length",
                "5",
                "--max-length",
                "4",
            ],
            train_one: &["--epochs", "2", "--hidden", "16", "--feature", "64"],
            train_two: &["--epochs", "2", "--hidden", "16", "--feature", "64"],
        },
        Scale::Paper => StageFlags {
            explore: &[],
            dataset_one: &[],
            dataset_two: &[],
            train_one: &[],
            train_two: &["--afe-epochs", "7", "--apn-epochs", "5"],
        },
    };
    let line = |head: &[&str], tail: &[&str]| {
        head.iter()
            .chain(tail)
            .map(|s| s.to_string())
            .collect::<Vec<String>>()
    };
    let mut lines = vec![
        line(&["explore", "--out", &run], flags.explore),
        line(
            &["dataset", "--run", &run, "--kind", "1"],
            flags.dataset_one,
        ),
        line(
            &["dataset", "--run", &run, "--kind", "2"],
            flags.dataset_two,
        ),
    ];
    for (dataset, train) in [("I", flags.train_one), ("II", flags.train_two)] {
        for seed in seeds {
            lines.push(line(
                &[
                    "train",
                    "--run",
                    &run,
                    "--dataset",
                    dataset,
                    "--seed",
                    &seed.to_string(),
                ],
                train,
            ));
        }
        for method in ["tal", "bc"] {
            lines.push(line(
                &[
                    "eval",
                    "--run",
                    &run,
                    "--dataset",
                    dataset,
                    "--method",
                    method,
                    "--seeds",
                    &seed_list,
                ],
                &[],
            ));
        }
    }
    lines.push(line(&["report", "--run", &run], &[]));
    lines
}

/// Runs every stage in order, stopping at the first that fails.
pub fn run_all(out: &Path, scale: Scale, seeds: &[u64]) -> Result<()> {
    anyhow::ensure!(!seeds.is_empty(), "--seeds must name at least one seed");
    let started = std::time::Instant::now();
    for args in stages(out, scale, seeds) {
        println!("\n$ tal-agent {}", args.join(" "));
        let cli = crate::Cli::try_parse_from(
            std::iter::once("tal-agent".to_string()).chain(args.iter().cloned()),
        )
        .with_context(|| format!("the {} stage's command line", args[0]))?;
        crate::dispatch(cli.command)
            .with_context(|| format!("stage `tal-agent {}`", args.join(" ")))?;
    }
    println!(
        "\nthe whole run took {:.0} s; the report is {}/report.md",
        started.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}
