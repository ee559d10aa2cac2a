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
//! Beyond the paper, off unless [`ModelConfig::pointer_hidden`] is above 0 (`train
//! --apn-pointer`): *object pointers*, a term added to each object's logit in the object-1 and
//! object-2 blocks, from one small MLP shared by all objects over that object's own numbers
//! alone (its difference to the goal, its current encoding, and the name block's
//! probabilities). MLP_h reads all 36 nodes at once, so a goal with more changed objects than
//! any training goal had is an input unlike any it saw (on Dataset-II, whose training goals
//! are one to three actions away, top-1 falls from 82 % one action from the goal to 27 % four
//! away); a pointer scores an object the same way whichever others changed beside it.
//!
//! Beyond the paper, off by default (`train --apn-dropout P`): dropout on MLP_h's hidden
//! layers and h1 while training, against the overfitting of Dataset-II's short paths.
//!
//! An action's score is the sum of its four probabilities (the paper's rule).

use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};

use super::dropout::Dropout;
use super::encoder::{ModelConfig, StateEncoder, mlp, run, run_dropped};
use super::featurize::{GraphTensors, NAMES};
use super::parts::{PART_SIZES, PARTS_LEN, block_softmax};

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
    /// The object pointers, when [`ModelConfig::pointer_hidden`] asks for them.
    pointer: Option<Pointer>,
}

/// Per-object logit terms of the object-1 and object-2 blocks (module comment).
#[derive(Module, Debug)]
pub struct Pointer {
    /// Numbers per node of each part of the state encoding.
    node_dim: usize,
    object: Vec<Linear>,
    second: Vec<Linear>,
}

impl Pointer {
    fn new(config: &ModelConfig, device: &Device) -> Pointer {
        let input = 3 * config.node_dim + PART_SIZES[0];
        let sizes = [input, config.pointer_hidden, 1];
        Pointer {
            node_dim: config.node_dim,
            object: mlp(&sizes, device),
            second: mlp(&sizes, device),
        }
    }

    /// [batch, PARTS_LEN] terms to add to the logits: zero outside the object-1 and object-2
    /// blocks and at object 2's "none".
    fn forward(&self, current: Tensor<2>, goal: Tensor<2>, name: Tensor<2>) -> Tensor<2> {
        let [batch, _] = current.dims();
        let (objects, dim) = (PART_SIZES[1], self.node_dim);
        // Each object node's numbers: its graph-part and change-part differences to the goal,
        // and its current graph part, [batch, 2, nodes, dim] before the objects are taken.
        let nodes = |t: Tensor<2>| t.reshape([batch, 2, NAMES, dim]).narrow(2, 0, objects);
        let diff = nodes(goal - current.clone());
        let now = nodes(current).narrow(1, 0, 1);
        let name =
            name.reshape([batch, 1, 1, PART_SIZES[0]])
                .expand([batch, 1, objects, PART_SIZES[0]]);
        let x = Tensor::cat(
            vec![
                diff.clone().narrow(1, 0, 1),
                diff.narrow(1, 1, 1),
                now,
                name,
            ],
            3,
        )
        .reshape([batch * objects, 3 * dim + PART_SIZES[0]]);
        let term = |layers: &[Linear]| run(layers, x.clone()).reshape([batch, objects]);
        let device = x.device();
        let zeros = |n: usize| Tensor::<2>::zeros([batch, n], &device);
        let after = PARTS_LEN - PART_SIZES[0] - PART_SIZES[1] - objects;
        Tensor::cat(
            vec![
                zeros(PART_SIZES[0]),
                term(&self.object),
                term(&self.second),
                zeros(after),
            ],
            1,
        )
    }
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
        let pointer = (config.pointer_hidden > 0).then(|| Pointer::new(config, device));
        Apn {
            encoder,
            context: StateEncoder::part(config),
            h,
            name,
            object,
            second,
            state,
            pointer,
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
        self.logits_dropped(current, goal, &Dropout::off())
    }

    /// [`Apn::logits`] with `dropout` on MLP_h's hidden layers and on h1 (training only).
    pub fn logits_dropped(
        &self,
        current: Tensor<2>,
        goal: Tensor<2>,
        dropout: &Dropout,
    ) -> Tensor<2> {
        let context = current.clone().narrow(1, 0, self.context);
        let h1 = dropout.apply(relu(run_dropped(
            &self.h,
            Tensor::cat(vec![goal.clone() - current.clone(), context], 1),
            dropout,
        )));
        let (logits, name) =
            conditioned_logits(h1, [&self.name, &self.object, &self.second, &self.state]);
        match &self.pointer {
            Some(pointer) => logits + pointer.forward(current, goal, name),
            None => logits,
        }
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
pub fn part_logits(h: Tensor<2>, heads: [&[Linear]; 4]) -> Tensor<2> {
    conditioned_logits(h, heads).0
}

/// [`part_logits`] and the name block's probabilities the parameters' heads saw.
fn conditioned_logits(
    h: Tensor<2>,
    [name, object, second, state]: [&[Linear]; 4],
) -> (Tensor<2>, Tensor<2>) {
    let name = run(name, h.clone());
    let name_probabilities = softmax(name.clone(), 1);
    let conditioned = Tensor::cat(vec![name_probabilities.clone(), h], 1);
    let head = |layers: &[Linear]| run(layers, conditioned.clone());
    (
        Tensor::cat(vec![name, head(object), head(second), head(state)], 1),
        name_probabilities,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::encoder::test_support::{
        house, learn_actions, one_object_changed, small, tensors,
    };
    use crate::models::featurize::GraphBatch;
    use burn::tensor::Distribution;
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
    fn an_object_pointer_reads_its_own_object_only_and_touches_only_the_object_blocks() {
        let device = Device::flex();
        device.seed(6);
        let config = ModelConfig {
            pointer_hidden: 16,
            ..small()
        };
        let pointer = Pointer::new(&config, &device);
        let width = StateEncoder::width(&config);
        let random = || Tensor::<2>::random([2, width], Distribution::Default, &device);
        let (current, goal) = (random(), random());
        let name = softmax(
            Tensor::<2>::random([2, PART_SIZES[0]], Distribution::Default, &device),
            1,
        );
        let terms = |current: Tensor<2>| {
            pointer
                .forward(current, goal.clone(), name.clone())
                .into_data()
                .try_to_vec::<f32>()
                .unwrap()
        };
        let before = terms(current.clone());
        // Object 3's numbers in the graph part and in the change part.
        let dim = config.node_dim;
        let mut bumped = current.clone().into_data().try_to_vec::<f32>().unwrap();
        for row in 0..2 {
            for part in 0..2 {
                for j in 0..dim {
                    bumped[row * width + part * NAMES * dim + 3 * dim + j] += 1.0;
                }
            }
        }
        let after = terms(Tensor::from_data(
            TensorData::new(bumped, [2, width]),
            &device,
        ));
        let (o1, o2) = (PART_SIZES[0], PART_SIZES[0] + PART_SIZES[1]);
        for row in 0..2 {
            let at = |k: usize| row * PARTS_LEN + k;
            for k in 0..PARTS_LEN {
                let in_objects = (o1..o2 + PART_SIZES[1]).contains(&k);
                if !in_objects {
                    assert_eq!(before[at(k)], 0.0, "block outside the objects, column {k}");
                    continue;
                }
                let object = if k < o2 { k - o1 } else { k - o2 };
                let moved = before[at(k)] != after[at(k)];
                assert_eq!(moved, object == 3, "column {k} (object {object})");
            }
        }
    }

    /// Trains a tiny APN of `config` on the one-object changes: from each changed house, the
    /// goal is the base house, and the action to learn names the changed object (`pick` it, an
    /// arbitrary label); `learn_actions` checks every block of every row.
    fn learns_the_one_object_changes(config: &ModelConfig, seed: u64) -> Apn {
        let device = Device::flex().autodiff();
        device.seed(seed);
        let space = ActionSpace::new();
        let (base, changed) = one_object_changed();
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
        learn_actions(Apn::new(config, &device), &actions, |apn: &Apn| {
            apn.logits(apn.encode(&c), apn.encode(&g))
        })
    }

    #[test]
    fn a_tiny_apn_proposes_an_action_on_the_one_object_that_differs_from_the_goal() {
        let apn = learns_the_one_object_changes(&small(), 5);
        assert!(apn.pointer.is_none());
    }

    #[test]
    fn a_tiny_apn_with_pointers_proposes_an_action_on_the_one_object_that_differs() {
        let config = ModelConfig {
            pointer_hidden: 16,
            ..small()
        };
        let apn = learns_the_one_object_changes(&config, 7);
        assert!(apn.pointer.is_some());
    }
}
