//! What every method shares: the environment, exploration into the knowledge graph, the
//! datasets and the samples learning derives from them, the run folder, the evaluation loop
//! that runs a method's plans in lockstep clones, its metrics and the report.
//!
//! - `env.rs`: the one interface to an environment (a remote tal-server, or an embedded one).
//! - `run_dir.rs`: the run folder, the one owner of every artifact's path, and `run.json`.
//! - `kg.rs`: the knowledge graph in SQLite; `explore.rs`: Algorithm 1 into it.
//! - `stats.rs`: what an exploration reached, with plots; `export.rs`: DOT and GraphML.
//! - `dataset.rs`: Datasets I and II sampled from the graph; `samples.rs`: what learning
//!   derives from them; `replay.rs`: a task's plan replayed in the environment;
//!   `episodes.rs`: a split's paths as rewarded offline-RL episodes for other tools (Minari).
//! - `lockstep.rs`: the plans of a wave of tasks, side by side in clones, one BatchStep a round.
//! - `evaluate.rs`: a method over a dataset split, seed by seed, into JSON lines;
//!   `journal.rs`: its waves as they end, so that one cut off goes on (`eval --resume`);
//!   `metrics.rs`: R_S, R_I, R_E per plan length and over seeds.
//! - `search.rs`: a beam search in clones, guided by a method's networks (TAL+).
//! - `solve.rs`: fact tasks planned from one start and the plan found executed step by step.
//! - `report.rs`: the run's Markdown report; `plot.rs`: its SVG charts.
//! - `fact_goal.rs`: goals written as facts, the goal state a planner aims at for them, and
//!   the household suite.
//! - `files.rs`: atomic writes.

pub mod dataset;
pub mod env;
pub mod episodes;
pub mod evaluate;
pub mod explore;
pub mod export;
pub mod fact_goal;
pub mod files;
pub mod journal;
pub mod kg;
pub mod lockstep;
pub mod metrics;
pub mod plot;
pub mod replay;
pub mod report;
pub mod run_dir;
pub mod samples;
pub mod search;
pub mod solve;
pub mod stats;
