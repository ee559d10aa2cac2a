//! The two networks of TAL.
//!
//! - [`Afe`], the Action Feature Extractor: two graph encoders, |GNN₁(s_i) − GNN₂(s_j)|, and an
//!   up-sampling MLP (ReLU) to the action feature (4096 numbers in the paper). Its
//!   [`Classifier`] (a down-sampling MLP and a head over the four one-hot blocks) trains it.
//! - [`Apn`], the Action Proposal Network: one encoder shared by the current and the goal state,
//!   h1 = ReLU(MLP(|GNN(s_c) − GNN(s_g)|)); a softmax head for the action name, then heads for
//!   object 1, object 2 and the state from concat(P_name, h1). An action's score is the sum of
//!   its four probabilities.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};

use super::featurize::GraphTensors;
use super::gnn::{EncoderConfig, GraphEncoder};
use super::parts::{PART_SIZES, PARTS_LEN};

/// Shapes of both networks.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelConfig {
    /// The graph encoders.
    pub encoder: EncoderConfig,
    /// Hidden sizes of the AFE's up-sampling MLP, before the feature layer.
    pub up: Vec<usize>,
    /// The action feature's size (paper: 4096).
    pub feature: usize,
    /// Hidden sizes of the classifier's down-sampling MLP.
    pub down: Vec<usize>,
    /// Size of the APN's h1.
    pub proposal_hidden: usize,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig { encoder: EncoderConfig::default(), up: vec![1024], feature: 4096, down: vec![1024, 256], proposal_hidden: 256 }
    }
}

fn mlp(sizes: &[usize], device: &Device) -> Vec<Linear> {
    sizes.windows(2).map(|w| LinearConfig::new(w[0], w[1]).init(device)).collect()
}

/// ReLU between layers, none after the last.
fn run(layers: &[Linear], mut x: Tensor<2>) -> Tensor<2> {
    for (i, layer) in layers.iter().enumerate() {
        x = layer.forward(x);
        if i + 1 < layers.len() {
            x = relu(x);
        }
    }
    x
}

/// The Action Feature Extractor.
#[derive(Module, Debug)]
pub struct Afe {
    before: GraphEncoder,
    after: GraphEncoder,
    up: Vec<Linear>,
}

impl Afe {
    /// A freshly initialised AFE.
    pub fn new(config: &ModelConfig, device: &Device) -> Afe {
        let sizes: Vec<usize> = [config.encoder.hidden].into_iter().chain(config.up.iter().copied()).chain([config.feature]).collect();
        Afe {
            before: GraphEncoder::new(&config.encoder, device),
            after: GraphEncoder::new(&config.encoder, device),
            up: mlp(&sizes, device),
        }
    }

    /// The action features [batch, feature] of going from each graph of `from` to the same graph of `to`.
    pub fn forward(&self, from: &GraphTensors, to: &GraphTensors) -> Tensor<2> {
        self.features(self.encode_from(from), self.encode_to(to))
    }

    /// The first encoder's state vectors (for the state an action starts from).
    pub fn encode_from(&self, g: &GraphTensors) -> Tensor<2> {
        self.before.forward(g)
    }

    /// The second encoder's state vectors (for the state an action ends in).
    pub fn encode_to(&self, g: &GraphTensors) -> Tensor<2> {
        self.after.forward(g)
    }

    /// A triplet's F12, F23 and F13, from four encoder passes rather than six (F13 reuses the
    /// encodings of s1 and s3).
    pub fn triplet(&self, s1: &GraphTensors, s2: &GraphTensors, s3: &GraphTensors) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
        let (from1, from2) = (self.encode_from(s1), self.encode_from(s2));
        let (to2, to3) = (self.encode_to(s2), self.encode_to(s3));
        (self.features(from1.clone(), to2), self.features(from2, to3.clone()), self.features(from1, to3))
    }

    /// Action features from already encoded states.
    pub fn features(&self, from: Tensor<2>, to: Tensor<2>) -> Tensor<2> {
        run(&self.up, (from - to).abs())
    }
}

/// The AFE's training head: action features to the logits of the four one-hot blocks.
#[derive(Module, Debug)]
pub struct Classifier {
    layers: Vec<Linear>,
}

impl Classifier {
    /// A freshly initialised classifier.
    pub fn new(config: &ModelConfig, device: &Device) -> Classifier {
        let sizes: Vec<usize> = [config.feature].into_iter().chain(config.down.iter().copied()).chain([PARTS_LEN]).collect();
        Classifier { layers: mlp(&sizes, device) }
    }

    /// Logits [batch, PARTS_LEN].
    pub fn forward(&self, features: Tensor<2>) -> Tensor<2> {
        run(&self.layers, features)
    }
}

/// The AFE with the classifier it is trained with (the classifier also reports its accuracy).
#[derive(Module, Debug)]
pub struct AfeModel {
    /// The feature extractor.
    pub afe: Afe,
    /// Its training head.
    pub classifier: Classifier,
}

impl AfeModel {
    /// A freshly initialised AFE and classifier.
    pub fn new(config: &ModelConfig, device: &Device) -> AfeModel {
        AfeModel { afe: Afe::new(config, device), classifier: Classifier::new(config, device) }
    }
}

/// The Action Proposal Network.
#[derive(Module, Debug)]
pub struct Apn {
    encoder: GraphEncoder,
    h1: Linear,
    name: Linear,
    object: Linear,
    second: Linear,
    state: Linear,
}

impl Apn {
    /// A freshly initialised APN.
    pub fn new(config: &ModelConfig, device: &Device) -> Apn {
        let (h, p) = (config.encoder.hidden, config.proposal_hidden);
        let head = |out: usize| LinearConfig::new(p + PART_SIZES[0], out).init(device);
        Apn {
            encoder: GraphEncoder::new(&config.encoder, device),
            h1: LinearConfig::new(h, p).init(device),
            name: LinearConfig::new(p, PART_SIZES[0]).init(device),
            object: head(PART_SIZES[1]),
            second: head(PART_SIZES[2]),
            state: head(PART_SIZES[3]),
        }
    }

    /// The four blocks' probabilities, concatenated [batch, PARTS_LEN], for reaching each
    /// graph of `goal` from the same graph of `current`.
    pub fn forward(&self, current: &GraphTensors, goal: &GraphTensors) -> Tensor<2> {
        self.heads(self.encode(current), self.encode(goal))
    }

    /// The shared encoder's state vectors (a planner encodes a task's goal once).
    pub fn encode(&self, g: &GraphTensors) -> Tensor<2> {
        self.encoder.forward(g)
    }

    /// The four blocks' probabilities from encoded current and goal states.
    pub fn heads(&self, current: Tensor<2>, goal: Tensor<2>) -> Tensor<2> {
        let h1 = relu(self.h1.forward((current - goal).abs()));
        let p_name = softmax(self.name.forward(h1.clone()), 1);
        let conditioned = Tensor::cat(vec![p_name.clone(), h1], 1);
        let p = |head: &Linear| softmax(head.forward(conditioned.clone()), 1);
        Tensor::cat(vec![p_name.clone(), p(&self.object), p(&self.second), p(&self.state)], 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::featurize::GraphBatch;
    use crate::learn::loss::bce_on_probabilities;
    use crate::learn::parts::one_hot;
    use burn::optim::{AdamConfig, GradientsParams};
    use tal_proto::v1 as pb;
    use tal_server::scene::ActionSpace;

    fn small() -> ModelConfig {
        ModelConfig {
            encoder: EncoderConfig { hidden: 32, ..EncoderConfig::default() },
            up: vec![48],
            feature: 64,
            down: vec![32],
            proposal_hidden: 32,
        }
    }

    fn house(seed: u64) -> pb::SceneGraph {
        tal_server::service::convert::graph_to_proto(&tal_server::scene::Scene::new(seed).observe())
    }

    #[test]
    fn output_shapes() {
        let device = Device::flex();
        device.seed(4);
        let (a, b) = (house(0), house(1));
        let from = GraphBatch::new([&a, &b]).to_tensors(&device);
        let to = GraphBatch::new([&b, &a]).to_tensors(&device);
        let config = small();
        let features = Afe::new(&config, &device).forward(&from, &to);
        assert_eq!(features.dims(), [2, 64]);
        assert_eq!(Classifier::new(&config, &device).forward(features).dims(), [2, PARTS_LEN]);
        let p = Apn::new(&config, &device).forward(&from, &to);
        assert_eq!(p.dims(), [2, PARTS_LEN]);
        // Each block is a distribution, so the four blocks sum to 4.
        let sums = p.sum_dim(1).into_data().try_to_vec::<f32>().unwrap();
        assert!(sums.iter().all(|s| (s - 4.0).abs() < 1e-4), "{sums:?}");
    }

    #[test]
    fn a_tiny_apn_overfits_a_tiny_dataset() {
        let device = Device::flex().autodiff();
        device.seed(5);
        let space = ActionSpace::new();
        // Four (current, goal) pairs of different houses, each with its own action.
        let graphs: Vec<pb::SceneGraph> = (0..5).map(house).collect();
        let actions = [space.executable()[3], space.executable()[400], space.executable()[800], space.executable()[1000]];
        let current = GraphBatch::new(graphs[..4].iter()).to_tensors(&device);
        let goal = GraphBatch::new(graphs[1..].iter()).to_tensors(&device);
        let targets: Vec<f32> = actions.iter().flat_map(|&a| one_hot(&space, a)).collect();
        let targets = Tensor::<2>::from_data(TensorData::new(targets, [4, PARTS_LEN]), &device);
        let mut apn = Apn::new(&small(), &device);
        let mut optim = AdamConfig::new().init();
        let first = bce_on_probabilities(apn.forward(&current, &goal), targets.clone()).into_scalar::<f32>();
        for _ in 0..150 {
            let loss = bce_on_probabilities(apn.forward(&current, &goal), targets.clone());
            let grads = GradientsParams::from_grads(loss.backward(), &apn);
            apn = optim.step(1e-2, apn, grads);
        }
        let p = apn.forward(&current, &goal).into_data().try_to_vec::<f32>().unwrap();
        let last =
            bce_on_probabilities(Tensor::from_data(TensorData::new(p.clone(), [4, PARTS_LEN]), &device), targets).into_scalar::<f32>();
        assert!(last < first / 5.0, "loss {first} -> {last}");
        // Every part of every action is the most probable class of its block.
        for (k, &a) in actions.iter().enumerate() {
            let row = &p[k * PARTS_LEN..(k + 1) * PARTS_LEN];
            assert!(crate::learn::parts::right_in_every_block(row, crate::learn::parts::parts(&space, a)), "sample {k}");
        }
    }
}
