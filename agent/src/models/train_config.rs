//! How a training run is configured ([`TrainConfig`], saved inside every checkpoint) and what
//! one epoch measured ([`Epoch`], the history's rows). Apart from `train.rs` so that the
//! checkpoint, the trainer and the history plot each depend on these two types and not on one
//! another.

use serde::{Deserialize, Serialize};

use super::encoder::ModelConfig;

/// How to train (a field missing from an older checkpoint's JSON takes its default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainConfig {
    /// The networks' shapes.
    pub model: ModelConfig,
    /// Passes of the AFE over the training split's triplets.
    pub afe_epochs: usize,
    /// Passes of the APN over its training samples.
    pub apn_epochs: usize,
    /// Samples per step.
    pub batch: usize,
    /// Parts of a step computed in parallel (see the module comment).
    pub shards: usize,
    /// Adam's learning rate at the start; it falls along a cosine to a tenth of it by the last step.
    pub lr: f64,
    /// AdamW's decoupled weight decay.
    pub weight_decay: f32,
    /// Seeds initialisation and shuffling.
    pub seed: u64,
    /// ε of the cosine loss.
    pub margin: f32,
    /// Train the AFE with L_cls only (ablation).
    pub cls_only: bool,
    /// Validation samples measured after every epoch (a fixed, seeded subsample; the whole
    /// split is measured once at the end).
    pub val_subsample: usize,
    /// Train the APN towards every later state of each training path, not only its last (beyond
    /// the paper: the same paths give the APN 4 times the samples on Dataset-I, and its top-1
    /// rose from 55% after six epochs to 72% after two).
    pub every_goal: bool,
    /// Beyond the paper: also train the APN towards goals up to this many actions away along
    /// the training split's transitions linked where paths share a state
    /// ([`stitched_proposals`](crate::harness::samples::stitched_proposals)); 0: off.
    pub stitch: usize,
    /// Beyond the paper: dropout probability on the APN's MLP_h hidden layers and h1 while
    /// training (0: none, as the paper and checkpoints older than it).
    pub apn_dropout: f32,
    /// Passes of CQL's Q-network over its transitions (the same paths as the APN's samples).
    pub cql_epochs: usize,
    /// CQL's weight α of the conservative term (100: Eq. 16's rewards are 100 times the unit
    /// reward that d3rlpy's α = 1 is set for; see `cql.rs`).
    pub cql_alpha: f32,
    /// CQL's discount γ.
    pub gamma: f32,
    /// Steps between copies of CQL's online network into its target network.
    pub target_update: usize,
    /// Passes of the Plan Transformer over its samples (the same paths as the APN's).
    pub pt_epochs: usize,
    /// Passes of TD-MPC2 over its segments (one starting at each of CQL's transitions; one pass
    /// over Dataset-I's 39 600 takes about 4.5 minutes here). Three: after one, a seed's prior
    /// can still sit on the plateau (validation top-1 0.9 %; 30.8 % after three).
    pub tdmpc2_epochs: usize,
    /// Passes of Meta-DT's context model over its transitions (CQL's, each with those before it).
    /// Two: on Dataset-I the second lifts the reward decoder's validation accuracy from 60.4 to
    /// 63.7 % (about 4 minutes an epoch here).
    pub metadt_context_epochs: usize,
    /// Passes of Meta-DT's decision transformer over the same samples. Two, as PT's: on
    /// Dataset-I the second lifts validation top-1 from 47.9 to 66.3 % (about 8 minutes an epoch).
    pub metadt_epochs: usize,
    /// Beyond the official Meta-DT: the training paths each of Meta-DT's batches (both stages')
    /// draws its samples from, so that a step encodes fewer distinct states
    /// ([`by_path`](super::train::by_path)); 0: samples shuffled one by one (as checkpoints
    /// older than it were trained).
    pub metadt_paths_per_batch: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            model: ModelConfig::default(),
            afe_epochs: 3,
            apn_epochs: 2,
            batch: 32,
            shards: 2,
            lr: 1e-3,
            weight_decay: 0.0,
            seed: 0,
            margin: 0.1,
            cls_only: false,
            val_subsample: 2000,
            every_goal: true,
            stitch: 0,
            apn_dropout: 0.0,
            cql_epochs: 2,
            cql_alpha: 100.0,
            gamma: 0.99,
            target_update: 100,
            pt_epochs: 2,
            tdmpc2_epochs: 3,
            metadt_context_epochs: 2,
            metadt_epochs: 2,
            metadt_paths_per_batch: 0,
        }
    }
}

/// One epoch's figures.
#[derive(Clone, Debug, Serialize)]
pub struct Epoch {
    /// 1-based.
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f32,
    /// Mean of each loss term (and the mean feature norm) over the epoch's steps.
    pub terms: Vec<(String, f32)>,
    /// Mean validation loss on the subsample.
    pub val_loss: f32,
    /// Validation accuracy on the subsample, 0..1 (AFE: all four parts; APN: top-1).
    pub val_accuracy: f32,
    /// The figure the checkpoint is chosen by (AFE: CAG recall@10; APN: top-1), 0..1.
    pub selection: f32,
    /// Wall time of the epoch.
    pub secs: f64,
}

/// The two ablations of the paper's Tables III and V that need networks of their own: the AFE
/// trained with the classification loss only (the "AFE" column) and an MLP in place of the
/// graph network (the "GNN" column). Their networks live beside the main ones, in a folder
/// named by [`Retrained::tag`], so that training an ablation never replaces the models that
/// TAL's other results come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Retrained {
    /// The AFE with L_cls only (the APN is the main one's: the switch does not touch it).
    pub cls_only: bool,
    /// Both networks with an MLP instead of the graph network.
    pub mlp: bool,
}

impl Retrained {
    /// The ablation `config` trains.
    pub fn of(config: &TrainConfig) -> Retrained {
        Retrained {
            cls_only: config.cls_only,
            mlp: config.model.encoder.mlp,
        }
    }

    /// The switches that are on, by name (`cls-only`, `mlp`).
    fn names(&self) -> Vec<&'static str> {
        [(self.cls_only, "cls-only"), (self.mlp, "mlp")]
            .iter()
            .filter(|t| t.0)
            .map(|t| t.1)
            .collect()
    }

    /// The folder (below a seed's models) and the variant suffix: `cls-only`, `mlp` or
    /// `cls-only-mlp`; `None` for the main networks.
    pub fn tag(&self) -> Option<String> {
        let names = self.names();
        (!names.is_empty()).then(|| names.join("-"))
    }

    /// The `train` switches that make these networks (for messages that say how).
    pub fn switches(&self) -> String {
        self.names().iter().map(|n| format!(" --{n}")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_retrained_ablation_has_its_own_folder_and_the_main_networks_none() {
        let tag = |cls_only, mlp| Retrained { cls_only, mlp }.tag();
        assert_eq!(tag(false, false), None);
        assert_eq!(tag(true, false).as_deref(), Some("cls-only"));
        assert_eq!(tag(false, true).as_deref(), Some("mlp"));
        assert_eq!(tag(true, true).as_deref(), Some("cls-only-mlp"));
        let mut config = TrainConfig::default();
        assert_eq!(Retrained::of(&config), Retrained::default());
        config.model.encoder.mlp = true;
        assert_eq!(Retrained::of(&config).switches(), " --mlp");
    }
}
