//! tal-scene: the house on the command line. Inspect it, run actions given as text, run
//! random walks with determinism checks, and benchmark it. No server involved.

mod bench;

use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use serde_json::json;
use tal_server::scene::random_walk::{WalkConfig, random_walk};
use tal_server::scene::{
    Action, ActionKind, ActionSpace, ObjectId, ROBOT_NAME, STATE_NAMES, Scene,
};

/// mimalloc rather than glibc's allocator: see the workspace Cargo.toml.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "tal-scene",
    version,
    about = "The TAL house (Rapier3d) on the command line: inspect, act, walk, benchmark"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the vocabulary: objects, robot, action names, states and action-space sizes.
    Info {
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// List the action space: id and text of every executable action.
    Actions {
        /// List every enumerated action, executable or not.
        #[arg(long)]
        all: bool,
    },
    /// Print the scene graph after a reset (nodes and edges) as JSON.
    Observe {
        /// Reset seed (spawn noise).
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Execute actions given as text, e.g. "pickNplaceAonB(book, table2)", and print for each
    /// the outcome, the settle ticks and the scene-graph facts it added and removed.
    Run {
        /// Reset seed (spawn noise).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print one JSON object per action (keys action, ok, reason, message, ticks, added, removed).
        #[arg(long)]
        json: bool,
        /// Leave Close edges out of the printed facts (they change with every move).
        #[arg(long)]
        no_close: bool,
        /// The actions, in order.
        #[arg(required = true)]
        actions: Vec<String>,
    },
    /// Execute random executable actions from random earlier states (restored from snapshot
    /// bytes), checking on a sample of steps that the original, a restored snapshot and a clone
    /// step identically.
    Random {
        /// Seed of the walk and of the first reset.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Number of actions.
        #[arg(long, default_value_t = 2000)]
        actions: usize,
        /// Check determinism before every k-th action (0 turns checks off).
        #[arg(long, default_value_t = 10)]
        check_every: usize,
        /// Chance of restoring a random earlier state before each action.
        #[arg(long, default_value_t = 0.2)]
        restore_probability: f32,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Benchmark settled actions per second, snapshot, restore and clone, with a physics tick
    /// as the baseline measured in the same run; medians over rounds.
    Bench {
        /// Rounds of the random workload (the median is reported).
        #[arg(long, default_value_t = 5)]
        rounds: usize,
        /// Actions per round.
        #[arg(long, default_value_t = 1000)]
        actions: usize,
        /// Repetitions of each snapshot / restore / clone timing.
        #[arg(long, default_value_t = 500)]
        repeats: usize,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, so printing into a closed pipe (`tal-scene actions | head`) would
    // panic; a command-line tool should end quietly instead, as `cat` does. tal-scene opens no
    // sockets, so nothing else depends on the signal being ignored.
    #[cfg(unix)]
    // SAFETY: called first in main, before any thread exists; SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tal-scene: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Info { json } => info(json),
        Command::Actions { all } => {
            let space = ActionSpace::new();
            let ids: Vec<u32> = if all {
                (0..space.enumerated() as u32).collect()
            } else {
                space.executable().to_vec()
            };
            for id in ids {
                println!("{id}\t{}", space.get(id).expect("listed ids exist"));
            }
            Ok(())
        }
        Command::Observe { seed } => {
            println!(
                "{}",
                serde_json::to_string_pretty(&Scene::new(seed).observe())?
            );
            Ok(())
        }
        Command::Run {
            seed,
            json,
            no_close,
            actions,
        } => run_actions(seed, json, no_close, &actions),
        Command::Random {
            seed,
            actions,
            check_every,
            restore_probability,
            json,
        } => {
            if !(0.0..=1.0).contains(&restore_probability) {
                anyhow::bail!(
                    "--restore-probability must be between 0 and 1, got {restore_probability}"
                );
            }
            let cfg = WalkConfig {
                seed,
                actions,
                check_every,
                restore_probability,
                ..WalkConfig::default()
            };
            let report = random_walk(&cfg, |_, _, _| {});
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                println!("{}", serde_json::to_string_pretty(&report)?);
            }
            Ok(())
        }
        Command::Bench {
            rounds,
            actions,
            repeats,
            json,
        } => bench::run(rounds.max(1), actions.max(1), repeats.max(1), json),
    }
}

fn info(json: bool) -> Result<()> {
    let space = ActionSpace::new();
    let objects: Vec<&str> = ObjectId::all().map(|o| o.name()).collect();
    let actions: Vec<&str> = ActionKind::ALL.iter().map(|k| k.name()).collect();
    if json {
        let value = json!({
            "objects": objects,
            "robot": ROBOT_NAME,
            "actions": actions,
            "states": STATE_NAMES,
            "action_space": {"enumerated": space.enumerated(), "executable": space.executable().len()},
            "relations": ["Close", "Inside", "On", "Stuck"],
        });
        println!("{value}");
    } else {
        println!("objects ({}): {}", objects.len(), objects.join(", "));
        println!("robot: {ROBOT_NAME}");
        println!("actions ({}): {}", actions.len(), actions.join(", "));
        println!("states ({}): {}", STATE_NAMES.len(), STATE_NAMES.join(", "));
        println!(
            "action space: {} enumerated, {} executable",
            space.enumerated(),
            space.executable().len()
        );
    }
    Ok(())
}

fn run_actions(seed: u64, json: bool, no_close: bool, texts: &[String]) -> Result<()> {
    let actions: Vec<Action> = texts
        .iter()
        .enumerate()
        .map(|(i, t)| Action::parse(t).with_context(|| format!("action {} ({t:?})", i + 1)))
        .collect::<Result<_>>()?;
    let mut scene = Scene::new(seed);
    let keep = |f: &String| !(no_close && f.contains(" Close "));
    let mut before = scene.observe().facts();
    for action in &actions {
        let outcome = scene.step(action);
        let after = scene.observe().facts();
        let added: Vec<&String> = after.difference(&before).filter(|f| keep(f)).collect();
        let removed: Vec<&String> = before.difference(&after).filter(|f| keep(f)).collect();
        let (ok, reason, message) = match &outcome.result {
            Ok(()) => (true, None, None),
            Err(f) => (false, Some(f.code()), Some(f.to_string())),
        };
        if json {
            let value = json!({
                "action": action.text(), "ok": ok, "reason": reason, "message": message,
                "ticks": outcome.ticks, "added": added, "removed": removed,
                "escaped": outcome.escaped.iter().map(|o| o.name()).collect::<Vec<_>>(),
            });
            println!("{value}");
        } else {
            match &message {
                None => println!("{action}: ok, {} ticks", outcome.ticks),
                Some(m) => println!(
                    "{action}: failed ({}): {m}, {} ticks",
                    reason.unwrap_or_default(),
                    outcome.ticks
                ),
            }
            for f in &added {
                println!("  + {f}");
            }
            for f in &removed {
                println!("  - {f}");
            }
        }
        before = after;
    }
    Ok(())
}
