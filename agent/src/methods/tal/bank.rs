//! The action-feature bank F_A: one action feature per known action, the mean AFE feature of
//! the training split's edges that executed it (paper §III-C). Built once after the AFE is
//! trained and saved beside its checkpoint (`bank.bin`, with a format version), so that every
//! evaluation of that model uses the same bank.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::harness::dataset::Task;
use crate::harness::files::write_atomic;
use crate::models::afe::Afe;
use crate::models::featurize::NodeStats;
use crate::models::train::{Graphs, in_shards};

/// Bumped whenever the bank's layout changes.
pub const BANK_VERSION: u32 = 2;

/// The bank's file in a seed's model folder.
const BANK_FILE: &str = "bank.bin";

/// F_A, one row per known action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bank {
    /// [`BANK_VERSION`] of the code that wrote it.
    pub format_version: u32,
    /// The known actions, ascending; row k of `features` is `actions[k]`'s.
    pub actions: Vec<u32>,
    /// Numbers per feature.
    pub dim: usize,
    /// Row-major, `actions.len() * dim`.
    pub features: Vec<f32>,
    /// Training edges averaged into each row.
    pub edges: Vec<u32>,
}

impl Bank {
    /// Row `k`.
    pub fn row(&self, k: usize) -> &[f32] {
        &self.features[k * self.dim..(k + 1) * self.dim]
    }

    /// The bank of `afe` over the distinct edges of `tasks`' paths.
    pub fn build(
        afe: &Afe,
        graphs: &Graphs,
        stats: &NodeStats,
        tasks: &[Task],
        batch: usize,
        shards: usize,
    ) -> Bank {
        let mut by_action: BTreeMap<u32, Vec<(i64, i64)>> = BTreeMap::new();
        for t in tasks {
            for i in 0..t.length {
                by_action
                    .entry(t.action_ids[i])
                    .or_default()
                    .push((t.nodes[i], t.nodes[i + 1]));
            }
        }
        for edges in by_action.values_mut() {
            edges.sort_unstable();
            edges.dedup();
        }
        let edges: Vec<(u32, i64, i64)> = by_action
            .iter()
            .flat_map(|(&a, e)| e.iter().map(move |&(f, t)| (a, f, t)))
            .collect();
        let device = afe.devices()[0].clone();
        let mut rows: Vec<f32> = Vec::new();
        for chunk in edges.chunks(batch * shards.max(1)) {
            for part in in_shards(chunk, shards, |part| {
                let from = graphs.batch(part.iter().map(|e| e.1), stats, &device);
                let to = graphs.batch(part.iter().map(|e| e.2), stats, &device);
                afe.forward(&from, &to)
                    .into_data()
                    .try_to_vec::<f32>()
                    .expect("f32 features")
            }) {
                rows.extend(part);
            }
        }
        let dim = if edges.is_empty() {
            0
        } else {
            rows.len() / edges.len()
        };
        let mut features = vec![0f32; by_action.len() * dim];
        let mut counts = vec![0u32; by_action.len()];
        let index: BTreeMap<u32, usize> =
            by_action.keys().enumerate().map(|(k, &a)| (a, k)).collect();
        for (e, &(a, _, _)) in edges.iter().enumerate() {
            let k = index[&a];
            counts[k] += 1;
            for (acc, x) in features[k * dim..(k + 1) * dim]
                .iter_mut()
                .zip(&rows[e * dim..(e + 1) * dim])
            {
                *acc += x;
            }
        }
        for (k, &n) in counts.iter().enumerate() {
            features[k * dim..(k + 1) * dim]
                .iter_mut()
                .for_each(|x| *x /= n as f32);
        }
        Bank {
            format_version: BANK_VERSION,
            actions: by_action.into_keys().collect(),
            dim,
            features,
            edges: counts,
        }
    }

    /// Writes the bank to `dir/bank.bin`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        let bytes = bincode::serde::encode_to_vec(self, bincode::config::standard())?;
        write_atomic(&dir.join(BANK_FILE), &bytes)
    }

    /// Reads `dir/bank.bin`, refusing one of another format.
    pub fn load(dir: &Path) -> Result<Bank> {
        let path = dir.join(BANK_FILE);
        let bytes = std::fs::read(&path).with_context(|| {
            format!(
                "{}: no action-feature bank; run `tal-agent train` first",
                path.display()
            )
        })?;
        let (bank, _): (Bank, usize) = bincode::serde::decode_from_slice(
            &bytes,
            bincode::config::standard(),
        )
        .with_context(|| {
            format!(
                "{}: not an action-feature bank of this format; retrain with `tal-agent train`",
                path.display()
            )
        })?;
        if bank.format_version != BANK_VERSION
            || bank.features.len() != bank.actions.len() * bank.dim
        {
            bail!(
                "{}: bank format {} but this build reads {BANK_VERSION}; retrain with `tal-agent train`",
                path.display(),
                bank.format_version
            );
        }
        Ok(bank)
    }
}
