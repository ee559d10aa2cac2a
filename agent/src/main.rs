//! `tal-agent`: the method of the paper. By default it starts an embedded tal-server, so no
//! command needs a server started by hand; `--server URL` (with `TAL_TOKEN`) uses a running one.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use tal_agent::dataset::{self, DatasetSpec};
use tal_agent::explore::{ExploreConfig, explore, open_kg};
use tal_agent::export::{Format, export};
use tal_agent::files::write_atomic;
use tal_agent::kg::KnowledgeGraph;
use tal_agent::learn::gnn::EncoderConfig;
use tal_agent::learn::models::ModelConfig;
use tal_agent::learn::train::{Graphs, TrainConfig, Which, train};
use tal_agent::replay::replay;
use tal_agent::samples;
use tal_agent::stats::ExploreStats;

/// mimalloc rather than glibc's allocator, as in tal-server (see the workspace Cargo.toml).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(version, about = "TAL: task-agnostic exploration into a knowledge graph, and the datasets sampled from it")]
#[command(
    after_help = "Typical use:\n  tal-agent explore --out runs/a\n  tal-agent dataset --run runs/a --kind 1\n  tal-agent dataset --run runs/a --kind 2\n  tal-agent check-dataset --run runs/a --dataset I --split test"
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
        /// The run folder.
        #[arg(long)]
        run: PathBuf,
        /// The dataset's name (`I`, `II`, or the --name it was sampled with).
        #[arg(long)]
        dataset: String,
        /// The split.
        #[arg(long, default_value = "test", value_parser = ["train", "val", "test"])]
        split: String,
        /// Use the tal-server at this URL instead of an embedded one.
        #[arg(long)]
        server: Option<String>,
    },
    /// Trains the AFE (with its classifier) and/or the APN on a dataset's training split,
    /// measuring the validation split after every epoch, into RUN_DIR/models/DATASET.
    Train(TrainArgs),
    /// Works with an existing knowledge graph.
    Kg {
        #[command(subcommand)]
        command: KgCommand,
    },
}

#[derive(Subcommand)]
enum KgCommand {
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
struct ExploreArgs {
    /// The run folder; created if missing.
    #[arg(long)]
    out: PathBuf,
    /// Rounds of exploration (paper: 600). Resuming with more rounds extends the run.
    #[arg(long, default_value_t = ExploreConfig::default().rounds)]
    rounds: u32,
    /// Steps in the first round (paper: 20).
    #[arg(long, default_value_t = ExploreConfig::default().first_steps)]
    first_steps: u32,
    /// Steps in every later round (paper: 5).
    #[arg(long, default_value_t = ExploreConfig::default().steps)]
    steps: u32,
    /// Failed attempts at one node before a round ends (paper: 30).
    #[arg(long, default_value_t = ExploreConfig::default().attempts)]
    attempts: u32,
    /// Seeds the house and every random choice.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Use the tal-server at this URL (http://host:port; token from TAL_TOKEN) instead of an embedded one.
    #[arg(long)]
    server: Option<String>,
    /// Print the statistics as one JSON object on stdout (no progress bar).
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct DatasetArgs {
    /// The run folder (holding kg.sqlite).
    #[arg(long)]
    run: PathBuf,
    /// 1: Dataset-I (the same count for every length, split 6:2:2); 2: Dataset-II (short
    /// lengths for training, long ones for validation and test).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=2))]
    kind: u8,
    /// The dataset's folder name under RUN_DIR/datasets (default: I or II).
    #[arg(long)]
    name: Option<String>,
    /// Dataset-I: tasks per length, over all splits (paper: 300).
    #[arg(long, default_value_t = 300)]
    per_length: usize,
    /// Dataset-II: training tasks per short length (paper: 800).
    #[arg(long, default_value_t = 800)]
    train_per_length: usize,
    /// Dataset-II: validation tasks, and as many test tasks, per long length (paper: 500).
    #[arg(long, default_value_t = 500)]
    eval_per_length: usize,
    /// Shortest plan length.
    #[arg(long, default_value_t = 1)]
    min_length: usize,
    /// Longest plan length (paper: 10).
    #[arg(long, default_value_t = 10)]
    max_length: usize,
    /// Dataset-II: the longest length used for training; longer ones are validation and test (paper: 3).
    #[arg(long, default_value_t = 3)]
    train_max_length: usize,
    /// Seeds the sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Only paths that start at the initial node (the exploration's tree rarely branches there, so few exist).
    #[arg(long)]
    from_root: bool,
    /// Print the counts as one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct TrainArgs {
    /// The run folder (holding kg.sqlite and datasets/).
    #[arg(long)]
    run: PathBuf,
    /// The dataset to train on (`I`, `II`, or a --name given to `dataset`).
    #[arg(long)]
    dataset: String,
    /// Which networks to train.
    #[arg(long, value_enum, default_value = "all")]
    model: Which,
    /// Passes over the training split.
    #[arg(long, default_value_t = 5)]
    epochs: usize,
    /// Samples per step (the graphs of a step are batched into one disjoint graph).
    #[arg(long, default_value_t = 16)]
    batch: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Seeds initialisation and shuffling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Hidden size of the graph encoders (paper: 128).
    #[arg(long, default_value_t = 128)]
    hidden: usize,
    /// Size of the action feature (paper: 4096).
    #[arg(long, default_value_t = 4096)]
    feature: usize,
    /// ε of the cosine loss: different actions are pushed below this cosine.
    #[arg(long, default_value_t = 0.1)]
    margin: f32,
    /// Ablation: train the AFE with the classification loss only.
    #[arg(long)]
    cls_only: bool,
    /// Ablation: an MLP in place of the graph network.
    #[arg(long)]
    mlp: bool,
}

fn run_train(args: TrainArgs) -> Result<()> {
    anyhow::ensure!(args.epochs > 0 && args.batch > 1, "--epochs must be at least 1 and --batch at least 2");
    let kg = KnowledgeGraph::open(&args.run.join("kg.sqlite"))?;
    let (train_tasks, val_tasks) = (dataset::load(&args.run, &args.dataset, "train")?, dataset::load(&args.run, &args.dataset, "val")?);
    let triplets = (samples::all_triplets(&train_tasks), samples::all_triplets(&val_tasks));
    let proposals = (samples::all_proposals(&train_tasks), samples::all_proposals(&val_tasks));
    let graphs = Graphs::load(&kg, train_tasks.iter().chain(&val_tasks).flat_map(|t| t.nodes.iter().copied()))?;
    let model = ModelConfig {
        encoder: EncoderConfig { hidden: args.hidden, mlp: args.mlp, ..EncoderConfig::default() },
        feature: args.feature,
        ..ModelConfig::default()
    };
    let config = TrainConfig {
        model,
        epochs: args.epochs,
        batch: args.batch,
        lr: args.lr,
        seed: args.seed,
        margin: args.margin,
        cls_only: args.cls_only,
    };
    let dir = args.run.join("models").join(&args.dataset);
    let sizes = |name: &str| match name {
        "afe" => triplets.0.len(),
        _ => proposals.0.len(),
    };
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} {msg} [{bar:30}] {pos}/{len} samples").expect("template").progress_chars("=> "),
    );
    let started = std::time::Instant::now();
    let results =
        train(args.model, &graphs, (&triplets.0, &triplets.1), (&proposals.0, &proposals.1), &config, &dir, |name, epoch, done| {
            bar.set_length(sizes(name) as u64);
            bar.set_message(format!("{name} epoch {epoch}/{}", config.epochs));
            bar.set_position(done.min(sizes(name)) as u64);
        })?;
    bar.finish_and_clear();
    for (name, history) in &results {
        println!("{name}: epoch  train loss  val loss  val accuracy  secs");
        for e in history {
            println!("{name}: {:5}  {:10.4}  {:8.4}  {:11.1}%  {:4.0}", e.epoch, e.train_loss, e.val_loss, 100.0 * e.val_accuracy, e.secs);
        }
    }
    println!(
        "trained in {:.0} s; wrote {}/{{afe,apn}}.{{bpk,json}}, *_history.csv, *_history.svg",
        started.elapsed().as_secs_f64(),
        dir.display()
    );
    Ok(())
}

fn run_dataset(args: DatasetArgs) -> Result<()> {
    anyhow::ensure!(args.min_length >= 1 && args.min_length <= args.max_length, "--min-length must be at least 1 and at most --max-length");
    let kg = KnowledgeGraph::open(&args.run.join("kg.sqlite"))?;
    let spec = if args.kind == 1 {
        DatasetSpec::one(args.per_length, args.min_length..=args.max_length, args.seed, args.from_root)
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
    let data = dataset::sample(&dataset::tree_of(&kg)?, &spec)?;
    let dir = dataset::save(&args.run, &name, &data)?;
    let counts = dataset::counts(&data);
    for (length, asked, found) in &data.short {
        eprintln!("length {length}: {asked} tasks asked, only {found} distinct paths exist");
    }
    if args.json {
        println!("{}", serde_json::to_string(&counts)?);
    } else {
        for (split, per) in &counts {
            let total: usize = per.values().sum::<usize>();
            let mut per: Vec<(usize, usize)> = per.iter().map(|(l, &n)| (l.parse().unwrap_or(0), n)).collect();
            per.sort();
            let cells: Vec<String> = per.iter().map(|(l, n)| format!("{l}:{n}")).collect();
            println!("{split:>5}: {total:5} tasks  (length:count {})", cells.join(" "));
        }
        println!("wrote {}/{{train,val,test}}.jsonl", dir.display());
    }
    Ok(())
}

fn run_check(run: PathBuf, name: String, split: String, server: Option<String>) -> Result<()> {
    let kg = KnowledgeGraph::open(&run.join("kg.sqlite"))?;
    let tasks = dataset::load(&run, &name, &split)?;
    let mut env = tal_agent::env::open(server.as_deref())?;
    let (instance, _) = env.create(0)?;
    let bar = ProgressBar::new(tasks.len() as u64);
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
    println!("{}/{} tasks of {name}/{split} reach their goal when replayed", tasks.len() - failed.len(), tasks.len());
    for r in failed.iter().take(10) {
        println!(
            "  {}: {}",
            r.id,
            r.failed.as_ref().map_or("the goal check fails at the end".to_string(), |(a, why)| format!("{a} failed ({why})"))
        );
    }
    anyhow::ensure!(failed.is_empty(), "{} tasks did not replay to their goal", failed.len());
    Ok(())
}

fn run_explore(args: ExploreArgs) -> Result<()> {
    let cfg =
        ExploreConfig { seed: args.seed, rounds: args.rounds, first_steps: args.first_steps, steps: args.steps, attempts: args.attempts };
    anyhow::ensure!(cfg.attempts > 0, "--attempts must be at least 1");
    std::fs::create_dir_all(&args.out).with_context(|| format!("--out {}", args.out.display()))?;
    let mut env = tal_agent::env::open(args.server.as_deref())?;
    let (mut kg, instance) = open_kg(env.as_mut(), &args.out.join("kg.sqlite"), &cfg)?;
    let done = kg.finished_rounds()?;
    if done > 0 {
        tracing::info!(rounds_done = done, "resuming");
    }
    let bar = if args.json { ProgressBar::hidden() } else { ProgressBar::new(cfg.rounds as u64) };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} rounds, {msg}").expect("template").progress_chars("=> "),
    );
    bar.set_position(done.min(cfg.rounds) as u64);
    explore(env.as_mut(), &mut kg, instance, &cfg, |round, nodes| {
        bar.set_position(round as u64);
        bar.set_message(format!("{nodes} states"));
    })?;
    bar.finish_and_clear();
    env.destroy(instance)?;
    let stats = ExploreStats::of(&kg)?;
    stats.save(&args.out)?;
    if args.json {
        println!("{}", serde_json::to_string(&stats)?);
    } else {
        println!("{}\nwrote {}/{{kg.sqlite, stats.json, actions.svg, objects.svg}}", stats.summary(), args.out.display());
    }
    Ok(())
}

fn run_kg(command: KgCommand) -> Result<()> {
    match command {
        KgCommand::Export { run, format, out } => {
            let kg = KnowledgeGraph::open(&run.join("kg.sqlite"))?;
            let out = out.unwrap_or_else(|| run.join(if format == Format::Dot { "kg.dot" } else { "kg.graphml" }));
            write_atomic(&out, export(&kg, format)?.as_bytes())?;
            println!("wrote {}", out.display());
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
    let result = match Cli::parse().command {
        Command::Explore(args) => run_explore(args),
        Command::Dataset(args) => run_dataset(args),
        Command::CheckDataset { run, dataset, split, server } => run_check(run, dataset, split, server),
        Command::Train(args) => run_train(args),
        Command::Kg { command } => run_kg(command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tal-agent: {e:#}");
            ExitCode::from(2)
        }
    }
}
