//! Scene graphs as the inputs of the graph encoder. A node's features are
//! [28-state multi-hot | size (3) | position (3) | orientation quaternion (4) | its row of each
//! relation's adjacency matrix, edges leaving it then entering it (2 × 4 × 36)], 326 numbers, and
//! its name index (0..35: the 35 objects, then the robot) for the learned name embedding.
//!
//! The adjacency rows make an edge change visible in one node's numbers: when a cube goes from
//! the table into the box, the cube's "On table" entry turns off and its "Inside box" entry on.
//! The same edges also drive the Gated-GCN's messages, but there a change is mixed into a sum
//! over neighbours. Measured with scikit-learn on Dataset-I (`scripts/reference-baselines`):
//! logistic regression names the action of a transition with all four parts right 64% of the
//! time from per-node differences with edge counts only, 90% with edges added and removed. Edges carry their type
//! (Close, Inside, On, Stuck). Many graphs are batched into one disjoint graph: node tables
//! concatenated, edge indices offset by each graph's first node, a graph id per node, and a slot
//! table that finds each (graph, name) node, so that the networks can compare two states node by
//! node whatever order the nodes were listed in.
//!
//! Raw numbers are made comparable before the networks see them ([`NodeStats`], fitted on the
//! training split and saved with each checkpoint):
//! - the quaternion's sign is made canonical (w ≥ 0): q and −q are the same orientation, and an
//!   object that did not turn must not look as if it had;
//! - for the graph encoder, sizes, positions and quaternions are standardised with their mean
//!   and standard deviation per column (raw positions span ±5 m and sizes 10 m, while state bits
//!   and adjacency entries are 0 or 1 and stay as they are);
//! - for the networks' direct comparison of two states ([`GraphBatch::changes`]), every column
//!   is divided by how much it changes when one action is taken (the standard deviation of a
//!   node's column between consecutive states of the training paths). A cube that goes into the
//!   box flips two of 288 adjacency entries and leaves the other nodes as they were; scaled so,
//!   that flip is as loud as a half-metre move. This is scikit-learn's StandardScaler on state
//!   differences, which is what lets its MLP propose the next action with 63% top-1 on
//!   Dataset-I (`scripts/reference-baselines`); without it our APN stayed below 10% after two
//!   epochs.

use burn::prelude::*;
use serde::{Deserialize, Serialize};
use tal_proto::v1 as pb;

/// The state bits per node.
pub const STATES: usize = 28;
/// Where a node's adjacency rows begin among its numbers.
pub const ADJACENCY: usize = STATES + 3 + 3 + 4;
/// Numbers per node besides its name.
pub const NODE_FEATURES: usize = ADJACENCY + 2 * EDGE_TYPES * NAMES;
/// Nodes per scene graph, in catalog order: the 35 objects, then the robot.
pub const NAMES: usize = 36;
/// Edge types.
pub const EDGE_TYPES: usize = 4;

/// The smallest standard deviation a state column is divided by (a column that never varies in
/// the training split stays near zero rather than being blown up).
const MIN_STD: f32 = 1e-2;
/// The smallest change scale a column is divided by: a change never seen in training is
/// amplified at most 20 times.
const MIN_CHANGE: f32 = 5e-2;

/// Per-column shift and scales of the node features, fitted on the training split.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NodeStats {
    /// Subtracted from each column (for the graph encoder).
    pub mean: Vec<f32>,
    /// Each column is divided by this (for the graph encoder).
    pub std: Vec<f32>,
    /// Each column's typical change by one action (for the direct comparison).
    pub change: Vec<f32>,
}

impl NodeStats {
    /// No change: every column as it is.
    pub fn identity() -> NodeStats {
        NodeStats {
            mean: vec![0.0; NODE_FEATURES],
            std: vec![1.0; NODE_FEATURES],
            change: vec![1.0; NODE_FEATURES],
        }
    }

    /// Statistics of `graphs` and of the changes between the pairs of `steps` (consecutive
    /// states; none: every change scale 1).
    pub fn fit<'a>(
        graphs: impl IntoIterator<Item = &'a pb::SceneGraph>,
        steps: &[(&pb::SceneGraph, &pb::SceneGraph)],
    ) -> NodeStats {
        let mut stats = NodeStats::of_states(graphs);
        let mut square = vec![0f64; NODE_FEATURES];
        let mut rows = 0usize;
        for (a, b) in steps {
            for (ra, rb) in raw_nodes(a)
                .chunks(NODE_FEATURES)
                .zip(raw_nodes(b).chunks(NODE_FEATURES))
            {
                for (c, (x, y)) in ra.iter().zip(rb).enumerate() {
                    square[c] += ((y - x) as f64).powi(2);
                }
                rows += 1;
            }
        }
        if rows > 0 {
            for (c, s) in stats.change.iter_mut().enumerate() {
                *s = ((square[c] / rows as f64).sqrt() as f32).max(MIN_CHANGE);
            }
        }
        stats
    }

    /// The mean and standard deviation of every continuous column over all nodes of `graphs`
    /// (the state bits and adjacency entries keep mean 0 and scale 1).
    fn of_states<'a>(graphs: impl IntoIterator<Item = &'a pb::SceneGraph>) -> NodeStats {
        let mut sum = vec![0f64; NODE_FEATURES];
        let mut square = vec![0f64; NODE_FEATURES];
        let mut rows = 0usize;
        for g in graphs {
            for row in raw_nodes(g).chunks(NODE_FEATURES) {
                for (c, &x) in row.iter().enumerate() {
                    sum[c] += x as f64;
                    square[c] += (x as f64) * (x as f64);
                }
                rows += 1;
            }
        }
        let mut stats = NodeStats::identity();
        if rows == 0 {
            return stats;
        }
        for c in STATES..ADJACENCY {
            let mean = sum[c] / rows as f64;
            let var = (square[c] / rows as f64 - mean * mean).max(0.0);
            stats.mean[c] = mean as f32;
            stats.std[c] = (var.sqrt() as f32).max(MIN_STD);
        }
        stats
    }

    /// Whether these statistics fit this build's node features.
    pub fn fits(&self) -> bool {
        let positive =
            |v: &Vec<f32>| v.len() == NODE_FEATURES && v.iter().all(|s| s.is_finite() && *s > 0.0);
        self.mean.len() == NODE_FEATURES && positive(&self.std) && positive(&self.change)
    }
}

/// The nodes of `g` as [`NODE_FEATURES`] raw numbers each (canonical quaternion, adjacency rows), row-major.
fn raw_nodes(g: &pb::SceneGraph) -> Vec<f32> {
    let nodes = g.state_bits.len();
    let mut out = vec![0f32; nodes * NODE_FEATURES];
    for (i, row) in out.chunks_mut(NODE_FEATURES).enumerate() {
        for (s, x) in row[..STATES].iter_mut().enumerate() {
            *x = ((g.state_bits[i] >> s) & 1) as f32;
        }
        row[STATES..STATES + 3].copy_from_slice(&g.sizes[3 * i..3 * i + 3]);
        row[STATES + 3..STATES + 6].copy_from_slice(&g.positions[3 * i..3 * i + 3]);
        let q = &g.orientations[4 * i..4 * i + 4];
        let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
        for k in 0..4 {
            row[STATES + 6 + k] = sign * q[k];
        }
    }
    for k in 0..g.edge_from.len() {
        let relation = (g.edge_relation[k] - 1).clamp(0, EDGE_TYPES as i32 - 1) as usize;
        let (from, to) = (g.edge_from[k] as usize, g.edge_to[k] as usize);
        out[from * NODE_FEATURES + ADJACENCY + relation * NAMES + to] = 1.0;
        out[to * NODE_FEATURES + ADJACENCY + (EDGE_TYPES + relation) * NAMES + from] = 1.0;
    }
    out
}

/// One node's raw numbers, each divided by its column's typical change.
fn scaled_by_change<'a>(row: &'a [f32], stats: &'a NodeStats) -> impl Iterator<Item = f32> + 'a {
    row.iter().zip(&stats.change).map(|(x, s)| x / s)
}

/// A graph's nodes as [`GraphBatch::changes`] has them (raw, each column divided by its typical
/// change), all in one row.
pub fn change_scaled(g: &pb::SceneGraph, stats: &NodeStats) -> Vec<f32> {
    raw_nodes(g)
        .chunks(NODE_FEATURES)
        .flat_map(|row| scaled_by_change(row, stats).collect::<Vec<_>>())
        .collect()
}

/// The L1 (Manhattan) distance of two [`change_scaled`] states: how many typical one-action
/// changes apart they are, summed over every node's numbers (CQL's reward, paper Eq. 16).
pub fn l1_distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
}

/// A batch of graphs on the host, ready to become tensors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GraphBatch {
    /// Per node: its name index.
    pub names: Vec<i64>,
    /// Per node: [`NODE_FEATURES`] numbers, row-major, standardised (the graph encoder's input).
    pub features: Vec<f32>,
    /// Per node: the same numbers raw, each divided by its column's typical change (the
    /// direct comparison's input).
    pub changes: Vec<f32>,
    /// Per edge: the source node (batch index).
    pub src: Vec<i64>,
    /// Per edge: the target node (batch index).
    pub dst: Vec<i64>,
    /// Per edge: its type, 0..4 (Close, Inside, On, Stuck).
    pub edge_type: Vec<i64>,
    /// Per node: which graph of the batch it belongs to.
    pub graph_id: Vec<i64>,
    /// Graphs in the batch.
    pub graphs: usize,
}

impl GraphBatch {
    /// Batches observations (`tal.v1.SceneGraph` messages, as the knowledge graph stores them),
    /// standardised with `stats`. Every graph must have the house's [`NAMES`] nodes.
    pub fn new<'a>(
        graphs: impl IntoIterator<Item = &'a pb::SceneGraph>,
        stats: &NodeStats,
    ) -> GraphBatch {
        let mut b = GraphBatch::default();
        for g in graphs {
            let offset = b.names.len() as i64;
            let nodes = g.state_bits.len();
            assert_eq!(
                nodes, NAMES,
                "a scene graph of this house has {NAMES} nodes, this one {nodes}"
            );
            for (i, row) in raw_nodes(g).chunks(NODE_FEATURES).enumerate() {
                b.names.push(i as i64);
                b.features.extend(
                    row.iter()
                        .zip(stats.mean.iter().zip(&stats.std))
                        .map(|(x, (m, s))| (x - m) / s),
                );
                b.changes.extend(scaled_by_change(row, stats));
                b.graph_id.push(b.graphs as i64);
            }
            for k in 0..g.edge_from.len() {
                b.src.push(offset + g.edge_from[k] as i64);
                b.dst.push(offset + g.edge_to[k] as i64);
                b.edge_type.push(g.edge_relation[k] as i64 - 1);
            }
            b.graphs += 1;
        }
        b
    }

    /// Nodes in the batch.
    pub fn nodes(&self) -> usize {
        self.names.len()
    }

    /// For each graph, then each name: the batch row of that node.
    pub fn slots(&self) -> Vec<i64> {
        let mut slots = vec![-1i64; self.graphs * NAMES];
        for (row, (&g, &name)) in self.graph_id.iter().zip(&self.names).enumerate() {
            let slot = &mut slots[g as usize * NAMES + name as usize];
            assert_eq!(*slot, -1, "graph {g} lists node {name} twice");
            *slot = row as i64;
        }
        assert!(
            slots.iter().all(|&s| s >= 0),
            "every graph has a node of every name"
        );
        slots
    }

    /// Batches `graphs` (standardised with `stats`) straight into tensors on `device`: what
    /// every caller that does not look at the batch itself wants.
    pub fn tensors<'a>(
        graphs: impl IntoIterator<Item = &'a pb::SceneGraph>,
        stats: &NodeStats,
        device: &Device,
    ) -> GraphTensors {
        GraphBatch::new(graphs, stats).into_tensors(device)
    }

    /// The batch as tensors on `device`.
    pub fn to_tensors(&self, device: &Device) -> GraphTensors {
        self.clone().into_tensors(device)
    }

    /// [`GraphBatch::to_tensors`], consuming the batch (no copy of its numbers).
    pub fn into_tensors(self, device: &Device) -> GraphTensors {
        let ints = |v: Vec<i64>| {
            let n = v.len();
            Tensor::<1, Int>::from_data(TensorData::new(v, [n]), device)
        };
        let (nodes, slots) = (self.nodes(), self.slots());
        GraphTensors {
            names: ints(self.names),
            features: Tensor::from_data(
                TensorData::new(self.features, [nodes, NODE_FEATURES]),
                device,
            ),
            changes: Tensor::from_data(
                TensorData::new(self.changes, [nodes, NODE_FEATURES]),
                device,
            ),
            src: ints(self.src),
            dst: ints(self.dst),
            edge_type: ints(self.edge_type),
            slots: ints(slots),
            graphs: self.graphs,
        }
    }
}

/// A batch of graphs as tensors.
#[derive(Clone, Debug)]
pub struct GraphTensors {
    /// `[nodes]`: name indices.
    pub names: Tensor<1, Int>,
    /// `[nodes, NODE_FEATURES]`, standardised.
    pub features: Tensor<2>,
    /// `[nodes, NODE_FEATURES]`, divided by their typical change.
    pub changes: Tensor<2>,
    /// `[edges]`: source nodes.
    pub src: Tensor<1, Int>,
    /// `[edges]`: target nodes.
    pub dst: Tensor<1, Int>,
    /// `[edges]`: edge types.
    pub edge_type: Tensor<1, Int>,
    /// [graphs × NAMES] the node of each (graph, name), graph-major.
    pub slots: Tensor<1, Int>,
    /// Graphs in the batch.
    pub graphs: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A house-sized graph with `edges`, every node's state bits `bits`.
    fn graph(edges: &[(u32, u32, i32)], bits: u32) -> pb::SceneGraph {
        pb::SceneGraph {
            state_bits: vec![bits; NAMES],
            sizes: (0..3 * NAMES).map(|i| i as f32).collect(),
            positions: vec![1.0; 3 * NAMES],
            orientations: [0.0, 0.0, 0.0, 1.0].repeat(NAMES),
            edge_from: edges.iter().map(|e| e.0).collect(),
            edge_to: edges.iter().map(|e| e.1).collect(),
            edge_relation: edges.iter().map(|e| e.2).collect(),
        }
    }

    #[test]
    fn graphs_are_batched_with_offset_edges_slots_and_adjacency_rows() {
        let a = graph(&[(0, 1, 3), (2, 0, 1)], 0b101);
        let b = graph(&[(1, 0, 2)], 0);
        let batch = GraphBatch::new([&a, &b], &NodeStats::identity());
        assert_eq!((batch.nodes(), batch.graphs), (2 * NAMES, 2));
        assert_eq!(batch.names[NAMES], 0);
        assert_eq!(batch.graph_id[NAMES - 1..NAMES + 1], [0, 1]);
        let n = NAMES as i64;
        assert_eq!(
            (batch.src.clone(), batch.dst.clone()),
            (vec![0, 2, n + 1], vec![1, 0, n])
        );
        assert_eq!(batch.edge_type, vec![2, 0, 1], "On, Close, Inside");
        assert_eq!(batch.features.len(), 2 * NAMES * NODE_FEATURES);
        let first = &batch.features[..NODE_FEATURES];
        assert_eq!(
            (first[0], first[1], first[2]),
            (1.0, 0.0, 1.0),
            "state bits 0 and 2"
        );
        assert_eq!(&first[STATES..STATES + 3], &[0.0, 1.0, 2.0], "size");
        assert_eq!(
            &first[STATES + 6..STATES + 10],
            &[0.0, 0.0, 0.0, 1.0],
            "quaternion"
        );
        // Node 0 of graph a: "0 On 1" leaves it, "2 Close 0" enters it.
        let ones: Vec<usize> = (ADJACENCY..NODE_FEATURES)
            .filter(|&c| first[c] != 0.0)
            .map(|c| c - ADJACENCY)
            .collect();
        assert_eq!(ones, vec![2 * NAMES + 1, EDGE_TYPES * NAMES + 2]);
        assert_eq!(batch.slots(), (0..2 * n).collect::<Vec<_>>());
        let t = batch.to_tensors(&Device::flex());
        assert_eq!(t.features.dims(), [2 * NAMES, NODE_FEATURES]);
        assert_eq!(t.slots.dims(), [2 * NAMES]);
    }

    #[test]
    fn the_quaternion_sign_is_canonical() {
        let mut g = graph(&[], 0);
        g.orientations[..4].copy_from_slice(&[0.1, -0.2, 0.3, -0.9]);
        let batch = GraphBatch::new([&g], &NodeStats::identity());
        assert_eq!(
            &batch.features[STATES + 6..STATES + 10],
            &[-0.1, 0.2, -0.3, 0.9]
        );
    }

    #[test]
    fn statistics_standardise_continuous_columns_and_leave_state_bits() {
        let mut a = graph(&[], 1);
        let mut b = graph(&[], 1);
        a.positions.fill(0.0);
        b.positions.fill(4.0);
        let stats = NodeStats::fit([&a, &b], &[(&a, &b)]);
        assert!(stats.fits());
        let x = STATES + 3;
        assert_eq!(stats.change[x], 4.0, "every node moved 4 m");
        assert_eq!(stats.change[0], MIN_CHANGE, "no state changed");
        assert_eq!((stats.mean[x], stats.std[x]), (2.0, 2.0));
        assert_eq!(
            (stats.mean[0], stats.std[0]),
            (0.0, 1.0),
            "state bits as they are"
        );
        assert_eq!(
            stats.std[STATES + 6],
            MIN_STD,
            "a constant column (quaternion x) is not blown up"
        );
        assert_eq!(
            (stats.mean[ADJACENCY], stats.std[ADJACENCY]),
            (0.0, 1.0),
            "adjacency as it is"
        );
        let batch = GraphBatch::new([&a, &b], &stats);
        assert_eq!(batch.features[x], -1.0);
        assert_eq!(batch.features[NAMES * NODE_FEATURES + x], 1.0);
        assert_eq!(batch.features[0], 1.0);
        assert_eq!(
            (batch.changes[x], batch.changes[NAMES * NODE_FEATURES + x]),
            (0.0, 1.0),
            "positions over the 4 m change"
        );
        assert_eq!(batch.changes[0], 1.0 / MIN_CHANGE);
        // Saved and read back as JSON (as in a checkpoint's description), the same numbers.
        let back: NodeStats =
            serde_json::from_str(&serde_json::to_string(&stats).unwrap()).unwrap();
        assert_eq!(back, stats);
    }

    #[test]
    fn a_node_listed_twice_is_caught() {
        let mut batch = GraphBatch::new([&graph(&[], 0)], &NodeStats::identity());
        batch.names[1] = 0;
        assert!(std::panic::catch_unwind(|| batch.slots()).is_err());
    }
}
