//! minimax-Q (Littman 1994).
//!
//! ```text
//! Q(s, a, o) <- (1 - alpha) Q(s, a, o) + alpha (r + gamma V(s'))
//! V(s)  = max over mixed pi of min_o sum_a pi(a) Q(s, a, o)     (a linear program)
//! pi(s) = the maximising pi
//! alpha <- alpha * decay
//! ```
//!
//! With [`AlphaSchedule::Visits`](crate::AlphaSchedule::Visits) the `alpha` of the update is
//! the entry's own, from its visit count, instead of the one global `alpha`.
//!
//! Littman stores `V` and `π` per state and re-solves them after each update of that state.
//! Here both are solved from `Q(s, ·, ·)` when they are needed (for `V(s')` in the target
//! and for `π(s)` when acting), which gives the same numbers for a table — `Q(s', ·, ·)` only
//! changes when `s'` itself is updated — and also works for a CMAC, whose states are not
//! enumerable. The LP is the crate's [`MatrixGameSolver`], preallocated for the game's size.
//!
//! Acting: with probability ε a uniformly random action, otherwise a sample of `π(s)`.
//! A terminal next state has value 0. No eligibility traces. If the LP cannot be solved (only
//! possible with non-finite values), `π` falls back to uniform and `V` to the pure max-min.
//!
//! Built [`with_min_over`](MinimaxQ::with_min_over)`(MinOver::Observed)`, the matrix game of
//! a state has only the columns of the opponent actions observed there (all of them where
//! none is), and an entry of an action never tried against its column counts as that
//! action's worst observed value (its own value if the action was never tried there), for
//! `V` and `π` alike (see [`crate::observed`]).

use crate::learner::{Algorithm, BuildError, GreedyChoices, Learner, MinimaxQParams, Transition};
use crate::lp::MatrixGameSolver;
use crate::observed::{MinOver, Visits};
use crate::rng::Rng;
use crate::tabular::Tabular;
use crate::value::{Features, ValueFunction};

/// minimax-Q over a value function `V` of `Q(s, a, o)`.
#[derive(Debug, Clone)]
pub struct MinimaxQ<V: ValueFunction = Tabular> {
    values: V,
    params: MinimaxQParams,
    alpha: f64,
    solver: MatrixGameSolver,
    /// `Q(s, ·, ·)` of the state being solved.
    matrix: Vec<f64>,
    /// `π` of the state last solved.
    policy: Vec<f64>,
    /// The opponent actions of the matrix game being solved (capacity `n_o`).
    columns: Vec<usize>,
    visits: Visits,
    min_over: MinOver,
    choices: GreedyChoices,
}

impl MinimaxQ<Tabular> {
    /// A learner over a table of `n_states` states initialised to 0.
    pub fn tabular(
        n_states: usize,
        n_actions: usize,
        n_opponent_actions: usize,
        params: MinimaxQParams,
    ) -> Result<Self, BuildError> {
        MinimaxQ::new(
            Tabular::new(n_states, n_actions, n_opponent_actions, 0.0)?,
            params,
        )
    }
}

impl<V: ValueFunction> MinimaxQ<V> {
    /// A learner over `values` (its current contents are the initial Q).
    pub fn new(values: V, params: MinimaxQParams) -> Result<Self, BuildError> {
        params.validate()?;
        let (n_a, n_o) = (values.n_actions(), values.n_opponent_actions());
        let visits = Visits::new(values.n_rows(), n_a, n_o);
        Ok(MinimaxQ {
            values,
            params,
            alpha: params.alpha,
            solver: MatrixGameSolver::new(n_a, n_o),
            matrix: vec![0.0; n_a * n_o],
            policy: vec![1.0 / n_a as f64; n_a],
            columns: Vec::with_capacity(n_o),
            visits,
            min_over: MinOver::All,
            choices: GreedyChoices::default(),
        })
    }

    /// The same learner with its matrix games over `min_over`'s opponent actions (default
    /// [`MinOver::All`], Littman's).
    pub fn with_min_over(mut self, min_over: MinOver) -> Self {
        self.min_over = min_over;
        self
    }

    /// The hyperparameters.
    pub fn params(&self) -> &MinimaxQParams {
        &self.params
    }

    /// The current learning rate.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// `π(state)`: the maximin mixed strategy of `Q(state, ·, ·)`.
    pub fn policy(&mut self, state: &V::Input) -> &[f64] {
        let mut f = Features::new();
        self.values.features(state, &mut f);
        self.solve(&f);
        &self.policy
    }

    /// `V(state)`: the value of the matrix game `Q(state, ·, ·)`.
    pub fn state_value(&mut self, state: &V::Input) -> f64 {
        let mut f = Features::new();
        self.values.features(state, &mut f);
        self.solve(&f)
    }

    /// Solves `Q` at `f` (over the columns of the `min`) into `self.policy`; returns the
    /// value.
    fn solve(&mut self, f: &Features) -> f64 {
        let (n_a, all) = (self.values.n_actions(), self.values.n_opponent_actions());
        self.columns.clear();
        if self.min_over == MinOver::Observed {
            for o in 0..all {
                if self.visits.observed_any(f, o) {
                    self.columns.push(o);
                }
            }
        }
        let n_o = if self.columns.is_empty() {
            self.values.q_matrix(f, &mut self.matrix);
            all
        } else {
            let n_o = self.columns.len();
            for a in 0..n_a {
                let worst_observed = self
                    .columns
                    .iter()
                    .filter(|&&o| self.visits.observed(f, a, o))
                    .map(|&o| self.values.q(f, a, o))
                    .fold(f64::INFINITY, f64::min);
                for (j, &o) in self.columns.iter().enumerate() {
                    let q = self.values.q(f, a, o);
                    self.matrix[a * n_o + j] =
                        if worst_observed < f64::INFINITY && !self.visits.observed(f, a, o) {
                            worst_observed
                        } else {
                            q
                        };
                }
            }
            n_o
        };
        let matrix = &self.matrix[..n_a * n_o];
        match self.solver.solve(matrix, n_a, n_o) {
            Ok(value) => {
                self.policy.copy_from_slice(self.solver.strategy());
                value
            }
            Err(_) => {
                self.policy.fill(1.0 / n_a as f64);
                (0..n_a)
                    .map(|a| {
                        matrix[a * n_o..(a + 1) * n_o]
                            .iter()
                            .copied()
                            .fold(f64::INFINITY, f64::min)
                    })
                    .fold(f64::NEG_INFINITY, f64::max)
            }
        }
    }

    /// A sample of `self.policy`.
    fn sample(&self, rng: &mut Rng) -> usize {
        let u = rng.next_f64();
        let mut acc = 0.0;
        let mut last = 0;
        for (a, &p) in self.policy.iter().enumerate() {
            if p > 0.0 {
                acc += p;
                last = a;
                if u < acc {
                    return a;
                }
            }
        }
        last
    }
}

impl<V: ValueFunction> Learner for MinimaxQ<V> {
    type State = V::Input;
    type Values = V;

    fn algorithm(&self) -> Algorithm {
        Algorithm::MinimaxQ
    }

    fn values(&self) -> &V {
        &self.values
    }

    fn values_mut(&mut self) -> &mut V {
        &mut self.values
    }

    fn visits(&self) -> &Visits {
        &self.visits
    }

    fn visits_mut(&mut self) -> &mut Visits {
        &mut self.visits
    }

    fn min_over(&self) -> MinOver {
        self.min_over
    }

    fn greedy_choices(&self) -> GreedyChoices {
        self.choices
    }

    fn act(&mut self, state: &V::Input, rng: &mut Rng) -> usize {
        if rng.chance(self.params.epsilon) {
            rng.below(self.values.n_actions())
        } else {
            self.greedy_action(state, rng)
        }
    }

    /// A sample of `π(state)`.
    fn greedy_action(&mut self, state: &V::Input, rng: &mut Rng) -> usize {
        let mut f = Features::new();
        self.values.features(state, &mut f);
        self.solve(&f);
        let top = self.policy.iter().copied().fold(0.0, f64::max);
        let sharing = self.policy.iter().filter(|&&p| p == top).count();
        self.choices.count(sharing > 1);
        self.sample(rng)
    }

    fn update(&mut self, t: &Transition<'_, V::Input>) {
        let mut f = Features::new();
        self.values.features(t.state, &mut f);
        // The opponent's action is observed in `s` from now on, also for `V(s')` when `s'`
        // is `s`.
        for &row in f.rows() {
            self.visits
                .record(self.values.index(row, t.action, t.opponent_action));
        }
        let v_next = if t.terminal {
            0.0
        } else {
            let mut next = Features::new();
            self.values.features(t.next_state, &mut next);
            self.solve(&next)
        };
        let q = self.values.q(&f, t.action, t.opponent_action);
        let delta = t.reward + self.params.gamma * v_next - q;
        for (k, &row) in f.rows().iter().enumerate() {
            // A row hashed twice is moved once, so Q moves by exactly `α δ` (with one α).
            if f.rows()[..k].contains(&row) {
                continue;
            }
            let i = self.values.index(row, t.action, t.opponent_action);
            let alpha = self
                .params
                .alpha_schedule
                .rate(self.alpha, self.visits.count(i));
            self.values.weights_mut()[i] += alpha * delta;
        }
        self.alpha *= self.params.alpha_decay;
    }

    /// Nothing to forget: minimax-Q has no traces.
    fn start_episode(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_updates_by_hand() {
        // Q(s1) = [[2, 0], [0, 1]]: V(s1) = 2/3 with pi(s1) = (1/3, 2/3).
        // alpha 0.5, decay 0.5, gamma 0.9, Q(s0) = 0.
        // 1. (s0, a0, o0, r 1, s1): target 1 + 0.9 * 2/3 = 1.6, Q(s0,0,0) = 0.5 * 1.6 = 0.8;
        //    alpha -> 0.25.
        // 2. (s0, a1, o1, r -1, terminal): target -1, Q(s0,1,1) = 0.25 * -1 = -0.25.
        // Q(s0) = [[0.8, 0], [0, -0.25]] has a saddle point at (a0, o1): pi = (1, 0), V = 0.
        let p = MinimaxQParams {
            alpha: 0.5,
            alpha_decay: 0.5,
            gamma: 0.9,
            epsilon: 0.0,
            ..MinimaxQParams::default()
        };
        let mut l = MinimaxQ::tabular(2, 2, 2, p).unwrap();
        l.values_mut().set(1, 0, 0, 2.0);
        l.values_mut().set(1, 1, 1, 1.0);
        assert!((l.state_value(&1) - 2.0 / 3.0).abs() < 1e-12);
        let pi = l.policy(&1).to_vec();
        assert!((pi[0] - 1.0 / 3.0).abs() < 1e-12 && (pi[1] - 2.0 / 3.0).abs() < 1e-12);

        l.observe(&0, 0, 0, 1.0, &1, false);
        assert!((l.values().get(0, 0, 0) - 0.8).abs() < 1e-12);
        assert_eq!(l.alpha(), 0.25);
        l.observe(&0, 1, 1, -1.0, &1, true);
        assert!((l.values().get(0, 1, 1) + 0.25).abs() < 1e-12);
        assert_eq!(l.policy(&0), &[1.0, 0.0]);
        assert!(l.state_value(&0).abs() < 1e-12);
    }

    #[test]
    fn acting_samples_the_mixed_policy() {
        // pi(s) = (1/3, 2/3) and no exploration.
        let p = MinimaxQParams {
            epsilon: 0.0,
            ..MinimaxQParams::default()
        };
        let mut l = MinimaxQ::tabular(1, 2, 2, p).unwrap();
        l.values_mut().set(0, 0, 0, 2.0);
        l.values_mut().set(0, 1, 1, 1.0);
        let mut rng = Rng::seed_from(8);
        let ones = (0..6000).filter(|_| l.act(&0, &mut rng) == 1).count();
        assert!((ones as f64 / 6000.0 - 2.0 / 3.0).abs() < 0.02, "{ones}");
    }

    #[test]
    fn an_untrained_state_is_played_uniformly() {
        let mut l = MinimaxQ::tabular(1, 4, 3, MinimaxQParams::default()).unwrap();
        assert_eq!(l.policy(&0), &[0.25; 4]);
        assert_eq!(l.state_value(&0), 0.0);
    }
}
