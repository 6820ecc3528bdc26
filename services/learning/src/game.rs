//! Finite two-player Markov games, opponents, and the loop that trains a learner on them.
//!
//! A game is driven from outside: [`train`] asks the learner and the opponent for their
//! actions and the game for the outcome. An environment that runs on its own (a simulator,
//! a real match) does not implement [`MarkovGame`] at all; it calls
//! [`Learner::act`] and [`Learner::update`] directly.

use crate::learner::{Learner, Transition};
use crate::rng::Rng;

/// What one step of a game produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Reward to the first player (the opponent receives its negation in a zero-sum game).
    pub reward: f64,
    /// The next state.
    pub next_state: usize,
    /// Whether the episode ended.
    pub terminal: bool,
}

/// A finite two-player Markov game: states `0..n_states`, the first player's actions
/// `0..n_actions`, the opponent's `0..n_opponent_actions`, chosen simultaneously.
pub trait MarkovGame {
    /// States.
    fn n_states(&self) -> usize;
    /// The first player's actions.
    fn n_actions(&self) -> usize;
    /// The opponent's actions.
    fn n_opponent_actions(&self) -> usize;
    /// Starts an episode and returns its first state.
    fn reset(&mut self, rng: &mut Rng) -> usize;
    /// Plays `a` against `o` in `state`.
    fn step(&mut self, state: usize, a: usize, o: usize, rng: &mut Rng) -> Step;
}

/// The other player in [`train`].
pub trait Opponent {
    /// Its action in `state`.
    fn act(&mut self, state: usize, rng: &mut Rng) -> usize;
    /// Sees the step just played (from the first player's side). Default: nothing.
    fn observe(&mut self, _transition: &Transition<'_, usize>) {}
    /// An episode starts. Default: nothing.
    fn start_episode(&mut self) {}
}

/// An opponent that plays uniformly at random.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UniformOpponent {
    /// Its actions.
    pub n_actions: usize,
}

impl Opponent for UniformOpponent {
    fn act(&mut self, _state: usize, rng: &mut Rng) -> usize {
        rng.below(self.n_actions)
    }
}

/// An opponent given by a function of the state.
#[derive(Debug, Clone, Copy)]
pub struct FnOpponent<F>(pub F);

impl<F: FnMut(usize, &mut Rng) -> usize> Opponent for FnOpponent<F> {
    fn act(&mut self, state: usize, rng: &mut Rng) -> usize {
        (self.0)(state, rng)
    }
}

/// A learner playing the opponent's side of a zero-sum game (self-play): it chooses the
/// opponent's action and learns from each step with the roles swapped and the reward negated.
#[derive(Debug, Clone)]
pub struct Adversary<L>(pub L);

impl<L: Learner<State = usize>> Opponent for Adversary<L> {
    fn act(&mut self, state: usize, rng: &mut Rng) -> usize {
        self.0.act(&state, rng)
    }

    fn observe(&mut self, t: &Transition<'_, usize>) {
        self.0.update(&Transition {
            state: t.state,
            action: t.opponent_action,
            opponent_action: t.action,
            reward: -t.reward,
            next_state: t.next_state,
            terminal: t.terminal,
        });
    }

    fn start_episode(&mut self) {
        self.0.start_episode();
    }
}

/// A matrix game as a one-state Markov game: every step pays `payoff[a * cols + o]`.
///
/// Repeated (never terminal: episodes end at [`TrainConfig::max_steps`], and values are
/// discounted sums) or one-shot (every step terminal: values are the payoffs themselves).
#[derive(Debug, Clone, PartialEq)]
pub struct MatrixGame {
    rows: usize,
    cols: usize,
    payoff: Vec<f64>,
    one_shot: bool,
}

impl MatrixGame {
    /// The repeated game with payoffs `payoff`, `rows x cols`, row-major.
    ///
    /// # Panics
    /// If `payoff.len() != rows * cols` or a dimension is 0.
    pub fn repeated(rows: usize, cols: usize, payoff: Vec<f64>) -> MatrixGame {
        assert!(rows > 0 && cols > 0, "a matrix game needs actions");
        assert_eq!(payoff.len(), rows * cols, "payoff is not {rows} x {cols}");
        MatrixGame {
            rows,
            cols,
            payoff,
            one_shot: false,
        }
    }

    /// The same game, with every step terminal.
    pub fn one_shot(self) -> MatrixGame {
        MatrixGame {
            one_shot: true,
            ..self
        }
    }

    /// Matching pennies: +1 if the two coins match, -1 otherwise. Value 0, equilibrium
    /// (1/2, 1/2).
    pub fn matching_pennies() -> MatrixGame {
        MatrixGame::repeated(2, 2, vec![1.0, -1.0, -1.0, 1.0])
    }

    /// Rock-paper-scissors (0 rock, 1 paper, 2 scissors): +1 win, -1 loss, 0 draw. Value 0,
    /// equilibrium (1/3, 1/3, 1/3).
    pub fn rock_paper_scissors() -> MatrixGame {
        MatrixGame::repeated(3, 3, vec![0.0, -1.0, 1.0, 1.0, 0.0, -1.0, -1.0, 1.0, 0.0])
    }

    /// The payoff of `a` against `o`.
    pub fn payoff(&self, a: usize, o: usize) -> f64 {
        self.payoff[a * self.cols + o]
    }

    /// All payoffs, row-major.
    pub fn payoffs(&self) -> &[f64] {
        &self.payoff
    }
}

impl MarkovGame for MatrixGame {
    fn n_states(&self) -> usize {
        1
    }

    fn n_actions(&self) -> usize {
        self.rows
    }

    fn n_opponent_actions(&self) -> usize {
        self.cols
    }

    fn reset(&mut self, _rng: &mut Rng) -> usize {
        0
    }

    fn step(&mut self, _state: usize, a: usize, o: usize, _rng: &mut Rng) -> Step {
        Step {
            reward: self.payoff(a, o),
            next_state: 0,
            terminal: self.one_shot,
        }
    }
}

/// How long [`train`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrainConfig {
    /// Episodes to play.
    pub episodes: u64,
    /// Steps after which an episode is cut if it has not ended.
    pub max_steps: u64,
}

/// What [`train`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainReport {
    /// Episodes played.
    pub episodes: u64,
    /// Steps played, in all.
    pub steps: u64,
    /// Episodes that ended in a terminal state (the others were cut at `max_steps`).
    pub terminated: u64,
    /// Sum of the learner's rewards.
    pub total_reward: f64,
}

/// Why [`train`] cannot start.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TrainError {
    /// The learner and the game disagree on a number of actions.
    #[error("the learner has {learner} {what}, the game {game}")]
    Actions {
        /// `actions` or `opponent actions`.
        what: &'static str,
        /// The learner's.
        learner: usize,
        /// The game's.
        game: usize,
    },
}

/// Trains `learner`, as the first player, against `opponent` on `game`.
///
/// Each episode: both are told an episode starts, the game resets, then
/// learner acts, opponent acts, the game steps, the learner then the opponent observe the
/// transition — until a terminal step or `max_steps`. All randomness comes from `rng`, so a
/// seed fixes the whole run.
pub fn train<L, G, P>(
    learner: &mut L,
    game: &mut G,
    opponent: &mut P,
    config: TrainConfig,
    rng: &mut Rng,
) -> Result<TrainReport, TrainError>
where
    L: Learner<State = usize>,
    G: MarkovGame,
    P: Opponent,
{
    if learner.n_actions() != game.n_actions() {
        return Err(TrainError::Actions {
            what: "actions",
            learner: learner.n_actions(),
            game: game.n_actions(),
        });
    }
    if learner.models_opponent() && learner.n_opponent_actions() != game.n_opponent_actions() {
        return Err(TrainError::Actions {
            what: "opponent actions",
            learner: learner.n_opponent_actions(),
            game: game.n_opponent_actions(),
        });
    }
    let mut report = TrainReport {
        episodes: 0,
        steps: 0,
        terminated: 0,
        total_reward: 0.0,
    };
    for _ in 0..config.episodes {
        learner.start_episode();
        opponent.start_episode();
        let mut s = game.reset(rng);
        for _ in 0..config.max_steps {
            let a = learner.act(&s, rng);
            let o = opponent.act(s, rng);
            let step = game.step(s, a, o, rng);
            let t = Transition {
                state: &s,
                action: a,
                opponent_action: o,
                reward: step.reward,
                next_state: &step.next_state,
                terminal: step.terminal,
            };
            learner.update(&t);
            opponent.observe(&t);
            report.steps += 1;
            report.total_reward += step.reward;
            if step.terminal {
                report.terminated += 1;
                break;
            }
            s = step.next_state;
        }
        report.episodes += 1;
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{QLambdaParams, ZeroSumQLambda};

    #[test]
    fn an_adversary_learns_with_roles_swapped_and_the_reward_negated() {
        // The first player has 2 actions, the adversary 3.
        let p = QLambdaParams {
            alpha: 0.5,
            ..QLambdaParams::default()
        };
        let mut adversary = Adversary(ZeroSumQLambda::tabular(1, 3, 2, p).unwrap());
        adversary.observe(&Transition {
            state: &0,
            action: 1,
            opponent_action: 2,
            reward: 4.0,
            next_state: &0,
            terminal: true,
        });
        // Its own action 2 against the first player's 1, reward -4: Q = 0.5 * -4.
        assert_eq!(adversary.0.values().get(0, 2, 1), -2.0);
    }

    #[test]
    fn a_one_shot_matrix_game_ends_every_step() {
        let mut g = MatrixGame::matching_pennies().one_shot();
        let mut rng = Rng::seed_from(0);
        let s = g.reset(&mut rng);
        assert_eq!(
            g.step(s, 0, 1, &mut rng),
            Step {
                reward: -1.0,
                next_state: 0,
                terminal: true
            }
        );
        let mut repeated = MatrixGame::rock_paper_scissors();
        assert!(!repeated.step(0, 1, 0, &mut rng).terminal);
        assert_eq!(repeated.payoff(1, 0), 1.0, "paper beats rock");
    }
}
