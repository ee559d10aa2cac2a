//! The Action Proposal Network (paper §III-D): for a current state s_c and a goal s_g, four
//! distributions (action name, object 1, object 2, state) over the next action's parts.
//!
//! h1 = ReLU(MLP_h(E(s_g) − E(s_c) ‖ G(s_c))), with E the [`StateEncoder`] shared by both
//! states and G its graph part; P_A = softmax(MLP_A(h1)); P_O = softmax(MLP_O(P_A ‖ h1)) for
//! object 1, object 2 and the state, each MLP two layers. Departures from the paper (README,
//! "what changed"): the difference is signed and node by node (as the AFE's), and the current
//! state itself stands beside it, since what can be done next (is the robot near the milk, is
//! the fridge open) is a property of where one is, not of what is left to change.
//!
//! An action's score is the sum of its four probabilities (the paper's rule).

use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};

use super::encoder::{ModelConfig, StateEncoder, mlp, run};
use super::featurize::GraphTensors;
use super::parts::{PART_SIZES, block_softmax};

/// The Action Proposal Network.
#[derive(Module, Debug)]
pub struct Apn {
    encoder: StateEncoder,
    /// Numbers of the encoding's graph part (the current state's context).
    context: usize,
    h: Vec<Linear>,
    name: Vec<Linear>,
    object: Vec<Linear>,
    second: Vec<Linear>,
    state: Vec<Linear>,
}

impl Apn {
    /// A freshly initialised APN.
    pub fn new(config: &ModelConfig, device: &Device) -> Apn {
        let h1 = *config
            .proposal
            .last()
            .expect("MLP_h has at least one layer");
        let input = StateEncoder::width(config) + StateEncoder::part(config);
        let sizes: Vec<usize> = [input]
            .into_iter()
            .chain(config.proposal.iter().copied())
            .collect();
        // In field order, so that a seed gives the weights it gave before the heads were shared.
        let encoder = StateEncoder::new(config, device);
        let h = mlp(&sizes, device);
        let [name, object, second, state] = part_heads(h1, config.head_hidden, device);
        Apn {
            encoder,
            context: StateEncoder::part(config),
            h,
            name,
            object,
            second,
            state,
        }
    }

    /// The four blocks' probabilities, concatenated [batch, PARTS_LEN], for reaching each
    /// graph of `goal` from the same graph of `current`.
    pub fn forward(&self, current: &GraphTensors, goal: &GraphTensors) -> Tensor<2> {
        self.probabilities(self.encode(current), self.encode(goal))
    }

    /// Encoded states (a planner encodes a task's goal once).
    pub fn encode(&self, g: &GraphTensors) -> Tensor<2> {
        self.encoder.forward(g)
    }

    /// The four blocks' logits [batch, PARTS_LEN] from encoded current and goal states (the
    /// parameters' heads see the name block's probabilities).
    pub fn logits(&self, current: Tensor<2>, goal: Tensor<2>) -> Tensor<2> {
        let context = current.clone().narrow(1, 0, self.context);
        let h1 = relu(run(&self.h, Tensor::cat(vec![goal - current, context], 1)));
        part_logits(h1, [&self.name, &self.object, &self.second, &self.state])
    }

    /// The four blocks' probabilities from encoded current and goal states.
    pub fn probabilities(&self, current: Tensor<2>, goal: Tensor<2>) -> Tensor<2> {
        block_softmax(self.logits(current, goal))
    }
}

/// The four two-layer heads over an `input`-wide hidden vector: the action name's, then those
/// of object 1, object 2 and the state, which also see the name's probabilities.
pub fn part_heads(input: usize, hidden: usize, device: &Device) -> [Vec<Linear>; 4] {
    let head = |input: usize, out: usize| mlp(&[input, hidden, out], device);
    [
        head(input, PART_SIZES[0]),
        head(input + PART_SIZES[0], PART_SIZES[1]),
        head(input + PART_SIZES[0], PART_SIZES[2]),
        head(input + PART_SIZES[0], PART_SIZES[3]),
    ]
}

/// The four blocks' logits [batch, PARTS_LEN] of [`part_heads`] over `h`: the parameters' heads
/// see the name block's probabilities beside `h`.
pub fn part_logits(h: Tensor<2>, [name, object, second, state]: [&[Linear]; 4]) -> Tensor<2> {
    let name = run(name, h.clone());
    let conditioned = Tensor::cat(vec![softmax(name.clone(), 1), h], 1);
    let head = |layers: &[Linear]| run(layers, conditioned.clone());
    Tensor::cat(vec![name, head(object), head(second), head(state)], 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::encoder::test_support::{
        house, learn_actions, one_object_changed, small, tensors,
    };
    use crate::models::featurize::GraphBatch;
    use crate::models::parts::PARTS_LEN;
    use tal_vocab::{Action, ActionSpace};

    #[test]
    fn output_shapes_and_four_distributions() {
        let device = Device::flex();
        device.seed(4);
        let (a, b) = (house(0), house(1));
        let p = Apn::new(&small(), &device)
            .forward(&tensors([&a, &b], &device), &tensors([&b, &a], &device));
        assert_eq!(p.dims(), [2, PARTS_LEN]);
        let sums = p.sum_dim(1).into_data().try_to_vec::<f32>().unwrap();
        assert!(sums.iter().all(|s| (s - 4.0).abs() < 1e-4), "{sums:?}");
    }

    #[test]
    fn a_tiny_apn_proposes_an_action_on_the_one_object_that_differs_from_the_goal() {
        let device = Device::flex().autodiff();
        device.seed(5);
        let space = ActionSpace::new();
        let (base, changed) = one_object_changed();
        // From each changed house, the goal is the base house; the action to learn names the
        // changed object (pushTo it onto the floor, an arbitrary label).
        let names = tal_vocab::catalog::OBJECTS;
        let actions: Vec<u32> = changed
            .iter()
            .map(|(object, _)| {
                space.id_of(&Action::parse(&format!("pick({})", names[*object].name)).unwrap())
            })
            .collect();
        let current: Vec<&_> = changed.iter().map(|c| &c.1).collect();
        let goal: Vec<&_> = changed.iter().map(|_| &base).collect();
        let stats = crate::models::encoder::test_support::change_stats(&base, &changed);
        let (c, g) = (
            GraphBatch::tensors(current, &stats, &device),
            GraphBatch::tensors(goal, &stats, &device),
        );
        let apn = Apn::new(&small(), &device);
        learn_actions(apn, &actions, |apn: &Apn| {
            apn.logits(apn.encode(&c), apn.encode(&g))
        });
    }
}
