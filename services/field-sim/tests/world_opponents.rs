//! Opponents, determinism and long runs of the whole world.

use std::time::Instant;

use field_sim::opponents::OpponentKind;
use field_sim::physics::Team;
use field_sim::world::{StepEvents, World, WorldConfig};
use shared_types::{GamePhase, GroundTruth, TruthRobot, MAX_TEAM_SIZE};

const DT: f32 = 0.001;
const IDLE: [[f32; 2]; MAX_TEAM_SIZE] = [[0.0; 2]; MAX_TEAM_SIZE];

fn in_play(team_size: usize, opponent: OpponentKind, seed: u64) -> World {
    let mut w = World::new(WorldConfig::new(team_size, opponent, seed)).unwrap();
    w.set_team_ready(true);
    for _ in 0..2_000 {
        if w.phase() == GamePhase::Play {
            return w;
        }
        w.step(DT, &IDLE);
    }
    panic!("no Play");
}

/// Our wheel references at step `k`: every robot weaving about, deterministic.
fn weave(k: usize) -> [[f32; 2]; MAX_TEAM_SIZE] {
    let t = k as f32 * 0.001;
    let mut refs = IDLE;
    for (i, r) in refs.iter_mut().enumerate() {
        let f = 1.0 + i as f32 * 0.3;
        *r = [
            900.0 * (t * f).sin() + 300.0,
            900.0 * (t * f * 0.7).cos() + 300.0,
        ];
    }
    refs
}

fn pose(r: &TruthRobot) -> (f32, f32, f32) {
    (r.x_mm, r.y_mm, r.heading_rad)
}

fn assert_finite(t: &GroundTruth) {
    let b = &t.ball;
    assert!([b.x_mm, b.y_mm, b.vx_mm_s, b.vy_mm_s]
        .iter()
        .all(|v| v.is_finite()));
    for r in t.ours.iter().chain(t.theirs.iter()) {
        assert!([r.x_mm, r.y_mm, r.heading_rad, r.left_mm_s, r.right_mm_s]
            .iter()
            .all(|v| v.is_finite()));
    }
}

#[test]
fn still_opponents_never_move() {
    let mut w = in_play(5, OpponentKind::Still, 3);
    let start: Vec<_> = w.truth().theirs.iter().map(pose).collect();
    let shots = [
        (0.0, 0.0, 1500.0, 0.0),
        (200.0, 300.0, 1200.0, 100.0),
        (500.0, -600.0, 600.0, 1500.0),
    ];
    for k in 0..20_000 {
        if k % 4_000 == 0 {
            let (x, y, vx, vy) = shots[(k / 4_000) % shots.len()];
            w.place_ball(x, y, vx, vy);
        }
        w.step(DT, &IDLE);
        let t = w.truth();
        for (r, p) in t.theirs.iter().zip(start.iter()) {
            assert_eq!(pose(r), *p, "step {k}");
            assert_eq!((r.left_mm_s, r.right_mm_s), (0.0, 0.0));
            assert_eq!((r.left_ref_mm_s, r.right_ref_mm_s), (0.0, 0.0));
        }
    }
}

#[test]
fn basic_goalie_follows_the_ball_on_its_goal_line() {
    let mut w = in_play(5, OpponentKind::Basic, 3);
    let hl = w.config().geometry.half_length_mm();
    // A slow ball deep in their half, off-centre.
    w.place_ball(hl - 250.0, 140.0, 0.0, 0.0);
    for _ in 0..1_500 {
        w.step(DT, &IDLE);
    }
    let t = w.truth();
    let g = t.theirs[0];
    assert!(
        (g.x_mm - (hl - 52.5)).abs() < 25.0,
        "goalie left its line: {g:?}"
    );
    let target = t.ball.y_mm.clamp(-180.0, 180.0);
    assert!(
        (g.y_mm - target).abs() < 40.0,
        "goalie at {g:?}, ball {:?}",
        t.ball
    );
}

#[test]
fn basic_opponents_drive_the_ball_toward_our_goal() {
    let mut w = in_play(5, OpponentKind::Basic, 5);
    // Clear our robots out of the way: park them along our side wall.
    for i in 0..5 {
        w.place_robot(Team::Us, i, -900.0 + 150.0 * i as f32, 820.0, 0.0);
    }
    w.place_ball(300.0, -300.0, 0.0, 0.0);
    let mut min_x = f32::INFINITY;
    let mut goal = false;
    for _ in 0..20_000 {
        let e: StepEvents = w.step(DT, &IDLE);
        goal |= e.goal == Some(Team::Them);
        if w.phase() == GamePhase::Play {
            min_x = min_x.min(w.truth().ball.x_mm);
        }
        if goal {
            break;
        }
    }
    assert!(goal || min_x < -600.0, "ball got only to x = {min_x}");
}

#[test]
fn every_team_size_runs_with_both_opponents() {
    for n in 1..=5 {
        for kind in [OpponentKind::Still, OpponentKind::Basic] {
            let mut w = in_play(n, kind, n as u64);
            for k in 0..5_000 {
                w.step(DT, &weave(k));
            }
            let t = w.truth();
            assert_eq!(t.team_size as usize, n);
            assert_finite(&t);
            for r in t.ours[n..].iter().chain(t.theirs[n..].iter()) {
                assert_eq!(*r, TruthRobot::default());
            }
        }
    }
}

#[test]
fn same_seed_and_inputs_give_identical_truth_after_10000_steps() {
    let run = |seed: u64| {
        let mut cfg = WorldConfig::new(5, OpponentKind::Basic, seed);
        cfg.physics.wheel_gain_sigma = 0.03;
        let mut w = World::new(cfg).unwrap();
        w.set_team_ready(true);
        let mut events = Vec::new();
        let mut checkpoints = Vec::new();
        for k in 0..10_000 {
            let e = w.step(DT, &weave(k));
            if e != StepEvents::default() {
                events.push((k, e));
            }
            if k % 1_000 == 0 {
                checkpoints.push(w.truth());
            }
        }
        (w.truth(), w.game_state(), events, checkpoints)
    };
    let a = run(42);
    let b = run(42);
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
    assert_eq!(a.3, b.3);
    assert_eq!(a.0.sim_time_ns, 10_000_000_000);
    let c = run(43);
    assert_ne!(a.0, c.0, "the seed matters");
}

#[test]
fn sixty_simulated_seconds_at_1khz() {
    let mut w = in_play(5, OpponentKind::Basic, 9);
    let steps = 60_000;
    let start = Instant::now();
    let mut phases = 0;
    for k in 0..steps {
        let e = w.step(DT, &weave(k));
        phases += e.phase_change.is_some() as u32;
    }
    let elapsed = start.elapsed();
    let t = w.truth();
    assert_finite(&t);
    assert!(w.sim_time_ns() > 60_000_000_000);
    // Reported, never asserted.
    eprintln!(
        "60 s simulated in {:?}: {:.2} µs per step, {phases} phase changes, score {}:{}",
        elapsed,
        elapsed.as_secs_f64() * 1e6 / steps as f64,
        w.game_state().score_us,
        w.game_state().score_them,
    );
}
