//! The learners on a CMAC over a continuous input: what is learnt at one input carries to
//! its neighbours, and the learnt policy follows the input.

use learning::{
    Cmac, CmacDimension, CmacShape, Learner, MinimaxQ, MinimaxQParams, QLambdaParams, Rng,
    WatkinsQLambda, ZeroSumQLambda,
};

/// One input in [0, 1], 10 tiles, 8 tilings (resolution 1/80).
fn cmac(n_opponent_actions: usize) -> Cmac {
    let shape = CmacShape {
        dimensions: vec![CmacDimension {
            lower: 0.0,
            upper: 1.0,
            tiles: 10,
        }],
        n_tilings: 8,
        hash_size: None,
    };
    Cmac::new(shape, 2, n_opponent_actions, 0.0).unwrap()
}

/// A one-shot contextual game: +1 if the learner's action is 1 exactly when x > 1/2, else
/// -1, whatever the (random) opponent does.
fn play<L: Learner<State = [f64]>>(learner: &mut L, rng: &mut Rng, episodes: usize) {
    for _ in 0..episodes {
        let x = [rng.next_f64()];
        let a = learner.act(&x, rng);
        let o = rng.below(learner.n_opponent_actions());
        let reward = if (a == 1) == (x[0] > 0.5) { 1.0 } else { -1.0 };
        learner.observe(&x, a, o, reward, &x, true);
    }
}

fn check<L: Learner<State = [f64]>>(name: &str, learner: &mut L, rng: &mut Rng) {
    for x in [0.05, 0.2, 0.35] {
        assert_eq!(learner.greedy_action(&[x], rng), 0, "{name} at {x}");
    }
    for x in [0.65, 0.8, 0.95] {
        assert_eq!(learner.greedy_action(&[x], rng), 1, "{name} at {x}");
    }
}

#[test]
fn every_learner_learns_a_policy_over_a_continuous_input() {
    let params = QLambdaParams {
        alpha: 0.2,
        epsilon: 0.3,
        ..QLambdaParams::default()
    };
    let mut rng = Rng::seed_from(12);

    let mut zs = ZeroSumQLambda::new(cmac(2), params).unwrap();
    play(&mut zs, &mut rng, 5_000);
    check("Zero-Sum Q(lambda)", &mut zs, &mut rng);

    let mut w = WatkinsQLambda::new(cmac(1), params).unwrap();
    play(&mut w, &mut rng, 5_000);
    check("Watkins Q(lambda)", &mut w, &mut rng);

    let mut m = MinimaxQ::new(
        cmac(2),
        MinimaxQParams {
            alpha: 0.2,
            alpha_decay: 1.0,
            ..MinimaxQParams::default()
        },
    )
    .unwrap();
    play(&mut m, &mut rng, 5_000);
    check("minimax-Q", &mut m, &mut rng);
}

#[test]
fn training_at_one_input_generalises_to_its_neighbours_only() {
    // Only x = 0.3 is ever seen. Its neighbours within a resolution cell get the whole
    // value, those half a tile away about half, those a tile (0.1) or more away nothing.
    let mut l = WatkinsQLambda::new(cmac(1), QLambdaParams::default()).unwrap();
    let x = [0.30625];
    for _ in 0..200 {
        l.observe(&x, 1, 0, 1.0, &x, true);
    }
    let q =
        |l: &WatkinsQLambda<Cmac>, x: f64| learning::ValueFunction::value(l.values(), &[x], 1, 0);
    assert!((q(&l, 0.30625) - 1.0).abs() < 1e-6);
    assert!((q(&l, 0.31) - 1.0).abs() < 1e-6);
    assert!((q(&l, 0.35625) - 0.5).abs() < 1e-6);
    assert_eq!(q(&l, 0.40625), 0.0);
    assert_eq!(q(&l, 0.20625), 0.0);
    assert_eq!(q(&l, 0.9), 0.0);
}
