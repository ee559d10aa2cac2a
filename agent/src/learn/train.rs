//! Training the AFE (with its classifier) and the APN on a dataset's training split, with the
//! validation split measured after every epoch: losses and accuracies go to a CSV file and an
//! SVG plot, and the best epoch's weights (by validation accuracy) are kept as a checkpoint.
//!
//! - AFE loss per batch of triplets: L_cls(a12) + L_cls(a23) + L_f + L_add (or L_cls only);
//!   accuracy: the classifier gets all four parts of a12 right from F12.
//! - APN loss: BCE of the four softmax blocks against the one-hots; accuracy: the executable
//!   action with the highest score (the sum of its four probabilities) is the plan's.
//!
//! A step is data-parallel: the batch is cut into `shards` consecutive parts, each part's loss
//! and gradients are computed on its own thread with its own copy of the model's leaves, and
//! the gradients are summed in part order. burn's CPU backend keeps a step of these small
//! matrices on one core, so two shards use both cores of the machine. The number of shards is
//! part of the configuration, not of the machine, so the same seed gives the same weights
//! anywhere (L_f compares the pairs within a part).

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use burn::optim::{AdamConfig, GradientsAccumulator, GradientsParams};
use burn::prelude::*;
use serde::{Deserialize, Serialize};
use tal_proto::v1 as pb;
use tal_server::scene::ActionSpace;
use tal_server::scene::rng::SceneRng;

use super::checkpoint::{self, Checkpointed};
use super::featurize::{GraphBatch, GraphTensors};
use super::loss::{additivity, bce_on_probabilities, bce_with_logits, feature_cosine};
use super::models::{AfeModel, Apn, ModelConfig};
use super::parts::{PARTS_LEN, one_hot, parts, right_in_every_block, score};
use crate::files::write_atomic;
use crate::kg::KnowledgeGraph;
use crate::samples::{ProposalSample, Triplet};

/// How to train.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// The networks' shapes.
    pub model: ModelConfig,
    /// Passes over the training split.
    pub epochs: usize,
    /// Samples per step.
    pub batch: usize,
    /// Parts of a step computed in parallel (see the module comment).
    pub shards: usize,
    /// Adam's learning rate.
    pub lr: f64,
    /// Seeds initialisation and shuffling.
    pub seed: u64,
    /// ε of the cosine loss.
    pub margin: f32,
    /// Train the AFE with L_cls only (ablation).
    pub cls_only: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig { model: ModelConfig::default(), epochs: 4, batch: 32, shards: 2, lr: 1e-3, seed: 0, margin: 0.1, cls_only: false }
    }
}

/// One epoch's figures.
#[derive(Clone, Debug, Serialize)]
pub struct Epoch {
    /// 1-based.
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f32,
    /// Mean validation loss.
    pub val_loss: f32,
    /// Validation accuracy, 0..1.
    pub val_accuracy: f32,
    /// Wall time of the epoch.
    pub secs: f64,
}

/// The scene graphs training needs, by knowledge-graph node.
pub struct Graphs(HashMap<i64, pb::SceneGraph>);

impl Graphs {
    /// Loads every node in `nodes` from the knowledge graph.
    pub fn load(kg: &KnowledgeGraph, nodes: impl IntoIterator<Item = i64>) -> Result<Graphs> {
        let mut map = HashMap::new();
        for n in nodes {
            if let std::collections::hash_map::Entry::Vacant(e) = map.entry(n) {
                e.insert(kg.graph(n)?);
            }
        }
        Ok(Graphs(map))
    }

    /// The graphs of `nodes`, batched into one disjoint graph on `device`.
    pub fn batch(&self, nodes: impl Iterator<Item = i64>, device: &Device) -> GraphTensors {
        let graphs: Vec<&pb::SceneGraph> = nodes.map(|n| &self.0[&n]).collect();
        GraphBatch::new(graphs).to_tensors(device)
    }
}

/// The concatenated one-hots of `actions`, one row each.
pub fn one_hots(space: &ActionSpace, actions: impl Iterator<Item = u32>, device: &Device) -> Tensor<2> {
    let rows: Vec<f32> = actions.flat_map(|a| one_hot(space, a)).collect();
    let n = rows.len() / PARTS_LEN;
    Tensor::from_data(TensorData::new(rows, [n, PARTS_LEN]), device)
}

fn shuffled(n: usize, rng: &mut SceneRng) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        order.swap(i, rng.below(i + 1));
    }
    order
}

/// Runs `work` on up to `shards` consecutive parts of `items` at once, one thread each, and
/// returns the results in part order.
pub fn in_shards<S: Sync, R: Send>(items: &[S], shards: usize, work: impl Fn(&[S]) -> R + Sync) -> Vec<R> {
    let size = items.len().div_ceil(shards.max(1)).max(1);
    if items.len() <= size {
        return vec![work(items)];
    }
    std::thread::scope(|s| {
        let work = &work;
        let handles: Vec<_> = items.chunks(size).map(|part| s.spawn(move || work(part))).collect();
        handles.into_iter().map(|h| h.join().expect("a training shard panicked")).collect()
    })
}

/// How many rows' four blocks all pick the right class of their action.
fn all_parts_right(space: &ActionSpace, scores: &[f32], actions: impl Iterator<Item = u32>) -> usize {
    actions.enumerate().filter(|&(k, a)| right_in_every_block(&scores[k * PARTS_LEN..(k + 1) * PARTS_LEN], parts(space, a))).count()
}

/// The losses and accuracies of both models over the knowledge graph's states.
pub struct Objective<'a> {
    graphs: &'a Graphs,
    space: ActionSpace,
    /// The APN's candidates with their parts, looked up once.
    executable: Vec<(u32, [usize; 4])>,
    margin: f32,
    cls_only: bool,
}

impl<'a> Objective<'a> {
    /// The objective of `config` over `graphs`.
    pub fn new(graphs: &'a Graphs, config: &TrainConfig) -> Objective<'a> {
        let space = ActionSpace::new();
        let executable = space.executable().iter().map(|&a| (a, parts(&space, a))).collect();
        Objective { graphs, space, executable, margin: config.margin, cls_only: config.cls_only }
    }

    /// The AFE's loss on `batch` and the classifier's logits for each a12.
    pub fn afe(&self, model: &AfeModel, batch: &[Triplet]) -> (Tensor<1>, Tensor<2>) {
        let d = &model.devices()[0];
        let s1 = self.graphs.batch(batch.iter().map(|t| t.s1), d);
        let s2 = self.graphs.batch(batch.iter().map(|t| t.s2), d);
        let s3 = self.graphs.batch(batch.iter().map(|t| t.s3), d);
        let (f12, f23, f13) = model.afe.triplet(&s1, &s2, &s3);
        let logits12 = model.classifier.forward(f12.clone());
        let mut loss = bce_with_logits(logits12.clone(), one_hots(&self.space, batch.iter().map(|t| t.a12), d))
            + bce_with_logits(model.classifier.forward(f23.clone()), one_hots(&self.space, batch.iter().map(|t| t.a23), d));
        if !self.cls_only {
            let labels: Vec<u32> = batch.iter().map(|t| t.a12).chain(batch.iter().map(|t| t.a23)).collect();
            loss = loss + feature_cosine(Tensor::cat(vec![f12.clone(), f23.clone()], 0), &labels, self.margin) + additivity(f12, f23, f13);
        }
        (loss, logits12)
    }

    /// Triplets of `batch` whose a12 the classifier gets right in all four parts.
    pub fn afe_correct(&self, logits: &[f32], batch: &[Triplet]) -> usize {
        all_parts_right(&self.space, logits, batch.iter().map(|t| t.a12))
    }

    /// The APN's loss on `batch` and its four blocks' probabilities.
    pub fn apn(&self, model: &Apn, batch: &[ProposalSample]) -> (Tensor<1>, Tensor<2>) {
        let d = &model.devices()[0];
        let p = model.forward(&self.graphs.batch(batch.iter().map(|s| s.current), d), &self.graphs.batch(batch.iter().map(|s| s.goal), d));
        (bce_on_probabilities(p.clone(), one_hots(&self.space, batch.iter().map(|s| s.action), d)), p)
    }

    /// Samples of `batch` whose action is the executable action with the highest APN score.
    pub fn apn_correct(&self, p: &[f32], batch: &[ProposalSample]) -> usize {
        batch.iter().enumerate().filter(|&(k, s)| self.apn_pick(&p[k * PARTS_LEN..(k + 1) * PARTS_LEN]) == Some(s.action)).count()
    }

    /// The executable action with the highest score in one row of APN probabilities.
    pub fn apn_pick(&self, row: &[f32]) -> Option<u32> {
        self.executable.iter().max_by(|x, y| score(row, x.1).total_cmp(&score(row, y.1))).map(|x| x.0)
    }
}

/// The loss and gradients of `model` on `batch`, computed in `shards` parts at once.
pub fn gradients<M: Module + Sync, S: Sync>(
    model: &M,
    batch: &[S],
    shards: usize,
    loss: &(impl Fn(&M, &[S]) -> Tensor<1> + Sync),
) -> (f32, GradientsParams) {
    let device = model.devices()[0].clone();
    let parts = in_shards(batch, shards, |part| {
        // Own leaves (same parameter ids), so the parts' graphs are independent.
        let copy = model.clone().fork(&device);
        let l = loss(&copy, part).mul_scalar(part.len() as f32 / batch.len() as f32);
        let value = l.clone().into_scalar::<f32>();
        (value, GradientsParams::from_grads(l.backward(), &copy))
    });
    let mut sum = GradientsAccumulator::new();
    let mut total = 0.0;
    for (value, grads) in parts {
        total += value;
        sum.accumulate(model, grads);
    }
    (total, sum.grads())
}

/// The mean loss and the number right of a model without autodiff over `samples`.
pub fn measure<M: Module + Sync, S: Sync>(
    model: &M,
    samples: &[S],
    config: &TrainConfig,
    loss: &(impl Fn(&M, &[S]) -> (Tensor<1>, Tensor<2>) + Sync),
    correct: &(impl Fn(&[f32], &[S]) -> usize + Sync),
) -> Result<(f32, usize)> {
    let (mut total, mut right) = (0.0, 0);
    for batch in samples.chunks(config.batch * config.shards.max(1)) {
        for r in in_shards(batch, config.shards, |part| -> Result<(f32, usize)> {
            let (l, out) = loss(model, part);
            let out = out.into_data().try_to_vec::<f32>().map_err(|e| anyhow!("{e:?}"))?;
            Ok((l.into_scalar::<f32>() * part.len() as f32, correct(&out, part)))
        }) {
            let (l, n) = r?;
            total += l;
            right += n;
        }
    }
    Ok((total / samples.len().max(1) as f32, right))
}

struct Run<'a> {
    config: &'a TrainConfig,
    dir: PathBuf,
}

impl Run<'_> {
    /// The shared epoch loop: train on `train`, measure `val`, keep the best weights.
    fn fit<M: Checkpointed + Sync, S: Clone + Sync>(
        &self,
        mut model: M,
        (train, val): (&[S], &[S]),
        loss: impl Fn(&M, &[S]) -> (Tensor<1>, Tensor<2>) + Sync,
        correct: impl Fn(&[f32], &[S]) -> usize + Sync,
        mut progress: impl FnMut(&str, usize, usize),
    ) -> Result<Vec<Epoch>> {
        let name = M::NAME;
        anyhow::ensure!(!train.is_empty() && !val.is_empty(), "{name}: the training and validation splits must both have samples");
        let mut optim = AdamConfig::new().init();
        let mut rng = SceneRng::new(self.config.seed ^ 0x7EA1);
        let mut history: Vec<Epoch> = Vec::new();
        let loss_only = |m: &M, b: &[S]| loss(m, b).0;
        for epoch in 1..=self.config.epochs {
            let started = Instant::now();
            let order = shuffled(train.len(), &mut rng);
            let (mut total, mut steps, mut done) = (0.0, 0, 0);
            for chunk in order.chunks(self.config.batch) {
                let batch: Vec<S> = chunk.iter().map(|&i| train[i].clone()).collect();
                let (l, grads) = gradients(&model, &batch, self.config.shards, &loss_only);
                model = optim.step(self.config.lr, model, grads);
                total += l;
                steps += 1;
                done += batch.len();
                progress(name, epoch, done);
            }
            let eval = model.valid();
            let (val_loss, right) = measure(&eval, val, self.config, &loss, &correct)?;
            let record = Epoch {
                epoch,
                train_loss: total / steps.max(1) as f32,
                val_loss,
                val_accuracy: right as f32 / val.len() as f32,
                secs: started.elapsed().as_secs_f64(),
            };
            tracing::info!(model = name, ?record, "epoch");
            let best = history.iter().all(|h| record.val_accuracy > h.val_accuracy);
            history.push(record);
            if best {
                checkpoint::save(&self.dir, &eval, epoch, history[epoch - 1].val_accuracy, self.config)?;
            }
            self.save_history(name, &history)?;
        }
        Ok(history)
    }

    fn save_history(&self, name: &str, history: &[Epoch]) -> Result<()> {
        let mut csv = Vec::new();
        writeln!(csv, "epoch,train_loss,val_loss,val_accuracy,secs")?;
        for e in history {
            writeln!(csv, "{},{},{},{},{:.2}", e.epoch, e.train_loss, e.val_loss, e.val_accuracy, e.secs)?;
        }
        write_atomic(&self.dir.join(format!("{name}_history.csv")), &csv)?;
        crate::plot::curves(&self.dir.join(format!("{name}_history.svg")), &format!("{name}: losses and validation accuracy"), history)
    }
}

/// What to train.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Which {
    /// The AFE and its classifier.
    Afe,
    /// The APN.
    Apn,
    /// Both.
    All,
}

/// The training device: burn's CPU backend with autodiff, seeded.
pub fn training_device(seed: u64) -> Device {
    let device = Device::flex().autodiff();
    device.seed(seed);
    device
}

/// Trains the chosen models into `dir`; returns each one's epochs.
pub fn train(
    which: Which,
    graphs: &Graphs,
    triplets: (&[Triplet], &[Triplet]),
    proposals: (&[ProposalSample], &[ProposalSample]),
    config: &TrainConfig,
    dir: &Path,
    mut progress: impl FnMut(&str, usize, usize),
) -> Result<Vec<(String, Vec<Epoch>)>> {
    anyhow::ensure!(config.epochs > 0 && config.batch > 1 && config.shards > 0, "epochs and shards must be at least 1, batch at least 2");
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let device = training_device(config.seed);
    let objective = Objective::new(graphs, config);
    let run = Run { config, dir: dir.to_path_buf() };
    let mut out = Vec::new();
    // Each model is initialised from its own seeding, so training one alone gives the same
    // weights as training both.
    if which != Which::Apn {
        device.seed(config.seed);
        let model = AfeModel::new(&config.model, &device);
        let history = run.fit(model, triplets, |m, b| objective.afe(m, b), |o, b| objective.afe_correct(o, b), &mut progress)?;
        out.push(("afe".to_string(), history));
    }
    if which != Which::Afe {
        device.seed(config.seed ^ 0xA9_17);
        let model = Apn::new(&config.model, &device);
        let history = run.fit(model, proposals, |m, b| objective.apn(m, b), |o, b| objective.apn_correct(o, b), &mut progress)?;
        out.push(("apn".to_string(), history));
    }
    Ok(out)
}
