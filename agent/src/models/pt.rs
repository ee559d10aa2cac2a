//! The Plan Transformer (paper §IV-B-4), the imitation baseline with a memory: a GPT-style
//! transformer (Radford et al. 2018) whose prompt is the goal state, followed by the last
//! states and actions of the plan, at most [`CONTEXT`] steps (the paper's 5), that predicts the
//! current action's four parts with the same per-block cross-entropy as the APN.
//!
//! Tokens, in order: the goal, then s_0, a_0, s_1, a_1, ..., s_c (the current state last), each
//! state the APN's encoding of it (the same [`StateEncoder`], so the GNN has the APN's
//! structure and settings, as the paper says) mapped to `d_model`, each action the sum of its
//! four parts' embeddings, each position its own learned embedding. Attention is causal (a
//! token sees itself and those before it), so the output at the current state's token depends on
//! the goal and the past only; its final layer-normed vector feeds the APN's four heads.
//!
//! The shape (`TransformerShape`): 3 layers and dropout 0.1 as the Decision Transformer's
//! (Chen et al. 2021) settings, pre-norm as GPT-2; width 256 with 4 heads, twice the Decision
//! Transformer's 128, since one state token carries 36 objects' encodings (2304 numbers).

use burn::nn::transformer::{
    TransformerEncoder, TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::nn::{Embedding, EmbeddingConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;

use super::apn::{part_heads, part_logits};
use super::encoder::{ModelConfig, StateEncoder, TransformerShape};
use super::featurize::GraphTensors;
use super::parts::{PARTS_LEN, one_hot};
use tal_vocab::ActionSpace;

/// States a prompt holds, the current one included (paper: a trajectory of at most 5).
pub const CONTEXT: usize = 5;
/// Tokens of a full prompt: the goal, [`CONTEXT`] states and the actions between them.
pub const TOKENS: usize = 2 * CONTEXT;

/// The Plan Transformer.
#[derive(Module, Debug)]
pub struct PlanTransformer {
    encoder: StateEncoder,
    /// Width of every token.
    d_model: usize,
    goal_token: Linear,
    state_token: Linear,
    action_token: Linear,
    position: Embedding,
    transformer: TransformerEncoder,
    norm: LayerNorm,
    name: Vec<Linear>,
    object: Vec<Linear>,
    second: Vec<Linear>,
    state: Vec<Linear>,
}

impl PlanTransformer {
    /// A freshly initialised Plan Transformer.
    pub fn new(config: &ModelConfig, device: &Device) -> PlanTransformer {
        let shape = &config.transformer;
        let d = shape.d_model;
        let width = StateEncoder::width(config);
        let [name, object, second, state] = part_heads(d, config.head_hidden, device);
        PlanTransformer {
            encoder: StateEncoder::new(config, device),
            d_model: d,
            goal_token: LinearConfig::new(width, d).init(device),
            state_token: LinearConfig::new(width, d).init(device),
            action_token: LinearConfig::new(PARTS_LEN, d).init(device),
            position: EmbeddingConfig::new(TOKENS, d).init(device),
            transformer: transformer(shape, device),
            norm: LayerNormConfig::new(d).init(device),
            name,
            object,
            second,
            state,
        }
    }

    /// Encoded states [graphs, width] (goals and steps alike; a planner encodes each once).
    pub fn encode(&self, g: &GraphTensors) -> Tensor<2> {
        self.encoder.forward(g)
    }

    /// The four blocks' logits [batch, PARTS_LEN] of each row's current action.
    ///
    /// - `goal`: [batch, width], the encoded goals.
    /// - `states`: [batch, CONTEXT, width], row b's `lengths[b]` states oldest first, the
    ///   current one last; the slots after it are never attended to (anything may fill them).
    /// - `actions`: [batch, CONTEXT − 1, PARTS_LEN], the one-hots of the actions between them
    ///   (the slots from `lengths[b] − 1` on likewise unread).
    pub fn logits(
        &self,
        goal: Tensor<2>,
        states: Tensor<3>,
        actions: Tensor<3>,
        lengths: &[usize],
    ) -> Tensor<2> {
        let [batch, _, _] = states.dims();
        let d = self.d_model;
        let goal = self.goal_token.forward(goal).reshape([batch, 1, d]);
        let states = self.state_token.forward(states);
        let tokens = window_tokens(
            goal,
            vec![states],
            self.action_token.forward(actions),
            &self.position,
        );
        let current: Vec<usize> = lengths.iter().map(|&n| current_token(n)).collect();
        part_logits(
            causal_outputs(&self.transformer, &self.norm, tokens, &current),
            [&self.name, &self.object, &self.second, &self.state],
        )
    }
}

/// The transformer of a decision-making model of this shape: pre-norm as GPT-2, the
/// feed-forward block 4 times the width.
pub fn transformer(shape: &TransformerShape, device: &Device) -> TransformerEncoder {
    let d = shape.d_model;
    TransformerEncoderConfig::new(d, 4 * d, shape.heads, shape.layers)
        .with_dropout(shape.dropout)
        .with_norm_first(true)
        .init(device)
}

/// A decision-making transformer's tokens [batch, 1 + k · steps − 1, d] with their learned
/// positions: the goal [batch, 1, d], then per step of the window its `per_step` tokens (each
/// [batch, steps, d], in order) and its action (`actions`: [batch, steps − 1, d]; the current
/// step, the last, has none yet).
pub fn window_tokens(
    goal: Tensor<3>,
    per_step: Vec<Tensor<3>>,
    actions: Tensor<3>,
    position: &Embedding,
) -> Tensor<3> {
    let [batch, steps, d] = per_step[0].dims();
    let device = goal.device();
    let len = (per_step.len() + 1) * steps;
    // A zero action after the last step, so that every step has the same tokens.
    let actions = Tensor::cat(vec![actions, Tensor::zeros([batch, 1, d], &device)], 1);
    let steps = Tensor::stack::<4>(per_step.into_iter().chain([actions]).collect(), 2)
        .reshape([batch, len, d])
        .narrow(1, 0, len - 1);
    let positions = Tensor::<1, Int>::arange(0..len as i64, &device)
        .reshape([1, len])
        .expand([batch, len]);
    Tensor::cat(vec![goal, steps], 1) + position.forward(positions)
}

/// The final layer-normed output [batch, d] at token `current[b]` of each row of `tokens`
/// [batch, tokens, d], attention causal (a token sees itself and those before it): what a
/// decision-making transformer (PT, Meta-DT) reads its action off.
pub fn causal_outputs(
    transformer: &TransformerEncoder,
    norm: &LayerNorm,
    tokens: Tensor<3>,
    current: &[usize],
) -> Tensor<2> {
    let [batch, len, d] = tokens.dims();
    let device = tokens.device();
    let causal = Tensor::<2, Bool>::tril_mask([len, len], 0, &device).expand([batch, len, len]);
    let out = norm
        .forward(transformer.forward(TransformerEncoderInput::new(tokens).mask_attn(causal)))
        .reshape([batch * len, d]);
    let rows: Vec<i64> = current
        .iter()
        .enumerate()
        .map(|(b, &t)| (b * len + t) as i64)
        .collect();
    out.select(
        0,
        Tensor::<1, Int>::from_data(TensorData::new(rows, [batch]), &device),
    )
}

/// The `actions` input of [`PlanTransformer::logits`]: each row's actions as one-hots, oldest
/// first, zeros after them.
pub fn action_slots(space: &ActionSpace, rows: &[&[u32]], device: &Device) -> Tensor<3> {
    let mut hot = vec![0.0f32; rows.len() * (CONTEXT - 1) * PARTS_LEN];
    for (r, actions) in rows.iter().enumerate() {
        assert!(actions.len() < CONTEXT, "at most {} actions", CONTEXT - 1);
        for (k, &a) in actions.iter().enumerate() {
            let at = (r * (CONTEXT - 1) + k) * PARTS_LEN;
            hot[at..at + PARTS_LEN].copy_from_slice(&one_hot(space, a));
        }
    }
    Tensor::<1>::from_data(
        TensorData::new(hot, [rows.len() * (CONTEXT - 1) * PARTS_LEN]),
        device,
    )
    .reshape([rows.len(), CONTEXT - 1, PARTS_LEN])
}

/// The token of the current state in a prompt of `states` states (1..=[`CONTEXT`]).
pub fn current_token(states: usize) -> usize {
    assert!(
        (1..=CONTEXT).contains(&states),
        "a prompt holds 1 to {CONTEXT} states, not {states}"
    );
    2 * states - 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::encoder::test_support::{
        house, learn_actions, one_object_changed, small, tensors,
    };
    use crate::models::featurize::GraphBatch;

    fn values(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn the_current_token_sees_the_past_and_never_the_unused_slots() {
        let device = Device::flex();
        device.seed(11);
        let pt = PlanTransformer::new(&small(), &device);
        let (a, b) = (house(0), house(1));
        let enc = pt.encode(&tensors([&a, &b], &device));
        let (ea, eb) = (enc.clone().narrow(0, 0, 1), enc.narrow(0, 1, 1));
        // Two states: [a, b, filler...]; the fillers differ between the two calls.
        let fill = |x: Tensor<2>| -> Tensor<3> {
            Tensor::cat(vec![ea.clone(), eb.clone(), x.clone(), x.clone(), x], 0).unsqueeze()
        };
        let run = |states: Tensor<3>, actions: Tensor<3>, n: usize| {
            values(pt.logits(ea.clone(), states, actions, &[n]))
        };
        let space = ActionSpace::new();
        let acted = action_slots(&space, &[&[space.executable()[3]]], &device);
        let first = run(fill(ea.clone()), acted.clone(), 2);
        let again = run(fill(eb.clone()), acted.clone(), 2);
        assert!(
            first.iter().zip(&again).all(|(x, y)| (x - y).abs() < 1e-5),
            "slots after the current state change nothing"
        );
        // The past does matter: another first action, or another first state, changes the output.
        let other = run(fill(ea.clone()), action_slots(&space, &[&[]], &device), 2);
        assert!(first.iter().zip(&other).any(|(x, y)| (x - y).abs() > 1e-4));
        let states: Tensor<3> = Tensor::cat(
            vec![eb.clone(), eb.clone(), ea.clone(), ea.clone(), ea.clone()],
            0,
        )
        .unsqueeze();
        let moved = run(states, acted, 2);
        assert!(first.iter().zip(&moved).any(|(x, y)| (x - y).abs() > 1e-4));
        assert_eq!(current_token(1), 1);
        assert_eq!(current_token(CONTEXT), TOKENS - 1);
    }

    #[test]
    fn a_tiny_plan_transformer_learns_an_action_that_only_the_history_tells() {
        // The same current state and goal, with two different last actions: the action to learn
        // is the last one repeated, so only the history can tell the two rows apart.
        let device = Device::flex().autodiff();
        device.seed(12);
        let space = ActionSpace::new();
        let (base, changed) = one_object_changed();
        let stats = crate::models::encoder::test_support::change_stats(&base, &changed);
        let g = GraphBatch::tensors([&base, &changed[0].1], &stats, &device);
        let want = [space.executable()[0], space.executable()[400]];
        let actions = action_slots(&space, &[&want[..1], &want[1..]], &device);
        let pt = PlanTransformer::new(&small(), &device);
        let width = StateEncoder::width(&small());
        let forward = |pt: &PlanTransformer| {
            let enc = pt.encode(&g);
            let (goal, now) = (enc.clone().narrow(0, 0, 1), enc.narrow(0, 1, 1));
            let states = Tensor::cat(vec![now; 2 * CONTEXT], 0).reshape([2, CONTEXT, width]);
            let goals = Tensor::cat(vec![goal.clone(), goal], 0);
            pt.logits(goals, states, actions.clone(), &[2, 2])
        };
        learn_actions(pt, &want, forward);
    }
}
