//! Learners on single-state repeated matrix games, trained with `train`.
//!
//! minimax-Q must find the mixed equilibrium; the tolerances are stated next to each
//! assertion, and the achieved errors are printed (`--nocapture`) for the record.

use learning::{
    train, Adversary, Learner, MarkovGame, MatrixGame, MinimaxQ, MinimaxQParams, QLambdaParams,
    Rng, TrainConfig, UniformOpponent, WatkinsQLambda, ZeroSumQLambda,
};

/// Updates per run: α decays from 1 to 0.01 over them (Littman's schedule, compressed).
const STEPS: u64 = 200_000;

/// Tolerance on each probability of π.
const PROBABILITY_TOLERANCE: f64 = 0.05;

/// Tolerance on V for a game of value 0 (V = v / (1 - γ) in a repeated game).
const VALUE_TOLERANCE: f64 = 0.05;

fn minimax_params() -> MinimaxQParams {
    MinimaxQParams {
        alpha: 1.0,
        alpha_decay: MinimaxQParams::decay_over(1.0, 0.01, STEPS),
        gamma: 0.9,
        epsilon: 0.2,
        ..MinimaxQParams::default()
    }
}

/// minimax-Q against a uniformly random opponent.
fn minimax_against_uniform(mut game: MatrixGame, seed: u64) -> MinimaxQ {
    let (rows, cols) = (game.n_actions(), game.n_opponent_actions());
    let mut learner = MinimaxQ::tabular(1, rows, cols, minimax_params()).unwrap();
    let mut opponent = UniformOpponent { n_actions: cols };
    let config = TrainConfig {
        episodes: STEPS / 100,
        max_steps: 100,
    };
    let report = train(
        &mut learner,
        &mut game,
        &mut opponent,
        config,
        &mut Rng::seed_from(seed),
    )
    .unwrap();
    assert_eq!(report.steps, STEPS);
    assert_eq!(report.terminated, 0, "a repeated game never terminates");
    learner
}

/// The largest deviation of `pi` from `target`.
fn max_error(pi: &[f64], target: &[f64]) -> f64 {
    pi.iter()
        .zip(target)
        .map(|(p, t)| (p - t).abs())
        .fold(0.0, f64::max)
}

#[test]
fn minimax_q_plays_matching_pennies_at_the_equilibrium() {
    for seed in [1, 2, 3] {
        let mut l = minimax_against_uniform(MatrixGame::matching_pennies(), seed);
        let pi = l.policy(&0).to_vec();
        let v = l.state_value(&0);
        let err = max_error(&pi, &[0.5, 0.5]);
        println!(
            "matching pennies, seed {seed}: pi = {pi:?}, |pi - 1/2| <= {err:.1e}, V = {v:.2e}"
        );
        assert!(err <= PROBABILITY_TOLERANCE, "pi = {pi:?}");
        assert!(v.abs() <= VALUE_TOLERANCE, "V = {v}");
    }
}

#[test]
fn minimax_q_plays_rock_paper_scissors_at_the_equilibrium() {
    for seed in [1, 2, 3] {
        let mut l = minimax_against_uniform(MatrixGame::rock_paper_scissors(), seed);
        let pi = l.policy(&0).to_vec();
        let v = l.state_value(&0);
        let err = max_error(&pi, &[1.0 / 3.0; 3]);
        println!(
            "rock-paper-scissors, seed {seed}: pi = {pi:?}, |pi - 1/3| <= {err:.1e}, V = {v:.2e}"
        );
        assert!(err <= PROBABILITY_TOLERANCE, "pi = {pi:?}");
        assert!(v.abs() <= VALUE_TOLERANCE, "V = {v}");
    }
}

#[test]
fn minimax_q_finds_a_non_uniform_mixed_equilibrium() {
    // [[2, 0], [0, 1]]: pi = (1/3, 2/3), game value 2/3, so in the repeated game with
    // gamma 0.9 V = (2/3) / (1 - 0.9) = 20/3. Tolerance on V: 1% of it.
    let game = MatrixGame::repeated(2, 2, vec![2.0, 0.0, 0.0, 1.0]);
    let mut l = minimax_against_uniform(game, 4);
    let pi = l.policy(&0).to_vec();
    let v = l.state_value(&0);
    let err = max_error(&pi, &[1.0 / 3.0, 2.0 / 3.0]);
    println!("[[2, 0], [0, 1]]: pi = {pi:?}, error {err:.1e}, V = {v:.2e} (20/3 = 6.6667)");
    assert!(err <= PROBABILITY_TOLERANCE, "pi = {pi:?}");
    assert!((v - 20.0 / 3.0).abs() <= 20.0 / 300.0, "V = {v}");
}

#[test]
fn minimax_q_in_self_play_reaches_the_equilibrium_on_both_sides() {
    let mut game = MatrixGame::rock_paper_scissors();
    let mut first = MinimaxQ::tabular(1, 3, 3, minimax_params()).unwrap();
    let mut second = Adversary(MinimaxQ::tabular(1, 3, 3, minimax_params()).unwrap());
    let config = TrainConfig {
        episodes: STEPS / 100,
        max_steps: 100,
    };
    train(
        &mut first,
        &mut game,
        &mut second,
        config,
        &mut Rng::seed_from(5),
    )
    .unwrap();
    for (who, l) in [("first", &mut first), ("second", &mut second.0)] {
        let pi = l.policy(&0).to_vec();
        let v = l.state_value(&0);
        let err = max_error(&pi, &[1.0 / 3.0; 3]);
        println!("self-play rock-paper-scissors, {who}: pi = {pi:?}, error {err:.1e}, V = {v:.2e}");
        assert!(err <= PROBABILITY_TOLERANCE, "{who}: pi = {pi:?}");
        assert!(v.abs() <= VALUE_TOLERANCE, "{who}: V = {v}");
    }
}

/// A one-shot game where the three rules disagree, against a uniformly random opponent:
/// `[[6, -3], [1, 1]]`. Row 0 is better on average (1.5 against 1): Watkins Q(λ), which
/// ignores the opponent, prefers it. Row 1 is better in the worst case (1 against -3): the
/// max-min of Zero-Sum Q(λ) and the saddle point of minimax-Q (value 1) choose it.
#[test]
fn opponent_aware_rules_choose_the_worst_case_action() {
    let game = || MatrixGame::repeated(2, 2, vec![6.0, -3.0, 1.0, 1.0]).one_shot();
    let config = TrainConfig {
        episodes: 5_000,
        max_steps: 1,
    };
    let q_params = QLambdaParams {
        alpha: 0.05,
        epsilon: 0.3,
        ..QLambdaParams::default()
    };
    let mut rng = Rng::seed_from(6);

    let mut zs = ZeroSumQLambda::tabular(1, 2, 2, q_params).unwrap();
    let report = train(
        &mut zs,
        &mut game(),
        &mut UniformOpponent { n_actions: 2 },
        config,
        &mut rng,
    )
    .unwrap();
    assert_eq!(report.terminated, 5_000);
    assert!((zs.max_min(&0) - 1.0).abs() < 0.05, "{}", zs.max_min(&0));
    assert_eq!(zs.greedy_action(&0, &mut rng), 1);

    let mut w = WatkinsQLambda::tabular(1, 2, q_params).unwrap();
    train(
        &mut w,
        &mut game(),
        &mut UniformOpponent { n_actions: 2 },
        config,
        &mut rng,
    )
    .unwrap();
    assert_eq!(w.greedy_action(&0, &mut rng), 0);
    assert!((w.values().get(0, 0, 0) - 1.5).abs() < 0.5);

    let mut m = MinimaxQ::tabular(
        1,
        2,
        2,
        MinimaxQParams {
            alpha_decay: MinimaxQParams::decay_over(1.0, 0.01, 5_000),
            ..MinimaxQParams::default()
        },
    )
    .unwrap();
    train(
        &mut m,
        &mut game(),
        &mut UniformOpponent { n_actions: 2 },
        config,
        &mut rng,
    )
    .unwrap();
    let pi = m.policy(&0).to_vec();
    assert!(pi[1] > 0.99, "pi = {pi:?}");
    assert!((m.state_value(&0) - 1.0).abs() < 0.05);
}

#[test]
fn train_refuses_a_learner_of_another_game() {
    let mut l = MinimaxQ::tabular(1, 3, 3, minimax_params()).unwrap();
    let err = train(
        &mut l,
        &mut MatrixGame::matching_pennies(),
        &mut UniformOpponent { n_actions: 2 },
        TrainConfig {
            episodes: 1,
            max_steps: 1,
        },
        &mut Rng::seed_from(0),
    )
    .unwrap_err();
    assert_eq!(err.to_string(), "the learner has 3 actions, the game 2");
}
