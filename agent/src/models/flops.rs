//! The networks' matrix-product work, counted from their shapes: what `bench train` sets a
//! training step's time against, to say how far a step is from what the machine's matrix
//! products can do (and so whether more throughput can come from the code or only from
//! smaller networks or another machine).
//!
//! Only the linear layers' products are counted, as floating-point operations (a multiply-add
//! is two), each with its shape, so that `bench train` can also time the same products alone;
//! the element-wise work (gates, normalisation, activations) comes on top. The backward pass
//! computes two products of each forward product's size, the input's gradient and the
//! weights' (the first layer's input gradient is counted though nothing needs it).

use super::encoder::ModelConfig;
use super::featurize::{NAMES, NODE_FEATURES};
use super::parts::{PART_SIZES, PARTS_LEN};

/// One matrix product, [m, k] × [k, n], made `count` times.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Product {
    /// Rows of the left matrix.
    pub m: usize,
    /// Columns of the left matrix, rows of the right.
    pub k: usize,
    /// Columns of the right matrix.
    pub n: usize,
    /// How many times it is made.
    pub count: usize,
}

impl Product {
    /// Floating-point operations of all `count` products.
    pub fn flops(&self) -> f64 {
        2.0 * (self.m * self.k * self.n * self.count) as f64
    }

    /// This forward product and its two backward ones: the input's gradient [m, n] × [n, k]
    /// and the weights' [k, m] × [m, n].
    fn with_backward(self) -> [Product; 3] {
        let Product { m, k, n, count } = self;
        [
            self,
            Product {
                m,
                k: n,
                n: k,
                count,
            },
            Product {
                m: k,
                k: m,
                n,
                count,
            },
        ]
    }
}

/// Total floating-point operations of `products`.
pub fn total(products: &[Product]) -> f64 {
    products.iter().map(Product::flops).sum()
}

/// A linear layer over `rows` rows, made `count` times.
fn linear(rows: usize, inputs: usize, outputs: usize, count: usize) -> Product {
    Product {
        m: rows,
        k: inputs,
        n: outputs,
        count,
    }
}

/// An MLP of these sizes (`encoder::mlp`) over `rows` rows.
fn chain(sizes: &[usize], rows: usize) -> impl Iterator<Item = Product> + '_ {
    sizes.windows(2).map(move |w| linear(rows, w[0], w[1], 1))
}

/// The forward products of `graphs` states through the
/// [`StateEncoder`](super::encoder::StateEncoder), as one batch of graphs of `edges` edges each.
pub fn state_encoding(config: &ModelConfig, graphs: usize, edges: usize) -> Vec<Product> {
    let (nodes, e) = (graphs * NAMES, &config.encoder);
    let h = e.hidden;
    let mut products = vec![linear(nodes, e.name_dim + NODE_FEATURES, h, 1)];
    // A Gated-GCN layer has four node maps (A, B, D, E) and one edge map (C); the ablation's MLP
    // layer one node map.
    if e.mlp {
        products.push(linear(nodes, h, h, e.layers));
    } else {
        products.push(linear(nodes, h, h, 4 * e.layers));
        products.push(linear(graphs * edges, h, h, e.layers));
    }
    products.push(linear(nodes, h, config.node_dim, 1));
    products.push(linear(nodes, NODE_FEATURES, config.node_dim, 1));
    products
}

/// The state encoding's width (both parts).
fn width(config: &ModelConfig) -> usize {
    2 * NAMES * config.node_dim
}

/// The products of one AFE training step on `triplets` triplets, forward and backward: their
/// states encoded in one batch, the three differences up-sampled in one pass, a12 and a23
/// classified in one (`Objective::afe`).
pub fn afe_step(config: &ModelConfig, triplets: usize, edges: usize) -> Vec<Product> {
    let up: Vec<usize> = [width(config)]
        .into_iter()
        .chain(config.up.iter().copied())
        .chain([config.feature])
        .collect();
    let down: Vec<usize> = [config.feature]
        .into_iter()
        .chain(config.down.iter().copied())
        .chain([PARTS_LEN])
        .collect();
    training(
        state_encoding(config, 3 * triplets, edges)
            .into_iter()
            .chain(chain(&up, 3 * triplets))
            .chain(chain(&down, 2 * triplets)),
    )
}

/// The products of one APN training step on `samples` samples, forward and backward: current
/// states and goals encoded in one batch, MLP_h and the four heads.
pub fn apn_step(config: &ModelConfig, samples: usize, edges: usize) -> Vec<Product> {
    let h: Vec<usize> = [width(config) + width(config) / 2]
        .into_iter()
        .chain(config.proposal.iter().copied())
        .collect();
    let h1 = *h.last().expect("MLP_h has a size");
    let heads = PART_SIZES.iter().enumerate().flat_map(|(k, &out)| {
        let input = if k == 0 { h1 } else { h1 + PART_SIZES[0] };
        [
            linear(samples, input, config.head_hidden, 1),
            linear(samples, config.head_hidden, out, 1),
        ]
    });
    training(
        state_encoding(config, 2 * samples, edges)
            .into_iter()
            .chain(chain(&h, samples))
            .chain(heads),
    )
}

/// Forward products with their backward ones.
fn training(forward: impl Iterator<Item = Product>) -> Vec<Product> {
    forward.flat_map(Product::with_backward).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::afe::{Afe, Classifier};
    use crate::models::apn::Apn;
    use crate::models::encoder::{StateEncoder, test_support::small};
    use burn::module::Module;
    use burn::prelude::Device;

    /// Two operations per weight and row: a module's parameters less its biases (one per output).
    fn per_row(params: usize, outputs: usize) -> f64 {
        2.0 * (params - outputs) as f64
    }

    #[test]
    fn the_per_row_layers_count_two_operations_per_weight_and_the_edges_their_map() {
        let config = small();
        let device = Device::flex();
        let encoding = |graphs, edges| total(&state_encoding(&config, graphs, edges));
        let encoder = StateEncoder::new(&config, &device).num_params();
        let classifier = Classifier::new(&config, &device).num_params();
        let classifier_outputs = config.down.iter().sum::<usize>() + PARTS_LEN;
        let up_outputs = config.up.iter().sum::<usize>() + config.feature;
        let up = Afe::new(&config, &device).num_params() - encoder;
        // A step is three times its forward products; beyond the encodings of its 3 × 5 states,
        // five triplets are 15 up-samplings and 10 classifications.
        assert_eq!(
            total(&afe_step(&config, 5, 0)) / 3.0 - encoding(15, 0),
            15.0 * per_row(up, up_outputs) + 10.0 * per_row(classifier, classifier_outputs)
        );
        // Beyond its two encodings, a sample is MLP_h and four two-layer heads.
        let heads_outputs = config.proposal.iter().sum::<usize>()
            + 4 * config.head_hidden
            + PART_SIZES.iter().sum::<usize>();
        let apn = Apn::new(&config, &device).num_params() - encoder;
        assert_eq!(
            total(&apn_step(&config, 1, 0)) / 3.0 - encoding(2, 0),
            per_row(apn, heads_outputs)
        );
        // An edge costs each layer one map of the hidden size.
        let per_edge = 2.0 * (config.encoder.hidden * config.encoder.hidden) as f64;
        let layers = config.encoder.layers as f64;
        assert_eq!(encoding(2, 10) - encoding(2, 0), 20.0 * layers * per_edge);
        // Each forward product brings two backward ones of its size.
        let step = afe_step(&config, 4, 7);
        assert_eq!(step.len() % 3, 0);
        for p in step.chunks(3) {
            assert!(p[0].flops() == p[1].flops() && p[1].flops() == p[2].flops());
        }
    }
}
