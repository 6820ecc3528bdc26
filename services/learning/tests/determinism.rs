//! Same seed, same tables: every learner trained twice from one seed ends bit for bit
//! identical, and a different seed gives a different table (so the seed is really used).

mod common;

use common::{bits, Corridor};
use learning::{
    train, Adversary, Cmac, CmacDimension, CmacShape, Learner, MinimaxQ, MinimaxQParams,
    QLambdaParams, Rng, TrainConfig, UniformOpponent, ValueFunction, WatkinsQLambda,
    ZeroSumQLambda,
};

const CONFIG: TrainConfig = TrainConfig {
    episodes: 300,
    max_steps: 50,
};

fn q_params() -> QLambdaParams {
    QLambdaParams {
        alpha: 0.2,
        epsilon: 0.2,
        ..QLambdaParams::default()
    }
}

fn minimax_params() -> MinimaxQParams {
    MinimaxQParams {
        alpha_decay: 0.999,
        ..MinimaxQParams::default()
    }
}

fn zero_sum(seed: u64) -> Vec<u64> {
    let mut l = ZeroSumQLambda::tabular(8, 3, 3, q_params()).unwrap();
    let mut opponent = UniformOpponent { n_actions: 3 };
    let mut rng = Rng::seed_from(seed);
    train(&mut l, &mut Corridor, &mut opponent, CONFIG, &mut rng).unwrap();
    bits(l.values().weights())
}

fn watkins(seed: u64) -> Vec<u64> {
    let mut l = WatkinsQLambda::tabular(8, 3, q_params()).unwrap();
    let mut opponent = UniformOpponent { n_actions: 3 };
    let mut rng = Rng::seed_from(seed);
    train(&mut l, &mut Corridor, &mut opponent, CONFIG, &mut rng).unwrap();
    bits(l.values().weights())
}

/// minimax-Q in self-play: both tables.
fn minimax(seed: u64) -> (Vec<u64>, Vec<u64>) {
    let mut l = MinimaxQ::tabular(8, 3, 3, minimax_params()).unwrap();
    let mut opponent = Adversary(MinimaxQ::tabular(8, 3, 3, minimax_params()).unwrap());
    let mut rng = Rng::seed_from(seed);
    train(&mut l, &mut Corridor, &mut opponent, CONFIG, &mut rng).unwrap();
    (
        bits(l.values().weights()),
        bits(opponent.0.values().weights()),
    )
}

/// A CMAC learner driven from outside, as an environment that is not a `MarkovGame` would
/// drive it: a point in the unit square drifts by the two players' actions.
fn zero_sum_cmac(seed: u64) -> Vec<u64> {
    let shape = CmacShape {
        dimensions: vec![
            CmacDimension {
                lower: 0.0,
                upper: 1.0,
                tiles: 6,
            };
            2
        ],
        n_tilings: 8,
        hash_size: Some(512),
    };
    let cmac = Cmac::new(shape, 4, 2, 0.0).unwrap();
    let mut l = ZeroSumQLambda::new(cmac, q_params()).unwrap();
    let mut rng = Rng::seed_from(seed);
    let mut x = [0.5, 0.5];
    for _ in 0..5_000 {
        let a = l.act(&x, &mut rng);
        let o = rng.below(2);
        let mut next = x;
        next[a / 2] += if a % 2 == 0 { 0.05 } else { -0.05 };
        next[1] += if o == 0 { 0.02 } else { -0.02 } + 0.01 * (rng.next_f64() - 0.5);
        let terminal = next.iter().any(|c| !(0.0..=1.0).contains(c));
        let reward = if terminal { next[0] - next[1] } else { 0.0 };
        l.observe(&x, a, o, reward, &next, terminal);
        x = if terminal { [0.5, 0.5] } else { next };
    }
    bits(l.values().weights())
}

#[test]
fn zero_sum_q_lambda_is_deterministic() {
    assert_eq!(zero_sum(7), zero_sum(7));
    assert_ne!(zero_sum(7), zero_sum(8));
}

#[test]
fn watkins_q_lambda_is_deterministic() {
    assert_eq!(watkins(7), watkins(7));
    assert_ne!(watkins(7), watkins(8));
}

#[test]
fn minimax_q_is_deterministic() {
    assert_eq!(minimax(7), minimax(7));
    assert_ne!(minimax(7), minimax(8));
}

#[test]
fn a_cmac_learner_is_deterministic() {
    assert_eq!(zero_sum_cmac(7), zero_sum_cmac(7));
    assert_ne!(zero_sum_cmac(7), zero_sum_cmac(8));
}

#[test]
fn training_learns_to_walk_right_in_the_corridor() {
    // A sanity check that the deterministic runs are learning runs. Against a random
    // opponent, moving right (action 2) is greedy for Watkins Q(lambda) in every inner cell.
    // Zero-Sum Q(lambda) plans against an opponent that always pushes left, under which
    // every inner cell is worth nearly 0 whatever one does, except next to the losing end:
    // there, only moving right avoids being pushed out.
    let mut l = ZeroSumQLambda::tabular(8, 3, 3, q_params()).unwrap();
    let mut w = WatkinsQLambda::tabular(8, 3, q_params()).unwrap();
    let mut rng = Rng::seed_from(3);
    let config = TrainConfig {
        episodes: 3_000,
        max_steps: 50,
    };
    train(
        &mut l,
        &mut Corridor,
        &mut UniformOpponent { n_actions: 3 },
        config,
        &mut rng,
    )
    .unwrap();
    train(
        &mut w,
        &mut Corridor,
        &mut UniformOpponent { n_actions: 3 },
        config,
        &mut rng,
    )
    .unwrap();
    for s in 1..7 {
        assert_eq!(
            w.greedy_action(&s, &mut rng),
            2,
            "Watkins Q(lambda), state {s}"
        );
    }
    assert_eq!(
        l.greedy_action(&1, &mut rng),
        2,
        "Zero-Sum Q(lambda), state 1"
    );
}
