//! How this machine's tensor arithmetic rounds, recorded with every checkpoint, so that a model
//! trained on another kind of CPU is reported rather than silently giving other figures.
//!
//! The same seeds give the same models only where the CPU kernels round alike, and burn's CPU
//! backend chooses them from the machine: `gemm` blocks a product's inner dimension by the L1
//! data cache's size and associativity (read from `/sys`; 768-deep blocks of a 2304-deep
//! product with a 48 KiB 12-way L1, 461-deep with a 32 KiB 8-way one, which changes the
//! rounding of most entries: the test below), and burn-flex's reductions and element-wise
//! kernels take AVX-512 where the CPU has it. A [`Numerics`] is a digest of products,
//! reductions and transcendental functions at the networks' own widths, with the two inputs
//! that choose the kernels beside it to say why two digests differ.

use std::sync::OnceLock;

use burn::prelude::*;
use serde::{Deserialize, Serialize};
use tal_vocab::rng::SceneRng;

use super::checkpoint::sha256_hex;

/// The rounding behaviour of a machine's tensor arithmetic.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Numerics {
    /// SHA-256 (first 16 hex digits) of a seeded 96 × 2304 · 2304 × 1024 product (the AFE's
    /// up-sampling of a state pair), its row sums, and exp and tanh of it: equal digests round
    /// those kernels alike.
    pub digest: String,
    /// The L1 data cache as `gemm` reads it (`48 KiB 12-way`), which sets its blocking.
    pub l1d: String,
    /// The widest SIMD burn-flex's kernels dispatch to (`avx512`, `avx2`, or `other`).
    pub simd: String,
}

impl Numerics {
    /// This machine's, computed once per process (a few milliseconds).
    pub fn this_machine() -> &'static Numerics {
        static THIS: OnceLock<Numerics> = OnceLock::new();
        THIS.get_or_init(|| Numerics {
            digest: digest(&Device::flex()),
            l1d: {
                let l1 = gemm_common::cache::CACHE_INFO[0];
                format!("{} KiB {}-way", l1.cache_bytes / 1024, l1.associativity)
            },
            simd: simd_level().to_string(),
        })
    }

    /// A sentence saying that `recorded` (a checkpoint's) rounds otherwise than this machine,
    /// or `None` when they agree.
    pub fn differs(recorded: &Numerics, what: &str) -> Option<String> {
        let here = Numerics::this_machine();
        (recorded.digest != here.digest).then(|| {
            format!(
                "{what} was trained on a machine whose tensor arithmetic rounds otherwise \
                 (digest {}, L1d {}, {}; here {}, {}, {}): plans made with it here may differ \
                 from those recorded with it, and training again here gives other models",
                recorded.digest, recorded.l1d, recorded.simd, here.digest, here.l1d, here.simd
            )
        })
    }
}

fn simd_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "avx512";
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            return "avx2";
        }
    }
    "other"
}

/// The widths of the product the digest is made of: rows of a batch, the 36 × 32 × 2 state
/// pair encoding, the up-sampling's hidden width.
const PRODUCT: (usize, usize, usize) = (96, 2304, 1024);

fn seeded(len: usize, seed: u64) -> Vec<f32> {
    let mut rng = SceneRng::new(seed);
    (0..len).map(|_| rng.uniform() - 0.5).collect()
}

fn digest(device: &Device) -> String {
    let (m, k, n) = PRODUCT;
    let a = Tensor::<2>::from_data(TensorData::new(seeded(m * k, 1), [m, k]), device);
    let b = Tensor::<2>::from_data(TensorData::new(seeded(k * n, 2), [k, n]), device);
    let product = a.matmul(b);
    let parts = [
        product.clone().sum_dim(1),
        product.clone().exp(),
        product.clone().tanh(),
        product,
    ];
    let bytes: Vec<Vec<u8>> = parts
        .into_iter()
        .map(|t| {
            let values: Vec<f32> = t
                .into_data()
                .try_to_vec::<f32>()
                .expect("the digest's tensors are f32");
            values.iter().flat_map(|v| v.to_le_bytes()).collect()
        })
        .collect();
    let refs: Vec<&[u8]> = bytes.iter().map(Vec::as_slice).collect();
    sha256_hex(&refs)[..16].to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The product of `a` (m × k) and `b` (k × n), row-major, with its inner dimension cut into
    /// blocks of `kc` as `gemm` cuts it: each block's partial product added to the sum so far.
    /// (gemm cuts a block again where `kc` is deeper than the blocks this machine allows.)
    fn blocked(a: &[f32], b: &[f32], (m, k, n): (usize, usize, usize), kc: usize) -> Vec<f32> {
        let mut sum = vec![0f32; m * n];
        for start in (0..k).step_by(kc) {
            let depth = kc.min(k - start);
            // SAFETY: the pointers and strides describe `a`'s columns start..start + depth,
            // `b`'s rows start..start + depth and all of `sum`, each inside its vector.
            unsafe {
                gemm::gemm(
                    m,
                    n,
                    depth,
                    sum.as_mut_ptr(),
                    1,
                    n as isize,
                    start > 0,
                    a.as_ptr().add(start),
                    1,
                    k as isize,
                    b.as_ptr().add(start * n),
                    1,
                    n as isize,
                    1.0,
                    1.0,
                    false,
                    false,
                    false,
                    gemm::Parallelism::None,
                );
            }
        }
        sum
    }

    fn bits_equal(x: &[f32], y: &[f32]) -> usize {
        x.iter()
            .zip(y)
            .filter(|(p, q)| p.to_bits() == q.to_bits())
            .count()
    }

    #[test]
    fn the_inner_block_size_changes_the_rounding_of_most_entries() {
        let (m, k, n) = PRODUCT;
        let (a, b) = (seeded(m * k, 1), seeded(k * n, 2));
        // Blocks of at most 512 are never cut again, whatever the machine: 5 × 461 is what a
        // 32 KiB 8-way L1 gives; 512 the shallowest blocks gemm ever chooses.
        let narrow = blocked(&a, &b, PRODUCT, 461);
        let other = blocked(&a, &b, PRODUCT, 512);
        let same = bits_equal(&narrow, &other);
        assert!(
            same < m * n / 2,
            "{same} of {} entries alike: blocking should matter",
            m * n
        );
        let close = narrow
            .iter()
            .zip(&other)
            .all(|(p, q)| (p - q).abs() <= 1e-4 * p.abs().max(1.0));
        assert!(close, "the blockings should differ by rounding only");
    }

    #[test]
    fn burns_product_is_gemms_with_the_blocks_this_machine_chooses() {
        let (m, k, n) = PRODUCT;
        let (a, b) = (seeded(m * k, 1), seeded(k * n, 2));
        let device = Device::flex();
        let lhs = Tensor::<2>::from_data(TensorData::new(a.clone(), [m, k]), &device);
        let rhs = Tensor::<2>::from_data(TensorData::new(b.clone(), [k, n]), &device);
        let burn: Vec<f32> = lhs.matmul(rhs).into_data().try_to_vec::<f32>().unwrap();
        let l1 = gemm_common::cache::CACHE_INFO[0];
        if (l1.cache_bytes, l1.associativity) != (48 * 1024, 12) {
            return; // measured on this geometry only (below); others block otherwise
        }
        // Measured on an AMD EPYC with a 48 KiB 12-way L1 (2026-12-24): gemm-common 0.19's
        // `kernel_params` allows blocks of up to 64 × 16 (the ways' next power of two) = 1024
        // and evens them out over k: 3 blocks of 768, where a 32 KiB 8-way L1 allows 512 and
        // so takes 5 of 461.
        assert_eq!(bits_equal(&burn, &blocked(&a, &b, PRODUCT, 768)), m * n);
        assert!(bits_equal(&burn, &blocked(&a, &b, PRODUCT, 461)) < m * n / 2);
    }

    #[test]
    fn the_digest_is_stable_and_a_recorded_one_that_differs_is_reported() {
        let here = Numerics::this_machine();
        eprintln!("this machine: {here:?}");
        assert_eq!(digest(&Device::flex()), here.digest);
        assert_eq!(Numerics::differs(here, "afe"), None);
        let elsewhere = Numerics {
            digest: "0123456789abcdef".into(),
            l1d: "32 KiB 8-way".into(),
            simd: "avx2".into(),
        };
        let said = Numerics::differs(&elsewhere, "models/I/seed-0/afe").unwrap();
        assert!(
            said.starts_with("models/I/seed-0/afe was trained"),
            "{said}"
        );
        assert!(
            said.contains("32 KiB 8-way") && said.contains(&here.l1d),
            "{said}"
        );
    }
}
