//! A small seeded random number generator whose whole state is one `u64`, so it is part of
//! every snapshot and a restored scene draws the same numbers as the original.

/// SplitMix64 (Steele, Lea and Flood, 2014): tiny, fast and good enough for spawn noise.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SceneRng {
    state: u64,
}

impl SceneRng {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> SceneRng {
        SceneRng { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Normal with mean 0 and standard deviation `sigma` (Box-Muller, with libm so the bits do
    /// not depend on the platform's maths library).
    pub fn normal(&mut self, sigma: f32) -> f32 {
        let u1 = 1.0 - self.uniform(); // (0, 1]: keeps the logarithm finite
        let u2 = self.uniform();
        sigma * libm::sqrtf(-2.0 * libm::logf(u1)) * libm::cosf(2.0 * core::f32::consts::PI * u2)
    }

    /// Uniform integer in [0, n); n must be positive.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_numbers_and_plausible_normals() {
        let mut a = SceneRng::new(7);
        let mut b = SceneRng::new(7);
        for _ in 0..100 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
        let mut r = SceneRng::new(1);
        let xs: Vec<f32> = (0..20_000).map(|_| r.normal(0.05)).collect();
        let mean = xs.iter().sum::<f32>() / xs.len() as f32;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / xs.len() as f32;
        assert!(mean.abs() < 0.002, "mean {mean}");
        assert!((var.sqrt() - 0.05).abs() < 0.003, "sd {}", var.sqrt());
    }
}
