//! The knowledge graph on disk: one SQLite database per run (`RUN_DIR/kg.sqlite`), which any
//! SQLite tool can open. A node per reached state (its scene graph and snapshot), an edge per
//! executed action, failures counted by reason. Exploration writes one transaction per round,
//! so a run killed at any moment keeps exactly its finished rounds.
//!
//! Schema (format version 1):
//! - `meta(key, value)`: `format_version`, `config` (the exploration flags, JSON), `scene_fingerprint`.
//! - `nodes(id, round, facts, graph, snapshot)`: `round` that reached it (-1 for the initial
//!   node 0); `facts` the scene graph as sorted readable facts, one per line; `graph` the
//!   `tal.v1.SceneGraph` message (protobuf); `snapshot` the tal-server snapshot bytes,
//!   LZ4-compressed with the size prepended (`lz4_flex::compress_prepend_size`).
//! - `edges(id, round, from_node, to_node, action_id, action)`: `action` is the text.
//! - `failures(round, node, action_id, reason)`: each failed attempt and its reason code.
//! - `rounds(round, start_node, steps, attempts, secs)`: the finished rounds.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use prost::Message;
use rusqlite::{Connection, OptionalExtension, params};
use tal_proto::v1 as pb;

/// Bumped whenever the schema changes.
pub const FORMAT_VERSION: i64 = 1;

const SCHEMA: &str = "
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE nodes (id INTEGER PRIMARY KEY, round INTEGER NOT NULL, facts TEXT NOT NULL, graph BLOB NOT NULL, snapshot BLOB NOT NULL);
CREATE TABLE edges (id INTEGER PRIMARY KEY, round INTEGER NOT NULL, from_node INTEGER NOT NULL REFERENCES nodes(id),
                    to_node INTEGER NOT NULL REFERENCES nodes(id), action_id INTEGER NOT NULL, action TEXT NOT NULL);
CREATE TABLE failures (round INTEGER NOT NULL, node INTEGER NOT NULL REFERENCES nodes(id), action_id INTEGER NOT NULL, reason TEXT NOT NULL);
CREATE TABLE rounds (round INTEGER PRIMARY KEY, start_node INTEGER NOT NULL, steps INTEGER NOT NULL, attempts INTEGER NOT NULL, secs REAL NOT NULL);
CREATE INDEX edges_from ON edges(from_node);
";

/// A node to add.
pub struct NewNode {
    /// Its id (the explorer numbers nodes in order).
    pub id: i64,
    /// The scene graph message.
    pub graph: pb::SceneGraph,
    /// Readable facts.
    pub facts: String,
    /// Snapshot bytes (uncompressed).
    pub snapshot: Vec<u8>,
}

/// An edge (one executed action).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Edge {
    /// Source node.
    pub from: i64,
    /// Target node.
    pub to: i64,
    /// Action id.
    pub action_id: u32,
    /// Action text.
    pub action: String,
}

/// One finished round, written in one transaction.
pub struct Round {
    /// Its index.
    pub index: u32,
    /// The node it started from.
    pub start_node: i64,
    /// The states it reached.
    pub nodes: Vec<NewNode>,
    /// Its successful actions.
    pub edges: Vec<Edge>,
    /// Its failed attempts: (node, action id, reason).
    pub failures: Vec<(i64, u32, String)>,
    /// Attempts made (successes and failures).
    pub attempts: u32,
    /// Wall time.
    pub secs: f64,
}

/// The knowledge graph of one run.
pub struct KnowledgeGraph {
    db: Connection,
}

fn compress(bytes: &[u8]) -> Vec<u8> {
    lz4_flex::compress_prepend_size(bytes)
}

impl KnowledgeGraph {
    /// Creates the database with its initial node, or opens an existing one after checking
    /// that it was made by this format and the same `config` (JSON of the flags that must not
    /// change on resume).
    pub fn create_or_resume(
        path: &Path,
        config: &str,
        scene_fingerprint: &str,
        initial: impl FnOnce() -> Result<NewNode>,
    ) -> Result<KnowledgeGraph> {
        let mut db =
            Connection::open(path).with_context(|| format!("opening {}", path.display()))?;
        db.pragma_update(None, "journal_mode", "WAL")?;
        db.pragma_update(None, "synchronous", "NORMAL")?;
        // A run killed while creating the database leaves a file without the schema: start over.
        let initialised: bool = db.query_row(
            "SELECT COUNT(*) > 0 FROM sqlite_master WHERE name = 'meta'",
            [],
            |r| r.get(0),
        )?;
        if initialised {
            let kg = KnowledgeGraph { db };
            kg.check_version(path)?;
            let stored = kg.meta("config")?.unwrap_or_default();
            if stored != config {
                bail!(
                    "{} was explored with other settings ({stored}); this command asks for {config}: use the same flags to resume, or another --out",
                    path.display()
                );
            }
            let house = kg.meta("scene_fingerprint")?.unwrap_or_default();
            if house != scene_fingerprint {
                bail!(
                    "{} was explored in a house with scene fingerprint {house}; the server's is {scene_fingerprint}: resume it with a server of that house, or use another --out",
                    path.display()
                );
            }
            return Ok(kg);
        }
        let node = initial()?;
        let tx = db.transaction()?;
        tx.execute_batch(SCHEMA)?;
        tx.execute(
            "INSERT INTO meta VALUES ('format_version', ?1)",
            params![FORMAT_VERSION.to_string()],
        )?;
        tx.execute("INSERT INTO meta VALUES ('config', ?1)", params![config])?;
        tx.execute(
            "INSERT INTO meta VALUES ('scene_fingerprint', ?1)",
            params![scene_fingerprint],
        )?;
        insert_node(&tx, &node, -1)?;
        tx.commit()?;
        Ok(KnowledgeGraph { db })
    }

    /// Opens an existing knowledge graph to read it.
    pub fn open(path: &Path) -> Result<KnowledgeGraph> {
        if !path.exists() {
            bail!(
                "{} does not exist: run `tal-agent explore --out RUN_DIR` first",
                path.display()
            );
        }
        let db = Connection::open_with_flags(path, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY)
            .with_context(|| format!("opening {}", path.display()))?;
        let kg = KnowledgeGraph { db };
        kg.check_version(path)?;
        Ok(kg)
    }

    fn check_version(&self, path: &Path) -> Result<()> {
        let version = self.meta("format_version").ok().flatten();
        if version.as_deref() != Some(&FORMAT_VERSION.to_string()) {
            bail!(
                "{} is not a knowledge graph of format version {FORMAT_VERSION} (found {}); explore again into a new --out",
                path.display(),
                version.unwrap_or_else(|| "none".into())
            );
        }
        Ok(())
    }

    fn meta(&self, key: &str) -> Result<Option<String>> {
        Ok(self
            .db
            .query_row("SELECT value FROM meta WHERE key = ?1", params![key], |r| {
                r.get(0)
            })
            .optional()?)
    }

    /// Rounds finished so far (they are numbered from 0 without gaps).
    pub fn finished_rounds(&self) -> Result<u32> {
        Ok(self
            .db
            .query_row("SELECT COUNT(*) FROM rounds", [], |r| r.get(0))?)
    }

    /// Nodes so far (ids run from 0).
    pub fn node_count(&self) -> Result<i64> {
        Ok(self
            .db
            .query_row("SELECT COUNT(*) FROM nodes", [], |r| r.get(0))?)
    }

    /// A node's snapshot bytes.
    pub fn snapshot(&self, node: i64) -> Result<Vec<u8>> {
        let blob: Vec<u8> = self.db.query_row(
            "SELECT snapshot FROM nodes WHERE id = ?1",
            params![node],
            |r| r.get(0),
        )?;
        lz4_flex::decompress_size_prepended(&blob)
            .with_context(|| format!("node {node}'s snapshot is corrupt"))
    }

    /// A node's scene graph.
    pub fn graph(&self, node: i64) -> Result<pb::SceneGraph> {
        let blob: Vec<u8> = self.db.query_row(
            "SELECT graph FROM nodes WHERE id = ?1",
            params![node],
            |r| r.get(0),
        )?;
        pb::SceneGraph::decode(blob.as_slice())
            .with_context(|| format!("node {node}'s graph is corrupt"))
    }

    /// Every node's facts, by id.
    pub fn facts(&self) -> Result<Vec<String>> {
        let mut q = self.db.prepare("SELECT facts FROM nodes ORDER BY id")?;
        let facts = q
            .query_map([], |r| r.get(0))?
            .collect::<rusqlite::Result<Vec<String>>>()?;
        Ok(facts)
    }

    /// Writes a finished round, whole or not at all.
    pub fn commit(&mut self, round: &Round) -> Result<()> {
        let tx = self.db.transaction()?;
        for node in &round.nodes {
            insert_node(&tx, node, round.index as i64)?;
        }
        for e in &round.edges {
            tx.execute(
                "INSERT INTO edges (round, from_node, to_node, action_id, action) VALUES (?1, ?2, ?3, ?4, ?5)",
                params![round.index, e.from, e.to, e.action_id, e.action],
            )?;
        }
        for (node, action_id, reason) in &round.failures {
            tx.execute(
                "INSERT INTO failures VALUES (?1, ?2, ?3, ?4)",
                params![round.index, node, action_id, reason],
            )?;
        }
        tx.execute(
            "INSERT INTO rounds VALUES (?1, ?2, ?3, ?4, ?5)",
            params![
                round.index,
                round.start_node,
                round.edges.len() as i64,
                round.attempts,
                round.secs
            ],
        )?;
        tx.commit()?;
        Ok(())
    }

    /// Every edge, in the order they were executed.
    pub fn edges(&self) -> Result<Vec<Edge>> {
        let mut q = self
            .db
            .prepare("SELECT from_node, to_node, action_id, action FROM edges ORDER BY id")?;
        let edges = q
            .query_map([], |r| {
                Ok(Edge {
                    from: r.get(0)?,
                    to: r.get(1)?,
                    action_id: r.get(2)?,
                    action: r.get(3)?,
                })
            })?
            .collect::<rusqlite::Result<Vec<Edge>>>()?;
        Ok(edges)
    }

    /// Failed attempts by reason code.
    pub fn failures_by_reason(&self) -> Result<BTreeMap<String, u64>> {
        let mut q = self
            .db
            .prepare("SELECT reason, COUNT(*) FROM failures GROUP BY reason")?;
        let counts = q
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?
            .collect::<rusqlite::Result<BTreeMap<String, u64>>>()?;
        Ok(counts)
    }

    /// Total wall time of the finished rounds.
    pub fn explore_secs(&self) -> Result<f64> {
        Ok(self
            .db
            .query_row("SELECT COALESCE(SUM(secs), 0) FROM rounds", [], |r| {
                r.get(0)
            })?)
    }
}

fn insert_node(tx: &rusqlite::Transaction<'_>, node: &NewNode, round: i64) -> Result<()> {
    tx.execute(
        "INSERT INTO nodes VALUES (?1, ?2, ?3, ?4, ?5)",
        params![
            node.id,
            round,
            node.facts,
            node.graph.encode_to_vec(),
            compress(&node.snapshot)
        ],
    )?;
    Ok(())
}
