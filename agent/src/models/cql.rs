//! CQL, conservative Q-learning (Kumar et al. 2020, the discrete form; paper §IV-B-1): the
//! baseline that learns values instead of imitating. Its network is the APN's, with the four
//! outputs read as four Q-tables (action name, object 1, object 2, state); the training split's
//! paths are its fixed replay buffer, rewarded by the paper's Eq. 16 (`harness/samples.rs`).
//!
//! The four heads share one TD target, as in action-branching Q-learning (Tavakoli et al.
//! 2018): y = r + γ (1 − done) · ¼ Σ_b max_x Q'_b(s', x), with Q' a target network copied from
//! the online one every `target_update` steps (the DQN target that the CQL paper uses; d3rlpy's
//! DiscreteCQL takes the double-DQN one). Each head regresses its data action's value onto y
//! with a Huber loss (d3rlpy's), and the conservative term is, per head,
//! log Σ_x exp Q_b(s, x) − Q_b(s, a_b): pushing down every value while pushing up the data's.
//! An action's value is the sum of its four parts' (the paper's acting rule).
//!
//! Defaults where the TAL paper is silent, and why:
//! - γ = 0.99 and batch 32, as d3rlpy's DiscreteCQL.
//! - α = 100: the CQL paper's discrete experiments (Atari) have rewards of order one (clipped),
//!   for which d3rlpy's α = 1 is set; Eq. 16's reach 100. The TD error grows with the rewards,
//!   while the conservative term, a cross-entropy, does not, so α is scaled with them. Measured
//!   on Dataset-I validation (seed 0, two epochs; top-1 on all of it, R_S on 120 tasks): α = 1
//!   gives 6.9 % and 1.7 %, α = 10 gives 66.1 % and 45.0 %, α = 100 gives 73.6 % and 52.5 %.
//! - Our learning rate and its cosine schedule (d3rlpy's 6.25e-5 is for its million steps; a run
//!   here is a few thousand).
//! - The target copied every 100 steps: d3rlpy copies every 8000 of its million steps, 125
//!   copies a run, and each copy carries values one more step back from the goal, on paths of
//!   up to 10 steps here. Copied every 1000 steps (α = 1), top-1 was 9 % after one epoch.

use burn::prelude::*;

use super::apn::Apn;
use super::encoder::ModelConfig;
use super::featurize::GraphTensors;
use super::loss::block_cross_entropy;
use super::parts::{PART_OFFSETS, PART_SIZES, PARTS_LEN};

/// CQL's Q-network: the APN's shape, its outputs read as values.
#[derive(Module, Debug)]
pub struct QNetwork {
    net: Apn,
}

impl QNetwork {
    /// A freshly initialised Q-network.
    pub fn new(config: &ModelConfig, device: &Device) -> QNetwork {
        QNetwork {
            net: Apn::new(config, device),
        }
    }

    /// Encoded states (a planner encodes a task's goal once).
    pub fn encode(&self, g: &GraphTensors) -> Tensor<2> {
        self.net.encode(g)
    }

    /// The four heads' values [batch, PARTS_LEN] of every part, from encoded current and goal
    /// states.
    pub fn q_values(&self, current: Tensor<2>, goal: Tensor<2>) -> Tensor<2> {
        self.net.logits(current, goal)
    }

    /// The network itself (what a policy plans with: [`Apn::logits`] are these values).
    pub fn into_network(self) -> Apn {
        self.net
    }
}

/// Per head, the value of the data's action: [batch, 4], for `taken` the actions' one-hots.
pub fn taken_values(q: Tensor<2>, taken: Tensor<2>) -> Tensor<2> {
    let picked = q * taken;
    Tensor::cat(
        PART_OFFSETS
            .iter()
            .zip(PART_SIZES)
            .map(|(&start, size)| picked.clone().narrow(1, start, size).sum_dim(1))
            .collect(),
        1,
    )
}

/// The TD loss: Σ_b mean over rows of Huber(Q_b(s, a_b) − y), with `targets` [batch, 4] the
/// TD target of each row, repeated for each head.
pub fn td_loss(q: Tensor<2>, taken: Tensor<2>, targets: Tensor<2>) -> Tensor<1> {
    let rows = q.dims()[0].max(1) as f32;
    let error = (taken_values(q, taken) - targets).abs();
    let inner = error.clone().clamp_max(1.0);
    // Huber with δ = 1: ½e² within 1, e − ½ beyond.
    (inner.clone().powi_scalar(2) * 0.5 + error - inner).sum() / rows
}

/// The conservative term: Σ_b mean over rows of log Σ_x exp Q_b(s, x) − Q_b(s, a_b).
///
/// log Σ exp Q − Q_a is exactly −log softmax(Q)_a, so the term is the per-block cross-entropy
/// of the values against the data's action.
pub fn conservative_penalty(q: Tensor<2>, taken: Tensor<2>) -> Tensor<1> {
    block_cross_entropy(q, taken)
}

/// The TD targets of a batch, four per row (one per head): `next_values` are the target
/// network's [`PARTS_LEN`] values of each row's next state (towards its goal), `rewards` and
/// `done` the rows' Eq. 16 reward and whether the next state is the goal.
pub fn td_targets(next_values: &[f32], rewards: &[f32], done: &[bool], gamma: f32) -> Vec<f32> {
    next_values
        .chunks(PARTS_LEN)
        .zip(rewards.iter().zip(done))
        .flat_map(|(row, (&r, &d))| {
            let best: f32 = PART_OFFSETS
                .iter()
                .zip(PART_SIZES)
                .map(|(&start, size)| {
                    row[start..start + size]
                        .iter()
                        .copied()
                        .fold(f32::NEG_INFINITY, f32::max)
                })
                .sum::<f32>()
                / 4.0;
            let y = if d { r } else { r + gamma * best };
            [y; 4]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::loss::tests::value;
    use crate::models::parts::one_hot;
    use tal_vocab::ActionSpace;

    fn t(rows: &[Vec<f32>]) -> Tensor<2> {
        let rows: Vec<&[f32]> = rows.iter().map(Vec::as_slice).collect();
        crate::models::loss::tests::t(&rows)
    }

    fn arbitrary_values(rows: usize) -> Vec<Vec<f32>> {
        (0..rows)
            .map(|r| {
                (0..PARTS_LEN)
                    .map(|i| ((i * 37 + r * 13) % 17) as f32 * 0.7 - 3.0)
                    .collect()
            })
            .collect()
    }

    #[test]
    fn the_conservative_term_is_logsumexp_minus_the_data_value_per_head_and_not_zero() {
        let space = ActionSpace::new();
        let actions = [space.executable()[0], space.executable()[400]];
        let q = arbitrary_values(2);
        let taken: Vec<Vec<f32>> = actions.iter().map(|&a| one_hot(&space, a)).collect();
        let mut expected = 0.0f64;
        for (row, hot) in q.iter().zip(&taken) {
            for b in 0..4 {
                let block = &row[PART_OFFSETS[b]..PART_OFFSETS[b] + PART_SIZES[b]];
                let lse = block.iter().map(|&x| (x as f64).exp()).sum::<f64>().ln();
                let data: f64 = block
                    .iter()
                    .zip(&hot[PART_OFFSETS[b]..PART_OFFSETS[b] + PART_SIZES[b]])
                    .map(|(&x, &h)| (x * h) as f64)
                    .sum();
                expected += lse - data;
            }
        }
        expected /= 2.0;
        let got = value(conservative_penalty(t(&q), t(&taken)));
        assert!((got as f64 - expected).abs() < 1e-3, "{got} vs {expected}");
        // Taken over the data's value alone the term would be identically zero.
        assert!(got > 1.0, "a real penalty over every action's value: {got}");
    }

    #[test]
    fn the_td_loss_is_huber_on_each_heads_data_value() {
        let space = ActionSpace::new();
        let a = space.executable()[7];
        let q = arbitrary_values(1);
        let hot = one_hot(&space, a);
        let data = taken_values(t(&q), t(std::slice::from_ref(&hot)))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        // Targets 0.5 above the first head's value, 3 below the others': ½·0.25 + 3 × 2.5.
        let targets = vec![data[0] + 0.5, data[1] - 3.0, data[2] - 3.0, data[3] - 3.0];
        let got = value(td_loss(t(&q), t(&[hot]), t(&[targets])));
        assert!((got - (0.125 + 7.5)).abs() < 1e-4, "{got}");
    }

    #[test]
    fn td_targets_bootstrap_the_mean_of_the_heads_maxima_unless_done() {
        let mut row = vec![0.0f32; PARTS_LEN];
        for (b, best) in [4.0, 8.0, -2.0, 2.0].into_iter().enumerate() {
            row[PART_OFFSETS[b] + 1] = best;
            row[PART_OFFSETS[b]] = best - 10.0;
        }
        // Block 2's maximum is its 0s (−2 only on class 1): 4, 8, 0, 2 → mean 3.5.
        let next = [row.clone(), row].concat();
        let y = td_targets(&next, &[1.0, 100.0], &[false, true], 0.5);
        assert_eq!(y, vec![2.75, 2.75, 2.75, 2.75, 100.0, 100.0, 100.0, 100.0]);
    }
}
