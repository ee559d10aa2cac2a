//! The validation figures of a dataset's saved checkpoints, each beside the baseline it has to
//! beat, so that a training run says whether the models learned anything:
//! - the classifier's accuracy (all four parts of a12 right from F12) against always answering
//!   the training split's most common action;
//! - the APN's top-1 accuracy (the executable action with the highest score is the plan's)
//!   against the same majority rule over its own samples;
//! - the additivity fit, the mean cosine of F12 + F23 with F13, against the cosine of F12 + F23
//!   with the F13 of another triplet (random pairs: features that all point the same way score
//!   high on both, so only the difference says the fit is the triplet's own), and beside the
//!   same figure for the untrained AFE.
//!
//! The checkpoints are read from disk, so `tal-agent validate` in a fresh process reproduces
//! the figures `tal-agent train` printed.

use std::collections::HashMap;
use std::path::Path;

use anyhow::Result;
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::checkpoint;
use super::models::{Afe, AfeModel, Apn};
use super::train::{Graphs, Objective, TrainConfig, in_shards, measure};
use crate::samples::{ProposalSample, Triplet};

/// Validation figures; a model without a checkpoint has none.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// Classifier accuracy on the validation triplets' a12, 0..1.
    pub afe_val_accuracy: Option<f32>,
    /// The fraction of validation a12 equal to the training split's most common a12.
    pub afe_val_baseline: Option<f32>,
    /// Mean cosine of F12 + F23 with F13 over the validation triplets.
    pub additivity_cos: Option<f32>,
    /// Mean cosine of F12 + F23 with another validation triplet's F13.
    pub additivity_baseline: Option<f32>,
    /// `additivity_cos` of the untrained AFE (freshly initialised with the run's seed).
    pub additivity_untrained: Option<f32>,
    /// APN top-1 accuracy on the validation samples, 0..1.
    pub apn_val_top1: Option<f32>,
    /// The fraction of validation samples whose action is the training split's most common one.
    pub apn_val_baseline: Option<f32>,
    /// Validation triplets.
    pub afe_val_samples: usize,
    /// Validation APN samples.
    pub apn_val_samples: usize,
}

/// How often the most common training label occurs among the validation labels.
pub fn majority_baseline(train: impl Iterator<Item = u32>, val: &[u32]) -> f32 {
    let mut counts: HashMap<u32, usize> = HashMap::new();
    for a in train {
        *counts.entry(a).or_default() += 1;
    }
    // Ties go to the smallest id, so the baseline does not depend on hash order.
    let Some(top) = counts.iter().max_by(|x, y| x.1.cmp(y.1).then(y.0.cmp(x.0))).map(|x| *x.0) else { return 0.0 };
    val.iter().filter(|&&a| a == top).count() as f32 / val.len().max(1) as f32
}

/// Mean cosine of F12 + F23 with F13 over `triplets`, and with the F13 of the triplet half a
/// part further on (consecutive triplets share states, so the next one is no random partner).
pub fn additivity_cos(afe: &Afe, graphs: &Graphs, triplets: &[Triplet], config: &TrainConfig) -> (f32, f32) {
    let device = afe.devices()[0].clone();
    let (mut own, mut other) = (0.0, 0.0);
    for batch in triplets.chunks(config.batch * config.shards.max(1)) {
        for (a, b) in in_shards(batch, config.shards, |part| {
            let (s1, s2, s3) = (
                graphs.batch(part.iter().map(|t| t.s1), &device),
                graphs.batch(part.iter().map(|t| t.s2), &device),
                graphs.batch(part.iter().map(|t| t.s3), &device),
            );
            let (f12, f23, f13) = afe.triplet(&s1, &s2, &s3);
            let sum12 = f12 + f23;
            let n = part.len();
            let shifted: Vec<i64> = (0..n).map(|k| ((k + n / 2) % n) as i64).collect();
            let f13_other = f13.clone().select(0, Tensor::<1, Int>::from_data(TensorData::new(shifted, [n]), &device));
            (cosine_sum(sum12.clone(), f13), cosine_sum(sum12, f13_other))
        }) {
            own += a;
            other += b;
        }
    }
    let n = triplets.len().max(1) as f32;
    (own / n, other / n)
}

/// The sum over rows of the cosine of `a`'s row with `b`'s.
fn cosine_sum(a: Tensor<2>, b: Tensor<2>) -> f32 {
    let dot = (a.clone() * b.clone()).sum_dim(1);
    let norms = a.powi_scalar(2).sum_dim(1).sqrt() * b.powi_scalar(2).sum_dim(1).sqrt();
    (dot / norms.clamp_min(1e-12)).sum().into_scalar::<f32>()
}

/// The figures of the checkpoints in `dir` (those that exist) on the validation samples.
pub fn validate(
    dir: &Path,
    graphs: &Graphs,
    triplets: (&[Triplet], &[Triplet]),
    proposals: (&[ProposalSample], &[ProposalSample]),
) -> Result<Validation> {
    let device = Device::flex();
    let mut v = Validation { afe_val_samples: triplets.1.len(), apn_val_samples: proposals.1.len(), ..Validation::default() };
    if dir.join("afe.json").exists() {
        let (model, meta) = checkpoint::load::<AfeModel>(dir, &device)?;
        let objective = Objective::new(graphs, &meta.config);
        let (_, right) = measure(&model, triplets.1, &meta.config, &|m, b| objective.afe(m, b), &|o, b| objective.afe_correct(o, b))?;
        v.afe_val_accuracy = Some(right as f32 / triplets.1.len().max(1) as f32);
        let val: Vec<u32> = triplets.1.iter().map(|t| t.a12).collect();
        v.afe_val_baseline = Some(majority_baseline(triplets.0.iter().map(|t| t.a12), &val));
        let (own, other) = additivity_cos(&model.afe, graphs, triplets.1, &meta.config);
        (v.additivity_cos, v.additivity_baseline) = (Some(own), Some(other));
        device.seed(meta.config.seed);
        let untrained = Afe::new(&meta.config.model, &device);
        v.additivity_untrained = Some(additivity_cos(&untrained, graphs, triplets.1, &meta.config).0);
    }
    if dir.join("apn.json").exists() {
        let (model, meta) = checkpoint::load::<Apn>(dir, &device)?;
        let objective = Objective::new(graphs, &meta.config);
        let (_, right) = measure(&model, proposals.1, &meta.config, &|m, b| objective.apn(m, b), &|o, b| objective.apn_correct(o, b))?;
        v.apn_val_top1 = Some(right as f32 / proposals.1.len().max(1) as f32);
        let val: Vec<u32> = proposals.1.iter().map(|s| s.action).collect();
        v.apn_val_baseline = Some(majority_baseline(proposals.0.iter().map(|s| s.action), &val));
    }
    anyhow::ensure!(
        v.afe_val_accuracy.is_some() || v.apn_val_top1.is_some(),
        "{}: no checkpoints; run `tal-agent train` first",
        dir.display()
    );
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_majority_baseline_counts_the_most_common_training_label() {
        assert_eq!(majority_baseline([3, 5, 5, 7].into_iter(), &[5, 5, 3, 9]), 0.5);
        // A tie goes to the smaller id.
        assert_eq!(majority_baseline([8, 2].into_iter(), &[2, 8, 8, 8]), 0.25);
        assert_eq!(majority_baseline(std::iter::empty(), &[1]), 0.0);
    }
}
