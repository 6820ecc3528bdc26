//! [`AlphaSchedule::Visits`]: each weight's α falls with its own direct updates, so a weight
//! holds the mean of its targets with `1/α − 1` pseudo-observations of its initial value;
//! [`AlphaSchedule::Global`] keeps one α for all (an exponential average of the last
//! `1/α` targets). All three rules, on terminal steps (the target is the reward), and
//! through Zero-Sum Q(λ)'s traces.

use learning::{
    AlphaSchedule, Learner, MinimaxQ, MinimaxQParams, QLambdaParams, Tabular, WatkinsQLambda,
    ZeroSumQLambda,
};

const ALPHA: f64 = 0.1;

/// Rewards of the same `(state 0, action 1, opponent 2)`, every step terminal.
const REWARDS: [f64; 12] = [1.0, 0.0, 2.0, 5.0, -1.0, 0.5, 3.0, 0.0, 0.0, 4.0, -2.0, 1.5];

fn q_lambda(schedule: AlphaSchedule) -> QLambdaParams {
    QLambdaParams {
        alpha: ALPHA,
        alpha_schedule: schedule,
        epsilon: 0.0,
        ..QLambdaParams::default()
    }
}

/// After every step, `Q(0, 1, 2)` of `learner` (opponent action 0 for Q(λ)).
fn values<L: Learner<State = usize, Values = Tabular>>(mut learner: L, o: usize) -> Vec<f64> {
    REWARDS
        .iter()
        .map(|&r| {
            learner.observe(&0, 1, o, r, &0, true);
            learner.values().get(0, 1, o)
        })
        .collect()
}

fn all_rules(schedule: AlphaSchedule) -> [(&'static str, Vec<f64>); 3] {
    let zsq = ZeroSumQLambda::tabular(2, 3, 4, q_lambda(schedule)).unwrap();
    let watkins = WatkinsQLambda::tabular(2, 3, q_lambda(schedule)).unwrap();
    let minimax = MinimaxQ::tabular(
        2,
        3,
        4,
        MinimaxQParams {
            alpha: ALPHA,
            alpha_decay: 1.0,
            alpha_schedule: schedule,
            epsilon: 0.0,
            ..MinimaxQParams::default()
        },
    )
    .unwrap();
    [
        ("Zero-Sum Q(λ)", values(zsq, 2)),
        ("Q(λ)", values(watkins, 0)),
        ("minimax-Q", values(minimax, 2)),
    ]
}

#[test]
fn with_visits_a_weight_is_the_mean_of_its_targets_behind_nine_zeros() {
    let prior = 1.0 / ALPHA - 1.0;
    for (rule, got) in all_rules(AlphaSchedule::Visits) {
        let mut sum = 0.0;
        for (n, (&r, q)) in REWARDS.iter().zip(got).enumerate() {
            sum += r;
            let mean = sum / (prior + (n + 1) as f64);
            assert!(
                (q - mean).abs() < 1e-12,
                "{rule}: after {} targets Q = {q}, their mean behind {prior} zeros is {mean}",
                n + 1
            );
        }
    }
}

#[test]
fn globally_a_weight_is_the_exponential_average() {
    for (rule, got) in all_rules(AlphaSchedule::Global) {
        let mut q = 0.0;
        for (&r, g) in REWARDS.iter().zip(got) {
            q += ALPHA * (r - q);
            assert!((g - q).abs() < 1e-12, "{rule}: Q = {g}, expected {q}");
        }
    }
}

#[test]
fn a_traced_weight_steps_by_its_own_rate() {
    // Zero-Sum Q(λ) with the plain min, α 0.5 (a prior of 1 zero), γ 0.9, λ 0.5; one own
    // action, two opponent actions, so state 1 is worth min(Q(1, 0, 0), Q(1, 0, 1) = 0) = 0.
    // 1. (0, 0, 0), reward 1, terminal, 3 times: Q = 3 / 4 (the mean behind one zero); the
    //    terminal steps leave no trace.
    // 2. (1, 0, 0), reward 2, to state 1: δ = 2, 1st update, rate 0.5: Q(1, 0, 0) = 1,
    //    traced on at 0.45.
    // 3. (0, 0, 0), reward 1, to state 1: δ = 1 - 0.75 = 0.25. Its 4th update, rate
    //    0.5 / (1 + 0.5 · 3) = 0.2: Q = 0.8. (1, 0, 0), traced with 1 update (rate 0.5):
    //    += 0.5 · 0.25 · 0.45 = 0.05625.
    // 4. (1, 0, 0), reward 0, to state 1: δ = 0 - 1.05625. Its 2nd update, rate 1/3:
    //    Q(1, 0, 0) = 1.05625 · 2/3. (0, 0, 0), traced at 0.45 with 4 updates:
    //    += 0.2 · -1.05625 · 0.45, to 0.7049375 (one α, 0.5, would take it to 0.562).
    let mut l = ZeroSumQLambda::tabular(
        2,
        1,
        2,
        QLambdaParams {
            alpha: 0.5,
            gamma: 0.9,
            lambda: 0.5,
            epsilon: 0.0,
            alpha_schedule: AlphaSchedule::Visits,
            ..QLambdaParams::default()
        },
    )
    .unwrap();
    for _ in 0..3 {
        l.observe(&0, 0, 0, 1.0, &0, true);
    }
    assert!((l.values().get(0, 0, 0) - 0.75).abs() < 1e-12);
    l.observe(&1, 0, 0, 2.0, &1, false);
    assert!((l.values().get(1, 0, 0) - 1.0).abs() < 1e-12);
    l.observe(&0, 0, 0, 1.0, &1, false);
    assert!((l.values().get(0, 0, 0) - 0.8).abs() < 1e-12);
    l.observe(&1, 0, 0, 0.0, &1, false);
    assert!((l.values().get(1, 0, 0) - 1.05625 * 2.0 / 3.0).abs() < 1e-12);
    let q = l.values().get(0, 0, 0);
    assert!(
        (q - 0.704_937_5).abs() < 1e-12,
        "Q(0, 0, 0) = {q}, expected 0.7049375"
    );
}
