//! [`World`]: physics, referee and opponents tied together, stepped with a time the caller
//! passes in. A pure library: no clock, no threads, no IPC, no allocation after
//! [`World::new`]; deterministic given [`WorldConfig::seed`] and the inputs.
//!
//! One [`World::step`]:
//! 1. the opponents compute their wheel references from the ground truth when a decision
//!    is due ([`WorldConfig::opponent_period_ns`], the camera's period: they see the field
//!    as often as our team does) and hold them between decisions (zero outside Play);
//! 2. the physics advances with our references exactly as given (the world never overrides
//!    our commands) and theirs;
//! 3. the referee judges the new state; on entering Kickoff every robot is teleported to its
//!    kickoff position (wheel speeds zeroed, references kept) and the ball to the centre;
//!    on a free ball the ball goes to the nearest free-ball spot and robots near it are
//!    moved away (again when play resumes).

use shared_types::{
    FieldGeometry, GamePhase, GameState, GroundTruth, TruthBall, TruthRobot, MAX_TEAM_SIZE,
};

use crate::opponents::{OpponentKind, Opponents, Paced};
use crate::physics::{BallState, ParamError, Physics, PhysicsParams, RobotState, Team};
use crate::referee::{kickoff_pose, PhaseChange, Placement, Referee, RefereeParams};
use crate::rng::Rng;

/// Longest step the world takes; a longer `dt` is shortened to this.
pub const MAX_STEP_NS: u64 = 250_000_000;
/// The opponents' default decision period: the default camera period (60 Hz).
pub const DEFAULT_OPPONENT_PERIOD_NS: u64 = 1_000_000_000 / 60;

/// Everything a [`World`] is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldConfig {
    /// The field.
    pub geometry: FieldGeometry,
    /// Robots per team, 1..=5.
    pub team_size: usize,
    /// The opposing team's software.
    pub opponent: OpponentKind,
    /// Seed of every random draw (placement jitter, wheel gains).
    pub seed: u64,
    /// How often the opponents decide, in simulated time (the camera period; 0: every step).
    pub opponent_period_ns: u64,
    /// Physics parameters.
    pub physics: PhysicsParams,
    /// Referee parameters.
    pub referee: RefereeParams,
}

impl WorldConfig {
    /// Defaults for `team_size`: the field for that size, default physics and referee.
    pub fn new(team_size: usize, opponent: OpponentKind, seed: u64) -> WorldConfig {
        WorldConfig {
            geometry: FieldGeometry::for_team_size(team_size),
            team_size,
            opponent,
            seed,
            opponent_period_ns: DEFAULT_OPPONENT_PERIOD_NS,
            physics: PhysicsParams::default(),
            referee: RefereeParams::default(),
        }
    }

    /// Checks the team size, the geometry and every parameter.
    pub fn validate(&self) -> Result<(), WorldError> {
        if !(1..=MAX_TEAM_SIZE).contains(&self.team_size) {
            return Err(WorldError::TeamSize(self.team_size));
        }
        let g = &self.geometry;
        let positive = [
            ("length_mm", g.length_mm),
            ("width_mm", g.width_mm),
            ("goal_width_mm", g.goal_width_mm),
            ("goal_depth_mm", g.goal_depth_mm),
            ("center_circle_radius_mm", g.center_circle_radius_mm),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0 && v <= 20_000.0) {
                return Err(WorldError::Geometry(name));
            }
        }
        if !(g.corner_mm.is_finite() && g.corner_mm >= 0.0) {
            return Err(WorldError::Geometry("corner_mm"));
        }
        if g.length_mm < 1000.0 || g.width_mm < 800.0 {
            return Err(WorldError::Geometry("length_mm/width_mm (field too small)"));
        }
        if g.goal_width_mm / 2.0 + g.corner_mm >= g.width_mm / 2.0 {
            return Err(WorldError::Geometry(
                "goal_width_mm/corner_mm (do not fit the width)",
            ));
        }
        self.physics.validate().map_err(WorldError::Physics)?;
        self.referee.validate().map_err(WorldError::Referee)?;
        Ok(())
    }
}

/// Why a [`WorldConfig`] was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// `team_size` is not 1..=5.
    #[error("team_size = {0}: expected 1 ..= 5")]
    TeamSize(usize),
    /// A field dimension is missing, negative or does not fit.
    #[error("geometry: bad `{0}`")]
    Geometry(&'static str),
    /// A physics parameter is out of range.
    #[error("physics: {0}")]
    Physics(ParamError),
    /// A referee parameter is out of range.
    #[error("referee: {0}")]
    Referee(ParamError),
}

/// What happened in one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepEvents {
    /// A goal, for this team.
    pub goal: Option<Team>,
    /// The phase changed.
    pub phase_change: Option<PhaseChange>,
    /// A free ball was called.
    pub free_ball: bool,
}

/// The simulated world.
#[derive(Debug, Clone)]
pub struct World {
    config: WorldConfig,
    physics: Physics,
    referee: Referee,
    opponents: Paced,
    placement_rng: Rng,
    sim_time_ns: u64,
    their_refs: [[f32; 2]; MAX_TEAM_SIZE],
}

fn truth_robot(r: &RobotState) -> TruthRobot {
    TruthRobot {
        x_mm: r.x_mm as f32,
        y_mm: r.y_mm as f32,
        heading_rad: r.heading_rad as f32,
        left_mm_s: r.wheel_mm_s[0] as f32,
        right_mm_s: r.wheel_mm_s[1] as f32,
        left_ref_mm_s: r.wheel_ref_mm_s[0] as f32,
        right_ref_mm_s: r.wheel_ref_mm_s[1] as f32,
        command_frame_no: 0,
    }
}

impl World {
    /// A world in PreGame with every robot at its kickoff position and the ball on the centre
    /// spot.
    pub fn new(config: WorldConfig) -> Result<World, WorldError> {
        config.validate()?;
        let mut rng = Rng::new(config.seed);
        let mut physics_rng = rng.fork();
        let placement_rng = rng.fork();
        let physics = Physics::new(
            config.geometry,
            config.physics,
            config.team_size,
            &mut physics_rng,
        );
        let referee = Referee::new(config.geometry, config.referee);
        let opponents = Paced::new(
            Opponents::new(config.opponent, config.geometry, config.team_size),
            config.opponent_period_ns,
        );
        let mut world = World {
            physics,
            referee,
            opponents,
            placement_rng,
            sim_time_ns: 0,
            their_refs: [[0.0; 2]; MAX_TEAM_SIZE],
            config,
        };
        world.place_kickoff(world.referee.kickoff_team());
        Ok(world)
    }

    /// Advances the world by `dt_s` seconds (rounded to whole nanoseconds, at most
    /// [`MAX_STEP_NS`]; NaN, ∞ or ≤ 0 does nothing) with our wheel references `[left, right]`
    /// by robot id (NaN → 0, clamped to ±`MAX_WHEEL_SPEED_MM_S`; ids ≥ team size ignored).
    pub fn step(&mut self, dt_s: f32, our_wheel_refs: &[[f32; 2]; MAX_TEAM_SIZE]) -> StepEvents {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return StepEvents::default();
        }
        let dt_ns = ((dt_s as f64) * 1e9).round().min(MAX_STEP_NS as f64) as u64;
        if dt_ns == 0 {
            return StepEvents::default();
        }
        let phase = self.referee.phase();
        // `still` commands zero, and between decisions the references are held: no need to
        // build the team's view of the world.
        self.their_refs = if self.config.opponent == OpponentKind::Still {
            [[0.0; 2]; MAX_TEAM_SIZE]
        } else if self.opponents.due(self.sim_time_ns, phase) {
            let truth = self.truth();
            self.opponents.wheel_refs(&truth, phase)
        } else if phase == GamePhase::Play {
            *self.opponents.held()
        } else {
            self.opponents.wheel_refs(&GroundTruth::default(), phase)
        };
        self.physics
            .step(dt_ns as f64 * 1e-9, our_wheel_refs, &self.their_refs);
        self.sim_time_ns = self.sim_time_ns.saturating_add(dt_ns);
        let b = *self.physics.ball();
        let out = self.referee.update(dt_ns, [b.x_mm as f32, b.y_mm as f32]);
        match out.placement {
            Some(Placement::Kickoff { team }) => self.place_kickoff(team),
            Some(Placement::FreeBall { spot }) => self.place_free_ball(spot),
            None => {}
        }
        StepEvents {
            goal: out.goal,
            phase_change: out.phase_change,
            free_ball: out.free_ball,
        }
    }

    /// Ground truth now. `frame_no`, `capture_ns` and `command_frame_no` are left 0 for the
    /// caller; entries beyond the team size are zero.
    pub fn truth(&self) -> GroundTruth {
        let b = self.physics.ball();
        let mut t = GroundTruth {
            sim_time_ns: self.sim_time_ns,
            ball: TruthBall {
                x_mm: b.x_mm as f32,
                y_mm: b.y_mm as f32,
                vx_mm_s: b.vx_mm_s as f32,
                vy_mm_s: b.vy_mm_s as f32,
            },
            team_size: self.config.team_size as u8,
            ..GroundTruth::default()
        };
        for i in 0..self.config.team_size {
            t.ours[i] = truth_robot(self.physics.robot(Team::Us, i));
            t.theirs[i] = truth_robot(self.physics.robot(Team::Them, i));
        }
        t
    }

    /// The referee's state, stamped with the simulated time.
    pub fn game_state(&self) -> GameState {
        self.referee.game_state(self.sim_time_ns)
    }

    /// The referee's phase.
    pub fn phase(&self) -> GamePhase {
        self.referee.phase()
    }

    /// Simulated time since start.
    pub fn sim_time_ns(&self) -> u64 {
        self.sim_time_ns
    }

    /// Our team is (not) ready: in PreGame, ready starts the match at the next step.
    pub fn set_team_ready(&mut self, ready: bool) {
        self.referee.set_team_ready(ready);
    }

    /// Halts the match for good (reported as a phase change by the next step).
    pub fn halt(&mut self) {
        self.referee.halt();
    }

    /// The configuration.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// The physics (read only).
    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    /// The physics, to set up scenes (tests, scenarios). Not for the control path.
    pub fn physics_mut(&mut self) -> &mut Physics {
        &mut self.physics
    }

    /// The referee.
    pub fn referee(&self) -> &Referee {
        &self.referee
    }

    /// The opponents.
    pub fn opponents(&self) -> &Opponents {
        self.opponents.team()
    }

    /// The opponents' wheel references of the last step.
    pub fn their_wheel_refs(&self) -> &[[f32; 2]; MAX_TEAM_SIZE] {
        &self.their_refs
    }

    /// Puts the ball at `(x, y)` with velocity `(vx, vy)` (scene setup).
    pub fn place_ball(&mut self, x_mm: f32, y_mm: f32, vx_mm_s: f32, vy_mm_s: f32) {
        self.physics.set_ball(BallState {
            x_mm: x_mm as f64,
            y_mm: y_mm as f64,
            vx_mm_s: vx_mm_s as f64,
            vy_mm_s: vy_mm_s as f64,
        });
    }

    /// Teleports a robot (scene setup): wheels zeroed, references kept.
    pub fn place_robot(&mut self, team: Team, index: usize, x_mm: f32, y_mm: f32, heading: f32) {
        self.physics
            .place_robot(team, index, x_mm as f64, y_mm as f64, heading as f64);
    }

    fn jitter(&mut self, sigma: f32) -> f64 {
        if sigma > 0.0 {
            (self.placement_rng.normal_f32().clamp(-3.0, 3.0) * sigma) as f64
        } else {
            0.0
        }
    }

    fn place_kickoff(&mut self, kicking: Team) {
        let g = self.config.geometry;
        let sigma_mm = self.config.referee.placement_jitter_mm;
        let sigma_rad = self.config.referee.placement_jitter_rad;
        for team in [Team::Us, Team::Them] {
            for i in 0..self.config.team_size {
                let [x, y, h] = kickoff_pose(&g, team, i, team == kicking);
                let x = x as f64 + self.jitter(sigma_mm);
                let y = y as f64 + self.jitter(sigma_mm);
                let h = h as f64 + self.jitter(sigma_rad);
                self.physics.place_robot(team, i, x, y, h);
            }
        }
        self.physics.set_ball(BallState::default());
        self.physics.resolve_overlaps();
    }

    fn place_free_ball(&mut self, spot: [f32; 2]) {
        let (sx, sy) = (spot[0] as f64, spot[1] as f64);
        self.physics.set_ball(BallState {
            x_mm: sx,
            y_mm: sy,
            ..BallState::default()
        });
        let clear = self.config.referee.free_ball_clear_mm as f64;
        for team in [Team::Us, Team::Them] {
            for i in 0..self.config.team_size {
                let r = *self.physics.robot(team, i);
                let (dx, dy) = (r.x_mm - sx, r.y_mm - sy);
                let d = (dx * dx + dy * dy).sqrt();
                if d >= clear {
                    continue;
                }
                // Out along the line from the spot; a robot right on it goes to its own side.
                let (ux, uy) = if d > 1.0 {
                    (dx / d, dy / d)
                } else {
                    (-team.attack_sign() as f64, 0.0)
                };
                let (x, y) = (sx + ux * clear, sy + uy * clear);
                self.physics.place_robot(team, i, x, y, r.heading_rad);
            }
        }
        self.physics.resolve_overlaps();
    }
}
