//! The world's match flow: start, goals, kickoffs, free balls, halt, bad input.

use field_sim::opponents::OpponentKind;
use field_sim::physics::Team;
use field_sim::referee::{kickoff_pose, PhaseChange};
use field_sim::world::{StepEvents, World, WorldConfig, WorldError};
use shared_types::{FieldGeometry, GamePhase, GroundTruth, MAX_TEAM_SIZE, ROBOT_SIZE_MM};

const DT: f32 = 0.001;
const IDLE: [[f32; 2]; MAX_TEAM_SIZE] = [[0.0; 2]; MAX_TEAM_SIZE];

fn world(opponent: OpponentKind) -> World {
    World::new(WorldConfig::new(5, opponent, 7)).expect("valid config")
}

/// Runs until the phase is `phase` (at most `max_ms`), collecting events.
fn run_until(
    w: &mut World,
    phase: GamePhase,
    max_ms: usize,
    refs: &[[f32; 2]; 5],
) -> Vec<StepEvents> {
    let mut events = Vec::new();
    for _ in 0..max_ms {
        if w.phase() == phase {
            return events;
        }
        let e = w.step(DT, refs);
        if e != StepEvents::default() {
            events.push(e);
        }
    }
    assert_eq!(w.phase(), phase, "not reached in {max_ms} ms");
    events
}

fn run(w: &mut World, ms: usize, refs: &[[f32; 2]; 5]) -> Vec<StepEvents> {
    let mut events = Vec::new();
    for _ in 0..ms {
        let e = w.step(DT, refs);
        if e != StepEvents::default() {
            events.push(e);
        }
    }
    events
}

fn in_play(opponent: OpponentKind) -> World {
    let mut w = world(opponent);
    w.set_team_ready(true);
    run_until(&mut w, GamePhase::Play, 2_000, &IDLE);
    w
}

/// Every robot within `tol` of its kickoff pose for `kicking`, the ball on the centre spot.
fn assert_kickoff_positions(t: &GroundTruth, kicking: Team, tol: f32) {
    let g = FieldGeometry::FIVE_A_SIDE;
    for (team, robots) in [(Team::Us, &t.ours), (Team::Them, &t.theirs)] {
        for (i, r) in robots.iter().enumerate().take(t.team_size as usize) {
            let p = kickoff_pose(&g, team, i, team == kicking);
            let d = ((r.x_mm - p[0]).powi(2) + (r.y_mm - p[1]).powi(2)).sqrt();
            assert!(
                d < tol,
                "{team:?} {i} at ({}, {}), expected {p:?}",
                r.x_mm,
                r.y_mm
            );
        }
    }
    assert!(
        t.ball.x_mm.abs() < 1e-3 && t.ball.y_mm.abs() < 1e-3,
        "{:?}",
        t.ball
    );
}

fn goals(events: &[StepEvents]) -> Vec<Team> {
    events.iter().filter_map(|e| e.goal).collect()
}

#[test]
fn match_starts_when_the_team_is_ready() {
    let mut w = world(OpponentKind::Still);
    assert_eq!(w.phase(), GamePhase::PreGame);
    run(&mut w, 100, &IDLE);
    assert_eq!(w.phase(), GamePhase::PreGame);
    w.set_team_ready(true);
    let e = w.step(DT, &IDLE);
    assert_eq!(
        e.phase_change,
        Some(PhaseChange {
            from: GamePhase::PreGame,
            to: GamePhase::Kickoff
        })
    );
    assert_kickoff_positions(&w.truth(), Team::Us, 8.0);
    let events = run_until(&mut w, GamePhase::Play, 1_000, &IDLE);
    assert_eq!(events.len(), 1);
    assert_eq!(w.game_state().phase, GamePhase::Play as u8);
}

#[test]
fn match_starts_after_the_pregame_timeout() {
    let mut w = world(OpponentKind::Still);
    run(&mut w, 9_999, &IDLE);
    assert_eq!(w.phase(), GamePhase::PreGame);
    run(&mut w, 1, &IDLE);
    assert_eq!(w.phase(), GamePhase::Kickoff);
    assert_eq!(w.sim_time_ns(), 10_000_000_000);
}

#[test]
fn a_ball_shot_into_their_goal_counts_once_for_us_then_they_kick_off() {
    let mut w = in_play(OpponentKind::Still);
    let hl = FieldGeometry::FIVE_A_SIDE.half_length_mm();
    w.place_ball(hl - 400.0, 150.0, 2000.0, 0.0);
    let events = run_until(&mut w, GamePhase::Kickoff, 3_000, &IDLE);
    assert_eq!(goals(&events), vec![Team::Us]);
    let gs = w.game_state();
    assert_eq!((gs.score_us, gs.score_them), (1, 0));
    assert_eq!(gs.kickoff_team, 1, "the team that conceded kicks off");
    let t = w.truth();
    assert_kickoff_positions(&t, Team::Them, 8.0);
    // Play resumes; no further goal is counted from the same ball.
    let events = run(&mut w, 2_000, &IDLE);
    assert!(goals(&events).is_empty());
    assert_eq!(w.phase(), GamePhase::Play);
    assert_eq!(w.game_state().score_us, 1);
}

#[test]
fn a_goal_at_minus_x_counts_for_them() {
    let mut w = in_play(OpponentKind::Still);
    let hl = FieldGeometry::FIVE_A_SIDE.half_length_mm();
    w.place_ball(-hl + 400.0, -150.0, -2000.0, 0.0);
    let events = run_until(&mut w, GamePhase::Kickoff, 3_000, &IDLE);
    assert_eq!(goals(&events), vec![Team::Them]);
    let gs = w.game_state();
    assert_eq!((gs.score_us, gs.score_them), (0, 1));
    assert_eq!(gs.kickoff_team, 0);
    assert_kickoff_positions(&w.truth(), Team::Us, 8.0);
}

#[test]
fn a_ball_that_hits_the_post_is_no_goal() {
    let mut w = in_play(OpponentKind::Still);
    let g = FieldGeometry::FIVE_A_SIDE;
    w.place_ball(
        g.half_length_mm() - 400.0,
        g.goal_width_mm / 2.0 + 5.0,
        1500.0,
        0.0,
    );
    let events = run(&mut w, 2_000, &IDLE);
    assert!(goals(&events).is_empty());
    assert_eq!(w.phase(), GamePhase::Play);
}

#[test]
fn kickoff_teleports_our_robots_even_while_they_drive() {
    let mut w = in_play(OpponentKind::Still);
    let drive = [[300.0, 300.0]; MAX_TEAM_SIZE];
    run(&mut w, 300, &drive);
    let hl = FieldGeometry::FIVE_A_SIDE.half_length_mm();
    w.place_ball(-hl + 300.0, -120.0, -1500.0, 0.0);
    let mut teleported = false;
    for _ in 0..3_000 {
        let e = w.step(DT, &drive);
        if e.phase_change.map(|c| c.to) == Some(GamePhase::Kickoff) {
            assert_kickoff_positions(&w.truth(), Team::Us, 8.0);
            // The world does not override our references.
            let t = w.truth();
            assert_eq!(t.ours[0].left_ref_mm_s, 300.0);
            teleported = true;
            break;
        }
    }
    assert!(teleported);
}

#[test]
fn a_stuck_ball_gives_a_free_ball_at_the_nearest_spot_with_robots_moved_away() {
    let mut w = in_play(OpponentKind::Still);
    w.place_ball(400.0, -500.0, 0.0, 0.0);
    // Our robot 3 stands right next to the spot it will be moved to.
    w.place_robot(Team::Us, 3, 500.0, -640.0, 0.0);
    let events = run(&mut w, 4_900, &IDLE);
    assert!(events.is_empty(), "{events:?}");
    let events = run_until(&mut w, GamePhase::Stop, 200, &IDLE);
    assert!(events.last().is_some_and(|e| e.free_ball));
    assert_eq!(w.game_state().free_balls, 1);
    let t = w.truth();
    assert_eq!((t.ball.x_mm, t.ball.y_mm), (550.0, -650.0));
    for r in t.ours.iter().chain(t.theirs.iter()) {
        let d = ((r.x_mm - 550.0).powi(2) + (r.y_mm + 650.0).powi(2)).sqrt();
        assert!(
            d > 190.0,
            "robot at ({}, {}) is {d} from the spot",
            r.x_mm,
            r.y_mm
        );
    }
    run_until(&mut w, GamePhase::Play, 1_000, &IDLE);
    assert_eq!(w.game_state().free_balls, 1);
}

#[test]
fn a_rolling_ball_gives_no_free_ball() {
    let mut w = in_play(OpponentKind::Still);
    let mut events = Vec::new();
    for i in 0..6_000 {
        if i % 1_000 == 0 {
            // Nudge the ball 30 mm every second.
            let b = w.truth().ball;
            w.place_ball(b.x_mm + 30.0, b.y_mm, 0.0, 0.0);
        }
        let e = w.step(DT, &IDLE);
        if e.free_ball {
            events.push(e);
        }
    }
    assert!(events.is_empty());
}

#[test]
fn the_match_clock_runs_in_play_only_and_halves_end_the_match() {
    let mut cfg = WorldConfig::new(3, OpponentKind::Still, 1);
    cfg.referee.half_length_s = 2.0;
    cfg.referee.free_ball_window_s = 100.0;
    let mut w = World::new(cfg).unwrap();
    w.set_team_ready(true);
    run_until(&mut w, GamePhase::Play, 1_000, &IDLE);
    assert_eq!(w.game_state().match_clock_ms, 0);
    run(&mut w, 1_000, &IDLE);
    assert_eq!(w.game_state().match_clock_ms, 1_000);
    let events = run_until(&mut w, GamePhase::Kickoff, 1_100, &IDLE);
    assert_eq!(events.len(), 1);
    assert_eq!(w.game_state().kickoff_team, 1, "second half: they kick off");
    assert_eq!(w.referee().half(), 2);
    run_until(&mut w, GamePhase::Halt, 3_000, &IDLE);
    assert_eq!(w.game_state().match_clock_ms, 4_000);
    let truth = w.truth();
    assert_eq!(truth.team_size, 3);
    assert_eq!(truth.ours[3], Default::default());
}

#[test]
fn halt_stops_the_opponents_but_not_our_commands() {
    let mut w = in_play(OpponentKind::Basic);
    run(&mut w, 500, &IDLE);
    w.halt();
    assert_eq!(w.phase(), GamePhase::Halt);
    let e = w.step(DT, &IDLE);
    assert_eq!(e.phase_change.map(|c| c.to), Some(GamePhase::Halt));
    let mut drive = IDLE;
    drive[2] = [400.0, 400.0];
    let before = w.truth();
    run(&mut w, 500, &drive);
    let after = w.truth();
    assert_eq!(*w.their_wheel_refs(), IDLE);
    assert!(after.ours[2].left_mm_s > 390.0);
    let moved = (after.ours[2].x_mm - before.ours[2].x_mm).abs();
    assert!(moved > 50.0);
    assert_eq!(w.phase(), GamePhase::Halt);
}

#[test]
fn nan_commands_and_bad_steps_are_harmless() {
    let mut w = in_play(OpponentKind::Still);
    let before = w.truth();
    let nan = [[f32::NAN; 2]; MAX_TEAM_SIZE];
    run(&mut w, 1_000, &nan);
    let t = w.truth();
    for (a, b) in t.ours.iter().zip(before.ours.iter()) {
        assert_eq!((a.x_mm, a.y_mm, a.left_ref_mm_s), (b.x_mm, b.y_mm, 0.0));
    }
    let now = w.sim_time_ns();
    for dt in [0.0, -1.0, f32::NAN, f32::INFINITY, 1e-12] {
        assert_eq!(w.step(dt, &IDLE), StepEvents::default());
    }
    assert_eq!(w.sim_time_ns(), now);
    // A huge step is shortened, not refused.
    w.step(100.0, &IDLE);
    assert_eq!(w.sim_time_ns(), now + 250_000_000);
}

#[test]
fn bad_configs_are_refused() {
    for n in [0, 6] {
        let cfg = WorldConfig::new(n, OpponentKind::Still, 0);
        assert_eq!(World::new(cfg).err(), Some(WorldError::TeamSize(n)));
    }
    let mut cfg = WorldConfig::new(5, OpponentKind::Still, 0);
    cfg.physics.motor_time_constant_s = f32::NAN;
    let err = World::new(cfg).expect_err("refused");
    assert!(err.to_string().contains("motor_time_constant_s"), "{err}");
    let mut cfg = WorldConfig::new(5, OpponentKind::Still, 0);
    cfg.referee.free_ball_window_s = -1.0;
    let err = World::new(cfg).expect_err("refused");
    assert!(err.to_string().contains("free_ball_window_s"), "{err}");
    let mut cfg = WorldConfig::new(5, OpponentKind::Still, 0);
    cfg.geometry.goal_width_mm = 5000.0;
    assert!(matches!(World::new(cfg), Err(WorldError::Geometry(_))));
}

#[test]
fn robots_are_placed_apart_at_kickoff() {
    let w = world(OpponentKind::Basic);
    let t = w.truth();
    let all: Vec<_> = t.ours.iter().chain(t.theirs.iter()).collect();
    for (i, a) in all.iter().enumerate() {
        for b in &all[i + 1..] {
            let d = ((a.x_mm - b.x_mm).powi(2) + (a.y_mm - b.y_mm).powi(2)).sqrt();
            assert!(d > ROBOT_SIZE_MM, "{a:?} {b:?}");
        }
    }
}
