//! `strategy` owns the team's decisions: the dynamic task assignment of §2.1 of the paper
//! ([`assignment`]), the helpers' formations and the defender's positions, and the basic
//! behaviours of §4 ([`behaviours`]) that turn each robot's role into wheel speeds.
//!
//! [`Strategy::decide`] is the whole per-frame step: detections, game state and the set of
//! robots in play in, one [`TeamCommand`] out. It never allocates (fixed arrays only) and
//! never panics, whatever the input: non-finite numbers, invalid detections, team sizes from
//! 0 to [`MAX_TEAM_SIZE`] (larger ones count as the maximum).
//!
//! What it must never do: read the simulator's ground truth, block, or hold state beyond the
//! small per-robot memory the behaviours need (drive hysteresis, the last command, a stall
//! watch), the current attacker (assignment hysteresis) and the last seen ball.
//!
//! Between perception and behaviours sit two small pieces of control engineering:
//! * **Latency compensation**: behaviours act on robots and ball moved forward by
//!   [`DEFAULT_LATENCY_COMPENSATION_S`] (camera exposure to wheels); the assignment uses the
//!   positions as seen, as the paper's rules say.
//! * **Stall watch**: a robot commanded to drive that does not move for [`STALL_FRAMES`]
//!   frames (pushing a robot, a wall or a squeezed ball) backs off for [`BACKOFF_FRAMES`].
//!
//! Output rules:
//! * The output stamp is a copy of the detections' stamp (the IPC glue sets the receive and
//!   publish times).
//! * Uncalibrated detections: every robot inactive (`active` 0), role none, wheels zero.
//! * A robot not in play (its `in_play_mask` bit clear, its id ≥ team size, or its detection
//!   invalid or non-finite): inactive, role none, wheels zero. It still counts as an
//!   obstacle when vision sees it.
//! * Phases other than [`GamePhase::Play`]: roles assigned and robots active, wheels zero.
//! * Every wheel speed is finite and within ±`max_speed_mm_s`.
//! * An invalid ball: the last valid ball is used (the field centre before the first one).

pub mod assignment;
pub mod behaviours;
pub mod deploy;
pub mod geom;
pub mod learned;
pub mod service;

use core::f32::consts::FRAC_PI_2;

use shared_types::{
    DefenderPosition, Detections, FieldGeometry, Formation, GamePhase, GameState, Role,
    TeamCommand, WheelCommand, MAX_TEAM_SIZE, MAX_WHEEL_SPEED_MM_S, NONE_U8,
};

use assignment::{Assignment, Scene, TaskAssigner};
use behaviours::{
    block, choose_shot_target, goalie, position_at, predict_ball, shoot, threat_block_point,
    DriveMemory, DriveParams, Facing, Obstacles, Pose, Wheels, BALL_SAFETY_MM, ROBOT_SAFETY_MM,
};
use geom::Vec2;

/// How the strategy is set up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrategyConfig {
    /// The field played on.
    pub geometry: FieldGeometry,
    /// Robots in our team (ids `0..team_size`); more than [`MAX_TEAM_SIZE`] counts as the
    /// maximum.
    pub team_size: usize,
    /// Wheel speed limit for every command; clamped to [`MAX_WHEEL_SPEED_MM_S`]. A negative
    /// or non-finite value gives 0 (robots stand still): [`StrategyConfig::validate`] reports it.
    pub max_speed_mm_s: f32,
}

/// What is wrong with a [`StrategyConfig`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StrategyConfigError {
    /// `team_size` is above [`MAX_TEAM_SIZE`].
    #[error("team_size {0} is above the maximum {MAX_TEAM_SIZE}")]
    TeamTooLarge(usize),
    /// `max_speed_mm_s` is not a positive finite number up to [`MAX_WHEEL_SPEED_MM_S`].
    #[error("max_speed_mm_s {0} must be in (0, {MAX_WHEEL_SPEED_MM_S}]")]
    BadMaxSpeed(f32),
    /// A field dimension is not positive and finite.
    #[error("field geometry has a non-positive or non-finite dimension")]
    BadGeometry,
}

impl StrategyConfig {
    /// Checks the config; [`Strategy::new`] accepts anything, but a service should refuse to
    /// start on an error.
    pub fn validate(&self) -> Result<(), StrategyConfigError> {
        if self.team_size > MAX_TEAM_SIZE {
            return Err(StrategyConfigError::TeamTooLarge(self.team_size));
        }
        let v = self.max_speed_mm_s;
        if !(v.is_finite() && v > 0.0 && v <= MAX_WHEEL_SPEED_MM_S) {
            return Err(StrategyConfigError::BadMaxSpeed(v));
        }
        let g = &self.geometry;
        let dims = [
            g.length_mm,
            g.width_mm,
            g.goal_width_mm,
            g.goal_area_depth_mm,
            g.goal_area_width_mm,
        ];
        if dims.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
            return Err(StrategyConfigError::BadGeometry);
        }
        Ok(())
    }
}

/// The team's strategy: assignment plus behaviours, one [`Strategy::decide`] per frame.
#[derive(Debug, Clone)]
pub struct Strategy {
    geometry: FieldGeometry,
    team_size: usize,
    params: DriveParams,
    assigner: TaskAssigner,
    memory: [DriveMemory; MAX_TEAM_SIZE],
    last_roles: [Role; MAX_TEAM_SIZE],
    last_ball: Vec2,
    last_assignment: Assignment,
    last_wheels: [Wheels; MAX_TEAM_SIZE],
    latency_s: f32,
    stall: [StallWatch; MAX_TEAM_SIZE],
}

/// Frames a robot may be commanded to drive without moving before it backs off (≈ 0.7 s at
/// 60 Hz).
pub const STALL_FRAMES: u16 = 40;
/// Frames a stalled robot backs off for (≈ 0.33 s at 60 Hz).
pub const BACKOFF_FRAMES: u16 = 20;
/// A robot that stays within this distance counts as not moving.
pub const STALL_RADIUS_MM: f32 = 15.0;
/// Commanded forward speeds below this do not count towards a stall.
pub const STALL_MIN_SPEED_MM_S: f32 = 250.0;

/// Detects a robot that is commanded to drive but does not move (pushing another robot, a
/// wall, a squeezed ball) and makes it back off, straight and opposite to what it was
/// commanded, for [`BACKOFF_FRAMES`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct StallWatch {
    anchor: Vec2,
    frames: u16,
    backoff: u16,
    backoff_v_mm_s: f32,
}

impl StallWatch {
    fn update(&mut self, pos: Vec2, cmd: Wheels, max_mm_s: f32) -> Wheels {
        if self.backoff > 0 {
            self.backoff -= 1;
            self.anchor = pos;
            self.frames = 0;
            return Wheels {
                left_mm_s: self.backoff_v_mm_s,
                right_mm_s: self.backoff_v_mm_s,
            };
        }
        let v = cmd.v_mm_s();
        if v.abs() > STALL_MIN_SPEED_MM_S && pos.dist(self.anchor) < STALL_RADIUS_MM {
            self.frames = self.frames.saturating_add(1);
        } else {
            self.anchor = pos;
            self.frames = 0;
        }
        if self.frames >= STALL_FRAMES {
            self.frames = 0;
            self.backoff = BACKOFF_FRAMES;
            self.backoff_v_mm_s = -v.signum() * 0.6 * max_mm_s;
        }
        cmd
    }
}

/// Default look-ahead of [`Strategy::set_latency_compensation_s`]: about camera exposure to
/// wheels (pipeline, radio, motor lag).
pub const DEFAULT_LATENCY_COMPENSATION_S: f32 = 0.06;
/// Tracker velocities above this are not trusted (treated as unknown).
pub const MAX_TRACKED_SPEED_MM_S: f32 = 8000.0;

/// Default attacker hysteresis used by [`Strategy`] (see
/// [`TaskAssigner::set_attacker_hysteresis_mm`]).
pub const DEFAULT_ATTACKER_HYSTERESIS_MM: f32 = 70.0;

impl Strategy {
    /// A strategy with the Normal formation and the Middle defender position.
    pub fn new(config: StrategyConfig) -> Strategy {
        let v = config.max_speed_mm_s;
        let max = if v.is_finite() {
            v.clamp(0.0, MAX_WHEEL_SPEED_MM_S)
        } else {
            0.0
        };
        let mut assigner = TaskAssigner::new(config.geometry);
        assigner.set_attacker_hysteresis_mm(DEFAULT_ATTACKER_HYSTERESIS_MM);
        Strategy {
            geometry: config.geometry,
            team_size: config.team_size.min(MAX_TEAM_SIZE),
            params: DriveParams::new(max),
            assigner,
            memory: [DriveMemory::default(); MAX_TEAM_SIZE],
            last_roles: [Role::None; MAX_TEAM_SIZE],
            last_ball: Vec2::ZERO,
            last_assignment: Assignment::empty(Formation::Normal, DefenderPosition::Middle),
            last_wheels: [Wheels::STOP; MAX_TEAM_SIZE],
            latency_s: DEFAULT_LATENCY_COMPENSATION_S,
            stall: [StallWatch::default(); MAX_TEAM_SIZE],
        }
    }

    /// How far ahead (s) the behaviours look: robots and ball are moved forward by this much
    /// before deciding (robots by the mean of the tracker's velocity and the last command,
    /// the ball by [`behaviours::predict_ball`]). 0 disables it; clamped to 0..=0.5 s.
    pub fn set_latency_compensation_s(&mut self, latency_s: f32) {
        self.latency_s = if latency_s.is_finite() {
            latency_s.clamp(0.0, 0.5)
        } else {
            0.0
        };
    }

    /// A robot's pose moved forward by the latency compensation.
    fn predicted_pose(&self, id: usize, pos: Vec2, r: &shared_types::DetectedRobot) -> Pose {
        let heading = r.heading_rad;
        let cmd = self.last_wheels[id];
        let cmd_v = Vec2::from_angle(heading) * cmd.v_mm_s();
        let cmd_w = cmd.omega_rad_s();
        let tracked = Vec2::new(r.vx_mm_s, r.vy_mm_s);
        let (v, w) = if tracked.is_finite()
            && tracked.norm() < MAX_TRACKED_SPEED_MM_S
            && r.omega_rad_s.is_finite()
            && r.omega_rad_s.abs() < 100.0
        {
            ((tracked + cmd_v) * 0.5, 0.5 * (r.omega_rad_s + cmd_w))
        } else {
            (cmd_v, cmd_w)
        };
        let t = self.latency_s;
        Pose {
            pos: pos + v * t,
            heading_rad: geom::wrap_angle(heading + w * t),
        }
    }

    /// The formation the helpers take from the next frame on.
    pub fn set_formation(&mut self, formation: Formation) {
        self.assigner.set_formation(formation);
    }

    /// The current formation.
    pub fn formation(&self) -> Formation {
        self.assigner.formation()
    }

    /// The defender position from the next frame on.
    pub fn set_defender_position(&mut self, position: DefenderPosition) {
        self.assigner.set_defender_position(position);
    }

    /// The current defender position.
    pub fn defender_position(&self) -> DefenderPosition {
        self.assigner.defender_position()
    }

    /// The formation and defender position from the next frame on (what a
    /// [`learned::FormationPolicy`] chose).
    pub fn set_choice(&mut self, choice: learned::Choice) {
        self.set_formation(choice.formation);
        self.set_defender_position(choice.defender);
    }

    /// Whether the last [`Strategy::decide`] picked a different attacker than the one before.
    pub fn attacker_changed(&self) -> bool {
        self.assigner.attacker_changed()
    }

    /// How much closer a challenger must be to take the attacker role; 0 is the paper's rule
    /// exactly. Default [`DEFAULT_ATTACKER_HYSTERESIS_MM`].
    pub fn set_attacker_hysteresis_mm(&mut self, margin_mm: f32) {
        self.assigner.set_attacker_hysteresis_mm(margin_mm);
    }

    /// The assignment of the last [`Strategy::decide`].
    pub fn last_assignment(&self) -> &Assignment {
        &self.last_assignment
    }

    /// The drive tuning (speed limit, gains), for inspection.
    pub fn drive_params(&self) -> &DriveParams {
        &self.params
    }

    /// The field.
    pub fn geometry(&self) -> &FieldGeometry {
        &self.geometry
    }

    /// One frame: roles and wheel speeds for every robot. See the crate docs for the rules.
    pub fn decide(&mut self, det: &Detections, game: &GameState, in_play_mask: u8) -> TeamCommand {
        let mut out = TeamCommand {
            stamp: det.stamp,
            formation: self.formation() as u8,
            defender_position: self.defender_position() as u8,
            attacker: NONE_U8,
            ..TeamCommand::default()
        };
        if det.calibrated == 0 {
            self.last_assignment = Assignment::empty(self.formation(), self.defender_position());
            self.last_roles = [Role::None; MAX_TEAM_SIZE];
            self.last_wheels = [Wheels::STOP; MAX_TEAM_SIZE];
            return out;
        }

        let g = self.geometry;
        let raw_ball = Vec2::new(det.ball.x_mm, det.ball.y_mm);
        let ball_ok = det.ball.valid != 0 && raw_ball.is_finite();
        if ball_ok {
            self.last_ball = raw_ball;
        }
        let seen_ball = self.last_ball;
        let ball_vel = Vec2::new(det.ball.vx_mm_s, det.ball.vy_mm_s);
        let ball_vel =
            if ball_ok && ball_vel.is_finite() && ball_vel.norm() < MAX_TRACKED_SPEED_MM_S {
                ball_vel
            } else {
                Vec2::ZERO
            };
        // Behaviours act on where things will be when the command takes effect.
        let ball = predict_ball(&g, seen_ball, ball_vel, self.latency_s);

        let scene = Scene::from_detections(det, in_play_mask, self.team_size, seen_ball);
        let a = self.assigner.assign(&scene);
        self.last_assignment = a;
        out.attacker = a.attacker.unwrap_or(NONE_U8);

        let play = GamePhase::from_u8(game.phase) == GamePhase::Play;
        let mut opponents = [Vec2::new(f32::NAN, f32::NAN); MAX_TEAM_SIZE];
        for (o, r) in opponents.iter_mut().zip(det.theirs.iter()) {
            if r.valid != 0 {
                *o = Vec2::new(r.x_mm, r.y_mm);
            }
        }
        let shot_target = choose_shot_target(&g, ball, &opponents);

        for id in 0..MAX_TEAM_SIZE {
            let role = a.roles[id];
            if role != self.last_roles[id] {
                self.memory[id] = DriveMemory::default();
            }
            self.last_roles[id] = role;
            self.last_wheels[id] = Wheels::STOP;
            let Some(pos) = scene.ours[id] else {
                self.stall[id] = StallWatch::default();
                continue;
            };
            let r = &det.ours[id];
            let pose = self.predicted_pose(id, pos, r);
            let mut wheels = Wheels::STOP;
            if play && pose.heading_rad.is_finite() {
                let mut obs = Obstacles::new();
                for (j, o) in det.ours.iter().enumerate().take(self.team_size) {
                    if j != id && o.valid != 0 {
                        obs.push(Vec2::new(o.x_mm, o.y_mm), ROBOT_SAFETY_MM);
                    }
                }
                for &o in &opponents {
                    obs.push(o, ROBOT_SAFETY_MM);
                }
                let mem = &mut self.memory[id];
                let p = &self.params;
                wheels = match role {
                    Role::Attacker => match threat_block_point(&g, pos, ball, ball_vel) {
                        Some(at) => block(&g, pose, at, ball_vel, &obs, mem, p),
                        None => shoot(&g, pose, ball, ball_vel, shot_target, &obs, true, mem, p),
                    },
                    Role::Goalie => goalie(&g, pose, ball, ball_vel, &obs, mem, p),
                    Role::Helper | Role::Defender => {
                        obs.push(ball, BALL_SAFETY_MM);
                        let facing = if role == Role::Helper {
                            Facing::Axis(0.0)
                        } else {
                            Facing::Axis(FRAC_PI_2)
                        };
                        let target = a.targets[id].unwrap_or(pos);
                        position_at(&g, pose, target, facing, &obs, mem, p)
                    }
                    Role::None => Wheels::STOP,
                };
            }
            if play {
                wheels = self.stall[id].update(pos, wheels, self.params.max_speed_mm_s);
            } else {
                self.stall[id] = StallWatch::default();
            }
            let w = wheels.sanitized(self.params.max_speed_mm_s);
            self.last_wheels[id] = w;
            out.robots[id] = WheelCommand {
                left_mm_s: w.left_mm_s,
                right_mm_s: w.right_mm_s,
                role: role as u8,
                active: 1,
                _reserved: [0; 2],
            };
        }
        out
    }
}
