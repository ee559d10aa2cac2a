//! The last stages: evaluating a method on a dataset split, and the run's report.

use crate::commands::stdout::outln;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use tal_agent::harness::evaluate::{EvalConfig, evaluate, resummarize, summarized_variants};
use tal_agent::harness::lockstep::PlanRules;
use tal_agent::harness::metrics::{Summary, Timing};
use tal_agent::harness::run_dir::RunDir;
use tal_agent::harness::search::SearchBudget;
use tal_agent::methods::tal::cag::BankReading;
use tal_agent::methods::tal::{Ablations, CandidateScore};
use tal_agent::methods::{self, MethodOptions};
use tal_agent::models::train_config::Retrained;

#[derive(Args)]
pub struct EvalArgs {
    /// The run folder (holding kg.sqlite, datasets/ and models/).
    #[arg(long)]
    pub run: PathBuf,
    /// The dataset (`I`, `II`, or a --name given to `dataset`).
    #[arg(long)]
    pub dataset: String,
    /// The split whose tasks are planned.
    #[arg(long, default_value = "test", value_parser = ["train", "val", "test"])]
    pub split: String,
    /// The method: `tal` (candidate sets from the AFE ordered by the APN, plus the all-actions
    /// plan), `bc` (the APN alone, part by part) or `tal-plus` (TAL's networks guiding a beam
    /// search in clones, beyond the paper).
    #[arg(long, default_value = "tal", value_parser = clap::builder::PossibleValuesParser::new(methods::names()))]
    pub method: String,
    /// The seeds whose models (RUN_DIR/models/DATASET/seed-S) are evaluated, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    pub seeds: Vec<u64>,
    /// TAL: MCAS as SIZE/EARLY_STOP pairs, comma-separated (default: the paper's seven).
    #[arg(long, value_delimiter = ',', value_parser = parse_set)]
    pub mcas: Vec<(usize, usize)>,
    /// Steps before a plan stops as incorrect (paper: 60).
    #[arg(long, default_value_t = 60)]
    pub max_steps: usize,
    /// Tasks planned side by side (their plans share one BatchStep per round).
    #[arg(long, default_value_t = 8)]
    pub wave: usize,
    /// Planning threads per seed, each with its own copy of the models and server connection,
    /// taking the seed's waves in turn (0: as many as there are cores per seed). The results are
    /// the same whatever the count.
    #[arg(long, default_value_t = 0)]
    pub lanes: usize,
    /// Plan only the split's first N tasks (0: all of them).
    #[arg(long, default_value_t = 0)]
    pub limit: usize,
    /// Plan only the first N tasks of each plan length (0: all of them), e.g. a fixed subset of
    /// the validation split to compare changes on; applied before --limit.
    #[arg(long, default_value_t = 0)]
    pub per_length: usize,
    /// Ablation: candidates in index order, not by APN score.
    #[arg(long)]
    pub no_apn: bool,
    /// Ablation: each candidate set alone; the best set is reported.
    #[arg(long)]
    pub no_mcas: bool,
    /// Ablation: a set is made again only when all of it was executed.
    #[arg(long)]
    pub no_early_stop: bool,
    /// Ablation: the index without PCA.
    #[arg(long)]
    pub no_pca: bool,
    /// Ablation: no all-actions plan beside the candidate sets.
    #[arg(long)]
    pub no_all: bool,
    /// Ablation: plan with the AFE trained with the classification loss only (`train
    /// --cls-only`, RUN_DIR/models/DATASET/seed-S/cls-only) and the main APN.
    #[arg(long)]
    pub cls_only: bool,
    /// Ablation: plan with the networks whose graph network is an MLP (`train --mlp`,
    /// RUN_DIR/models/DATASET/seed-S/mlp).
    #[arg(long)]
    pub mlp: bool,
    /// TAL, beyond the paper: rank candidates by the `product` of the APN's four part
    /// probabilities instead of their `sum` (the paper's). Written as its own variant
    /// (`tal-product`).
    #[arg(long, value_enum, default_value = "sum")]
    pub score: CandidateScore,
    /// TAL: how CAG reads the action-feature bank: `edges`, every training edge its own row
    /// (ours, the default), or `means`, one mean feature per action (the paper's; its own
    /// variant, `tal-bank-means`).
    #[arg(long, value_enum, default_value = "edges")]
    pub bank: BankReading,
    /// Meta-DT: the return to go at a plan's first step, in Eq. 16's rewards (completion 100,
    /// each step of progress 1); default: the training split's highest (the Decision
    /// Transformer's convention). Written as its own variant (`metadt-return-R`).
    #[arg(long)]
    pub initial_return: Option<u32>,
    /// TAL+: states kept per level of its search in clones.
    #[arg(long, default_value_t = SearchBudget::default().beam)]
    pub beam: usize,
    /// TAL+: actions tried from each state of the beam.
    #[arg(long, default_value_t = SearchBudget::default().branch)]
    pub branch: usize,
    /// TAL+: simulated actions per task, failed ones included.
    #[arg(long, default_value_t = SearchBudget::default().simulated)]
    pub budget: usize,
    /// TAL+: of the --branch actions tried from a state, how many go to the APN's best actions
    /// on the objects the server's goal check found wrong there (beyond TAL's candidates).
    #[arg(long, default_value_t = SearchBudget::default().fixes)]
    pub fixes: usize,
    /// TAL+: when a level's closest state has at most K objects wrong by the server's goal
    /// check, it also tries every executable action on them, the APN's best first (within
    /// --budget); 0: never (TAL+ before 2026-12-22). A K other than the default is written as
    /// its own variant (`tal-plus-endgameK`).
    #[arg(long, default_value_t = SearchBudget::default().endgame, value_name = "K")]
    pub endgame: usize,
    /// TAL+: at most N states of a level's beam with the same objects wrong by the server's
    /// goal check (0: no limit), so that a stalled search keeps other ways on. An N other
    /// than the default is written as its own variant (`tal-plus-samewrongN`).
    #[arg(long, default_value_t = SearchBudget::default().same_wrong, value_name = "N")]
    pub same_wrong: usize,
    /// TAL+: N more tries from each state of a beam, on the objects the goal check found wrong
    /// there: for each in turn, the action (pushTo, pickNplaceAonB, for the robot moveTo) whose
    /// target stands nearest where the goal has the object; 0: none (TAL+ before the evening
    /// of 2026-12-22). An N other than the default is written as its own variant
    /// (`tal-plus-nearN`).
    #[arg(long, default_value_t = SearchBudget::default().near, value_name = "N")]
    pub near: usize,
    /// TAL+: when a task's fewest mismatches by the goal check have not fallen for L levels
    /// (or its search ended short of the goal) and budget is left, search it once more from its
    /// start, with what was seen forgotten and --restart-near instead of --near; 0: never
    /// (TAL+ before 2026-12-23). Written, with --restart-near, as its own variant
    /// (`tal-plus-restartL-nearN`) unless both are the defaults.
    #[arg(long, default_value_t = SearchBudget::default().restart, value_name = "L")]
    pub restart: usize,
    /// TAL+: the --near of the search after a --restart.
    #[arg(long, default_value_t = SearchBudget::default().restart_near, value_name = "N")]
    pub restart_near: usize,
    /// TAL+: with --restart, the first search's share of --budget: after N simulated actions
    /// without the goal it starts again as if stalled, so that the second search has the rest;
    /// 0: no share (it restarts only when stalled or ended). Written as its own variant
    /// (`tal-plus-afterN`) unless the default.
    #[arg(long, default_value_t = SearchBudget::default().restart_after, value_name = "N")]
    pub restart_after: usize,
    /// TAL+: leave out the tries known to be wasted: a state's own last action again (it leads
    /// back to the state), and a push that was blocked from the state's parent when nothing
    /// has moved near its path since. Written as its own variant (`tal-plus-prune` or
    /// `tal-plus-noprune`) unless the default.
    #[arg(long, default_value_t = SearchBudget::default().prune, value_name = "BOOL", action = clap::ArgAction::Set)]
    pub prune: bool,
    /// TAL+: rank the --near pushes by where each leaves the object (beside its target, on the
    /// side it comes from) instead of by where the target stands. Written as its own variant
    /// (`tal-plus-landing` or `tal-plus-nolanding`) unless the default.
    #[arg(long, default_value_t = SearchBudget::default().landing, value_name = "BOOL", action = clap::ArgAction::Set)]
    pub landing: bool,
    /// TAL+: aim the --near tries at a wrong object's place as the goal check measures it, from
    /// its reference object (the reference's current place plus the goal's offset from it)
    /// where the reference is not wrong itself, instead of at its place in the goal state. Written as its own variant
    /// (`tal-plus-relative` or `tal-plus-norelative`) unless the default.
    #[arg(long, default_value_t = SearchBudget::default().relative, value_name = "BOOL", action = clap::ArgAction::Set)]
    pub relative: bool,
    /// Keep this variant's earlier results for the seeds not named in --seeds (refused unless
    /// they were planned from the same tasks, with the same candidate sets and step limit) and
    /// summarize every seed: a seed is added without planning the others again.
    #[arg(long)]
    pub keep_seeds: bool,
    /// Go on from the journal an evaluation of this variant left when it was cut off (killed,
    /// its server lost, or --stop-after), planning only the waves it does not hold; refused
    /// unless it was begun with the same tasks, --wave, step limit, candidate sets, seeds and
    /// models. The results are the lines an uninterrupted evaluation writes. Without a journal it
    /// plans from the start. (Every evaluation journals its waves in
    /// RUN_DIR/eval/DATASET/VARIANT.journal.jsonl as they end, and deletes it once done.)
    #[arg(long)]
    pub resume: bool,
    /// Once this many seconds of planning have passed, stop after the waves under way: they
    /// are journalled, nothing else is written, and the command fails saying how to --resume.
    /// For machines lent in slots.
    #[arg(long, value_name = "SECS")]
    pub stop_after: Option<u64>,
    /// Beyond the paper: a failed action does not end its plan; the plan makes its next choice
    /// from the unchanged state (never an action that already failed there), and every attempt
    /// counts toward --max-steps. Written as its own variant (`tal-skip-failed`, `bc-skip-failed`).
    #[arg(long)]
    pub skip_failed: bool,
    /// Use the tal-server at this URL (http:// or https://, CA from TAL_TLS_CA; token from TAL_TOKEN) instead of an embedded one; it needs the run's --snapshot-key-file RUN_DIR/snapshot.key.
    #[arg(long)]
    pub server: Option<String>,
    /// Print the summary as one JSON object on stdout (no progress bar).
    #[arg(long)]
    pub json: bool,
}

fn parse_set(text: &str) -> Result<(usize, usize), String> {
    let (size, stop) = text
        .split_once('/')
        .ok_or_else(|| format!("{text:?}: expected SIZE/EARLY_STOP, like 10/5"))?;
    let number = |s: &str| {
        s.trim()
            .parse::<usize>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("{text:?}: {s:?} is not a positive number"))
    };
    Ok((number(size)?, number(stop)?))
}

impl EvalArgs {
    fn config(&self) -> Result<EvalConfig> {
        let ablations = Ablations {
            no_apn: self.no_apn,
            no_mcas: self.no_mcas,
            no_early_stop: self.no_early_stop,
            no_pca: self.no_pca,
            no_all: self.no_all,
            retrained: Retrained {
                cls_only: self.cls_only,
                mlp: self.mlp,
            },
        };
        anyhow::ensure!(self.max_steps > 0, "--max-steps must be at least 1");
        anyhow::ensure!(self.wave > 0, "--wave must be at least 1");
        anyhow::ensure!(
            self.beam > 0 && self.branch > 0 && self.budget > 0,
            "--beam, --branch and --budget must be at least 1"
        );
        anyhow::ensure!(
            self.fixes <= self.branch,
            "--fixes {} is more than the --branch {} of tries it is part of",
            self.fixes,
            self.branch
        );
        anyhow::ensure!(
            !self.seeds.is_empty(),
            "--seeds must name at least one seed"
        );
        let config = EvalConfig {
            options: MethodOptions {
                ablations,
                mcas: if self.mcas.is_empty() {
                    None
                } else {
                    Some(self.mcas.clone())
                },
                score: self.score,
                bank: self.bank,
                search: SearchBudget {
                    beam: self.beam,
                    branch: self.branch,
                    simulated: self.budget,
                    fixes: self.fixes,
                    endgame: self.endgame,
                    same_wrong: self.same_wrong,
                    near: self.near,
                    restart: self.restart,
                    restart_near: self.restart_near,
                    restart_after: self.restart_after,
                    prune: self.prune,
                    landing: self.landing,
                    relative: self.relative,
                },
                initial_return: self.initial_return,
            },
            rules: PlanRules {
                max_steps: self.max_steps,
                skip_failed: self.skip_failed,
            },
            wave: self.wave,
            lanes: self.lanes,
            limit: self.limit,
            per_length: self.per_length,
            keep_seeds: self.keep_seeds,
            journal: true,
            resume: self.resume,
            stop_after: self.stop_after.map(std::time::Duration::from_secs),
            ..EvalConfig::new(&self.dataset, &self.split, &self.method, self.seeds.clone())
        };
        config.variant()?;
        Ok(config)
    }
}

/// Prints a summary as a short table (or JSON).
pub fn print_summary(s: &Summary, timing: &Timing, json: bool) -> Result<()> {
    if json {
        outln!("{}", serde_json::to_string(s)?);
        return Ok(());
    }
    let best = s
        .best_set
        .as_ref()
        .map_or(String::new(), |b| format!(" (best single set: {b})"));
    outln!(
        "{} on {}/{}, seeds {:?}{best}: {} tasks in {:.0} s",
        s.method,
        s.dataset,
        s.split,
        s.seeds,
        s.tasks,
        timing.secs
    );
    outln!(
        "  R_S {:6.2} (± {:.2})   R_I {:6.2}   R_E {:6.2}",
        s.R_S,
        s.overall.R_S_std,
        s.R_I,
        s.R_E
    );
    for (length, o) in &s.by_length {
        outln!(
            "  length {length:2}: R_S {:6.2}   R_I {:6.2}   R_E {:6.2}",
            o.R_S,
            o.R_I,
            o.R_E
        );
    }
    if let Some(per_task) = s.simulated_actions_per_task {
        outln!("  {per_task:.1} simulated actions per task, over all of its plans");
    }
    outln!(
        "  {:.1} tasks/min, {:.0} simulated actions/s ({:.0} server steps/s: plans in one state choosing one action share a step)",
        timing.tasks_per_minute,
        timing.simulated_actions_per_second,
        timing.server_steps_per_second
    );
    Ok(())
}

pub fn run_eval(args: EvalArgs) -> Result<Summary> {
    let config = args.config()?;
    let run = RunDir::new(&args.run);
    let env = tal_agent::harness::env::open(args.server.as_deref(), &run)?;
    let bar = super::progress::bar(0, "tasks", args.json);
    bar.set_message(format!(
        "{} on {}/{}",
        config.variant()?.name,
        config.dataset,
        config.split
    ));
    let evaluation = evaluate(env.as_ref(), &run, &config, |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    let evaluation = evaluation?;
    let (summary, timing) = (evaluation.summary.clone(), evaluation.timing.clone());
    evaluation.save(&run)?;
    print_summary(&summary, &timing, args.json)?;
    if timing.resumed_tasks > 0 && !args.json {
        outln!(
            "  {} of the task plans came from the journal of the evaluation cut off before",
            timing.resumed_tasks
        );
    }
    if !args.json {
        outln!(
            "wrote {}/{}.{{jsonl,summary.json,timing.json}}",
            run.eval(&config.dataset, &config.split).display(),
            summary.method
        );
    }
    Ok(summary)
}

pub fn run_summarize(
    run: PathBuf,
    dataset: &str,
    split: &str,
    variants: Vec<String>,
) -> Result<()> {
    let run = RunDir::new(run);
    let variants = if variants.is_empty() {
        summarized_variants(&run, dataset, split)?
    } else {
        variants
    };
    anyhow::ensure!(
        !variants.is_empty(),
        "no summaries in {}: `tal-agent eval` writes them",
        run.eval(dataset, split).display()
    );
    for variant in &variants {
        let (earlier, now) = resummarize(&run, dataset, split, variant)?;
        outln!(
            "{variant}: R_S {:.2}, seeds {:?}, {} lines: {}",
            now.R_S,
            now.seeds,
            now.tasks,
            what_changed(&earlier, &now)
        );
    }
    Ok(())
}

/// The changes a summary written again from its lines made, in words.
fn what_changed(earlier: &Summary, now: &Summary) -> String {
    if earlier == now {
        return "unchanged".into();
    }
    let mut changes = Vec::new();
    if earlier.R_S != now.R_S {
        changes.push(format!("R_S was {:.2}", earlier.R_S));
    }
    match (
        earlier.simulated_actions_per_task,
        now.simulated_actions_per_task,
    ) {
        (None, Some(n)) => changes.push(format!("{n:.1} simulated actions per task added")),
        (Some(e), Some(n)) if e != n => {
            changes.push(format!("simulated actions per task {e:.1} → {n:.1}"))
        }
        _ => {}
    }
    if changes.is_empty() {
        changes.push("other figures written again from the lines".into());
    }
    changes.join("; ")
}

pub fn run_report(run: PathBuf) -> Result<()> {
    let run = RunDir::new(run);
    let md = tal_agent::harness::report::write_report(&run, &["I", "II"])?;
    outln!("{md}");
    outln!(
        "wrote {} and {}",
        run.report().display(),
        run.report_plot().display()
    );
    Ok(())
}
