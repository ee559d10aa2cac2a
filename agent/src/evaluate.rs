//! Evaluation (paper §IV): every task of a dataset split planned by TAL or BC with the models
//! of each seed, one JSON line per task and seed, and a summary of the success, incorrect and
//! error rates (R_S, R_I, R_E) per plan length and overall, mean and spread over seeds.
//!
//! [`save_results`] writes them to `RUN_DIR/eval/DATASET/VARIANT.jsonl` and
//! `VARIANT.summary.json` (atomically), where VARIANT names the method and its ablations (`tal`, `bc`, `tal-no-apn`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dataset::{self, Task};
use crate::env::Environment;
use crate::files::write_atomic;
use crate::kg::KnowledgeGraph;
use crate::learn::afe::AfeModel;
use crate::learn::apn::Apn;
use crate::learn::checkpoint::{self, models_dir};
use crate::plan::bank::Bank;
use crate::plan::cag::{Cag, PAPER_COMPONENTS};
use crate::plan::planner::{Chooser, Outcome, PlanConfig, Policy, TaskPlans, TaskStart, plan_wave};
use tal_server::scene::ActionSpace;

/// The methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Candidate sets (MCAS) ordered by the APN, plus the all-actions plan.
    Tal,
    /// Behaviour cloning: the APN's own choice, part by part.
    Bc,
}

/// The ablations that need no retraining.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ablations {
    /// Candidates in index order instead of by APN score.
    pub no_apn: bool,
    /// Each candidate set alone; the best set is reported.
    pub no_mcas: bool,
    /// A set is made again only when all of it was executed.
    pub no_early_stop: bool,
    /// The index without PCA.
    pub no_pca: bool,
    /// No all-actions plan beside the candidate sets.
    pub no_all: bool,
}

/// What to evaluate.
#[derive(Clone, Debug)]
pub struct EvalConfig {
    /// The dataset's name.
    pub dataset: String,
    /// Its split.
    pub split: String,
    /// TAL or BC.
    pub method: Method,
    /// The seeds whose models are evaluated.
    pub seeds: Vec<u64>,
    /// Ablations (TAL only).
    pub ablations: Ablations,
    /// The (size, early stop) pairs of MCAS.
    pub mcas: Vec<(usize, usize)>,
    /// Steps before a plan is stopped (paper: 60).
    pub max_steps: usize,
    /// Tasks planned side by side.
    pub wave: usize,
    /// Evaluate only the first this many tasks (0: all).
    pub limit: usize,
    /// Evaluate only the first this many tasks of each plan length (0: all), before `limit`.
    pub per_length: usize,
    /// Keep the earlier results of seeds not in `seeds` and summarize them too.
    pub keep_seeds: bool,
    /// Beyond the paper: plans go on after a failed action (see `planner`).
    pub skip_failed: bool,
}

impl EvalConfig {
    /// The variant's name: the method, its ablations and planner options.
    pub fn variant(&self) -> String {
        let a = &self.ablations;
        let mut name = match self.method {
            Method::Tal => "tal".to_string(),
            Method::Bc => "bc".to_string(),
        };
        let tal = self.method == Method::Tal;
        for (on, tag) in [
            (tal && a.no_apn, "no-apn"),
            (tal && a.no_mcas, "no-mcas"),
            (tal && a.no_early_stop, "no-early-stop"),
            (tal && a.no_pca, "no-pca"),
            (tal && a.no_all, "no-all"),
            (self.skip_failed, "skip-failed"),
        ] {
            if on {
                name.push('-');
                name.push_str(tag);
            }
        }
        name
    }

    /// How plans are made.
    pub fn plan(&self) -> PlanConfig {
        match self.method {
            Method::Bc => PlanConfig {
                max_steps: self.max_steps,
                skip_failed: self.skip_failed,
                ..PlanConfig::bc()
            },
            Method::Tal => {
                let early = |n: usize| {
                    if self.ablations.no_early_stop {
                        usize::MAX
                    } else {
                        n
                    }
                };
                let mut choosers: Vec<Chooser> = self
                    .mcas
                    .iter()
                    .map(|&(size, n)| Chooser::Candidates {
                        size,
                        early_stop: early(n),
                    })
                    .collect();
                if !self.ablations.no_all && !self.ablations.no_mcas {
                    choosers.push(Chooser::AllActions);
                }
                PlanConfig {
                    choosers,
                    use_apn: !self.ablations.no_apn,
                    max_steps: self.max_steps,
                    skip_failed: self.skip_failed,
                }
            }
        }
    }
}

/// One JSON line: one task planned with one seed's models.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskLine {
    /// The task's id.
    pub task: String,
    /// The variant (method and ablations).
    pub method: String,
    /// The models' seed.
    pub seed: u64,
    /// The dataset plan's length.
    pub length: usize,
    /// The task's outcome.
    pub outcome: Outcome,
    /// The reported plan: the first plan that reached the goal, else the first plan.
    pub plan: Vec<String>,
    /// Actions of the reported plan that succeeded.
    pub executed_steps: usize,
    /// Actions simulated over all of the task's plans.
    pub simulated_actions: usize,
    /// The step limit its plans ran under (absent in lines written before it was recorded).
    #[serde(default)]
    pub max_steps: Option<usize>,
    /// Every plan: its chooser, outcome and length.
    pub plans: Vec<PlanLine>,
}

/// One plan in a [`TaskLine`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanLine {
    /// `size/early-stop` or `all`.
    pub chooser: String,
    /// How it ended.
    pub outcome: Outcome,
    /// Actions that succeeded.
    pub steps: usize,
    /// The failure's reason code, when an action failed.
    pub failure: Option<String>,
}

/// R_S, R_I, R_E in percent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct Rates {
    /// Success rate.
    pub R_S: f64,
    /// Incorrect rate (step limit).
    pub R_I: f64,
    /// Error rate (an action failed).
    pub R_E: f64,
    /// Tasks counted.
    pub tasks: usize,
}

impl Rates {
    fn of(outcomes: impl IntoIterator<Item = Outcome>) -> Rates {
        let mut counts = [0usize; 3];
        for o in outcomes {
            counts[o as usize] += 1;
        }
        let n = counts.iter().sum::<usize>();
        let pct = |c: usize| {
            if n == 0 {
                0.0
            } else {
                100.0 * c as f64 / n as f64
            }
        };
        Rates {
            R_S: pct(counts[0]),
            R_I: pct(counts[1]),
            R_E: pct(counts[2]),
            tasks: n,
        }
    }
}

/// The mean and the standard deviation of each rate over seeds.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct OverSeeds {
    /// Mean over seeds.
    pub R_S: f64,
    /// Mean over seeds.
    pub R_I: f64,
    /// Mean over seeds.
    pub R_E: f64,
    /// Standard deviation of R_S over seeds.
    pub R_S_std: f64,
    /// Per seed.
    pub per_seed: BTreeMap<u64, Rates>,
}

impl OverSeeds {
    fn of(per_seed: BTreeMap<u64, Rates>) -> OverSeeds {
        let n = per_seed.len().max(1) as f64;
        let mean = |f: fn(&Rates) -> f64| per_seed.values().map(f).sum::<f64>() / n;
        let (r_s, r_i, r_e) = (mean(|r| r.R_S), mean(|r| r.R_I), mean(|r| r.R_E));
        let var = per_seed
            .values()
            .map(|r| (r.R_S - r_s).powi(2))
            .sum::<f64>()
            / n;
        OverSeeds {
            R_S: r_s,
            R_I: r_i,
            R_E: r_e,
            R_S_std: var.sqrt(),
            per_seed,
        }
    }
}

/// A variant's summary over seeds.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct Summary {
    /// The variant.
    pub method: String,
    /// The dataset.
    pub dataset: String,
    /// Its split.
    pub split: String,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// Overall success rate, mean over seeds (percent).
    pub R_S: f64,
    /// Overall incorrect rate, mean over seeds.
    pub R_I: f64,
    /// Overall error rate, mean over seeds.
    pub R_E: f64,
    /// Overall, with spread and per seed.
    pub overall: OverSeeds,
    /// Per plan length.
    pub by_length: BTreeMap<usize, OverSeeds>,
    /// With no MCAS: the candidate set whose plans alone are reported.
    pub best_set: Option<String>,
    /// Over the tasks that were not solved, the plans that ended with a failed action, by the
    /// failure's reason code (all seeds together).
    #[serde(default)]
    pub failure_reasons: BTreeMap<String, usize>,
    /// Lines summarized: tasks times seeds.
    pub tasks: usize,
    /// Wall time of the evaluation (of the seeds planned by it, when others were kept).
    pub secs: f64,
    /// Tasks planned per minute, counting each seed's plans of a task as one.
    pub tasks_per_minute: f64,
    /// Actions simulated per second, over every plan of every seed planned.
    pub simulated_actions_per_second: f64,
}

/// The summary of `lines`, each task's outcome given by `outcome`.
pub fn summarize(
    lines: &[TaskLine],
    outcome: impl Fn(&TaskLine) -> Outcome,
) -> (OverSeeds, BTreeMap<usize, OverSeeds>) {
    let mut overall: BTreeMap<u64, Vec<Outcome>> = BTreeMap::new();
    let mut by_length: BTreeMap<usize, BTreeMap<u64, Vec<Outcome>>> = BTreeMap::new();
    for l in lines {
        overall.entry(l.seed).or_default().push(outcome(l));
        by_length
            .entry(l.length)
            .or_default()
            .entry(l.seed)
            .or_default()
            .push(outcome(l));
    }
    let rates = |m: BTreeMap<u64, Vec<Outcome>>| {
        OverSeeds::of(m.into_iter().map(|(s, o)| (s, Rates::of(o))).collect())
    };
    (
        rates(overall),
        by_length
            .into_iter()
            .map(|(len, m)| (len, rates(m)))
            .collect(),
    )
}

/// Where a variant's results go.
pub fn results_dir(run: &Path, dataset: &str) -> PathBuf {
    run.join("eval").join(dataset)
}

/// Loads the policy of one seed's models.
pub fn load_policy(
    run: &Path,
    dataset: &str,
    seed: u64,
    method: Method,
    no_pca: bool,
) -> Result<Policy> {
    let dir = models_dir(run, dataset, seed);
    let device = Device::flex();
    let (afe, afe_meta) = checkpoint::load::<AfeModel>(&dir, &device)
        .with_context(|| format!("the models of seed {seed}"))?;
    let (apn, apn_meta) = checkpoint::load::<Apn>(&dir, &device)
        .with_context(|| format!("the models of seed {seed}"))?;
    let cag = match method {
        Method::Bc => None,
        Method::Tal => Some(Cag::new(
            &Bank::load(&dir)?,
            if no_pca { None } else { Some(PAPER_COMPONENTS) },
        )?),
    };
    Ok(Policy::new(
        (afe.afe, afe_meta.inputs),
        (apn, apn_meta.inputs),
        cag,
    ))
}

/// One seed's planner: its models, its own connection to the server and its own base
/// instances, so that the seeds of an evaluation plan side by side on threads (one seed's
/// networks run while another's actions are simulated).
struct SeedPlanner {
    seed: u64,
    policy: Policy,
    env: Box<dyn Environment + Send>,
    bases: Vec<u64>,
}

/// Evaluates `config` on `run`'s dataset split on `server`'s instances, every seed on its own
/// connection and thread; `progress(done, total)` after every wave. Returns the summary and the
/// lines (with `keep_seeds`, the earlier lines of the other seeds too), for [`save_results`].
pub fn evaluate(
    server: &dyn Environment,
    run: &Path,
    config: &EvalConfig,
    mut progress: impl FnMut(usize, usize),
) -> Result<(Summary, Vec<TaskLine>)> {
    anyhow::ensure!(!config.seeds.is_empty(), "no seeds to evaluate");
    anyhow::ensure!(
        config
            .seeds
            .iter()
            .collect::<std::collections::BTreeSet<_>>()
            .len()
            == config.seeds.len(),
        "--seeds names a seed twice: {:?}",
        config.seeds
    );
    anyhow::ensure!(
        config.wave > 0 && config.max_steps > 0,
        "the wave and the step limit must be at least 1"
    );
    let kg = KnowledgeGraph::open(&run.join("kg.sqlite"))?;
    let mut tasks: Vec<Task> = dataset::load(run, &config.dataset, &config.split)?;
    if config.per_length > 0 {
        let mut seen: BTreeMap<usize, usize> = BTreeMap::new();
        tasks.retain(|t| {
            let n = seen.entry(t.length).or_default();
            *n += 1;
            *n <= config.per_length
        });
    }
    if config.limit > 0 {
        tasks.truncate(config.limit);
    }
    anyhow::ensure!(
        !tasks.is_empty(),
        "{}/{} has no tasks",
        config.dataset,
        config.split
    );
    let plan = config.plan();
    let variant = config.variant();
    let kept = if config.keep_seeds {
        earlier_lines(run, config, &tasks, &plan)?
    } else {
        Vec::new()
    };
    let space = ActionSpace::new();
    // Every seed's models first, so a missing one stops the evaluation before it starts.
    let mut planners: Vec<SeedPlanner> = config
        .seeds
        .iter()
        .map(|&seed| {
            let policy = load_policy(
                run,
                &config.dataset,
                seed,
                config.method,
                config.ablations.no_pca,
            )?;
            Ok(SeedPlanner {
                seed,
                policy,
                env: server.connect_another()?,
                bases: Vec::new(),
            })
        })
        .collect::<Result<_>>()?;
    for planner in &mut planners {
        for _ in 0..config.wave.min(tasks.len()) {
            let base = planner.env.create(0)?.0;
            planner.bases.push(base);
        }
    }
    let started = Instant::now();
    let total = tasks.len() * config.seeds.len();
    let mut lines: Vec<TaskLine> = Vec::with_capacity(total);
    // A wave's states are read once and planned with every seed's models at the same time.
    for wave in tasks.chunks(config.wave) {
        let snapshots: Vec<(Vec<u8>, Vec<u8>)> = wave
            .iter()
            .map(|t| Ok((kg.snapshot(t.start_node)?, kg.snapshot(t.goal_node)?)))
            .collect::<Result<_>>()?;
        let graphs: Vec<_> = wave
            .iter()
            .map(|t| Ok((kg.graph(t.start_node)?, kg.graph(t.goal_node)?)))
            .collect::<Result<_>>()?;
        let starts: Vec<TaskStart> = (0..wave.len())
            .map(|k| TaskStart {
                start: &snapshots[k].0,
                goal: &snapshots[k].1,
                start_graph: &graphs[k].0,
                goal_graph: &graphs[k].1,
            })
            .collect();
        let (starts, plan) = (&starts, &plan);
        let planned: Vec<Vec<TaskPlans>> = std::thread::scope(|scope| {
            let running: Vec<_> = planners
                .iter_mut()
                .map(|p| {
                    scope
                        .spawn(move || plan_wave(p.env.as_mut(), &p.policy, &p.bases, starts, plan))
                })
                .collect();
            running
                .into_iter()
                .map(|r| {
                    r.join()
                        .unwrap_or_else(|_| Err(anyhow::anyhow!("a planning thread panicked")))
                })
                .collect::<Result<_>>()
        })?;
        for (planner, results) in planners.iter().zip(planned) {
            for (task, result) in wave.iter().zip(results) {
                lines.push(task_line(
                    task,
                    &variant,
                    planner.seed,
                    config.max_steps,
                    &result,
                    &space,
                ));
            }
        }
        progress(lines.len(), total);
    }
    for planner in &mut planners {
        for &b in &planner.bases {
            planner.env.destroy(b)?;
        }
    }
    let secs = started.elapsed().as_secs_f64();
    let simulated: usize = lines.iter().map(|l| l.simulated_actions).sum();
    let planned = lines.len();
    lines.extend(kept);
    lines.sort_by_key(|l| l.seed);
    let (overall, by_length, best_set) = if config.ablations.no_mcas && config.method == Method::Tal
    {
        best_single_set(&lines, &plan)
    } else {
        let (o, b) = summarize(&lines, |l| l.outcome);
        (o, b, None)
    };
    let mut seeds: Vec<u64> = lines.iter().map(|l| l.seed).collect();
    seeds.dedup();
    let failure_reasons = failure_reasons(&lines);
    let summary = Summary {
        method: variant.clone(),
        dataset: config.dataset.clone(),
        split: config.split.clone(),
        seeds,
        R_S: overall.R_S,
        R_I: overall.R_I,
        R_E: overall.R_E,
        overall,
        by_length,
        best_set,
        failure_reasons,
        tasks: lines.len(),
        secs,
        tasks_per_minute: planned as f64 / secs * 60.0,
        simulated_actions_per_second: simulated as f64 / secs,
    };
    Ok((summary, lines))
}

/// One task's line from its plans: the first plan that reached the goal is shown, else the first.
fn task_line(
    task: &Task,
    variant: &str,
    seed: u64,
    max_steps: usize,
    result: &TaskPlans,
    space: &ActionSpace,
) -> TaskLine {
    let shown = result
        .plans
        .iter()
        .find(|p| p.outcome == Outcome::Success)
        .unwrap_or(&result.plans[0]);
    TaskLine {
        task: task.id.clone(),
        method: variant.to_string(),
        seed,
        length: task.length,
        outcome: result.outcome,
        plan: shown
            .actions
            .iter()
            .map(|&a| space.get(a).map_or_else(|| format!("#{a}"), |x| x.text()))
            .collect(),
        executed_steps: shown.actions.len(),
        simulated_actions: result.simulated,
        max_steps: Some(max_steps),
        plans: result
            .plans
            .iter()
            .map(|p| PlanLine {
                chooser: p.chooser.clone(),
                outcome: p.outcome,
                steps: p.actions.len(),
                failure: p.failure.clone(),
            })
            .collect(),
    }
}

/// For `keep_seeds`: the lines of the seeds not planned now, from the variant's earlier results,
/// refused unless they were planned from the same tasks with the same plans and step limit.
fn earlier_lines(
    run: &Path,
    config: &EvalConfig,
    tasks: &[Task],
    plan: &PlanConfig,
) -> Result<Vec<TaskLine>> {
    let path = results_dir(run, &config.dataset).join(format!("{}.jsonl", config.variant()));
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut by_seed: BTreeMap<u64, Vec<TaskLine>> = BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        let l: TaskLine = serde_json::from_str(line)
            .with_context(|| format!("{}:{}: not an evaluation line", path.display(), n + 1))?;
        if !config.seeds.contains(&l.seed) {
            by_seed.entry(l.seed).or_default().push(l);
        }
    }
    let labels: Vec<String> = plan.choosers.iter().map(Chooser::label).collect();
    for (seed, lines) in &by_seed {
        let differs = |what: &str| {
            anyhow::anyhow!(
                "--keep-seeds: {}: seed {seed} was planned with other {what}; plan it again (add it to --seeds) or leave out --keep-seeds",
                path.display()
            )
        };
        anyhow::ensure!(
            lines.len() == tasks.len() && lines.iter().zip(tasks).all(|(l, t)| l.task == t.id),
            differs("tasks (--split, --per-length or --limit)")
        );
        anyhow::ensure!(
            lines
                .iter()
                .all(|l| l.plans.iter().map(|p| &p.chooser).eq(labels.iter())),
            differs("candidate sets (--mcas or an ablation)")
        );
        anyhow::ensure!(
            lines
                .iter()
                .all(|l| l.max_steps.is_none_or(|m| m == config.max_steps)),
            differs("--max-steps")
        );
    }
    if by_seed.values().flatten().any(|l| l.max_steps.is_none()) {
        tracing::warn!(path = %path.display(), "kept lines written before the step limit was recorded: taken to have used --max-steps {}", config.max_steps);
    }
    Ok(by_seed.into_values().flatten().collect())
}

/// Over the lines of unsolved tasks, how many plans ended with each failure reason.
pub fn failure_reasons(lines: &[TaskLine]) -> BTreeMap<String, usize> {
    let mut counts = BTreeMap::new();
    for l in lines.iter().filter(|l| l.outcome != Outcome::Success) {
        for reason in l.plans.iter().filter_map(|p| p.failure.as_ref()) {
            *counts.entry(reason.clone()).or_default() += 1;
        }
    }
    counts
}

/// Writes a variant's lines and summary under `RUN_DIR/eval/DATASET`, each atomically.
pub fn save_results(run: &Path, summary: &Summary, lines: &[TaskLine]) -> Result<()> {
    let dir = results_dir(run, &summary.dataset);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut jsonl = Vec::new();
    for l in lines {
        jsonl.extend(serde_json::to_vec(l)?);
        jsonl.push(b'\n');
    }
    write_atomic(&dir.join(format!("{}.jsonl", summary.method)), &jsonl)?;
    write_atomic(
        &dir.join(format!("{}.summary.json", summary.method)),
        serde_json::to_string_pretty(summary)?.as_bytes(),
    )
}

/// No MCAS: each candidate set's plans alone, and the set with the best mean R_S.
fn best_single_set(
    lines: &[TaskLine],
    plan: &PlanConfig,
) -> (OverSeeds, BTreeMap<usize, OverSeeds>, Option<String>) {
    let mut best: Option<(OverSeeds, BTreeMap<usize, OverSeeds>, String)> = None;
    for (k, chooser) in plan.choosers.iter().enumerate() {
        let (o, b) = summarize(lines, |l| l.plans[k].outcome);
        if best.as_ref().is_none_or(|x| o.R_S > x.0.R_S) {
            best = Some((o, b, chooser.label()));
        }
    }
    let (o, b, label) = best.unwrap_or_default();
    (o, b, Some(label))
}

/// Reads a variant's summary, if it was evaluated.
pub fn load_summary(run: &Path, dataset: &str, variant: &str) -> Result<Option<Summary>> {
    let path = results_dir(run, dataset).join(format!("{variant}.summary.json"));
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path)?;
    Ok(Some(serde_json::from_str(&text).with_context(|| {
        format!("{}: not an evaluation summary", path.display())
    })?))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(seed: u64, length: usize, outcome: Outcome) -> TaskLine {
        TaskLine {
            task: format!("t{seed}{length}"),
            method: "tal".into(),
            seed,
            length,
            outcome,
            plan: Vec::new(),
            executed_steps: 0,
            simulated_actions: 0,
            max_steps: Some(60),
            plans: Vec::new(),
        }
    }

    #[test]
    fn rates_are_percentages_per_seed_then_averaged() {
        use Outcome::*;
        let lines = vec![
            line(0, 1, Success),
            line(0, 1, Error),
            line(0, 2, Incorrect),
            line(0, 2, Success),
            line(1, 1, Success),
            line(1, 2, Error),
        ];
        let (overall, by_length) = summarize(&lines, |l| l.outcome);
        assert_eq!(
            overall.per_seed[&0],
            Rates {
                R_S: 50.0,
                R_I: 25.0,
                R_E: 25.0,
                tasks: 4
            }
        );
        assert_eq!(
            overall.per_seed[&1],
            Rates {
                R_S: 50.0,
                R_I: 0.0,
                R_E: 50.0,
                tasks: 2
            }
        );
        assert_eq!(
            (overall.R_S, overall.R_I, overall.R_E, overall.R_S_std),
            (50.0, 12.5, 37.5, 0.0)
        );
        assert_eq!(by_length[&1].R_S, 75.0, "seed 0: 1 of 2, seed 1: 1 of 1");
        assert_eq!(by_length[&2].R_E, 50.0);
        assert!((by_length[&1].R_S_std - 25.0).abs() < 1e-9);
    }

    #[test]
    fn failure_reasons_count_the_failed_plans_of_unsolved_tasks() {
        let plan = |outcome, failure: Option<&str>| PlanLine {
            chooser: "5/2".into(),
            outcome,
            steps: 1,
            failure: failure.map(String::from),
        };
        let mut solved = line(0, 1, Outcome::Success);
        solved.plans = vec![
            plan(Outcome::Error, Some("blocked")),
            plan(Outcome::Success, None),
        ];
        let mut failed = line(0, 2, Outcome::Error);
        failed.plans = vec![
            plan(Outcome::Error, Some("blocked")),
            plan(Outcome::Error, Some("hand_full")),
            plan(Outcome::Incorrect, None),
        ];
        let counts = failure_reasons(&[solved, failed.clone(), failed]);
        assert_eq!(
            counts,
            BTreeMap::from([("blocked".to_string(), 2), ("hand_full".to_string(), 2)])
        );
    }

    #[test]
    fn variants_name_their_ablations() {
        let mut c = EvalConfig {
            dataset: "I".into(),
            split: "test".into(),
            method: Method::Tal,
            seeds: vec![0],
            ablations: Ablations::default(),
            mcas: crate::plan::planner::PAPER_MCAS.to_vec(),
            max_steps: 60,
            wave: 8,
            limit: 0,
            per_length: 0,
            keep_seeds: false,
            skip_failed: false,
        };
        assert_eq!(c.variant(), "tal");
        assert_eq!(
            c.plan().choosers.len(),
            8,
            "seven sets and the all-actions plan"
        );
        c.ablations.no_apn = true;
        c.ablations.no_all = true;
        assert_eq!(c.variant(), "tal-no-apn-no-all");
        assert_eq!(c.plan().choosers.len(), 7);
        assert!(!c.plan().use_apn);
        c.method = Method::Bc;
        assert_eq!((c.variant().as_str(), c.plan().choosers.len()), ("bc", 1));
        c.skip_failed = true;
        assert_eq!(c.variant(), "bc-skip-failed");
        assert!(c.plan().skip_failed);
    }
}
