//! `tal-agent`: the method of the paper. By default it starts an embedded tal-server, so no
//! command needs a server started by hand; `--server URL` (with `TAL_TOKEN`) uses a running one.

mod commands;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use commands::bench::{BenchCommand, run_bench};
use commands::evaluate::{EvalArgs, run_eval, run_report, run_summarize};
use commands::explore::{
    DatasetArgs, ExploreArgs, KgCommand, run_check, run_dataset, run_episodes, run_explore, run_kg,
};
use commands::learn::{TrainArgs, ValidateArgs, run_train, run_validate};
use commands::pipeline::{Methods, Scale, run_all};
use commands::solve::{SolveArgs, run_solve};

/// mimalloc rather than glibc's allocator, as in tal-server (see the workspace Cargo.toml).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    version,
    about = "TAL: task-agnostic learning to accomplish new tasks. Explores a house without a task, learns fragmented knowledge \
             from it, and composes that knowledge into plans for new tasks."
)]
#[command(
    after_help = "Start with the whole pipeline (about 5 minutes):\n  tal-agent run --out runs/demo\n\nOr stage by stage:\n  tal-agent explore --out runs/a\n  tal-agent dataset --run runs/a --kind 1\n  tal-agent train --run runs/a --dataset I\n  tal-agent eval --run runs/a --dataset I --method tal\n  tal-agent eval --run runs/a --dataset I --method bc\n  tal-agent report --run runs/a"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Explores the house without a task (Algorithm 1) into RUN_DIR/kg.sqlite. Killed and started
    /// again with the same flags, it resumes where it stopped.
    Explore(ExploreArgs),
    /// Samples Dataset-I or Dataset-II from RUN_DIR's knowledge graph into RUN_DIR/datasets/NAME.
    Dataset(DatasetArgs),
    /// Replays every task of a dataset split in the environment and checks that it reaches its goal.
    CheckDataset {
        #[command(flatten)]
        of: SplitOf,
        /// Use the tal-server at this URL instead of an embedded one.
        #[arg(long)]
        server: Option<String>,
    },
    /// Writes a dataset split's paths as offline-RL episodes (states, actions, the paper's
    /// Eq. 16 rewards, terminations), one JSON line per task, into
    /// RUN_DIR/episodes/DATASET/SPLIT.jsonl; `python -m tal_gym.minari_export` makes a Minari
    /// dataset of them.
    Episodes {
        /// The run folder.
        #[arg(long)]
        run: PathBuf,
        /// The dataset's name (`I`, `II`, or the --name it was sampled with).
        #[arg(long)]
        dataset: String,
        /// The split.
        #[arg(long, default_value = "train", value_parser = ["train", "val", "test"])]
        split: String,
    },
    /// Trains the AFE (with its classifier) and/or the APN, or the CQL or PT baseline, on a dataset's
    /// training split, measuring the validation split after every epoch, into
    /// RUN_DIR/models/DATASET.
    Train(TrainArgs),
    /// Measures a dataset's saved checkpoints on its validation split, beside majority-class
    /// and untrained baselines (what `train` prints at its end), and writes the AFE's
    /// action-feature bank (bank.bin) again from the saved AFE: the same bytes for the same
    /// checkpoint, and what a checkpoint from before a change of the bank's format needs.
    Validate(ValidateArgs),
    /// Plans every task of a dataset split with a method (TAL, BC), for the models of each seed,
    /// into RUN_DIR/eval/DATASET/VARIANT.jsonl, VARIANT.summary.json and VARIANT.timing.json
    /// (another split than test into RUN_DIR/eval/DATASET/SPLIT/, so it never replaces them).
    Eval(EvalArgs),
    /// Plans a task written as facts (`--goal "milk Inside fridge" --goal "fridge is Close"`),
    /// or each task of a suite file, with trained models, and executes the plan found, printing
    /// every step's outcome and the facts still unmet.
    Solve(SolveArgs),
    /// Writes evaluation summaries again from their saved result lines, without planning: what a
    /// summary written by an older version lacks (simulated actions per task) is filled in, and
    /// each variant's R_S and what changed are printed.
    Summarize {
        #[command(flatten)]
        of: SplitOf,
        /// The variants (`tal`, `bc`, `tal-no-apn`, ...: the names of the summaries in
        /// RUN_DIR/eval/DATASET, or its SPLIT folder); every one there when left out.
        variants: Vec<String>,
    },
    /// Writes RUN_DIR/report.md (tables shaped like the paper's, ours beside theirs) and a plot
    /// of R_S by plan length, from the evaluation summaries.
    Report {
        /// The run folder.
        #[arg(long)]
        run: PathBuf,
    },
    /// The whole pipeline on an embedded server: explore, the datasets (Dataset-I only at the
    /// demo scale), training, TAL and BC evaluation, report. Prints each stage's command before
    /// running it, and each stage's time at the end.
    Run {
        /// The run folder; created if missing.
        #[arg(long, default_value = "runs/default")]
        out: PathBuf,
        /// demo: about 5 minutes on two cores, enough to see TAL ahead of BC on Dataset-I;
        /// smoke: seconds, tiny networks, checks that every stage works (what CI runs); paper:
        /// the paper's sizes, both datasets.
        #[arg(long, value_enum, default_value = "demo")]
        scale: Scale,
        /// scale: the scale's own methods (TAL and BC; CQL and PT too at smoke and paper); all:
        /// every row of the paper's Tables II–V, TD-MPC2 with and without MPC and TAL's seven
        /// ablations included (their networks trained too).
        #[arg(long, value_enum, default_value = "scale")]
        methods: Methods,
        /// Seeds to train and evaluate models for, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "0")]
        seeds: Vec<u64>,
        /// Beyond the paper: train TAL's APN (and so BC) also towards goals up to N actions
        /// away stitched from the training split (`train --stitch N`; the README's "goals
        /// stitched from the training split"). 0: off
        #[arg(long, default_value_t = 0, value_name = "N")]
        stitch: usize,
        /// Go on with a run that was cut off: skip the stages OUT/stages.jsonl records as
        /// finished with the same command lines (up to the first that differs: everything after
        /// it runs again), and let each evaluation go on from its journal (`eval --resume`).
        /// Exploration goes on from its finished rounds either way.
        #[arg(long)]
        resume: bool,
        /// Start no stage once this many seconds have passed, and stop an evaluation under
        /// way then after its waves under way (`eval --stop-after`); a training or other stage
        /// under way runs to its end. The run then fails saying how to go on (--resume). For
        /// machines lent in slots.
        #[arg(long, value_name = "SECS")]
        stop_after: Option<u64>,
    },
    /// Benchmarks: training samples per second, evaluation throughput.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
    /// Works with an existing knowledge graph.
    Kg {
        #[command(subcommand)]
        command: KgCommand,
    },
}

/// A dataset split of a run folder, for the commands that read one (test unless named).
#[derive(Args)]
struct SplitOf {
    /// The run folder.
    #[arg(long)]
    run: PathBuf,
    /// The dataset's name (`I`, `II`, or the --name it was sampled with).
    #[arg(long)]
    dataset: String,
    /// The split.
    #[arg(long, default_value = "test", value_parser = ["train", "val", "test"])]
    split: String,
}

fn dispatch(command: Command) -> Result<()> {
    match command {
        Command::Explore(args) => run_explore(args),
        Command::Dataset(args) => run_dataset(args),
        Command::CheckDataset {
            of:
                SplitOf {
                    run,
                    dataset,
                    split,
                },
            server,
        } => run_check(run, dataset, split, server),
        Command::Episodes {
            run,
            dataset,
            split,
        } => run_episodes(run, dataset, split),
        Command::Train(args) => run_train(args),
        Command::Validate(args) => run_validate(args),
        Command::Eval(args) => run_eval(args).map(|_| ()),
        Command::Solve(args) => run_solve(args),
        Command::Summarize {
            of:
                SplitOf {
                    run,
                    dataset,
                    split,
                },
            variants,
        } => run_summarize(run, &dataset, &split, variants),
        Command::Report { run } => run_report(run),
        Command::Run {
            out,
            scale,
            methods,
            seeds,
            stitch,
            resume,
            stop_after,
        } => run_all(&out, scale, methods, &seeds, stitch, resume, stop_after),
        Command::Bench { command } => run_bench(command),
        Command::Kg { command } => run_kg(command),
    }
}

fn main() -> ExitCode {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // Colours only for a person at a terminal: a log kept in a file stays plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    match dispatch(Cli::parse().command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tal-agent: {e:#}");
            ExitCode::from(2)
        }
    }
}
