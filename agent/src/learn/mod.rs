//! TAL's learning (paper §III-B, §III-D), with burn on its pure-Rust CPU backend (flex).
//!
//! - `featurize.rs`: scene graphs to node features, edge lists and edge types, many graphs
//!   batched into one disjoint graph.
//! - `gnn.rs`: the residual Gated-GCN layer and the graph encoder (3 layers, tanh, hidden 128,
//!   a sum readout per graph), or an MLP in its place for the ablation.
//!
//! - `parts.rs`: actions as four one-hot parts (name, object 1, object 2, state).
//! - `loss.rs`: BCE, the cosine feature loss and the additivity loss, each tested on its formula.
//!
//! - `models.rs`: the AFE, its classifier, and the APN.
//!
//! - `train.rs`: the objectives, data-parallel steps and the epoch loop for both, CSV and SVG
//!   history, best checkpoints.
//! - `checkpoint.rs`: weights with their configuration and format version; mismatches refused.
//! - `validate.rs`: the validation figures of saved checkpoints beside their baselines.

pub mod checkpoint;
pub mod featurize;
pub mod gnn;
pub mod loss;
pub mod models;
pub mod parts;
pub mod train;
pub mod validate;
