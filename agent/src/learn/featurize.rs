//! Scene graphs as the inputs of the graph encoder. A node's features are
//! [28-state multi-hot | size (3) | position (3) | orientation quaternion (4)], 38 numbers, and
//! its name index (0..35: the 35 objects, then the robot) for the learned name embedding.
//! Edges carry their type (Close, Inside, On, Stuck). Many graphs are batched into one
//! disjoint graph: node tables concatenated, edge indices offset by each graph's first node,
//! and a graph id per node for the readout.

use burn::prelude::*;
use tal_proto::v1 as pb;

/// Numbers per node besides its name.
pub const NODE_FEATURES: usize = 28 + 3 + 3 + 4;
/// Names: the 35 objects and the robot.
pub const NAMES: usize = 36;
/// Edge types.
pub const EDGE_TYPES: usize = 4;

/// A batch of graphs on the host, ready to become tensors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GraphBatch {
    /// Per node: its name index.
    pub names: Vec<i64>,
    /// Per node: [`NODE_FEATURES`] numbers, row-major.
    pub features: Vec<f32>,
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
    /// Batches observations (`tal.v1.SceneGraph` messages, as the knowledge graph stores them).
    pub fn new<'a>(graphs: impl IntoIterator<Item = &'a pb::SceneGraph>) -> GraphBatch {
        let mut b = GraphBatch::default();
        for g in graphs {
            let offset = b.names.len() as i64;
            let nodes = g.state_bits.len();
            for i in 0..nodes {
                b.names.push(i as i64);
                b.features.extend((0..28).map(|s| ((g.state_bits[i] >> s) & 1) as f32));
                b.features.extend_from_slice(&g.sizes[3 * i..3 * i + 3]);
                b.features.extend_from_slice(&g.positions[3 * i..3 * i + 3]);
                b.features.extend_from_slice(&g.orientations[4 * i..4 * i + 4]);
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

    /// The batch as tensors on `device`.
    pub fn to_tensors(&self, device: &Device) -> GraphTensors {
        let ints = |v: &Vec<i64>| Tensor::<1, Int>::from_data(TensorData::new(v.clone(), [v.len()]), device);
        GraphTensors {
            names: ints(&self.names),
            features: Tensor::from_data(TensorData::new(self.features.clone(), [self.nodes(), NODE_FEATURES]), device),
            src: ints(&self.src),
            dst: ints(&self.dst),
            edge_type: ints(&self.edge_type),
            graph_id: ints(&self.graph_id),
            graphs: self.graphs,
        }
    }
}

/// A batch of graphs as tensors.
#[derive(Clone, Debug)]
pub struct GraphTensors {
    /// [nodes] name indices.
    pub names: Tensor<1, Int>,
    /// [nodes, NODE_FEATURES].
    pub features: Tensor<2>,
    /// [edges] source nodes.
    pub src: Tensor<1, Int>,
    /// [edges] target nodes.
    pub dst: Tensor<1, Int>,
    /// [edges] edge types.
    pub edge_type: Tensor<1, Int>,
    /// [nodes] graph of each node.
    pub graph_id: Tensor<1, Int>,
    /// Graphs in the batch.
    pub graphs: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn graph(nodes: usize, edges: &[(u32, u32, i32)], bits: u32) -> pb::SceneGraph {
        pb::SceneGraph {
            state_bits: vec![bits; nodes],
            sizes: (0..3 * nodes).map(|i| i as f32).collect(),
            positions: vec![1.0; 3 * nodes],
            orientations: [0.0, 0.0, 0.0, 1.0].repeat(nodes),
            edge_from: edges.iter().map(|e| e.0).collect(),
            edge_to: edges.iter().map(|e| e.1).collect(),
            edge_relation: edges.iter().map(|e| e.2).collect(),
        }
    }

    #[test]
    fn graphs_are_batched_with_offset_edges_and_graph_ids() {
        let a = graph(3, &[(0, 1, 3), (2, 0, 1)], 0b101);
        let b = graph(2, &[(1, 0, 2)], 0);
        let batch = GraphBatch::new([&a, &b]);
        assert_eq!((batch.nodes(), batch.graphs), (5, 2));
        assert_eq!(batch.names, vec![0, 1, 2, 0, 1]);
        assert_eq!(batch.graph_id, vec![0, 0, 0, 1, 1]);
        assert_eq!((batch.src.clone(), batch.dst.clone()), (vec![0, 2, 4], vec![1, 0, 3]));
        assert_eq!(batch.edge_type, vec![2, 0, 1], "On, Close, Inside");
        assert_eq!(batch.features.len(), 5 * NODE_FEATURES);
        let first = &batch.features[..NODE_FEATURES];
        assert_eq!((first[0], first[1], first[2]), (1.0, 0.0, 1.0), "state bits 0 and 2");
        assert_eq!(&first[28..31], &[0.0, 1.0, 2.0], "size");
        assert_eq!(&first[34..38], &[0.0, 0.0, 0.0, 1.0], "quaternion");
        let t = batch.to_tensors(&Device::flex());
        assert_eq!(t.features.dims(), [5, NODE_FEATURES]);
        assert_eq!(t.graph_id.into_data().convert::<i64>().try_to_vec::<i64>().unwrap(), vec![0, 0, 0, 1, 1]);
    }
}
