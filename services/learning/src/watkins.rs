//! Watkins's Q(λ) on `Q(s, a)`: the opponent's action is ignored.
//!
//! ```text
//! if a was not greedy in s (Q(s, a) < max_b Q(s, b)): e = 0 everywhere   (trace cut)
//! delta   = r + gamma * max_a' Q(s', a') - Q(s, a)
//! e(s, a) = 1                                                        (replacing trace)
//! for all s, a: Q(s, a) += alpha * delta * e(s, a); e(s, a) *= gamma * lambda
//! ```
//!
//! The cut is Watkins's: traces follow only the greedy policy, so after an exploratory
//! action the earlier steps no longer receive credit. Textbook pseudo-code cuts at the end
//! of step `t` when the action chosen for `t + 1` is not greedy; this does it at the start of
//! update `t + 1` by checking the action actually taken against the same, not yet updated,
//! `Q(s_{t+1}, ·)` — the same result, and it also holds when the caller chose the action
//! itself. An action tied with the greedy one counts as greedy. The other actions' traces of
//! a state are not zeroed when one is visited (plain replacing traces). With
//! [`AlphaSchedule::Visits`](crate::AlphaSchedule::Visits) each traced weight steps by its own
//! `alpha`, from its visit count.

use crate::learner::{
    argmax, Algorithm, BuildError, GreedyChoices, Learner, QLambdaParams, Transition,
};
use crate::observed::Visits;
use crate::rng::Rng;
use crate::tabular::Tabular;
use crate::traces::Traces;
use crate::value::{Features, ValueFunction};

/// Watkins's Q(λ) over a value function `V` with one opponent action.
#[derive(Debug, Clone)]
pub struct WatkinsQLambda<V: ValueFunction = Tabular> {
    values: V,
    params: QLambdaParams,
    alpha: f64,
    traces: Traces,
    visits: Visits,
    choices: GreedyChoices,
}

impl WatkinsQLambda<Tabular> {
    /// A learner over a table `Q(s, a)` of `n_states` states initialised to 0.
    pub fn tabular(
        n_states: usize,
        n_actions: usize,
        params: QLambdaParams,
    ) -> Result<Self, BuildError> {
        WatkinsQLambda::new(Tabular::new(n_states, n_actions, 1, 0.0)?, params)
    }
}

impl<V: ValueFunction> WatkinsQLambda<V> {
    /// A learner over `values`, which must have exactly one opponent action.
    pub fn new(values: V, params: QLambdaParams) -> Result<Self, BuildError> {
        if values.n_opponent_actions() != 1 {
            return Err(BuildError::OpponentActions(values.n_opponent_actions()));
        }
        params.validate(values.max_active_rows())?;
        let visits = Visits::new(values.n_rows(), values.n_actions(), 1);
        Ok(WatkinsQLambda {
            values,
            params,
            alpha: params.alpha,
            traces: Traces::new(params.trace_capacity, params.trace_cutoff),
            visits,
            choices: GreedyChoices::default(),
        })
    }

    /// Weights with a non-zero trace (at most `trace_capacity`).
    pub fn live_traces(&self) -> usize {
        self.traces.len()
    }

    /// The hyperparameters.
    pub fn params(&self) -> &QLambdaParams {
        &self.params
    }

    /// The current learning rate.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// The eligibility trace of weight `(row, a)` (for a table, `row` is the state).
    pub fn eligibility(&self, row: usize, a: usize) -> f64 {
        self.traces.get(self.values.index(row, a, 0))
    }

    fn max_at(&self, f: &Features) -> f64 {
        (0..self.values.n_actions())
            .map(|a| self.values.q(f, a, 0))
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

impl<V: ValueFunction> Learner for WatkinsQLambda<V> {
    type State = V::Input;
    type Values = V;

    fn algorithm(&self) -> Algorithm {
        Algorithm::WatkinsQLambda
    }

    fn values(&self) -> &V {
        &self.values
    }

    fn values_mut(&mut self) -> &mut V {
        &mut self.values
    }

    fn models_opponent(&self) -> bool {
        false
    }

    fn visits(&self) -> &Visits {
        &self.visits
    }

    fn visits_mut(&mut self) -> &mut Visits {
        &mut self.visits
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

    fn greedy_action(&mut self, state: &V::Input, rng: &mut Rng) -> usize {
        let mut f = Features::new();
        self.values.features(state, &mut f);
        let (a, _, ties) = argmax(
            (0..self.values.n_actions()).map(|a| self.values.q(&f, a, 0)),
            rng,
        );
        self.choices.count(ties > 1);
        a
    }

    /// Ignores `transition.opponent_action`.
    fn update(&mut self, t: &Transition<'_, V::Input>) {
        let mut f = Features::new();
        self.values.features(t.state, &mut f);
        let q = self.values.q(&f, t.action, 0);
        if q < self.max_at(&f) {
            self.traces.clear();
        }
        let target = if t.terminal {
            t.reward
        } else {
            let mut next = Features::new();
            self.values.features(t.next_state, &mut next);
            t.reward + self.params.gamma * self.max_at(&next)
        };
        let delta = target - q;
        for &row in f.rows() {
            let i = self.values.index(row, t.action, 0);
            self.visits.record(i);
            self.traces.replace(i);
        }
        let decay = self.params.gamma * self.params.lambda;
        self.traces.apply_delta(
            self.values.weights_mut(),
            decay,
            delta,
            (self.alpha, self.params.alpha_schedule),
            &self.visits,
        );
        self.alpha *= self.params.alpha_decay;
        if t.terminal {
            self.traces.clear();
        }
    }

    fn start_episode(&mut self) {
        self.traces.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> QLambdaParams {
        // gamma * lambda = 0.45.
        QLambdaParams {
            alpha: 0.5,
            gamma: 0.9,
            lambda: 0.5,
            epsilon: 0.0,
            ..QLambdaParams::default()
        }
    }

    /// Three states; in s1 action 1 is greedy (Q(s1) = [0, 1]).
    fn learner() -> WatkinsQLambda {
        let mut l = WatkinsQLambda::tabular(3, 2, params()).unwrap();
        l.values_mut().set(1, 1, 0, 1.0);
        l
    }

    #[test]
    fn one_update_by_hand() {
        // (s0, a0, r 0, s1): a0 ties with a1 in s0 (greedy). delta = 0 + 0.9 * 1 - 0 = 0.9,
        // Q(s0, a0) = 0.5 * 0.9 = 0.45, e(s0, a0) = 0.45 afterwards.
        let mut l = learner();
        l.observe(&0, 0, 7, 0.0, &1, false);
        assert!((l.values().get(0, 0, 0) - 0.45).abs() < 1e-12);
        assert!((l.eligibility(0, 0) - 0.45).abs() < 1e-12);
    }

    #[test]
    fn a_greedy_action_keeps_the_trace() {
        // Then (s1, a1 greedy, r 2, s2): delta = 2 + 0.9 * 0 - 1 = 1.
        // Q(s1, a1) = 1 + 0.5 = 1.5; Q(s0, a0) = 0.45 + 0.5 * 1 * 0.45 = 0.675.
        let mut l = learner();
        l.observe(&0, 0, 0, 0.0, &1, false);
        l.observe(&1, 1, 0, 2.0, &2, false);
        assert!((l.values().get(1, 1, 0) - 1.5).abs() < 1e-12);
        assert!((l.values().get(0, 0, 0) - 0.675).abs() < 1e-12);
        assert!((l.eligibility(0, 0) - 0.2025).abs() < 1e-12);
    }

    #[test]
    fn an_exploratory_action_cuts_the_traces() {
        // Instead (s1, a0 exploratory since Q(s1, a0) = 0 < 1, r 1, s2): the trace of
        // (s0, a0) is cut first. delta = 1 + 0 - 0 = 1, Q(s1, a0) = 0.5, and Q(s0, a0)
        // stays 0.45 (without the cut it would be 0.45 + 0.5 * 1 * 0.45 = 0.675).
        let mut l = learner();
        l.observe(&0, 0, 0, 0.0, &1, false);
        l.observe(&1, 0, 0, 1.0, &2, false);
        assert!((l.values().get(1, 0, 0) - 0.5).abs() < 1e-12);
        assert!((l.values().get(0, 0, 0) - 0.45).abs() < 1e-12);
        assert_eq!(l.eligibility(0, 0), 0.0);
        assert!((l.eligibility(1, 0) - 0.45).abs() < 1e-12);
    }

    #[test]
    fn traces_are_replaced_not_accumulated() {
        // One state, one action, gamma 0.9, lambda 0.5, reward 1, Q = 0, never terminal.
        // 1. delta = 1, Q = 0.5, e -> 0.45.
        // 2. delta = 1 + 0.9 * 0.5 - 0.5 = 0.95; replacing e = 1: Q = 0.5 + 0.475 = 0.975
        //    (accumulating, e = 1.45: Q = 1.18875).
        let mut l = WatkinsQLambda::tabular(1, 1, params()).unwrap();
        l.observe(&0, 0, 0, 1.0, &0, false);
        l.observe(&0, 0, 0, 1.0, &0, false);
        assert!((l.values().get(0, 0, 0) - 0.975).abs() < 1e-12);
        assert!((l.eligibility(0, 0) - 0.45).abs() < 1e-12);
    }

    #[test]
    fn a_value_function_of_q_s_a_o_is_refused() {
        let t = Tabular::new(2, 2, 3, 0.0).unwrap();
        assert_eq!(
            WatkinsQLambda::new(t, params()).unwrap_err(),
            BuildError::OpponentActions(3)
        );
    }

    #[test]
    fn greedy_actions_follow_q() {
        let mut l = learner();
        let mut rng = Rng::seed_from(1);
        assert!((0..20).all(|_| l.act(&1, &mut rng) == 1));
        assert!(!l.models_opponent());
    }
}
