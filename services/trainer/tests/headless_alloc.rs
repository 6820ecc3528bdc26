//! The headless runner's per-step loop (world, vision model, strategy, learning) does not
//! allocate: a round twice as long makes exactly as many allocations (all of them setup).

use field_sim::opponents::OpponentKind;
use strategy::learned::{Algorithm, LearnParams, StateCoding};
use trainer::headless::{play_round, OurTeam, RoundConfig};

#[global_allocator]
static ALLOC: test_support::ThreadCounting = test_support::ThreadCounting;

fn allocations_of_a_round(algo: Algorithm, state: StateCoding, minutes: f64) -> u64 {
    let params = LearnParams {
        state,
        ..LearnParams::default()
    };
    let mut policy =
        trainer::train::new_policy_with(algo, 3, &params, strategy::learned::Rewards::PAPER)
            .unwrap();
    let cfg = RoundConfig::new(OpponentKind::RuleBased, minutes, 11);
    let before = test_support::this_thread().allocs;
    let r = play_round(&cfg, OurTeam::Strategy(&mut policy), &mut |_| {}).unwrap();
    let after = test_support::this_thread().allocs;
    assert!(r.frames > 0 && policy.stats().decisions > 0);
    after - before
}

#[test]
fn a_longer_round_allocates_nothing_more() {
    // Counted on this thread only: with a process-wide count, the harness's own thread
    // could still be allocating as the test started (seen as 4 extra allocations in the
    // first round, now and then).
    for state in StateCoding::ALL {
        for algo in [
            Algorithm::ZeroSumQLambda,
            Algorithm::MinimaxQ,
            Algorithm::WatkinsQLambda,
        ] {
            let short = allocations_of_a_round(algo, state, 1.0);
            let long = allocations_of_a_round(algo, state, 2.0);
            assert_eq!(
                long, short,
                "{algo} ({state}): {short} allocations in 1 min, {long} in 2 min"
            );
        }
    }
}
