//! Random walks over the house: random executable actions from random earlier states
//! (restored from snapshot bytes), with an optional determinism check that steps the
//! original, a restored snapshot and a clone side by side. `tal-scene random`, `tal-scene
//! bench` and the fuzz test all run this one loop.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use super::action::ActionSpace;
use super::actions::StepOutcome;
use super::rng::SceneRng;
use super::snapshot::SnapshotKey;
use super::world::Scene;

/// How a walk runs.
#[derive(Clone, Debug)]
pub struct WalkConfig {
    /// Seeds the walk's choices and the scene's reset.
    pub seed: u64,
    /// Actions to execute.
    pub actions: usize,
    /// Chance of jumping to a random earlier state before an action.
    pub restore_probability: f32,
    /// How many earlier states are kept (the oldest is replaced at random when full).
    pub pool: usize,
    /// Check determinism before every k-th action (0: never).
    pub check_every: usize,
}

impl Default for WalkConfig {
    fn default() -> Self {
        WalkConfig {
            seed: 0,
            actions: 2000,
            restore_probability: 0.2,
            pool: 256,
            check_every: 10,
        }
    }
}

impl WalkConfig {
    /// The walk of the examples' command line `[SEED] [ACTIONS]` (defaults given), without
    /// determinism checks.
    pub fn from_args(seed: u64, actions: usize) -> Result<WalkConfig, String> {
        let args: Vec<String> = std::env::args().skip(1).collect();
        let number = |i: usize, default: u64| -> Result<u64, String> {
            args.get(i).map_or(Ok(default), |a| {
                a.parse()
                    .map_err(|_| format!("SEED and ACTIONS are numbers, not {a:?}"))
            })
        };
        Ok(WalkConfig {
            seed: number(0, seed)?,
            actions: number(1, actions as u64)? as usize,
            check_every: 0,
            ..WalkConfig::default()
        })
    }
}

/// What a walk saw.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct WalkReport {
    /// Actions executed.
    pub actions: usize,
    /// Actions that succeeded.
    pub ok: usize,
    /// Failed actions by reason code.
    pub failed_by_reason: BTreeMap<String, usize>,
    /// Median settle ticks per action.
    pub ticks_p50: u32,
    /// 99th percentile of settle ticks per action.
    pub ticks_p99: u32,
    /// Actions per second of time spent inside `step` (restores and checks excluded).
    pub actions_per_sec: f64,
    /// Determinism checks made.
    pub determinism_checks: usize,
    /// Checks where the original, the restored and the cloned scene disagreed.
    pub determinism_failures: usize,
    /// Checked actions that failed yet left a different world behind (must be 0).
    pub failures_that_changed_the_world: usize,
    /// Actions after which an object was outside the world box.
    pub escapes: usize,
    /// Actions after which the world was not still.
    pub not_still: usize,
    /// Actions after which a pose was not finite.
    pub non_finite: usize,
    /// Snapshots restored to jump to earlier states.
    pub restores: usize,
}

/// Runs a walk; `observe` sees every scene after its step, with the time the step took.
pub fn random_walk(
    cfg: &WalkConfig,
    mut observe: impl FnMut(&Scene, &StepOutcome, Duration),
) -> WalkReport {
    let space = ActionSpace::new();
    let executable = space.executable();
    let mut rng = SceneRng::new(cfg.seed ^ 0x7A1_5CE4E);
    let mut scene = Scene::new(cfg.seed);
    let key = SnapshotKey::random();
    let mut pool: Vec<Vec<u8>> = vec![scene.snapshot(&key)];
    let mut report = WalkReport::default();
    let mut ticks = Vec::with_capacity(cfg.actions);
    let mut stepping = Duration::ZERO;
    for i in 0..cfg.actions {
        if rng.uniform() < cfg.restore_probability {
            let bytes = &pool[rng.below(pool.len())];
            scene
                .restore(bytes, &key)
                .expect("our own snapshots restore");
            report.restores += 1;
        }
        let action = space
            .get(executable[rng.below(executable.len())])
            .expect("executable ids exist");
        let check = cfg.check_every > 0 && i % cfg.check_every == 0;
        let twins = check.then(|| (scene.snapshot(&key), scene.clone()));
        let started = Instant::now();
        let outcome = scene.step(&action);
        let took = started.elapsed();
        stepping += took;
        if let Some((bytes, mut clone)) = twins {
            report.determinism_checks += 1;
            let mut restored =
                Scene::from_snapshot(&bytes, &key).expect("our own snapshots restore");
            let from_restore = restored.step(&action);
            let from_clone = clone.step(&action);
            let after = scene.snapshot(&key);
            let same = from_restore == outcome
                && from_clone == outcome
                && restored.snapshot(&key) == after
                && clone.snapshot(&key) == after;
            if !same {
                report.determinism_failures += 1;
            }
            if outcome.result.is_err()
                && !scene.same_world(
                    &Scene::from_snapshot(&bytes, &key).expect("our own snapshots restore"),
                )
            {
                report.failures_that_changed_the_world += 1;
            }
        }
        report.actions += 1;
        ticks.push(outcome.ticks);
        match &outcome.result {
            Ok(()) => {
                report.ok += 1;
                if pool.len() < cfg.pool {
                    pool.push(scene.snapshot(&key));
                } else {
                    let slot = rng.below(pool.len());
                    pool[slot] = scene.snapshot(&key);
                }
            }
            Err(f) => {
                *report
                    .failed_by_reason
                    .entry(f.code().to_string())
                    .or_default() += 1
            }
        }
        report.escapes += usize::from(!outcome.escaped.is_empty());
        report.not_still += usize::from(!outcome.still);
        report.non_finite += usize::from(
            !scene
                .physics()
                .bodies
                .iter()
                .all(|(_, b)| b.position().is_finite()),
        );
        observe(&scene, &outcome, took);
    }
    ticks.sort_unstable();
    let pct = |q: f64| {
        ticks
            .get(((ticks.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(0)
    };
    report.ticks_p50 = pct(0.5);
    report.ticks_p99 = pct(0.99);
    report.actions_per_sec = report.actions as f64 / stepping.as_secs_f64().max(1e-9);
    report
}
