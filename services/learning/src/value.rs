//! The value-function abstraction shared by every learner.
//!
//! A value function is linear in binary features: an input activates a few *rows* of a
//! weight table, each row holds one weight per (own action, opponent action) pair, and
//!
//! ```text
//! Q(x, a, o) = mean over the active rows r of w[r][a][o].
//! ```
//!
//! A table ([`Tabular`](crate::Tabular)) activates exactly one row, the state, so `Q` is the
//! stored weight. A tile coder ([`Cmac`](crate::Cmac)) activates one row per tiling. The
//! learners never see the difference: they ask for the active rows, read `Q`, and move each
//! active (or traced) weight by `alpha * delta * trace`. Because `Q` is the mean of the
//! active weights, moving all of them by `alpha * delta` moves `Q` at that input by exactly
//! `alpha * delta`, as in the tabular rule.
//!
//! A learner of `Q(s, a)` (no opponent) uses a value function with one opponent action.

use serde::{Deserialize, Serialize};

use crate::cmac::CmacShape;

/// The most rows one input may activate (the maximum number of CMAC tilings).
pub const MAX_ACTIVE_ROWS: usize = 32;

/// The rows an input activates: a fixed-capacity list, so computing it never allocates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Features {
    rows: [usize; MAX_ACTIVE_ROWS],
    len: usize,
}

impl Default for Features {
    fn default() -> Self {
        Features::new()
    }
}

impl Features {
    /// An empty list.
    pub const fn new() -> Features {
        Features {
            rows: [0; MAX_ACTIVE_ROWS],
            len: 0,
        }
    }

    /// Empties the list.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Appends a row.
    ///
    /// # Panics
    /// If the list already holds [`MAX_ACTIVE_ROWS`] rows (value functions are built so that
    /// this cannot happen).
    pub fn push(&mut self, row: usize) {
        assert!(
            self.len < MAX_ACTIVE_ROWS,
            "more than {MAX_ACTIVE_ROWS} active rows"
        );
        self.rows[self.len] = row;
        self.len += 1;
    }

    /// The active rows.
    pub fn rows(&self) -> &[usize] {
        &self.rows[..self.len]
    }

    /// How many rows are active.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no row is active.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// How the rows of a value function are laid out; stored in a saved policy so that weights
/// are only ever loaded into a value function that reads them the same way.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    /// One row per discrete state.
    Tabular,
    /// A tile coder with this shape.
    Cmac(CmacShape),
}

/// An approximator of `Q(x, a, o)` over some input type, linear in binary features.
pub trait ValueFunction {
    /// What the value function is evaluated at: `usize` for a table, `[f64]` for a CMAC.
    type Input: ?Sized;

    /// Rows of the weight table (states of a table, tiles of a CMAC).
    fn n_rows(&self) -> usize;
    /// Own actions.
    fn n_actions(&self) -> usize;
    /// Opponent actions (1 for a value function of `Q(s, a)`).
    fn n_opponent_actions(&self) -> usize;
    /// The most rows one input activates.
    fn max_active_rows(&self) -> usize;
    /// Writes the rows `input` activates into `out` (clearing it first).
    fn features(&self, input: &Self::Input, out: &mut Features);
    /// All weights, row-major: `w[(row * n_actions + a) * n_opponent_actions + o]`.
    fn weights(&self) -> &[f64];
    /// All weights, mutable.
    fn weights_mut(&mut self) -> &mut [f64];
    /// The layout, for persistence.
    fn layout(&self) -> Layout;

    /// The index in [`weights`](ValueFunction::weights) of `(row, a, o)`.
    fn index(&self, row: usize, a: usize, o: usize) -> usize {
        (row * self.n_actions() + a) * self.n_opponent_actions() + o
    }

    /// `Q(a, o)` at the input whose active rows are `features`.
    fn q(&self, features: &Features, a: usize, o: usize) -> f64 {
        let w = self.weights();
        let sum: f64 = features
            .rows()
            .iter()
            .map(|&row| w[self.index(row, a, o)])
            .sum();
        sum / features.len() as f64
    }

    /// `Q(a, o)` at `input`.
    fn value(&self, input: &Self::Input, a: usize, o: usize) -> f64 {
        let mut features = Features::new();
        self.features(input, &mut features);
        self.q(&features, a, o)
    }

    /// Writes the matrix `Q(a, o)` at `features` into `out`, row-major `out[a * n_o + o]`.
    ///
    /// # Panics
    /// If `out` is shorter than `n_actions * n_opponent_actions`.
    fn q_matrix(&self, features: &Features, out: &mut [f64]) {
        let n_o = self.n_opponent_actions();
        for a in 0..self.n_actions() {
            for o in 0..n_o {
                out[a * n_o + o] = self.q(features, a, o);
            }
        }
    }
}

/// Why a value function cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShapeError {
    /// A count that must be positive is zero.
    #[error("{what} must be at least 1")]
    Empty {
        /// Which count.
        what: &'static str,
    },
    /// The weight table would not fit in memory (or in `usize`).
    #[error("the weight table would have {rows} rows of {row_len} weights, more than the limit of {limit} weights; use fewer tiles or a hashed CMAC")]
    TooLarge {
        /// Rows asked for (saturated at `usize::MAX`).
        rows: usize,
        /// Weights per row.
        row_len: usize,
        /// The largest table allowed, in weights.
        limit: usize,
    },
    /// A CMAC input dimension has an empty or non-finite range.
    #[error("CMAC dimension {index}: range [{lower}, {upper}] is empty or not finite")]
    Range {
        /// The dimension.
        index: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },
    /// More tilings than a feature list can hold.
    #[error("{found} tilings asked for, at most {max} are supported")]
    Tilings {
        /// Tilings asked for.
        found: usize,
        /// [`MAX_ACTIVE_ROWS`].
        max: usize,
    },
    /// An initial value is not finite.
    #[error("the initial value {0} is not finite")]
    InitialValue(f64),
    /// Deserialised weights do not match the dimensions stored with them.
    #[error("{found} weights stored, {expected} expected from the dimensions")]
    WeightCount {
        /// Weights present.
        found: usize,
        /// Weights the dimensions call for.
        expected: usize,
    },
}

/// The largest weight table a value function may allocate (2^28 weights, 2 GiB of `f64`).
pub const MAX_WEIGHTS: usize = 1 << 28;

/// `rows * row_len` if it is within [`MAX_WEIGHTS`].
pub(crate) fn checked_table_len(rows: usize, row_len: usize) -> Result<usize, ShapeError> {
    match rows.checked_mul(row_len) {
        Some(n) if n <= MAX_WEIGHTS => Ok(n),
        _ => Err(ShapeError::TooLarge {
            rows,
            row_len,
            limit: MAX_WEIGHTS,
        }),
    }
}
