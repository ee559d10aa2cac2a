//! tal-agent: the method of the paper against tal-server.
//!
//! - [`env`]: the one interface to an environment (a remote tal-server, or an embedded one).
//! - [`kg`]: the knowledge graph in SQLite; [`explore`]: Algorithm 1 into it.
//! - [`stats`]: what an exploration reached, with plots; [`export`]: DOT and GraphML.
//! - [`dataset`]: Datasets I and II sampled from the graph; [`samples`]: what learning derives from them.
//! - [`learn`]: the AFE and the APN, trained with burn; [`plan`]: candidate sets and plans for new tasks;
//!   [`evaluate`]: R_S, R_I, R_E over a dataset split; [`report`]: the run's Markdown report.
//! - [`files`]: atomic writes.

pub mod dataset;
pub mod env;
pub mod evaluate;
pub mod explore;
pub mod export;
pub mod files;
pub mod kg;
pub mod learn;
pub mod plan;
pub mod plot;
pub mod replay;
pub mod report;
pub mod samples;
pub mod stats;
