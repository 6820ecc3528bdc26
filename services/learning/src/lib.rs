//! Reinforcement learners for finite two-player zero-sum Markov games.
//!
//! This crate owns the learning rules and nothing else. It **must never know soccer**: no
//! field, robot, role or formation appears here, and it depends on no crate of the
//! workspace. A state is an index (or a vector of numbers for a tile coder), an action is
//! an index, a reward is a number; what they mean is the caller's business, named only by
//! the opaque `encoding` id stored in saved policies.
//!
//! What it owns:
//! * **Games** ([`game`]): the [`MarkovGame`] trait (states, own and opponent actions,
//!   `reset`, `step`), textbook [`MatrixGame`]s, opponents, and [`train`], which plays a
//!   learner against an opponent for a number of episodes. An environment driven from
//!   outside skips all of that and calls [`Learner::act`] and [`Learner::update`] (or
//!   [`Learner::observe`]) itself.
//! * **Value functions** behind the [`ValueFunction`] trait: the table [`Tabular`] for
//!   `Q(s, a, o)` (or `Q(s, a)` with one opponent action) and the tile coder [`Cmac`] over a
//!   continuous input vector, with its resolution documented in [`cmac`].
//! * **Learners**, all implementing [`Learner`], generic over the value function:
//!   * [`ZeroSumQLambda`]: the paper's Zero-Sum Q(λ) (Hwang et al., Fig. 5), target
//!     `r + γ max_a' min_o' Q(s', a', o')`, replacing traces, no cut on exploration;
//!   * [`WatkinsQLambda`]: Watkins's Q(λ) on `Q(s, a)`, replacing traces cut after
//!     exploratory actions;
//!   * [`MinimaxQ`]: Littman's minimax-Q, `V(s)` the value of the matrix game `Q(s, ·, ·)`
//!     solved as a linear program ([`lp`]) at every use.
//! * **The opponent actions of the `min`** ([`observed`]): over all of them, as published,
//!   or only over those observed in the state ([`MinOver`]), the remedy for a `min` that
//!   otherwise meets unvisited entries; the per-weight [`Visits`] it is decided by, and the
//!   [`Coverage`] report made from them.
//! * **Persistence** ([`policy`]): a versioned JSON policy file with a checksum, refused on
//!   load unless algorithm, encoding, layout and dimensions match what the caller expects.
//! * **Randomness** ([`Rng`]): a seeded xoshiro256**; identical seeds give identical tables
//!   on every platform (only `+ - * /` on `f64`, no transcendental functions, in learning).
//!
//! The modules' docs say which points the paper leaves open and what was chosen.
//!
//! # Example: an environment driven from outside
//!
//! ```
//! use learning::{Learner, QLambdaParams, Rng, ZeroSumQLambda};
//!
//! // 4 states, 3 own actions, 2 opponent actions.
//! let mut learner = ZeroSumQLambda::tabular(4, 3, 2, QLambdaParams::default())?;
//! let mut rng = Rng::seed_from(7);
//! let s = 0;
//! let a = learner.act(&s, &mut rng);
//! // ... the world plays `a`; the opponent is seen to take action 1, the reward is 0.5
//! // and the world is now in state 2 ...
//! learner.observe(&s, a, 1, 0.5, &2, false);
//! // Saved with the caller's id of its state encoding; loading checks it.
//! let policy = learner.to_policy("my-encoding-v1");
//! let mut other = ZeroSumQLambda::tabular(4, 3, 2, QLambdaParams::default())?;
//! other.apply_policy(&policy, "my-encoding-v1")?;
//! assert!(other.apply_policy(&policy, "another-encoding").is_err());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! **No allocation while learning.** `act` and `update` allocate nothing: feature lists are
//! fixed arrays ([`Features`]), the LP of minimax-Q is preallocated for the game's size, and
//! eligibility traces are a bounded list of the recently visited weights, preallocated to
//! [`QLambdaParams::trace_capacity`] entries. A trace that decays below
//! [`QLambdaParams::trace_cutoff`] is dropped, and a full list drops its oldest (smallest)
//! trace, so "for all s, a, o" costs the number of live traces, not the table size.

pub mod cmac;
pub mod coverage;
pub mod game;
pub mod learner;
pub mod lp;
pub mod minimax;
pub mod observed;
pub mod policy;
pub mod rng;
pub mod tabular;
mod traces;
pub mod value;
pub mod watkins;
pub mod zero_sum;

pub use cmac::{Cmac, CmacDimension, CmacShape};
pub use coverage::{Coverage, Distribution};
pub use game::{
    train, Adversary, FnOpponent, MarkovGame, MatrixGame, Opponent, Step, TrainConfig, TrainError,
    TrainReport, UniformOpponent,
};
pub use learner::{
    Algorithm, AlphaSchedule, BuildError, GreedyChoices, Learner, MinimaxQParams, QLambdaParams,
    Transition, UnknownAlgorithm, UnknownAlphaSchedule,
};
pub use lp::{solve_matrix_game, LpError, MatrixGameSolution, MatrixGameSolver, Simplex};
pub use minimax::MinimaxQ;
pub use observed::{MinOver, UnknownMinOver, Visits};
pub use policy::{Policy, PolicyError, PolicyFileError, PolicySpec, FORMAT_VERSION};
pub use rng::Rng;
pub use tabular::Tabular;
pub use value::{Features, Layout, ShapeError, ValueFunction, MAX_ACTIVE_ROWS};
pub use watkins::WatkinsQLambda;
pub use zero_sum::ZeroSumQLambda;
