//! tal-agent: the method of the paper, and the baselines it is measured against, against
//! tal-server.
//!
//! - [`harness`]: what every method shares (environment, knowledge graph, exploration,
//!   datasets, the run folder, the evaluation loop, metrics, report).
//! - [`models`]: the networks (AFE, APN) and their training.
//! - [`methods`]: one file per method (TAL, BC), each a [`methods::Method`] the harness plans
//!   with, registered by name in [`methods::METHODS`].

#![deny(missing_docs)]

pub mod harness;
pub mod methods;
pub mod models;
