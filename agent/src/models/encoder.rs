//! What the two networks share: their shapes ([`ModelConfig`]) and the plain MLP they are built
//! from. The networks themselves are [`super::afe`] and [`super::apn`].
//!
//! Both compare two states node by node ([`StateEncoder`]): each node of a state gets two short
//! vectors, a linear map of its graph-encoder output ([`GraphEncoder::forward`]) and a linear
//! map of its raw features scaled by their typical change (`featurize.rs`), and the 36 nodes
//! are laid side by side in catalog order. A difference of two such encodings is a difference
//! object by object, and the first layer after it has its own weights for every object, so the
//! networks know which object changed (a learned map over the node axis, as the paper's
//! reference implementation pools). The second vector is the paper's reference
//! implementation's MLP of the raw features beside the GNN's output, kept linear so that a
//! difference of encodings is exactly a map of the difference of the features.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use super::dropout::Dropout;
use super::featurize::{GraphTensors, NAMES, NODE_FEATURES};
use super::gnn::{EncoderConfig, GraphEncoder};
use super::metadt::MetaDtShape;
use super::tdmpc2::TdMpcShape;

/// Shapes of both networks.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelConfig {
    /// The graph encoder.
    pub encoder: EncoderConfig,
    /// Numbers per node of each of the state encoding's two parts.
    pub node_dim: usize,
    /// Hidden sizes of the AFE's up-sampling MLP, before the feature layer.
    pub up: Vec<usize>,
    /// ReLU between the up-sampling layers, as the paper has (default: none, see `afe.rs`).
    pub relu_up: bool,
    /// The action feature's size (paper: 4096).
    pub feature: usize,
    /// Hidden sizes of the classifier's down-sampling MLP.
    pub down: Vec<usize>,
    /// Sizes of the APN's MLP_h; the last is the size of h1.
    pub proposal: Vec<usize>,
    /// Hidden size of each of the APN's four heads (each a two-layer MLP).
    pub head_hidden: usize,
    /// Hidden size of the APN's object pointers (beyond the paper, `apn.rs`); 0: none, as in
    /// checkpoints older than them.
    #[serde(default)]
    pub pointer_hidden: usize,
    /// The Plan Transformer baseline's shape (absent from checkpoints older than it).
    #[serde(default)]
    pub transformer: TransformerShape,
    /// The TD-MPC2 baseline's shape (absent from checkpoints older than it).
    #[serde(default)]
    pub tdmpc2: TdMpcShape,
    /// The Meta-DT baseline's context model (absent from checkpoints older than it).
    #[serde(default)]
    pub metadt: MetaDtShape,
}

/// The Plan Transformer's shape (`pt.rs`): its state tokens come from the same encoder.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TransformerShape {
    /// Width of every token.
    pub d_model: usize,
    /// Attention heads per layer.
    pub heads: usize,
    /// Transformer layers.
    pub layers: usize,
    /// Dropout in the attention and feed-forward blocks while training.
    pub dropout: f64,
}

impl Default for TransformerShape {
    fn default() -> Self {
        TransformerShape {
            d_model: 256,
            heads: 4,
            layers: 3,
            dropout: 0.1,
        }
    }
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            encoder: EncoderConfig::default(),
            node_dim: 32,
            up: vec![1024],
            relu_up: false,
            feature: 4096,
            down: vec![1024, 256],
            proposal: vec![512, 256],
            head_hidden: 128,
            pointer_hidden: 0,
            transformer: TransformerShape::default(),
            tdmpc2: TdMpcShape::default(),
            metadt: MetaDtShape::default(),
        }
    }
}

/// Linear layers of the given sizes, in order.
pub fn mlp(sizes: &[usize], device: &Device) -> Vec<Linear> {
    sizes
        .windows(2)
        .map(|w| LinearConfig::new(w[0], w[1]).init(device))
        .collect()
}

/// ReLU between layers, none after the last.
pub fn run(layers: &[Linear], x: Tensor<2>) -> Tensor<2> {
    run_dropped(layers, x, &Dropout::off())
}

/// [`run`] with `dropout` after each ReLU between layers.
pub fn run_dropped(layers: &[Linear], mut x: Tensor<2>, dropout: &Dropout) -> Tensor<2> {
    for (i, layer) in layers.iter().enumerate() {
        x = layer.forward(x);
        if i + 1 < layers.len() {
            x = dropout.apply(relu(x));
        }
    }
    x
}

/// The state encoding both networks use: [graph part | change part], each `NAMES × node_dim`
/// numbers, node k's at k × node_dim within its part.
#[derive(Module, Debug)]
pub struct StateEncoder {
    graph: GraphEncoder,
    nodes: Linear,
    changes: Linear,
}

impl StateEncoder {
    /// A freshly initialised state encoder.
    pub fn new(config: &ModelConfig, device: &Device) -> StateEncoder {
        StateEncoder {
            graph: GraphEncoder::new(&config.encoder, device),
            nodes: LinearConfig::new(config.encoder.hidden, config.node_dim).init(device),
            changes: LinearConfig::new(NODE_FEATURES, config.node_dim).init(device),
        }
    }

    /// Numbers of one part of an encoded state.
    pub fn part(config: &ModelConfig) -> usize {
        NAMES * config.node_dim
    }

    /// Numbers per encoded state.
    pub fn width(config: &ModelConfig) -> usize {
        2 * StateEncoder::part(config)
    }

    /// [graphs, width]: the graph part, then the change part.
    pub fn forward(&self, g: &GraphTensors) -> Tensor<2> {
        let graph = self.nodes.forward(self.graph.forward(g));
        let [graphs, names, dim] = graph.dims();
        let changes = self
            .changes
            .forward(g.changes.clone().select(0, g.slots.clone()));
        Tensor::cat(
            vec![
                graph.reshape([graphs, names * dim]),
                changes.reshape([graphs, names * dim]),
            ],
            1,
        )
    }
}

/// What the networks' tests share: small shapes and states that differ in one object only.
#[cfg(test)]
pub mod test_support {
    use super::*;
    use crate::models::featurize::{GraphBatch, NodeStats, STATES};
    use tal_proto::v1 as pb;

    /// Shapes small enough to train in a test.
    pub fn small() -> ModelConfig {
        ModelConfig {
            encoder: EncoderConfig {
                hidden: 16,
                ..EncoderConfig::default()
            },
            node_dim: 8,
            up: vec![64],
            relu_up: false,
            feature: 64,
            down: vec![32],
            proposal: vec![64, 32],
            head_hidden: 32,
            pointer_hidden: 0,
            transformer: TransformerShape {
                d_model: 32,
                heads: 2,
                layers: 2,
                dropout: 0.0,
            },
            tdmpc2: TdMpcShape {
                latent: 16,
                hidden: 32,
                q_functions: 2,
                bins: 21,
                simnorm_group: 8,
            },
            metadt: MetaDtShape {
                context_dim: 8,
                context_hidden: 16,
                ..MetaDtShape::default()
            },
        }
    }

    /// The houses of seeds 0..n as the knowledge graph's states 0..n, with their own statistics.
    pub fn houses(n: i64) -> (crate::models::train::Graphs, NodeStats) {
        let graphs =
            crate::models::train::Graphs::from_map((0..n).map(|k| (k, house(k as u64))).collect());
        let stats = NodeStats::fit((0..n).map(|k| graphs.get(k)), &[]);
        (graphs, stats)
    }

    /// The house after `Scene::new(seed)`.
    pub fn house(seed: u64) -> pb::SceneGraph {
        tal_server::service::convert::graph_to_proto(&tal_server::scene::Scene::new(seed).observe())
    }

    /// The objects the tests change, and for each the house with only that object changed:
    /// moved 0.4 m along x for even positions in the list, one state bit flipped for odd ones.
    pub fn one_object_changed() -> (pb::SceneGraph, Vec<(usize, pb::SceneGraph)>) {
        let base = house(0);
        let changed = [8, 10, 11, 18, 22, 26, 29, 31]
            .iter()
            .enumerate()
            .map(|(k, &object)| {
                let mut g = base.clone();
                if k % 2 == 0 {
                    g.positions[3 * object] += 0.4;
                } else {
                    g.state_bits[object] ^= 1 << (k % STATES);
                }
                (object, g)
            })
            .collect();
        (base, changed)
    }

    /// Batched with the statistics of the graphs themselves.
    pub fn tensors<'a>(
        graphs: impl IntoIterator<Item = &'a pb::SceneGraph> + Clone,
        device: &Device,
    ) -> GraphTensors {
        let stats = NodeStats::fit(graphs.clone(), &[]);
        GraphBatch::tensors(graphs, &stats, device)
    }

    /// Adam steps [`learn_actions`] trains for. Rows that differ in one object only sit on a
    /// plateau (the loss at the mean of their targets) for 130 to 270 steps at the transformers'
    /// [`small`] shapes, whatever the seed; 300 steps are past it.
    pub const LEARN_STEPS: usize = 300;

    /// Trains `model` for [`LEARN_STEPS`] Adam steps (learning rate 3e-3) on the per-block
    /// cross-entropy of `forward`'s logits [rows, PARTS_LEN] towards `want` (one action per row)
    /// and checks that each row then names its action in every block; returns the trained model.
    pub fn learn_actions<M: Module>(
        mut model: M,
        want: &[u32],
        forward: impl Fn(&M) -> Tensor<2>,
    ) -> M {
        use crate::models::loss::block_cross_entropy;
        use crate::models::parts::{PARTS_LEN, one_hot, parts, right_in_every_block};
        use burn::optim::{AdamConfig, GradientsParams};
        let space = tal_vocab::ActionSpace::new();
        let rows = want.len();
        let targets: Vec<f32> = want.iter().flat_map(|&a| one_hot(&space, a)).collect();
        let targets = Tensor::<1>::from_data(
            TensorData::new(targets, [rows * PARTS_LEN]),
            &forward(&model).device(),
        )
        .reshape([rows, PARTS_LEN]);
        let mut optim = AdamConfig::new().init();
        for _ in 0..LEARN_STEPS {
            let loss = block_cross_entropy(forward(&model), targets.clone());
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(3e-3, model, grads);
        }
        let p = forward(&model).into_data().try_to_vec::<f32>().unwrap();
        for (k, &a) in want.iter().enumerate() {
            let row = &p[k * PARTS_LEN..(k + 1) * PARTS_LEN];
            assert!(
                right_in_every_block(row, parts(&space, a)),
                "row {k}: {} {:?}",
                space.get(a).unwrap().text(),
                crate::models::parts::right_per_block(row, parts(&space, a))
            );
        }
        model
    }

    /// Statistics of the one-object changes: the states and each change from the base.
    pub fn change_stats(base: &pb::SceneGraph, changed: &[(usize, pb::SceneGraph)]) -> NodeStats {
        let steps: Vec<_> = changed.iter().map(|c| (base, &c.1)).collect();
        NodeStats::fit(changed.iter().map(|c| &c.1).chain([base]), &steps)
    }
}
