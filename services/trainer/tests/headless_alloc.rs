//! The headless runner's per-step loop (world, vision model, strategy, learning) does not
//! allocate: a round twice as long makes exactly as many allocations (all of them setup).

use field_sim::opponents::OpponentKind;
use strategy::learned::Algorithm;
use trainer::headless::{play_round, OurTeam, RoundConfig};

#[global_allocator]
static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;

fn allocations_of_a_round(algo: Algorithm, minutes: f64) -> u64 {
    let mut policy = trainer::train::new_policy(algo, 3).unwrap();
    let cfg = RoundConfig::new(OpponentKind::RuleBased, minutes, 11);
    let before = runtime::alloc::total_allocs();
    let r = play_round(&cfg, OurTeam::Strategy(&mut policy), &mut |_| {}).unwrap();
    let after = runtime::alloc::total_allocs();
    assert!(r.frames > 0 && policy.stats().decisions > 0);
    after - before
}

#[test]
fn a_longer_round_allocates_nothing_more() {
    // The counter is process-wide: while this test starts, the harness's own thread may
    // still allocate (seen as 4 extra allocations in the first round, now and then). A
    // short warm-up round lets it finish first.
    allocations_of_a_round(Algorithm::ZeroSumQLambda, 0.2);
    for algo in [
        Algorithm::ZeroSumQLambda,
        Algorithm::MinimaxQ,
        Algorithm::WatkinsQLambda,
    ] {
        let short = allocations_of_a_round(algo, 1.0);
        let long = allocations_of_a_round(algo, 2.0);
        assert_eq!(
            long, short,
            "{algo}: {short} allocations in 1 min, {long} in 2 min"
        );
    }
}
