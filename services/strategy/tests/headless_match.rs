//! Headless matches: the strategy library plays the field-sim world directly, no processes.
//!
//! Physics at 1 kHz; a camera at 60 Hz whose frames are the ground truth turned into
//! [`Detections`] and delivered 25 ms after capture (about what the camera → vision →
//! strategy pipeline costs); the team command computed from a frame drives the wheels from
//! its delivery until the next one. Every robot's link is up.
//!
//! The goal counts are printed (`cargo test -p strategy --test headless_match -- --nocapture`).

use field_sim::opponents::OpponentKind;
use field_sim::physics::Team;
use field_sim::world::{World, WorldConfig};
use shared_types::{
    DetectedBall, DetectedRobot, Detections, GroundTruth, HopStamp, TruthRobot, MAX_TEAM_SIZE,
};
use strategy::{Strategy, StrategyConfig};

const PHYSICS_HZ: u64 = 1000;
const CAMERA_PERIOD_NS: u64 = 1_000_000_000 / 60;
const PIPELINE_DELAY_NS: u64 = 25_000_000;
/// Frames in flight at most (25 ms delay / 16.7 ms period, rounded up, plus slack).
const QUEUE: usize = 4;

fn robot(r: &TruthRobot, id: u8) -> DetectedRobot {
    let v = (r.left_mm_s + r.right_mm_s) / 2.0;
    let (s, c) = r.heading_rad.sin_cos();
    DetectedRobot {
        x_mm: r.x_mm,
        y_mm: r.y_mm,
        heading_rad: r.heading_rad,
        vx_mm_s: v * c,
        vy_mm_s: v * s,
        omega_rad_s: (r.right_mm_s - r.left_mm_s) / shared_types::WHEEL_BASE_MM,
        id,
        valid: 1,
        frames_unseen: 0,
        _reserved: 0,
    }
}

fn detections(t: &GroundTruth, frame_no: u64, capture_ns: u64) -> Detections {
    let n = t.team_size as usize;
    let mut d = Detections {
        stamp: HopStamp {
            frame_no,
            capture_ns,
            ..HopStamp::default()
        },
        ball: DetectedBall {
            x_mm: t.ball.x_mm,
            y_mm: t.ball.y_mm,
            vx_mm_s: t.ball.vx_mm_s,
            vy_mm_s: t.ball.vy_mm_s,
            valid: 1,
            ..DetectedBall::default()
        },
        calibrated: 1,
        ..Detections::default()
    };
    for i in 0..n.min(MAX_TEAM_SIZE) {
        d.ours[i] = robot(&t.ours[i], i as u8);
        d.theirs[i] = robot(&t.theirs[i], i as u8);
    }
    d
}

/// Result of one match.
#[derive(Debug, Clone, Copy)]
struct Outcome {
    us: u32,
    them: u32,
    free_balls: u32,
}

/// The world, the strategy and the delayed camera between them.
struct Harness {
    world: World,
    strategy: Strategy,
    queue: [(u64, Detections); QUEUE],
    next_capture_ns: u64,
    frame_no: u64,
    wheels: [[f32; 2]; MAX_TEAM_SIZE],
}

impl Harness {
    fn new(opponent: OpponentKind, team_size: usize, seed: u64) -> Harness {
        let mut world = World::new(WorldConfig::new(team_size, opponent, seed)).expect("world");
        let strategy = Strategy::new(StrategyConfig {
            geometry: world.config().geometry,
            team_size,
            max_speed_mm_s: shared_types::MAX_WHEEL_SPEED_MM_S,
        });
        world.set_team_ready(true);
        Harness {
            world,
            strategy,
            queue: [(u64::MAX, Detections::default()); QUEUE],
            next_capture_ns: 0,
            frame_no: 0,
            wheels: [[0.0; 2]; MAX_TEAM_SIZE],
        }
    }

    /// One physics step of 1 ms, with the camera and the strategy when they are due.
    fn step(&mut self) -> field_sim::world::StepEvents {
        let now = self.world.sim_time_ns();
        if now >= self.next_capture_ns {
            self.frame_no += 1;
            let det = detections(&self.world.truth(), self.frame_no, now);
            if let Some(slot) = self.queue.iter_mut().find(|(due, _)| *due == u64::MAX) {
                *slot = (now + PIPELINE_DELAY_NS, det);
            }
            self.next_capture_ns += CAMERA_PERIOD_NS;
        }
        // Deliver every frame that is due, oldest first.
        loop {
            let due = self
                .queue
                .iter_mut()
                .filter(|(due, _)| *due <= now)
                .min_by_key(|(due, _)| *due);
            let Some(slot) = due else { break };
            let det = slot.1;
            slot.0 = u64::MAX;
            let cmd = self
                .strategy
                .decide(&det, &self.world.game_state(), 0b1_1111);
            for (w, r) in self.wheels.iter_mut().zip(cmd.robots.iter()) {
                *w = [r.left_mm_s, r.right_mm_s];
            }
        }
        self.world
            .step((1_000_000_000 / PHYSICS_HZ) as f32 * 1e-9, &self.wheels)
    }

    fn trace(&self, ev: &field_sim::world::StepEvents) {
        let t = self.world.truth();
        let n = t.team_size as usize;
        let ms = self.world.sim_time_ns() / 1_000_000;
        let a = self.strategy.last_assignment();
        print!(
            "t={:>6}ms {:?} goal={:?} fb={} ball=({:.0},{:.0}) v=({:.0},{:.0}) att={:?} |",
            ms,
            self.world.phase(),
            ev.goal,
            ev.free_ball,
            t.ball.x_mm,
            t.ball.y_mm,
            t.ball.vx_mm_s,
            t.ball.vy_mm_s,
            a.attacker
        );
        for (r, w) in t.ours[..n].iter().zip(self.wheels.iter()) {
            print!(
                " ({:.0},{:.0},{:.1} w{:.0}/{:.0})",
                r.x_mm, r.y_mm, r.heading_rad, w[0], w[1]
            );
        }
        print!(" | them");
        for r in &t.theirs[..n] {
            print!(" ({:.0},{:.0})", r.x_mm, r.y_mm);
        }
        println!();
    }
}

fn play_match(opponent: OpponentKind, team_size: usize, seed: u64, seconds: u64) -> Outcome {
    let mut h = Harness::new(opponent, team_size, seed);
    let trace_every: Option<u64> = std::env::var("STRATEGY_TRACE")
        .ok()
        .map(|s| s.parse().unwrap_or(500));
    let (mut us, mut them) = (0, 0);
    for _ in 0..seconds * PHYSICS_HZ {
        let ev = h.step();
        if let Some(every) = trace_every {
            let ms = h.world.sim_time_ns() / 1_000_000;
            if ev.goal.is_some() || ev.free_ball || ms.is_multiple_of(every.max(1)) {
                h.trace(&ev);
            }
        }
        match ev.goal {
            Some(Team::Us) => us += 1,
            Some(Team::Them) => them += 1,
            None => {}
        }
    }
    let gs = h.world.game_state();
    assert_eq!((gs.score_us, gs.score_them), (us, them));
    Outcome {
        us,
        them,
        free_balls: gs.free_balls,
    }
}

/// 60 simulated seconds against `still`: at least 3 goals, none conceded.
#[test]
fn scores_against_the_still_opponent() {
    let o = play_match(OpponentKind::Still, 5, 1, 60);
    println!(
        "vs still, 60 s: {} : {} ({} free balls)",
        o.us, o.them, o.free_balls
    );
    assert!(o.us >= 3, "{o:?}");
    assert_eq!(o.them, 0, "{o:?}");
}

/// Against `basic` (the Lingo stand-in): a positive goal difference over four 60 s matches
/// (seeds 1 to 4; `basic` defends well, so a single minute often ends 0 : 0 or 1 : 0).
#[test]
fn wins_against_the_basic_opponent() {
    let (mut us, mut them) = (0, 0);
    for seed in 1..=4 {
        let o = play_match(OpponentKind::Basic, 5, seed, 60);
        println!(
            "vs basic, seed {seed}, 60 s: {} : {} ({} free balls)",
            o.us, o.them, o.free_balls
        );
        us += o.us;
        them += o.them;
    }
    println!("vs basic, 4 x 60 s: {us} : {them}");
    assert!(us > them, "{us} : {them}");
}

/// Tuning aid, not run by default: several seeds, both opponents, both team sizes.
#[test]
#[ignore]
fn survey() {
    for opponent in OpponentKind::ALL {
        for team_size in [5, 3] {
            let mut total = (0, 0);
            let seeds: u64 = std::env::var("SURVEY_SEEDS")
                .ok()
                .and_then(|s| s.parse().ok())
                .unwrap_or(4);
            let only: Option<u64> = std::env::var("SURVEY_SEED")
                .ok()
                .and_then(|s| s.parse().ok());
            let only_kind = std::env::var("SURVEY_OPPONENT").ok();
            let only_size: Option<usize> = std::env::var("SURVEY_SIZE")
                .ok()
                .and_then(|s| s.parse().ok());
            if only_kind.as_deref().is_some_and(|k| k != opponent.name())
                || only_size.is_some_and(|n| n != team_size)
            {
                continue;
            }
            for seed in 1..=seeds {
                if only.is_some_and(|o| o != seed) {
                    continue;
                }
                let o = play_match(opponent, team_size, seed, 60);
                println!(
                    "{opponent} {team_size}v{team_size} seed {seed}: {} : {} ({} free balls)",
                    o.us, o.them, o.free_balls
                );
                total.0 += o.us;
                total.1 += o.them;
            }
            println!(
                "{opponent} {team_size}v{team_size} total: {} : {}",
                total.0, total.1
            );
        }
    }
}

/// Tuning aid, not run by default: one robot against their still goalie, from random
/// ball and robot placements; how many shots score within 5 s, and how fast.
#[test]
#[ignore]
fn shot_drill() {
    let mut rng = prng::XorShift64::new(0x9e37_79b9_7f4a_7c15);
    let mut rnd = move || (rng.next_u64() >> 11) as f32 / (1u64 << 53) as f32;
    let trials = 60;
    let (mut goals, mut total_ms) = (0, 0u64);
    let only: Option<u64> = std::env::var("DRILL_TRIAL")
        .ok()
        .and_then(|s| s.parse().ok());
    for k in 0..trials {
        let verbose = only == Some(k);
        let size: usize = std::env::var("DRILL_SIZE")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1);
        let mut h = Harness::new(OpponentKind::Still, size, k + 1);
        while h.world.phase() != shared_types::GamePhase::Play {
            h.step();
        }
        let bx = -300.0 + 1200.0 * rnd();
        let by = -800.0 + 1600.0 * rnd();
        let a = rnd() * std::f32::consts::TAU;
        let d = 150.0 + 400.0 * rnd();
        let rx = bx + d * a.cos();
        let ry = by + d * a.sin();
        let th = rnd() * std::f32::consts::TAU;
        let (bx, by, rx, ry, th) = match std::env::var("DRILL_AT") {
            Ok(v) => {
                let f: Vec<f32> = v.split(',').map(|x| x.parse().unwrap()).collect();
                (f[0], f[1], f[2], f[3], f[4])
            }
            Err(_) => (bx, by, rx, ry, th),
        };
        h.world.place_ball(bx, by, 0.0, 0.0);
        h.world.place_robot(Team::Us, 0, rx, ry, th);
        if only.is_some_and(|o| o != k) {
            continue;
        }
        let mut scored = None;
        for ms in 0..5000 {
            let ev = h.step();
            if verbose && ms % 20 == 0 {
                h.trace(&ev);
            }
            if ev.goal.is_some() || h.world.phase() != shared_types::GamePhase::Play {
                if ev.goal == Some(Team::Us) {
                    scored = Some(ms);
                }
                break;
            }
        }
        if let Some(ms) = scored {
            goals += 1;
            total_ms += ms as u64;
        }
        println!("trial {k}: ball ({bx:.0},{by:.0}) robot ({rx:.0},{ry:.0}) -> {scored:?}");
    }
    println!(
        "drill: {goals}/{trials} scored, mean {} ms",
        total_ms / goals.max(1) as u64
    );
}
