//! Headless matches: field-sim's [`World`] and the strategy library in one process, no
//! clock, no IPC, no rendering — as fast as the machine goes. The trainer, the experiments
//! and the tests all play through [`play_round`].
//!
//! What is the same as the live stack: the physics code and its step ([`physics_step_ns`],
//! `physics.rate_hz` of `config/stack.toml`), the referee, the opponents deciding at the
//! camera rate, [`Strategy::decide`] at the camera rate (60 Hz), and control's speed and
//! acceleration limits (`control::limit_speed`, `control::limit_accel` with the limits of
//! `config/stack.toml`, [`ControlLimits`]).
//!
//! What stands in for the rest ([`VisionModel`]):
//! * **vision** is the ground truth plus Gaussian noise, per axis, with standard deviations
//!   chosen so that the 99th percentile of the error matches the live stack's measured
//!   p99 (`vision_error` in `summary.json` of `soccer run --duration 60 --opponent still`,
//!   the median of four runs: ball 1.9 mm, robots 0.85 mm, heading 1.5°; the measured p50
//!   of 0.1–0.2 mm is below what this Gaussian gives, so the noise is on the pessimistic
//!   side). Velocities and turn rates are what vision's own tracker ([`vision::Track`],
//!   the live Kalman filters) makes of those noisy positions frame by frame
//!   ([`ModelVision`]), as in the live stack. Until this model they were the truth's (each
//!   robot's from its wheel speeds), which is wrong exactly where play gets stuck: a robot
//!   pushing against a wall or the ball reports its wheels' speed while it does not move
//!   (recorded live matches: the wheel speeds' error against the motion is 495–1003 mm/s
//!   at p90, the live tracker's 58–69 mm/s; README, "Headless training"). Every object
//!   is seen in every frame.
//! * **latency**: a command computed from a frame captured at `t` drives the wheels from
//!   `t + delay` until the next command, with a constant delay of
//!   [`DEFAULT_PIPELINE_DELAY_NS`] = 4 ms: the live stack's measured capture → wheels
//!   latency (the p50 of `capture_to_robot` in `summary.json` of a 60 s default run on an
//!   idle machine, 4.07 ms: capture to the first SRP frame of the command accepted by the
//!   robot, so the radio's 2.8 ms included; 6 ms on the same machine loaded by two
//!   builds; before, 10 ms, a round figure above the few ms then measured). Every robot's
//!   link is up.
//!
//! Our team is either the strategy with a [`FormationPolicy`] ([`OurTeam::Strategy`]) or
//! one of the built-in opponents playing on our side ([`OurTeam::Builtin`], for comparing
//! built-in teams with each other): it sees the mirror image of the ground truth
//! (x → −x, left and right wheels swapped), exactly and without delay, as the opponents do.
//!
//! A round is one half of `round_minutes` of match clock (time in play); stoppages add
//! simulated time. The per-step loop does not allocate.

use std::path::Path;

use field_sim::opponents::{mirrored, OpponentKind, Opponents, Paced};
use field_sim::physics::Team;
use field_sim::rng::Rng as SimRng;
use field_sim::world::{World, WorldConfig, WorldError};
use runtime::config::StackConfig;
use shared_types::{
    wrap_angle_f32, DetectedBall, DetectedRobot, Detections, GamePhase, GroundTruth, HopStamp,
    TruthRobot, MAX_TEAM_SIZE, MAX_WHEEL_SPEED_MM_S,
};
use strategy::learned::FormationPolicy;
use strategy::{Strategy, StrategyConfig};
use vision::{Track, TrackParams};

/// The camera period (60 Hz, `camera.rate_hz` of `config/stack.toml`; a test checks they
/// agree). The opponents decide at it too.
pub const CAMERA_PERIOD_NS: u64 = 1_000_000_000 / 60;
/// Capture → wheels delay of the vision model (the measured `capture_to_robot` p50).
pub const DEFAULT_PIPELINE_DELAY_NS: u64 = 4_000_000;

/// The shipped stack config, compiled in: the trainer plays with its control limits.
const SHIPPED_CONFIG: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../config/stack.toml"
));

/// The shipped config, parsed once.
fn shipped() -> &'static StackConfig {
    static SHIPPED: std::sync::OnceLock<StackConfig> = std::sync::OnceLock::new();
    SHIPPED.get_or_init(|| {
        let file = Path::new("config/stack.toml");
        StackConfig::parse(file, SHIPPED_CONFIG)
            .and_then(|c| c.validate(file).map(|()| c))
            .unwrap_or_else(|e| panic!("the shipped config is valid: {e}"))
    })
}

/// The physics step: the live stack's, `physics.rate_hz` of the shipped `config/stack.toml`.
pub fn physics_step_ns() -> u64 {
    1_000_000_000 / u64::from(shipped().physics.rate_hz)
}

/// control's wheel limits, as a stack config sets them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlLimits {
    /// `control.max_speed_mm_s`.
    pub max_speed_mm_s: f32,
    /// `control.max_accel_mm_s2`.
    pub max_accel_mm_s2: f32,
}

impl ControlLimits {
    /// The limits `config` gives control.
    pub fn of(config: &StackConfig) -> ControlLimits {
        ControlLimits {
            max_speed_mm_s: config.control.max_speed_mm_s,
            max_accel_mm_s2: config.control.max_accel_mm_s2,
        }
    }

    /// The limits of the shipped `config/stack.toml` (read when the trainer is built, so
    /// they cannot drift from what the live stack runs with).
    pub fn shipped() -> ControlLimits {
        ControlLimits::of(shipped())
    }
}
/// Frames in flight at most (delays up to 4 camera periods).
const QUEUE: usize = 5;

/// The standard normal's 99th percentile of |x| (two-sided).
const P99_OF_NORMAL: f32 = 2.576;

/// How vision is modelled: ground truth plus noise, delivered late.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisionModel {
    /// Standard deviation of the ball's position error, per axis.
    pub ball_sigma_mm: f32,
    /// Standard deviation of a robot's position error, per axis.
    pub robot_sigma_mm: f32,
    /// Standard deviation of a robot's heading error.
    pub heading_sigma_rad: f32,
    /// Capture → wheels delay; at most 4 camera periods.
    pub delay_ns: u64,
}

impl VisionModel {
    /// The live stack's measured p99 errors (ball 1.9 mm, robots 0.85 mm, heading 1.5°)
    /// and the 4 ms delay.
    pub const MEASURED: VisionModel = VisionModel {
        ball_sigma_mm: 1.9 / P99_OF_NORMAL,
        robot_sigma_mm: 0.85 / P99_OF_NORMAL,
        heading_sigma_rad: 1.5 * core::f32::consts::PI / 180.0 / P99_OF_NORMAL,
        delay_ns: DEFAULT_PIPELINE_DELAY_NS,
    };

    /// Ground truth, on time.
    pub const PERFECT: VisionModel = VisionModel {
        ball_sigma_mm: 0.0,
        robot_sigma_mm: 0.0,
        heading_sigma_rad: 0.0,
        delay_ns: 0,
    };
}

impl Default for VisionModel {
    fn default() -> Self {
        VisionModel::MEASURED
    }
}

/// One round.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundConfig {
    /// Robots per team.
    pub team_size: usize,
    /// The opposing team.
    pub opponent: OpponentKind,
    /// Match clock of the round.
    pub round_minutes: f64,
    /// Seed of the world and of the vision noise.
    pub seed: u64,
    /// The vision model.
    pub vision: VisionModel,
    /// control's limits on our wheels.
    pub limits: ControlLimits,
}

impl RoundConfig {
    /// 5-vs-5 against `opponent`, the measured vision model.
    pub fn new(opponent: OpponentKind, round_minutes: f64, seed: u64) -> RoundConfig {
        RoundConfig {
            team_size: 5,
            opponent,
            round_minutes,
            seed,
            vision: VisionModel::MEASURED,
            limits: ControlLimits::shipped(),
        }
    }
}

/// Who plays for us.
pub enum OurTeam<'a> {
    /// The strategy, its formation and defender position from `policy` (which learns, if it
    /// is a learning policy, and keeps what it learnt across rounds).
    Strategy(&'a mut FormationPolicy),
    /// A built-in team, mirrored onto our side.
    Builtin(OpponentKind),
}

/// What a round gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RoundResult {
    /// Goals for us.
    pub goals_for: u32,
    /// Goals against.
    pub goals_against: u32,
    /// Simulated time, stoppages included.
    pub sim_ns: u64,
    /// Physics steps.
    pub steps: u64,
    /// Free balls called.
    pub free_balls: u32,
    /// Team commands computed (strategy teams).
    pub frames: u64,
}

/// The seed of round `round` (from 0) of a run seeded `seed` (SplitMix64 of both).
pub fn round_seed(seed: u64, round: u64) -> u64 {
    prng::mix64(
        seed.wrapping_mul(prng::GOLDEN_GAMMA)
            .wrapping_add(round.wrapping_add(1).wrapping_mul(0xD1B5_4A32_D192_ED03)),
    )
}

/// The model's vision: each object's measured position is its ground truth plus the noise
/// of [`VisionModel`], and vision's own tracker ([`vision::Track`], the live stack's Kalman
/// filters with their parameters, one per object) turns the measurements of consecutive
/// frames into the velocities and turn rates the detections carry, as in the live stack.
/// The positions and headings passed on are the measurements: their error is already the
/// measured error of the live tracker's output.
pub struct ModelVision {
    model: VisionModel,
    rng: SimRng,
    ball: Track,
    ours: [Track; MAX_TEAM_SIZE],
    theirs: [Track; MAX_TEAM_SIZE],
}

impl ModelVision {
    /// Nothing tracked yet; the noise drawn from `seed`.
    pub fn new(model: VisionModel, seed: u64) -> ModelVision {
        ModelVision {
            model,
            rng: SimRng::new(seed),
            ball: Track::new(TrackParams::BALL),
            ours: [Track::new(TrackParams::ROBOT); MAX_TEAM_SIZE],
            theirs: [Track::new(TrackParams::ROBOT); MAX_TEAM_SIZE],
        }
    }

    fn noise(&mut self, sigma: f32) -> f32 {
        if sigma > 0.0 {
            sigma * self.rng.normal_f32()
        } else {
            0.0
        }
    }

    /// The detections of the camera frame `frame_no`, captured `CAMERA_PERIOD_NS` after the
    /// previous one (the first starts every track).
    pub fn detect(&mut self, t: &GroundTruth, frame_no: u64, capture_ns: u64) -> Detections {
        let v = self.model;
        let ball = [
            t.ball.x_mm + self.noise(v.ball_sigma_mm),
            t.ball.y_mm + self.noise(v.ball_sigma_mm),
        ];
        self.ball.predict(Some(FRAME_DT_S));
        self.ball.update(ball.map(f64::from), 0.0, true);
        let (vx_mm_s, vy_mm_s) = velocity(&self.ball);
        let mut d = Detections {
            stamp: HopStamp {
                frame_no,
                capture_ns,
                ..HopStamp::default()
            },
            ball: DetectedBall {
                x_mm: ball[0],
                y_mm: ball[1],
                vx_mm_s,
                vy_mm_s,
                valid: 1,
                ..DetectedBall::default()
            },
            calibrated: 1,
            ..Detections::default()
        };
        let n = (t.team_size as usize).min(MAX_TEAM_SIZE);
        for i in 0..n {
            d.ours[i] = self.robot(&t.ours[i], i, false);
            d.theirs[i] = self.robot(&t.theirs[i], i, true);
        }
        d
    }

    fn robot(&mut self, r: &TruthRobot, id: usize, theirs: bool) -> DetectedRobot {
        let v = self.model;
        let x_mm = r.x_mm + self.noise(v.robot_sigma_mm);
        let y_mm = r.y_mm + self.noise(v.robot_sigma_mm);
        let heading_rad = wrap_angle_f32(r.heading_rad + self.noise(v.heading_sigma_rad));
        let track = if theirs {
            &mut self.theirs[id]
        } else {
            &mut self.ours[id]
        };
        track.predict(Some(FRAME_DT_S));
        track.update(
            [f64::from(x_mm), f64::from(y_mm)],
            f64::from(heading_rad),
            true,
        );
        let (vx_mm_s, vy_mm_s) = velocity(track);
        DetectedRobot {
            x_mm,
            y_mm,
            heading_rad,
            vx_mm_s,
            vy_mm_s,
            omega_rad_s: track.state().map_or(0.0, |s| s.omega_rad_s as f32),
            id: id as u8,
            valid: 1,
            frames_unseen: 0,
            _reserved: 0,
        }
    }
}

/// The time between two camera frames, as the tracker takes it.
const FRAME_DT_S: f64 = CAMERA_PERIOD_NS as f64 * 1e-9;

/// A track's velocity (0 before its first measurement).
fn velocity(track: &Track) -> (f32, f32) {
    track
        .state()
        .map_or((0.0, 0.0), |s| (s.vx_mm_s as f32, s.vy_mm_s as f32))
}

/// Frames captured and not yet delivered, oldest first.
struct FrameQueue {
    items: [(u64, Detections); QUEUE],
    head: usize,
    len: usize,
}

impl FrameQueue {
    fn new() -> FrameQueue {
        FrameQueue {
            items: [(0, Detections::default()); QUEUE],
            head: 0,
            len: 0,
        }
    }

    fn push(&mut self, due_ns: u64, det: Detections) {
        if self.len == QUEUE {
            // Cannot happen with a delay of at most four periods; drop the oldest.
            self.head = (self.head + 1) % QUEUE;
            self.len -= 1;
        }
        self.items[(self.head + self.len) % QUEUE] = (due_ns, det);
        self.len += 1;
    }

    fn pop_due(&mut self, now_ns: u64) -> Option<Detections> {
        if self.len > 0 && self.items[self.head].0 <= now_ns {
            let d = self.items[self.head].1;
            self.head = (self.head + 1) % QUEUE;
            self.len -= 1;
            Some(d)
        } else {
            None
        }
    }
}

/// Plays one round. `progress` is called about once per simulated second with the
/// simulated time so far.
pub fn play_round(
    cfg: &RoundConfig,
    team: OurTeam<'_>,
    progress: &mut dyn FnMut(u64),
) -> Result<RoundResult, WorldError> {
    let mut wc = WorldConfig::new(cfg.team_size, cfg.opponent, cfg.seed);
    wc.opponent_period_ns = CAMERA_PERIOD_NS;
    wc.referee.halves = 1;
    wc.referee.half_length_s = (cfg.round_minutes * 60.0) as f32;
    let mut world = World::new(wc)?;
    world.set_team_ready(true);
    let n = cfg.team_size.min(MAX_TEAM_SIZE);
    let mut result = RoundResult::default();
    let step_ns = physics_step_ns();
    // The step, and how many make a simulated second (for `progress`).
    let pace = (step_ns as f32 * 1e-9, 1_000_000_000 / step_ns);
    let mut wheels = [[0.0f32; 2]; MAX_TEAM_SIZE];

    match team {
        OurTeam::Strategy(policy) => {
            let mut strategy = Strategy::new(StrategyConfig {
                geometry: world.config().geometry,
                team_size: n,
                max_speed_mm_s: cfg.limits.max_speed_mm_s,
            });
            strategy.set_choice(policy.choice());
            let in_play_mask = ((1u16 << n) - 1) as u8;
            let mut camera =
                ModelVision::new(cfg.vision, cfg.seed ^ 0x005E_ED0F_u64.rotate_left(40));
            let mut queue = FrameQueue::new();
            let delay = cfg.vision.delay_ns.min(4 * CAMERA_PERIOD_NS);
            let mut next_capture_ns = 0u64;
            let mut frame_no = 0u64;
            let mut last_sent = [[0.0f32; 2]; MAX_TEAM_SIZE];
            let mut last_sent_ns: Option<u64> = None;
            while world.phase() != GamePhase::Halt {
                let now = world.sim_time_ns();
                if now >= next_capture_ns {
                    frame_no += 1;
                    let det = camera.detect(&world.truth(), frame_no, now);
                    queue.push(now + delay, det);
                    next_capture_ns += CAMERA_PERIOD_NS;
                }
                while let Some(det) = queue.pop_due(now) {
                    let game = world.game_state();
                    let cmd = strategy.decide(&det, &game, in_play_mask);
                    let choice = policy.on_frame(&det, &game, strategy.last_assignment());
                    strategy.set_choice(choice);
                    let dt = last_sent_ns.map_or(0.1, |t| ((now - t) as f32 * 1e-9).min(0.1));
                    last_sent_ns = Some(now);
                    for i in 0..n {
                        let w = &cmd.robots[i];
                        let target = if w.active == 1 {
                            [w.left_mm_s, w.right_mm_s]
                        } else {
                            [0.0; 2]
                        };
                        let target = control::limit_speed(target, cfg.limits.max_speed_mm_s);
                        let w = control::limit_accel(
                            last_sent[i],
                            target,
                            cfg.limits.max_accel_mm_s2 * dt,
                        );
                        last_sent[i] = w;
                        wheels[i] = w;
                    }
                    result.frames += 1;
                }
                step(&mut world, pace, &wheels, &mut result, progress);
            }
            policy.end_episode();
        }
        OurTeam::Builtin(kind) => {
            let mut ours = Paced::new(
                Opponents::new(kind, world.config().geometry, n),
                CAMERA_PERIOD_NS,
            );
            while world.phase() != GamePhase::Halt {
                let view = mirrored(&world.truth());
                let refs = ours.wheel_refs(&view, world.phase());
                for i in 0..n {
                    wheels[i] = [
                        refs[i][1].clamp(-MAX_WHEEL_SPEED_MM_S, MAX_WHEEL_SPEED_MM_S),
                        refs[i][0].clamp(-MAX_WHEEL_SPEED_MM_S, MAX_WHEEL_SPEED_MM_S),
                    ];
                }
                step(&mut world, pace, &wheels, &mut result, progress);
            }
        }
    }
    let gs = world.game_state();
    result.free_balls = gs.free_balls;
    debug_assert_eq!(
        (gs.score_us, gs.score_them),
        (result.goals_for, result.goals_against)
    );
    Ok(result)
}

fn step(
    world: &mut World,
    (dt_s, steps_per_s): (f32, u64),
    wheels: &[[f32; 2]; MAX_TEAM_SIZE],
    result: &mut RoundResult,
    progress: &mut dyn FnMut(u64),
) {
    let ev = world.step(dt_s, wheels);
    result.steps += 1;
    result.sim_ns = world.sim_time_ns();
    match ev.goal {
        Some(Team::Us) => result.goals_for += 1,
        Some(Team::Them) => result.goals_against += 1,
        None => {}
    }
    if result.steps.is_multiple_of(steps_per_s) {
        progress(result.sim_ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_period_and_the_physics_step_are_the_shipped_configs() {
        let c = shipped();
        assert_eq!(
            CAMERA_PERIOD_NS,
            1_000_000_000 / u64::from(c.camera.rate_hz)
        );
        assert_eq!(
            physics_step_ns() * u64::from(c.physics.rate_hz),
            1_000_000_000
        );
    }

    #[test]
    fn frames_are_delivered_in_order_after_the_delay() {
        let mut q = FrameQueue::new();
        for k in 0..3u64 {
            let mut d = Detections::default();
            d.stamp.frame_no = k;
            q.push(10 + k * 16, d);
        }
        assert!(q.pop_due(9).is_none());
        assert_eq!(q.pop_due(26).unwrap().stamp.frame_no, 0);
        assert_eq!(q.pop_due(26).unwrap().stamp.frame_no, 1);
        assert!(q.pop_due(26).is_none());
        assert_eq!(q.pop_due(100).unwrap().stamp.frame_no, 2);
    }

    #[test]
    fn round_seeds_differ() {
        assert_ne!(round_seed(1, 0), round_seed(1, 1));
        assert_ne!(round_seed(1, 0), round_seed(2, 0));
        assert_eq!(round_seed(7, 3), round_seed(7, 3));
    }

    /// A robot pushing against a wall (wheels at 1000 mm/s, not moving) is seen standing;
    /// one carried along at 500 mm/s with its wheels at 0 is seen moving. Both are what
    /// the live tracker reports, and both are wrong if the velocity comes from the wheels.
    #[test]
    fn the_model_reports_how_robots_move_not_how_their_wheels_turn() {
        let mut camera = ModelVision::new(VisionModel::MEASURED, 7);
        let mut t = GroundTruth {
            team_size: 2,
            ..GroundTruth::default()
        };
        t.ours[0] = TruthRobot {
            x_mm: 1000.0,
            left_mm_s: 1000.0,
            right_mm_s: 1000.0,
            ..TruthRobot::default()
        };
        // Means over the second half second (the tracker's velocity noise is about 30 mm/s
        // per frame with these position errors).
        let (mut blocked, mut carried) = ([0.0f32; 2], [0.0f32; 2]);
        for k in 0..60u64 {
            t.ours[1].x_mm = -500.0 + 500.0 * (k * CAMERA_PERIOD_NS) as f32 * 1e-9;
            let d = camera.detect(&t, k + 1, k * CAMERA_PERIOD_NS);
            if k >= 30 {
                for (m, r) in [(&mut blocked, &d.ours[0]), (&mut carried, &d.ours[1])] {
                    m[0] += r.vx_mm_s / 30.0;
                    m[1] += r.vy_mm_s / 30.0;
                }
            }
        }
        assert!(
            blocked[0].hypot(blocked[1]) < 20.0,
            "blocked robot seen at {blocked:?} mm/s"
        );
        assert!(
            (carried[0] - 500.0).abs() < 20.0,
            "carried robot seen at {carried:?} mm/s"
        );
        assert!(
            carried[1].abs() < 20.0,
            "carried robot seen at {carried:?} mm/s"
        );
    }

    #[test]
    fn the_vision_model_matches_the_measured_p99() {
        let v = VisionModel::MEASURED;
        assert!((v.ball_sigma_mm * P99_OF_NORMAL - 1.9).abs() < 1e-5);
        assert!((v.robot_sigma_mm * P99_OF_NORMAL - 0.85).abs() < 1e-5);
        assert!((v.heading_sigma_rad * P99_OF_NORMAL - 1.5f32.to_radians()).abs() < 1e-6);
        assert_eq!(v.delay_ns, 4_000_000);
    }
}
