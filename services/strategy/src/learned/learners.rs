//! The three learning rules, their shared hyperparameters, and one learner of any rule over
//! any state coding of this encoding (the table, the tile coder, or the one-state ablation).

use std::path::Path;

use learning::{
    Algorithm, AlphaSchedule, Cmac, Coverage, GreedyChoices, Learner, MinOver, MinimaxQ,
    MinimaxQParams, Policy, PolicyError, PolicyFileError, QLambdaParams, Rng, Tabular,
    ValueFunction, WatkinsQLambda, ZeroSumQLambda,
};

use super::encoding::{
    tile_shape, StateCoding, StateInput, N_ACTIONS, N_OPPONENT_ACTIONS, N_STATES,
};

/// The hyperparameters, the same for the three rules so that only the rule differs, and
/// how the learners see the game. The paper gives none of them; α, γ, λ, ε are the learning
/// crate's Q(λ) defaults.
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
    /// α is multiplied by this after every update (all three rules). Default 1: constant.
    pub alpha_decay: f64,
    /// One α for all weights (default), or each weight's own, falling with its visits.
    pub alpha_schedule: AlphaSchedule,
    /// The state coding. Default [`StateCoding::Table`].
    pub state: StateCoding,
    /// Which opponent actions the `min` of Zero-Sum Q(λ) and the matrix games of minimax-Q
    /// run over (Q(λ) has no opponent model). Default [`MinOver::Observed`]: those observed
    /// in the state ([`learning::observed`] says why).
    pub min_over: MinOver,
}

impl Default for LearnParams {
    fn default() -> Self {
        LearnParams {
            alpha: 0.1,
            gamma: 0.9,
            lambda: 0.8,
            epsilon: 0.1,
            alpha_decay: 1.0,
            alpha_schedule: AlphaSchedule::Global,
            state: StateCoding::Table,
            min_over: MinOver::Observed,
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
            alpha_decay: self.alpha_decay,
            alpha_schedule: self.alpha_schedule,
            ..QLambdaParams::default()
        }
    }

    fn minimax(&self) -> MinimaxQParams {
        MinimaxQParams {
            alpha: self.alpha,
            alpha_decay: self.alpha_decay,
            alpha_schedule: self.alpha_schedule,
            gamma: self.gamma,
            epsilon: self.epsilon,
        }
    }
}

/// One learner of any of the three rules over a value function `V`.
#[derive(Debug, Clone)]
pub enum Rule<V: ValueFunction> {
    /// Zero-Sum Q(λ) on `Q(s, a, o)`.
    Zsq(ZeroSumQLambda<V>),
    /// Watkins Q(λ) on `Q(s, a)`.
    QLambda(WatkinsQLambda<V>),
    /// minimax-Q on `Q(s, a, o)` (boxed: its LP buffers make it the largest by far).
    MinimaxQ(Box<MinimaxQ<V>>),
}

impl<V: ValueFunction> Rule<V> {
    /// A fresh learner of `algo` over the value function `values` makes (given the number
    /// of opponent actions: 1 for Q(λ)).
    fn new(
        algo: Algorithm,
        params: &LearnParams,
        values: impl Fn(usize) -> Result<V, learning::ShapeError>,
    ) -> Result<Rule<V>, learning::BuildError> {
        Ok(match algo {
            Algorithm::ZeroSumQLambda => Rule::Zsq(
                ZeroSumQLambda::new(values(N_OPPONENT_ACTIONS)?, params.q_lambda())?
                    .with_min_over(params.min_over),
            ),
            Algorithm::WatkinsQLambda => {
                Rule::QLambda(WatkinsQLambda::new(values(1)?, params.q_lambda())?)
            }
            Algorithm::MinimaxQ => Rule::MinimaxQ(Box::new(
                MinimaxQ::new(values(N_OPPONENT_ACTIONS)?, params.minimax())?
                    .with_min_over(params.min_over),
            )),
        })
    }

    /// The learner.
    pub fn get(&mut self) -> &mut dyn Learner<State = V::Input, Values = V> {
        match self {
            Rule::Zsq(l) => l,
            Rule::QLambda(l) => l,
            Rule::MinimaxQ(l) => l.as_mut(),
        }
    }

    /// The learner, read only.
    pub fn get_ref(&self) -> &dyn Learner<State = V::Input, Values = V> {
        match self {
            Rule::Zsq(l) => l,
            Rule::QLambda(l) => l,
            Rule::MinimaxQ(l) => l.as_ref(),
        }
    }
}

/// One learner of any rule, over the table or the tile coder.
#[derive(Debug, Clone)]
pub enum AnyLearner {
    /// Over the table of [`N_STATES`] states.
    Table(Rule<Tabular>),
    /// Over the tile coder of [`tile_shape`].
    Tiles(Rule<Cmac>),
    /// Over a table of one state ([`StateCoding::Single`]).
    Single(Rule<Tabular>),
}

/// The only state of [`AnyLearner::Single`].
const SINGLE_STATE: usize = 0;

impl AnyLearner {
    /// A fresh learner (all values 0) of `algo`, with `params.state`'s coding.
    pub fn new(algo: Algorithm, params: &LearnParams) -> Result<AnyLearner, learning::BuildError> {
        Ok(match params.state {
            StateCoding::Table => AnyLearner::Table(Rule::new(algo, params, |n_o| {
                Tabular::new(N_STATES, N_ACTIONS, n_o, 0.0)
            })?),
            StateCoding::Tiles => AnyLearner::Tiles(Rule::new(algo, params, |n_o| {
                Cmac::new(tile_shape(), N_ACTIONS, n_o, 0.0)
            })?),
            StateCoding::Single => AnyLearner::Single(Rule::new(algo, params, |n_o| {
                Tabular::new(1, N_ACTIONS, n_o, 0.0)
            })?),
        })
    }

    /// The learning rule.
    pub fn algorithm(&self) -> Algorithm {
        match self {
            AnyLearner::Table(r) | AnyLearner::Single(r) => r.get_ref().algorithm(),
            AnyLearner::Tiles(r) => r.get_ref().algorithm(),
        }
    }

    /// The state coding.
    pub fn state_coding(&self) -> StateCoding {
        match self {
            AnyLearner::Table(_) => StateCoding::Table,
            AnyLearner::Tiles(_) => StateCoding::Tiles,
            AnyLearner::Single(_) => StateCoding::Single,
        }
    }

    /// Which opponent actions its `min` runs over.
    pub fn min_over(&self) -> MinOver {
        match self {
            AnyLearner::Table(r) | AnyLearner::Single(r) => r.get_ref().min_over(),
            AnyLearner::Tiles(r) => r.get_ref().min_over(),
        }
    }

    /// All weights of its value function.
    pub fn weights(&self) -> &[f64] {
        match self {
            AnyLearner::Table(r) | AnyLearner::Single(r) => r.get_ref().values().weights(),
            AnyLearner::Tiles(r) => r.get_ref().values().weights(),
        }
    }

    /// How much of its value function the updates so far have reached (all weights start
    /// at 0).
    pub fn coverage(&self) -> Coverage {
        match self {
            AnyLearner::Table(r) | AnyLearner::Single(r) => r.get_ref().coverage(0.0),
            AnyLearner::Tiles(r) => r.get_ref().coverage(0.0),
        }
    }

    /// Its greedy choices so far and how many a tie decided.
    pub fn greedy_choices(&self) -> GreedyChoices {
        match self {
            AnyLearner::Table(r) | AnyLearner::Single(r) => r.get_ref().greedy_choices(),
            AnyLearner::Tiles(r) => r.get_ref().greedy_choices(),
        }
    }

    /// The action in `s`: ε-greedy when `explore`, else greedy (ties broken by `rng`).
    pub fn act(&mut self, s: &StateInput, explore: bool, rng: &mut Rng) -> usize {
        match self {
            AnyLearner::Table(r) => act(r.get(), &s.index, explore, rng),
            AnyLearner::Single(r) => act(r.get(), &SINGLE_STATE, explore, rng),
            AnyLearner::Tiles(r) => act(r.get(), &s.tiles[..], explore, rng),
        }
    }

    /// Learns from one step (Q(λ) ignores `o`).
    pub(super) fn observe(
        &mut self,
        s: &StateInput,
        a: usize,
        o: usize,
        r: f64,
        next: &StateInput,
        terminal: bool,
    ) {
        match self {
            AnyLearner::Table(rule) => {
                observe(rule.get(), &s.index, a, o, r, &next.index, terminal)
            }
            AnyLearner::Tiles(rule) => {
                observe(rule.get(), &s.tiles[..], a, o, r, &next.tiles[..], terminal)
            }
            AnyLearner::Single(rule) => {
                observe(rule.get(), &SINGLE_STATE, a, o, r, &SINGLE_STATE, terminal)
            }
        }
    }

    /// Forgets the episode (clears traces).
    pub fn start_episode(&mut self) {
        match self {
            AnyLearner::Table(r) | AnyLearner::Single(r) => r.get().start_episode(),
            AnyLearner::Tiles(r) => r.get().start_episode(),
        }
    }

    /// Its values as a policy of `encoding`.
    pub fn to_policy(&self, encoding: &str) -> Policy {
        match self {
            AnyLearner::Table(r) | AnyLearner::Single(r) => r.get_ref().to_policy(encoding),
            AnyLearner::Tiles(r) => r.get_ref().to_policy(encoding),
        }
    }

    /// Replaces its values by `policy`'s, refused unless it matches (rule, opponent set,
    /// encoding, layout, dimensions).
    pub fn apply_policy(&mut self, policy: &Policy, encoding: &str) -> Result<(), PolicyError> {
        match self {
            AnyLearner::Table(r) | AnyLearner::Single(r) => r.get().apply_policy(policy, encoding),
            AnyLearner::Tiles(r) => r.get().apply_policy(policy, encoding),
        }
    }

    /// Saves its values to `path`.
    pub fn save_policy(&self, path: &Path, encoding: &str) -> Result<(), PolicyFileError> {
        match self {
            AnyLearner::Table(r) | AnyLearner::Single(r) => r.get_ref().save_policy(path, encoding),
            AnyLearner::Tiles(r) => r.get_ref().save_policy(path, encoding),
        }
    }

    /// Loads the values saved at `path`, refused unless they match.
    pub fn load_policy(&mut self, path: &Path, encoding: &str) -> Result<(), PolicyFileError> {
        match self {
            AnyLearner::Table(r) | AnyLearner::Single(r) => r.get().load_policy(path, encoding),
            AnyLearner::Tiles(r) => r.get().load_policy(path, encoding),
        }
    }
}

fn act<S: ?Sized, V: ValueFunction<Input = S>>(
    l: &mut dyn Learner<State = S, Values = V>,
    s: &S,
    explore: bool,
    rng: &mut Rng,
) -> usize {
    if explore {
        l.act(s, rng)
    } else {
        l.greedy_action(s, rng)
    }
}

fn observe<S: ?Sized, V: ValueFunction<Input = S>>(
    l: &mut dyn Learner<State = S, Values = V>,
    s: &S,
    a: usize,
    o: usize,
    r: f64,
    next: &S,
    terminal: bool,
) {
    let o = if l.models_opponent() { o } else { 0 };
    l.observe(s, a, o, r, next, terminal);
}
