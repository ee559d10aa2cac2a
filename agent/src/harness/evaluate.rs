//! Evaluation (paper §IV): every task of a dataset split planned by a method with the models
//! of each seed, one JSON line per task and seed, and a summary of the success, incorrect and
//! error rates (R_S, R_I, R_E) per plan length and overall, mean and spread over seeds.
//!
//! [`save_results`] writes them to `RUN_DIR/eval/DATASET/VARIANT.jsonl`, `VARIANT.summary.json`
//! and `VARIANT.timing.json` (each atomically; another split than test in `eval/DATASET/SPLIT/`),
//! where VARIANT names the method, its options and the planning rules (`tal`, `bc`,
//! `tal-no-apn`, `bc-skip-failed`).
//! While it plans, each wave that ends goes to the variant's journal (`journal.rs`), so that
//! an evaluation cut off goes on with `--resume`; [`Evaluation::save`] deletes it.

use std::collections::BTreeMap;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use super::dataset::{self, Task};
use super::env::{Environment, GoalSpec};
use super::files::write_atomic;
use super::journal::{self, Journal, WaveRecord};
use super::kg::KnowledgeGraph;
use super::lockstep::{EVERY_CHOICE_FAILED, Outcome, PlanRules, TaskPlans, TaskStart, plan_tasks};
use super::metrics::{OverSeeds, Summary, Timing, summarize};
use super::run_dir::RunDir;
use crate::methods::{self, LoadContext, Method, MethodOptions, Variant};
use tal_proto::v1 as pb;
use tal_vocab::ActionSpace;

/// What to evaluate.
#[derive(Clone, Debug)]
pub struct EvalConfig {
    /// The dataset's name.
    pub dataset: String,
    /// Its split.
    pub split: String,
    /// The method's name (see [`methods::METHODS`]).
    pub method: String,
    /// The seeds whose models are evaluated.
    pub seeds: Vec<u64>,
    /// The method's options.
    pub options: MethodOptions,
    /// The step limit, and whether a failed action ends a plan.
    pub rules: PlanRules,
    /// Tasks planned side by side.
    pub wave: usize,
    /// Planning threads per seed, each with its own copy of the models and its own connection,
    /// taking the seed's waves in turn as they come free (0: enough to give every core a
    /// thread). A wave's plans do not depend on what else is planned beside it, so the lines
    /// are the same whatever the count; lanes only fill the cores while one wave's networks
    /// wait on its physics.
    pub lanes: usize,
    /// Evaluate only the first this many tasks (0: all).
    pub limit: usize,
    /// Evaluate only the first this many tasks of each plan length (0: all), before `limit`.
    pub per_length: usize,
    /// Keep the earlier results of seeds not in `seeds` and summarize them too.
    pub keep_seeds: bool,
    /// Journal each planned wave (`journal.rs`), so that a cut-off evaluation can go on.
    pub journal: bool,
    /// Go on from the journal of an evaluation that was cut off (begin afresh where none is).
    pub resume: bool,
    /// Once this much planning time has passed, each lane stops after its wave; the waves
    /// planned are journalled, and the evaluation ends with an error that says how to resume.
    pub stop_after: Option<Duration>,
}

impl EvalConfig {
    /// The evaluation of `method` with its default options under the paper's rules.
    pub fn new(dataset: &str, split: &str, method: &str, seeds: Vec<u64>) -> EvalConfig {
        EvalConfig {
            dataset: dataset.into(),
            split: split.into(),
            method: method.into(),
            seeds,
            options: MethodOptions::default(),
            rules: PlanRules::default(),
            wave: 8,
            lanes: 0,
            limit: 0,
            per_length: 0,
            keep_seeds: false,
            journal: false,
            resume: false,
            stop_after: None,
        }
    }

    /// The variant: the method's name and options' tags, then the planning rules' (or an error
    /// naming an unknown method or an option it does not take).
    pub fn variant(&self) -> Result<Variant> {
        let mut variant = (methods::find(&self.method)?.variant)(&self.options)?;
        if self.rules.skip_failed {
            variant.name.push_str("-skip-failed");
        }
        Ok(variant)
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
    /// The format of the action-feature bank the plans read (TAL's family only; absent for
    /// other methods, and in TAL lines written before it was recorded, which read the paper's
    /// bank of one mean per action).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bank_version: Option<u32>,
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
    /// The action that failed, as text (absent when none failed, and in lines written before
    /// 2026-12-24, which recorded only the reason).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failed_action: Option<String>,
}

/// One seed's planner of one lane: its method with that seed's models, its own connection to the
/// server and its own base instances, so that seeds and lanes plan side by side on threads (one
/// planner's networks run while another's actions are simulated).
struct SeedPlanner {
    method: Box<dyn Method>,
    env: Box<dyn Environment + Send>,
    bases: Vec<u64>,
}

/// An evaluation's results: the summary, the timing and the lines (with `keep_seeds`, the
/// earlier lines of the other seeds too), and its journal, which goes once they are saved.
pub struct Evaluation {
    /// The rates, by length and over seeds.
    pub summary: Summary,
    /// How long it took.
    pub timing: Timing,
    /// One per task and seed, by seed, each seed's in task order.
    pub lines: Vec<TaskLine>,
    journal: Option<Journal>,
}

impl Evaluation {
    /// Writes the results ([`save_results`]), then deletes the journal they make redundant.
    pub fn save(self, run: &RunDir) -> Result<()> {
        save_results(run, &self.summary, &self.timing, &self.lines)?;
        self.journal.map_or(Ok(()), Journal::finish)
    }
}

/// Evaluates `config` on `run`'s dataset split on `server`'s instances, every seed and lane on
/// its own connection and thread; `progress(done, total)` after every wave. With
/// `config.journal`, every wave planned is journalled as it ends, and `config.resume` plans only
/// the waves the journal does not hold.
pub fn evaluate(
    server: &dyn Environment,
    run: &RunDir,
    config: &EvalConfig,
    mut progress: impl FnMut(usize, usize),
) -> Result<Evaluation> {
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
        config.wave > 0 && config.rules.max_steps > 0,
        "the wave and the step limit must be at least 1"
    );
    let variant = config.variant()?;
    let entry = methods::find(&config.method)?;
    run.check_scene(&server.scene_fingerprint())?;
    let kg = KnowledgeGraph::open(&run.require_kg()?)?;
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
    let space = ActionSpace::new();
    let lanes = lane_count(config.lanes, config.seeds.len());
    // Every seed's models first, so a missing one stops the evaluation before it starts.
    let mut lanes: Vec<Vec<SeedPlanner>> = (0..lanes)
        .map(|_| {
            config
                .seeds
                .iter()
                .map(|&seed| {
                    run.require_models(&config.dataset, seed)?;
                    let cx = LoadContext {
                        run,
                        dataset: &config.dataset,
                        seed,
                        options: &config.options,
                    };
                    Ok(SeedPlanner {
                        method: (entry.load)(&cx)?,
                        env: server.connect_another()?,
                        bases: Vec::new(),
                    })
                })
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<_>>()?;
    let labels = lanes[0][0].method.plan_labels();
    let bank_version = lanes[0][0].method.bank_version();
    let kept = if config.keep_seeds {
        earlier_lines(run, config, &variant.name, &tasks, &labels, bank_version)?
    } else {
        Vec::new()
    };
    let waves: Vec<&[Task]> = tasks.chunks(config.wave).collect();
    let (journal, mut resumed) = if config.journal {
        let header = journal::Header {
            format: journal::JOURNAL_FORMAT,
            variant: variant.name.clone(),
            wave: config.wave,
            task_count: tasks.len(),
            tasks_sha256: journal::tasks_sha256(tasks.iter().map(|t| t.id.as_str())),
            max_steps: config.rules.max_steps,
            labels: labels.clone(),
            bank_version,
            models: config
                .seeds
                .iter()
                .map(|&s| {
                    Ok((
                        s,
                        journal::models_fingerprint(&run.models(&config.dataset, s))?,
                    ))
                })
                .collect::<Result<_>>()?,
        };
        let path = run.eval_journal(&config.dataset, &config.split, &variant.name);
        let (journal, earlier) = Journal::open(&path, &header, config.resume)?;
        let resumed = resumed_waves(&path, earlier, &config.seeds, &waves)?;
        (Some(journal), resumed)
    } else {
        anyhow::ensure!(
            config.stop_after.is_none() && !config.resume,
            "--stop-after and --resume need the evaluation's journal"
        );
        (None, config.seeds.iter().map(|_| BTreeMap::new()).collect())
    };
    // Each seed's waves still to plan, and how many seeds still need each wave.
    let todo: Vec<Vec<usize>> = resumed
        .iter()
        .map(|done| (0..waves.len()).filter(|w| !done.contains_key(w)).collect())
        .collect();
    let mut needed: HashMap<usize, usize> = HashMap::new();
    for &w in todo.iter().flatten() {
        *needed.entry(w).or_default() += 1;
    }
    let earlier_secs = resumed
        .iter()
        .flat_map(|done| done.values())
        .map(|w| w.secs)
        .fold(0.0, f64::max);
    let resumed_tasks: usize = resumed
        .iter()
        .flat_map(|d| d.values())
        .map(|w| w.lines.len())
        .sum();
    for planner in lanes.iter_mut().flatten() {
        for _ in 0..config.wave.min(tasks.len()) {
            let base = planner.env.create(0)?.0;
            planner.bases.push(base);
        }
    }
    // Every planner's searches share the server's instances.
    let most_live = server.max_instances() / (lanes.len() * config.seeds.len());
    let started = Instant::now();
    let total = tasks.len() * config.seeds.len();
    // Each seed's lanes take its waves in turn as they come free (a wave of long tasks keeps
    // one lane while the others go on), and the lines are put back in wave order. A lane that
    // fails stops the others before their next wave.
    let next_wave: Vec<AtomicUsize> = config.seeds.iter().map(|_| AtomicUsize::new(0)).collect();
    let shared = Mutex::new(SharedWaves::new(kg, needed));
    let failed = AtomicBool::new(false);
    let (done_tx, done_rx) = std::sync::mpsc::channel::<usize>();
    let planned: Result<Vec<Vec<WaveRecord>>> = std::thread::scope(|scope| {
        let running: Vec<_> = lanes
            .iter_mut()
            .flat_map(|lane| lane.iter_mut().enumerate())
            .map(|(seed, planner)| {
                let (waves, todo, next, done) =
                    (&waves, &todo[seed], &next_wave[seed], done_tx.clone());
                let (shared, failed, rules) = (&shared, &failed, &config.rules);
                let (journal, space, variant) = (journal.as_ref(), &space, variant.name.as_str());
                let seed_value = config.seeds[seed];
                scope.spawn(move || -> Result<(usize, Vec<WaveRecord>)> {
                    let mut planned = Vec::new();
                    let mut lane = || -> Result<()> {
                        while !failed.load(Ordering::Relaxed) {
                            let Some(&w) = todo.get(next.fetch_add(1, Ordering::Relaxed)) else {
                                break;
                            };
                            let wave = waves[w];
                            let states = shared
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .take(w, wave)?;
                            let results = plan_tasks(
                                planner.env.as_mut(),
                                planner.method.as_mut(),
                                &planner.bases,
                                &states.starts(),
                                rules,
                                most_live,
                            )?;
                            let record = WaveRecord {
                                seed: seed_value,
                                wave: w,
                                secs: earlier_secs + started.elapsed().as_secs_f64(),
                                stepped: results.iter().map(|r| r.stepped).sum(),
                                lines: wave
                                    .iter()
                                    .zip(&results)
                                    .map(|(task, result)| {
                                        task_line(
                                            task,
                                            variant,
                                            seed_value,
                                            rules.max_steps,
                                            bank_version,
                                            result,
                                            space,
                                        )
                                    })
                                    .collect(),
                            };
                            if let Some(journal) = journal {
                                journal.record(&record)?;
                            }
                            planned.push(record);
                            let _ = done.send(wave.len());
                            if config
                                .stop_after
                                .is_some_and(|limit| started.elapsed() >= limit)
                            {
                                break;
                            }
                        }
                        Ok(())
                    };
                    let outcome = lane();
                    if outcome.is_err() {
                        failed.store(true, Ordering::Relaxed);
                    }
                    outcome.map(|()| (seed, planned))
                })
            })
            .collect();
        drop(done_tx);
        let mut done = resumed_tasks;
        progress(done, total);
        for n in done_rx {
            done += n;
            progress(done, total);
        }
        let mut by_seed: Vec<Vec<WaveRecord>> = config.seeds.iter().map(|_| Vec::new()).collect();
        for r in running {
            let (seed, planned) = r
                .join()
                .unwrap_or_else(|_| Err(anyhow::anyhow!("a planning thread panicked")))?;
            by_seed[seed].extend(planned);
        }
        Ok(by_seed)
    });
    // The bases go whatever happened; a planning error is the one to report.
    let mut cleanup = Ok(());
    for planner in lanes.iter_mut().flatten() {
        for &b in &planner.bases {
            cleanup = cleanup.and(planner.env.destroy(b));
        }
    }
    let how_to_resume = |journal: &Journal| {
        format!(
            "the waves planned are in {}: run the same command with --resume to plan the rest",
            journal.path().display()
        )
    };
    let planned = match (planned, &journal) {
        (Err(e), Some(journal)) => return Err(e.context(how_to_resume(journal))),
        (planned, _) => planned?,
    };
    cleanup?;
    let mut lines: Vec<TaskLine> = Vec::with_capacity(total);
    let mut stepped = 0;
    for (done, records) in resumed.iter_mut().zip(planned) {
        done.extend(records.into_iter().map(|r| (r.wave, r)));
        for record in std::mem::take(done).into_values() {
            stepped += record.stepped;
            lines.extend(record.lines);
        }
    }
    if let (Some(limit), Some(journal)) = (config.stop_after, &journal)
        && lines.len() < total
    {
        anyhow::bail!(
            "stopped by --stop-after {} with {} of {} task plans done; {}",
            limit.as_secs(),
            lines.len(),
            total,
            how_to_resume(journal)
        );
    }
    let secs = earlier_secs + started.elapsed().as_secs_f64();
    let simulated: usize = lines.iter().map(|l| l.simulated_actions).sum();
    let planned = lines.len();
    lines.extend(kept);
    lines.sort_by_key(|l| l.seed);
    let summary = summary_of(
        &lines,
        &config.dataset,
        &config.split,
        &variant.name,
        variant.best_single_plan,
    );
    let timing = Timing {
        secs,
        tasks_planned: planned,
        tasks_per_minute: planned as f64 / secs * 60.0,
        simulated_actions_per_second: simulated as f64 / secs,
        server_steps_per_second: stepped as f64 / secs,
        resumed_tasks,
    };
    Ok(Evaluation {
        summary,
        timing,
        lines,
        journal,
    })
}

/// The journal's waves by seed (in `seeds`' order) and wave index, each checked against the
/// tasks of its wave.
fn resumed_waves(
    path: &std::path::Path,
    earlier: Vec<WaveRecord>,
    seeds: &[u64],
    waves: &[&[Task]],
) -> Result<Vec<BTreeMap<usize, WaveRecord>>> {
    let mut resumed: Vec<BTreeMap<usize, WaveRecord>> =
        seeds.iter().map(|_| BTreeMap::new()).collect();
    for record in earlier {
        let seed = seeds.iter().position(|&s| s == record.seed);
        let fits = waves.get(record.wave).is_some_and(|wave| {
            wave.iter()
                .map(|t| &t.id)
                .eq(record.lines.iter().map(|l| &l.task))
        });
        match seed {
            Some(seed) if fits => {
                resumed[seed].insert(record.wave, record);
            }
            _ => anyhow::bail!(
                "{}: its wave {} of seed {} is not one of this evaluation's; delete the file to plan every task again",
                path.display(),
                record.wave,
                record.seed
            ),
        }
    }
    Ok(resumed)
}

/// The knowledge graph the lanes read their waves' states from, and the waves read but not yet
/// taken by every seed that plans them: each wave is read once, whichever seed reaches it first.
struct SharedWaves {
    kg: KnowledgeGraph,
    /// Wave index → how many seeds plan it (all, unless a journal holds some seeds' plans).
    needed: HashMap<usize, usize>,
    /// Wave index → its states and how many seeds have still to take them.
    waiting: HashMap<usize, (Arc<WaveStates>, usize)>,
}

impl SharedWaves {
    fn new(kg: KnowledgeGraph, needed: HashMap<usize, usize>) -> SharedWaves {
        SharedWaves {
            kg,
            needed,
            waiting: HashMap::new(),
        }
    }

    /// Wave `w`'s states, for one seed (each seed takes each wave once).
    fn take(&mut self, w: usize, wave: &[Task]) -> Result<Arc<WaveStates>> {
        if let Some((states, left)) = self.waiting.get_mut(&w) {
            let states = states.clone();
            *left -= 1;
            if *left == 0 {
                self.waiting.remove(&w);
            }
            return Ok(states);
        }
        let states = Arc::new(WaveStates::read(&self.kg, wave)?);
        let seeds = self.needed.get(&w).copied().unwrap_or(1);
        if seeds > 1 {
            self.waiting.insert(w, (states.clone(), seeds - 1));
        }
        Ok(states)
    }
}

/// A wave's start and goal states, read from the knowledge graph.
struct WaveStates {
    snapshots: Vec<(Vec<u8>, Vec<u8>)>,
    graphs: Vec<(pb::SceneGraph, pb::SceneGraph)>,
}

impl WaveStates {
    fn read(kg: &KnowledgeGraph, wave: &[Task]) -> Result<WaveStates> {
        Ok(WaveStates {
            snapshots: wave
                .iter()
                .map(|t| Ok((kg.snapshot(t.start_node)?, kg.snapshot(t.goal_node)?)))
                .collect::<Result<_>>()?,
            graphs: wave
                .iter()
                .map(|t| Ok((kg.graph(t.start_node)?, kg.graph(t.goal_node)?)))
                .collect::<Result<_>>()?,
        })
    }

    fn starts(&self) -> Vec<TaskStart<'_>> {
        self.snapshots
            .iter()
            .zip(&self.graphs)
            .map(|(snapshot, graph)| TaskStart {
                start: &snapshot.0,
                goal: GoalSpec::Snapshot(&snapshot.1),
                start_graph: &graph.0,
                goal_graph: &graph.1,
            })
            .collect()
    }
}

/// Lanes per seed: `asked`, or (0) enough that every core has a planning thread.
fn lane_count(asked: usize, seeds: usize) -> usize {
    if asked > 0 {
        return asked;
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    (cores / seeds).max(1)
}

/// One task's line from its plans: the first plan that reached the goal is shown, else the first.
fn task_line(
    task: &Task,
    variant: &str,
    seed: u64,
    max_steps: usize,
    bank_version: Option<u32>,
    result: &TaskPlans,
    space: &ActionSpace,
) -> TaskLine {
    let text = |a: u32| space.get(a).map_or_else(|| format!("#{a}"), |x| x.text());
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
        plan: shown.actions.iter().map(|&a| text(a)).collect(),
        executed_steps: shown.actions.len(),
        simulated_actions: result.simulated,
        max_steps: Some(max_steps),
        bank_version,
        plans: result
            .plans
            .iter()
            .map(|p| PlanLine {
                chooser: p.chooser.clone(),
                outcome: p.outcome,
                steps: p.actions.len(),
                failure: p.failure.clone(),
                failed_action: p.failed_action.map(text),
            })
            .collect(),
    }
}

/// For `keep_seeds`: the lines of the seeds not planned now, from the variant's earlier results,
/// refused unless they were planned from the same tasks with the same plans, step limit and
/// action-feature bank.
fn earlier_lines(
    run: &RunDir,
    config: &EvalConfig,
    variant: &str,
    tasks: &[Task],
    labels: &[String],
    bank_version: Option<u32>,
) -> Result<Vec<TaskLine>> {
    let path = run.eval_lines(&config.dataset, &config.split, variant);
    let mut by_seed: BTreeMap<u64, Vec<TaskLine>> = BTreeMap::new();
    for l in load_lines(run, &config.dataset, &config.split, variant)?.unwrap_or_default() {
        if !config.seeds.contains(&l.seed) {
            by_seed.entry(l.seed).or_default().push(l);
        }
    }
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
                .all(|l| l.max_steps.is_none_or(|m| m == config.rules.max_steps)),
            differs("--max-steps")
        );
        let version = |v: Option<u32>| v.map_or("none recorded".to_string(), |v| v.to_string());
        if let Some(other) = lines.iter().find(|l| l.bank_version != bank_version) {
            return Err(differs(&format!(
                "action-feature bank format ({}, where these models' bank has {})",
                version(other.bank_version),
                version(bank_version)
            )));
        }
    }
    if by_seed.values().flatten().any(|l| l.max_steps.is_none()) {
        tracing::warn!(path = %path.display(), "kept lines written before the step limit was recorded: taken to have used --max-steps {}", config.rules.max_steps);
    }
    Ok(by_seed.into_values().flatten().collect())
}

/// A variant's result lines on a split, `None` when it was not evaluated there.
pub fn load_lines(
    run: &RunDir,
    dataset: &str,
    split: &str,
    variant: &str,
) -> Result<Option<Vec<TaskLine>>> {
    let path = run.eval_lines(dataset, split, variant);
    if !path.exists() {
        return Ok(None);
    }
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    text.lines()
        .enumerate()
        .map(|(n, line)| {
            serde_json::from_str(line)
                .with_context(|| format!("{}:{}: not an evaluation line", path.display(), n + 1))
        })
        .collect::<Result<Vec<TaskLine>>>()
        .map(Some)
}

/// Whether each (seed, task) of `lines` was solved: by the task's outcome, or, for a variant
/// scored by one plan alone (the best set without MCAS, labelled `only_plan`), by that plan's.
pub fn solved(lines: &[TaskLine], only_plan: Option<&str>) -> BTreeMap<(u64, String), bool> {
    lines
        .iter()
        .map(|l| {
            let outcome = match only_plan {
                None => Some(l.outcome),
                Some(label) => l
                    .plans
                    .iter()
                    .find(|p| p.chooser == label)
                    .map(|p| p.outcome),
            };
            ((l.seed, l.task.clone()), outcome == Some(Outcome::Success))
        })
        .collect()
}

/// How many failed plans ended with each failure reason: over the lines of unsolved tasks, or,
/// where a variant is scored by one plan alone (`only_plan`, the best set without MCAS), over
/// that plan where it failed, since a task another set solved still counts as failed there.
pub fn failure_reasons(lines: &[TaskLine], only_plan: Option<usize>) -> BTreeMap<String, usize> {
    failed_plans_by(lines, only_plan, |p| p.failure.clone())
}

/// The same failed plans as [`failure_reasons`], counted by the kind of the action the house
/// refused (`pushTo`, `open`, ...): which of the method's choices the scene turns down. Plans
/// of lines written before the action was recorded count as `unrecorded`, so that a summary
/// over old and new lines says how much it does not know; a plan of `--skip-failed` that ran
/// out of choices ([`EVERY_CHOICE_FAILED`]) had no one action refused and is left out.
pub fn failed_action_kinds(
    lines: &[TaskLine],
    only_plan: Option<usize>,
) -> BTreeMap<String, usize> {
    failed_plans_by(lines, only_plan, |p| match (&p.failed_action, &p.failure) {
        (Some(text), _) => Some(text.split('(').next().unwrap_or(text).to_string()),
        (None, Some(reason)) if reason != EVERY_CHOICE_FAILED => Some("unrecorded".to_string()),
        (None, _) => None,
    })
}

/// Failed plans (of unsolved tasks, or the one scored plan) counted by `key`, those without one
/// left out.
fn failed_plans_by(
    lines: &[TaskLine],
    only_plan: Option<usize>,
    key: impl Fn(&PlanLine) -> Option<String>,
) -> BTreeMap<String, usize> {
    let mut counts = BTreeMap::new();
    let mut count = |plan: &PlanLine| {
        if let Some(k) = key(plan) {
            *counts.entry(k).or_default() += 1;
        }
    };
    match only_plan {
        None => lines
            .iter()
            .filter(|l| l.outcome != Outcome::Success)
            .flat_map(|l| &l.plans)
            .for_each(&mut count),
        Some(k) => lines
            .iter()
            .filter_map(|l| l.plans.get(k))
            .filter(|p| p.outcome != Outcome::Success)
            .for_each(&mut count),
    }
    counts
}

/// Writes a variant's lines, summary and timing where [`RunDir::eval`] puts the summary's
/// dataset and split, each atomically.
pub fn save_results(
    run: &RunDir,
    summary: &Summary,
    timing: &Timing,
    lines: &[TaskLine],
) -> Result<()> {
    let (dataset, split, variant) = (&summary.dataset, &summary.split, &summary.method);
    let dir = run.eval(dataset, split);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut jsonl = Vec::new();
    for l in lines {
        jsonl.extend(serde_json::to_vec(l)?);
        jsonl.push(b'\n');
    }
    write_atomic(&run.eval_lines(dataset, split, variant), &jsonl)?;
    write_atomic(
        &run.eval_summary(dataset, split, variant),
        serde_json::to_string_pretty(summary)?.as_bytes(),
    )?;
    write_atomic(
        &run.eval_timing(dataset, split, variant),
        serde_json::to_string_pretty(timing)?.as_bytes(),
    )
}

/// Each plan alone (TAL without MCAS: each candidate set), and the one with the best mean R_S,
/// with its index among the labels.
fn best_single_plan(
    lines: &[TaskLine],
    labels: &[String],
) -> (OverSeeds, BTreeMap<usize, OverSeeds>, usize) {
    let mut best: Option<(OverSeeds, BTreeMap<usize, OverSeeds>, usize)> = None;
    for k in 0..labels.len() {
        let (o, b) = summarize(lines.iter().map(|l| (l.seed, l.length, l.plans[k].outcome)));
        if best.as_ref().is_none_or(|x| o.R_S > x.0.R_S) {
            best = Some((o, b, k));
        }
    }
    best.unwrap_or_default()
}

/// A variant's summary from its result lines, sorted by seed, each with the same plans: the
/// rates overall and by plan length, per seed and over seeds, or with `best_single_plan` (TAL
/// without MCAS) those of the one plan that alone solves the most.
pub fn summary_of(
    lines: &[TaskLine],
    dataset: &str,
    split: &str,
    variant: &str,
    best_single_plan: bool,
) -> Summary {
    let labels: Vec<String> = lines
        .first()
        .map(|l| l.plans.iter().map(|p| p.chooser.clone()).collect())
        .unwrap_or_default();
    let (overall, by_length, best_set) = if best_single_plan {
        let (o, b, k) = self::best_single_plan(lines, &labels);
        (o, b, Some(k))
    } else {
        let (o, b) = summarize(lines.iter().map(|l| (l.seed, l.length, l.outcome)));
        (o, b, None)
    };
    let mut seeds: Vec<u64> = lines.iter().map(|l| l.seed).collect();
    seeds.dedup();
    Summary {
        method: variant.into(),
        dataset: dataset.into(),
        split: split.into(),
        seeds,
        R_S: overall.R_S,
        R_I: overall.R_I,
        R_E: overall.R_E,
        overall,
        by_length,
        best_set: best_set.and_then(|k| labels.get(k).cloned()),
        failure_reasons: failure_reasons(lines, best_set),
        failed_action_kinds: failed_action_kinds(lines, best_set),
        tasks: lines.len(),
        simulated_actions_per_task: Some(
            lines.iter().map(|l| l.simulated_actions).sum::<usize>() as f64
                / lines.len().max(1) as f64,
        ),
    }
}

/// The variants with a summary on a dataset's split, by name.
pub fn summarized_variants(run: &RunDir, dataset: &str, split: &str) -> Result<Vec<String>> {
    let dir = run.eval(dataset, split);
    let entries = std::fs::read_dir(&dir).with_context(|| format!("reading {}", dir.display()))?;
    let mut variants = Vec::new();
    for entry in entries {
        let name = entry?.file_name();
        if let Some(v) = name.to_str().and_then(|n| n.strip_suffix(".summary.json")) {
            variants.push(v.to_string());
        }
    }
    variants.sort();
    Ok(variants)
}

/// Writes a variant's summary again from its saved lines, without planning: a summary written
/// before a figure was recorded (simulated actions per task) gets it, and one that disagrees
/// with its lines is corrected. Whether the variant is scored by its best single plan is kept
/// from the earlier summary, which must exist. Returns the earlier summary and the new one.
pub fn resummarize(
    run: &RunDir,
    dataset: &str,
    split: &str,
    variant: &str,
) -> Result<(Summary, Summary)> {
    let summary_path = run.eval_summary(dataset, split, variant);
    let earlier = load_summary_of(run, dataset, split, variant)?.with_context(|| {
        format!(
            "{}: no such summary; `tal-agent eval` writes one beside its lines",
            summary_path.display()
        )
    })?;
    let lines_path = run.eval_lines(dataset, split, variant);
    let mut lines = load_lines(run, dataset, split, variant)?.with_context(|| {
        format!(
            "{}: no such file: no lines to summarize",
            lines_path.display()
        )
    })?;
    anyhow::ensure!(
        !lines.is_empty(),
        "{}: no lines to summarize",
        lines_path.display()
    );
    let choosers = |l: &TaskLine| {
        l.plans
            .iter()
            .map(|p| p.chooser.clone())
            .collect::<Vec<_>>()
    };
    let first = choosers(&lines[0]);
    if let Some((n, l)) = lines
        .iter()
        .enumerate()
        .find(|(_, l)| l.method != variant || choosers(l) != first)
    {
        anyhow::bail!(
            "{}:{}: task {} seed {} is not planned like the first line (variant {}, plans {:?}); the file mixes evaluations",
            lines_path.display(),
            n + 1,
            l.task,
            l.seed,
            l.method,
            choosers(l)
        );
    }
    lines.sort_by_key(|l| l.seed);
    let summary = summary_of(&lines, dataset, split, variant, earlier.best_set.is_some());
    write_atomic(
        &summary_path,
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    Ok((earlier, summary))
}

/// Reads a variant's summary on a dataset's test split, if it was evaluated.
pub fn load_summary(run: &RunDir, dataset: &str, variant: &str) -> Result<Option<Summary>> {
    load_summary_of(run, dataset, "test", variant)
}

/// Reads a variant's summary on a dataset's split, if it was evaluated there.
pub fn load_summary_of(
    run: &RunDir,
    dataset: &str,
    split: &str,
    variant: &str,
) -> Result<Option<Summary>> {
    let path = run.eval_summary(dataset, split, variant);
    if !path.exists() {
        return Ok(None);
    }
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    Ok(Some(serde_json::from_str(&text).with_context(|| {
        format!("{}: not an evaluation summary", path.display())
    })?))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::harness::lockstep::PlanRecord;

    /// A line of task `t{seed}{length}` with no plans.
    pub(crate) fn line(seed: u64, length: usize, outcome: Outcome) -> TaskLine {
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
            bank_version: None,
            plans: Vec::new(),
        }
    }

    /// A plan of one successful step that ended with `outcome`.
    fn plan(chooser: &str, outcome: Outcome) -> PlanLine {
        PlanLine {
            chooser: chooser.into(),
            outcome,
            steps: 1,
            failure: None,
            failed_action: None,
        }
    }

    #[test]
    fn a_line_names_the_action_that_failed_beside_its_reason_and_shows_the_plan_that_succeeded() {
        let space = ActionSpace::new();
        let ids = space.executable();
        let (done, refused, reached) = (ids[0], ids[1], ids[2]);
        let text = |a: u32| space.get(a).unwrap().text();
        let task = Task {
            id: "I-test-2-0000".into(),
            length: 2,
            start_node: 1,
            goal_node: 3,
            nodes: vec![1, 2, 3],
            action_ids: vec![done, reached],
            actions: vec![text(done), text(reached)],
        };
        let record = |outcome, actions: Vec<u32>, failed: Option<u32>| PlanRecord {
            chooser: "5/2".into(),
            outcome,
            actions,
            failure: failed.map(|_| "blocked".to_string()),
            failed_action: failed,
        };
        let result = TaskPlans {
            outcome: Outcome::Success,
            plans: vec![
                record(Outcome::Error, vec![done], Some(refused)),
                record(Outcome::Success, vec![done, reached], None),
            ],
            simulated: 4,
            stepped: 3,
        };
        let l = task_line(&task, "tal", 0, 60, None, &result, &space);
        assert_eq!(
            l.plan,
            vec![text(done), text(reached)],
            "the plan that succeeded"
        );
        assert_eq!(l.plans[0].failed_action, Some(text(refused)));
        assert_eq!(l.plans[0].failure.as_deref(), Some("blocked"));
        assert_eq!(l.plans[1].failed_action, None);
        let json = serde_json::to_string(&l).unwrap();
        assert_eq!(json.matches("failed_action").count(), 1, "{json}");
        let mut old: serde_json::Value = serde_json::from_str(&json).unwrap();
        old["plans"][0]
            .as_object_mut()
            .unwrap()
            .remove("failed_action");
        let read: TaskLine = serde_json::from_value(old).unwrap();
        assert_eq!(
            read.plans[0].failed_action, None,
            "lines written before it still read"
        );
    }

    #[test]
    fn a_task_is_solved_by_its_outcome_or_by_the_one_plan_that_scores_it() {
        let mut l = line(0, 1, Outcome::Success);
        l.plans = vec![plan("5/2", Outcome::Error), plan("10/5", Outcome::Success)];
        let key = (0, "t01".to_string());
        assert!(solved(std::slice::from_ref(&l), None)[&key]);
        assert!(solved(std::slice::from_ref(&l), Some("10/5"))[&key]);
        assert!(!solved(std::slice::from_ref(&l), Some("5/2"))[&key]);
    }

    #[test]
    fn failure_reasons_count_the_failed_plans_of_unsolved_tasks() {
        // A blocked plan failed at a push, the hand_full one at a pick (as the house refuses).
        let plan = |outcome, failure: Option<&str>| PlanLine {
            chooser: "5/2".into(),
            outcome,
            steps: 1,
            failure: failure.map(String::from),
            failed_action: failure.map(|f| {
                if f == "blocked" {
                    "pushTo(chair, table)".to_string()
                } else {
                    "pickNplaceAonB(apple, table)".to_string()
                }
            }),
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
        let lines = [solved, failed.clone(), failed];
        assert_eq!(
            failure_reasons(&lines, None),
            BTreeMap::from([("blocked".to_string(), 2), ("hand_full".to_string(), 2)])
        );
        // Scored by the first plan alone, the solved task's first plan failed too; the second
        // plan's failures are not that variant's.
        assert_eq!(
            failure_reasons(&lines, Some(0)),
            BTreeMap::from([("blocked".to_string(), 3)])
        );
        assert_eq!(
            failed_action_kinds(&lines, None),
            BTreeMap::from([("pickNplaceAonB".to_string(), 2), ("pushTo".to_string(), 2)])
        );
        assert_eq!(
            failed_action_kinds(&lines, Some(0)),
            BTreeMap::from([("pushTo".to_string(), 3)])
        );
        let mut older = lines.clone();
        older[1].plans[0].failed_action = None;
        older[2].plans[1].failure = Some(EVERY_CHOICE_FAILED.into());
        older[2].plans[1].failed_action = None;
        assert_eq!(
            failed_action_kinds(&older, None),
            BTreeMap::from([
                ("pickNplaceAonB".to_string(), 1),
                ("pushTo".to_string(), 1),
                ("unrecorded".to_string(), 1)
            ]),
            "a plan whose line predates the field is counted as such; one out of choices is not"
        );
    }

    #[test]
    fn variants_name_the_method_its_options_and_the_rules() {
        let mut c = EvalConfig::new("I", "test", "tal", vec![0]);
        assert_eq!(c.variant().unwrap().name, "tal");
        c.options.ablations.no_apn = true;
        c.options.ablations.no_all = true;
        assert_eq!(c.variant().unwrap().name, "tal-no-apn-no-all");
        c.method = "bc".into();
        assert!(c.variant().is_err(), "BC takes none of TAL's options");
        c.options = MethodOptions::default();
        c.rules.skip_failed = true;
        assert_eq!(c.variant().unwrap().name, "bc-skip-failed");
        c.method = "dqn".into();
        assert!(
            c.variant()
                .unwrap_err()
                .to_string()
                .contains("no such method")
        );
    }

    #[test]
    fn a_summary_is_written_again_from_its_lines_and_scored_as_before() {
        let root = std::env::temp_dir().join(format!("tal-resummarize-{}", std::process::id()));
        let run = RunDir::new(&root);
        let mut a = line(0, 4, Outcome::Success);
        a.plans = vec![plan("5/2", Outcome::Error), plan("10/5", Outcome::Success)];
        a.simulated_actions = 30;
        let mut b = line(1, 4, Outcome::Success);
        b.plans = vec![
            plan("5/2", Outcome::Success),
            plan("10/5", Outcome::Success),
        ];
        b.simulated_actions = 10;
        let lines = [a, b];
        let fresh = summary_of(&lines, "II", "val", "tal", true);
        assert_eq!(fresh.best_set.as_deref(), Some("10/5"));
        assert_eq!((fresh.R_S, fresh.seeds.clone()), (100.0, vec![0, 1]));
        assert_eq!(fresh.simulated_actions_per_task, Some(20.0));

        // A summary from before the simulated figure was recorded gets it, and keeps being
        // scored by its best set.
        let mut old = fresh.clone();
        old.simulated_actions_per_task = None;
        save_results(&run, &old, &Timing::default(), &lines).unwrap();
        let (earlier, now) = resummarize(&run, "II", "val", "tal").unwrap();
        assert_eq!((earlier, &now), (old, &fresh));
        assert_eq!(
            load_summary_of(&run, "II", "val", "tal").unwrap(),
            Some(fresh)
        );
        assert_eq!(summarized_variants(&run, "II", "val").unwrap(), ["tal"]);

        // No summary to refresh, or lines of two evaluations in one file: refused, nothing
        // written.
        let missing = resummarize(&run, "II", "val", "bc")
            .unwrap_err()
            .to_string();
        assert!(missing.contains("bc.summary.json") && missing.contains("tal-agent eval"));
        let mut other = lines[1].clone();
        other.plans.pop();
        let mixed = [lines[0].clone(), other];
        let mut jsonl = String::new();
        for l in &mixed {
            jsonl += &serde_json::to_string(l).unwrap();
            jsonl.push('\n');
        }
        std::fs::write(run.eval_lines("II", "val", "tal"), jsonl).unwrap();
        let refused = resummarize(&run, "II", "val", "tal")
            .unwrap_err()
            .to_string();
        assert!(refused.contains("tal.jsonl:2:"), "{refused}");
        assert_eq!(
            load_summary_of(&run, "II", "val", "tal").unwrap(),
            Some(now)
        );
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn without_mcas_the_best_single_plan_is_reported() {
        let mut a = line(0, 1, Outcome::Error);
        a.plans = vec![plan("5/2", Outcome::Error), plan("10/5", Outcome::Success)];
        let mut b = line(0, 2, Outcome::Success);
        b.plans = vec![
            plan("5/2", Outcome::Success),
            plan("10/5", Outcome::Success),
        ];
        let (overall, _, best) = best_single_plan(&[a, b], &["5/2".into(), "10/5".into()]);
        assert_eq!((overall.R_S, best), (100.0, 1));
    }
}
