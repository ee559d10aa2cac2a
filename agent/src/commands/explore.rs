//! The first two stages: exploring into a knowledge graph, sampling datasets from it, replaying
//! them, and exporting the graph and the datasets' paths as episodes.

use crate::commands::stdout::outln;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use tal_agent::harness::dataset::{self, DatasetSpec};
use tal_agent::harness::episodes::episodes;
use tal_agent::harness::explore::{ExploreConfig, explore, open_kg};
use tal_agent::harness::export::{Format, export};
use tal_agent::harness::files::write_atomic;
use tal_agent::harness::kg::KnowledgeGraph;
use tal_agent::harness::replay::replay;
use tal_agent::harness::run_dir::{RUN_FORMAT_VERSION, RunDir, RunInfo};
use tal_agent::harness::stats::ExploreStats;
use tal_agent::models::train::Graphs;

#[derive(Subcommand)]
pub enum KgCommand {
    /// Writes the knowledge graph as DOT or GraphML.
    Export {
        /// The run folder (holding kg.sqlite).
        #[arg(long)]
        run: PathBuf,
        /// Output format.
        #[arg(long, value_enum)]
        format: Format,
        /// Output file (default: RUN_DIR/kg.dot or RUN_DIR/kg.graphml).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Args)]
pub struct ExploreArgs {
    /// The run folder; created if missing.
    #[arg(long)]
    pub out: PathBuf,
    /// Rounds of exploration (paper: 600). Resuming with more rounds extends the run.
    #[arg(long, default_value_t = ExploreConfig::default().rounds)]
    pub rounds: u32,
    /// Steps in the first round (paper: 20).
    #[arg(long, default_value_t = ExploreConfig::default().first_steps)]
    pub first_steps: u32,
    /// Steps in every later round (paper: 5).
    #[arg(long, default_value_t = ExploreConfig::default().steps)]
    pub steps: u32,
    /// Failed attempts at one node before a round ends (paper: 30).
    #[arg(long, default_value_t = ExploreConfig::default().attempts)]
    pub attempts: u32,
    /// Seeds the house and every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Use the tal-server at this URL (http://host:port, or https:// trusting the CA in TAL_TLS_CA or the system's roots; token from TAL_TOKEN) instead of an embedded one. The run's snapshots are then sealed with that server's key: later commands need a server with the same --snapshot-key-file, or that file copied to RUN_DIR/snapshot.key for the embedded one.
    #[arg(long)]
    pub server: Option<String>,
    /// Print the statistics as one JSON object on stdout (no progress bar).
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct DatasetArgs {
    /// The run folder (holding kg.sqlite).
    #[arg(long)]
    pub run: PathBuf,
    /// 1: Dataset-I (the same count for every length, split 6:2:2); 2: Dataset-II (short
    /// lengths for training, long ones for validation and test).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub kind: u8,
    /// The dataset's folder name under RUN_DIR/datasets (default: I or II).
    #[arg(long)]
    pub name: Option<String>,
    /// Dataset-I: tasks per length, over all splits (paper: 300).
    #[arg(long, default_value_t = 300)]
    pub per_length: usize,
    /// Dataset-II: training tasks per short length (paper: 800).
    #[arg(long, default_value_t = 800)]
    pub train_per_length: usize,
    /// Dataset-II: validation tasks, and as many test tasks, per long length (paper: 500).
    #[arg(long, default_value_t = 500)]
    pub eval_per_length: usize,
    /// Shortest plan length.
    #[arg(long, default_value_t = 1)]
    pub min_length: usize,
    /// Longest plan length (paper: 10).
    #[arg(long, default_value_t = 10)]
    pub max_length: usize,
    /// Dataset-II: the longest length used for training; longer ones are validation and test (paper: 3).
    #[arg(long, default_value_t = 3)]
    pub train_max_length: usize,
    /// Seeds the sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Only paths that start at the initial node (the exploration's tree rarely branches there, so few exist).
    #[arg(long)]
    pub from_root: bool,
    /// Print the counts as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

pub fn run_explore(args: ExploreArgs) -> Result<()> {
    let cfg = ExploreConfig {
        seed: args.seed,
        rounds: args.rounds,
        first_steps: args.first_steps,
        steps: args.steps,
        attempts: args.attempts,
    };
    anyhow::ensure!(cfg.attempts > 0, "--attempts must be at least 1");
    let run = RunDir::new(&args.out);
    let mut env = tal_agent::harness::env::open(args.server.as_deref(), &run)?;
    run.create(&RunInfo {
        format_version: RUN_FORMAT_VERSION,
        scene_fingerprint: env.scene_fingerprint(),
        agent_version: env!("CARGO_PKG_VERSION").to_string(),
        explore: serde_json::from_str(&cfg.identity())?,
    })
    .with_context(|| format!("--out {}", args.out.display()))?;
    let (mut kg, instance) = open_kg(env.as_mut(), &run.kg(), &cfg)?;
    let done = kg.finished_rounds()?;
    if done > 0 {
        tracing::info!(rounds_done = done, "resuming");
    }
    let bar = super::progress::bar(cfg.rounds as u64, "rounds", args.json);
    bar.set_position(done.min(cfg.rounds) as u64);
    explore(env.as_mut(), &mut kg, instance, &cfg, |round, nodes| {
        bar.set_position(round as u64);
        bar.set_message(format!("{nodes} states"));
    })?;
    bar.finish_and_clear();
    env.destroy(instance)?;
    let stats = ExploreStats::of(&kg)?;
    stats.save(run.stats_dir())?;
    if args.json {
        outln!("{}", serde_json::to_string(&stats)?);
    } else {
        outln!(
            "{}\nwrote {}/{{kg.sqlite, stats.json, actions.svg, objects.svg}}",
            stats.summary(),
            args.out.display()
        );
    }
    Ok(())
}

pub fn run_dataset(args: DatasetArgs) -> Result<()> {
    anyhow::ensure!(
        args.min_length >= 1 && args.min_length <= args.max_length,
        "--min-length must be at least 1 and at most --max-length"
    );
    let run = RunDir::new(&args.run);
    let kg = KnowledgeGraph::open(&run.require_kg()?)?;
    let spec = if args.kind == 1 {
        DatasetSpec::one(
            args.per_length,
            args.min_length..=args.max_length,
            args.seed,
            args.from_root,
        )
    } else {
        anyhow::ensure!(
            (args.min_length..args.max_length).contains(&args.train_max_length),
            "--train-max-length must leave lengths for training and for evaluation within --min-length..--max-length"
        );
        DatasetSpec::two(
            args.train_per_length,
            args.min_length..=args.train_max_length,
            args.eval_per_length,
            args.train_max_length + 1..=args.max_length,
            args.seed,
            args.from_root,
        )
    };
    let name = args.name.unwrap_or_else(|| spec.name.clone());
    let data = dataset::sample(
        &dataset::tree_of(&kg)?,
        &spec,
        &dataset::goal_unmet_at_start(&kg),
    )?;
    let dir = dataset::save(&run, &name, &data)?;
    let counts = dataset::counts(&data);
    for (length, asked, found) in &data.short {
        eprintln!("length {length}: {asked} tasks asked, only {found} distinct paths exist");
    }
    if data.not_tasks > 0 {
        eprintln!(
            "{} paths passed over: the goal check already held at their start",
            data.not_tasks
        );
    }
    if args.json {
        outln!("{}", serde_json::to_string(&counts)?);
    } else {
        for (split, per) in &counts {
            let total: usize = per.values().sum::<usize>();
            let mut per: Vec<(usize, usize)> = per
                .iter()
                .map(|(l, &n)| (l.parse().unwrap_or(0), n))
                .collect();
            per.sort();
            let cells: Vec<String> = per.iter().map(|(l, n)| format!("{l}:{n}")).collect();
            outln!(
                "{split:>5}: {total:5} tasks  (length:count {})",
                cells.join(" ")
            );
        }
        outln!("wrote {}/{{train,val,test}}.jsonl", dir.display());
    }
    Ok(())
}

pub fn run_episodes(run: PathBuf, name: String, split: String) -> Result<()> {
    let run = RunDir::new(run);
    let kg = KnowledgeGraph::open(&run.require_kg()?)?;
    let train = dataset::load(&run, &name, "train")?;
    let tasks = if split == "train" {
        train.clone()
    } else {
        dataset::load(&run, &name, &split)?
    };
    let graphs = Graphs::load(
        &kg,
        train
            .iter()
            .chain(&tasks)
            .flat_map(|t| t.nodes.iter().copied()),
    )?;
    // Rewarded as CQL's replay buffer is: distances scaled by the training split's changes.
    let stats = graphs.training_stats(&train);
    let mut out = Vec::new();
    for e in episodes(&tasks, &graphs, &stats) {
        serde_json::to_writer(&mut out, &e)?;
        out.push(b'\n');
    }
    let path = run.episodes(&name, &split);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    write_atomic(&path, &out)?;
    outln!("wrote {} episodes to {}", tasks.len(), path.display());
    Ok(())
}

pub fn run_check(run: PathBuf, name: String, split: String, server: Option<String>) -> Result<()> {
    let run = RunDir::new(run);
    let kg = KnowledgeGraph::open(&run.require_kg()?)?;
    let tasks = dataset::load(&run, &name, &split)?;
    let mut env = tal_agent::harness::env::open(server.as_deref(), &run)?;
    run.check_scene(&env.scene_fingerprint())?;
    let (instance, _) = env.create(0)?;
    let bar = super::progress::bar(tasks.len() as u64, "tasks", false);
    bar.set_message(format!("replaying {name}/{split}"));
    let mut failed = Vec::new();
    for task in &tasks {
        let r = replay(env.as_mut(), &kg, instance, task)?;
        if !r.reached {
            failed.push(r);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    env.destroy(instance)?;
    outln!(
        "{}/{} tasks of {name}/{split} reach their goal when replayed",
        tasks.len() - failed.len(),
        tasks.len()
    );
    for r in failed.iter().take(10) {
        outln!(
            "  {}: {}",
            r.id,
            r.failed.as_ref().map_or(
                "the goal check fails at the end".to_string(),
                |(a, why)| format!("{a} failed ({why})")
            )
        );
    }
    anyhow::ensure!(
        failed.is_empty(),
        "{} tasks did not replay to their goal",
        failed.len()
    );
    Ok(())
}

pub fn run_kg(command: KgCommand) -> Result<()> {
    match command {
        KgCommand::Export { run, format, out } => {
            let kg = KnowledgeGraph::open(&RunDir::new(&run).require_kg()?)?;
            let out = out.unwrap_or_else(|| {
                run.join(if format == Format::Dot {
                    "kg.dot"
                } else {
                    "kg.graphml"
                })
            });
            write_atomic(&out, export(&kg, format)?.as_bytes())?;
            outln!("wrote {}", out.display());
            Ok(())
        }
    }
}
