//! Training the AFE (with its classifier) and the APN on a dataset's training split, with the
//! validation split measured after every epoch: losses and accuracies go to a CSV file and an
//! SVG plot, and the best epoch's weights (by validation accuracy) are kept as a burnpack file
//! beside a JSON description, both written atomically.
//!
//! - AFE loss per batch of triplets: L_cls(a12) + L_cls(a23) + L_f + L_add (or L_cls only);
//!   accuracy: the classifier gets all four parts of a12 right from F12.
//! - APN loss: BCE of the four softmax blocks against the one-hots; accuracy: the executable
//!   action with the highest score (the sum of its four probabilities) is the plan's.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use tal_proto::v1 as pb;
use tal_server::scene::ActionSpace;
use tal_server::scene::rng::SceneRng;

use super::featurize::{GraphBatch, GraphTensors};
use super::loss::{additivity, bce_on_probabilities, bce_with_logits, feature_cosine};
use super::models::{Afe, Apn, Classifier, ModelConfig};
use super::parts::{PARTS_LEN, one_hot, parts, right_in_every_block, score};
use crate::files::{write_atomic, write_atomic_with};
use crate::kg::KnowledgeGraph;
use crate::samples::{ProposalSample, Triplet};

/// Bumped whenever the checkpoint layout or the models change.
pub const CHECKPOINT_VERSION: u32 = 1;

/// How to train.
#[derive(Clone, Debug)]
pub struct TrainConfig {
    /// The networks' shapes.
    pub model: ModelConfig,
    /// Passes over the training split.
    pub epochs: usize,
    /// Samples per step.
    pub batch: usize,
    /// Adam's learning rate.
    pub lr: f64,
    /// Seeds initialisation and shuffling.
    pub seed: u64,
    /// ε of the cosine loss.
    pub margin: f32,
    /// Train the AFE with L_cls only (ablation).
    pub cls_only: bool,
}

/// One epoch's figures.
#[derive(Clone, Debug, serde::Serialize)]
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

    fn batch(&self, nodes: impl Iterator<Item = i64>, device: &Device) -> GraphTensors {
        let graphs: Vec<&pb::SceneGraph> = nodes.map(|n| &self.0[&n]).collect();
        GraphBatch::new(graphs).to_tensors(device)
    }
}

fn one_hots(space: &ActionSpace, actions: impl Iterator<Item = u32>, device: &Device) -> Tensor<2> {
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

/// How many rows' four blocks all pick the right class of their action.
fn all_parts_right(space: &ActionSpace, scores: &[f32], actions: &[u32]) -> usize {
    actions.iter().enumerate().filter(|&(k, &a)| right_in_every_block(&scores[k * PARTS_LEN..(k + 1) * PARTS_LEN], parts(space, a))).count()
}

/// The AFE and its classifier, trained together.
#[derive(Module, Debug)]
pub struct AfeModel {
    /// The feature extractor.
    pub afe: Afe,
    /// Its training head.
    pub classifier: Classifier,
}

struct Run<'a> {
    graphs: &'a Graphs,
    space: ActionSpace,
    config: &'a TrainConfig,
    device: Device,
    dir: PathBuf,
}

impl Run<'_> {
    fn afe_loss(&self, model: &AfeModel, batch: &[Triplet]) -> (Tensor<1>, Tensor<2>) {
        let d = &self.device;
        let s1 = self.graphs.batch(batch.iter().map(|t| t.s1), d);
        let s2 = self.graphs.batch(batch.iter().map(|t| t.s2), d);
        let s3 = self.graphs.batch(batch.iter().map(|t| t.s3), d);
        let (from1, from2) = (model.afe.encode_from(&s1), model.afe.encode_from(&s2));
        let (to2, to3) = (model.afe.encode_to(&s2), model.afe.encode_to(&s3));
        let f12 = model.afe.features(from1.clone(), to2);
        let f23 = model.afe.features(from2, to3.clone());
        let logits12 = model.classifier.forward(f12.clone());
        let mut loss = bce_with_logits(logits12.clone(), one_hots(&self.space, batch.iter().map(|t| t.a12), d))
            + bce_with_logits(model.classifier.forward(f23.clone()), one_hots(&self.space, batch.iter().map(|t| t.a23), d));
        if !self.config.cls_only {
            let labels: Vec<u32> = batch.iter().map(|t| t.a12).chain(batch.iter().map(|t| t.a23)).collect();
            let f13 = model.afe.features(from1, to3);
            loss = loss
                + feature_cosine(Tensor::cat(vec![f12.clone(), f23.clone()], 0), &labels, self.config.margin)
                + additivity(f12, f23, f13);
        }
        (loss, logits12)
    }

    fn apn_loss(&self, model: &Apn, batch: &[ProposalSample]) -> (Tensor<1>, Tensor<2>) {
        let d = &self.device;
        let p = model.forward(&self.graphs.batch(batch.iter().map(|s| s.current), d), &self.graphs.batch(batch.iter().map(|s| s.goal), d));
        (bce_on_probabilities(p.clone(), one_hots(&self.space, batch.iter().map(|s| s.action), d)), p)
    }

    /// The shared epoch loop: train on `train`, measure `val`, keep the best weights.
    fn fit<M: Module + Clone, S: Clone>(
        &self,
        name: &str,
        mut model: M,
        (train, val): (&[S], &[S]),
        loss: impl Fn(&M, &[S]) -> (Tensor<1>, Tensor<2>),
        correct: impl Fn(&[f32], &[S]) -> usize,
        mut progress: impl FnMut(&str, usize, usize),
    ) -> Result<Vec<Epoch>> {
        anyhow::ensure!(!train.is_empty() && !val.is_empty(), "{name}: the training and validation splits must both have samples");
        let mut optim = AdamConfig::new().init();
        let mut rng = SceneRng::new(self.config.seed ^ 0x7EA1);
        let mut history: Vec<Epoch> = Vec::new();
        for epoch in 1..=self.config.epochs {
            let started = Instant::now();
            let order = shuffled(train.len(), &mut rng);
            let (mut total, mut steps) = (0.0, 0);
            for chunk in order.chunks(self.config.batch) {
                let batch: Vec<S> = chunk.iter().map(|&i| train[i].clone()).collect();
                let (l, _) = loss(&model, &batch);
                total += l.clone().into_scalar::<f32>();
                steps += 1;
                let grads = GradientsParams::from_grads(l.backward(), &model);
                model = optim.step(self.config.lr, model, grads);
                progress(name, epoch, steps * self.config.batch);
            }
            let eval = model.clone().valid();
            let (mut val_total, mut val_steps, mut right) = (0.0, 0, 0);
            for batch in val.chunks(self.config.batch) {
                let (l, out) = loss(&eval, batch);
                val_total += l.into_scalar::<f32>();
                val_steps += 1;
                right += correct(&out.into_data().try_to_vec::<f32>().map_err(|e| anyhow!("{e:?}"))?, batch);
            }
            let record = Epoch {
                epoch,
                train_loss: total / steps.max(1) as f32,
                val_loss: val_total / val_steps.max(1) as f32,
                val_accuracy: right as f32 / val.len() as f32,
                secs: started.elapsed().as_secs_f64(),
            };
            tracing::info!(model = name, ?record, "epoch");
            let best = history.iter().all(|h| record.val_accuracy > h.val_accuracy);
            history.push(record);
            if best {
                self.checkpoint(name, &eval, history.last().expect("just pushed"))?;
            }
            self.save_history(name, &history)?;
        }
        Ok(history)
    }

    fn checkpoint<M: Module + Clone>(&self, name: &str, model: &M, epoch: &Epoch) -> Result<()> {
        let path = self.dir.join(format!("{name}.bpk"));
        write_atomic_with(&path, |tmp| model.clone().save_file(tmp).map_err(|e| anyhow!("saving {}: {e:?}", path.display())))?;
        let meta = serde_json::json!({
            "format_version": CHECKPOINT_VERSION,
            "model": name,
            "epoch": epoch.epoch,
            "val_accuracy": epoch.val_accuracy,
            "config": format!("{:?}", self.config),
        });
        write_atomic(&self.dir.join(format!("{name}.json")), serde_json::to_string_pretty(&meta)?.as_bytes())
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
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let device = Device::flex().autodiff();
    device.seed(config.seed);
    let run = Run { graphs, space: ActionSpace::new(), config, device: device.clone(), dir: dir.to_path_buf() };
    let mut out = Vec::new();
    if which != Which::Apn {
        let model = AfeModel { afe: Afe::new(&config.model, &device), classifier: Classifier::new(&config.model, &device) };
        let correct =
            |scores: &[f32], batch: &[Triplet]| all_parts_right(&run.space, scores, &batch.iter().map(|t| t.a12).collect::<Vec<_>>());
        out.push(("afe".to_string(), run.fit("afe", model, triplets, |m, b| run.afe_loss(m, b), correct, &mut progress)?));
    }
    if which != Which::Afe {
        // The APN's pick is the executable action with the highest summed probability; the
        // actions' parts are looked up once, not per sample.
        let executable: Vec<(u32, [usize; 4])> = run.space.executable().iter().map(|&a| (a, parts(&run.space, a))).collect();
        let correct = |p: &[f32], batch: &[ProposalSample]| {
            batch
                .iter()
                .enumerate()
                .filter(|&(k, s)| {
                    let row = &p[k * PARTS_LEN..(k + 1) * PARTS_LEN];
                    executable.iter().max_by(|x, y| score(row, x.1).total_cmp(&score(row, y.1))).map(|x| x.0) == Some(s.action)
                })
                .count()
        };
        let model = Apn::new(&config.model, &device);
        out.push(("apn".to_string(), run.fit("apn", model, proposals, |m, b| run.apn_loss(m, b), correct, &mut progress)?));
    }
    Ok(out)
}
