//! The losses of paper §III-B and §III-D, written out so that each can be checked against its
//! formula:
//! - [`block_cross_entropy`]: the classifier's and the APN's loss, a softmax cross-entropy per
//!   one-hot block (name, object, second object + none, state + none), summed over the blocks
//!   and averaged over the batch. The paper says BCE over the concatenated one-hots; a mean of
//!   87 sigmoid BCEs, 83 of them on classes that are off, starved the classifier (it stayed below
//!   the majority rule), while each block is a choice of exactly one class;
//! - [`feature_cosine`]: L_f over every pair of action features in a batch: 1 - cos for equal
//!   actions, max(0, cos - ε) for different ones;
//! - [`additivity`]: L_add, made scale-free: ||F12 + F23 - F13||² / (||F12||² + ||F23||² +
//!   ||F13||²) per triplet, averaged. On raw squared error its weight beside the other losses
//!   depended on the features' scale (summed over 4096 numbers it started near 26 000 against
//!   L_cls's 0.4); dividing by ||F13||² alone would explode for an action followed by its
//!   inverse (F13 ≈ 0), which the datasets contain.

use burn::prelude::*;

use super::parts::block_log_softmax;

/// Sum over the four blocks of the mean over rows of `−log softmax(block)[target]`, for `targets`
/// the concatenated one-hots of the actions.
pub fn block_cross_entropy(logits: Tensor<2>, targets: Tensor<2>) -> Tensor<1> {
    let rows = logits.dims()[0].max(1) as f32;
    (block_log_softmax(logits) * targets).sum().neg() / rows
}

/// L_f over all pairs (i ≠ j) of the rows of `features` [n, d], whose actions are `labels`:
/// 1 - cos(F_i, F_j) when the actions are equal, max(0, cos(F_i, F_j) - margin) otherwise.
pub fn feature_cosine(features: Tensor<2>, labels: &[u32], margin: f32) -> Tensor<1> {
    let [n, _] = features.dims();
    let device = features.device();
    let norms = features
        .clone()
        .powi_scalar(2)
        .sum_dim(1)
        .sqrt()
        .clamp_min(1e-8);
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

/// L_add: per triplet ||F12 + F23 − F13||² / (||F12||² + ||F23||² + ||F13||²), averaged.
pub fn additivity(f12: Tensor<2>, f23: Tensor<2>, f13: Tensor<2>) -> Tensor<1> {
    let square = |t: Tensor<2>| t.powi_scalar(2).sum_dim(1);
    let error = square(f12.clone() + f23.clone() - f13.clone());
    let scale = square(f12) + square(f23) + square(f13);
    (error / scale.clamp_min(1e-12)).mean()
}

/// The mean Euclidean norm of the rows of `features` (logged beside the losses: the cosine and
/// additivity losses do not fix the features' scale).
pub fn mean_norm(features: Tensor<2>) -> Tensor<1> {
    features.powi_scalar(2).sum_dim(1).sqrt().mean()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::models::parts::{PART_OFFSETS, PART_SIZES, PARTS_LEN};

    /// A matrix of these rows, on the CPU.
    pub(crate) fn t(rows: &[&[f32]]) -> Tensor<2> {
        let cols = rows[0].len();
        Tensor::from_data(
            TensorData::new(rows.concat(), [rows.len(), cols]),
            &Device::flex(),
        )
    }

    /// A one-number tensor's number.
    pub(crate) fn value(x: Tensor<1>) -> f32 {
        x.into_scalar::<f32>()
    }

    #[test]
    fn the_block_cross_entropy_is_the_sum_of_each_blocks_softmax_cross_entropy() {
        // Two rows of arbitrary logits, each with one target class per block.
        let logits: Vec<Vec<f32>> = (0..2)
            .map(|r| {
                (0..PARTS_LEN)
                    .map(|i| ((i * 31 + r * 17) % 11) as f32 * 0.3 - 1.0)
                    .collect()
            })
            .collect();
        let classes = [[3, 20, 35, 4], [0, 0, 7, 1]];
        let mut expected = 0.0f64;
        let mut targets = vec![vec![0f32; PARTS_LEN]; 2];
        for r in 0..2 {
            for b in 0..4 {
                let block = &logits[r][PART_OFFSETS[b]..PART_OFFSETS[b] + PART_SIZES[b]];
                let log_z = block.iter().map(|&x| (x as f64).exp()).sum::<f64>().ln();
                expected += log_z - block[classes[r][b]] as f64;
                targets[r][PART_OFFSETS[b] + classes[r][b]] = 1.0;
            }
        }
        expected /= 2.0;
        let rows: Vec<&[f32]> = logits.iter().map(|r| r.as_slice()).collect();
        let trows: Vec<&[f32]> = targets.iter().map(|r| r.as_slice()).collect();
        let got = value(block_cross_entropy(t(&rows), t(&trows)));
        assert!(
            (got as f64 - expected).abs() < 1e-4,
            "{got} against {expected}"
        );
        // Confident and right costs almost nothing; four uniform blocks cost the sum of log sizes.
        let mut sure = vec![0f32; PARTS_LEN];
        for b in 0..4 {
            sure[PART_OFFSETS[b] + classes[0][b]] = 50.0;
        }
        assert!(value(block_cross_entropy(t(&[&sure]), t(&[&targets[0]]))) < 1e-4);
        let uniform = value(block_cross_entropy(
            t(&[&vec![0.0; PARTS_LEN]]),
            t(&[&targets[0]]),
        ));
        let log_sizes: f32 = PART_SIZES.iter().map(|&s| (s as f32).ln()).sum();
        assert!((uniform - log_sizes).abs() < 1e-4);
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
        assert!(
            value(feature_cosine(
                t(&[&[1.0, 0.0], &[-1.0, 0.0]]),
                &[1, 2],
                margin
            ))
            .abs()
                < 1e-6
        );
    }

    #[test]
    fn additivity_is_relative_and_does_not_depend_on_scale() {
        let f12 = t(&[&[1.0, 2.0], &[0.0, 0.0]]);
        let f23 = t(&[&[3.0, 4.0], &[1.0, 1.0]]);
        let f13 = t(&[&[4.0, 5.0], &[1.0, 3.0]]);
        // Row 0: error 1 over 5 + 25 + 41 = 71; row 1: error 4 over 0 + 2 + 10 = 12.
        let expected = (1.0 / 71.0 + 4.0 / 12.0) / 2.0;
        assert!((value(additivity(f12.clone(), f23.clone(), f13.clone())) - expected).abs() < 1e-6);
        let scaled = value(additivity(f12 * 1000.0, f23 * 1000.0, f13 * 1000.0));
        assert!(
            (scaled - expected).abs() < 1e-5,
            "the same at a thousand times the scale: {scaled}"
        );
        // An exact sum costs nothing, and so does an action followed by its inverse.
        assert!(
            value(additivity(
                t(&[&[1.0, 2.0]]),
                t(&[&[-1.0, -2.0]]),
                t(&[&[0.0, 0.0]])
            )) < 1e-6
        );
        assert!((value(mean_norm(t(&[&[3.0, 4.0], &[0.0, 1.0]]))) - 3.0).abs() < 1e-6);
    }
}
