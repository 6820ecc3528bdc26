//! A tile coder (CMAC) over a continuous input vector.
//!
//! Each of `n_tilings` tilings covers the input box with a grid of tiles; tile `d` of a
//! tiling is `(upper_d - lower_d) / tiles_d` wide (the *tile width* `w_d`). An input
//! activates one tile per tiling, and `Q` is the mean of the weights of those tiles.
//!
//! Tiling `k` is shifted along dimension `d` by `((k * (2d + 1)) mod n) / n` of a tile width
//! (the odd displacement vector `1, 3, 5, …` of Miller and Glanz, which avoids the diagonal
//! bias of shifting every dimension alike). Because of the shift each tiling needs
//! `tiles_d + 1` tiles along `d`.
//!
//! **Generalisation and resolution.** Two inputs share the tile of tiling `k` if they fall in
//! the same cell of its grid, so:
//! * inputs that differ by `w_d` or more along any dimension `d` share no tile (in the dense
//!   layout): training at one leaves the other unchanged;
//! * nearer inputs share a number of tiles that falls roughly linearly with distance, so
//!   they share that fraction of what is learnt;
//! * the boundaries of all tilings together cut dimension `d` into cells of width
//!   `w_d / (n / gcd(n, 2d + 1))` — `w_d / n` in every dimension when `n` is a power of two.
//!   That is the resolution ([`Cmac::resolution`]): inputs in the same cell are
//!   indistinguishable; inputs in different cells differ in at least one tile.
//!
//! Inputs are clamped to the box; a NaN coordinate maps to the lower edge.
//!
//! **Layout.** Dense (every tile of every tiling has its own row:
//! `n_tilings * prod(tiles_d + 1)` rows) or hashed into `hash_size` rows, which bounds memory
//! for many dimensions at the cost of occasional collisions between far-apart tiles. The
//! hash is a fixed integer mix, identical on every platform.

use serde::{Deserialize, Serialize};

use crate::value::{
    checked_table_len, Features, Layout, ShapeError, ValueFunction, MAX_ACTIVE_ROWS,
};

/// One input dimension of a CMAC.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CmacDimension {
    /// Smallest input value; smaller inputs are clamped to it.
    pub lower: f64,
    /// Largest input value; larger inputs are clamped to it.
    pub upper: f64,
    /// Tiles per tiling across `[lower, upper]` (before the extra tile the shift needs).
    pub tiles: usize,
}

/// The geometry of a CMAC: what a saved CMAC policy must match to be loaded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CmacShape {
    /// The input dimensions, in input order.
    pub dimensions: Vec<CmacDimension>,
    /// Offset tilings (1 to [`MAX_ACTIVE_ROWS`]; a power of two gives the finest resolution).
    pub n_tilings: usize,
    /// `None` for the dense layout, or the number of rows tiles are hashed into.
    pub hash_size: Option<usize>,
}

/// A CMAC providing `Q(x, a, o)` for `n_actions` own and `n_opponent_actions` opponent
/// actions over inputs `x` of `shape.dimensions.len()` coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CmacRepr")]
pub struct Cmac {
    shape: CmacShape,
    n_actions: usize,
    n_opponent_actions: usize,
    /// Rows of one dense tiling (`prod(tiles_d + 1)`); unused when hashed.
    rows_per_tiling: usize,
    n_rows: usize,
    weights: Vec<f64>,
}

/// The unchecked serialised form of [`Cmac`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CmacRepr {
    shape: CmacShape,
    n_actions: usize,
    n_opponent_actions: usize,
    rows_per_tiling: usize,
    n_rows: usize,
    weights: Vec<f64>,
}

impl TryFrom<CmacRepr> for Cmac {
    type Error = ShapeError;

    fn try_from(r: CmacRepr) -> Result<Self, Self::Error> {
        let mut cmac = Cmac::new(r.shape, r.n_actions, r.n_opponent_actions, 0.0)?;
        if r.weights.len() != cmac.weights.len()
            || r.n_rows != cmac.n_rows
            || r.rows_per_tiling != cmac.rows_per_tiling
        {
            return Err(ShapeError::WeightCount {
                found: r.weights.len(),
                expected: cmac.weights.len(),
            });
        }
        cmac.weights = r.weights;
        Ok(cmac)
    }
}

/// Seed of the tile hash.
const HASH_SEED: u64 = 0x243F_6A88_85A3_08D3;

/// Folds one integer into a running hash (multiply-xorshift).
fn mix(h: u64, x: u64) -> u64 {
    let z = (h ^ x).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z ^ (z >> 29)
}

/// Final avalanche of the tile hash (SplitMix64's finaliser).
fn finish(z: u64) -> u64 {
    prng::mix64(z)
}

fn gcd(mut a: usize, mut b: usize) -> usize {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

impl Cmac {
    /// A CMAC with every weight set to `initial` (so `Q = initial` everywhere).
    pub fn new(
        shape: CmacShape,
        n_actions: usize,
        n_opponent_actions: usize,
        initial: f64,
    ) -> Result<Cmac, ShapeError> {
        if shape.dimensions.is_empty() {
            return Err(ShapeError::Empty { what: "dimensions" });
        }
        if shape.n_tilings == 0 {
            return Err(ShapeError::Empty { what: "n_tilings" });
        }
        if shape.n_tilings > MAX_ACTIVE_ROWS {
            return Err(ShapeError::Tilings {
                found: shape.n_tilings,
                max: MAX_ACTIVE_ROWS,
            });
        }
        for (what, n) in [
            ("n_actions", n_actions),
            ("n_opponent_actions", n_opponent_actions),
        ] {
            if n == 0 {
                return Err(ShapeError::Empty { what });
            }
        }
        if shape.hash_size == Some(0) {
            return Err(ShapeError::Empty { what: "hash_size" });
        }
        if !initial.is_finite() {
            return Err(ShapeError::InitialValue(initial));
        }
        let mut rows_per_tiling: usize = 1;
        for (index, d) in shape.dimensions.iter().enumerate() {
            let finite = d.lower.is_finite() && d.upper.is_finite();
            if !finite || d.lower >= d.upper || !((d.upper - d.lower).is_finite()) {
                return Err(ShapeError::Range {
                    index,
                    lower: d.lower,
                    upper: d.upper,
                });
            }
            if d.tiles == 0 {
                return Err(ShapeError::Empty { what: "tiles" });
            }
            rows_per_tiling = rows_per_tiling.saturating_mul(d.tiles.saturating_add(1));
        }
        let row_len = n_actions.saturating_mul(n_opponent_actions);
        let n_rows = match shape.hash_size {
            Some(m) => m,
            None => rows_per_tiling.saturating_mul(shape.n_tilings),
        };
        let len = checked_table_len(n_rows, row_len)?;
        Ok(Cmac {
            shape,
            n_actions,
            n_opponent_actions,
            rows_per_tiling,
            n_rows,
            weights: vec![initial; len],
        })
    }

    /// The geometry.
    pub fn shape(&self) -> &CmacShape {
        &self.shape
    }

    /// Tile width `w_d` of dimension `d`.
    ///
    /// # Panics
    /// If `d` is not a dimension.
    pub fn tile_width(&self, d: usize) -> f64 {
        let dim = &self.shape.dimensions[d];
        (dim.upper - dim.lower) / dim.tiles as f64
    }

    /// Resolution along dimension `d`: the width of the cells that the boundaries of all
    /// tilings together cut it into, `w_d / (n / gcd(n, 2d + 1))`.
    ///
    /// # Panics
    /// If `d` is not a dimension.
    pub fn resolution(&self, d: usize) -> f64 {
        let n = self.shape.n_tilings;
        let distinct_offsets = n / gcd(n, 2 * d + 1);
        self.tile_width(d) / distinct_offsets as f64
    }
}

impl ValueFunction for Cmac {
    type Input = [f64];

    fn n_rows(&self) -> usize {
        self.n_rows
    }

    fn n_actions(&self) -> usize {
        self.n_actions
    }

    fn n_opponent_actions(&self) -> usize {
        self.n_opponent_actions
    }

    fn max_active_rows(&self) -> usize {
        self.shape.n_tilings
    }

    /// # Panics
    /// If `input` does not have one coordinate per dimension.
    fn features(&self, input: &[f64], out: &mut Features) {
        let dims = &self.shape.dimensions;
        assert_eq!(
            input.len(),
            dims.len(),
            "a CMAC over {} dimensions was given an input of {}",
            dims.len(),
            input.len()
        );
        out.clear();
        let n = self.shape.n_tilings;
        for k in 0..n {
            let mut dense = 0usize;
            let mut stride = 1usize;
            let mut h = mix(HASH_SEED, k as u64);
            for (d, (dim, &x)) in dims.iter().zip(input).enumerate() {
                let width = (dim.upper - dim.lower) / dim.tiles as f64;
                let offset = ((k * (2 * d + 1)) % n) as f64 / n as f64;
                let x = x.clamp(dim.lower, dim.upper);
                // `as usize` saturates: NaN and rounding below zero give 0.
                let c = (((x - dim.lower) / width + offset).floor() as usize).min(dim.tiles);
                dense += c * stride;
                stride *= dim.tiles + 1;
                h = mix(h, c as u64);
            }
            let row = match self.shape.hash_size {
                None => k * self.rows_per_tiling + dense,
                Some(m) => (finish(h) % m as u64) as usize,
            };
            out.push(row);
        }
    }

    fn weights(&self) -> &[f64] {
        &self.weights
    }

    fn weights_mut(&mut self) -> &mut [f64] {
        &mut self.weights
    }

    fn layout(&self) -> Layout {
        Layout::Cmac(self.shape.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(tiles: usize, n_tilings: usize, hash_size: Option<usize>) -> Cmac {
        let shape = CmacShape {
            dimensions: vec![CmacDimension {
                lower: 0.0,
                upper: 1.0,
                tiles,
            }],
            n_tilings,
            hash_size,
        };
        Cmac::new(shape, 2, 1, 0.0).unwrap()
    }

    /// Moves every active weight of action `a` at `x` by `alpha * (target - Q)`, the update
    /// every learner makes, `steps` times.
    fn train(cmac: &mut Cmac, x: &[f64], a: usize, target: f64, alpha: f64, steps: usize) {
        let mut f = Features::new();
        cmac.features(x, &mut f);
        for _ in 0..steps {
            let delta = target - cmac.q(&f, a, 0);
            for &row in f.rows() {
                let i = cmac.index(row, a, 0);
                cmac.weights_mut()[i] += alpha * delta;
            }
        }
    }

    #[test]
    fn one_update_moves_q_at_the_input_by_alpha_delta() {
        let mut cmac = line(10, 8, None);
        train(&mut cmac, &[0.33], 1, 2.0, 0.25, 1);
        assert!((cmac.value(&[0.33], 1, 0) - 0.5).abs() < 1e-12);
        assert_eq!(cmac.value(&[0.33], 0, 0), 0.0, "other actions untouched");
    }

    #[test]
    fn nearby_inputs_share_what_is_learnt_and_far_ones_do_not() {
        // Tile width 0.1, 8 tilings: resolution 0.0125. x0 is the middle of the cell
        // [0.5, 0.5125), away from any boundary.
        let mut cmac = line(10, 8, None);
        let x0 = 0.50625;
        train(&mut cmac, &[x0], 0, 1.0, 0.5, 40);
        let q = |d: f64| cmac.value(&[x0 + d], 0, 0);
        assert!((q(0.0) - 1.0).abs() < 1e-9);
        // In the same resolution cell: every tile shared.
        assert!((q(0.005) - 1.0).abs() < 1e-9);
        assert!((q(-0.005) - 1.0).abs() < 1e-9);
        // Half a tile width (four cells) away: half the tiles shared.
        assert!((q(0.05) - 0.5).abs() <= 0.125 + 1e-9, "{}", q(0.05));
        // Sharing falls monotonically with distance ...
        let mut last = q(0.0);
        for i in 1..=10 {
            let now = q(0.01 * i as f64);
            assert!(now <= last + 1e-12, "not monotone at {i}");
            last = now;
        }
        // ... and is gone one tile width away, on either side.
        assert_eq!(q(0.1), 0.0);
        assert_eq!(q(-0.1), 0.0);
        assert_eq!(q(0.3), 0.0);
    }

    #[test]
    fn resolution_is_tile_width_over_tilings_for_a_power_of_two() {
        let cmac = line(10, 8, None);
        assert!((cmac.tile_width(0) - 0.1).abs() < 1e-15);
        assert!((cmac.resolution(0) - 0.0125).abs() < 1e-15);
        // Sweeping one tile width in steps much finer than the resolution meets exactly
        // n_tilings distinct feature sets: one per resolution cell.
        let mut distinct = Vec::new();
        let mut f = Features::new();
        for i in 0..1000 {
            let x = 0.3 + 0.1 * (i as f64 + 0.5) / 1000.0;
            cmac.features(&[x], &mut f);
            if distinct.last() != Some(&f) {
                distinct.push(f);
            }
        }
        assert_eq!(distinct.len(), 8);
        // Two inputs one resolution cell apart differ in exactly one tile.
        let mut a = Features::new();
        let mut b = Features::new();
        cmac.features(&[0.30625], &mut a);
        cmac.features(&[0.31875], &mut b);
        let shared = a.rows().iter().filter(|r| b.rows().contains(r)).count();
        assert_eq!(shared, 7);
    }

    #[test]
    fn resolution_depends_on_the_displacement_of_each_dimension() {
        let shape = CmacShape {
            dimensions: vec![
                CmacDimension {
                    lower: 0.0,
                    upper: 1.0,
                    tiles: 4,
                };
                2
            ],
            n_tilings: 6,
            hash_size: None,
        };
        let cmac = Cmac::new(shape, 1, 1, 0.0).unwrap();
        // Dimension 0 is shifted by k/6: six offsets. Dimension 1 by 3k/6 mod 1: two.
        assert!((cmac.resolution(0) - 0.25 / 6.0).abs() < 1e-15);
        assert!((cmac.resolution(1) - 0.25 / 2.0).abs() < 1e-15);
    }

    #[test]
    fn dense_rows_are_distinct_per_tiling_and_in_range() {
        let shape = CmacShape {
            dimensions: vec![
                CmacDimension {
                    lower: -1.0,
                    upper: 1.0,
                    tiles: 5,
                },
                CmacDimension {
                    lower: 0.0,
                    upper: 10.0,
                    tiles: 3,
                },
            ],
            n_tilings: 4,
            hash_size: None,
        };
        let cmac = Cmac::new(shape, 3, 2, 0.0).unwrap();
        assert_eq!(cmac.n_rows(), 4 * 6 * 4);
        assert_eq!(cmac.weights().len(), 4 * 6 * 4 * 6);
        let mut f = Features::new();
        for &x in &[[-5.0, -5.0], [1.0, 10.0], [0.0, 5.0], [f64::NAN, 3.0]] {
            cmac.features(&x, &mut f);
            assert_eq!(f.len(), 4);
            for (k, &row) in f.rows().iter().enumerate() {
                assert!(row / 24 == k, "row {row} outside tiling {k}");
            }
        }
        // Clamping: far outside the box reads the same tiles as the corner.
        let mut corner = Features::new();
        cmac.features(&[1.0, 10.0], &mut corner);
        cmac.features(&[100.0, 1e9], &mut f);
        assert_eq!(f, corner);
    }

    #[test]
    fn hashed_rows_stay_in_range_and_are_reproducible() {
        let cmac = line(100, 16, Some(257));
        let mut f = Features::new();
        let mut g = Features::new();
        for i in 0..200 {
            let x = i as f64 / 200.0;
            cmac.features(&[x], &mut f);
            cmac.features(&[x], &mut g);
            assert_eq!(f, g);
            assert!(f.rows().iter().all(|&r| r < 257));
        }
        assert_eq!(cmac.n_rows(), 257);
    }

    #[test]
    fn invalid_shapes_are_refused() {
        let dim = CmacDimension {
            lower: 0.0,
            upper: 1.0,
            tiles: 4,
        };
        let shape = |dimensions: Vec<CmacDimension>, n_tilings, hash_size| CmacShape {
            dimensions,
            n_tilings,
            hash_size,
        };
        assert!(matches!(
            Cmac::new(shape(vec![], 4, None), 1, 1, 0.0),
            Err(ShapeError::Empty { what: "dimensions" })
        ));
        assert!(matches!(
            Cmac::new(shape(vec![dim], 33, None), 1, 1, 0.0),
            Err(ShapeError::Tilings { found: 33, .. })
        ));
        let flat = CmacDimension { upper: 0.0, ..dim };
        assert!(matches!(
            Cmac::new(shape(vec![flat], 4, None), 1, 1, 0.0),
            Err(ShapeError::Range { index: 0, .. })
        ));
        assert!(matches!(
            Cmac::new(shape(vec![dim], 4, Some(0)), 1, 1, 0.0),
            Err(ShapeError::Empty { what: "hash_size" })
        ));
        let huge = CmacDimension {
            tiles: 1 << 20,
            ..dim
        };
        assert!(matches!(
            Cmac::new(shape(vec![huge; 3], 4, None), 1, 1, 0.0),
            Err(ShapeError::TooLarge { .. })
        ));
    }

    #[test]
    fn serde_round_trips() {
        let mut cmac = line(4, 4, None);
        train(&mut cmac, &[0.7], 1, 3.0, 0.3, 2);
        let text = serde_json::to_string(&cmac).unwrap();
        let back: Cmac = serde_json::from_str(&text).unwrap();
        assert_eq!(back, cmac);
    }
}
