//! The three learning rules, their shared hyperparameters, and one learner of any rule over
//! the table of this encoding.

use learning::{
    Algorithm, Learner, MinimaxQ, MinimaxQParams, QLambdaParams, Tabular, WatkinsQLambda,
    ZeroSumQLambda,
};

use super::encoding::{N_ACTIONS, N_OPPONENT_ACTIONS, N_STATES};

/// The hyperparameters, the same for the three rules so that only the rule differs. The
/// paper gives none; these are the learning crate's Q(λ) defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnParams {
    /// Learning rate α (constant). Default 0.1.
    pub alpha: f64,
    /// Discount γ per step (a step lasts until the attacker changes). Default 0.9.
    pub gamma: f64,
    /// Trace decay λ (Q(λ) and Zero-Sum Q(λ)). Default 0.8.
    pub lambda: f64,
    /// Exploration ε. Default 0.1.
    pub epsilon: f64,
}

impl Default for LearnParams {
    fn default() -> Self {
        LearnParams {
            alpha: 0.1,
            gamma: 0.9,
            lambda: 0.8,
            epsilon: 0.1,
        }
    }
}

impl LearnParams {
    fn q_lambda(&self) -> QLambdaParams {
        QLambdaParams {
            alpha: self.alpha,
            gamma: self.gamma,
            lambda: self.lambda,
            epsilon: self.epsilon,
            ..QLambdaParams::default()
        }
    }

    fn minimax(&self) -> MinimaxQParams {
        MinimaxQParams {
            alpha: self.alpha,
            alpha_decay: 1.0,
            gamma: self.gamma,
            epsilon: self.epsilon,
        }
    }
}

/// One learner of any of the three rules, over the table of this encoding.
#[derive(Debug, Clone)]
pub enum AnyLearner {
    /// Zero-Sum Q(λ) on `Q(s, a, o)`.
    Zsq(ZeroSumQLambda),
    /// Watkins Q(λ) on `Q(s, a)`.
    QLambda(WatkinsQLambda),
    /// minimax-Q on `Q(s, a, o)`.
    MinimaxQ(MinimaxQ),
}

/// The learner interface over the table.
pub type TableLearner = dyn Learner<State = usize, Values = Tabular>;

impl AnyLearner {
    /// A fresh learner (all values 0).
    pub fn new(algo: Algorithm, params: &LearnParams) -> Result<AnyLearner, learning::BuildError> {
        Ok(match algo {
            Algorithm::ZeroSumQLambda => AnyLearner::Zsq(ZeroSumQLambda::tabular(
                N_STATES,
                N_ACTIONS,
                N_OPPONENT_ACTIONS,
                params.q_lambda(),
            )?),
            Algorithm::WatkinsQLambda => AnyLearner::QLambda(WatkinsQLambda::tabular(
                N_STATES,
                N_ACTIONS,
                params.q_lambda(),
            )?),
            Algorithm::MinimaxQ => AnyLearner::MinimaxQ(MinimaxQ::tabular(
                N_STATES,
                N_ACTIONS,
                N_OPPONENT_ACTIONS,
                params.minimax(),
            )?),
        })
    }

    /// The learner.
    pub fn get(&mut self) -> &mut TableLearner {
        match self {
            AnyLearner::Zsq(l) => l,
            AnyLearner::QLambda(l) => l,
            AnyLearner::MinimaxQ(l) => l,
        }
    }

    /// The learner, read only.
    pub fn get_ref(&self) -> &TableLearner {
        match self {
            AnyLearner::Zsq(l) => l,
            AnyLearner::QLambda(l) => l,
            AnyLearner::MinimaxQ(l) => l,
        }
    }

    pub(super) fn observe(
        &mut self,
        s: usize,
        a: usize,
        o: usize,
        r: f64,
        next: usize,
        terminal: bool,
    ) {
        let l = self.get();
        let o = if l.models_opponent() { o } else { 0 };
        l.observe(&s, a, o, r, &next, terminal);
    }
}
