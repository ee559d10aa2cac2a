//! The validation figures of a dataset's saved checkpoints, each beside the baseline it has to
//! beat, so that a training run says whether the models learned anything:
//! - the classifier's accuracy (all four parts of a12 right from F12), and each part's, against
//!   always answering the training split's most common action;
//! - the APN's top-1 and top-5 accuracy (the executable actions with the highest scores) and
//!   each part's argmax, against the same majority rule over its own samples;
//! - the same top-1 and top-5 of the CQL baseline's summed values and of the Plan Transformer's
//!   summed probabilities, when they were trained;
//! - CAG recall@k, k = 1, 5, 10, 30: for each validation sample (s_i, s_g, a_i), whether a_i
//!   is among the top k candidates CAG reads off AFE(s_i, s_g) with the bank of the training
//!   split's edges (what planning takes from the AFE), and the same with the paper's bank of
//!   one mean feature per action;
//! - the additivity fit, the mean cosine of F12 + F23 with F13, against the cosine of F12 + F23
//!   with the F13 of another triplet (random pairs: features that all point the same way score
//!   high on both, so only the difference says the fit is the triplet's own), and beside the
//!   same figure for the untrained AFE.
//!
//! The checkpoints are read from disk, so `tal-agent validate` in a fresh process reproduces
//! the figures `tal-agent train` printed. The AFE's bank (`bank.bin`) is derived here too and
//! saved beside it: it is a function of the checkpoint and the training split, so writing it
//! again gives the same bytes, and planning reads the very bank CAG recall was measured with.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use anyhow::{Context, Result, anyhow};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::afe::{Afe, AfeModel};
use super::apn::Apn;
use super::checkpoint::{self, Checkpointed};
use super::cql::QNetwork;
use super::featurize::NodeStats;
use super::metadt::{self, ContextModel, MetaDt, reward_class};
use super::pt::PlanTransformer;
use super::tdmpc2::{HORIZON as TDMPC2_HORIZON, TdMpc2};
use super::train::{Graphs, Loss, Objective, Samples, Tally, add_tally, in_shards, measure};
use super::train_config::TrainConfig;
use crate::harness::samples::{Labelled, ProposalSample, Transition, Triplet, histories, segments};
use crate::methods::tal::bank::Bank;
use crate::methods::tal::cag::{BankReading, Cag};

/// The k of CAG recall@k.
pub const RECALL_AT: [usize; 4] = [1, 5, 10, 30];

/// Validation figures (fractions 0..1 and cosines); a model without a checkpoint has none.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// Classifier accuracy on the validation triplets' a12, all four parts right.
    pub afe_val_accuracy: Option<f32>,
    /// The classifier's action name right.
    pub afe_val_name: Option<f32>,
    /// Its first object right.
    pub afe_val_object: Option<f32>,
    /// Its second object (or "none") right.
    pub afe_val_second: Option<f32>,
    /// Its state (or "none") right.
    pub afe_val_state: Option<f32>,
    /// The fraction of validation a12 equal to the training split's most common a12.
    pub afe_val_baseline: Option<f32>,
    /// CAG recall@1 on the validation APN samples.
    pub cag_recall_at_1: Option<f32>,
    /// CAG recall@5.
    pub cag_recall_at_5: Option<f32>,
    /// CAG recall@10.
    pub cag_recall_at_10: Option<f32>,
    /// CAG recall@30.
    pub cag_recall_at_30: Option<f32>,
    /// CAG recall@1 with the paper's bank, one mean feature per action (`eval --bank means`).
    #[serde(default)]
    pub cag_means_recall_at_1: Option<f32>,
    /// Its recall@5.
    #[serde(default)]
    pub cag_means_recall_at_5: Option<f32>,
    /// Its recall@10.
    #[serde(default)]
    pub cag_means_recall_at_10: Option<f32>,
    /// Its recall@30.
    #[serde(default)]
    pub cag_means_recall_at_30: Option<f32>,
    /// Mean cosine of F12 + F23 with F13 over the validation triplets.
    pub additivity_cos: Option<f32>,
    /// Mean cosine of F12 + F23 with another validation triplet's F13.
    pub additivity_baseline: Option<f32>,
    /// `additivity_cos` of the untrained AFE (freshly initialised with the run's seed), on the
    /// training's fixed validation subsample.
    pub additivity_untrained: Option<f32>,
    /// APN top-1 accuracy on the validation samples.
    pub apn_val_top1: Option<f32>,
    /// APN top-5 accuracy.
    pub apn_val_top5: Option<f32>,
    /// The APN's most probable action name right.
    pub apn_val_name: Option<f32>,
    /// Its most probable first object right.
    pub apn_val_object: Option<f32>,
    /// Its most probable second object (or "none") right.
    pub apn_val_second: Option<f32>,
    /// Its most probable state (or "none") right.
    pub apn_val_state: Option<f32>,
    /// The fraction of validation samples whose action is the training split's most common one.
    pub apn_val_baseline: Option<f32>,
    /// CQL's top-1 on the validation samples: the data's action has the highest summed value.
    pub cql_val_top1: Option<f32>,
    /// CQL's top-5.
    pub cql_val_top5: Option<f32>,
    /// The Plan Transformer's top-1 on its validation samples (the APN's, with their history).
    #[serde(default)]
    pub pt_val_top1: Option<f32>,
    /// Its top-5.
    #[serde(default)]
    pub pt_val_top5: Option<f32>,
    /// TD-MPC2's policy prior's top-1 on the segments that start at CQL's validation
    /// transitions (the prior alone: what `tdmpc2-nompc` acts on).
    #[serde(default)]
    pub tdmpc2_val_top1: Option<f32>,
    /// Its top-5.
    #[serde(default)]
    pub tdmpc2_val_top5: Option<f32>,
    /// Meta-DT's reward decoder: the class of each validation transition's Eq. 16 reward
    /// predicted right, in the context of the transitions before it.
    #[serde(default)]
    pub metadt_reward_accuracy: Option<f32>,
    /// The fraction of validation transitions whose reward is the training split's most common class.
    #[serde(default)]
    pub metadt_reward_baseline: Option<f32>,
    /// Meta-DT's top-1 on CQL's validation transitions (each with the steps before it).
    #[serde(default)]
    pub metadt_val_top1: Option<f32>,
    /// Its top-5.
    #[serde(default)]
    pub metadt_val_top5: Option<f32>,
    /// Validation triplets.
    pub afe_val_samples: usize,
    /// Validation APN samples.
    pub apn_val_samples: usize,
    /// Per checkpoint measured (`afe`, `apn`, ...), what its figures were measured from: the
    /// checkpoint, the samples and the measuring code ([`figures_key`]). `train` keeps the
    /// figures of a checkpoint whose key is unchanged instead of measuring them again.
    #[serde(default)]
    pub measured: BTreeMap<String, String>,
}

/// Bumped whenever a figure of [`validate`] is measured differently, so that figures kept from
/// an earlier validation are always this code's.
pub const MEASURE_VERSION: u32 = 1;

/// The figures of each checkpoint, by the start of their names in `validation.json`.
const FIGURES_OF: [(&str, &[&str]); 7] = [
    ("afe", &["afe_val_", "cag_", "additivity_"]),
    ("apn", &["apn_val_"]),
    ("cql", &["cql_val_"]),
    ("pt", &["pt_val_"]),
    ("tdmpc2", &["tdmpc2_val_"]),
    ("metadt_context", &["metadt_reward_"]),
    ("metadt", &["metadt_val_"]),
];

/// What `dir`'s checkpoint of `M` measured on `samples` by this code gives figures of: `None` for a
/// checkpoint whose description does not bind its weights (written before the digest was kept)
/// or whose weights are not the described ones (a save cut off between the two files).
pub fn figures_key<M: Checkpointed>(dir: &Path, samples: &Samples) -> Result<Option<String>> {
    let meta = checkpoint::meta::<M>(dir)?;
    if meta.weights_sha256.is_none() || !checkpoint::weights_match::<M>(dir, &meta)? {
        return Ok(None);
    }
    // The description's bytes as saved, which bind the weights by their digest.
    let path = checkpoint::meta_path::<M>(dir);
    let text = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
    Ok(Some(checkpoint::sha256_hex(&[
        &MEASURE_VERSION.to_le_bytes(),
        samples.digest.as_bytes(),
        &text,
    ])))
}

/// Figures an earlier validation of the same folder measured, kept for the checkpoints that
/// have not changed since (by [`figures_key`]).
struct Earlier<'a> {
    earlier: Option<serde_json::Value>,
    samples: &'a Samples,
    dir: &'a Path,
    /// The checkpoints whose figures were kept.
    kept: Vec<&'static str>,
}

impl Earlier<'_> {
    /// Records the key of `M`'s checkpoint in `v`, and, when the earlier validation measured
    /// it with the same key, copies its figures into `v` and says so.
    fn keep<M: Checkpointed>(&mut self, v: &mut Validation) -> Result<bool> {
        let Some(key) = figures_key::<M>(self.dir, self.samples)? else {
            return Ok(false);
        };
        v.measured.insert(M::NAME.to_string(), key.clone());
        let Some(earlier) = &self.earlier else {
            return Ok(false);
        };
        if earlier["measured"][M::NAME].as_str() != Some(&key)
            // The bank is written as the AFE is measured; without it there is nothing to keep.
            || (M::NAME == "afe" && Bank::load(self.dir).is_err())
        {
            return Ok(false);
        }
        let prefixes = FIGURES_OF
            .iter()
            .find(|(name, _)| *name == M::NAME)
            .map_or(&[][..], |(_, p)| p);
        let mut now = serde_json::to_value(&*v)?;
        for (name, value) in earlier.as_object().into_iter().flatten() {
            if prefixes.iter().any(|p| name.starts_with(p)) {
                now[name] = value.clone();
            }
        }
        *v = serde_json::from_value(now)?;
        tracing::info!(
            model = M::NAME,
            "figures kept from the earlier validation.json: checkpoint and samples unchanged"
        );
        self.kept.push(M::NAME);
        Ok(true)
    }

    /// Whether `M`'s checkpoint is in the folder and its figures are still to be measured.
    fn still_to_measure<M: Checkpointed>(&mut self, v: &mut Validation) -> Result<bool> {
        Ok(checkpoint::exists::<M>(self.dir) && !self.keep::<M>(v)?)
    }
}

/// How often the most common training label occurs among the validation labels.
pub fn majority_baseline(train: impl Iterator<Item = u32>, val: &[u32]) -> f32 {
    let mut counts: HashMap<u32, usize> = HashMap::new();
    for a in train {
        *counts.entry(a).or_default() += 1;
    }
    // Ties go to the smallest id, so the baseline does not depend on hash order.
    let Some(top) = counts
        .iter()
        .max_by(|x, y| x.1.cmp(y.1).then(y.0.cmp(x.0)))
        .map(|x| *x.0)
    else {
        return 0.0;
    };
    val.iter().filter(|&&a| a == top).count() as f32 / val.len().max(1) as f32
}

/// The bank F_A of `afe` over the training split's edges (states standardised with `stats`):
/// what planning reads, and what CAG recall is measured with.
pub fn training_bank(
    afe: &Afe,
    samples: &Samples,
    stats: &NodeStats,
    config: &TrainConfig,
) -> Bank {
    Bank::build(
        afe,
        &samples.graphs,
        stats,
        &samples.train_tasks,
        config.batch.max(64),
        config.shards,
    )
}

/// CAG over `bank` read each of these ways (with PCA, as planning reads it).
pub fn cags(bank: &Bank, readings: &[BankReading]) -> Result<Vec<Cag>> {
    readings.iter().map(|&r| Cag::new(bank, r, true)).collect()
}

/// CAG recall@k for each of `ks` over `val` samples, for each of `cags` (one row of recalls
/// each, [`cags`] of the AFE's [`training_bank`]): each sample's task feature AFE(s_i, s_g)
/// is ranked by it (states standardised with `stats`).
pub fn cag_recall(
    afe: &Afe,
    cags: &[Cag],
    samples: &Samples,
    stats: &NodeStats,
    val: &[ProposalSample],
    ks: &[usize],
    config: &TrainConfig,
) -> Result<Vec<Vec<f32>>> {
    let batch = config.batch.max(64);
    let device = afe.devices()[0].clone();
    let most = ks.iter().copied().max().unwrap_or(1);
    let mut hits = vec![vec![0usize; ks.len()]; cags.len()];
    let mut k = 0;
    for chunk in val.chunks(batch * config.shards.max(1)) {
        let f_t: Vec<f32> = in_shards(chunk, config.shards, |part| -> Result<Vec<f32>> {
            let from = samples
                .graphs
                .batch(part.iter().map(|s| s.current), stats, &device);
            let to = samples
                .graphs
                .batch(part.iter().map(|s| s.goal), stats, &device);
            afe.forward(&from, &to)
                .into_data()
                .try_to_vec::<f32>()
                .map_err(|e| anyhow!("{e:?}"))
        })
        .into_iter()
        .collect::<Result<Vec<_>>>()?
        .concat();
        for (cag, hits) in cags.iter().zip(&mut hits) {
            for (candidates, s) in cag.candidates_many(&f_t, most).iter().zip(chunk) {
                for (h, &at) in hits.iter_mut().zip(ks) {
                    *h += candidates.iter().take(at).any(|&a| a == s.action) as usize;
                }
            }
        }
        k += chunk.len();
    }
    Ok(hits
        .iter()
        .map(|hits| hits.iter().map(|&h| h as f32 / k.max(1) as f32).collect())
        .collect())
}

/// Mean cosine of F12 + F23 with F13 over `triplets`, and with the F13 of the triplet half a
/// part further on (consecutive triplets share states, so the next one is no random partner).
pub fn additivity_cos(
    afe: &Afe,
    graphs: &Graphs,
    stats: &NodeStats,
    triplets: &[Triplet],
    config: &TrainConfig,
) -> (f32, f32) {
    let sums = each_part_features(afe, graphs, stats, triplets, config, |_, f12, f23, f13| {
        additivity_sums(f12, f23, f13)
    });
    mean_cosines(sums.into_iter(), triplets.len())
}

/// The classifier's tally of the triplets' a12 ([`Objective::afe_correct`]) and
/// [`additivity_cos`], from one pass of the AFE over `triplets`: on the whole validation split
/// that pass is most of the AFE's final validation, and the loss (which the figures do not use)
/// is not computed.
fn classifier_and_additivity(
    model: &AfeModel,
    objective: &Objective,
    graphs: &Graphs,
    stats: &NodeStats,
    triplets: &[Triplet],
    config: &TrainConfig,
) -> Result<(Tally, (f32, f32))> {
    let parts = each_part_features(
        &model.afe,
        graphs,
        stats,
        triplets,
        config,
        |part, f12, f23, f13| -> Result<(Tally, (f32, f32))> {
            let logits = model
                .classifier
                .forward(f12.clone())
                .into_data()
                .try_to_vec::<f32>()
                .map_err(|e| anyhow!("{e:?}"))?;
            Ok((
                objective.afe_correct(&logits, part),
                additivity_sums(f12, f23, f13),
            ))
        },
    );
    let mut tally: Tally = Vec::new();
    let mut sums = Vec::with_capacity(parts.len());
    for part in parts {
        let (t, s) = part?;
        add_tally(&mut tally, t);
        sums.push(s);
    }
    Ok((tally, mean_cosines(sums.into_iter(), triplets.len())))
}

/// `each` of every part of `triplets` with its F12, F23 and F13 by `afe`, the triplets cut into
/// batches and shards as training cuts them (so the figures do not depend on who asks).
fn each_part_features<R: Send>(
    afe: &Afe,
    graphs: &Graphs,
    stats: &NodeStats,
    triplets: &[Triplet],
    config: &TrainConfig,
    each: impl Fn(&[Triplet], Tensor<2>, Tensor<2>, Tensor<2>) -> R + Sync,
) -> Vec<R> {
    let device = afe.devices()[0].clone();
    triplets
        .chunks(config.batch.max(64) * config.shards.max(1))
        .flat_map(|batch| {
            in_shards(batch, config.shards, |part| {
                let (f12, f23, f13) = graphs.triplet_features(afe, part, stats, &device);
                each(part, f12, f23, f13)
            })
        })
        .collect()
}

/// The sums over a part's rows of the cosine of F12 + F23 with its own F13 and with the F13 of
/// the row half the part further on.
fn additivity_sums(f12: Tensor<2>, f23: Tensor<2>, f13: Tensor<2>) -> (f32, f32) {
    let device = f12.device();
    let sum12 = f12 + f23;
    let n = sum12.dims()[0];
    let shifted: Vec<i64> = (0..n).map(|k| ((k + n / 2) % n) as i64).collect();
    let f13_other = f13.clone().select(
        0,
        Tensor::<1, Int>::from_data(TensorData::new(shifted, [n]), &device),
    );
    (cosine_sum(sum12.clone(), f13), cosine_sum(sum12, f13_other))
}

/// The means of [`additivity_sums`]' two sums over `n` triplets.
fn mean_cosines(sums: impl Iterator<Item = (f32, f32)>, n: usize) -> (f32, f32) {
    let (own, other) = sums.fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let n = n.max(1) as f32;
    (own / n, other / n)
}

/// The sum over rows of the cosine of `a`'s row with `b`'s.
fn cosine_sum(a: Tensor<2>, b: Tensor<2>) -> f32 {
    let dot = (a.clone() * b.clone()).sum_dim(1);
    let norms = a.powi_scalar(2).sum_dim(1).sqrt() * b.powi_scalar(2).sum_dim(1).sqrt();
    (dot / norms.clamp_min(1e-12)).sum().into_scalar::<f32>()
}

/// The figures of the checkpoints in `dir` (those that exist) on the whole validation split.
/// With `earlier` (the folder's last `validation.json`), the figures of a checkpoint it measured
/// from the same checkpoint and samples are kept rather than measured again; the names of those
/// checkpoints come beside the figures.
pub fn validate(
    dir: &Path,
    samples: &Samples,
    earlier: Option<&Validation>,
) -> Result<(Validation, Vec<&'static str>)> {
    let device = Device::flex();
    let (triplets, proposals) = (&samples.triplets, &samples.proposals);
    let mut v = Validation {
        afe_val_samples: triplets.1.len(),
        apn_val_samples: proposals.1.len(),
        ..Validation::default()
    };
    let mut earlier = Earlier {
        earlier: earlier.map(serde_json::to_value).transpose()?,
        samples,
        dir,
        kept: Vec::new(),
    };
    let fraction = |n: usize, of: usize| Some(n as f32 / of.max(1) as f32);
    if earlier.still_to_measure::<AfeModel>(&mut v)? {
        let (model, meta) = checkpoint::load::<AfeModel>(dir, &device)?;
        let objective = Objective::new(&samples.graphs, &meta.inputs, &meta.config);
        let (tally, (own, other)) = classifier_and_additivity(
            &model,
            &objective,
            &samples.graphs,
            &meta.inputs,
            &triplets.1,
            &meta.config,
        )?;
        (v.additivity_cos, v.additivity_baseline) = (Some(own), Some(other));
        let n = triplets.1.len();
        (
            v.afe_val_accuracy,
            v.afe_val_name,
            v.afe_val_object,
            v.afe_val_second,
            v.afe_val_state,
        ) = (
            fraction(tally[0], n),
            fraction(tally[1], n),
            fraction(tally[2], n),
            fraction(tally[3], n),
            fraction(tally[4], n),
        );
        let val: Vec<u32> = triplets.1.iter().map(|t| t.a12).collect();
        v.afe_val_baseline = Some(majority_baseline(triplets.0.iter().map(|t| t.a12), &val));
        // The bank is saved as it is measured, so that planning reads the bank these figures
        // describe (and a bank of an older format is replaced by running `validate` again).
        let bank = training_bank(&model.afe, samples, &meta.inputs, &meta.config);
        bank.save(dir)?;
        let recall = cag_recall(
            &model.afe,
            &cags(&bank, &[BankReading::Edges, BankReading::Means])?,
            samples,
            &meta.inputs,
            &proposals.1,
            &RECALL_AT,
            &meta.config,
        )?;
        let at = |r: usize, k: usize| Some(recall[r][k]);
        (
            v.cag_recall_at_1,
            v.cag_recall_at_5,
            v.cag_recall_at_10,
            v.cag_recall_at_30,
        ) = (at(0, 0), at(0, 1), at(0, 2), at(0, 3));
        (
            v.cag_means_recall_at_1,
            v.cag_means_recall_at_5,
            v.cag_means_recall_at_10,
            v.cag_means_recall_at_30,
        ) = (at(1, 0), at(1, 1), at(1, 2), at(1, 3));
        // The untrained reference on the fixed subsample only: it is a reference, not a result.
        device.seed(meta.config.seed);
        let untrained = Afe::new(&meta.config.model, &device);
        let some = super::train::subsample(
            &triplets.1,
            meta.config.val_subsample.max(1),
            meta.config.seed,
        );
        v.additivity_untrained = Some(
            additivity_cos(
                &untrained,
                &samples.graphs,
                &meta.inputs,
                &some,
                &meta.config,
            )
            .0,
        );
    }
    if let Some(tally) =
        action_tally::<Apn, _>(&mut earlier, &mut v, &device, &proposals.1, &|o, m, b| {
            o.apn(m, b)
        })?
    {
        let n = proposals.1.len();
        (v.apn_val_top1, v.apn_val_top5) = (fraction(tally[0], n), fraction(tally[1], n));
        (
            v.apn_val_name,
            v.apn_val_object,
            v.apn_val_second,
            v.apn_val_state,
        ) = (
            fraction(tally[2], n),
            fraction(tally[3], n),
            fraction(tally[4], n),
            fraction(tally[5], n),
        );
        let val: Vec<u32> = proposals.1.iter().map(|s| s.action).collect();
        v.apn_val_baseline = Some(majority_baseline(
            proposals.0.iter().map(|s| s.action),
            &val,
        ));
    }
    let transitions = &samples.transitions.1;
    // The loss needs a target network; the figures do not, so the model serves as its own.
    if let Some(tally) =
        action_tally::<QNetwork, _>(&mut earlier, &mut v, &device, transitions, &|o, m, b| {
            o.cql(m, m, b)
        })?
    {
        let n = transitions.len();
        (v.cql_val_top1, v.cql_val_top5) = (fraction(tally[0], n), fraction(tally[1], n));
    }
    let steps = &samples.plan_steps.1;
    if let Some(tally) =
        action_tally::<PlanTransformer, _>(&mut earlier, &mut v, &device, steps, &|o, m, b| {
            o.pt(m, b)
        })?
    {
        let n = steps.len();
        (v.pt_val_top1, v.pt_val_top5) = (fraction(tally[0], n), fraction(tally[1], n));
    }
    let segments = segments(&samples.transitions.1, TDMPC2_HORIZON);
    if let Some(tally) =
        action_tally::<TdMpc2, _>(&mut earlier, &mut v, &device, &segments, &|o, m, b| {
            o.tdmpc2(m, m, b)
        })?
    {
        let n = segments.len();
        (v.tdmpc2_val_top1, v.tdmpc2_val_top5) = (fraction(tally[0], n), fraction(tally[1], n));
    }
    let histories = histories(&samples.transitions.1, metadt::STEPS_BEFORE);
    if earlier.still_to_measure::<ContextModel>(&mut v)? {
        let (model, meta) = checkpoint::load::<ContextModel>(dir, &device)?;
        let objective = Objective::new(&samples.graphs, &meta.inputs, &meta.config);
        let (_, tally) = measure(
            &model,
            &histories,
            &meta.config,
            &|m, b| objective.metadt_context(m, b),
            &|o, b| objective.reward_correct(o, b),
        )?;
        v.metadt_reward_accuracy = fraction(tally[0], histories.len());
        let class = |t: &Transition| reward_class(t.reward) as u32;
        let val: Vec<u32> = samples.transitions.1.iter().map(class).collect();
        v.metadt_reward_baseline = Some(majority_baseline(
            samples.transitions_to_every_state.iter().map(class),
            &val,
        ));
    }
    if let Some(tally) =
        action_tally::<MetaDt, _>(&mut earlier, &mut v, &device, &histories, &|o, m, b| {
            o.metadt(m, b)
        })?
    {
        let n = histories.len();
        (v.metadt_val_top1, v.metadt_val_top5) = (fraction(tally[0], n), fraction(tally[1], n));
    }
    anyhow::ensure!(
        v.afe_val_accuracy.is_some()
            || v.apn_val_top1.is_some()
            || v.cql_val_top1.is_some()
            || v.pt_val_top1.is_some()
            || v.tdmpc2_val_top1.is_some()
            || v.metadt_reward_accuracy.is_some(),
        "{}: no checkpoints; run `tal-agent train` first",
        dir.display()
    );
    Ok((v, earlier.kept))
}

/// The action choices ([`APN_TALLY`](super::train::APN_TALLY)) of the folder's checkpoint of an
/// action-scoring network `M` on `rows`, scored by `outputs`; `None` when it was not trained or
/// its figures were kept from the earlier validation.
fn action_tally<M: Checkpointed + Sync, S: Labelled + Sync>(
    earlier: &mut Earlier,
    v: &mut Validation,
    device: &Device,
    rows: &[S],
    outputs: &(impl Fn(&Objective, &M, &[S]) -> (Loss, Tensor<2>) + Sync),
) -> Result<Option<Tally>> {
    if !earlier.still_to_measure::<M>(v)? {
        return Ok(None);
    }
    let (dir, samples) = (earlier.dir, earlier.samples);
    let (model, meta) = checkpoint::load::<M>(dir, device)?;
    let objective = Objective::new(&samples.graphs, &meta.inputs, &meta.config);
    let (_, tally) = measure(
        &model,
        rows,
        &meta.config,
        &|m, b| outputs(&objective, m, b),
        &|o, b| objective.action_correct(o, b),
    )?;
    Ok(Some(tally))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_pass_gives_the_classifier_tally_and_additivity_of_the_separate_passes() {
        use crate::models::encoder::test_support::{houses, small};
        let device = Device::flex();
        device.seed(4);
        let (graphs, stats) = houses(9);
        let config = TrainConfig {
            model: small(),
            batch: 2,
            shards: 2,
            ..TrainConfig::default()
        };
        let executable = tal_vocab::ActionSpace::new().executable().to_vec();
        // More triplets than one batch of the 64 rows × 2 shards, with a short last batch.
        let triplets: Vec<Triplet> = (0..150)
            .map(|k| Triplet {
                s1: (k % 9) as i64,
                a12: executable[(5 * k) % executable.len()],
                s2: ((k + 2) % 9) as i64,
                a23: executable[(11 * k + 1) % executable.len()],
                s3: ((k + 5) % 9) as i64,
            })
            .collect();
        let model = AfeModel::new(&config.model, &device);
        let objective = Objective::new(&graphs, &stats, &config);
        let (_, tally) = measure(
            &model,
            &triplets,
            &config,
            &|m, b| objective.afe(m, b),
            &|o, b| objective.afe_correct(o, b),
        )
        .unwrap();
        let separate = additivity_cos(&model.afe, &graphs, &stats, &triplets, &config);
        let (one_tally, together) =
            classifier_and_additivity(&model, &objective, &graphs, &stats, &triplets, &config)
                .unwrap();
        assert!(
            tally.iter().any(|&t| t > 0),
            "some part right, so that the tallies are worth comparing: {tally:?}"
        );
        assert_eq!(one_tally, tally);
        assert_eq!(together, separate);
        assert!(
            separate.0 > separate.1 && separate.0 <= 1.0 + 1e-6,
            "{separate:?}"
        );
    }

    #[test]
    fn every_figure_belongs_to_exactly_one_checkpoint() {
        let figures = serde_json::to_value(Validation::default()).unwrap();
        for name in figures.as_object().unwrap().keys() {
            if name == "measured" {
                continue;
            }
            let owners: Vec<&str> = FIGURES_OF
                .iter()
                .filter(|(_, prefixes)| prefixes.iter().any(|p| name.starts_with(p)))
                .map(|(model, _)| *model)
                .collect();
            assert_eq!(owners.len(), 1, "{name}: {owners:?}");
        }
        let names = [
            AfeModel::NAME,
            Apn::NAME,
            QNetwork::NAME,
            PlanTransformer::NAME,
            TdMpc2::NAME,
            ContextModel::NAME,
            MetaDt::NAME,
        ];
        let grouped: Vec<&str> = FIGURES_OF.iter().map(|(model, _)| *model).collect();
        assert_eq!(grouped, names, "one group per checkpoint");
    }

    #[test]
    fn the_majority_baseline_counts_the_most_common_training_label() {
        assert_eq!(
            majority_baseline([3, 5, 5, 7].into_iter(), &[5, 5, 3, 9]),
            0.5
        );
        // A tie goes to the smaller id.
        assert_eq!(majority_baseline([8, 2].into_iter(), &[2, 8, 8, 8]), 0.25);
        assert_eq!(majority_baseline(std::iter::empty(), &[1]), 0.0);
    }
}
