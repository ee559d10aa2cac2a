//! Meta-DT (paper §IV-B-3; Wang et al. 2024), the offline meta-RL baseline, zero-shot (no
//! prompt): a context-aware world model learned first, then a decision transformer fed the
//! context it infers at every step.
//!
//! - **The context model** ([`ContextModel`], the official `RNNContextEncoder` and
//!   `RewardDecoder`): the context encoder E(z | μ, s_g) reads the last [`HISTORY`] transitions
//!   μ before a step (state, action, reward), each part embedded by a linear map and ReLU to
//!   `context_dim`, with the goal's embedding beside them (the paper's adaptation b), through a
//!   GRU; its last output mapped linearly is z. The reward decoder R(r | s, a, z, s_g) is an MLP
//!   over the embedded state, action, goal and z whose output is the three classes of Eq. 16's
//!   reward (0, progress, completion; adaptation c). Transitions before the path's start are
//!   zeros, as the official ones are padded. It is trained alone, on the decoder's
//!   cross-entropy, and then frozen.
//! - **The decision transformer** ([`MetaDt`], the official `MetaDecisionTransformer`): tokens
//!   goal, then (R̂_t, s_t, a_t) for the last [`WINDOW`] steps, the current state last and no
//!   action after it. R̂ is the return to go (Eq. 16's rewards still to come on the path, over
//!   [`COMPLETION_REWARD`]); the state token is a linear map of [the state's encoding ‖ z of
//!   that step] (the official one first maps the state to `context_dim` numbers, which for a
//!   MuJoCo state of 17 is no loss, but would squeeze our 2304-number encodings of 36 objects
//!   into 16). The goal token is the paper's adaptation d. Attention is causal; the current
//!   state's output feeds the APN's four heads (adaptation a), trained with the per-block
//!   cross-entropy.
//! - **No layer norm on the token embeddings** (the official `embed_ln`, still here behind
//!   [`MetaDtShape::embed_norm`]). With it the transformer learned nothing: one epoch on
//!   Dataset-I ended at validation top-1 0.9 %, the majority class's, and over the same 300 real
//!   batches (`tal-agent bench metadt-variants`) its loss stayed at 7.37 where without it the
//!   loss fell to 5.95, as PT's did to 6.05. A state token differs from the next in a few
//!   objects' numbers among 2304; normalising each embedding seems to keep that difference from
//!   growing.
//!
//! Departures, each because of this setting: states are the APN's state encoding ([`StateEncoder`],
//! the GNN every baseline shares) where the paper's Meta-DT has a ResNet-18 over its inputs; the
//! transformer is PT's shape (3 layers, 4 heads, width 256) where the paper's has 6 layers and
//! width 1024, to train on two CPU cores; the window is PT's 5 steps (the official 20 is longer
//! than every training path); positions are learned per token of the window, not per absolute
//! time step (plans run to 60 steps, training paths to 10, so later time steps would never have
//! been trained); the official world model also decodes the next state, which the paper leaves
//! out and so do we. At planning time R̂ starts at the highest return to go of the training
//! split ([`MetaDt::target_return`], the Decision Transformer's convention) and falls by each
//! reward received.

use burn::module::Param;
use burn::nn::gru::{Gru, GruConfig};
use burn::nn::transformer::TransformerEncoder;
use burn::nn::{Embedding, EmbeddingConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use super::apn::{part_heads, part_logits};
use super::encoder::{ModelConfig, StateEncoder, mlp, run};
use super::featurize::GraphTensors;
use super::parts::PARTS_LEN;
use super::pt::{causal_outputs, transformer, window_tokens};
use crate::harness::samples::{COMPLETION_REWARD, PROGRESS_REWARD};

/// Transitions the context encoder reads before a step (the official context horizon).
pub const HISTORY: usize = 4;
/// Steps of the decision transformer's window, the current one included (PT's 5).
pub const WINDOW: usize = super::pt::CONTEXT;
/// Tokens of a full window: the goal, and (R̂, s, a) per step without the current step's action.
pub const TOKENS: usize = 3 * WINDOW;
/// Eq. 16's reward values, one class each.
pub const REWARD_CLASSES: usize = 3;

/// Meta-DT's shape beyond the transformer's (which is PT's). The three switches are Meta-DT's
/// as we train it by default; `tal-agent bench metadt-variants` turns them to measure what each
/// brings (the table in the module comment).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct MetaDtShape {
    /// Size of the context z and of each embedded part of a transition (official: 16).
    pub context_dim: usize,
    /// The GRU's and the reward decoder's hidden size (official: 128).
    pub context_hidden: usize,
    /// The official layer norm on every token embedding (`embed_ln`; off: see the module
    /// comment).
    pub embed_norm: bool,
    /// Whether the state tokens carry each step's z (off: zeros in its place).
    pub context_tokens: bool,
    /// Whether the R̂ tokens carry the return to go (off: zeros in its place).
    pub return_tokens: bool,
}

impl Default for MetaDtShape {
    fn default() -> Self {
        MetaDtShape {
            context_dim: 16,
            context_hidden: 128,
            embed_norm: false,
            context_tokens: true,
            return_tokens: true,
        }
    }
}

/// The class of an Eq. 16 reward: 0 for none, 1 for progress, 2 for completion.
pub fn reward_class(reward: f32) -> usize {
    if reward >= COMPLETION_REWARD {
        2
    } else if reward >= PROGRESS_REWARD {
        1
    } else {
        0
    }
}

/// Up to [`HISTORY`] transitions before each of a batch's steps, and the steps' goals: what the
/// context encoder reads. Row b's transitions are front-padded with zeros.
pub struct ContextInputs {
    /// [batch, HISTORY, width]: the encoded states the transitions start in.
    pub states: Tensor<3>,
    /// [batch, HISTORY, PARTS_LEN]: their actions' one-hots.
    pub actions: Tensor<3>,
    /// [batch, HISTORY, REWARD_CLASSES]: their rewards' classes, one-hot.
    pub rewards: Tensor<3>,
    /// [batch, width]: the encoded goals.
    pub goal: Tensor<2>,
}

/// One transition of a context.
pub struct ContextStep<'a> {
    /// The row of its start state among the encoded states.
    pub state_row: usize,
    /// Its action's one-hot.
    pub action: &'a [f32],
    /// Its Eq. 16 reward.
    pub reward: f32,
}

impl ContextInputs {
    /// The inputs of `contexts` (each at most [`HISTORY`] steps, oldest first), their states'
    /// rows taken from `states` [n, width] and their goals from `goal` [batch, width].
    pub fn new(states: Tensor<2>, contexts: &[Vec<ContextStep>], goal: Tensor<2>) -> ContextInputs {
        let [n, width] = states.dims();
        let device = states.device();
        let batch = contexts.len();
        // A zero row after the states stands for the padding.
        let padded = Tensor::cat(vec![states, Tensor::zeros([1, width], &device)], 0);
        let mut rows = vec![n as i64; batch * HISTORY];
        let mut actions = vec![0.0f32; batch * HISTORY * PARTS_LEN];
        let mut rewards = vec![0.0f32; batch * HISTORY * REWARD_CLASSES];
        for (b, steps) in contexts.iter().enumerate() {
            assert!(steps.len() <= HISTORY, "at most {HISTORY} transitions");
            let first = b * HISTORY + HISTORY - steps.len();
            for (k, step) in steps.iter().enumerate() {
                let at = first + k;
                rows[at] = step.state_row as i64;
                actions[at * PARTS_LEN..(at + 1) * PARTS_LEN].copy_from_slice(step.action);
                rewards[at * REWARD_CLASSES + reward_class(step.reward)] = 1.0;
            }
        }
        let rows = Tensor::<1, Int>::from_data(TensorData::new(rows, [batch * HISTORY]), &device);
        let tensor = |v: Vec<f32>, width: usize| {
            Tensor::<1>::from_data(TensorData::new(v, [batch * HISTORY * width]), &device)
                .reshape([batch, HISTORY, width])
        };
        ContextInputs {
            states: padded.select(0, rows).reshape([batch, HISTORY, width]),
            actions: tensor(actions, PARTS_LEN),
            rewards: tensor(rewards, REWARD_CLASSES),
            goal,
        }
    }
}

/// The context-aware world model: the context encoder and the reward decoder.
#[derive(Module, Debug)]
pub struct ContextModel {
    encoder: StateEncoder,
    state_in: Linear,
    action_in: Linear,
    reward_in: Linear,
    goal_in: Linear,
    gru: Gru,
    context_out: Linear,
    decoder_state: Linear,
    decoder_action: Linear,
    decoder_goal: Linear,
    decoder: Vec<Linear>,
}

impl ContextModel {
    /// A freshly initialised context model.
    pub fn new(config: &ModelConfig, device: &Device) -> ContextModel {
        let (width, c, h) = (
            StateEncoder::width(config),
            config.metadt.context_dim,
            config.metadt.context_hidden,
        );
        let linear = |i: usize, o: usize| LinearConfig::new(i, o).init(device);
        ContextModel {
            encoder: StateEncoder::new(config, device),
            state_in: linear(width, c),
            action_in: linear(PARTS_LEN, c),
            reward_in: linear(REWARD_CLASSES, c),
            goal_in: linear(width, c),
            gru: GruConfig::new(4 * c, h, true).init(device),
            context_out: linear(h, c),
            decoder_state: linear(width, c),
            decoder_action: linear(PARTS_LEN, c),
            decoder_goal: linear(width, c),
            decoder: mlp(&[4 * c, h, h, REWARD_CLASSES], device),
        }
    }

    /// Encoded states [graphs, width].
    pub fn encode(&self, g: &GraphTensors) -> Tensor<2> {
        self.encoder.forward(g)
    }

    /// The context z [batch, context_dim] of each row's transitions and goal.
    pub fn context(&self, x: ContextInputs) -> Tensor<2> {
        let [batch, history, _] = x.states.dims();
        let c = self.goal_in.weight.dims()[1];
        let goal = relu(self.goal_in.forward(x.goal))
            .reshape([batch, 1, c])
            .expand([batch, history, c]);
        let h = Tensor::cat(
            vec![
                relu(self.state_in.forward(x.states)),
                relu(self.action_in.forward(x.actions)),
                relu(self.reward_in.forward(x.rewards)),
                goal,
            ],
            2,
        );
        let out = self.gru.forward(h, None);
        let hidden = out.dims()[2];
        self.context_out
            .forward(out.narrow(1, history - 1, 1).reshape([batch, hidden]))
    }

    /// The reward decoder's logits [batch, REWARD_CLASSES] of taking `action` (one-hots) in
    /// `state` towards `goal` (both encoded), in context `z`.
    pub fn reward_logits(
        &self,
        state: Tensor<2>,
        action: Tensor<2>,
        z: Tensor<2>,
        goal: Tensor<2>,
    ) -> Tensor<2> {
        let h = Tensor::cat(
            vec![
                relu(self.decoder_state.forward(state)),
                relu(self.decoder_action.forward(action)),
                z,
                relu(self.decoder_goal.forward(goal)),
            ],
            1,
        );
        run(&self.decoder, relu(h))
    }
}

/// Meta-DT's decision transformer, with the (frozen) context model it was trained with.
#[derive(Module, Debug)]
pub struct MetaDt {
    /// The world model's context encoder, trained first and frozen (its weights are saved with
    /// the transformer's, so one checkpoint plans).
    pub context: ContextModel,
    encoder: StateEncoder,
    d_model: usize,
    goal_token: Linear,
    state_token: Linear,
    return_token: Linear,
    action_token: Linear,
    position: Embedding,
    /// The official `embed_ln`, when [`MetaDtShape::embed_norm`] asks for it.
    embed_norm: Option<LayerNorm>,
    transformer: TransformerEncoder,
    norm: LayerNorm,
    /// [`MetaDtShape::context_tokens`] and [`MetaDtShape::return_tokens`].
    context_tokens: bool,
    return_tokens: bool,
    name: Vec<Linear>,
    object: Vec<Linear>,
    second: Vec<Linear>,
    state: Vec<Linear>,
    /// R̂ at a plan's first step, over [`COMPLETION_REWARD`]: the training split's highest return
    /// to go (not trained).
    target: Param<Tensor<1>>,
}

impl MetaDt {
    /// A fresh decision transformer over `context` (frozen: no gradient reaches it), planning with
    /// an initial return to go of `target_return` (over [`COMPLETION_REWARD`]).
    pub fn new(
        config: &ModelConfig,
        context: ContextModel,
        target_return: f32,
        device: &Device,
    ) -> MetaDt {
        let shape = &config.transformer;
        let (d, width, c) = (
            shape.d_model,
            StateEncoder::width(config),
            config.metadt.context_dim,
        );
        let linear = |i: usize, o: usize| LinearConfig::new(i, o).init(device);
        let [name, object, second, state] = part_heads(d, config.head_hidden, device);
        MetaDt {
            context: context.no_grad(),
            encoder: StateEncoder::new(config, device),
            d_model: d,
            goal_token: linear(width, d),
            state_token: linear(width + c, d),
            return_token: linear(1, d),
            action_token: linear(PARTS_LEN, d),
            position: EmbeddingConfig::new(TOKENS, d).init(device),
            embed_norm: config
                .metadt
                .embed_norm
                .then(|| LayerNormConfig::new(d).init(device)),
            transformer: transformer(shape, device),
            norm: LayerNormConfig::new(d).init(device),
            context_tokens: config.metadt.context_tokens,
            return_tokens: config.metadt.return_tokens,
            name,
            object,
            second,
            state,
            target: Param::from_tensor(Tensor::from_floats([target_return], device))
                .set_require_grad(false),
        }
    }

    /// R̂ at a plan's first step, over [`COMPLETION_REWARD`].
    pub fn target_return(&self) -> f32 {
        self.target.val().into_scalar::<f32>()
    }

    /// Encoded states [graphs, width] for the transformer's state tokens.
    pub fn encode(&self, g: &GraphTensors) -> Tensor<2> {
        self.encoder.forward(g)
    }

    /// The four blocks' logits [batch, PARTS_LEN] of each row's current action.
    ///
    /// - `goal`: [batch, width], the encoded goals;
    /// - `states`: [batch, WINDOW, width], row b's `lengths[b]` states oldest first, the current
    ///   one last (the slots after it are never attended to);
    /// - `contexts`: [batch, WINDOW, context_dim], each state's z;
    /// - `returns`: [batch, WINDOW, 1], each state's R̂;
    /// - `actions`: [batch, WINDOW − 1, PARTS_LEN], the one-hots of the actions between them.
    pub fn logits(
        &self,
        goal: Tensor<2>,
        states: Tensor<3>,
        contexts: Tensor<3>,
        returns: Tensor<3>,
        actions: Tensor<3>,
        lengths: &[usize],
    ) -> Tensor<2> {
        let [batch, _, _] = states.dims();
        let d = self.d_model;
        let goal = self.goal_token.forward(goal).reshape([batch, 1, d]);
        let contexts = if self.context_tokens {
            contexts.detach()
        } else {
            contexts.zeros_like()
        };
        let returns = if self.return_tokens {
            returns
        } else {
            returns.zeros_like()
        };
        let states = self
            .state_token
            .forward(Tensor::cat(vec![states, contexts], 2));
        let mut tokens = window_tokens(
            goal,
            vec![self.return_token.forward(returns), states],
            self.action_token.forward(actions),
            &self.position,
        );
        if let Some(norm) = &self.embed_norm {
            tokens = norm.forward(tokens);
        }
        let current: Vec<usize> = lengths.iter().map(|&n| current_token(n)).collect();
        part_logits(
            causal_outputs(&self.transformer, &self.norm, tokens, &current),
            [&self.name, &self.object, &self.second, &self.state],
        )
    }
}

/// One step of a plan as Meta-DT reads it.
pub struct PlanStep<'a> {
    /// The row of its state among the states encoded by the transformer's encoder.
    pub state_row: usize,
    /// Its row among those encoded by the context model's encoder (unread where the window's
    /// contexts were inferred before: [`MetaDt::windowed_logits`]).
    pub context_row: usize,
    /// The action taken there, one-hot (empty for the current step, which has none yet).
    pub action: &'a [f32],
    /// That action's Eq. 16 reward.
    pub reward: f32,
    /// The return to go from the step: its reward and those after it.
    pub to_go: f32,
}

/// Steps a plan's rows need before the current one: the window's and, before each of them,
/// its context's.
pub const STEPS_BEFORE: usize = WINDOW - 1 + HISTORY;

/// Where each plan's window starts among its steps, and how many states it holds. Slot j of a
/// plan's window is its step `first + j`; slots after the current step repeat it (they are
/// never attended to).
fn window(steps: &[PlanStep]) -> (usize, usize) {
    assert!(
        !steps.is_empty() && steps.len() <= STEPS_BEFORE + 1,
        "a plan's rows hold its current step and at most {STEPS_BEFORE} before it"
    );
    let first = steps.len().saturating_sub(WINDOW);
    (first, steps.len() - first)
}

/// The step of slot `j` of a window that starts at `first` and holds `n` states.
fn slot(first: usize, n: usize, j: usize) -> usize {
    first + j.min(n - 1)
}

/// The context z of every slot of each plan's window [plans, WINDOW, context_dim], from the up
/// to [`HISTORY`] transitions before the slot's step. `context_states` are encoded by the
/// context model's encoder; a plan's goal is row `p` of `context_goals`. The context model is
/// frozen under the transformer, so a sample's contexts can also be inferred once, before the
/// steps that read them.
pub fn window_contexts(
    context: &ContextModel,
    context_states: Tensor<2>,
    context_goals: Tensor<2>,
    plans: &[Vec<PlanStep>],
) -> Tensor<3> {
    let device = context_states.device();
    let mut contexts: Vec<Vec<ContextStep>> = Vec::with_capacity(plans.len() * WINDOW);
    let mut goal_rows = Vec::with_capacity(plans.len() * WINDOW);
    for (p, steps) in plans.iter().enumerate() {
        let (first, n) = window(steps);
        for j in 0..WINDOW {
            let at = slot(first, n, j);
            goal_rows.push(p as i64);
            contexts.push(
                steps[at.saturating_sub(HISTORY)..at]
                    .iter()
                    .map(|s| ContextStep {
                        state_row: s.context_row,
                        action: s.action,
                        reward: s.reward,
                    })
                    .collect(),
            );
        }
    }
    let goal_rows =
        Tensor::<1, Int>::from_data(TensorData::new(goal_rows, [plans.len() * WINDOW]), &device);
    let z = context.context(ContextInputs::new(
        context_states,
        &contexts,
        context_goals.select(0, goal_rows),
    ));
    let context_dim = z.dims()[1];
    z.reshape([plans.len(), WINDOW, context_dim])
}

impl MetaDt {
    /// The four blocks' logits [plans, PARTS_LEN] of each plan's current action, from its steps
    /// (oldest first, the current one last, at most [`STEPS_BEFORE`] before it). `states` and
    /// `goals` are encoded by [`MetaDt::encode`], `context_states` and `context_goals` by the
    /// context model's encoder; a plan's goal is row `p` of both goal tensors.
    pub fn plan_logits(
        &self,
        states: Tensor<2>,
        goals: Tensor<2>,
        context_states: Tensor<2>,
        context_goals: Tensor<2>,
        plans: &[Vec<PlanStep>],
    ) -> Tensor<2> {
        let contexts = window_contexts(&self.context, context_states, context_goals, plans);
        self.windowed_logits(states, goals, contexts, plans)
    }

    /// [`MetaDt::plan_logits`] with the windows' contexts given ([`window_contexts`]' shape).
    pub fn windowed_logits(
        &self,
        states: Tensor<2>,
        goals: Tensor<2>,
        contexts: Tensor<3>,
        plans: &[Vec<PlanStep>],
    ) -> Tensor<2> {
        let device = states.device();
        let (batch, width) = (plans.len(), states.dims()[1]);
        let mut state_rows = Vec::with_capacity(batch * WINDOW);
        let mut returns = Vec::with_capacity(batch * WINDOW);
        let mut actions = vec![0.0f32; batch * (WINDOW - 1) * PARTS_LEN];
        let mut lengths = Vec::with_capacity(batch);
        for (p, steps) in plans.iter().enumerate() {
            let (first, n) = window(steps);
            lengths.push(n);
            for j in 0..WINDOW {
                let at = slot(first, n, j);
                state_rows.push(steps[at].state_row as i64);
                returns.push(steps[at].to_go / COMPLETION_REWARD);
                if j + 1 < n {
                    let o = (p * (WINDOW - 1) + j) * PARTS_LEN;
                    actions[o..o + PARTS_LEN].copy_from_slice(steps[at].action);
                }
            }
        }
        let state_rows =
            Tensor::<1, Int>::from_data(TensorData::new(state_rows, [batch * WINDOW]), &device);
        self.logits(
            goals,
            states.select(0, state_rows).reshape([batch, WINDOW, width]),
            contexts,
            Tensor::<1>::from_data(TensorData::new(returns, [batch * WINDOW]), &device)
                .reshape([batch, WINDOW, 1]),
            Tensor::<1>::from_data(
                TensorData::new(actions, [batch * (WINDOW - 1) * PARTS_LEN]),
                &device,
            )
            .reshape([batch, WINDOW - 1, PARTS_LEN]),
            &lengths,
        )
    }
}

/// The token of the current state in a window of `states` states (1..=[`WINDOW`]): after the
/// goal, each step is (R̂, s, a) and the current state follows its R̂.
pub fn current_token(states: usize) -> usize {
    assert!(
        (1..=WINDOW).contains(&states),
        "a window holds 1 to {WINDOW} states, not {states}"
    );
    3 * states - 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::encoder::test_support::{
        house, learn_actions, one_object_changed, small, tensors,
    };
    use crate::models::featurize::GraphBatch;
    use crate::models::parts::one_hot;
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::tensor::loss::cross_entropy_with_logits;
    use tal_vocab::ActionSpace;

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn rewards_fall_into_their_three_classes() {
        assert_eq!(reward_class(0.0), 0);
        assert_eq!(reward_class(PROGRESS_REWARD), 1);
        assert_eq!(reward_class(COMPLETION_REWARD), 2);
        assert_eq!(current_token(1), 2);
        assert_eq!(current_token(WINDOW), TOKENS - 1);
    }

    #[test]
    fn a_shape_saved_before_the_switches_reads_as_meta_dt_as_trained() {
        let old: MetaDtShape =
            serde_json::from_str(r#"{"context_dim": 16, "context_hidden": 128}"#).unwrap();
        assert_eq!(old, MetaDtShape::default());
        assert!(!old.embed_norm && old.context_tokens && old.return_tokens);
    }

    #[test]
    fn switched_off_tokens_carry_nothing() {
        // Without z (or R̂) the logits are the same whatever z (or R̂) is.
        let device = Device::flex();
        device.seed(34);
        let config = small();
        let (width, c) = (StateEncoder::width(&config), config.metadt.context_dim);
        let logits = |shape: MetaDtShape, z: f32, r: f32| {
            device.seed(35);
            let config = ModelConfig {
                metadt: shape,
                ..small()
            };
            let dt = MetaDt::new(&config, ContextModel::new(&config, &device), 1.0, &device);
            let g = tensors([&house(0), &house(1)], &device);
            let enc = dt.encode(&g);
            let states = Tensor::cat(vec![enc.clone().narrow(0, 1, 1); WINDOW], 0)
                .reshape([1, WINDOW, width]);
            values(dt.logits(
                enc.narrow(0, 0, 1),
                states,
                Tensor::ones([1, WINDOW, c], &device) * z,
                Tensor::ones([1, WINDOW, 1], &device) * r,
                Tensor::zeros([1, WINDOW - 1, PARTS_LEN], &device),
                &[2],
            ))
        };
        let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
        let on = small().metadt;
        assert!(!close(
            &logits(on.clone(), 0.0, 1.0),
            &logits(on.clone(), 3.0, 1.0)
        ));
        assert!(!close(
            &logits(on.clone(), 0.0, 1.0),
            &logits(on.clone(), 0.0, 0.0)
        ));
        let no_z = MetaDtShape {
            context_tokens: false,
            ..on.clone()
        };
        assert!(close(
            &logits(no_z.clone(), 0.0, 1.0),
            &logits(no_z, 3.0, 1.0)
        ));
        let no_r = MetaDtShape {
            return_tokens: false,
            embed_norm: true,
            ..on
        };
        assert!(close(
            &logits(no_r.clone(), 0.0, 1.0),
            &logits(no_r, 0.0, 0.0)
        ));
    }

    #[test]
    fn contexts_are_front_padded_with_zeros() {
        let device = Device::flex();
        let space = ActionSpace::new();
        let states = Tensor::<1>::from_floats([1.0, 1.0, 2.0, 2.0], &device).reshape([2, 2]);
        let a = one_hot(&space, space.executable()[5]);
        let contexts = vec![
            vec![ContextStep {
                state_row: 1,
                action: &a,
                reward: PROGRESS_REWARD,
            }],
            vec![],
        ];
        let x = ContextInputs::new(states, &contexts, Tensor::zeros([2, 2], &device));
        assert_eq!(x.states.dims(), [2, HISTORY, 2]);
        let s = values(x.states);
        // Row 0: three padded slots, then state 1; row 1: all padding.
        assert_eq!(&s[..2 * HISTORY], &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 2.0]);
        assert!(s[2 * HISTORY..].iter().all(|&v| v == 0.0));
        let r = values(x.rewards);
        assert_eq!(&r[3 * REWARD_CLASSES..4 * REWARD_CLASSES], &[0.0, 1.0, 0.0]);
        assert_eq!(r.iter().sum::<f32>(), 1.0, "padding has no reward class");
        let act = values(x.actions);
        assert_eq!(&act[3 * PARTS_LEN..4 * PARTS_LEN], a.as_slice());
    }

    #[test]
    fn the_reward_decoder_learns_the_three_classes_from_the_context() {
        // One state, goal and action; only the context (the reward of the transition before)
        // tells which class to predict, so the decoder must read z.
        let device = Device::flex().autodiff();
        device.seed(31);
        let space = ActionSpace::new();
        let g = tensors([&house(0), &house(1)], &device);
        let mut model = ContextModel::new(&small(), &device);
        let a = one_hot(&space, space.executable()[7]);
        let rewards = [0.0, PROGRESS_REWARD, COMPLETION_REWARD];
        let contexts: Vec<Vec<ContextStep>> = rewards
            .iter()
            .map(|&reward| {
                vec![ContextStep {
                    state_row: 0,
                    action: &a,
                    reward,
                }]
            })
            .collect();
        let action = Tensor::<1>::from_floats(a.as_slice(), &device)
            .reshape([1, PARTS_LEN])
            .expand([3, PARTS_LEN]);
        let targets = Tensor::<1, Int>::from_ints([0, 1, 2], &device);
        let mut optim = AdamConfig::new().init();
        let forward = |m: &ContextModel| {
            let enc = m.encode(&g);
            let (state, goal) = (enc.clone().narrow(0, 0, 1), enc.narrow(0, 1, 1));
            let goals = goal.expand([3, StateEncoder::width(&small())]);
            let z = m.context(ContextInputs::new(state.clone(), &contexts, goals.clone()));
            m.reward_logits(state.expand([3, goals.dims()[1]]), action.clone(), z, goals)
        };
        for _ in 0..120 {
            let loss =
                cross_entropy_with_logits(forward(&model), targets.clone().one_hot(3).float());
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(3e-3, model, grads);
        }
        let p = values(forward(&model));
        for (k, row) in p.chunks(REWARD_CLASSES).enumerate() {
            let best = (0..REWARD_CLASSES)
                .max_by(|&i, &j| row[i].total_cmp(&row[j]))
                .unwrap();
            assert_eq!(best, k, "class {k}: {row:?}");
        }
    }

    #[test]
    fn a_tiny_meta_dt_learns_an_action_that_only_the_current_state_tells() {
        // The same goal, R̂ and context; the current states differ in one object only.
        let device = Device::flex().autodiff();
        device.seed(33);
        let space = ActionSpace::new();
        let (base, changed) = one_object_changed();
        let stats = crate::models::encoder::test_support::change_stats(&base, &changed);
        let g = GraphBatch::tensors([&base, &changed[0].1, &changed[1].1], &stats, &device);
        let config = small();
        let context = ContextModel::new(&config, &device);
        let dt = MetaDt::new(&config, context, 1.05, &device);
        let want = [space.executable()[2], space.executable()[300]];
        let (width, c) = (StateEncoder::width(&config), config.metadt.context_dim);
        let forward = |dt: &MetaDt| {
            let enc = dt.encode(&g);
            let goal = enc.clone().narrow(0, 0, 1);
            let now = |k: usize| Tensor::cat(vec![enc.clone().narrow(0, k, 1); WINDOW], 0);
            let states = Tensor::cat(vec![now(1), now(2)], 0).reshape([2, WINDOW, width]);
            dt.logits(
                Tensor::cat(vec![goal.clone(), goal], 0),
                states,
                Tensor::ones([2, WINDOW, c], &device),
                Tensor::ones([2, WINDOW, 1], &device),
                Tensor::zeros([2, WINDOW - 1, PARTS_LEN], &device),
                &[1, 1],
            )
        };
        learn_actions(dt, &want, forward);
    }

    #[test]
    fn a_tiny_meta_dt_learns_an_action_that_only_the_return_to_go_tells() {
        // The same goal, state and history in both rows; only R̂ differs, and so does the action.
        let device = Device::flex().autodiff();
        device.seed(32);
        let space = ActionSpace::new();
        let (base, changed) = one_object_changed();
        let stats = crate::models::encoder::test_support::change_stats(&base, &changed);
        let g = GraphBatch::tensors([&base, &changed[0].1], &stats, &device);
        let config = small();
        let context = ContextModel::new(&config, &device);
        let dt = MetaDt::new(&config, context, 1.05, &device);
        let want = [space.executable()[2], space.executable()[300]];
        let (width, c) = (StateEncoder::width(&config), config.metadt.context_dim);
        // Row 0 expects completion (R̂ 1), row 1 nothing (R̂ 0); only the first slot is read.
        let mut r = [0.0f32; 2 * WINDOW];
        r[..WINDOW].fill(1.0);
        let returns = Tensor::<1>::from_floats(r, &device).reshape([2, WINDOW, 1]);
        let forward = |dt: &MetaDt| {
            let enc = dt.encode(&g);
            let (goal, now) = (enc.clone().narrow(0, 0, 1), enc.narrow(0, 1, 1));
            let states = Tensor::cat(vec![now; 2 * WINDOW], 0).reshape([2, WINDOW, width]);
            dt.logits(
                Tensor::cat(vec![goal.clone(), goal], 0),
                states,
                Tensor::zeros([2, WINDOW, c], &device),
                returns.clone(),
                Tensor::zeros([2, WINDOW - 1, PARTS_LEN], &device),
                &[1, 1],
            )
        };
        let frozen = values(dt.context.decoder[0].weight.val());
        let dt = learn_actions(dt, &want, forward);
        assert_eq!(
            values(dt.context.decoder[0].weight.val()),
            frozen,
            "the context model stays as it was trained"
        );
        assert!((dt.target_return() - 1.05).abs() < 1e-6);
    }
}
