//! The action-feature bank F_A: the AFE feature of every distinct edge of the training split's
//! paths, with the action it executed (paper §III-C takes one row per action, their mean:
//! [`Bank::means`]; `cag.rs` says why we keep the edges). Built once after the AFE is trained
//! and saved beside its checkpoint (`bank.bin`, with a format version), so that every
//! evaluation of that model uses the same bank.

use std::collections::BTreeSet;
use std::path::Path;

use anyhow::{Context, Result, bail};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::harness::dataset::Task;
use crate::harness::files::write_atomic;
use crate::models::afe::Afe;
use crate::models::featurize::NodeStats;
use crate::models::train::{Graphs, in_shards};

/// Bumped whenever the bank's layout changes (3: one row per edge, no longer per action).
pub const BANK_VERSION: u32 = 3;

/// The bank's file in a seed's model folder.
const BANK_FILE: &str = "bank.bin";

/// F_A, one row per distinct training edge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bank {
    /// [`BANK_VERSION`] of the code that wrote it.
    pub format_version: u32,
    /// Each row's action, ascending: an action's rows are side by side.
    pub actions: Vec<u32>,
    /// Numbers per feature.
    pub dim: usize,
    /// Row-major, `actions.len() * dim`.
    pub features: Vec<f32>,
}

impl Bank {
    /// Row `k`.
    pub fn row(&self, k: usize) -> &[f32] {
        &self.features[k * self.dim..(k + 1) * self.dim]
    }

    /// The bank of `afe` over the distinct edges of `tasks`' paths, ordered by (action, from,
    /// to).
    pub fn build(
        afe: &Afe,
        graphs: &Graphs,
        stats: &NodeStats,
        tasks: &[Task],
        batch: usize,
        shards: usize,
    ) -> Bank {
        let edges: BTreeSet<(u32, i64, i64)> = tasks
            .iter()
            .flat_map(|t| (0..t.length).map(|i| (t.action_ids[i], t.nodes[i], t.nodes[i + 1])))
            .collect();
        let edges: Vec<(u32, i64, i64)> = edges.into_iter().collect();
        let device = afe.devices()[0].clone();
        let mut features: Vec<f32> = Vec::new();
        for chunk in edges.chunks(batch * shards.max(1)) {
            for part in in_shards(chunk, shards, |part| {
                let from = graphs.batch(part.iter().map(|e| e.1), stats, &device);
                let to = graphs.batch(part.iter().map(|e| e.2), stats, &device);
                afe.forward(&from, &to)
                    .into_data()
                    .try_to_vec::<f32>()
                    .expect("f32 features")
            }) {
                features.extend(part);
            }
        }
        let dim = if edges.is_empty() {
            0
        } else {
            features.len() / edges.len()
        };
        Bank {
            format_version: BANK_VERSION,
            actions: edges.iter().map(|e| e.0).collect(),
            dim,
            features,
        }
    }

    /// The paper's F_A: one row per action, the mean of its rows.
    pub fn means(&self) -> Bank {
        let mut actions: Vec<u32> = Vec::new();
        let mut features: Vec<f32> = Vec::new();
        let mut counts: Vec<u32> = Vec::new();
        for (k, &a) in self.actions.iter().enumerate() {
            if actions.last() != Some(&a) {
                actions.push(a);
                counts.push(0);
                features.extend(std::iter::repeat_n(0.0, self.dim));
            }
            *counts.last_mut().expect("pushed above") += 1;
            let start = features.len() - self.dim;
            for (acc, x) in features[start..].iter_mut().zip(self.row(k)) {
                *acc += x;
            }
        }
        for (row, &n) in features.chunks_mut(self.dim.max(1)).zip(&counts) {
            row.iter_mut().for_each(|x| *x /= n as f32);
        }
        Bank {
            format_version: self.format_version,
            actions,
            dim: self.dim,
            features,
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
                "{}: not an action-feature bank of this format; build it again from the saved AFE with `tal-agent validate` (the same --run, --dataset and --seed, and --cls-only or --mlp for those models)",
                path.display()
            )
        })?;
        if bank.format_version != BANK_VERSION
            || bank.features.len() != bank.actions.len() * bank.dim
        {
            bail!(
                "{}: bank format {} but this build reads {BANK_VERSION}; build it again from the saved AFE with `tal-agent validate` (the same --run, --dataset and --seed, and --cls-only or --mlp for those models)",
                path.display(),
                bank.format_version
            );
        }
        Ok(bank)
    }
}
