//! The paper's metrics (§IV): the success, incorrect and error rates (R_S, R_I, R_E) of a set
//! of task outcomes, per seed, then their mean and spread over seeds, overall and per plan
//! length; and the summary an evaluation writes of them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::lockstep::Outcome;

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
    /// The rates of these outcomes.
    pub fn of(outcomes: impl IntoIterator<Item = Outcome>) -> Rates {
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
    /// The mean and spread of per-seed rates.
    pub fn of(per_seed: BTreeMap<u64, Rates>) -> OverSeeds {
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
    /// The same plans by the kind of the action that failed (`pushTo`, `open`, ...), with
    /// `unrecorded` for plans of lines written before 2026-12-24, which did not record the
    /// action; absent in summaries written before then.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub failed_action_kinds: BTreeMap<String, usize>,
    /// Lines summarized: tasks times seeds.
    pub tasks: usize,
    /// Actions simulated per task (over all of a task's plans, failed ones included; for TAL+
    /// every action tried in a clone; for `--no-mcas` every set's, though one set is reported),
    /// mean over the lines: what planning cost, beside what it solved. Absent in summaries
    /// written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulated_actions_per_task: Option<f64>,
}

/// How long an evaluation took: beside its [`Summary`], which holds only what the seeds decide.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wall time of the evaluation (of the seeds planned by it, when others were kept).
    pub secs: f64,
    /// Tasks planned, counting each seed's plans of a task as one.
    pub tasks_planned: usize,
    /// Tasks planned per minute.
    pub tasks_per_minute: f64,
    /// Actions simulated per second, over every plan of every seed planned (each plan's
    /// actions counted, also where plans shared a step).
    pub simulated_actions_per_second: f64,
    /// Steps the server ran per second: plans in one state choosing one action share a step
    /// (`lockstep.rs`), so this is at most the figure above (absent from older files).
    #[serde(default)]
    pub server_steps_per_second: f64,
    /// Of `tasks_planned`, those whose plans an earlier attempt journalled (`eval --resume`);
    /// `secs` counts that attempt's planning time up to its last journalled wave.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub resumed_tasks: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The rates of outcomes keyed by (seed, plan length): overall and per plan length, each per
/// seed and over seeds.
pub fn summarize(
    outcomes: impl IntoIterator<Item = (u64, usize, Outcome)>,
) -> (OverSeeds, BTreeMap<usize, OverSeeds>) {
    let mut overall: BTreeMap<u64, Vec<Outcome>> = BTreeMap::new();
    let mut by_length: BTreeMap<usize, BTreeMap<u64, Vec<Outcome>>> = BTreeMap::new();
    for (seed, length, outcome) in outcomes {
        overall.entry(seed).or_default().push(outcome);
        by_length
            .entry(length)
            .or_default()
            .entry(seed)
            .or_default()
            .push(outcome);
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

/// How many points of R_S one variant loses against another on the same tasks, with the
/// standard error of that paired difference: over every (seed, task) pair both planned, each
/// pair's difference is 1, 0 or −1 (solved by the first only, by both or neither, by the second
/// only). Pairing removes the tasks' own spread, so the error is smaller than two separate
/// rates' would suggest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairedLoss {
    /// Mean difference, in points of R_S (positive: the second solves fewer).
    pub points: f64,
    /// Its standard error, in points.
    pub standard_error: f64,
    /// The pairs compared.
    pub pairs: usize,
}

/// [`PairedLoss`] of `other` against `reference`, each a map from (seed, task) to whether it
/// was solved; `None` when they share no pair.
pub fn paired_loss<K: Ord>(
    reference: &BTreeMap<K, bool>,
    other: &BTreeMap<K, bool>,
) -> Option<PairedLoss> {
    let d: Vec<f64> = reference
        .iter()
        .filter_map(|(k, &r)| other.get(k).map(|&o| r as i32 as f64 - o as i32 as f64))
        .collect();
    let n = d.len();
    if n == 0 {
        return None;
    }
    let mean = d.iter().sum::<f64>() / n as f64;
    let variance = if n > 1 {
        d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64
    } else {
        0.0
    };
    Some(PairedLoss {
        points: 100.0 * mean,
        standard_error: 100.0 * (variance / n as f64).sqrt(),
        pairs: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_paired_loss_is_the_mean_difference_with_its_standard_error() {
        // Four shared tasks: solved by both, by the reference only (twice), by neither; a fifth
        // only the reference planned is left out.
        let reference: BTreeMap<u32, bool> =
            [(1, true), (2, true), (3, true), (4, false), (5, true)].into();
        let other: BTreeMap<u32, bool> = [(1, true), (2, false), (3, false), (4, false)].into();
        let loss = paired_loss(&reference, &other).unwrap();
        assert_eq!(loss.pairs, 4);
        assert!((loss.points - 50.0).abs() < 1e-12);
        // d = 0, 1, 1, 0: sample variance 1/3, standard error sqrt(1/3 / 4).
        assert!((loss.standard_error - 100.0 * (1.0f64 / 12.0).sqrt()).abs() < 1e-12);
        assert_eq!(paired_loss(&reference, &BTreeMap::new()), None);
    }

    #[test]
    fn rates_are_percentages_per_seed_then_averaged() {
        use Outcome::*;
        let outcomes = [
            (0, 1, Success),
            (0, 1, Error),
            (0, 2, Incorrect),
            (0, 2, Success),
            (1, 1, Success),
            (1, 2, Error),
        ];
        let (overall, by_length) = summarize(outcomes);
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
}
