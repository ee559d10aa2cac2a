//! Dropout with masks drawn from a seeded host generator (beyond the paper, `train
//! --apn-dropout`). burn's own `Dropout` draws from the backend's one generator per process,
//! which the data-parallel shards of a step share from two threads, so the masks (and the
//! trained weights) would depend on how the threads interleave. Here each shard's masks come
//! from a generator seeded by the run's seed and the shard's own samples: the same run gives
//! the same weights.

use std::cell::RefCell;

use burn::prelude::*;
use tal_vocab::rng::SceneRng;

/// Zeroes each number of a hidden activation with probability `p` while training, and scales
/// the kept ones by 1 / (1 − p); the identity when `p` is 0 or the device keeps no gradients
/// (validation, planning).
pub struct Dropout {
    p: f32,
    rng: RefCell<SceneRng>,
}

impl Dropout {
    /// No dropout.
    pub fn off() -> Dropout {
        Dropout::new(0.0, 0, std::iter::empty())
    }

    /// Dropout with probability `p`, its masks seeded by `seed` and `samples` (the ids that
    /// make a batch what it is, in order).
    pub fn new(p: f32, seed: u64, samples: impl IntoIterator<Item = i64>) -> Dropout {
        // FNV-1a over the seed and the ids: a batch's masks change when its samples do.
        let mut hash: u64 = 0xcbf2_9ce4_8422_2325 ^ seed;
        for id in samples {
            for byte in id.to_le_bytes() {
                hash = (hash ^ byte as u64).wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
        Dropout {
            p,
            rng: RefCell::new(SceneRng::new(hash)),
        }
    }

    /// `x` with this layer's dropout applied.
    pub fn apply(&self, x: Tensor<2>) -> Tensor<2> {
        // p first: `run` passes every forward pass (planning's too) through a dropout that is off.
        if self.p <= 0.0 {
            return x;
        }
        let device = x.device();
        if !device.is_autodiff() {
            return x;
        }
        let [rows, cols] = x.dims();
        let scale = 1.0 / (1.0 - self.p);
        let mut rng = self.rng.borrow_mut();
        let mask: Vec<f32> = (0..rows * cols)
            .map(|_| if rng.uniform() < self.p { 0.0 } else { scale })
            .collect();
        x * Tensor::<2>::from_data(TensorData::new(mask, [rows, cols]), &device)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn dropout_zeroes_about_p_of_the_numbers_and_scales_the_rest_while_training() {
        let device = Device::flex().autodiff();
        let x = Tensor::<2>::ones([64, 100], &device);
        let out = values(Dropout::new(0.25, 3, [1, 2, 3]).apply(x));
        let zeros = out.iter().filter(|&&v| v == 0.0).count() as f32 / out.len() as f32;
        assert!((zeros - 0.25).abs() < 0.03, "{zeros}");
        assert!(
            out.iter()
                .all(|&v| v == 0.0 || (v - 1.0 / 0.75).abs() < 1e-6)
        );
    }

    #[test]
    fn dropout_masks_are_fixed_by_the_seed_and_the_samples() {
        let device = Device::flex().autodiff();
        let x = || Tensor::<2>::ones([8, 32], &device);
        let mask = |seed: u64, ids: [i64; 2]| values(Dropout::new(0.5, seed, ids).apply(x()));
        assert_eq!(mask(1, [4, 5]), mask(1, [4, 5]));
        assert_ne!(mask(1, [4, 5]), mask(2, [4, 5]));
        assert_ne!(mask(1, [4, 5]), mask(1, [5, 4]));
    }

    #[test]
    fn dropout_is_the_identity_without_gradients_or_at_zero() {
        let x = Tensor::<2>::ones([4, 8], &Device::flex());
        assert_eq!(
            values(Dropout::new(0.5, 1, [1]).apply(x.clone())),
            vec![1.0; 32]
        );
        let y = Tensor::<2>::ones([4, 8], &Device::flex().autodiff());
        assert_eq!(values(Dropout::off().apply(y)), vec![1.0; 32]);
    }
}
