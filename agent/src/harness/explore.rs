//! Task-agnostic exploration, Algorithm 1 of the paper: each round restores a random known
//! node and takes up to `steps` random executable actions from it (20 in the first round);
//! a failed action is replaced by another random one, up to `attempts` tries at a node, after
//! which the round ends. Every success adds a node and an edge.
//!
//! The algorithm's pseudo-code retries the *same* action after a failure; its text (and this
//! code) samples another one, since a failed action leaves the world unchanged and would fail
//! again. Each round's choices come from its own RNG, seeded by (seed, round), so a resumed
//! run makes exactly the choices the uninterrupted one would have.

use std::time::Instant;

use anyhow::Result;
use serde::{Deserialize, Serialize};
use tal_server::service::convert::graph_from_proto;
use tal_vocab::rng::SceneRng;

use crate::harness::env::Environment;
use crate::harness::kg::{Edge, KnowledgeGraph, NewNode, Round};

/// The exploration's parameters (the paper's by default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExploreConfig {
    /// Seeds the house and every random choice.
    pub seed: u64,
    /// Rounds.
    pub rounds: u32,
    /// Steps in the first round.
    pub first_steps: u32,
    /// Steps in every later round.
    pub steps: u32,
    /// Failed attempts at one node before the round ends.
    pub attempts: u32,
}

impl Default for ExploreConfig {
    fn default() -> Self {
        ExploreConfig {
            seed: 0,
            rounds: 600,
            first_steps: 20,
            steps: 5,
            attempts: 30,
        }
    }
}

impl ExploreConfig {
    /// The settings a resumed run must share (everything but the number of rounds, which may grow).
    pub fn identity(&self) -> String {
        serde_json::json!({ "seed": self.seed, "first_steps": self.first_steps, "steps": self.steps, "attempts": self.attempts })
            .to_string()
    }
}

/// The readable facts of an observation, one per line (stored with each node).
pub fn facts_of(graph: &tal_server::scene::SceneGraph) -> String {
    graph.facts().into_iter().collect::<Vec<_>>().join("\n")
}

/// Round `round`'s generator. Its seed is hashed: SplitMix64 streams of seeds that differ by
/// its increment are the same stream shifted, which made consecutive rounds repeat each other's
/// choices.
fn round_rng(seed: u64, round: u32) -> SceneRng {
    SceneRng::new(SceneRng::new(seed.wrapping_mul(0xD1B5_4A32_D192_ED03) ^ round as u64).next_u64())
}

/// Opens (or resumes) the run's knowledge graph, creating its initial node from a fresh house.
pub fn open_kg(
    env: &mut dyn Environment,
    path: &std::path::Path,
    cfg: &ExploreConfig,
) -> Result<(KnowledgeGraph, u64)> {
    let (instance, first) = env.create(cfg.seed)?;
    let kg =
        KnowledgeGraph::create_or_resume(path, &cfg.identity(), &env.scene_fingerprint(), || {
            let graph = graph_from_proto("observation", &first)?;
            Ok(NewNode {
                id: 0,
                facts: facts_of(&graph),
                graph: first.clone(),
                snapshot: env.snapshot(instance)?,
            })
        })?;
    Ok((kg, instance))
}

/// Runs the rounds the knowledge graph does not have yet; `progress(round_done, nodes)` is
/// called after each.
pub fn explore(
    env: &mut dyn Environment,
    kg: &mut KnowledgeGraph,
    instance: u64,
    cfg: &ExploreConfig,
    mut progress: impl FnMut(u32, i64),
) -> Result<()> {
    let actions: Vec<(u32, String)> = env
        .actions()
        .iter()
        .map(|a| (a.id, a.text.clone()))
        .collect();
    let mut nodes = kg.node_count()?;
    for index in kg.finished_rounds()?..cfg.rounds {
        let started = Instant::now();
        let mut rng = round_rng(cfg.seed, index);
        let start_node = rng.below(nodes as usize) as i64;
        env.restore(instance, &kg.snapshot(start_node)?)?;
        let mut round = Round {
            index,
            start_node,
            nodes: Vec::new(),
            edges: Vec::new(),
            failures: Vec::new(),
            attempts: 0,
            secs: 0.0,
        };
        let mut at = start_node;
        let steps = if index == 0 {
            cfg.first_steps
        } else {
            cfg.steps
        };
        'steps: for _ in 0..steps {
            let mut failed = 0;
            let (step, action_id, text) = loop {
                let (action_id, text) = &actions[rng.below(actions.len())];
                round.attempts += 1;
                let step = env.step(instance, *action_id)?;
                if step.ok {
                    break (step, *action_id, text.clone());
                }
                round.failures.push((at, *action_id, step.failure));
                failed += 1;
                if failed >= cfg.attempts {
                    break 'steps;
                }
            };
            let id = nodes + round.nodes.len() as i64;
            let facts = facts_of(&graph_from_proto("observation", &step.observation)?);
            round.nodes.push(NewNode {
                id,
                facts,
                graph: step.observation,
                snapshot: env.snapshot(instance)?,
            });
            round.edges.push(Edge {
                from: at,
                to: id,
                action_id,
                action: text,
            });
            at = id;
        }
        round.secs = started.elapsed().as_secs_f64();
        nodes += round.nodes.len() as i64;
        kg.commit(&round)?;
        progress(index + 1, nodes);
    }
    Ok(())
}
