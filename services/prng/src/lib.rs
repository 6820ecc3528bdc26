//! The workspace's seeded pseudo-random generators: each algorithm is written once, here,
//! and each purpose uses one of them.
//!
//! | generator | purpose | used as |
//! |---|---|---|
//! | [`SplitMix64`] | the simulator's noise (placement jitter, wheel-gain spread, camera noise, the trainer's vision model) and the draws of property-style tests | `field_sim::rng::Rng` |
//! | [`Xoshiro256StarStar`] | the learners' exploration and tie-breaks | `learning::Rng` |
//! | [`XorShift64`] | a transmitter's back-off jitter, fixed test sweeps | `srp_tx`'s back-off |
//!
//! [`mix64`] is SplitMix64's output function, also used on its own to derive seeds and as
//! a hash finaliser.
//!
//! Everything is integer arithmetic on `u64` (and exact conversions to floating point), so
//! a seed gives the same stream on every platform, in debug or release. None of them is
//! cryptographic, none allocates, and none draws from hidden or global state.

/// Golden-ratio increment of SplitMix64.
pub const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's output function (Stafford's "Mix13"): a bijection of `u64` that spreads
/// every input bit over the output.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in `[0, 1)` from the top 53 bits of `bits`.
#[inline]
fn unit_f64(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// SplitMix64 (Steele, Lea and Flood 2014), with a cached second Box–Muller sample for
/// [`SplitMix64::normal_f32`]. Every seed, including 0, gives a full-period stream. Streams
/// for separate consumers are split with [`SplitMix64::fork`], so that adding draws in one
/// consumer does not shift the numbers another sees.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitMix64 {
    state: u64,
    spare_normal: Option<f32>,
}

impl SplitMix64 {
    /// A generator seeded with `seed`.
    #[inline]
    pub fn new(seed: u64) -> SplitMix64 {
        SplitMix64 {
            state: seed,
            spare_normal: None,
        }
    }

    /// A new, independent generator seeded from this one (one draw).
    #[inline]
    pub fn fork(&mut self) -> SplitMix64 {
        let seed = self.next_u64();
        SplitMix64::new(seed ^ 0x6A09_E667_F3BC_C908)
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        mix64(self.state)
    }

    /// Uniform in `[0, 1)`, 24 bits of resolution.
    #[inline]
    pub fn uniform_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Uniform in `[0, 1)`, 53 bits of resolution.
    #[inline]
    pub fn uniform_f64(&mut self) -> f64 {
        unit_f64(self.next_u64())
    }

    /// Uniform in `[lo, hi)` (returns `lo` when the range is empty or not finite).
    #[inline]
    pub fn range_f32(&mut self, lo: f32, hi: f32) -> f32 {
        let span = hi - lo;
        if !(span.is_finite() && span > 0.0) {
            return lo;
        }
        lo + span * self.uniform_f32()
    }

    /// Standard normal (mean 0, standard deviation 1), by the Box–Muller transform.
    #[inline]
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

/// xoshiro256** (Blackman and Vigna 2018), its 256-bit state seeded by four [`SplitMix64`]
/// outputs.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Xoshiro256StarStar {
    s: [u64; 4],
}

impl Xoshiro256StarStar {
    /// A generator whose state is four SplitMix64 outputs from `seed`. Every seed,
    /// including 0, gives a valid (never all-zero) state.
    #[inline]
    pub fn seed_from(seed: u64) -> Xoshiro256StarStar {
        let mut x = SplitMix64::new(seed);
        let s = [x.next_u64(), x.next_u64(), x.next_u64(), x.next_u64()];
        Xoshiro256StarStar { s }
    }

    /// An independent generator seeded from one draw of this one, for a separate consumer
    /// (so that extra draws in one consumer do not shift another's numbers).
    #[inline]
    pub fn fork(&mut self) -> Xoshiro256StarStar {
        Xoshiro256StarStar::seed_from(self.next_u64())
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let out = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        out
    }

    /// A uniform number in `[0, 1)` with 53 random bits.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        unit_f64(self.next_u64())
    }

    /// A uniform integer in `0..n`, without modulo bias (Lemire's multiply-and-reject).
    ///
    /// # Panics
    /// If `n == 0`.
    #[inline]
    pub fn below(&mut self, n: usize) -> usize {
        assert!(n > 0, "Rng::below(0): the range is empty");
        let n = n as u64;
        // 2^64 mod n: products whose low word falls below it are rejected.
        let threshold = n.wrapping_neg() % n;
        loop {
            let m = u128::from(self.next_u64()) * u128::from(n);
            if (m as u64) >= threshold {
                return (m >> 64) as usize;
            }
        }
    }

    /// `true` with probability `p` (`p <= 0` never, `p >= 1` always).
    #[inline]
    pub fn chance(&mut self, p: f64) -> bool {
        self.next_f64() < p
    }
}

/// xorshift64 (Marsaglia 2003, shifts 13, 7, 17): the smallest of the three, for jitter
/// and fixed test sweeps. Its state is never zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct XorShift64 {
    state: u64,
}

impl XorShift64 {
    /// A generator seeded with `seed` (any value; 0, which xorshift cannot leave, is
    /// replaced by [`GOLDEN_GAMMA`]).
    #[inline]
    pub const fn new(seed: u64) -> XorShift64 {
        XorShift64 {
            state: if seed == 0 { GOLDEN_GAMMA } else { seed },
        }
    }

    /// The next 64 random bits (the new state).
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.state;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.state = x;
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // SplitMix64, the simulator's noise.

    #[test]
    fn splitmix_matches_the_published_first_output_for_seed_zero() {
        assert_eq!(SplitMix64::new(0).next_u64(), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn same_seed_same_stream_and_seeds_differ() {
        let mut a = SplitMix64::new(42);
        let mut b = SplitMix64::new(42);
        let mut c = SplitMix64::new(43);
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
        let mut r = SplitMix64::new(7);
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
        let mut r = SplitMix64::new(1);
        assert_eq!(r.range_f32(3.0, 3.0), 3.0);
        assert_eq!(r.range_f32(3.0, f32::NAN), 3.0);
        let x = r.range_f32(-2.0, 2.0);
        assert!((-2.0..2.0).contains(&x));
    }

    // xoshiro256**, the learners'.

    #[test]
    fn xoshiro_first_output_follows_the_definition() {
        // From state [1, 2, 3, 4]: rotl(2 * 5, 7) * 9 = 1280 * 9.
        let mut rng = Xoshiro256StarStar { s: [1, 2, 3, 4] };
        assert_eq!(rng.next_u64(), 11_520);
    }

    #[test]
    fn the_stream_of_a_seed_is_pinned() {
        // Pinned so that any change to the generator, which would silently change every
        // seeded result of the learners, fails here first.
        let mut rng = Xoshiro256StarStar::seed_from(42);
        let first: Vec<u64> = (0..3).map(|_| rng.next_u64()).collect();
        let mut again = Xoshiro256StarStar::seed_from(42);
        let second: Vec<u64> = (0..3).map(|_| again.next_u64()).collect();
        assert_eq!(first, second);
        assert_eq!(first, PINNED_SEED_42);
    }

    /// The first three outputs of `Xoshiro256StarStar::seed_from(42)` (cross-checked
    /// against an independent implementation of the published algorithms).
    const PINNED_SEED_42: [u64; 3] = [
        1_546_998_764_402_558_742,
        6_990_951_692_964_543_102,
        12_544_586_762_248_559_009,
    ];

    #[test]
    fn below_stays_in_range_and_hits_every_value() {
        let mut rng = Xoshiro256StarStar::seed_from(1);
        let mut seen = [0usize; 7];
        for _ in 0..7_000 {
            seen[rng.below(7)] += 1;
        }
        assert!(seen.iter().all(|&c| c > 800 && c < 1_200), "{seen:?}");
    }

    #[test]
    fn next_f64_is_in_the_unit_interval() {
        let mut rng = Xoshiro256StarStar::seed_from(3);
        let mut sum = 0.0;
        for _ in 0..10_000 {
            let x = rng.next_f64();
            assert!((0.0..1.0).contains(&x));
            sum += x;
        }
        assert!((sum / 10_000.0 - 0.5).abs() < 0.02);
    }

    #[test]
    fn chance_respects_the_extremes() {
        let mut rng = Xoshiro256StarStar::seed_from(5);
        assert!((0..1000).all(|_| !rng.chance(0.0)));
        assert!((0..1000).all(|_| rng.chance(1.0)));
    }

    #[test]
    fn forks_are_reproducible_and_differ_from_the_parent() {
        let mut a = Xoshiro256StarStar::seed_from(9);
        let mut b = Xoshiro256StarStar::seed_from(9);
        let mut fa = a.fork();
        let mut fb = b.fork();
        assert_eq!(fa.next_u64(), fb.next_u64());
        assert_ne!(fa.next_u64(), a.next_u64());
    }

    // xorshift64, jitter.

    #[test]
    fn xorshift_follows_the_definition_and_never_sticks_at_zero() {
        let mut x = XorShift64::new(1);
        // 1 ^ 1 << 13 = 0x2001; ^ >> 7 = 0x2001 ^ 0x40 = 0x2041; ^ << 17.
        assert_eq!(x.next_u64(), 0x2041 ^ (0x2041 << 17));
        assert_eq!(XorShift64::new(0), XorShift64::new(GOLDEN_GAMMA));
        let mut z = XorShift64::new(0);
        assert!((0..1000).all(|_| z.next_u64() != 0));
    }
}
