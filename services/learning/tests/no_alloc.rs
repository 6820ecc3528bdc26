//! `act` and `update` never allocate: counted by a global allocator, on this thread only.

use learning::{
    Cmac, CmacDimension, CmacShape, Learner, MinOver, MinimaxQ, MinimaxQParams, QLambdaParams, Rng,
    WatkinsQLambda, ZeroSumQLambda,
};

#[global_allocator]
static ALLOC: test_support::ThreadCounting = test_support::ThreadCounting;

/// Allocations this thread has made so far.
fn allocations() -> u64 {
    test_support::this_thread().allocs
}

/// Allocations made by 20 000 steps of `learner` on a random 10-state game, long enough to
/// fill and evict a small trace list.
fn count_tabular<L: Learner<State = usize>>(mut learner: L) -> u64 {
    let mut rng = Rng::seed_from(1);
    let n_o = 4;
    let before = allocations();
    let mut s = 0;
    for i in 0..20_000 {
        let a = learner.act(&s, &mut rng);
        let o = rng.below(n_o);
        let next = rng.below(10);
        let terminal = i % 97 == 96;
        learner.observe(&s, a, o, (a + o) as f64 - 3.0, &next, terminal);
        s = next;
    }
    allocations() - before
}

fn count_cmac<L: Learner<State = [f64]>>(mut learner: L) -> u64 {
    let mut rng = Rng::seed_from(2);
    let before = allocations();
    let mut x = [0.5, 0.5];
    for _ in 0..5_000 {
        let a = learner.act(&x, &mut rng);
        let o = rng.below(4);
        let next = [rng.next_f64(), rng.next_f64()];
        learner.observe(&x, a, o, x[0] - x[1], &next, false);
        x = next;
    }
    allocations() - before
}

fn small_traces() -> QLambdaParams {
    QLambdaParams {
        lambda: 0.99,
        gamma: 0.99,
        trace_capacity: 16,
        ..QLambdaParams::default()
    }
}

fn cmac(n_o: usize) -> Cmac {
    let shape = CmacShape {
        dimensions: vec![
            CmacDimension {
                lower: 0.0,
                upper: 1.0,
                tiles: 8,
            };
            2
        ],
        n_tilings: 8,
        hash_size: None,
    };
    Cmac::new(shape, 5, n_o, 0.0).unwrap()
}

#[test]
fn learning_steps_do_not_allocate() {
    assert_eq!(
        count_tabular(ZeroSumQLambda::tabular(10, 5, 4, small_traces()).unwrap()),
        0,
        "Zero-Sum Q(lambda)"
    );
    assert_eq!(
        count_tabular(WatkinsQLambda::tabular(10, 5, small_traces()).unwrap()),
        0,
        "Watkins Q(lambda)"
    );
    assert_eq!(
        count_tabular(MinimaxQ::tabular(10, 5, 4, MinimaxQParams::default()).unwrap()),
        0,
        "minimax-Q"
    );
    let params = QLambdaParams {
        trace_capacity: 64,
        ..small_traces()
    };
    assert_eq!(
        count_cmac(ZeroSumQLambda::new(cmac(4), params).unwrap()),
        0,
        "Zero-Sum Q(lambda) on a CMAC"
    );
    assert_eq!(
        count_cmac(WatkinsQLambda::new(cmac(1), params).unwrap()),
        0,
        "Watkins Q(lambda) on a CMAC"
    );
    assert_eq!(
        count_cmac(MinimaxQ::new(cmac(4), MinimaxQParams::default()).unwrap()),
        0,
        "minimax-Q on a CMAC"
    );
}

#[test]
fn learning_steps_with_the_min_over_observed_opponent_actions_do_not_allocate() {
    let zsq = ZeroSumQLambda::tabular(10, 5, 4, small_traces()).unwrap();
    assert_eq!(count_tabular(zsq.with_min_over(MinOver::Observed)), 0);
    let minimax = MinimaxQ::tabular(10, 5, 4, MinimaxQParams::default()).unwrap();
    assert_eq!(count_tabular(minimax.with_min_over(MinOver::Observed)), 0);
    let params = QLambdaParams {
        trace_capacity: 64,
        ..small_traces()
    };
    let zsq = ZeroSumQLambda::new(cmac(4), params).unwrap();
    assert_eq!(count_cmac(zsq.with_min_over(MinOver::Observed)), 0);
    let minimax = MinimaxQ::new(cmac(4), MinimaxQParams::default()).unwrap();
    assert_eq!(count_cmac(minimax.with_min_over(MinOver::Observed)), 0);
}

#[test]
fn the_counter_counts() {
    let before = allocations();
    let v = vec![1u8; 10];
    assert!(allocations() > before);
    drop(v);
}
