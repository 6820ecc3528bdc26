//! What every learner offers: the [`Learner`] trait, the transition it learns from, the
//! hyperparameters, and the persistence that comes with any value function.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::coverage::Coverage;
use crate::observed::{MinOver, Visits};
use crate::policy::{Policy, PolicyError, PolicyFileError, PolicySpec};
use crate::rng::Rng;
use crate::value::{ShapeError, ValueFunction};

/// A learning rule: the one enum of them, for the learners, policy files, the command line
/// (`--algo`) and reports. Its order (`Ord`) is the declaration order, which is
/// [`Algorithm::ALL`]'s.
///
/// A new rule is added here, counted in `COUNT` and listed in `ALL` (the compiler asks for
/// both), named in the exhaustive matches of its names below, and then in each exhaustive
/// `match` the compiler names in the crates that build learners by rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    /// [`ZeroSumQLambda`](crate::ZeroSumQLambda): the paper's Fig. 5.
    ZeroSumQLambda,
    /// [`WatkinsQLambda`](crate::WatkinsQLambda).
    WatkinsQLambda,
    /// [`MinimaxQ`](crate::MinimaxQ) (Littman 1994).
    MinimaxQ,
}

impl Algorithm {
    /// How many rules there are: an exhaustive match, so a new rule does not compile until
    /// it is counted here, and then not until it is listed in [`Algorithm::ALL`].
    const COUNT: usize = match Algorithm::ZeroSumQLambda {
        Algorithm::ZeroSumQLambda | Algorithm::WatkinsQLambda | Algorithm::MinimaxQ => 3,
    };

    /// Every rule, in declaration order (the order `--algo` lists them in).
    pub const ALL: [Algorithm; Algorithm::COUNT] = [
        Algorithm::ZeroSumQLambda,
        Algorithm::WatkinsQLambda,
        Algorithm::MinimaxQ,
    ];

    /// The short name: `--algo`, reports, file names (`zsq`, `qlambda`, `minimaxq`).
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::ZeroSumQLambda => "zsq",
            Algorithm::WatkinsQLambda => "qlambda",
            Algorithm::MinimaxQ => "minimaxq",
        }
    }

    /// The name in policy files (`zero_sum_q_lambda`; serde's spelling of the variant).
    pub fn policy_name(self) -> &'static str {
        match self {
            Algorithm::ZeroSumQLambda => "zero_sum_q_lambda",
            Algorithm::WatkinsQLambda => "watkins_q_lambda",
            Algorithm::MinimaxQ => "minimax_q",
        }
    }

    /// The paper's name (`Zero-Sum Q(λ)`), for figures and reports.
    pub fn paper_name(self) -> &'static str {
        match self {
            Algorithm::ZeroSumQLambda => "Zero-Sum Q(λ)",
            Algorithm::WatkinsQLambda => "Q(λ)",
            Algorithm::MinimaxQ => "minimax-Q",
        }
    }
}

// `ALL` holds each rule once, in declaration order.
const _: () = {
    let mut i = 0;
    while i < Algorithm::ALL.len() {
        assert!(
            Algorithm::ALL[i] as usize == i,
            "Algorithm::ALL is in order"
        );
        i += 1;
    }
};

/// [`Algorithm::name`].
impl std::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not an [`Algorithm::name`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown algorithm `{0}`: expected {names}", names = one_of_the_names())]
pub struct UnknownAlgorithm(pub String);

/// `zsq, qlambda or minimaxq`.
fn one_of_the_names() -> String {
    let names = Algorithm::ALL.map(Algorithm::name);
    let (last, rest) = names.split_last().unwrap_or((&"", &[]));
    format!("{} or {last}", rest.join(", "))
}

/// From [`Algorithm::name`].
impl std::str::FromStr for Algorithm {
    type Err = UnknownAlgorithm;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Algorithm::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| UnknownAlgorithm(s.to_string()))
    }
}

/// One step of experience, from the learner's side: in `state` it took `action` while the
/// opponent took `opponent_action`; it received `reward` and the game moved to
/// `next_state`, which is `terminal` if the episode ended there.
#[derive(Debug)]
pub struct Transition<'a, S: ?Sized> {
    /// Where the step started.
    pub state: &'a S,
    /// The learner's action.
    pub action: usize,
    /// The opponent's action, observed after the step.
    pub opponent_action: usize,
    /// The reward to the learner.
    pub reward: f64,
    /// Where the step ended.
    pub next_state: &'a S,
    /// Whether `next_state` ends the episode (its value is then taken as 0).
    pub terminal: bool,
}

impl<S: ?Sized> Clone for Transition<'_, S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S: ?Sized> Copy for Transition<'_, S> {}

/// An online learner in a two-player game: asked for an action, then told what happened.
///
/// The usual loop is `act(s)`, the opponent acts, the world steps, `update(transition)`,
/// repeated; [`start_episode`](Learner::start_episode) when an episode begins without the
/// previous one having ended in a terminal transition. `act` and `update` of the tabular
/// learners never allocate.
pub trait Learner {
    /// What a state is: `usize` for a table, `[f64]` for a CMAC.
    type State: ?Sized;
    /// The value function learnt.
    type Values: ValueFunction<Input = Self::State>;

    /// The learning rule.
    fn algorithm(&self) -> Algorithm;

    /// The value function.
    fn values(&self) -> &Self::Values;

    /// The value function, mutable (to set values by hand, e.g. in tests). Changing it does
    /// not reset eligibility traces.
    fn values_mut(&mut self) -> &mut Self::Values;

    /// Whether the learner uses the opponent's action (`false` for Watkins Q(λ), which
    /// learns `Q(s, a)` and ignores it).
    fn models_opponent(&self) -> bool {
        true
    }

    /// The direct updates of each weight so far (see [`crate::observed`]).
    fn visits(&self) -> &Visits;

    /// The visit counts, mutable (loading a policy replaces them).
    fn visits_mut(&mut self) -> &mut Visits;

    /// Which opponent actions the `min` over `o` runs over ([`MinOver::All`] for a learner
    /// without an opponent model).
    fn min_over(&self) -> MinOver {
        MinOver::All
    }

    /// The greedy choices made so far and how many a tie decided (not saved in policies).
    fn greedy_choices(&self) -> GreedyChoices;

    /// How much of the value function the updates so far have reached, for weights that all
    /// started at `initial`.
    fn coverage(&self, initial: f64) -> Coverage {
        Coverage::of(self.values(), self.visits(), initial)
    }

    /// The action to take in `state`, exploring as the learner's parameters say.
    fn act(&mut self, state: &Self::State, rng: &mut Rng) -> usize;

    /// The action the learnt policy takes in `state`, without exploration (for a mixed
    /// policy, a sample of it). `rng` breaks ties and samples.
    fn greedy_action(&mut self, state: &Self::State, rng: &mut Rng) -> usize;

    /// Learns from one step.
    ///
    /// # Panics
    /// If a state is outside the value function or an action out of range.
    fn update(&mut self, transition: &Transition<'_, Self::State>);

    /// Forgets the current episode (clears eligibility traces). Terminal transitions do this
    /// by themselves.
    fn start_episode(&mut self);

    /// [`update`](Learner::update) with the transition spelt out.
    fn observe(
        &mut self,
        state: &Self::State,
        action: usize,
        opponent_action: usize,
        reward: f64,
        next_state: &Self::State,
        terminal: bool,
    ) {
        self.update(&Transition {
            state,
            action,
            opponent_action,
            reward,
            next_state,
            terminal,
        });
    }

    /// Own actions.
    fn n_actions(&self) -> usize {
        self.values().n_actions()
    }

    /// Opponent actions the value function distinguishes (1 for Watkins Q(λ)).
    fn n_opponent_actions(&self) -> usize {
        self.values().n_opponent_actions()
    }

    /// What a policy of this learner must match, with the caller's `encoding` id (the name
    /// of the state and action encoding, opaque to this crate).
    fn policy_spec(&self, encoding: &str) -> PolicySpec {
        let v = self.values();
        PolicySpec {
            algorithm: self.algorithm(),
            min_over: self.min_over(),
            encoding: encoding.to_owned(),
            layout: v.layout(),
            n_states: v.n_rows(),
            n_actions: v.n_actions(),
            n_opponent_actions: v.n_opponent_actions(),
        }
    }

    /// The learnt values as a policy; with the visit counts when the learner's `min` needs
    /// them ([`MinOver::Observed`]), so that the policy plays the same after loading.
    fn to_policy(&self, encoding: &str) -> Policy {
        let mut policy = Policy::new(self.policy_spec(encoding), self.values().weights().to_vec());
        if self.min_over() == MinOver::Observed {
            policy.visits = Some(self.visits().counts().to_vec());
        }
        policy
    }

    /// Replaces the learnt values (and visit counts: zero when the policy has none) by
    /// `policy`'s, if it matches this learner and `encoding`; clears the traces.
    fn apply_policy(&mut self, policy: &Policy, encoding: &str) -> Result<(), PolicyError> {
        policy.check(&self.policy_spec(encoding))?;
        self.values_mut()
            .weights_mut()
            .copy_from_slice(&policy.values);
        self.visits_mut().load(policy.visits.as_deref());
        self.start_episode();
        Ok(())
    }

    /// Saves the learnt values to `path`.
    fn save_policy(&self, path: &Path, encoding: &str) -> Result<(), PolicyFileError> {
        self.to_policy(encoding).save(path)
    }

    /// Loads the values saved at `path`, refusing a file that does not match this learner
    /// and `encoding`.
    fn load_policy(&mut self, path: &Path, encoding: &str) -> Result<(), PolicyFileError> {
        let policy = Policy::load(path, &self.policy_spec(encoding))?;
        self.apply_policy(&policy, encoding)
            .map_err(|error| PolicyFileError {
                path: path.to_owned(),
                error,
            })
    }
}

/// How the learning rate of each weight is set (all three rules).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlphaSchedule {
    /// One α for every weight, multiplied by `alpha_decay` after every update (the paper's
    /// silence: constant α unless a decay is given).
    #[default]
    Global,
    /// Each weight has its own α, falling with the updates that trained it directly: after
    /// its `n`-th, `α / (1 + α (n − 1))`, α being the global one. A weight then holds the
    /// mean of its targets so far with `1/α − 1` pseudo-observations of its initial value
    /// in front (9 for α = 0.1): its first update is the global rule's, and from then on
    /// it averages all of its evidence instead of weighting the last `1/α` targets. The
    /// steps sum to infinity and their squares do not (the Robbins–Monro conditions of the
    /// rules' convergence proofs), per weight rather than over the whole learner, so a
    /// weight seen rarely keeps learning while one seen thousands of times settles.
    Visits,
}

impl AlphaSchedule {
    /// Both, in order.
    pub const ALL: [AlphaSchedule; 2] = [AlphaSchedule::Global, AlphaSchedule::Visits];

    /// The name on the command line and in reports (`global`, `visits`).
    pub fn name(self) -> &'static str {
        match self {
            AlphaSchedule::Global => "global",
            AlphaSchedule::Visits => "visits",
        }
    }

    /// The learning rate of a weight with `visits` direct updates (counting the one being
    /// made), where the global rate is `alpha`.
    pub(crate) fn rate(self, alpha: f64, visits: u32) -> f64 {
        match self {
            AlphaSchedule::Global => alpha,
            AlphaSchedule::Visits => {
                let n = f64::from(visits.max(1));
                alpha / (1.0 + alpha * (n - 1.0))
            }
        }
    }
}

impl std::fmt::Display for AlphaSchedule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not an [`AlphaSchedule::name`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown alpha schedule `{0}`: expected global or visits")]
pub struct UnknownAlphaSchedule(pub String);

impl std::str::FromStr for AlphaSchedule {
    type Err = UnknownAlphaSchedule;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        AlphaSchedule::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownAlphaSchedule(s.to_string()))
    }
}

/// Hyperparameters of the two Q(λ) learners. Defaults are this crate's choice: the paper
/// gives no values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QLambdaParams {
    /// Learning rate α, in (0, 1]. Default 0.1.
    pub alpha: f64,
    /// Factor α is multiplied by after every update, in (0, 1]. Default 1 (constant α, as
    /// in the paper).
    pub alpha_decay: f64,
    /// One α for all weights, or each weight's own. Default [`AlphaSchedule::Global`].
    pub alpha_schedule: AlphaSchedule,
    /// Discount γ, in [0, 1]. Default 0.9.
    pub gamma: f64,
    /// Trace decay λ, in [0, 1]. Default 0.8.
    pub lambda: f64,
    /// Exploration: probability of a uniformly random action, in [0, 1]. Default 0.1.
    pub epsilon: f64,
    /// Most weights traced at once (the bounded trace list; at least the rows one input
    /// activates). Default 1024.
    pub trace_capacity: usize,
    /// Traces that decay below this are dropped, in (0, 1). Default 1e-4.
    pub trace_cutoff: f64,
}

impl Default for QLambdaParams {
    fn default() -> Self {
        QLambdaParams {
            alpha: 0.1,
            alpha_decay: 1.0,
            alpha_schedule: AlphaSchedule::Global,
            gamma: 0.9,
            lambda: 0.8,
            epsilon: 0.1,
            trace_capacity: 1024,
            trace_cutoff: 1e-4,
        }
    }
}

impl QLambdaParams {
    /// Checks every range, for a value function that activates up to `active_rows` rows.
    pub fn validate(&self, active_rows: usize) -> Result<(), BuildError> {
        check_open_closed("alpha", self.alpha)?;
        check_open_closed("alpha_decay", self.alpha_decay)?;
        check_unit("gamma", self.gamma)?;
        check_unit("lambda", self.lambda)?;
        check_unit("epsilon", self.epsilon)?;
        if !(self.trace_cutoff > 0.0 && self.trace_cutoff < 1.0) {
            return Err(BuildError::OutOfRange {
                name: "trace_cutoff",
                value: self.trace_cutoff,
                range: "(0, 1)",
            });
        }
        if self.trace_capacity < active_rows.max(1) {
            return Err(BuildError::TraceCapacity {
                found: self.trace_capacity,
                needed: active_rows.max(1),
            });
        }
        Ok(())
    }
}

/// Hyperparameters of minimax-Q. Defaults are Littman's (1994) soccer experiment: α starts
/// at 1 and is multiplied by `alpha_decay = 10^(log10(0.01) / 10^6) ≈ 0.9999954` after
/// every update, so it reaches 0.01 after a million updates; γ = 0.9; ε = 0.2. (Littman also
/// initialised `Q` to 1; pass that to the value function's constructor to reproduce it.)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MinimaxQParams {
    /// Initial learning rate α, in (0, 1]. Default 1.
    pub alpha: f64,
    /// Factor α is multiplied by after every update, in (0, 1]. Default 0.9999954.
    pub alpha_decay: f64,
    /// One α for all weights, or each weight's own. Default [`AlphaSchedule::Global`]
    /// (Littman's).
    pub alpha_schedule: AlphaSchedule,
    /// Discount γ, in [0, 1]. Default 0.9.
    pub gamma: f64,
    /// Exploration: probability of a uniformly random action instead of a sample of π(s),
    /// in [0, 1]. Default 0.2.
    pub epsilon: f64,
}

impl Default for MinimaxQParams {
    fn default() -> Self {
        MinimaxQParams {
            alpha: 1.0,
            alpha_decay: 0.999_995_4,
            alpha_schedule: AlphaSchedule::Global,
            gamma: 0.9,
            epsilon: 0.2,
        }
    }
}

impl MinimaxQParams {
    /// The decay that takes α from `from` to `to` in `updates` updates:
    /// `(to / from)^(1 / updates)`. (Uses `powf`, so only the parameter, not the learning,
    /// depends on the platform's `libm`; store the result to pin it.)
    pub fn decay_over(from: f64, to: f64, updates: u64) -> f64 {
        (to / from).powf(1.0 / updates as f64)
    }

    /// Checks every range.
    pub fn validate(&self) -> Result<(), BuildError> {
        check_open_closed("alpha", self.alpha)?;
        check_open_closed("alpha_decay", self.alpha_decay)?;
        check_unit("gamma", self.gamma)?;
        check_unit("epsilon", self.epsilon)
    }
}

fn check_unit(name: &'static str, value: f64) -> Result<(), BuildError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(BuildError::OutOfRange {
            name,
            value,
            range: "[0, 1]",
        })
    }
}

fn check_open_closed(name: &'static str, value: f64) -> Result<(), BuildError> {
    if value > 0.0 && value <= 1.0 {
        Ok(())
    } else {
        Err(BuildError::OutOfRange {
            name,
            value,
            range: "(0, 1]",
        })
    }
}

/// Why a learner cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// A hyperparameter is outside its range (NaN is outside every range).
    #[error("{name} = {value} is outside {range}")]
    OutOfRange {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        range: &'static str,
    },
    /// The trace list cannot hold the entries one step traces.
    #[error("trace_capacity = {found} cannot hold the {needed} entries one step traces")]
    TraceCapacity {
        /// `trace_capacity`.
        found: usize,
        /// Rows one input activates.
        needed: usize,
    },
    /// Watkins Q(λ) was given a value function of `Q(s, a, o)`.
    #[error(
        "Watkins Q(lambda) learns Q(s, a): its value function must have 1 opponent action, not {0}"
    )]
    OpponentActions(usize),
    /// The value function could not be built.
    #[error(transparent)]
    Shape(#[from] ShapeError),
}

/// The index of the largest of `values` and that value; ties are broken uniformly at random
/// (a draw from `rng` only when there is a tie). NaNs are never chosen unless all are NaN.
/// Also returns how many values tied for the largest.
pub(crate) fn argmax(values: impl Iterator<Item = f64>, rng: &mut Rng) -> (usize, f64, usize) {
    let mut best = (0, f64::NEG_INFINITY);
    let mut ties = 0;
    for (i, v) in values.enumerate() {
        if v > best.1 {
            best = (i, v);
            ties = 1;
        } else if v == best.1 {
            ties += 1;
            if rng.below(ties) == 0 {
                best.0 = i;
            }
        }
    }
    (best.0, best.1, ties)
}

/// Greedy choices a learner made, and how many of them a tie decided: two or more actions
/// with the same best value (Zero-Sum Q(λ): worst case; Q(λ): value), or for minimax-Q two
/// or more actions sharing the largest probability of the mixed policy (an untrained state
/// is played uniformly).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GreedyChoices {
    /// Greedy choices ([`Learner::greedy_action`], also when [`Learner::act`] does not
    /// explore).
    pub greedy: u64,
    /// Of those, the ones a tie decided (broken at random).
    pub tied: u64,
}

impl GreedyChoices {
    /// Counts one choice.
    pub(crate) fn count(&mut self, tied: bool) {
        self.greedy += 1;
        self.tied += u64::from(tied);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn algorithm_names_parse() {
        for a in Algorithm::ALL {
            assert_eq!(a.name().parse::<Algorithm>(), Ok(a));
        }
        assert!("sarsa".parse::<Algorithm>().is_err());
    }

    #[test]
    fn policy_files_spell_an_algorithm_by_its_policy_name() {
        for a in Algorithm::ALL {
            let json = serde_json::to_string(&a).unwrap();
            assert_eq!(json, format!("\"{}\"", a.policy_name()));
            assert_eq!(serde_json::from_str::<Algorithm>(&json).unwrap(), a);
        }
        assert_eq!(
            "x".parse::<Algorithm>().unwrap_err().to_string(),
            "unknown algorithm `x`: expected zsq, qlambda or minimaxq"
        );
    }

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        assert_eq!(QLambdaParams::default().validate(32), Ok(()));
        assert_eq!(MinimaxQParams::default().validate(), Ok(()));
        let p = QLambdaParams {
            lambda: 1.5,
            ..QLambdaParams::default()
        };
        let err = p.validate(1).unwrap_err();
        assert_eq!(err.to_string(), "lambda = 1.5 is outside [0, 1]");
        let p = QLambdaParams {
            alpha: f64::NAN,
            ..QLambdaParams::default()
        };
        assert!(matches!(
            p.validate(1),
            Err(BuildError::OutOfRange { name: "alpha", .. })
        ));
        let p = QLambdaParams {
            trace_capacity: 4,
            ..QLambdaParams::default()
        };
        assert!(matches!(
            p.validate(8),
            Err(BuildError::TraceCapacity {
                found: 4,
                needed: 8
            })
        ));
        let p = MinimaxQParams {
            alpha_decay: 0.0,
            ..MinimaxQParams::default()
        };
        assert!(p.validate().is_err());
    }

    #[test]
    fn littmans_decay_reaches_a_hundredth_after_a_million_updates() {
        let d = MinimaxQParams::default().alpha_decay;
        let after = d.powi(1_000_000);
        assert!((after - 0.01).abs() < 0.0002, "{after}");
        let computed = MinimaxQParams::decay_over(1.0, 0.01, 1_000_000);
        assert!((computed - d).abs() < 1e-7);
    }

    #[test]
    fn params_deserialise_strictly_with_defaults() {
        let p: QLambdaParams = serde_json::from_str(r#"{"alpha":0.5}"#).unwrap();
        assert_eq!(p.alpha, 0.5);
        assert_eq!(p.gamma, 0.9);
        let err = serde_json::from_str::<QLambdaParams>(r#"{"lamda":0.5}"#).unwrap_err();
        assert!(err.to_string().contains("lamda"), "{err}");
    }

    #[test]
    fn argmax_breaks_ties_at_random_and_skips_nan() {
        let mut rng = Rng::seed_from(2);
        let mut counts = [0; 3];
        for _ in 0..3000 {
            counts[argmax([1.0, 0.0, 1.0].into_iter(), &mut rng).0] += 1;
        }
        assert_eq!(counts[1], 0);
        assert!(counts[0] > 1300 && counts[2] > 1300, "{counts:?}");
        assert_eq!(argmax([f64::NAN, 2.0].into_iter(), &mut rng), (1, 2.0, 1));
        assert_eq!(argmax([3.0, 3.0, 1.0].into_iter(), &mut rng).2, 2);
    }
}
