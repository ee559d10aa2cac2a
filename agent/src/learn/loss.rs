//! The losses of paper §III-B and §III-D, written out so that each can be checked against its
//! formula:
//! - [`bce_with_logits`]: binary cross-entropy on the concatenated one-hots (L_cls and the APN's);
//! - [`feature_cosine`]: L_f over every pair of action features in a batch: 1 - cos for equal
//!   actions, max(0, cos - ε) for different ones;
//! - [`additivity`]: L_add = ||F12 + F23 - F13||², averaged over the batch and divided by the
//!   feature size, so that its weight beside the other losses does not grow with the 4096
//!   numbers of a feature (summed, it started at about 26000 against L_cls's 0.4 and drowned it).

use burn::prelude::*;
use burn::tensor::activation::log_sigmoid;

/// Mean over all elements of -(t log σ(x) + (1 - t) log σ(-x)).
pub fn bce_with_logits(logits: Tensor<2>, targets: Tensor<2>) -> Tensor<1> {
    let positive = targets.clone() * log_sigmoid(logits.clone());
    let negative = (targets.neg() + 1.0) * log_sigmoid(logits.neg());
    (positive + negative).neg().mean()
}

/// Mean over all elements of -(t log p + (1 - t) log(1 - p)), for probabilities `p` (the APN's
/// softmax blocks), clamped away from 0 and 1.
pub fn bce_on_probabilities(p: Tensor<2>, targets: Tensor<2>) -> Tensor<1> {
    let p = p.clamp(1e-7, 1.0 - 1e-7);
    let positive = targets.clone() * p.clone().log();
    let negative = (targets.neg() + 1.0) * (p.neg() + 1.0).log();
    (positive + negative).neg().mean()
}

/// L_f over all pairs (i ≠ j) of the rows of `features` [n, d], whose actions are `labels`:
/// 1 - cos(F_i, F_j) when the actions are equal, max(0, cos(F_i, F_j) - margin) otherwise.
pub fn feature_cosine(features: Tensor<2>, labels: &[u32], margin: f32) -> Tensor<1> {
    let [n, _] = features.dims();
    let device = features.device();
    let norms = features.clone().powi_scalar(2).sum_dim(1).sqrt().clamp_min(1e-8);
    let unit = features / norms;
    let cos = unit.clone().matmul(unit.transpose());
    let mut same = vec![0f32; n * n];
    let mut different = vec![0f32; n * n];
    for i in 0..n {
        for j in (0..n).filter(|&j| j != i) {
            if labels[i] == labels[j] {
                same[i * n + j] = 1.0;
            } else {
                different[i * n + j] = 1.0;
            }
        }
    }
    let pairs = (n * (n - 1)).max(1) as f32;
    let same = Tensor::<2>::from_data(TensorData::new(same, [n, n]), &device);
    let different = Tensor::<2>::from_data(TensorData::new(different, [n, n]), &device);
    let pull = (cos.clone().neg() + 1.0) * same;
    let push = (cos - margin).clamp_min(0.0) * different;
    (pull + push).sum() / pairs
}

/// L_add: the squared distance of F12 + F23 from F13 per feature number, averaged over the batch.
pub fn additivity(f12: Tensor<2>, f23: Tensor<2>, f13: Tensor<2>) -> Tensor<1> {
    (f12 + f23 - f13).powi_scalar(2).mean()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(rows: &[&[f32]]) -> Tensor<2> {
        let cols = rows[0].len();
        Tensor::from_data(TensorData::new(rows.concat(), [rows.len(), cols]), &Device::flex())
    }

    fn value(x: Tensor<1>) -> f32 {
        x.into_scalar::<f32>()
    }

    #[test]
    fn binary_cross_entropy_matches_its_formula() {
        let (x, y) = (t(&[&[0.5, -2.0], &[3.0, 0.0]]), t(&[&[1.0, 0.0], &[0.0, 1.0]]));
        let sigma = |v: f32| 1.0 / (1.0 + (-v).exp());
        let expected = -((sigma(0.5)).ln() + (1.0 - sigma(-2.0)).ln() + (1.0 - sigma(3.0)).ln() + sigma(0.0).ln()) / 4.0;
        assert!((value(bce_with_logits(x, y)) - expected).abs() < 1e-5);
    }

    #[test]
    fn binary_cross_entropy_on_probabilities_matches_its_formula() {
        let (p, y) = (t(&[&[0.9, 0.2]]), t(&[&[1.0, 0.0]]));
        let expected = -(0.9f32.ln() + 0.8f32.ln()) / 2.0;
        assert!((value(bce_on_probabilities(p, y)) - expected).abs() < 1e-5);
    }

    #[test]
    fn the_cosine_loss_pulls_equal_actions_and_pushes_different_ones_below_the_margin() {
        // Rows 0 and 1: the same action, at 90°; row 2: another action, at 45° from row 0.
        let f = t(&[&[1.0, 0.0], &[0.0, 1.0], &[1.0, 1.0]]);
        let c = std::f32::consts::FRAC_1_SQRT_2;
        let margin = 0.1;
        // Ordered pairs: (0,1),(1,0) equal, cos 0 → 1 each; (0,2),(2,0),(1,2),(2,1) different, cos c → c - margin each.
        let expected = (2.0 * 1.0 + 4.0 * (c - margin)) / 6.0;
        assert!((value(feature_cosine(f.clone(), &[7, 7, 9], margin)) - expected).abs() < 1e-5);
        // Different actions already below the margin cost nothing.
        assert!(value(feature_cosine(t(&[&[1.0, 0.0], &[-1.0, 0.0]]), &[1, 2], margin)).abs() < 1e-6);
    }

    #[test]
    fn additivity_is_the_mean_squared_distance() {
        let f12 = t(&[&[1.0, 2.0], &[0.0, 0.0]]);
        let f23 = t(&[&[3.0, 4.0], &[1.0, 1.0]]);
        let f13 = t(&[&[4.0, 5.0], &[1.0, 3.0]]);
        // Row 0: (0, 1) → 1; row 1: (0, -2) → 4; 5 over 2 rows of 2 numbers.
        assert!((value(additivity(f12, f23, f13)) - 1.25).abs() < 1e-6);
    }
}
