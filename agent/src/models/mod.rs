//! The networks (paper §III-B, §III-D) and their training, with burn on its pure-Rust CPU
//! backend (flex): what methods learn from the harness's samples. TAL uses both networks; BC
//! the APN alone; the CQL baseline the APN's shape as a Q-network.
//!
//! - `featurize.rs`: scene graphs to standardised node features, edge lists and edge types, many
//!   graphs batched into one disjoint graph with a slot per (graph, object).
//! - `gnn.rs`: the residual Gated-GCN layer and the graph encoder (3 layers, tanh, hidden 128),
//!   per-node output, or an MLP in its place for the ablation.
//! - `encoder.rs`: the shapes both networks share and the state encoding that lays a state's
//!   nodes side by side, so two states are compared object by object.
//! - `afe.rs`: the AFE and its classifier; `apn.rs`: the APN; `cql.rs`: CQL's Q-network and
//!   its TD and conservative losses.
//! - `tdmpc2.rs`: TD-MPC2's latent world model, values and policy prior, and their losses
//!   (the model-based baseline).
//! - `pt.rs`: the Plan Transformer; `metadt.rs`: Meta-DT's context-aware world model and its
//!   decision transformer (the offline meta-RL baseline).
//! - `dropout.rs`: dropout with seeded host masks, so sharded steps stay reproducible (the
//!   APN's, beyond the paper).
//! - `parts.rs`: actions as four one-hot parts (name, object 1, object 2, state).
//! - `loss.rs`: the per-block cross-entropy, the cosine feature loss and the relative
//!   additivity loss, each tested on its formula.
//! - `train.rs`: the objectives, data-parallel steps and the epoch loop for both, CSV and SVG
//!   history, checkpoints chosen by what planning uses.
//! - `train_config.rs`: how a run is configured and what an epoch measured (shared by the
//!   trainer, the checkpoints and the history plot).
//! - `checkpoint.rs`: weights with their configuration, input statistics and format version;
//!   mismatches refused.
//! - `flops.rs`: the matrix-product work of a training step, counted from the shapes (for
//!   `bench train`'s comparison with what the machine's matrix products can do).
//! - `numerics.rs`: how this machine's tensor arithmetic rounds, recorded with each checkpoint
//!   (the same seeds give the same models only where it rounds alike).
//! - `validate.rs`: the validation figures of saved checkpoints beside their baselines.

pub mod afe;
pub mod apn;
pub mod checkpoint;
pub mod cql;
pub mod dropout;
pub mod encoder;
pub mod featurize;
pub mod flops;
pub mod gnn;
pub mod loss;
pub mod metadt;
pub mod numerics;
pub mod parts;
pub mod pt;
pub mod tdmpc2;
pub mod train;
pub mod train_config;
pub mod validate;
