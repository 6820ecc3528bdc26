//! The three learning rules, their shared hyperparameters, and one learner of any rule over
//! the table of this encoding.

use learning::{
    Learner, MinimaxQ, MinimaxQParams, QLambdaParams, Tabular, WatkinsQLambda, ZeroSumQLambda,
};

use super::encoding::{N_ACTIONS, N_OPPONENT_ACTIONS, N_STATES};

/// One of the three learning rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Algo {
    /// The paper's Zero-Sum Q(λ).
    Zsq,
    /// Watkins's Q(λ) (ignores the opponent's action).
    QLambda,
    /// Littman's minimax-Q.
    MinimaxQ,
}

impl Algo {
    /// All three, in the paper's order of Fig. 9.
    pub const ALL: [Algo; 3] = [Algo::QLambda, Algo::MinimaxQ, Algo::Zsq];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Zsq => "zsq",
            Algo::QLambda => "qlambda",
            Algo::MinimaxQ => "minimaxq",
        }
    }

    /// The paper's name.
    pub fn paper_name(self) -> &'static str {
        match self {
            Algo::Zsq => "Zero-Sum Q(λ)",
            Algo::QLambda => "Q(λ)",
            Algo::MinimaxQ => "minimax-Q",
        }
    }
}

impl Algo {
    /// The rule of a policy file's algorithm.
    pub fn of(algorithm: learning::Algorithm) -> Algo {
        match algorithm {
            learning::Algorithm::ZeroSumQLambda => Algo::Zsq,
            learning::Algorithm::WatkinsQLambda => Algo::QLambda,
            learning::Algorithm::MinimaxQ => Algo::MinimaxQ,
        }
    }
}

impl core::fmt::Display for Algo {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl core::str::FromStr for Algo {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Algo::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| format!("unknown algorithm `{s}`: expected zsq, qlambda or minimaxq"))
    }
}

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
    pub fn new(algo: Algo, params: &LearnParams) -> Result<AnyLearner, learning::BuildError> {
        Ok(match algo {
            Algo::Zsq => AnyLearner::Zsq(ZeroSumQLambda::tabular(
                N_STATES,
                N_ACTIONS,
                N_OPPONENT_ACTIONS,
                params.q_lambda(),
            )?),
            Algo::QLambda => AnyLearner::QLambda(WatkinsQLambda::tabular(
                N_STATES,
                N_ACTIONS,
                params.q_lambda(),
            )?),
            Algo::MinimaxQ => AnyLearner::MinimaxQ(MinimaxQ::tabular(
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
