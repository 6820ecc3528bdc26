//! A tiny seeded pseudo-random generator (SplitMix64) for everything in the simulator that
//! needs noise: placement jitter, wheel-gain spread, camera noise.
//!
//! It is deterministic given its seed, allocation-free, and not cryptographic. Streams for
//! separate consumers are split with [`Rng::fork`], so adding draws in one consumer does not
//! shift the numbers another consumer sees.

/// SplitMix64 generator with a cached second Box–Muller sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Rng {
    state: u64,
    spare_normal: Option<f32>,
}

/// Golden-ratio increment of SplitMix64.
const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

impl Rng {
    /// A generator seeded with `seed`. Every seed, including 0, gives a full-period stream.
    pub fn new(seed: u64) -> Rng {
        Rng {
            state: seed,
            spare_normal: None,
        }
    }

    /// A new, independent generator seeded from this one (one draw).
    pub fn fork(&mut self) -> Rng {
        let seed = self.next_u64();
        Rng::new(seed ^ 0x6A09_E667_F3BC_C908)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GAMMA);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`, 24 bits of resolution.
    pub fn uniform_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Uniform in `[0, 1)`, 53 bits of resolution.
    pub fn uniform_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[lo, hi)` (returns `lo` when the range is empty or not finite).
    pub fn range_f32(&mut self, lo: f32, hi: f32) -> f32 {
        let span = hi - lo;
        if !(span.is_finite() && span > 0.0) {
            return lo;
        }
        lo + span * self.uniform_f32()
    }

    /// Standard normal (mean 0, standard deviation 1), by the Box–Muller transform.
    pub fn normal_f32(&mut self) -> f32 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        // u1 in (0, 1] so that ln(u1) is finite.
        let u1 = 1.0 - self.uniform_f64();
        let u2 = self.uniform_f64();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (core::f64::consts::TAU * u2).sin_cos();
        self.spare_normal = Some((r * s) as f32);
        (r * c) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_seeds_differ() {
        let mut a = Rng::new(42);
        let mut b = Rng::new(42);
        let mut c = Rng::new(43);
        let mut differs = false;
        for _ in 0..100 {
            let x = a.next_u64();
            assert_eq!(x, b.next_u64());
            differs |= x != c.next_u64();
        }
        assert!(differs);
    }

    #[test]
    fn uniform_in_unit_interval_and_normal_moments() {
        let mut r = Rng::new(7);
        let n = 20_000;
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let u = r.uniform_f32();
            assert!((0.0..1.0).contains(&u));
            let z = r.normal_f32() as f64;
            assert!(z.is_finite());
            sum += z;
            sum2 += z * z;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.05, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "variance {var}");
    }

    #[test]
    fn range_handles_bad_bounds() {
        let mut r = Rng::new(1);
        assert_eq!(r.range_f32(3.0, 3.0), 3.0);
        assert_eq!(r.range_f32(3.0, f32::NAN), 3.0);
        let x = r.range_f32(-2.0, 2.0);
        assert!((-2.0..2.0).contains(&x));
    }
}
