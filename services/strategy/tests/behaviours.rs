//! Behaviour tests on a simple kinematic model written here: a differential drive whose
//! wheels follow the command with a first-order lag, integrated at 1 ms, commanded at 60 Hz
//! from a pose one control period old (like the camera pipeline).

use shared_types::{
    Detections, FieldGeometry, GamePhase, GameState, MAX_TEAM_SIZE, ROBOT_SIZE_MM, WHEEL_BASE_MM,
};
use strategy::behaviours::{
    deflect, reach, shoot, DriveMemory, DriveParams, Facing, Obstacles, Pose, Target, Wheels,
    BALL_CONTACT_MM, ROBOT_SAFETY_MM,
};
use strategy::geom::{wrap_angle, wrap_half_turn, Vec2};
use strategy::{Strategy, StrategyConfig};

const G: FieldGeometry = FieldGeometry::FIVE_A_SIDE;
const DT_S: f32 = 0.001;
const CONTROL_EVERY: usize = 16; // ≈ 60 Hz
const WHEEL_LAG_S: f32 = 0.02;

#[derive(Debug, Clone, Copy)]
struct Bot {
    pose: Pose,
    left: f32,
    right: f32,
}

impl Bot {
    fn new(x: f32, y: f32, th: f32) -> Bot {
        Bot {
            pose: Pose::new(x, y, th),
            left: 0.0,
            right: 0.0,
        }
    }

    fn step(&mut self, cmd: Wheels) {
        let k = DT_S / WHEEL_LAG_S;
        self.left += (cmd.left_mm_s - self.left) * k;
        self.right += (cmd.right_mm_s - self.right) * k;
        let v = (self.left + self.right) / 2.0;
        let w = (self.right - self.left) / WHEEL_BASE_MM;
        let th = self.pose.heading_rad;
        self.pose.pos.x += v * th.cos() * DT_S;
        self.pose.pos.y += v * th.sin() * DT_S;
        self.pose.heading_rad = wrap_angle(th + w * DT_S);
    }
}

/// Runs `control` at 60 Hz on a one-period-old pose for `seconds`; calls `watch` every
/// millisecond with the true pose. Returns the final bot.
fn run(
    mut bot: Bot,
    seconds: f32,
    mut control: impl FnMut(Pose) -> Wheels,
    mut watch: impl FnMut(&Bot, Wheels),
) -> Bot {
    let steps = (seconds / DT_S) as usize;
    let mut seen = bot.pose;
    let mut cmd = Wheels::STOP;
    for i in 0..steps {
        if i % CONTROL_EVERY == 0 {
            cmd = control(seen);
            seen = bot.pose;
        }
        bot.step(cmd);
        watch(&bot, cmd);
    }
    bot
}

/// Target reaching converges to a pose (position and exact heading) from several starts,
/// including one that is shorter to drive backwards, and then holds still.
#[test]
fn target_reaching_converges_to_a_pose() {
    let p = DriveParams::new(1000.0);
    let goal = Vec2::new(300.0, 200.0);
    let heading = 0.8;
    let starts = [
        Bot::new(-600.0, -400.0, 0.0),
        Bot::new(700.0, 600.0, 2.0),
        Bot::new(300.0, -500.0, -1.5),
        // Facing away from the target: backwards is the shorter way.
        Bot::new(-200.0, 200.0, 3.1),
    ];
    for start in starts {
        let mut mem = DriveMemory::default();
        let t = Target::stop_at(goal, Facing::Exact(heading), &p);
        let mut reversed = false;
        let end = run(
            start,
            6.0,
            |pose| reach(&G, pose, &t, &Obstacles::new(), &mut mem, &p),
            |_, cmd| {
                if cmd.v_mm_s() < -100.0 {
                    reversed = true;
                }
            },
        );
        let err = end.pose.pos.dist(goal);
        let herr = wrap_angle(end.pose.heading_rad - heading).abs();
        assert!(err < 2.0 * p.position_tolerance_mm, "{start:?}: {err} mm");
        assert!(
            herr < 2.0 * p.heading_tolerance_rad,
            "{start:?}: {herr} rad"
        );
        assert!(
            end.left.abs() < 5.0 && end.right.abs() < 5.0,
            "still moving at the end"
        );
        if start.pose.pos == Vec2::new(-200.0, 200.0) {
            assert!(reversed, "should back up to a target behind it");
        }
    }
}

/// Ball shooting: from in front of the ball, from the side and from behind, the robot
/// reaches the (still) ball from behind, on the shooting line, moving along it.
#[test]
fn ball_shooting_reaches_the_ball_from_behind_on_the_shooting_line() {
    let p = DriveParams::new(1000.0);
    let ball = Vec2::new(200.0, -150.0);
    let target = Vec2::new(1120.0, 0.0);
    let u = (target - ball).normalized_or(Vec2::ZERO);
    let starts = [
        Bot::new(600.0, -100.0, 1.0), // in front of the ball (between ball and goal)
        Bot::new(200.0, 400.0, 0.0),  // beside
        Bot::new(-500.0, -400.0, 2.5), // behind, off the line
        Bot::new(350.0, -160.0, 0.0), // just in front, almost touching
    ];
    for start in starts {
        let mut mem = DriveMemory::default();
        let mut contact: Option<(Pose, f32)> = None;
        run(
            start,
            5.0,
            |pose| {
                shoot(
                    &G,
                    pose,
                    ball,
                    Vec2::ZERO,
                    target,
                    &Obstacles::new(),
                    true,
                    &mut mem,
                    &p,
                )
            },
            |b, _| {
                let d = b.pose.pos.dist(ball);
                if contact.is_none() && d < BALL_CONTACT_MM + 2.0 {
                    contact = Some((b.pose, (b.left + b.right) / 2.0));
                }
            },
        );
        let (pose, v) = contact.unwrap_or_else(|| panic!("{start:?}: never reached the ball"));
        let rel = pose.pos - ball;
        let behind = rel.dot(u);
        let lateral = u.cross(rel).abs();
        let along = wrap_half_turn(pose.heading_rad - u.angle()).abs();
        assert!(
            behind < -BALL_CONTACT_MM * 0.8,
            "{start:?}: not behind ({behind})"
        );
        assert!(lateral < 25.0, "{start:?}: off the line by {lateral} mm");
        assert!(
            along < 0.3,
            "{start:?}: heading off the line by {along} rad"
        );
        // Moving towards the ball: forwards if facing along u, backwards if facing away.
        let facing = Vec2::from_angle(pose.heading_rad).dot(u).signum();
        assert!(v * facing > 200.0, "{start:?}: arrived at {v} mm/s");
    }
}

/// Obstacle avoidance keeps a clearance from a robot standing on the straight path, and
/// still reaches the target.
#[test]
fn obstacle_avoidance_keeps_clearance_from_a_robot_on_the_path() {
    let p = DriveParams::new(1200.0);
    let obstacle = Vec2::new(0.0, 10.0);
    for (start, goal) in [
        (Bot::new(-600.0, 0.0, 0.0), Vec2::new(600.0, 0.0)),
        (Bot::new(500.0, 400.0, 3.0), Vec2::new(-500.0, -380.0)),
        (Bot::new(0.0, -600.0, 1.57), Vec2::new(0.0, 600.0)),
    ] {
        let mut obs = Obstacles::new();
        obs.push(obstacle, ROBOT_SAFETY_MM);
        let mut mem = DriveMemory::default();
        let t = Target::stop_at(goal, Facing::Free, &p);
        let mut min_d = f32::INFINITY;
        let end = run(
            start,
            5.0,
            |pose| reach(&G, pose, &t, &obs, &mut mem, &p),
            |b, _| min_d = min_d.min(b.pose.pos.dist(obstacle)),
        );
        // Two 75 mm cubes touch at most at their half diagonals: 106 mm.
        let touch = ROBOT_SIZE_MM * core::f32::consts::SQRT_2;
        assert!(min_d > touch + 10.0, "{start:?}: came within {min_d} mm");
        assert!(
            end.pose.pos.dist(goal) < 40.0,
            "{start:?}: ended {:?}",
            end.pose.pos
        );
    }
}

/// The deflection itself: a direction straight at an obstacle is turned to its tangent;
/// directions clear of it, or obstacles beyond the target, are left alone.
#[test]
fn deflection_turns_to_the_tangent_only_when_needed() {
    let mut obs = Obstacles::new();
    obs.push(Vec2::new(300.0, 0.0), 150.0);
    let far = Vec2::new(1000.0, 0.0);
    let d = deflect(Vec2::ZERO, 0.0, far, &obs);
    assert!((d.abs() - (0.5_f32).asin()).abs() < 1e-3, "{d}");
    assert_eq!(deflect(Vec2::ZERO, 1.2, far, &obs), 1.2);
    // Obstacle beyond the target.
    assert_eq!(deflect(Vec2::ZERO, 0.0, Vec2::new(100.0, 0.0), &obs), 0.0);
    // Target right next to the obstacle: its circle shrinks to leave the target outside.
    let d = deflect(Vec2::ZERO, 0.0, Vec2::new(200.0, 0.0), &obs);
    assert!(d.abs() < (100.0_f32 / 300.0).asin() + 1e-3, "{d}");
}

/// Outputs never exceed the speed limit and are finite, whatever goes in: NaN and infinite
/// positions, headings and ball, invalid flags, every team size, every phase.
#[test]
fn outputs_are_bounded_and_finite_for_any_input() {
    let mut rng = prng::XorShift64::new(0x1234_5678_9abc_def0);
    let mut rnd = move || rng.next_u64();
    let weird = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e30, -1e30, 0.0];
    for team_size in 0..=MAX_TEAM_SIZE + 2 {
        for max in [1200.0, 700.0, 5000.0, -3.0, f32::NAN] {
            let mut s = Strategy::new(StrategyConfig {
                geometry: if team_size <= 3 {
                    FieldGeometry::THREE_A_SIDE
                } else {
                    G
                },
                team_size,
                max_speed_mm_s: max,
            });
            let limit = if max.is_finite() {
                max.clamp(0.0, 1200.0)
            } else {
                0.0
            };
            for _ in 0..400 {
                let val = |r: u64| -> f32 {
                    if r.is_multiple_of(7) {
                        weird[(r / 7 % weird.len() as u64) as usize]
                    } else {
                        ((r >> 16) % 2600) as f32 - 1300.0
                    }
                };
                let mut d = Detections {
                    calibrated: (rnd() % 8 != 0) as u8,
                    ..Detections::default()
                };
                d.ball.x_mm = val(rnd());
                d.ball.y_mm = val(rnd());
                d.ball.vx_mm_s = val(rnd());
                d.ball.vy_mm_s = val(rnd());
                d.ball.valid = (rnd() % 5 != 0) as u8;
                for r in d.ours.iter_mut().chain(d.theirs.iter_mut()) {
                    r.x_mm = val(rnd());
                    r.y_mm = val(rnd());
                    r.heading_rad = val(rnd()) / 300.0;
                    r.valid = (rnd() % 4 != 0) as u8;
                }
                let game = GameState {
                    phase: (rnd() % 7) as u8,
                    ..GameState::default()
                };
                let cmd = s.decide(&d, &game, rnd() as u8);
                for w in cmd.robots {
                    for v in [w.left_mm_s, w.right_mm_s] {
                        assert!(v.is_finite() && v.abs() <= limit + 1e-3, "{v} > {limit}");
                    }
                }
                if game.phase != GamePhase::Play as u8 {
                    assert!(cmd
                        .robots
                        .iter()
                        .all(|w| w.left_mm_s == 0.0 && w.right_mm_s == 0.0));
                }
                if d.calibrated == 0 {
                    assert!(cmd.robots.iter().all(|w| w.active == 0));
                }
                assert_eq!(cmd.stamp, d.stamp);
            }
        }
    }
}

/// A robot driving at full speed at a distant target never exceeds the limit, even while
/// turning hard.
#[test]
fn wheel_speeds_respect_the_limit_while_turning() {
    let p = DriveParams::new(800.0);
    for k in 0..64 {
        let th = k as f32 * 0.1;
        let mut mem = DriveMemory::default();
        let t = Target::stop_at(Vec2::new(1000.0, 0.0), Facing::Free, &p);
        let w = reach(
            &G,
            Pose::new(-800.0, 300.0, th),
            &t,
            &Obstacles::new(),
            &mut mem,
            &p,
        );
        assert!(w.left_mm_s.abs() <= 800.0 + 1e-3 && w.right_mm_s.abs() <= 800.0 + 1e-3);
    }
}
