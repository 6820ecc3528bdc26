//! The remedy for a `min` over opponent actions never seen in a state ([`MinOver`]), on a
//! small constructed game where it changes the greedy answer: Zero-Sum Q(λ) and minimax-Q,
//! plain and restricted, and a restricted policy saved and loaded.

use learning::{
    train, Cmac, CmacDimension, CmacShape, FnOpponent, Learner, MarkovGame, MinOver, MinimaxQ,
    MinimaxQParams, Policy, QLambdaParams, Rng, Step, TrainConfig, ZeroSumQLambda,
};

/// Two states and a terminal one. Own actions: 0 "go on", 1 "cash in". Opponent actions
/// 0, 1, 2.
///
/// * State 0 (start): "cash in" ends the episode with +0.5; "go on" leads to state 1 with 0.
///   The opponent plays 0, 1 or 2 uniformly.
/// * State 1: every action ends the episode with +1. The opponent plays only 0 or 1 there
///   (2 is not feasible in state 1, as a cell beyond the wall is not), uniformly.
///
/// Over the replies the opponent can make, state 1 is worth 1, so "go on" is worth
/// γ · 1 = 0.9 in state 0, more than 0.5. A plain `min` over all three opponent actions
/// takes `Q(1, ·, 2)`, which no experience ever reaches and stays at its initial 0: state 1
/// is then worth 0, "go on" 0, and "cash in" wins.
struct GoOnOrCashIn;

const GO_ON: usize = 0;
const CASH_IN: usize = 1;
const GAMMA: f64 = 0.9;

impl MarkovGame for GoOnOrCashIn {
    fn n_states(&self) -> usize {
        2
    }

    fn n_actions(&self) -> usize {
        2
    }

    fn n_opponent_actions(&self) -> usize {
        3
    }

    fn reset(&mut self, _rng: &mut Rng) -> usize {
        0
    }

    fn step(&mut self, state: usize, a: usize, _o: usize, _rng: &mut Rng) -> Step {
        let (reward, terminal) = match (state, a) {
            (0, GO_ON) => (0.0, false),
            (0, _) => (0.5, true),
            _ => (1.0, true),
        };
        Step {
            reward,
            next_state: 1,
            terminal,
        }
    }
}

/// The opponent of the game: uniform over what is feasible in each state.
fn opponent() -> FnOpponent<impl FnMut(usize, &mut Rng) -> usize> {
    FnOpponent(|s: usize, rng: &mut Rng| if s == 0 { rng.below(3) } else { rng.below(2) })
}

fn run<L: Learner<State = usize>>(learner: &mut L) {
    let config = TrainConfig {
        episodes: 3_000,
        max_steps: 10,
    };
    let mut rng = Rng::seed_from(5);
    train(
        learner,
        &mut GoOnOrCashIn,
        &mut opponent(),
        config,
        &mut rng,
    )
    .unwrap();
}

fn zsq(min_over: MinOver) -> ZeroSumQLambda {
    let p = QLambdaParams {
        alpha: 0.3,
        gamma: GAMMA,
        lambda: 0.8,
        epsilon: 0.3,
        ..QLambdaParams::default()
    };
    let mut l = ZeroSumQLambda::tabular(2, 2, 3, p)
        .unwrap()
        .with_min_over(min_over);
    run(&mut l);
    l
}

fn minimax(min_over: MinOver) -> MinimaxQ {
    let p = MinimaxQParams {
        alpha: 0.3,
        alpha_decay: 1.0,
        gamma: GAMMA,
        epsilon: 0.3,
        ..MinimaxQParams::default()
    };
    let mut l = MinimaxQ::tabular(2, 2, 3, p)
        .unwrap()
        .with_min_over(min_over);
    run(&mut l);
    l
}

/// The greedy action in state 0, the same in 50 draws (no tie decides it).
fn greedy_in_start<L: Learner<State = usize>>(l: &mut L) -> usize {
    let mut rng = Rng::seed_from(9);
    let first = l.greedy_action(&0, &mut rng);
    assert!((1..50).all(|_| l.greedy_action(&0, &mut rng) == first));
    first
}

fn near(x: f64, want: f64) -> bool {
    (x - want).abs() < 0.02
}

#[test]
fn zero_sum_q_lambda_goes_on_only_with_the_min_over_observed_opponent_actions() {
    let mut plain = zsq(MinOver::All);
    let mut observed = zsq(MinOver::Observed);
    // The plain min meets the never-visited Q(1, ·, 2) = 0.
    assert_eq!(plain.values().get(1, GO_ON, 2), 0.0);
    assert!(near(plain.max_min(&1), 0.0), "{}", plain.max_min(&1));
    assert!(near(observed.max_min(&1), 1.0), "{}", observed.max_min(&1));
    for o in 0..3 {
        assert!(near(plain.values().get(0, GO_ON, o), 0.0));
        assert!(near(observed.values().get(0, GO_ON, o), GAMMA));
        for l in [&plain, &observed] {
            assert!(near(l.values().get(0, CASH_IN, o), 0.5));
        }
    }
    assert_eq!(greedy_in_start(&mut plain), CASH_IN);
    assert_eq!(greedy_in_start(&mut observed), GO_ON);
}

#[test]
fn minimax_q_goes_on_only_with_the_columns_of_observed_opponent_actions() {
    let mut plain = minimax(MinOver::All);
    let mut observed = minimax(MinOver::Observed);
    assert!(
        near(plain.state_value(&1), 0.0),
        "{}",
        plain.state_value(&1)
    );
    assert!(
        near(observed.state_value(&1), 1.0),
        "{}",
        observed.state_value(&1)
    );
    assert!(near(plain.state_value(&0), 0.5));
    assert!(near(observed.state_value(&0), GAMMA));
    assert_eq!(plain.policy(&0), &[0.0, 1.0]);
    assert_eq!(observed.policy(&0), &[1.0, 0.0]);
    assert_eq!(greedy_in_start(&mut plain), CASH_IN);
    assert_eq!(greedy_in_start(&mut observed), GO_ON);
}

#[test]
fn where_nothing_was_observed_the_min_is_over_every_opponent_action() {
    // A fresh learner: no observation anywhere, both rules agree (all entries 0).
    let fresh = ZeroSumQLambda::tabular(2, 2, 3, QLambdaParams::default())
        .unwrap()
        .with_min_over(MinOver::Observed);
    assert_eq!(fresh.max_min(&1), 0.0);
    // One observation of o = 1 against action 0 in state 1: only it counts for action 0;
    // action 1, never tried there, keeps the plain min (0); state 0 is untouched.
    let mut l = fresh;
    l.values_mut().set(1, 0, 0, -5.0); // never observed: not part of the min
    l.observe(&1, 0, 1, 1.0, &1, true);
    assert_eq!(l.values().get(1, 0, 1), 0.1);
    assert_eq!(l.max_min(&1), 0.1);
    assert_eq!(l.max_min(&0), 0.0);
}

#[test]
fn each_action_takes_its_worst_case_over_the_replies_observed_against_it() {
    // State 0: "go on" was seen against reply 0 (worth 1), "cash in" against reply 1
    // (worth 0.5). Restricted to the replies seen in the state, each action's other entry
    // (never visited, 0) would still be its worst case: a tie at 0. Against the replies
    // seen against each action: 1 against 0.5.
    let p = QLambdaParams {
        alpha: 1.0,
        epsilon: 0.0,
        ..QLambdaParams::default()
    };
    let mut zsq = ZeroSumQLambda::tabular(2, 2, 3, p)
        .unwrap()
        .with_min_over(MinOver::Observed);
    zsq.observe(&0, GO_ON, 0, 1.0, &1, true);
    zsq.observe(&0, CASH_IN, 1, 0.5, &1, true);
    assert_eq!(zsq.max_min(&0), 1.0);
    assert_eq!(greedy_in_start(&mut zsq), GO_ON);
    let mut plain = ZeroSumQLambda::tabular(2, 2, 3, p).unwrap();
    plain.observe(&0, GO_ON, 0, 1.0, &1, true);
    plain.observe(&0, CASH_IN, 1, 0.5, &1, true);
    assert_eq!(plain.max_min(&0), 0.0);
    // minimax-Q: the same entries; the game has the columns of replies 0 and 1, and the
    // missing entries count as their action's worst observed value: [[1, 1], [0.5, 0.5]].
    let mp = MinimaxQParams {
        alpha: 1.0,
        alpha_decay: 1.0,
        gamma: GAMMA,
        epsilon: 0.0,
        ..MinimaxQParams::default()
    };
    let mut minimax = MinimaxQ::tabular(2, 2, 3, mp)
        .unwrap()
        .with_min_over(MinOver::Observed);
    minimax.observe(&0, GO_ON, 0, 1.0, &1, true);
    minimax.observe(&0, CASH_IN, 1, 0.5, &1, true);
    assert_eq!(minimax.state_value(&0), 1.0);
    assert_eq!(minimax.policy(&0), &[1.0, 0.0]);
    let mut plain = MinimaxQ::tabular(2, 2, 3, mp).unwrap();
    plain.observe(&0, GO_ON, 0, 1.0, &1, true);
    plain.observe(&0, CASH_IN, 1, 0.5, &1, true);
    // [[1, 0, 0], [0, 0.5, 0]]: the never-seen reply 2 holds both actions to 0.
    assert_eq!(plain.state_value(&0), 0.0);
}

#[test]
fn with_a_tile_coder_a_reply_counts_once_its_tiles_add_up_to_one_visit() {
    // One input in [0, 1], tiles 0.1 wide, 8 tilings. x1 shares half its tiles with x0
    // and half with x2; x0 and x2 share none.
    let shape = CmacShape {
        dimensions: vec![CmacDimension {
            lower: 0.0,
            upper: 1.0,
            tiles: 10,
        }],
        n_tilings: 8,
        hash_size: None,
    };
    let p = QLambdaParams {
        alpha: 0.5,
        epsilon: 0.0,
        ..QLambdaParams::default()
    };
    let cmac = Cmac::new(shape, 2, 3, 0.0).unwrap();
    let mut l = ZeroSumQLambda::new(cmac, p)
        .unwrap()
        .with_min_over(MinOver::Observed);
    let (x0, x1, x2) = ([0.50625], [0.55625], [0.60625]);
    l.observe(&x0[..], GO_ON, 1, 1.0, &x0[..], true);
    // At x0: one visit, so reply 1 counts for "go on": worth 0.5 there.
    assert_eq!(l.max_min(&x0[..]), 0.5);
    // At x1: half a visit's worth; "go on" keeps the plain min (0 for the other replies).
    assert_eq!(l.max_min(&x1[..]), 0.0);
    l.observe(&x2[..], GO_ON, 1, 1.0, &x2[..], true);
    // Now half from x0 and half from x2: one visit's worth at x1, where reply 1 is worth
    // the mean of the eight tiles (four moved by 0.5 from x0, four by 0.5 from x2).
    assert_eq!(l.max_min(&x1[..]), 0.5);
}

#[test]
fn a_saved_policy_keeps_its_observed_sets_and_plain_policies_stay_as_they_were() {
    let observed = zsq(MinOver::Observed);
    let policy = observed.to_policy("go-on-v1");
    let text = policy.to_json();
    assert!(text.contains("\"min_over\":\"observed\""));
    assert!(text.contains("\"visits\":["));
    let mut loaded = ZeroSumQLambda::tabular(2, 2, 3, QLambdaParams::default())
        .unwrap()
        .with_min_over(MinOver::Observed);
    loaded
        .apply_policy(&Policy::parse(&text).unwrap(), "go-on-v1")
        .unwrap();
    assert_eq!(loaded.visits(), observed.visits());
    assert_eq!(greedy_in_start(&mut loaded), GO_ON);
    // Into a learner of the plain rule: refused by name.
    let mut plain = ZeroSumQLambda::tabular(2, 2, 3, QLambdaParams::default()).unwrap();
    let err = plain.apply_policy(&policy, "go-on-v1").unwrap_err();
    assert_eq!(
        err.to_string(),
        "policy takes its min over observed opponent actions, expected all"
    );
    // A plain policy has neither field.
    let text = zsq(MinOver::All).to_policy("go-on-v1").to_json();
    assert!(
        !text.contains("min_over") && !text.contains("visits"),
        "{text}"
    );
    // Without its counts, an observed-set policy is corrupt.
    let mut bare = policy.clone();
    bare.visits = None;
    let err = bare.check(&policy.spec()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "corrupt policy: min over observed opponent actions without the visit counts"
    );
}
