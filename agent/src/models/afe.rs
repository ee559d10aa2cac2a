//! The Action Feature Extractor (paper §III-B) and the classifier it is trained with.
//!
//! F_ij = Up(E(s_j) − E(s_i)), with E the [`StateEncoder`] (one encoder for both states) and Up
//! the up-sampling layers to the action feature (4096 numbers, as in the paper). Three
//! departures from the paper's text, each measured (README, "what changed"):
//! - *One encoder for both states.* The paper's "two GNNs" are the two applications of one
//!   encoder in its reference implementation; with two independent encoders,
//!   E₁(s) − E₂(s') is dominated by E₁(s) − E₂(s), which says nothing about the action.
//! - *A signed difference, node by node*, not |E(s_i) − E(s_j)| of pooled vectors: opening and
//!   closing a door are different actions, and E(s3) − E(s1) = (E(s2) − E(s1)) + (E(s3) − E(s2))
//!   holds exactly.
//! - *A linear up-sampling* by default (`relu_up: false`; the paper has ReLU between its
//!   layers): then F13 = F12 + F23 holds exactly for paths of any length, not only for the
//!   triplets the additivity loss sees, and CAG decomposes a ten-action task feature as well as
//!   a two-action one. Measured on Dataset-I: CAG recall@10 77% linear (after two epochs), 69%
//!   with ReLU (the best of four). The features stay a nonlinear function of the states through
//!   the encoder.
//!
//! The [`Classifier`] (a down-sampling MLP and a head over the four one-hot blocks) gives
//! logits per block, trained with a softmax cross-entropy per block.

use burn::nn::Linear;
use burn::prelude::*;

use super::encoder::{ModelConfig, StateEncoder, mlp, run};
use super::featurize::GraphTensors;
use super::parts::PARTS_LEN;

/// The Action Feature Extractor.
#[derive(Module, Debug)]
pub struct Afe {
    encoder: StateEncoder,
    up: Vec<Linear>,
    relu_up: bool,
}

impl Afe {
    /// A freshly initialised AFE.
    pub fn new(config: &ModelConfig, device: &Device) -> Afe {
        let sizes: Vec<usize> = [StateEncoder::width(config)]
            .into_iter()
            .chain(config.up.iter().copied())
            .chain([config.feature])
            .collect();
        Afe {
            encoder: StateEncoder::new(config, device),
            up: mlp(&sizes, device),
            relu_up: config.relu_up,
        }
    }

    /// The action features [batch, feature] of going from each graph of `from` to the same graph of `to`.
    pub fn forward(&self, from: &GraphTensors, to: &GraphTensors) -> Tensor<2> {
        self.features(self.encode(from), self.encode(to))
    }

    /// Encoded states (a planner encodes a task's goal once).
    pub fn encode(&self, g: &GraphTensors) -> Tensor<2> {
        self.encoder.forward(g)
    }

    /// A triplet's F12, F23 and F13 from its three encoded states, the three differences
    /// through the up-sampling in one pass.
    pub fn triplet(
        &self,
        e1: Tensor<2>,
        e2: Tensor<2>,
        e3: Tensor<2>,
    ) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
        let n = e1.dims()[0];
        let f = self.features(
            Tensor::cat(vec![e1.clone(), e2.clone(), e1], 0),
            Tensor::cat(vec![e2, e3.clone(), e3], 0),
        );
        (
            f.clone().narrow(0, 0, n),
            f.clone().narrow(0, n, n),
            f.narrow(0, 2 * n, n),
        )
    }

    /// Action features from encoded states.
    pub fn features(&self, from: Tensor<2>, to: Tensor<2>) -> Tensor<2> {
        if !self.relu_up {
            return self.up.iter().fold(to - from, |x, layer| layer.forward(x));
        }
        run(&self.up, to - from)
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
        let sizes: Vec<usize> = [config.feature]
            .into_iter()
            .chain(config.down.iter().copied())
            .chain([PARTS_LEN])
            .collect();
        Classifier {
            layers: mlp(&sizes, device),
        }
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
        AfeModel {
            afe: Afe::new(config, device),
            classifier: Classifier::new(config, device),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::encoder::test_support::{one_object_changed, small, tensors};
    use crate::models::loss::block_cross_entropy;
    use crate::models::parts::{PART_OFFSETS, PART_SIZES, right_per_block};
    use burn::optim::{AdamConfig, GradientsParams};

    #[test]
    fn shapes_and_a_feature_that_adds_up_before_the_up_sampling() {
        let device = Device::flex();
        device.seed(4);
        let (base, changed) = one_object_changed();
        let (a, b) = (
            tensors([&base, &changed[0].1], &device),
            tensors([&changed[0].1, &base], &device),
        );
        let afe = Afe::new(&small(), &device);
        let f = afe.forward(&a, &b);
        assert_eq!(f.dims(), [2, 64]);
        assert_eq!(
            Classifier::new(&small(), &device).forward(f).dims(),
            [2, PARTS_LEN]
        );
        // A triplet's three features in one pass are the features of its three pairs.
        let (f12, f23, f13) = afe.triplet(
            afe.encode(&tensors([&base], &device)),
            afe.encode(&tensors([&changed[0].1], &device)),
            afe.encode(&tensors([&changed[1].1], &device)),
        );
        for (fused, from, to) in [(f12, 0, 1), (f23, 1, 2), (f13, 0, 2)] {
            let graphs = [&base, &changed[0].1, &changed[1].1];
            let alone = afe.forward(
                &tensors([graphs[from]], &device),
                &tensors([graphs[to]], &device),
            );
            assert!((fused - alone).abs().max().into_scalar::<f32>() < 1e-4);
        }
        // The encodings' differences add up exactly: E(s3) − E(s1) = (E(s2) − E(s1)) + (E(s3) − E(s2)).
        let (e1, e2, e3) = (
            afe.encode(&tensors([&base], &device)),
            afe.encode(&tensors([&changed[0].1], &device)),
            afe.encode(&tensors([&changed[1].1], &device)),
        );
        let gap = ((e2.clone() - e1.clone()) + (e3.clone() - e2) - (e3 - e1))
            .abs()
            .max()
            .into_scalar::<f32>();
        assert!(gap < 1e-5);
    }

    #[test]
    fn a_tiny_afe_names_the_one_object_that_changed() {
        let device = Device::flex().autodiff();
        device.seed(5);
        let (base, changed) = one_object_changed();
        let before: Vec<&_> = changed.iter().map(|_| &base).collect();
        let after: Vec<&_> = changed.iter().map(|c| &c.1).collect();
        let all: Vec<&_> = before.iter().chain(&after).copied().collect();
        let _ = all;
        let stats = crate::models::encoder::test_support::change_stats(&base, &changed);
        let batch = |g: &[&tal_proto::v1::SceneGraph]| {
            crate::models::featurize::GraphBatch::tensors(g.iter().copied(), &stats, &device)
        };
        let (from, to) = (batch(&before), batch(&after));
        // Only the object block is asked for: which object changed.
        let mut targets = vec![0f32; changed.len() * PARTS_LEN];
        for (k, (object, _)) in changed.iter().enumerate() {
            targets[k * PARTS_LEN + PART_OFFSETS[1] + object] = 1.0;
        }
        let targets = Tensor::<2>::from_data(
            TensorData::new(targets, [changed.len(), PARTS_LEN]),
            &device,
        );
        let mask: Vec<f32> = (0..PARTS_LEN)
            .map(|c| (PART_OFFSETS[1]..PART_OFFSETS[1] + PART_SIZES[1]).contains(&c) as u8 as f32)
            .collect();
        let mask = Tensor::<2>::from_data(TensorData::new(mask, [1, PARTS_LEN]), &device);
        let mut model = AfeModel::new(&small(), &device);
        let mut optim = AdamConfig::new().init();
        for _ in 0..200 {
            // Other blocks' logits are pushed far down so that only the object block counts.
            let logits = model.classifier.forward(model.afe.forward(&from, &to)) * mask.clone()
                - (mask.clone().neg() + 1.0) * 1e3;
            let loss = block_cross_entropy(logits, targets.clone());
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(3e-3, model, grads);
        }
        let logits = model
            .classifier
            .forward(model.afe.forward(&from, &to))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for (k, (object, _)) in changed.iter().enumerate() {
            let row = &logits[k * PARTS_LEN..(k + 1) * PARTS_LEN];
            assert!(
                right_per_block(row, [0, *object, 0, 0])[1],
                "pair {k}: object {object} not named"
            );
        }
    }
}
