//! `Strategy::decide` does not allocate: counted on this thread by the shared test
//! allocator over many frames of a simulated-looking scene (moving ball, every phase, link
//! changes, invalid and non-finite detections). A process-wide count also caught the test
//! harness's own thread allocating as the test started (seen once, under load).

use shared_types::{Detections, FieldGeometry, GamePhase, GameState, MAX_TEAM_SIZE};
use strategy::{Strategy, StrategyConfig};

#[global_allocator]
static ALLOC: test_support::ThreadCounting = test_support::ThreadCounting;

fn scene(k: u32) -> (Detections, GameState, u8) {
    let t = k as f32 * 0.016;
    let mut d = Detections {
        calibrated: !k.is_multiple_of(97) as u8,
        ..Detections::default()
    };
    d.stamp.frame_no = k as u64;
    d.ball.x_mm = 900.0 * (0.7 * t).sin();
    d.ball.y_mm = 700.0 * (0.5 * t).cos();
    d.ball.vx_mm_s = 630.0 * (0.7 * t).cos();
    d.ball.vy_mm_s = -350.0 * (0.5 * t).sin();
    d.ball.valid = !k.is_multiple_of(13) as u8;
    for i in 0..MAX_TEAM_SIZE {
        let a = t + i as f32;
        d.ours[i].x_mm = 800.0 * (0.3 * a).sin() - 200.0;
        d.ours[i].y_mm = 600.0 * (0.4 * a).cos();
        d.ours[i].heading_rad = (a * 1.3) % 6.0 - 3.0;
        d.ours[i].valid = !(k + i as u32).is_multiple_of(17) as u8;
        d.theirs[i].x_mm = 500.0 + 100.0 * i as f32;
        d.theirs[i].y_mm = -400.0 + 200.0 * i as f32;
        d.theirs[i].valid = 1;
    }
    if k.is_multiple_of(31) {
        d.ours[2].x_mm = f32::NAN;
        d.ball.y_mm = f32::INFINITY;
    }
    let phase = if k % 200 < 170 {
        GamePhase::Play
    } else {
        GamePhase::Stop
    };
    let game = GameState {
        phase: phase as u8,
        ..GameState::default()
    };
    let mask = if k % 300 < 150 { 0b1_1111 } else { 0b1_0110 };
    (d, game, mask)
}

#[test]
fn decide_does_not_allocate() {
    let mut s = Strategy::new(StrategyConfig {
        geometry: FieldGeometry::FIVE_A_SIDE,
        team_size: 5,
        max_speed_mm_s: 1200.0,
    });
    let scenes: Vec<_> = (0..3000).map(scene).collect();
    // Warm-up.
    for (d, g, m) in &scenes[..100] {
        std::hint::black_box(s.decide(d, g, *m));
    }
    let before = test_support::this_thread().allocs;
    for (d, g, m) in &scenes {
        std::hint::black_box(s.decide(d, g, *m));
    }
    let allocs = test_support::this_thread().allocs - before;
    assert_eq!(
        allocs,
        0,
        "decide allocated {allocs} times in {} frames",
        scenes.len()
    );
}
