//! `tal-agent solve`: a task a person writes as facts (`--goal "milk Inside fridge" --goal
//! "fridge is Close"`), or a suite of them (`--suite agent/tasks/household.txt`), planned with a
//! trained method and executed, each step printed with the facts still unmet.

use crate::commands::stdout::outln;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use tal_agent::harness::fact_goal::{FactTask, GoalState, load_suite};
use tal_agent::harness::kg::KnowledgeGraph;
use tal_agent::harness::lockstep::PlanRules;
use tal_agent::harness::run_dir::RunDir;
use tal_agent::harness::solve::{Solution, Start, solve};
use tal_agent::methods::{self, LoadContext, MethodOptions};

#[derive(Args)]
pub struct SolveArgs {
    /// The run folder (holding kg.sqlite and the trained models).
    #[arg(long)]
    pub run: PathBuf,
    /// A fact that must hold, in the scene graph's fact text: `milk Inside fridge`, `robot Close
    /// couch`, `fridge is Close`, `not light is On`. Repeat for several; or give --suite.
    #[arg(
        long = "goal",
        value_name = "FACT",
        required_unless_present = "suite",
        conflicts_with = "suite"
    )]
    pub goals: Vec<String>,
    /// A file of tasks, one `name: fact; fact` per line (`#` comments), e.g.
    /// agent/tasks/household.txt: each is planned and executed, and the success rate printed.
    #[arg(long)]
    pub suite: Option<PathBuf>,
    /// Whose models plan: the dataset they were trained on.
    #[arg(long, default_value = "I")]
    pub dataset: String,
    /// The models' seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The method that plans.
    #[arg(long, default_value = "tal", value_parser = clap::builder::PossibleValuesParser::new(methods::names()))]
    pub method: String,
    /// Start from this knowledge-graph node (0: where exploration started).
    #[arg(long, default_value_t = 0, conflicts_with_all = ["start", "start_seed"])]
    pub start_node: i64,
    /// Start from a fresh house reset with this seed (exploration knows seed 0's house best).
    #[arg(long, conflicts_with = "start")]
    pub start_seed: Option<u64>,
    /// Start from these snapshot bytes (sealed with the run's snapshot.key).
    #[arg(long)]
    pub start: Option<PathBuf>,
    /// Steps before a plan stops (paper: 60).
    #[arg(long, default_value_t = 60)]
    pub max_steps: usize,
    /// Use the tal-server at this URL (http:// or https://, CA from TAL_TLS_CA; token from TAL_TOKEN) instead of an embedded one; it needs the run's --snapshot-key-file RUN_DIR/snapshot.key.
    #[arg(long)]
    pub server: Option<String>,
    /// Print one JSON object per task on stdout instead of the steps.
    #[arg(long)]
    pub json: bool,
}

pub fn run_solve(args: SolveArgs) -> Result<()> {
    anyhow::ensure!(args.max_steps > 0, "--max-steps must be at least 1");
    let tasks = match &args.suite {
        Some(path) => load_suite(path)?,
        None => vec![FactTask::new("goal", &args.goals).context("--goal")?],
    };
    let run = RunDir::new(&args.run);
    let mut env = tal_agent::harness::env::open(args.server.as_deref(), &run)?;
    run.check_scene(&env.scene_fingerprint())?;
    let kg = KnowledgeGraph::open(&run.require_kg()?)?;
    let entry = methods::find(&args.method)?;
    let options = MethodOptions::default();
    let mut method = (entry.load)(&LoadContext {
        run: &run,
        dataset: &args.dataset,
        seed: args.seed,
        options: &options,
    })?;
    let start = match (&args.start, args.start_seed) {
        (Some(path), _) => {
            let bytes = std::fs::read(path)
                .with_context(|| format!("--start {}: cannot read it", path.display()))?;
            Start::from_snapshot(env.as_mut(), bytes)
                .with_context(|| format!("--start {}", path.display()))?
        }
        (None, Some(seed)) => {
            let (instance, graph) = env.create(seed)?;
            let snapshot = env.snapshot(instance)?;
            env.destroy(instance)?;
            Start { snapshot, graph }
        }
        (None, None) => {
            anyhow::ensure!(
                (0..kg.node_count()?).contains(&args.start_node),
                "--start-node {}: the knowledge graph has nodes 0 to {}",
                args.start_node,
                kg.node_count()? - 1
            );
            Start {
                snapshot: kg.snapshot(args.start_node)?,
                graph: kg.graph(args.start_node)?,
            }
        }
    };
    let rules = PlanRules {
        max_steps: args.max_steps,
        skip_failed: false,
    };
    let solutions = solve(
        env.as_mut(),
        &kg,
        method.as_mut(),
        &start,
        &tasks,
        &rules,
        8,
    )?;
    for s in &solutions {
        if args.json {
            outln!("{}", serde_json::to_string(s)?);
        } else {
            print_solution(s);
        }
    }
    if !args.json && solutions.len() > 1 {
        let solved = solutions.iter().filter(|s| s.solved).count();
        outln!(
            "{} solved {solved} of {} tasks ({:.1} %) with the models of {}/seed-{}",
            args.method,
            solutions.len(),
            100.0 * solved as f64 / solutions.len() as f64,
            args.dataset,
            args.seed
        );
    }
    Ok(())
}

fn print_solution(s: &Solution) {
    outln!("{}: {}", s.task, s.facts.join("; "));
    if s.unmet_at_start.is_empty() {
        outln!("  already holds at the start");
        return;
    }
    match &s.goal {
        GoalState::Unknown { facts } => {
            outln!(
                "  not solved: exploration never reached a state where {} held, so there is no goal state to plan towards",
                facts
                    .iter()
                    .map(|f| format!("`{f}`"))
                    .collect::<Vec<_>>()
                    .join(" and ")
            );
            return;
        }
        GoalState::Composed { parts } => outln!(
            "  planning towards a goal composed of {}; {} actions simulated",
            parts
                .iter()
                .map(|(object, node)| format!(
                    "{} from node {node}",
                    tal_vocab::fact::node_name(*object)
                ))
                .collect::<Vec<_>>()
                .join(", "),
            s.simulated_actions
        ),
    }
    for (i, step) in s.steps.iter().enumerate() {
        let outcome = if step.ok {
            "ok".to_string()
        } else {
            format!("failed: {}", step.failure)
        };
        let unmet = if step.unmet.is_empty() {
            "every fact holds".to_string()
        } else {
            format!("unmet: {}", step.unmet.join("; "))
        };
        outln!("  {:2}. {:<40} {outcome:<22} {unmet}", i + 1, step.action);
    }
    match (&s.solved, &s.plan_ended) {
        (true, _) => outln!(
            "  solved in {} steps (plan {})",
            s.steps.len(),
            s.chooser.as_deref().unwrap_or("-")
        ),
        (false, ended) => outln!(
            "  not solved: no plan reached the facts; the one shown ended with {}",
            ended.as_deref().unwrap_or("its last action")
        ),
    }
}
