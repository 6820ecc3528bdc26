//! Zero-Sum Q(λ): the learning rule of the paper's Fig. 5.
//!
//! ```text
//! delta        = r + gamma * max_a' min_o' Q(s', a', o') - Q(s, a, o)
//! e(s, a, o)   = 1                                   (replacing trace)
//! for all s, a, o:
//!     Q(s, a, o) += alpha * delta * e(s, a, o)
//!     e(s, a, o) *= gamma * lambda
//! ```
//!
//! Actions are ε-greedy about the max-min action `argmax_a min_o Q(s, a, o)`.
//!
//! What Fig. 5 says, and this follows:
//! * only the visited triple's trace is set to 1; the traces of the other `(a, o)` of the
//!   same state are left to decay, not zeroed;
//! * traces are **not** cut after exploratory actions (Fig. 5 has no such step, unlike
//!   Watkins Q(λ)).
//!
//! What Fig. 5 leaves open, and what this chooses:
//! * initial traces: Fig. 5 initialises only Q. Traces start at 0 and are cleared at the
//!   start of every episode and after a terminal transition, so credit never flows across
//!   episodes;
//! * the terminal state: its value is taken as 0 (the target is `r`), as Q of a terminal
//!   state is never updated by the loop;
//! * ties between max-min actions are broken uniformly at random (with the caller's `rng`);
//! * "observe r, o, s'": the opponent's action is whatever the caller reports in the
//!   transition, observed after acting;
//! * α is constant unless `alpha_decay < 1`, and one for all weights unless
//!   `alpha_schedule` is [`AlphaSchedule::Visits`](crate::AlphaSchedule::Visits); the paper
//!   gives no values for α, γ, λ, ε;
//! * "for all s, a, o" runs over the bounded trace list (see the crate docs); with a CMAC,
//!   traces are per weight of each active tile;
//! * `min_o` runs over every opponent action (Fig. 5) unless the learner is built
//!   [`with_min_over`](ZeroSumQLambda::with_min_over)`(MinOver::Observed)`: then, for each
//!   own action, over the opponent actions observed in the state against it, in acting and
//!   in the target alike (see [`crate::observed`] for why).

use crate::learner::{
    argmax, Algorithm, BuildError, GreedyChoices, Learner, QLambdaParams, Transition,
};
use crate::observed::{MinOver, Visits};
use crate::rng::Rng;
use crate::tabular::Tabular;
use crate::traces::Traces;
use crate::value::{Features, ValueFunction};

/// The paper's Zero-Sum Q(λ) over a value function `V` of `Q(s, a, o)`.
#[derive(Debug, Clone)]
pub struct ZeroSumQLambda<V: ValueFunction = Tabular> {
    values: V,
    params: QLambdaParams,
    alpha: f64,
    traces: Traces,
    visits: Visits,
    min_over: MinOver,
    choices: GreedyChoices,
}

impl ZeroSumQLambda<Tabular> {
    /// A learner over a table of `n_states` states initialised to 0.
    pub fn tabular(
        n_states: usize,
        n_actions: usize,
        n_opponent_actions: usize,
        params: QLambdaParams,
    ) -> Result<Self, BuildError> {
        ZeroSumQLambda::new(
            Tabular::new(n_states, n_actions, n_opponent_actions, 0.0)?,
            params,
        )
    }
}

impl<V: ValueFunction> ZeroSumQLambda<V> {
    /// A learner over `values` (its current contents are the initial Q).
    pub fn new(values: V, params: QLambdaParams) -> Result<Self, BuildError> {
        params.validate(values.max_active_rows())?;
        let visits = Visits::new(
            values.n_rows(),
            values.n_actions(),
            values.n_opponent_actions(),
        );
        Ok(ZeroSumQLambda {
            values,
            params,
            alpha: params.alpha,
            traces: Traces::new(params.trace_capacity, params.trace_cutoff),
            visits,
            min_over: MinOver::All,
            choices: GreedyChoices::default(),
        })
    }

    /// The same learner with its `min` over `min_over` (default [`MinOver::All`], Fig. 5).
    pub fn with_min_over(mut self, min_over: MinOver) -> Self {
        self.min_over = min_over;
        self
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

    /// The eligibility trace of weight `(row, a, o)` (for a table, `row` is the state).
    pub fn eligibility(&self, row: usize, a: usize, o: usize) -> f64 {
        self.traces.get(self.values.index(row, a, o))
    }

    /// `max_a min_o Q(state, a, o)`.
    pub fn max_min(&self, state: &V::Input) -> f64 {
        let mut f = Features::new();
        self.values.features(state, &mut f);
        self.max_min_at(&f)
    }

    /// `min_o Q(f, a, o)`: over every `o`, or with [`MinOver::Observed`] over those observed
    /// at `f` against `a` (every `o` if none is).
    fn worst_case(&self, f: &Features, a: usize) -> f64 {
        let n_o = self.values.n_opponent_actions();
        if self.min_over == MinOver::Observed {
            let observed = (0..n_o)
                .filter(|&o| self.visits.observed(f, a, o))
                .map(|o| self.values.q(f, a, o))
                .fold(f64::INFINITY, f64::min);
            if observed < f64::INFINITY {
                return observed;
            }
        }
        (0..n_o)
            .map(|o| self.values.q(f, a, o))
            .fold(f64::INFINITY, f64::min)
    }

    fn max_min_at(&self, f: &Features) -> f64 {
        (0..self.values.n_actions())
            .map(|a| self.worst_case(f, a))
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

impl<V: ValueFunction> Learner for ZeroSumQLambda<V> {
    type State = V::Input;
    type Values = V;

    fn algorithm(&self) -> Algorithm {
        Algorithm::ZeroSumQLambda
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

    fn greedy_action(&mut self, state: &V::Input, rng: &mut Rng) -> usize {
        let mut f = Features::new();
        self.values.features(state, &mut f);
        let (a, _, ties) = argmax(
            (0..self.values.n_actions()).map(|a| self.worst_case(&f, a)),
            rng,
        );
        self.choices.count(ties > 1);
        a
    }

    fn update(&mut self, t: &Transition<'_, V::Input>) {
        let mut f = Features::new();
        self.values.features(t.state, &mut f);
        // The opponent's action is observed in `s` from now on, also for the target when
        // `s'` is `s`.
        for &row in f.rows() {
            self.visits
                .record(self.values.index(row, t.action, t.opponent_action));
        }
        let q = self.values.q(&f, t.action, t.opponent_action);
        let target = if t.terminal {
            t.reward
        } else {
            let mut next = Features::new();
            self.values.features(t.next_state, &mut next);
            t.reward + self.params.gamma * self.max_min_at(&next)
        };
        let delta = target - q;
        for &row in f.rows() {
            self.traces
                .replace(self.values.index(row, t.action, t.opponent_action));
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

    fn params(alpha: f64, gamma: f64, lambda: f64) -> QLambdaParams {
        QLambdaParams {
            alpha,
            gamma,
            lambda,
            epsilon: 0.0,
            ..QLambdaParams::default()
        }
    }

    fn step(s: usize, a: usize, o: usize, r: f64, s2: usize) -> (usize, usize, usize, f64, usize) {
        (s, a, o, r, s2)
    }

    fn run(l: &mut ZeroSumQLambda, steps: &[(usize, usize, usize, f64, usize)]) {
        for &(s, a, o, r, s2) in steps {
            l.observe(&s, a, o, r, &s2, false);
        }
    }

    #[test]
    fn the_target_is_the_max_min_of_the_next_state() {
        // Q(s1) = [[3, -1], [1, 2]]: max-max is 3, max-min is max(-1, 1) = 1.
        // alpha 0.5, gamma 0.9: Q(s0, 0, 0) = 0.5 * (0.5 + 0.9 * 1) = 0.7.
        let mut l = ZeroSumQLambda::tabular(2, 2, 2, params(0.5, 0.9, 0.5)).unwrap();
        for (a, o, q) in [(0, 0, 3.0), (0, 1, -1.0), (1, 0, 1.0), (1, 1, 2.0)] {
            l.values_mut().set(1, a, o, q);
        }
        assert_eq!(l.max_min(&1), 1.0);
        l.observe(&0, 0, 0, 0.5, &1, false);
        assert!((l.values().get(0, 0, 0) - 0.7).abs() < 1e-12);
        // Terminal: the target is the reward alone. 0.7 + 0.5 * (2 - 0.7) = 1.35.
        l.observe(&0, 0, 0, 2.0, &1, true);
        assert!((l.values().get(0, 0, 0) - 1.35).abs() < 1e-12);
    }

    #[test]
    fn two_updates_by_hand() {
        // alpha 0.5, gamma 0.9, lambda 0.5 (gamma * lambda = 0.45), Q = 0.
        // 1. (s0, a0, o1, r 1, s1): max-min Q(s1) = 0, delta = 1. e(s0,0,1) = 1:
        //    Q(s0,0,1) = 0.5; then e(s0,0,1) = 0.45.
        // 2. (s1, a1, o0, r 2, s0): max-min Q(s0) = max(min(0, 0.5), min(0, 0)) = 0,
        //    delta = 2. e(s1,1,0) = 1: Q(s1,1,0) = 1;
        //    Q(s0,0,1) += 0.5 * 2 * 0.45 = 0.45 -> 0.95; traces 0.2025 and 0.45.
        let mut l = ZeroSumQLambda::tabular(2, 2, 2, params(0.5, 0.9, 0.5)).unwrap();
        run(&mut l, &[step(0, 0, 1, 1.0, 1)]);
        assert!((l.values().get(0, 0, 1) - 0.5).abs() < 1e-12);
        assert!((l.eligibility(0, 0, 1) - 0.45).abs() < 1e-12);
        run(&mut l, &[step(1, 1, 0, 2.0, 0)]);
        assert!((l.values().get(1, 1, 0) - 1.0).abs() < 1e-12);
        assert!((l.values().get(0, 0, 1) - 0.95).abs() < 1e-12);
        assert!((l.eligibility(0, 0, 1) - 0.2025).abs() < 1e-12);
        assert!((l.eligibility(1, 1, 0) - 0.45).abs() < 1e-12);
        // Nothing else moved.
        let moved = l.values().weights().iter().filter(|&&w| w != 0.0).count();
        assert_eq!(moved, 2);
    }

    #[test]
    fn traces_are_replaced_not_accumulated() {
        // Continuing the two updates above, revisit (s0, a0, o1) with r 0 towards s1:
        // max-min Q(s1) = max(min(0, 0), min(1, 0)) = 0, delta = 0 - 0.95 = -0.95.
        // Replacing: e(s0,0,1) = 1 (accumulating would give 1.2025), so
        //   Q(s0,0,1) = 0.95 - 0.5 * 0.95 * 1 = 0.475   (accumulating: 0.3788125)
        //   Q(s1,1,0) = 1 - 0.5 * 0.95 * 0.45 = 0.78625.
        let mut l = ZeroSumQLambda::tabular(2, 2, 2, params(0.5, 0.9, 0.5)).unwrap();
        run(
            &mut l,
            &[
                step(0, 0, 1, 1.0, 1),
                step(1, 1, 0, 2.0, 0),
                step(0, 0, 1, 0.0, 1),
            ],
        );
        assert!((l.values().get(0, 0, 1) - 0.475).abs() < 1e-12);
        assert!((l.values().get(1, 1, 0) - 0.78625).abs() < 1e-12);
        assert!((l.eligibility(0, 0, 1) - 0.45).abs() < 1e-12);
    }

    #[test]
    fn other_actions_of_a_state_keep_their_traces() {
        // Fig. 5 sets only e(s, a, o): a second action in the same state leaves the first's
        // trace decaying rather than zeroing it.
        let mut l = ZeroSumQLambda::tabular(1, 2, 2, params(0.5, 1.0, 0.5)).unwrap();
        l.observe(&0, 0, 0, 1.0, &0, false);
        l.observe(&0, 1, 1, 1.0, &0, false);
        assert!((l.eligibility(0, 0, 0) - 0.25).abs() < 1e-12);
        assert!((l.eligibility(0, 1, 1) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn exploratory_actions_do_not_cut_traces() {
        // Q(s1) makes action 0 clearly worse; taking it anyway keeps earlier traces.
        let mut l = ZeroSumQLambda::tabular(2, 2, 1, params(0.5, 0.9, 0.5)).unwrap();
        l.values_mut().set(1, 1, 0, 5.0);
        l.observe(&0, 0, 0, 0.0, &1, false);
        let before = l.eligibility(0, 0, 0);
        assert!(before > 0.0);
        l.observe(&1, 0, 0, 0.0, &0, false);
        assert!((l.eligibility(0, 0, 0) - before * 0.45).abs() < 1e-12);
    }

    #[test]
    fn terminal_transitions_and_new_episodes_clear_traces() {
        let mut l = ZeroSumQLambda::tabular(2, 1, 1, params(0.5, 0.9, 0.5)).unwrap();
        l.observe(&0, 0, 0, 1.0, &1, false);
        assert!(l.eligibility(0, 0, 0) > 0.0);
        l.start_episode();
        assert_eq!(l.eligibility(0, 0, 0), 0.0);
        l.observe(&0, 0, 0, 1.0, &1, true);
        assert_eq!(l.eligibility(0, 0, 0), 0.0);
    }

    #[test]
    fn the_greedy_action_maximises_the_worst_case() {
        // Action 0: [4, -3] (best case 4, worst -3); action 1: [1, 1].
        let mut l = ZeroSumQLambda::tabular(1, 2, 2, params(0.1, 0.9, 0.5)).unwrap();
        l.values_mut().set(0, 0, 0, 4.0);
        l.values_mut().set(0, 0, 1, -3.0);
        l.values_mut().set(0, 1, 0, 1.0);
        l.values_mut().set(0, 1, 1, 1.0);
        let mut rng = Rng::seed_from(0);
        assert!((0..50).all(|_| l.act(&0, &mut rng) == 1));
    }

    #[test]
    fn greedy_choices_count_the_ties() {
        let mut l = ZeroSumQLambda::tabular(2, 2, 2, params(0.1, 0.9, 0.5)).unwrap();
        l.values_mut().set(1, 0, 0, 1.0);
        l.values_mut().set(1, 0, 1, 1.0);
        let mut rng = Rng::seed_from(0);
        l.greedy_action(&0, &mut rng); // all 0: a tie
        l.greedy_action(&1, &mut rng); // action 0's worst case is 1: no tie
        let c = l.greedy_choices();
        assert_eq!((c.greedy, c.tied), (2, 1));
    }

    #[test]
    fn epsilon_explores_uniformly() {
        let p = QLambdaParams {
            epsilon: 1.0,
            ..QLambdaParams::default()
        };
        let mut l = ZeroSumQLambda::tabular(1, 3, 1, p).unwrap();
        l.values_mut().set(0, 0, 0, 10.0);
        let mut rng = Rng::seed_from(4);
        let mut counts = [0; 3];
        for _ in 0..3000 {
            counts[l.act(&0, &mut rng)] += 1;
        }
        assert!(counts.iter().all(|&c| c > 900), "{counts:?}");
    }

    #[test]
    fn the_trace_list_stays_within_its_capacity() {
        // gamma * lambda = 1: nothing decays away, so only the bound limits the list, and it
        // keeps the most recently visited entries.
        let p = QLambdaParams {
            gamma: 1.0,
            lambda: 1.0,
            trace_capacity: 4,
            ..params(0.1, 1.0, 1.0)
        };
        let mut l = ZeroSumQLambda::tabular(10, 1, 1, p).unwrap();
        for s in 0..10 {
            l.observe(&s, 0, 0, 1.0, &((s + 1) % 10), false);
        }
        assert_eq!(l.live_traces(), 4);
        assert_eq!(l.eligibility(5, 0, 0), 0.0);
        assert_eq!(l.eligibility(9, 0, 0), 1.0);
    }

    #[test]
    fn alpha_decays_when_asked() {
        let p = QLambdaParams {
            alpha: 0.5,
            alpha_decay: 0.5,
            ..QLambdaParams::default()
        };
        let mut l = ZeroSumQLambda::tabular(1, 1, 1, p).unwrap();
        l.observe(&0, 0, 0, 1.0, &0, true);
        l.observe(&0, 0, 0, 1.0, &0, true);
        // 0.5 * 1 = 0.5, then 0.5 + 0.25 * 0.5 = 0.625.
        assert!((l.values().get(0, 0, 0) - 0.625).abs() < 1e-12);
        assert_eq!(l.alpha(), 0.125);
    }
}
