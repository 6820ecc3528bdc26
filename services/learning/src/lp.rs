//! A small dense simplex solver, and the zero-sum matrix games minimax-Q solves with it.
//!
//! [`Simplex`] maximises `c·y` subject to `A y <= b`, `y >= 0`, for `b >= 0` (so the origin
//! is a feasible start and no phase one is needed). It pivots on a dense tableau with
//! Bland's rule (lowest-index entering variable, ties in the ratio test to the lowest-index
//! leaving variable), which cannot cycle on the degenerate problems that matrix games with
//! tied entries produce. All buffers are allocated once, for the largest problem the solver
//! was built for; solving never allocates. Sizes here are small (about 20 x 20): the cost is
//! `O(pivots * m * (m + n))` and no effort is spent on sparsity or numerical refinement.
//! Tolerances are absolute ([`PIVOT_EPS`]), meant for coefficients of order 1.
//!
//! [`MatrixGameSolver`] finds the value and a maximin mixed strategy of a zero-sum matrix
//! game by the classic reduction: shift and scale the payoffs into `[1, 2]`, then
//! `max sum(y)` s.t. `P y <= 1` is the column player's problem, its optimum is `1 / v`, and
//! its dual variables, divided by their sum, are the row player's strategy.

/// Reduced costs and pivot elements smaller than this are treated as zero.
pub const PIVOT_EPS: f64 = 1e-11;

/// Pivots allowed before a solve gives up (Bland's rule terminates far sooner on the sizes
/// this crate uses; the limit only guards against non-finite input slipping through).
pub const MAX_PIVOTS: usize = 10_000;

/// Why a linear program or matrix game could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LpError {
    /// The problem is larger than the solver's buffers.
    #[error("{constraints} constraints x {variables} variables exceed this solver's {max_constraints} x {max_variables}")]
    TooLarge {
        /// Constraints (or matrix rows) asked for.
        constraints: usize,
        /// Variables (or matrix columns) asked for.
        variables: usize,
        /// Largest supported.
        max_constraints: usize,
        /// Largest supported.
        max_variables: usize,
    },
    /// A slice has the wrong length, or a dimension is zero.
    #[error("{what} has {found} entries, expected {expected}")]
    Shape {
        /// Which input.
        what: &'static str,
        /// Its length.
        found: usize,
        /// The length the dimensions call for.
        expected: usize,
    },
    /// A coefficient is NaN or infinite.
    #[error("{what} contains a value that is not finite")]
    NotFinite {
        /// Which input.
        what: &'static str,
    },
    /// Some `b[i] < 0`: the origin is not feasible and this solver has no phase one.
    #[error("b[{index}] = {value} is negative: the origin must be feasible")]
    NegativeBound {
        /// The constraint.
        index: usize,
        /// Its bound.
        value: f64,
    },
    /// The objective grows without bound.
    #[error("the objective is unbounded")]
    Unbounded,
    /// No optimum within [`MAX_PIVOTS`] pivots.
    #[error("no optimum after {0} pivots")]
    PivotLimit(usize),
}

/// A dense-tableau simplex solver with preallocated buffers.
#[derive(Debug, Clone)]
pub struct Simplex {
    max_constraints: usize,
    max_variables: usize,
    tableau: Vec<f64>,
    basis: Vec<usize>,
    solution: Vec<f64>,
    duals: Vec<f64>,
}

impl Simplex {
    /// A solver for up to `max_constraints` constraints and `max_variables` variables.
    pub fn new(max_constraints: usize, max_variables: usize) -> Simplex {
        let width = max_variables + max_constraints + 1;
        Simplex {
            max_constraints,
            max_variables,
            tableau: vec![0.0; (max_constraints + 1) * width],
            basis: vec![0; max_constraints],
            solution: Vec::with_capacity(max_variables),
            duals: Vec::with_capacity(max_constraints),
        }
    }

    /// Maximises `c·y` subject to `A y <= b` and `y >= 0`, where `A` is `b.len()` rows by
    /// `c.len()` columns, row-major. Returns the optimal objective; the optimum itself is
    /// then [`solution`](Simplex::solution) and the constraints' shadow prices
    /// [`duals`](Simplex::duals).
    pub fn maximize(&mut self, a: &[f64], b: &[f64], c: &[f64]) -> Result<f64, LpError> {
        let (m, n) = (b.len(), c.len());
        self.solution.clear();
        self.duals.clear();
        if m > self.max_constraints || n > self.max_variables {
            return Err(LpError::TooLarge {
                constraints: m,
                variables: n,
                max_constraints: self.max_constraints,
                max_variables: self.max_variables,
            });
        }
        if a.len() != m * n {
            return Err(LpError::Shape {
                what: "A",
                found: a.len(),
                expected: m * n,
            });
        }
        for (what, values) in [("A", a), ("b", b), ("c", c)] {
            if values.iter().any(|v| !v.is_finite()) {
                return Err(LpError::NotFinite { what });
            }
        }
        if let Some((index, &value)) = b.iter().enumerate().find(|(_, &v)| v < 0.0) {
            return Err(LpError::NegativeBound { index, value });
        }

        // Tableau: m constraint rows then the objective row; columns are the n variables,
        // the m slacks, and the right-hand side.
        let width = n + m + 1;
        let rhs = n + m;
        let t = &mut self.tableau[..(m + 1) * width];
        t.fill(0.0);
        for i in 0..m {
            let row = &mut t[i * width..(i + 1) * width];
            row[..n].copy_from_slice(&a[i * n..(i + 1) * n]);
            row[n + i] = 1.0;
            row[rhs] = b[i];
            self.basis[i] = n + i;
        }
        for j in 0..n {
            t[m * width + j] = -c[j];
        }

        let mut pivots = 0;
        // Bland: the lowest-index column with a negative reduced cost enters.
        while let Some(enter) = (0..n + m).find(|&j| t[m * width + j] < -PIVOT_EPS) {
            // Ratio test; ties go to the lowest-index basic variable.
            let mut leave: Option<(usize, f64)> = None;
            for i in 0..m {
                let coef = t[i * width + enter];
                if coef <= PIVOT_EPS {
                    continue;
                }
                let ratio = t[i * width + rhs] / coef;
                let better = match leave {
                    None => true,
                    Some((best, best_ratio)) => {
                        ratio < best_ratio - PIVOT_EPS
                            || (ratio <= best_ratio + PIVOT_EPS && self.basis[i] < self.basis[best])
                    }
                };
                if better {
                    leave = Some((i, ratio));
                }
            }
            let Some((leave, _)) = leave else {
                return Err(LpError::Unbounded);
            };
            if pivots == MAX_PIVOTS {
                return Err(LpError::PivotLimit(MAX_PIVOTS));
            }
            pivots += 1;
            pivot(t, width, m, leave, enter);
            self.basis[leave] = enter;
        }

        self.solution.resize(n, 0.0);
        for i in 0..m {
            if self.basis[i] < n {
                self.solution[self.basis[i]] = t[i * width + rhs];
            }
        }
        self.duals
            .extend_from_slice(&t[m * width + n..m * width + n + m]);
        Ok(t[m * width + rhs])
    }

    /// The optimal `y` of the last successful [`maximize`](Simplex::maximize).
    pub fn solution(&self) -> &[f64] {
        &self.solution
    }

    /// The dual values (shadow prices) of the constraints at the last optimum.
    pub fn duals(&self) -> &[f64] {
        &self.duals
    }
}

/// Pivots the `(m + 1) x width` tableau on `(row, col)`.
fn pivot(t: &mut [f64], width: usize, m: usize, row: usize, col: usize) {
    let p = t[row * width + col];
    for j in 0..width {
        t[row * width + j] /= p;
    }
    for r in 0..=m {
        if r == row {
            continue;
        }
        let f = t[r * width + col];
        if f == 0.0 {
            continue;
        }
        for j in 0..width {
            t[r * width + j] -= f * t[row * width + j];
        }
        // Exact zero in the pivot column, whatever rounding left there.
        t[r * width + col] = 0.0;
    }
}

/// Solves zero-sum matrix games for the row player, without allocating after construction.
#[derive(Debug, Clone)]
pub struct MatrixGameSolver {
    simplex: Simplex,
    scaled: Vec<f64>,
    ones: Vec<f64>,
    strategy: Vec<f64>,
    opponent_strategy: Vec<f64>,
}

impl MatrixGameSolver {
    /// A solver for games of up to `max_rows` row-player actions and `max_cols`
    /// column-player actions.
    pub fn new(max_rows: usize, max_cols: usize) -> MatrixGameSolver {
        MatrixGameSolver {
            simplex: Simplex::new(max_rows, max_cols),
            scaled: Vec::with_capacity(max_rows * max_cols),
            ones: vec![1.0; max_rows.max(max_cols)],
            strategy: Vec::with_capacity(max_rows),
            opponent_strategy: Vec::with_capacity(max_cols),
        }
    }

    /// Solves the game in which the row player, choosing `a`, receives `payoff[a * cols + o]`
    /// from the column player, choosing `o`. Returns the value
    /// `max over pi of min over o of sum_a pi(a) payoff(a, o)`, computed from the original
    /// payoffs at the strategy found; the strategies are then [`strategy`] and
    /// [`opponent_strategy`]. A game whose payoffs are all equal gets uniform strategies
    /// (so do payoffs whose range exceeds `f64::MAX`).
    ///
    /// [`strategy`]: MatrixGameSolver::strategy
    /// [`opponent_strategy`]: MatrixGameSolver::opponent_strategy
    pub fn solve(&mut self, payoff: &[f64], rows: usize, cols: usize) -> Result<f64, LpError> {
        self.strategy.clear();
        self.opponent_strategy.clear();
        if rows == 0 || cols == 0 || payoff.len() != rows * cols {
            return Err(LpError::Shape {
                what: "payoff",
                found: payoff.len(),
                expected: rows * cols,
            });
        }
        if payoff.iter().any(|v| !v.is_finite()) {
            return Err(LpError::NotFinite { what: "payoff" });
        }
        let lo = payoff.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = payoff.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let range = hi - lo;
        // All payoffs equal (or so far apart that their range overflows): any strategy is
        // as good as another; play uniformly.
        if range <= 0.0 || !range.is_finite() {
            self.strategy.resize(rows, 1.0 / rows as f64);
            self.opponent_strategy.resize(cols, 1.0 / cols as f64);
            return Ok(lo);
        }
        if rows > self.simplex.max_constraints || cols > self.simplex.max_variables {
            return Err(LpError::TooLarge {
                constraints: rows,
                variables: cols,
                max_constraints: self.simplex.max_constraints,
                max_variables: self.simplex.max_variables,
            });
        }
        self.scaled.clear();
        self.scaled
            .extend(payoff.iter().map(|&p| (p - lo) / range + 1.0));
        self.simplex
            .maximize(&self.scaled, &self.ones[..rows], &self.ones[..cols])?;
        normalise_into(self.simplex.duals(), &mut self.strategy);
        normalise_into(self.simplex.solution(), &mut self.opponent_strategy);
        let value = (0..cols)
            .map(|o| {
                (0..rows)
                    .map(|a| self.strategy[a] * payoff[a * cols + o])
                    .sum::<f64>()
            })
            .fold(f64::INFINITY, f64::min);
        Ok(value)
    }

    /// The row player's maximin mixed strategy from the last successful solve.
    pub fn strategy(&self) -> &[f64] {
        &self.strategy
    }

    /// The column player's minimax mixed strategy from the last successful solve.
    pub fn opponent_strategy(&self) -> &[f64] {
        &self.opponent_strategy
    }
}

/// Writes `max(x, 0)` normalised to sum 1 into `out` (uniform if nothing is positive).
fn normalise_into(x: &[f64], out: &mut Vec<f64>) {
    out.clear();
    out.extend(x.iter().map(|&v| v.max(0.0)));
    let sum: f64 = out.iter().sum();
    if sum > 0.0 {
        out.iter_mut().for_each(|v| *v /= sum);
    } else {
        let n = out.len() as f64;
        out.iter_mut().for_each(|v| *v = 1.0 / n);
    }
}

/// The solution of a matrix game: see [`solve_matrix_game`].
#[derive(Debug, Clone, PartialEq)]
pub struct MatrixGameSolution {
    /// The game's value to the row player.
    pub value: f64,
    /// The row player's maximin mixed strategy.
    pub strategy: Vec<f64>,
    /// The column player's minimax mixed strategy.
    pub opponent_strategy: Vec<f64>,
}

/// Solves one matrix game (allocating a solver; learners keep a [`MatrixGameSolver`]).
pub fn solve_matrix_game(
    payoff: &[f64],
    rows: usize,
    cols: usize,
) -> Result<MatrixGameSolution, LpError> {
    let mut solver = MatrixGameSolver::new(rows, cols);
    let value = solver.solve(payoff, rows, cols)?;
    Ok(MatrixGameSolution {
        value,
        strategy: solver.strategy().to_vec(),
        opponent_strategy: solver.opponent_strategy().to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Rng;

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
    }

    #[test]
    fn a_textbook_linear_program() {
        // max 3x + 5y s.t. x <= 4, 2y <= 12, 3x + 2y <= 18: optimum (2, 6), objective 36,
        // shadow prices (0, 3/2, 1).
        let mut lp = Simplex::new(3, 2);
        let a = [1.0, 0.0, 0.0, 2.0, 3.0, 2.0];
        let z = lp.maximize(&a, &[4.0, 12.0, 18.0], &[3.0, 5.0]).unwrap();
        assert!((z - 36.0).abs() < 1e-12);
        assert!(close(lp.solution(), &[2.0, 6.0], 1e-12));
        assert!(close(lp.duals(), &[0.0, 1.5, 1.0], 1e-12));
    }

    #[test]
    fn unbounded_and_invalid_programs_are_reported() {
        let mut lp = Simplex::new(2, 2);
        // max x s.t. -x <= 1.
        assert_eq!(
            lp.maximize(&[-1.0], &[1.0], &[1.0]),
            Err(LpError::Unbounded)
        );
        assert!(matches!(
            lp.maximize(&[1.0], &[-1.0], &[1.0]),
            Err(LpError::NegativeBound { index: 0, .. })
        ));
        assert!(matches!(
            lp.maximize(&[1.0, 2.0], &[1.0], &[1.0]),
            Err(LpError::Shape { what: "A", .. })
        ));
        assert!(matches!(
            lp.maximize(&[f64::NAN], &[1.0], &[1.0]),
            Err(LpError::NotFinite { what: "A" })
        ));
        assert!(matches!(
            lp.maximize(&[0.0; 9], &[1.0; 3], &[1.0; 3]),
            Err(LpError::TooLarge { .. })
        ));
    }

    #[test]
    fn a_game_with_a_saddle_point_has_a_pure_solution() {
        // Row minima 1 and 2, column maxima 4 and 2: saddle at (row 1, column 1), value 2.
        let s = solve_matrix_game(&[3.0, 1.0, 4.0, 2.0], 2, 2).unwrap();
        assert!((s.value - 2.0).abs() < 1e-12);
        assert!(close(&s.strategy, &[0.0, 1.0], 1e-12));
        assert!(close(&s.opponent_strategy, &[0.0, 1.0], 1e-12));
    }

    #[test]
    fn a_two_by_two_mixed_game() {
        // [[2, 0], [0, 1]]: the row player equalises 2p = 1 - p, so p = 1/3 and v = 2/3;
        // the column player likewise plays (1/3, 2/3).
        let s = solve_matrix_game(&[2.0, 0.0, 0.0, 1.0], 2, 2).unwrap();
        assert!((s.value - 2.0 / 3.0).abs() < 1e-12);
        assert!(close(&s.strategy, &[1.0 / 3.0, 2.0 / 3.0], 1e-12));
        assert!(close(&s.opponent_strategy, &[1.0 / 3.0, 2.0 / 3.0], 1e-12));
    }

    #[test]
    fn matching_pennies_and_rock_paper_scissors() {
        let mp = solve_matrix_game(&[1.0, -1.0, -1.0, 1.0], 2, 2).unwrap();
        assert!(mp.value.abs() < 1e-12);
        assert!(close(&mp.strategy, &[0.5, 0.5], 1e-12));
        let rps = [0.0, -1.0, 1.0, 1.0, 0.0, -1.0, -1.0, 1.0, 0.0];
        let s = solve_matrix_game(&rps, 3, 3).unwrap();
        assert!(s.value.abs() < 1e-12);
        assert!(close(&s.strategy, &[1.0 / 3.0; 3], 1e-12));
        assert!(close(&s.opponent_strategy, &[1.0 / 3.0; 3], 1e-12));
    }

    #[test]
    fn a_dominated_row_gets_no_weight_and_shapes_need_not_be_square() {
        // Row 2 is dominated by both others; value 0, strategy (1/2, 1/2, 0).
        let s = solve_matrix_game(&[1.0, -1.0, -1.0, 1.0, -2.0, -2.0], 3, 2).unwrap();
        assert!(s.value.abs() < 1e-12);
        assert!(close(&s.strategy, &[0.5, 0.5, 0.0], 1e-12));
        // 2 x 3: [[3, -1, 0], [-2, 4, 0]]: column 2 (all zeros) guarantees the column
        // player 0 and nothing beats it, so v = 0 ... unless mixing rows keeps both other
        // columns positive: pi = (p, 1 - p) gives 5p - 2 and 4 - 5p, both >= 0 for
        // p in [0.4, 0.8]; value min(5p - 2, 4 - 5p, 0) = 0.
        let s = solve_matrix_game(&[3.0, -1.0, 0.0, -2.0, 4.0, 0.0], 2, 3).unwrap();
        assert!(s.value.abs() < 1e-12);
        let p = s.strategy[0];
        assert!((0.4 - 1e-12..=0.8 + 1e-12).contains(&p), "p = {p}");
    }

    #[test]
    fn a_constant_game_gets_uniform_strategies() {
        let s = solve_matrix_game(&[1.5; 6], 2, 3).unwrap();
        assert_eq!(s.value, 1.5);
        assert_eq!(s.strategy, vec![0.5, 0.5]);
        assert!(close(&s.opponent_strategy, &[1.0 / 3.0; 3], 1e-15));
    }

    #[test]
    fn random_games_are_solved_to_an_equilibrium() {
        // Optimality without reference values: the row strategy guarantees at least v
        // against every column, and the column strategy holds every row to at most v.
        let mut rng = Rng::seed_from(11);
        let mut solver = MatrixGameSolver::new(20, 20);
        for trial in 0..300 {
            let rows = 1 + rng.below(20);
            let cols = 1 + rng.below(20);
            let payoff: Vec<f64> = (0..rows * cols)
                .map(|_| {
                    if trial % 3 == 0 {
                        // Many ties: degenerate problems.
                        rng.below(3) as f64 - 1.0
                    } else {
                        rng.next_f64() * 20.0 - 10.0
                    }
                })
                .collect();
            let v = solver.solve(&payoff, rows, cols).unwrap();
            let pi = solver.strategy();
            let q = solver.opponent_strategy();
            assert!((pi.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            assert!((q.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            for o in 0..cols {
                let got: f64 = (0..rows).map(|a| pi[a] * payoff[a * cols + o]).sum();
                assert!(
                    got >= v - 1e-9,
                    "trial {trial}: column {o} gives {got} < {v}"
                );
            }
            for a in 0..rows {
                let got: f64 = (0..cols).map(|o| q[o] * payoff[a * cols + o]).sum();
                assert!(got <= v + 1e-8, "trial {trial}: row {a} gets {got} > {v}");
            }
        }
    }
}
