//! The world's step never allocates after construction. Counted on this thread only: the
//! test harness's own threads allocate at times of their choosing, and with a global count
//! this test failed 32 of 40 runs beside three busy loops.

use field_sim::opponents::OpponentKind;
use field_sim::world::{World, WorldConfig};
use shared_types::MAX_TEAM_SIZE;

#[global_allocator]
static ALLOC: test_support::ThreadCounting = test_support::ThreadCounting;

#[test]
fn stepping_the_world_does_not_allocate() {
    let mut cfg = WorldConfig::new(5, OpponentKind::Basic, 4);
    cfg.referee.half_length_s = 8.0;
    cfg.referee.free_ball_window_s = 2.0;
    let mut w = World::new(cfg).unwrap();
    let mut refs = [[0.0f32; 2]; MAX_TEAM_SIZE];
    // The counter counts.
    let probe = test_support::this_thread().allocs;
    drop(std::hint::black_box(vec![1u8; 16]));
    assert!(test_support::this_thread().allocs > probe);
    let before = test_support::this_thread().allocs;
    w.set_team_ready(true);
    let mut phase_changes = 0;
    for k in 0..20_000usize {
        let t = k as f32 * 0.001;
        for (i, r) in refs.iter_mut().enumerate() {
            *r = [
                800.0 * (t + i as f32).sin(),
                800.0 * (0.8 * t + i as f32).cos(),
            ];
        }
        if k == 3_000 {
            refs[1] = [f32::NAN, f32::INFINITY];
            w.place_ball(900.0, 0.0, 3000.0, 0.0);
        }
        let e = w.step(0.001, &refs);
        phase_changes += e.phase_change.is_some() as u32;
        let truth = w.truth();
        let game = w.game_state();
        assert!(truth.ball.x_mm.is_finite() && game.phase <= 4);
    }
    w.halt();
    w.step(0.001, &refs);
    let after = test_support::this_thread().allocs;
    assert!(
        phase_changes >= 3,
        "the run went through kickoffs and stops"
    );
    assert_eq!(after - before, 0, "allocations while stepping");
}
