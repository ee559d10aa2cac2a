//! `tal-agent`: the method of the paper. By default it starts an embedded tal-server, so no
//! command needs a server started by hand; `--server URL` (with `TAL_TOKEN`) uses a running one.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use tal_agent::explore::{ExploreConfig, explore, open_kg};
use tal_agent::export::{Format, export};
use tal_agent::files::write_atomic;
use tal_agent::kg::KnowledgeGraph;
use tal_agent::stats::ExploreStats;

/// mimalloc rather than glibc's allocator, as in tal-server (see the workspace Cargo.toml).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(version, about = "TAL: task-agnostic exploration into a knowledge graph, and the datasets sampled from it")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Explores the house without a task (Algorithm 1) into RUN_DIR/kg.sqlite. Killed and started
    /// again with the same flags, it resumes where it stopped.
    Explore(ExploreArgs),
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
