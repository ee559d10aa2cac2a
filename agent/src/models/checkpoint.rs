//! Checkpoints: a model's weights as a burnpack file (`NAME.bpk`) beside a JSON description
//! (`NAME.json`) of the format version, the model, the configuration that built it, the
//! node-feature statistics its inputs are standardised with, the output layout the code had,
//! and the SHA-256 of the weights. Each file is written atomically, the weights first; the
//! digest binds the pair, so a save cut off between the two renames is refused on load rather
//! than read as new weights under an old description. Loading rebuilds the model from the
//! saved configuration and refuses, with an error saying what to do, a checkpoint written by a
//! different format version, for another model, or for another action layout.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::afe::AfeModel;
use super::apn::Apn;
use super::cql::QNetwork;
use super::encoder::ModelConfig;
use super::featurize::{NAMES, NODE_FEATURES, NodeStats};
use super::metadt::{ContextModel, MetaDt};
use super::numerics::Numerics;
use super::parts::PARTS_LEN;
use super::pt::PlanTransformer;
use super::tdmpc2::TdMpc2;
use super::train_config::TrainConfig;
use crate::harness::files::{write_atomic, write_atomic_with};

/// Bumped whenever the checkpoint layout or the models' structure changes.
pub const FORMAT_VERSION: u32 = 3;

/// The JSON beside a checkpoint's weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// [`FORMAT_VERSION`] of the code that wrote it.
    pub format_version: u32,
    /// `afe`, `apn`, `cql`, `pt`, `tdmpc2`, `metadt_context` or `metadt`.
    pub model: String,
    /// The epoch (1-based) whose weights these are.
    pub epoch: usize,
    /// What the epoch was chosen by (`cag_recall_at_10` for the AFE, `top1` for the APN).
    pub selected_by: String,
    /// That figure on the validation subsample, 0..1.
    pub selection: f32,
    /// How the model was trained (its shapes are `config.model`).
    pub config: TrainConfig,
    /// The statistics its node features are standardised with (the training split's).
    pub inputs: NodeStats,
    /// The action layout and node features of the code that wrote it.
    pub layout: Layout,
    /// SHA-256 of `NAME.bpk`, hex (absent in checkpoints written before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights_sha256: Option<String>,
    /// How the training machine's tensor arithmetic rounded (absent before it was recorded):
    /// the same seeds give these weights again only where it rounds alike.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub numerics: Option<Numerics>,
}

fn sha256_of(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(sha256_hex(&[&bytes]))
}

/// SHA-256 of `parts` one after another, hex.
pub fn sha256_hex(parts: &[&[u8]]) -> String {
    use sha2::Digest;
    let mut hash = sha2::Sha256::new();
    for part in parts {
        hash.update(part);
    }
    hash.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// What the models' inputs and outputs look like, beyond their configured sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Layout {
    /// Width of the four concatenated one-hot blocks.
    pub parts_len: usize,
    /// Node names the embedding knows.
    pub names: usize,
    /// Numbers per node besides its name.
    pub node_features: usize,
}

impl Layout {
    /// This build's layout.
    pub fn current() -> Layout {
        Layout {
            parts_len: PARTS_LEN,
            names: NAMES,
            node_features: NODE_FEATURES,
        }
    }
}

/// A model that has a checkpoint name and can be rebuilt from a [`ModelConfig`].
pub trait Checkpointed: Module + Sized {
    /// The file stem: `afe`, `apn`, `cql` or `pt`.
    const NAME: &'static str;
    /// The validation figure its best epoch is chosen by.
    const SELECTED_BY: &'static str;
    /// A freshly initialised model of this shape.
    fn build(config: &ModelConfig, device: &Device) -> Self;
}

impl Checkpointed for AfeModel {
    const NAME: &'static str = "afe";
    const SELECTED_BY: &'static str = "cag_recall_at_10";
    fn build(config: &ModelConfig, device: &Device) -> Self {
        AfeModel::new(config, device)
    }
}

impl Checkpointed for Apn {
    const NAME: &'static str = "apn";
    const SELECTED_BY: &'static str = "top1";
    fn build(config: &ModelConfig, device: &Device) -> Self {
        Apn::new(config, device)
    }
}

impl Checkpointed for QNetwork {
    const NAME: &'static str = "cql";
    const SELECTED_BY: &'static str = "top1";
    fn build(config: &ModelConfig, device: &Device) -> Self {
        QNetwork::new(config, device)
    }
}

impl Checkpointed for PlanTransformer {
    const NAME: &'static str = "pt";
    const SELECTED_BY: &'static str = "top1";
    fn build(config: &ModelConfig, device: &Device) -> Self {
        PlanTransformer::new(config, device)
    }
}

impl Checkpointed for TdMpc2 {
    const NAME: &'static str = "tdmpc2";
    const SELECTED_BY: &'static str = "top1";
    fn build(config: &ModelConfig, device: &Device) -> Self {
        TdMpc2::new(config, device)
    }
}

impl Checkpointed for ContextModel {
    const NAME: &'static str = "metadt_context";
    const SELECTED_BY: &'static str = "reward_accuracy";
    fn build(config: &ModelConfig, device: &Device) -> Self {
        ContextModel::new(config, device)
    }
}

impl Checkpointed for MetaDt {
    const NAME: &'static str = "metadt";
    const SELECTED_BY: &'static str = "top1";
    /// Its context model and target return come from the saved weights.
    fn build(config: &ModelConfig, device: &Device) -> Self {
        MetaDt::new(config, ContextModel::new(config, device), 1.0, device)
    }
}

/// Writes `model` and its description into `dir`.
pub fn save<M: Checkpointed>(
    dir: &Path,
    model: &M,
    epoch: usize,
    selection: f32,
    config: &TrainConfig,
    inputs: &NodeStats,
) -> Result<()> {
    let weights = weights_path::<M>(dir);
    write_atomic_with(&weights, |tmp| {
        model
            .clone()
            .save_file(tmp)
            .map_err(|e| anyhow!("saving {}: {e:?}", weights.display()))
    })?;
    let meta = CheckpointMeta {
        format_version: FORMAT_VERSION,
        model: M::NAME.to_string(),
        epoch,
        selected_by: M::SELECTED_BY.to_string(),
        selection,
        config: config.clone(),
        inputs: inputs.clone(),
        layout: Layout::current(),
        weights_sha256: Some(sha256_of(&weights)?),
        numerics: Some(Numerics::this_machine().clone()),
    };
    write_atomic(
        &meta_path::<M>(dir),
        serde_json::to_string_pretty(&meta)?.as_bytes(),
    )
}

/// Where `dir`'s checkpoint of `M` keeps its description (`NAME.json`).
pub fn meta_path<M: Checkpointed>(dir: &Path) -> std::path::PathBuf {
    dir.join(format!("{}.json", M::NAME))
}

/// Where `dir`'s checkpoint of `M` keeps its weights (`NAME.bpk`).
fn weights_path<M: Checkpointed>(dir: &Path) -> std::path::PathBuf {
    dir.join(format!("{}.bpk", M::NAME))
}

/// Whether `dir` holds a checkpoint of `M`.
pub fn exists<M: Checkpointed>(dir: &Path) -> bool {
    meta_path::<M>(dir).exists()
}

/// Reads the description of `dir`'s checkpoint of `M`, refusing one this code cannot load.
pub fn meta<M: Checkpointed>(dir: &Path) -> Result<CheckpointMeta> {
    let path = meta_path::<M>(dir);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: no {} checkpoint; run `tal-agent train` first",
            path.display(),
            M::NAME
        )
    })?;
    let value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let version = value.get("format_version").and_then(|v| v.as_u64());
    if version != Some(FORMAT_VERSION as u64) {
        bail!(
            "{}: checkpoint format {} but this build reads format {FORMAT_VERSION}; retrain with `tal-agent train`",
            path.display(),
            version.map_or("unknown".to_string(), |v| v.to_string())
        );
    }
    let meta: CheckpointMeta = serde_json::from_value(value)
        .with_context(|| format!("{}: not a checkpoint description", path.display()))?;
    if meta.model != M::NAME {
        bail!(
            "{}: describes the {} model, not the {}",
            path.display(),
            meta.model,
            M::NAME
        );
    }
    if meta.layout != Layout::current() {
        bail!(
            "{}: written for {:?} but this build has {:?} (the scene's actions or objects changed); retrain with `tal-agent train`",
            path.display(),
            meta.layout,
            Layout::current()
        );
    }
    if !meta.inputs.fits() {
        bail!(
            "{}: its node-feature statistics do not fit this build's node features; retrain with `tal-agent train`",
            path.display()
        );
    }
    Ok(meta)
}

/// Whether `dir`'s weights of `M` are the ones `meta` was written with (taken as true for a
/// description written before the digest was kept).
pub fn weights_match<M: Checkpointed>(dir: &Path, meta: &CheckpointMeta) -> Result<bool> {
    Ok(match &meta.weights_sha256 {
        Some(expected) => sha256_of(&weights_path::<M>(dir))? == *expected,
        None => true,
    })
}

/// Loads `dir`'s checkpoint of `M` onto `device`: the model rebuilt from its saved
/// configuration, with the saved weights.
pub fn load<M: Checkpointed>(dir: &Path, device: &Device) -> Result<(M, CheckpointMeta)> {
    let meta = meta::<M>(dir)?;
    let weights = weights_path::<M>(dir);
    anyhow::ensure!(
        weights.is_file(),
        "{}: missing; run `tal-agent train` again",
        weights.display()
    );
    if !weights_match::<M>(dir, &meta)? {
        bail!(
            "{}: not the weights its description {} was written with (a save was cut off, or the file was changed); run `tal-agent train` again",
            weights.display(),
            meta_path::<M>(dir).display()
        );
    }
    let model = M::build(&meta.config.model, device)
        .try_load_file(&weights)
        .map_err(|e| {
            anyhow!(
                "{}: does not match its description ({e:?}); run `tal-agent train` again",
                weights.display()
            )
        })?;
    warn_if_trained_elsewhere(&meta, &weights);
    Ok((model, meta))
}

/// Says once per process, as a warning, that a loaded checkpoint was trained on a machine
/// whose arithmetic rounds otherwise (its figures then do not come out here exactly).
fn warn_if_trained_elsewhere(meta: &CheckpointMeta, weights: &Path) {
    static SAID: std::sync::Once = std::sync::Once::new();
    let Some(recorded) = &meta.numerics else {
        return;
    };
    if let Some(sentence) = Numerics::differs(recorded, &weights.display().to_string()) {
        SAID.call_once(|| tracing::warn!("{sentence}"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::featurize::GraphBatch;
    use crate::models::gnn::EncoderConfig;
    use tal_proto::v1 as pb;

    fn config() -> TrainConfig {
        TrainConfig {
            model: ModelConfig {
                encoder: EncoderConfig {
                    hidden: 16,
                    ..EncoderConfig::default()
                },
                node_dim: 4,
                up: vec![32],
                relu_up: false,
                feature: 48,
                down: vec![24],
                proposal: vec![16],
                head_hidden: 8,
                ..ModelConfig::default()
            },
            ..TrainConfig::default()
        }
    }

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("tal-checkpoint-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_saved_model_loads_with_the_same_outputs() {
        let device = Device::flex();
        device.seed(9);
        let d = dir("same");
        let apn = Apn::new(&config().model, &device);
        let mut stats = NodeStats::identity();
        stats.mean[30] = 1.5;
        stats.std[30] = 2.5;
        save(&d, &apn, 3, 0.5, &config(), &stats).unwrap();
        let (loaded, meta) = load::<Apn>(&d, &device).unwrap();
        assert_eq!(
            (
                meta.epoch,
                meta.config.model.clone(),
                meta.selected_by.as_str()
            ),
            (3, config().model, "top1")
        );
        assert_eq!(
            meta.inputs, stats,
            "the standardisation is saved and read back"
        );
        let g: pb::SceneGraph = tal_server::service::convert::graph_to_proto(
            &tal_server::scene::Scene::new(2).observe(),
        );
        let h: pb::SceneGraph = tal_server::service::convert::graph_to_proto(
            &tal_server::scene::Scene::new(3).observe(),
        );
        let (a, b) = (
            GraphBatch::tensors([&g], &meta.inputs, &device),
            GraphBatch::tensors([&h], &meta.inputs, &device),
        );
        let before = apn.forward(&a, &b).into_data().try_to_vec::<f32>().unwrap();
        let after = loaded
            .forward(&a, &b)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!(before, after);
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn mismatched_checkpoints_are_refused_with_what_to_do() {
        let device = Device::flex();
        let d = dir("refused");
        let err = load::<Apn>(&d, &device).unwrap_err().to_string();
        assert!(err.contains("run `tal-agent train` first"), "{err}");
        save(
            &d,
            &Apn::new(&config().model, &device),
            1,
            0.1,
            &config(),
            &NodeStats::identity(),
        )
        .unwrap();
        let path = d.join("apn.json");
        let good = std::fs::read_to_string(&path).unwrap();
        std::fs::write(
            &path,
            good.replace(
                &format!("\"format_version\": {FORMAT_VERSION}"),
                "\"format_version\": 1",
            ),
        )
        .unwrap();
        let err = load::<Apn>(&d, &device).unwrap_err().to_string();
        assert!(
            err.contains("checkpoint format 1") && err.contains("retrain"),
            "{err}"
        );
        std::fs::write(
            &path,
            good.replace(&format!("\"parts_len\": {PARTS_LEN}"), "\"parts_len\": 80"),
        )
        .unwrap();
        let err = load::<Apn>(&d, &device).unwrap_err().to_string();
        assert!(err.contains("parts_len: 80"), "{err}");
        // Weights that do not fit the described shapes.
        std::fs::write(
            &path,
            good.replace("\"head_hidden\": 8", "\"head_hidden\": 20"),
        )
        .unwrap();
        let err = load::<Apn>(&d, &device).unwrap_err().to_string();
        assert!(err.contains("does not match its description"), "{err}");
        std::fs::write(d.join("afe.json"), good).unwrap();
        let err = load::<AfeModel>(&d, &device).unwrap_err().to_string();
        assert!(
            err.contains("describes the apn model, not the afe"),
            "{err}"
        );
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn a_save_cut_off_between_weights_and_description_is_refused() {
        let device = Device::flex();
        device.seed(4);
        let d = dir("cut");
        let stats = NodeStats::identity();
        save(
            &d,
            &Apn::new(&config().model, &device),
            1,
            0.1,
            &config(),
            &stats,
        )
        .unwrap();
        assert!(weights_match::<Apn>(&d, &meta::<Apn>(&d).unwrap()).unwrap());
        // The next epoch's save renamed its weights, then was killed before its description.
        let later = Apn::new(&config().model, &device);
        later.save_file(d.join("apn.bpk")).unwrap();
        // So validation measures again rather than keep the description's earlier figures.
        assert!(!weights_match::<Apn>(&d, &meta::<Apn>(&d).unwrap()).unwrap());
        let err = load::<Apn>(&d, &device).unwrap_err().to_string();
        assert!(
            err.contains("not the weights its description") && err.contains("tal-agent train"),
            "{err}"
        );
        std::fs::remove_dir_all(d).unwrap();
    }
}
