//! The referee: the phase machine of a match over [`GamePhase`], the score, the match clock
//! and the free-ball rule. It only observes the ball and says what to place where; the
//! [`crate::world::World`] moves the bodies.
//!
//! ```text
//! PreGame ──(team ready, or pre-game timeout)──▶ Kickoff ──(kickoff_s)──▶ Play
//! Play ──(goal)──▶ Stop(goal) ──(goal_stop_s)──▶ Kickoff (by the team that conceded)
//! Play ──(ball within free_ball_motion_mm for free_ball_window_s)──▶ Stop(free ball)
//!      ──(free_ball_stop_s)──▶ Play
//! Play ──(half over)──▶ Kickoff (other team) … ──(last half over)──▶ Halt
//! any ──(halt())──▶ Halt (final)
//! ```
//!
//! A goal is the whole ball past a goal line inside the mouth: past +x counts for us, past
//! −x for them. Goals and free balls are only judged in Play; the match clock only runs in
//! Play. Each transition is taken on the first update at or after its deadline, at most one
//! per update.

use core::f32::consts::{FRAC_PI_2, PI};

use serde::Deserialize;
use shared_types::{FieldGeometry, GamePhase, GameState, BALL_RADIUS_MM, ROBOT_SIZE_MM};

use crate::physics::{check, ParamError, Team};

/// Referee parameters.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RefereeParams {
    /// PreGame ends after this long even if our team never said it is ready. Default 10 s.
    pub pregame_timeout_s: f32,
    /// Length of the Kickoff phase (robots placed, standing). Default 0.5 s.
    pub kickoff_s: f32,
    /// Stop after a goal. Default 1 s.
    pub goal_stop_s: f32,
    /// A free ball is called when the ball stays within [`Self::free_ball_motion_mm`] of one
    /// point for this long in Play. Default 5 s.
    pub free_ball_window_s: f32,
    /// See [`Self::free_ball_window_s`]. Default 20 mm.
    pub free_ball_motion_mm: f32,
    /// Stop before play resumes at the free-ball spot. Default 0.5 s.
    pub free_ball_stop_s: f32,
    /// Robots closer than this to the free-ball spot are moved out to this distance.
    /// Default 200 mm.
    pub free_ball_clear_mm: f32,
    /// Length of a half, in match-clock time. Default 300 s.
    pub half_length_s: f32,
    /// Halves in a match; after the last one the referee halts. 0: the match never ends.
    /// Default 2.
    pub halves: u32,
    /// The team that kicks off the first half; the other kicks off the second. Default us.
    pub first_kickoff: Team,
    /// Standard deviation of the placement error at kickoff (both axes). Default 2 mm.
    pub placement_jitter_mm: f32,
    /// Standard deviation of the heading error at kickoff. Default 0.02 rad.
    pub placement_jitter_rad: f32,
}

impl Default for RefereeParams {
    fn default() -> Self {
        RefereeParams {
            pregame_timeout_s: 10.0,
            kickoff_s: 0.5,
            goal_stop_s: 1.0,
            free_ball_window_s: 5.0,
            free_ball_motion_mm: 20.0,
            free_ball_stop_s: 0.5,
            free_ball_clear_mm: 200.0,
            half_length_s: 300.0,
            halves: 2,
            first_kickoff: Team::Us,
            placement_jitter_mm: 2.0,
            placement_jitter_rad: 0.02,
        }
    }
}

impl RefereeParams {
    /// Checks every parameter's range; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ParamError> {
        let in_range = |name, v: f32, lo: f32, hi: f32, expected| {
            check(name, v as f64, v >= lo && v <= hi, expected)
        };
        const DAY: f32 = 86_400.0;
        in_range(
            "pregame_timeout_s",
            self.pregame_timeout_s,
            0.0,
            DAY,
            "0 ..= 86400",
        )?;
        in_range("kickoff_s", self.kickoff_s, 0.0, 60.0, "0 ..= 60")?;
        in_range("goal_stop_s", self.goal_stop_s, 0.0, 60.0, "0 ..= 60")?;
        let w = self.free_ball_window_s;
        in_range("free_ball_window_s", w, 0.001, DAY, "0.001 ..= 86400")?;
        let m = self.free_ball_motion_mm;
        in_range("free_ball_motion_mm", m, 0.0, 1000.0, "0 ..= 1000")?;
        in_range(
            "free_ball_stop_s",
            self.free_ball_stop_s,
            0.0,
            60.0,
            "0 ..= 60",
        )?;
        let c = self.free_ball_clear_mm;
        in_range("free_ball_clear_mm", c, 0.0, 1000.0, "0 ..= 1000")?;
        in_range(
            "half_length_s",
            self.half_length_s,
            0.001,
            DAY,
            "0.001 ..= 86400",
        )?;
        let j = self.placement_jitter_mm;
        in_range("placement_jitter_mm", j, 0.0, 20.0, "0 ..= 20")?;
        let j = self.placement_jitter_rad;
        in_range("placement_jitter_rad", j, 0.0, 0.5, "0 ..= 0.5")?;
        Ok(())
    }
}

/// Why play is stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// A goal was scored; a kickoff follows.
    Goal,
    /// Free ball; play resumes with the ball at `spot`.
    FreeBall {
        /// The free-ball spot.
        spot: [f32; 2],
    },
}

/// The referee's phase, with what the shared [`GamePhase`] leaves out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RefPhase {
    /// Waiting for the team.
    PreGame,
    /// Robots at kickoff positions.
    Kickoff,
    /// Ball in play.
    Play,
    /// Play stopped.
    Stop(StopReason),
    /// Match over or halted; final.
    Halt,
}

impl RefPhase {
    /// The shared phase.
    pub fn game_phase(self) -> GamePhase {
        match self {
            RefPhase::PreGame => GamePhase::PreGame,
            RefPhase::Kickoff => GamePhase::Kickoff,
            RefPhase::Play => GamePhase::Play,
            RefPhase::Stop(_) => GamePhase::Stop,
            RefPhase::Halt => GamePhase::Halt,
        }
    }
}

/// What the world must place after an update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Placement {
    /// Every robot at its kickoff position, `team` kicking off; the ball at the centre spot.
    Kickoff {
        /// The team kicking off.
        team: Team,
    },
    /// The ball at rest on `spot`; robots near it moved away.
    FreeBall {
        /// The free-ball spot.
        spot: [f32; 2],
    },
}

/// A phase transition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhaseChange {
    /// Phase before.
    pub from: GamePhase,
    /// Phase after.
    pub to: GamePhase,
}

/// The result of one [`Referee::update`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefereeOutput {
    /// A goal was scored, for this team.
    pub goal: Option<Team>,
    /// The phase changed (also reports a [`Referee::halt`] since the last update).
    pub phase_change: Option<PhaseChange>,
    /// A free ball was called.
    pub free_ball: bool,
    /// Bodies to place.
    pub placement: Option<Placement>,
}

/// The referee.
#[derive(Debug, Clone)]
pub struct Referee {
    geometry: FieldGeometry,
    params: RefereeParams,
    phase: RefPhase,
    in_phase_ns: u64,
    match_clock_ns: u64,
    half: u32,
    score_us: u32,
    score_them: u32,
    free_balls: u32,
    kickoff_team: Team,
    team_ready: bool,
    pending: Option<PhaseChange>,
    anchor: [f32; 2],
    anchor_clock_ns: u64,
    /// The parameters' durations, converted once.
    ns: Durations,
}

/// [`RefereeParams`]' durations by [`s_to_ns`].
#[derive(Debug, Clone, Copy)]
struct Durations {
    pregame_timeout: u64,
    kickoff: u64,
    goal_stop: u64,
    free_ball_window: u64,
    free_ball_stop: u64,
    half_length: u64,
}

impl Durations {
    fn of(p: &RefereeParams) -> Durations {
        Durations {
            pregame_timeout: s_to_ns(p.pregame_timeout_s),
            kickoff: s_to_ns(p.kickoff_s),
            goal_stop: s_to_ns(p.goal_stop_s),
            free_ball_window: s_to_ns(p.free_ball_window_s),
            free_ball_stop: s_to_ns(p.free_ball_stop_s),
            half_length: s_to_ns(p.half_length_s),
        }
    }
}

/// Seconds to nanoseconds; negative and non-finite values give 0.
pub fn s_to_ns(s: f32) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s as f64 * 1e9).round() as u64
    } else {
        0
    }
}

/// The team the whole ball is in the goal of, if any: past +x inside the mouth is a goal for
/// us, past −x for them.
pub fn goal_scored(g: &FieldGeometry, ball: [f32; 2]) -> Option<Team> {
    let line = g.half_length_mm() + BALL_RADIUS_MM;
    let in_mouth = ball[1].abs() < g.goal_width_mm / 2.0;
    if in_mouth && ball[0] > line {
        Some(Team::Us)
    } else if in_mouth && ball[0] < -line {
        Some(Team::Them)
    } else {
        None
    }
}

/// The four free-ball spots (the field's quarter points).
pub fn free_ball_spots(g: &FieldGeometry) -> [[f32; 2]; 4] {
    let m = g.calibration_marks_mm();
    [m[1], m[2], m[3], m[4]]
}

/// The free-ball spot nearest to `p`.
pub fn nearest_free_ball_spot(g: &FieldGeometry, p: [f32; 2]) -> [f32; 2] {
    let spots = free_ball_spots(g);
    let mut best = spots[0];
    let mut best_d = f32::INFINITY;
    for s in spots {
        let d = (s[0] - p[0]).powi(2) + (s[1] - p[1]).powi(2);
        if d < best_d {
            best_d = d;
            best = s;
        }
    }
    best
}

/// Kickoff pose `[x_mm, y_mm, heading_rad]` of robot `index` of `team`, `kicking` if the
/// team kicks off. Ours are on the −x half, theirs mirrored on +x. Index 0 is the goalie
/// (on its goal line, facing along +y), 1 the attacker (just behind the ball when kicking
/// off, else outside the centre circle), 2 a defender, 3 and 4 helpers on either wing.
pub fn kickoff_pose(g: &FieldGeometry, team: Team, index: usize, kicking: bool) -> [f32; 3] {
    let hl = g.half_length_mm();
    let hw = g.half_width_mm();
    let h = ROBOT_SIZE_MM / 2.0;
    let (x, y, heading) = match index {
        0 => (-hl + h + 15.0, 0.0, FRAC_PI_2),
        1 if kicking => (-(BALL_RADIUS_MM + h + 15.0), 0.0, 0.0),
        1 => (-(g.center_circle_radius_mm + h + 25.0), 0.0, 0.0),
        2 => (-0.55 * hl, 0.0, 0.0),
        3 => (-0.3 * hl, 0.45 * hw, 0.0),
        _ => (-0.3 * hl, -0.45 * hw, 0.0),
    };
    match team {
        Team::Us => [x, y, heading],
        Team::Them => {
            let mut mirrored = PI - heading;
            if mirrored > PI {
                mirrored -= 2.0 * PI;
            }
            [-x, y, mirrored]
        }
    }
}

impl Referee {
    /// A referee in PreGame, score 0:0, the first half, kickoff by `params.first_kickoff`.
    pub fn new(geometry: FieldGeometry, params: RefereeParams) -> Referee {
        Referee {
            geometry,
            params,
            phase: RefPhase::PreGame,
            in_phase_ns: 0,
            match_clock_ns: 0,
            half: 1,
            score_us: 0,
            score_them: 0,
            free_balls: 0,
            kickoff_team: params.first_kickoff,
            team_ready: false,
            pending: None,
            anchor: [0.0; 2],
            anchor_clock_ns: 0,
            ns: Durations::of(&params),
        }
    }

    /// Our team says it is (not) ready; read in PreGame only.
    pub fn set_team_ready(&mut self, ready: bool) {
        self.team_ready = ready;
    }

    /// Halts the match now, for good. The change is reported by the next update.
    pub fn halt(&mut self) {
        if self.phase != RefPhase::Halt {
            let from = self.phase.game_phase();
            self.phase = RefPhase::Halt;
            self.in_phase_ns = 0;
            self.pending = Some(PhaseChange {
                from,
                to: GamePhase::Halt,
            });
        }
    }

    /// The shared phase.
    pub fn phase(&self) -> GamePhase {
        self.phase.game_phase()
    }

    /// The full phase.
    pub fn ref_phase(&self) -> RefPhase {
        self.phase
    }

    /// The team that kicks off next (or kicked off last).
    pub fn kickoff_team(&self) -> Team {
        self.kickoff_team
    }

    /// Current half, from 1.
    pub fn half(&self) -> u32 {
        self.half
    }

    /// Match clock (time in Play).
    pub fn match_clock_ns(&self) -> u64 {
        self.match_clock_ns
    }

    /// `(us, them)`.
    pub fn score(&self) -> (u32, u32) {
        (self.score_us, self.score_them)
    }

    /// The parameters.
    pub fn params(&self) -> &RefereeParams {
        &self.params
    }

    /// Snapshot for publication, stamped `t_ns`.
    pub fn game_state(&self, t_ns: u64) -> GameState {
        GameState {
            t_ns,
            match_clock_ms: self.match_clock_ns / 1_000_000,
            score_us: self.score_us,
            score_them: self.score_them,
            free_balls: self.free_balls,
            phase: self.phase.game_phase() as u8,
            kickoff_team: self.kickoff_team.as_u8(),
            _reserved: [0; 2],
        }
    }

    /// Advances the referee by `dt_ns` with the ball (centre) at `ball` after the physics
    /// step.
    pub fn update(&mut self, dt_ns: u64, ball: [f32; 2]) -> RefereeOutput {
        let mut out = RefereeOutput {
            phase_change: self.pending.take(),
            ..RefereeOutput::default()
        };
        self.in_phase_ns = self.in_phase_ns.saturating_add(dt_ns);
        let ns = self.ns;
        match self.phase {
            RefPhase::PreGame => {
                if self.team_ready || self.in_phase_ns >= ns.pregame_timeout {
                    self.start_kickoff(&mut out);
                }
            }
            RefPhase::Kickoff => {
                if self.in_phase_ns >= ns.kickoff {
                    self.enter_play(ball, &mut out);
                }
            }
            RefPhase::Play => self.update_play(dt_ns, ball, &mut out),
            RefPhase::Stop(StopReason::Goal) => {
                if self.in_phase_ns >= ns.goal_stop {
                    self.start_kickoff(&mut out);
                }
            }
            RefPhase::Stop(StopReason::FreeBall { spot }) => {
                if self.in_phase_ns >= ns.free_ball_stop {
                    out.placement = Some(Placement::FreeBall { spot });
                    self.enter_play(spot, &mut out);
                }
            }
            RefPhase::Halt => {}
        }
        out
    }

    fn update_play(&mut self, dt_ns: u64, ball: [f32; 2], out: &mut RefereeOutput) {
        self.match_clock_ns = self.match_clock_ns.saturating_add(dt_ns);
        if let Some(team) = goal_scored(&self.geometry, ball) {
            match team {
                Team::Us => self.score_us += 1,
                Team::Them => self.score_them += 1,
            }
            self.kickoff_team = team.other();
            out.goal = Some(team);
            self.enter(RefPhase::Stop(StopReason::Goal), out);
            return;
        }
        let half_ns = self.ns.half_length;
        if self.params.halves > 0 && self.match_clock_ns >= half_ns.saturating_mul(self.half as u64)
        {
            if self.half >= self.params.halves {
                self.enter(RefPhase::Halt, out);
            } else {
                self.half += 1;
                let first = self.params.first_kickoff;
                self.kickoff_team = if self.half % 2 == 1 {
                    first
                } else {
                    first.other()
                };
                self.start_kickoff(out);
            }
            return;
        }
        let dx = ball[0] - self.anchor[0];
        let dy = ball[1] - self.anchor[1];
        let limit = self.params.free_ball_motion_mm;
        if dx * dx + dy * dy > limit * limit {
            self.anchor = ball;
            self.anchor_clock_ns = self.match_clock_ns;
        } else if self.match_clock_ns - self.anchor_clock_ns >= self.ns.free_ball_window {
            let spot = nearest_free_ball_spot(&self.geometry, ball);
            self.free_balls += 1;
            out.free_ball = true;
            out.placement = Some(Placement::FreeBall { spot });
            self.enter(RefPhase::Stop(StopReason::FreeBall { spot }), out);
        }
    }

    fn start_kickoff(&mut self, out: &mut RefereeOutput) {
        out.placement = Some(Placement::Kickoff {
            team: self.kickoff_team,
        });
        self.enter(RefPhase::Kickoff, out);
    }

    fn enter_play(&mut self, ball: [f32; 2], out: &mut RefereeOutput) {
        self.anchor = ball;
        self.anchor_clock_ns = self.match_clock_ns;
        self.enter(RefPhase::Play, out);
    }

    fn enter(&mut self, next: RefPhase, out: &mut RefereeOutput) {
        out.phase_change = Some(PhaseChange {
            from: self.phase.game_phase(),
            to: next.game_phase(),
        });
        self.phase = next;
        self.in_phase_ns = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn referee() -> Referee {
        Referee::new(FieldGeometry::FIVE_A_SIDE, RefereeParams::default())
    }

    fn run(r: &mut Referee, ms: u64, ball: [f32; 2]) -> RefereeOutput {
        let mut last = RefereeOutput::default();
        for _ in 0..ms {
            let o = r.update(MS, ball);
            if o != RefereeOutput::default() {
                last = o;
            }
        }
        last
    }

    #[test]
    fn pregame_waits_for_ready_or_timeout() {
        let mut r = referee();
        run(&mut r, 9_000, [0.0; 2]);
        assert_eq!(r.phase(), GamePhase::PreGame);
        let o = run(&mut r, 1_000, [0.0; 2]);
        assert_eq!(r.phase(), GamePhase::Kickoff);
        assert_eq!(o.placement, Some(Placement::Kickoff { team: Team::Us }));

        let mut r = referee();
        r.set_team_ready(true);
        let o = r.update(MS, [0.0; 2]);
        assert_eq!(r.phase(), GamePhase::Kickoff);
        assert_eq!(
            o.phase_change,
            Some(PhaseChange {
                from: GamePhase::PreGame,
                to: GamePhase::Kickoff
            })
        );
    }

    #[test]
    fn kickoff_then_play_then_goal_stop_kickoff_by_conceder() {
        let mut r = referee();
        r.set_team_ready(true);
        r.update(MS, [0.0; 2]);
        run(&mut r, 499, [0.0; 2]);
        assert_eq!(r.phase(), GamePhase::Kickoff);
        run(&mut r, 1, [0.0; 2]);
        assert_eq!(r.phase(), GamePhase::Play);
        let o = r.update(MS, [1100.0 + 25.0, 0.0]);
        assert_eq!(o.goal, Some(Team::Us));
        assert_eq!(r.phase(), GamePhase::Stop);
        // The ball lying in the goal during Stop counts no second goal.
        run(&mut r, 999, [1125.0, 0.0]);
        assert_eq!(r.score(), (1, 0));
        let o = run(&mut r, 1, [1125.0, 0.0]);
        assert_eq!(o.placement, Some(Placement::Kickoff { team: Team::Them }));
        assert_eq!(r.kickoff_team(), Team::Them);
        assert_eq!(r.game_state(0).kickoff_team, 1);
    }

    #[test]
    fn ball_on_the_line_is_no_goal() {
        let g = FieldGeometry::FIVE_A_SIDE;
        assert_eq!(goal_scored(&g, [1100.0 + 20.0, 0.0]), None);
        assert_eq!(goal_scored(&g, [1100.0 + 22.0, 0.0]), Some(Team::Us));
        assert_eq!(goal_scored(&g, [-1100.0 - 22.0, 150.0]), Some(Team::Them));
        assert_eq!(goal_scored(&g, [f32::NAN, 0.0]), None);
    }

    #[test]
    fn halves_and_halt() {
        let p = RefereeParams {
            half_length_s: 1.0,
            ..RefereeParams::default()
        };
        let mut r = Referee::new(FieldGeometry::FIVE_A_SIDE, p);
        r.set_team_ready(true);
        r.update(MS, [0.0; 2]);
        run(&mut r, 500, [0.0; 2]);
        assert_eq!(r.phase(), GamePhase::Play);
        let mut x = 0.0;
        // Keep the ball moving so no free ball is called.
        for _ in 0..1000 {
            x += 0.1;
            r.update(MS, [x, 0.0]);
        }
        assert_eq!(r.phase(), GamePhase::Kickoff);
        assert_eq!(r.half(), 2);
        assert_eq!(r.kickoff_team(), Team::Them);
        run(&mut r, 500, [0.0; 2]);
        for _ in 0..1000 {
            x -= 0.1;
            r.update(MS, [x, 0.0]);
        }
        assert_eq!(r.phase(), GamePhase::Halt);
        assert_eq!(r.match_clock_ns(), 2_000 * MS);
    }

    #[test]
    fn free_ball_after_window_then_play_resumes_at_spot() {
        let mut r = referee();
        r.set_team_ready(true);
        run(&mut r, 501, [0.0; 2]);
        assert_eq!(r.phase(), GamePhase::Play);
        let o = run(&mut r, 5_001, [300.0, 400.0]);
        // The ball moved to (300, 400) once, then stayed: 5 s after that, a free ball.
        assert!(o.free_ball);
        assert_eq!(r.phase(), GamePhase::Stop);
        let spot = nearest_free_ball_spot(&FieldGeometry::FIVE_A_SIDE, [300.0, 400.0]);
        assert_eq!(spot, [550.0, 650.0]);
        let o = run(&mut r, 500, [300.0, 400.0]);
        assert_eq!(o.placement, Some(Placement::FreeBall { spot }));
        assert_eq!(r.phase(), GamePhase::Play);
        assert_eq!(r.game_state(0).free_balls, 1);
    }

    #[test]
    fn halt_is_final_and_reported_once() {
        let mut r = referee();
        r.halt();
        assert_eq!(r.phase(), GamePhase::Halt);
        r.set_team_ready(true);
        let o = r.update(MS, [0.0; 2]);
        assert_eq!(o.phase_change.map(|c| c.to), Some(GamePhase::Halt));
        let o = run(&mut r, 20_000, [0.0; 2]);
        assert_eq!(o, RefereeOutput::default());
        assert_eq!(r.phase(), GamePhase::Halt);
    }

    #[test]
    fn kickoff_positions_on_own_half_and_apart() {
        for g in [FieldGeometry::FIVE_A_SIDE, FieldGeometry::THREE_A_SIDE] {
            for kicking in [Team::Us, Team::Them] {
                let mut all = Vec::new();
                for team in [Team::Us, Team::Them] {
                    for i in 0..5 {
                        let p = kickoff_pose(&g, team, i, team == kicking);
                        assert!(p[0] * team.attack_sign() < 0.0, "{team:?} {i} {p:?}");
                        let r = (p[0].powi(2) + p[1].powi(2)).sqrt();
                        if i == 1 && team == kicking {
                            assert!(r < 80.0);
                        } else {
                            assert!(r > g.center_circle_radius_mm + ROBOT_SIZE_MM / 2.0);
                        }
                        all.push(p);
                    }
                }
                for (i, a) in all.iter().enumerate() {
                    for b in &all[i + 1..] {
                        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
                        assert!(d > 1.5 * ROBOT_SIZE_MM, "{a:?} {b:?}");
                    }
                }
            }
        }
    }
}
