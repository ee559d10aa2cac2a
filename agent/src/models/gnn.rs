//! The graph encoder: a learned name embedding and a linear map lift each node to the hidden
//! size; edge types are embedded as the initial edge features; three residual Gated-GCN layers
//! (Bresson & Laurent 2017, with edge gates and edge features as in Dwivedi et al. 2020) with
//! tanh between them. Its output is per node, in slot order ([graphs, 36, width]): the networks
//! compare two states node by node, so that a change keeps the identity of the object it
//! happened to (a sum over the nodes first, as we had, let "some object moved" look the same
//! whichever object it was, and the AFE's classifier stayed below the majority rule).
//!
//! Layer, for an edge j → i with features e_ij:
//!   ê_ij = C e_ij + D h_i + E h_j,   η_ij = σ(ê_ij) / (Σ_j' σ(ê_ij') + ε)
//!   h_i' = h_i + ReLU(LN(A h_i + Σ_j η_ij ⊙ B h_j)),   e_ij' = e_ij + ReLU(LN(ê_ij))
//!
//! LayerNorm (LN) stands where the reference layer has BatchNorm: it keeps no running
//! statistics, so a graph is normalised the same way in training and at inference (where the
//! planner encodes one state at a time), and the data-parallel shards of a training step
//! (`train.rs`) share no mutable state, which keeps training deterministic.
//!
//! The ablation's MLP encoder replaces the layers by per-node MLP layers and ignores the edges.

use burn::nn::{Embedding, EmbeddingConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;
use burn::tensor::activation::{relu, sigmoid, tanh};

use super::featurize::{EDGE_TYPES, GraphTensors, NAMES, NODE_FEATURES};

/// The encoder's shape.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EncoderConfig {
    /// Hidden size (paper: 128).
    pub hidden: usize,
    /// Layers (paper: 3).
    pub layers: usize,
    /// Size of the learned name embedding.
    pub name_dim: usize,
    /// An MLP instead of the Gated-GCN (ablation).
    pub mlp: bool,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        EncoderConfig {
            hidden: 128,
            layers: 3,
            name_dim: 32,
            mlp: false,
        }
    }
}

/// One residual Gated-GCN layer.
#[derive(Module, Debug)]
pub struct GatedGcnLayer {
    a: Linear,
    b: Linear,
    c: Linear,
    d: Linear,
    e: Linear,
    norm_h: LayerNorm,
    norm_e: LayerNorm,
}

impl GatedGcnLayer {
    /// A layer of width `dim`.
    pub fn new(dim: usize, device: &Device) -> GatedGcnLayer {
        let linear = || LinearConfig::new(dim, dim).init(device);
        GatedGcnLayer {
            a: linear(),
            b: linear(),
            c: linear(),
            d: linear(),
            e: linear(),
            norm_h: LayerNormConfig::new(dim).init(device),
            norm_e: LayerNormConfig::new(dim).init(device),
        }
    }

    /// New node and edge features from `h` [nodes, dim] and `e` [edges, dim].
    pub fn forward(
        &self,
        h: Tensor<2>,
        e: Tensor<2>,
        src: Tensor<1, Int>,
        dst: Tensor<1, Int>,
    ) -> (Tensor<2>, Tensor<2>) {
        let [nodes, dim] = h.dims();
        let device = h.device();
        let e_hat = self.d.forward(h.clone()).select(0, dst.clone())
            + self.e.forward(h.clone()).select(0, src.clone())
            + self.c.forward(e.clone());
        let gate = sigmoid(e_hat.clone());
        let messages = gate.clone() * self.b.forward(h.clone()).select(0, src);
        let numerator = Tensor::<2>::zeros([nodes, dim], &device).select_assign(
            0,
            dst.clone(),
            messages,
            IndexingUpdateOp::Add,
        );
        let denominator = Tensor::<2>::zeros([nodes, dim], &device).select_assign(
            0,
            dst,
            gate,
            IndexingUpdateOp::Add,
        );
        let h_hat = self.a.forward(h.clone()) + numerator / (denominator + 1e-6);
        (
            h + relu(self.norm_h.forward(h_hat)),
            e + relu(self.norm_e.forward(e_hat)),
        )
    }
}

/// Scene graphs to state vectors.
#[derive(Module, Debug)]
pub struct GraphEncoder {
    names: Embedding,
    input: Linear,
    edge_types: Embedding,
    layers: Vec<GatedGcnLayer>,
    mlp: Vec<Linear>,
}

impl GraphEncoder {
    /// An encoder of this shape.
    pub fn new(config: &EncoderConfig, device: &Device) -> GraphEncoder {
        let h = config.hidden;
        let (layers, mlp) = if config.mlp {
            (
                Vec::new(),
                (0..config.layers)
                    .map(|_| LinearConfig::new(h, h).init(device))
                    .collect(),
            )
        } else {
            (
                (0..config.layers)
                    .map(|_| GatedGcnLayer::new(h, device))
                    .collect(),
                Vec::new(),
            )
        };
        GraphEncoder {
            names: EmbeddingConfig::new(NAMES, config.name_dim).init(device),
            input: LinearConfig::new(config.name_dim + NODE_FEATURES, h).init(device),
            edge_types: EmbeddingConfig::new(EDGE_TYPES, h).init(device),
            layers,
            mlp,
        }
    }

    /// Per-node features [nodes, hidden], in the batch's node order.
    pub fn nodes(&self, g: &GraphTensors) -> Tensor<2> {
        let n = g.names.dims()[0];
        let names: Tensor<2> = self
            .names
            .forward(g.names.clone().reshape([1, n]))
            .reshape([n as i32, -1]);
        let mut h = tanh(
            self.input
                .forward(Tensor::cat(vec![names, g.features.clone()], 1)),
        );
        if self.layers.is_empty() {
            for layer in &self.mlp {
                h = tanh(layer.forward(h));
            }
            return h;
        }
        let m = g.edge_type.dims()[0];
        let mut e: Tensor<2> = self
            .edge_types
            .forward(g.edge_type.clone().reshape([1, m]))
            .reshape([m as i32, -1]);
        for layer in &self.layers {
            let (h_next, e_next) = layer.forward(h, e, g.src.clone(), g.dst.clone());
            h = tanh(h_next);
            e = e_next;
        }
        h
    }

    /// Per-node features by graph and name [graphs, NAMES, hidden]: node k of graph b is
    /// the object of catalog index k, whatever order the batch listed it in.
    pub fn forward(&self, g: &GraphTensors) -> Tensor<3> {
        let h = self.nodes(g).select(0, g.slots.clone());
        let width = h.dims()[1];
        h.reshape([g.graphs, NAMES, width])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::featurize::{GraphBatch, NodeStats};
    use tal_proto::v1 as pb;

    /// A random house-sized graph (node i's name is i).
    pub(crate) fn graph(seed: u64) -> pb::SceneGraph {
        let mut rng = tal_vocab::rng::SceneRng::new(seed);
        let (nodes, edges) = (NAMES, 3 * NAMES);
        pb::SceneGraph {
            state_bits: (0..nodes)
                .map(|_| rng.next_u64() as u32 & 0x0FFF_FFFF)
                .collect(),
            sizes: (0..3 * nodes).map(|_| rng.uniform()).collect(),
            positions: (0..3 * nodes).map(|_| rng.uniform() * 4.0 - 2.0).collect(),
            orientations: (0..4 * nodes).map(|_| rng.uniform()).collect(),
            edge_from: (0..edges).map(|_| rng.below(nodes) as u32).collect(),
            edge_to: (0..edges).map(|_| rng.below(nodes) as u32).collect(),
            edge_relation: (0..edges).map(|_| 1 + rng.below(4) as i32).collect(),
        }
    }

    /// The batch of one graph with its nodes listed in `order` (features, names and edges follow).
    fn relisted(b: &GraphBatch, order: &[usize]) -> GraphBatch {
        let mut row_of = vec![0i64; order.len()];
        for (new, &old) in order.iter().enumerate() {
            row_of[old] = new as i64;
        }
        let f = NODE_FEATURES;
        GraphBatch {
            names: order.iter().map(|&o| b.names[o]).collect(),
            features: order
                .iter()
                .flat_map(|&o| b.features[o * f..(o + 1) * f].to_vec())
                .collect(),
            changes: order
                .iter()
                .flat_map(|&o| b.changes[o * f..(o + 1) * f].to_vec())
                .collect(),
            src: b.src.iter().map(|&s| row_of[s as usize]).collect(),
            dst: b.dst.iter().map(|&d| row_of[d as usize]).collect(),
            edge_type: b.edge_type.clone(),
            graph_id: order.iter().map(|&o| b.graph_id[o]).collect(),
            graphs: b.graphs,
        }
    }

    fn close<const D: usize>(a: &Tensor<D>, b: &Tensor<D>) -> f32 {
        (a.clone() - b.clone()).abs().max().into_scalar::<f32>()
    }

    fn batch<'a>(graphs: impl IntoIterator<Item = &'a pb::SceneGraph>) -> GraphBatch {
        GraphBatch::new(graphs, &NodeStats::identity())
    }

    #[test]
    fn shapes_for_a_batch_of_graphs() {
        let device = Device::flex();
        device.seed(1);
        let graphs = [graph(1), graph(2), graph(3)];
        let t = batch(graphs.iter()).to_tensors(&device);
        for mlp in [false, true] {
            let config = EncoderConfig {
                mlp,
                ..EncoderConfig::default()
            };
            let encoder = GraphEncoder::new(&config, &device);
            assert_eq!(encoder.nodes(&t).dims(), [3 * NAMES, 128]);
            assert_eq!(encoder.forward(&t).dims(), [3, NAMES, 128]);
        }
    }

    #[test]
    fn nodes_are_compared_by_name_whatever_order_they_are_listed_in() {
        let device = Device::flex();
        device.seed(2);
        let encoder = GraphEncoder::new(&EncoderConfig::default(), &device);
        let g = graph(5);
        let mut order: Vec<usize> = (0..NAMES).collect();
        order.reverse();
        order.swap(3, 17);
        let original = encoder.forward(&batch([&g]).to_tensors(&device));
        let reordered = encoder.forward(&relisted(&batch([&g]), &order).to_tensors(&device));
        assert!(
            close(&original, &reordered) < 1e-5,
            "difference {}",
            close(&original, &reordered)
        );
        // Moving one object changes its own row most.
        let mut moved = g.clone();
        moved.positions[3 * 7] += 1.0;
        let other = encoder.forward(&batch([&moved]).to_tensors(&device));
        let change = (other - original)
            .abs()
            .sum_dim(2)
            .reshape([NAMES])
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let most = (0..NAMES)
            .max_by(|&a, &b| change[a].total_cmp(&change[b]))
            .unwrap();
        assert_eq!(most, 7, "{change:?}");
    }

    #[test]
    fn gradients_reach_every_parameter() {
        let device = Device::flex().autodiff();
        device.seed(3);
        let encoder = GraphEncoder::new(&EncoderConfig::default(), &device);
        let graphs = [graph(7), graph(8)];
        let out = encoder.forward(&batch(graphs.iter()).to_tensors(&device));
        let grads = out.powi_scalar(2).sum().backward();
        let mut missing = Vec::new();
        let mut check = |name: &str, grad: Option<Tensor<2>>| {
            let g = grad
                .map(|g| g.abs().sum().into_scalar::<f32>())
                .unwrap_or(0.0);
            if g <= 0.0 {
                missing.push(name.to_string());
            }
        };
        check("names", encoder.names.weight.val().grad(&grads));
        check("input", encoder.input.weight.val().grad(&grads));
        check("edge_types", encoder.edge_types.weight.val().grad(&grads));
        for (i, l) in encoder.layers.iter().enumerate() {
            for (n, linear) in [
                ("a", &l.a),
                ("b", &l.b),
                ("c", &l.c),
                ("d", &l.d),
                ("e", &l.e),
            ] {
                check(&format!("layer {i} {n}"), linear.weight.val().grad(&grads));
            }
        }
        assert!(missing.is_empty(), "no gradient for {missing:?}");
    }
}
