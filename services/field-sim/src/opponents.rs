//! The opposing team's software, computed from ground truth: at the camera rate in the
//! [`World`](crate::world::World) and the trainer ([`Paced`]), as our team decides. It defends
//! the goal at +x and attacks ours at −x. Its wheel references go through the same physics
//! and limits as ours; outside Play it commands zero.
//!
//! * `still`: stands at its kickoff positions (the referee places it there) with zero wheels.
//! * `basic`: stands in for the paper's Lingo opponent, which is not public. A goalie
//!   (robot 0, when the team has two or more robots) follows the ball's y on its goal line;
//!   the field robot nearest the ball chases it and pushes it toward our goal; the others
//!   hold their kickoff positions. All use [`go_to_point`].
//! * `rule-based`: a stronger hand-written team in the spirit of the paper's rule-based
//!   opponent ("hand code C", which had beaten Lingo), described at [`RuleBasedParams`]:
//!   roles by a cost each step (goalie, attacker, defender, two helpers), a fixed formation
//!   (helpers on two wing spots of its half), an attacker that predicts the ball, gets
//!   behind it on the line to our goal and pushes through, a defender on the ball's line to
//!   its goal that joins in close to its goal, a goalie that clears slow balls out of its
//!   goal area, and a back-off for robots that are stuck. It beats `basic` clearly
//!   (`soccer experiment` measures it; the test is in `services/trainer/tests`).
//! * `mirror`: our own team (the strategy library's assignment and behaviours) with the
//!   fixed built-in choice, normal formation and middle defender, playing the other way on
//!   the mirrored ground truth, described at [`mirror`].
//! * `wing`: a team with one idea, attacking down our left wing (+y), described at
//!   [`wing`]: `basic`'s goalie and chaser, except that the chaser steers the ball to a point
//!   ahead of it on the wing until it reaches our third, and a winger waits further down
//!   that wing. Against it, where our defender stands should matter.
//! * `wall`: a team that parks in front of its goal and never attacks, described at
//!   [`wall`]: `basic`'s goalie, a wall of the other field robots in front of the goal
//!   area, and a chaser that clears the ball into our half. Against it, how many robots
//!   we bring forward should matter.
//! * `swarm`: every field robot goes for the ball, described at [`swarm`]: `basic`'s
//!   goalie, and four chasers. It presses hard and leaves its half empty behind it. Against
//!   it, whether our helpers wait up the field should matter.

mod mirror;
mod paced;
mod swarm;
#[cfg(test)]
mod test_harness;
mod wall;
mod wing;

pub use mirror::mirrored;
pub use paced::Paced;

use core::f32::consts::{FRAC_PI_2, PI};

use shared_types::{
    FieldGeometry, GamePhase, GroundTruth, TruthRobot, BALL_RADIUS_MM, MAX_TEAM_SIZE,
    MAX_WHEEL_SPEED_MM_S, ROBOT_SIZE_MM, WHEEL_BASE_MM,
};

use crate::physics::{wrap_angle, Team};
use crate::referee::kickoff_pose;

/// Which built-in opponent plays: the config's kind (one enum for config, command line and
/// reports).
pub use runtime::config::{OpponentKind, UnknownOpponent};

/// Gains and limits of [`go_to_point`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoToParams {
    /// Top wheel speed used.
    pub max_speed_mm_s: f32,
    /// Forward speed per mm of distance to the target (slows down on arrival).
    pub k_distance_per_s: f32,
    /// Turn rate per radian of heading error.
    pub k_angle_per_s: f32,
    /// Closer than this, the target is reached.
    pub arrive_mm: f32,
    /// Final-heading tolerance.
    pub heading_tolerance_rad: f32,
    /// Drive backwards when the target is behind.
    pub allow_reverse: bool,
}

impl Default for GoToParams {
    fn default() -> Self {
        GoToParams {
            max_speed_mm_s: 1000.0,
            k_distance_per_s: 5.0,
            k_angle_per_s: 10.0,
            arrive_mm: 12.0,
            heading_tolerance_rad: 0.08,
            allow_reverse: true,
        }
    }
}

/// Wheel references `[left, right]` that drive a differential-drive robot at `pose`
/// (`[x_mm, y_mm, heading_rad]`) to `target`, then turn it to `final_heading` (modulo π when
/// reversing is allowed). Non-finite input gives zero wheels.
pub fn go_to_point(
    pose: [f32; 3],
    target: [f32; 2],
    final_heading: Option<f32>,
    p: &GoToParams,
) -> [f32; 2] {
    let finite = pose.iter().chain(target.iter()).all(|v| v.is_finite())
        && final_heading.is_none_or(|h| h.is_finite());
    if !finite {
        return [0.0; 2];
    }
    let [x, y, heading] = pose;
    let dx = target[0] - x;
    let dy = target[1] - y;
    let dist = (dx * dx + dy * dy).sqrt();
    let wrap = |a: f32| wrap_angle(a as f64) as f32;
    let (v, w) = if dist <= p.arrive_mm {
        match final_heading {
            Some(h) => {
                let mut e = wrap(h - heading);
                if p.allow_reverse {
                    if e > FRAC_PI_2 {
                        e -= PI;
                    } else if e < -FRAC_PI_2 {
                        e += PI;
                    }
                }
                if e.abs() < p.heading_tolerance_rad {
                    (0.0, 0.0)
                } else {
                    (0.0, p.k_angle_per_s * e)
                }
            }
            None => (0.0, 0.0),
        }
    } else {
        let mut a = wrap(dy.atan2(dx) - heading);
        let mut dir = 1.0;
        if p.allow_reverse && a.abs() > FRAC_PI_2 {
            a = wrap(a + PI);
            dir = -1.0;
        }
        let speed = (p.k_distance_per_s * dist).min(p.max_speed_mm_s) * a.cos().max(0.0);
        (dir * speed, p.k_angle_per_s * a)
    };
    let half_base = WHEEL_BASE_MM / 2.0;
    let mut l = v - w * half_base;
    let mut r = v + w * half_base;
    let max = p.max_speed_mm_s.clamp(0.0, MAX_WHEEL_SPEED_MM_S);
    let m = l.abs().max(r.abs());
    if m > max && m > 0.0 {
        l *= max / m;
        r *= max / m;
    }
    [l, r]
}

/// The opposing team.
#[derive(Debug, Clone)]
pub struct Opponents {
    kind: OpponentKind,
    geometry: FieldGeometry,
    team_size: usize,
    chaser: Option<usize>,
    go_to: GoToParams,
    rule: RuleBasedState,
    /// `kickoff_pose` of each robot of the team not kicking off: where `basic` holds.
    homes: [[f32; 3]; MAX_TEAM_SIZE],
    /// `mirror`'s strategy.
    mirror: Option<Box<mirror::MirrorTeam>>,
}

fn pose(r: &TruthRobot) -> [f32; 3] {
    [r.x_mm, r.y_mm, r.heading_rad]
}

impl Opponents {
    /// The opposing team of `team_size` robots (clamped to 1..=5) on `geometry`.
    pub fn new(kind: OpponentKind, geometry: FieldGeometry, team_size: usize) -> Opponents {
        Opponents {
            kind,
            geometry,
            team_size: team_size.clamp(1, MAX_TEAM_SIZE),
            chaser: None,
            go_to: GoToParams::default(),
            rule: RuleBasedState::new(RuleBasedParams::default()),
            homes: core::array::from_fn(|i| kickoff_pose(&geometry, Team::Them, i, false)),
            mirror: (kind == OpponentKind::Mirror).then(|| {
                Box::new(mirror::MirrorTeam::new(
                    geometry,
                    team_size.clamp(1, MAX_TEAM_SIZE),
                ))
            }),
        }
    }

    /// Which opponent this is.
    pub fn kind(&self) -> OpponentKind {
        self.kind
    }

    /// The robot currently chasing the ball (`basic`), or the attacker (`rule-based`).
    pub fn chaser(&self) -> Option<usize> {
        self.chaser
    }

    /// The roles of the `rule-based` team of the last step, by robot index.
    pub fn rule_based_roles(&self) -> &[RuleRole; MAX_TEAM_SIZE] {
        &self.rule.roles
    }

    /// Wheel references of the opponents (`truth.theirs` order) for this step.
    pub fn wheel_refs(&mut self, truth: &GroundTruth, phase: GamePhase) -> [[f32; 2]; 5] {
        let mut refs = [[0.0; 2]; MAX_TEAM_SIZE];
        if phase != GamePhase::Play {
            return refs;
        }
        match self.kind {
            OpponentKind::Still => {}
            OpponentKind::Basic => self.basic(truth, &mut refs),
            OpponentKind::RuleBased => self.rule_based(truth, &mut refs),
            OpponentKind::Wing => self.wing(truth, &mut refs),
            OpponentKind::Mirror => self.mirror(truth, &mut refs),
            OpponentKind::Wall => self.wall(truth, &mut refs),
            OpponentKind::Swarm => self.swarm(truth, &mut refs),
        }
        refs
    }

    fn basic(&mut self, truth: &GroundTruth, refs: &mut [[f32; 2]; MAX_TEAM_SIZE]) {
        let n = self.team_size;
        let ball = [truth.ball.x_mm, truth.ball.y_mm];
        let (first_field, chaser) = self.goalie_and_chaser(truth, refs);
        for (i, (out, r)) in refs
            .iter_mut()
            .zip(truth.theirs.iter())
            .enumerate()
            .take(n)
            .skip(first_field)
        {
            *out = if i == chaser {
                self.chase(r, ball)
            } else {
                let home = self.homes[i];
                go_to_point(pose(r), [home[0], home[1]], Some(home[2]), &self.go_to)
            };
        }
    }

    /// `basic`'s goalie on robot 0 (with two or more robots) into `refs`, and the chaser
    /// ([`Self::pick_chaser`]): returns the first field robot's index and the chaser's.
    fn goalie_and_chaser(
        &mut self,
        truth: &GroundTruth,
        refs: &mut [[f32; 2]; MAX_TEAM_SIZE],
    ) -> (usize, usize) {
        let first_field = if self.team_size >= 2 { 1 } else { 0 };
        if self.team_size >= 2 {
            refs[0] = self.goalie(&truth.theirs[0], truth);
        }
        (first_field, self.pick_chaser(truth, first_field))
    }

    /// The chaser: the field robot (index `first_field` on) nearest to the ball, with 40 mm
    /// of hysteresis; remembered in `self.chaser`.
    fn pick_chaser(&mut self, truth: &GroundTruth, first_field: usize) -> usize {
        let n = self.team_size;
        let ball = [truth.ball.x_mm, truth.ball.y_mm];
        let dist = |i: usize| {
            let r = &truth.theirs[i];
            ((r.x_mm - ball[0]).powi(2) + (r.y_mm - ball[1]).powi(2)).sqrt()
        };
        let mut best = first_field;
        for i in first_field..n {
            if dist(i) < dist(best) {
                best = i;
            }
        }
        let chaser = match self.chaser {
            Some(c) if c >= first_field && c < n && dist(c) <= dist(best) + 40.0 => c,
            _ => best,
        };
        self.chaser = Some(chaser);
        chaser
    }

    fn goalie(&self, r: &TruthRobot, truth: &GroundTruth) -> [f32; 2] {
        let g = &self.geometry;
        let x = g.half_length_mm() - (ROBOT_SIZE_MM / 2.0 + 15.0);
        let reach = (g.goal_width_mm / 2.0 - 20.0).max(0.0);
        let predicted = truth.ball.y_mm + 0.15 * truth.ball.vy_mm_s;
        let y = if predicted.is_finite() {
            predicted.clamp(-reach, reach)
        } else {
            0.0
        };
        go_to_point(pose(r), [x, y], Some(FRAC_PI_2), &self.go_to)
    }

    /// Gets behind the ball on its line to our goal, then drives through it.
    fn chase(&self, r: &TruthRobot, ball: [f32; 2]) -> [f32; 2] {
        self.chase_to(r, ball, self.geometry.our_goal_mm())
    }

    /// Gets behind the ball on its line to `goal`, then drives it there.
    fn chase_to(&self, r: &TruthRobot, ball: [f32; 2], goal: [f32; 2]) -> [f32; 2] {
        let (mut ux, mut uy) = (goal[0] - ball[0], goal[1] - ball[1]);
        let len = (ux * ux + uy * uy).sqrt();
        if len > 1.0 {
            ux /= len;
            uy /= len;
        } else {
            (ux, uy) = (-1.0, 0.0);
        }
        let (px, py) = (-uy, ux);
        let rel = [r.x_mm - ball[0], r.y_mm - ball[1]];
        let along = rel[0] * ux + rel[1] * uy;
        let lateral = rel[0] * px + rel[1] * py;
        let contact = ROBOT_SIZE_MM / 2.0 + BALL_RADIUS_MM;
        let standoff = contact + 35.0;
        let push_heading = uy.atan2(ux);
        let heading_err = wrap_angle((push_heading - r.heading_rad) as f64).abs() as f32;
        let forward = GoToParams {
            allow_reverse: false,
            ..self.go_to
        };
        if along < -contact + 5.0 && lateral.abs() < 25.0 && heading_err < 0.4 {
            // Behind the ball and facing our goal: push.
            let target = [ball[0] + ux * 200.0, ball[1] + uy * 200.0];
            let push = GoToParams {
                max_speed_mm_s: MAX_WHEEL_SPEED_MM_S,
                k_distance_per_s: 20.0,
                ..forward
            };
            go_to_point(pose(r), target, None, &push)
        } else if along > -contact - 10.0 {
            // Level with or in front of the ball: go round it on the side the robot is on.
            let side = if lateral >= 0.0 { 1.0 } else { -1.0 };
            let target = [
                ball[0] - ux * standoff + px * side * (contact + 60.0),
                ball[1] - uy * standoff + py * side * (contact + 60.0),
            ];
            go_to_point(pose(r), target, None, &self.go_to)
        } else {
            let target = [ball[0] - ux * standoff, ball[1] - uy * standoff];
            go_to_point(pose(r), target, Some(push_heading), &forward)
        }
    }
}

/// A role of the `rule-based` team.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RuleRole {
    /// Not in the team (index ≥ team size).
    #[default]
    None,
    /// Robot 0 (with two or more robots): on its goal line.
    Goalie,
    /// Goes for the ball and shoots.
    Attacker,
    /// On a line in front of its goal area, between the ball and its goal.
    Defender,
    /// At one of the two formation spots.
    Helper,
}

/// How the `rule-based` team plays (it defends +x and attacks −x). Each physics step:
///
/// 1. **Roles.** Robot 0 is the goalie (with two or more robots). Of the others, the
///    attacker is the robot with the lowest cost: its distance to the shooting spot behind
///    the ball, plus [`Self::wrong_side_penalty_mm`] if it is level with or in front of the
///    ball (it must go round), minus [`Self::attacker_hysteresis_mm`] for the current
///    attacker. Of the rest, the one nearest the defender's spot defends; the last two take
///    the two helper spots, closest pair first.
/// 2. **Attacker.** Aims at the centre of our goal (pushing the ball through our goalie
///    scores more than aiming past it: tried and measured). It predicts the ball ahead by
///    its distance / 1.5 m/s (at most 0.3 s), goes round the ball on its own side if beside
///    or in front of it, then to a spot behind it on the line to the aim point, and pushes
///    through it at full speed once aligned (within 22 mm and 0.35 rad).
/// 3. **Goalie.** On its goal line, level with the ball 0.15 s ahead, clamped to the mouth.
///    A slow ball in front of it inside its goal area is cleared out, away from the goal.
/// 4. **Defender.** On a line [`Self::defender_line_mm`] in front of its goal line, where
///    the line from the ball to its goal centre crosses it; with the ball within 450 mm of
///    its goal line (outside the goal area) it goes for the ball too, clearing it out.
/// 5. **Helpers** (the fixed formation): on the two wing spots of its own half,
///    [`Self::helper_x_fraction`] of the half length from the centre line and
///    [`Self::helper_y_fraction`] of the half width either side — static blockers of the
///    lanes to its goal. (Spots that follow the ball were tried and let in more goals.)
/// 6. Everyone but the attacker detours round the ball rather than pushing it, and a robot
///    commanded to drive that has not moved [`Self::stall_radius_mm`] in
///    [`Self::stall_s`] backs off for [`Self::backoff_s`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RuleBasedParams {
    /// Margin the current attacker keeps its role by. Default 80 mm.
    pub attacker_hysteresis_mm: f32,
    /// Added to the attacker cost of a robot that must go round the ball. Default 800 mm
    /// (tried 0, 250, 500, 800, 1200: 800 won most clearly against `basic`).
    pub wrong_side_penalty_mm: f32,
    /// Distance of the defender's line from its goal line. Default 300 mm.
    pub defender_line_mm: f32,
    /// The helper spots' distance from the centre line, as a fraction of the half length.
    /// Default 0.3.
    pub helper_x_fraction: f32,
    /// The helper spots' distance from the long axis, as a fraction of the half width.
    /// Default 0.45.
    pub helper_y_fraction: f32,
    /// Stuck for this long means stalled. Default 0.6 s.
    pub stall_s: f32,
    /// Moving less than this counts as stuck. Default 15 mm.
    pub stall_radius_mm: f32,
    /// Back-off time of a stalled robot. Default 0.3 s.
    pub backoff_s: f32,
}

impl Default for RuleBasedParams {
    fn default() -> Self {
        RuleBasedParams {
            attacker_hysteresis_mm: 80.0,
            wrong_side_penalty_mm: 800.0,
            defender_line_mm: 300.0,
            helper_x_fraction: 0.3,
            helper_y_fraction: 0.45,
            stall_s: 0.6,
            stall_radius_mm: 15.0,
            backoff_s: 0.3,
        }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Stall {
    anchor: [f32; 2],
    since_ns: u64,
    backoff_until_ns: u64,
    backoff_v: f32,
}

#[derive(Debug, Clone)]
struct RuleBasedState {
    params: RuleBasedParams,
    roles: [RuleRole; MAX_TEAM_SIZE],
    attacker: Option<usize>,
    stall: [Stall; MAX_TEAM_SIZE],
}

impl RuleBasedState {
    fn new(params: RuleBasedParams) -> RuleBasedState {
        RuleBasedState {
            params,
            roles: [RuleRole::None; MAX_TEAM_SIZE],
            attacker: None,
            stall: [Stall::default(); MAX_TEAM_SIZE],
        }
    }
}

/// Ball radius plus half a robot: centre distance at contact along a face.
const CONTACT_MM: f32 = ROBOT_SIZE_MM / 2.0 + BALL_RADIUS_MM;

fn sub(a: [f32; 2], b: [f32; 2]) -> [f32; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot(a: [f32; 2], b: [f32; 2]) -> f32 {
    a[0] * b[0] + a[1] * b[1]
}

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    let d = sub(a, b);
    dot(d, d).sqrt()
}

fn unit_or(v: [f32; 2], fallback: [f32; 2]) -> [f32; 2] {
    let n = dot(v, v).sqrt();
    if n > 1.0 && n.is_finite() {
        [v[0] / n, v[1] / n]
    } else {
        fallback
    }
}

fn along(origin: [f32; 2], u: [f32; 2], k: f32) -> [f32; 2] {
    [origin[0] + u[0] * k, origin[1] + u[1] * k]
}

impl Opponents {
    fn clamp_in(&self, p: [f32; 2], margin: f32) -> [f32; 2] {
        let g = &self.geometry;
        let (hl, hw) = (g.half_length_mm() - margin, g.half_width_mm() - margin);
        [p[0].clamp(-hl, hl), p[1].clamp(-hw, hw)]
    }

    // One index names a robot across roles, refs, poses and stall state.
    #[allow(clippy::needless_range_loop)]
    fn rule_based(&mut self, truth: &GroundTruth, refs: &mut [[f32; 2]; MAX_TEAM_SIZE]) {
        let n = self.team_size;
        let p = self.rule.params;
        let ball = [truth.ball.x_mm, truth.ball.y_mm];
        let bv = [truth.ball.vx_mm_s, truth.ball.vy_mm_s];
        if !(ball.iter().chain(bv.iter()).all(|v| v.is_finite())) {
            return;
        }
        // The centre of our goal: a push through our goalie scores as often as a shot past it.
        let aim = self.geometry.our_goal_mm();
        let u = unit_or(sub(aim, ball), [-1.0, 0.0]);
        let spot = along(ball, u, -(CONTACT_MM + 40.0));
        let pos = |i: usize| [truth.theirs[i].x_mm, truth.theirs[i].y_mm];

        // 1. Roles.
        let mut roles = [RuleRole::None; MAX_TEAM_SIZE];
        let first_field = if n >= 2 {
            roles[0] = RuleRole::Goalie;
            1
        } else {
            0
        };
        let cost = |i: usize| {
            let r = pos(i);
            let behind = dot(sub(r, ball), u) < -CONTACT_MM;
            let mut c = dist(r, spot) + if behind { 0.0 } else { p.wrong_side_penalty_mm };
            if self.rule.attacker == Some(i) {
                c -= p.attacker_hysteresis_mm;
            }
            c
        };
        let mut attacker = first_field;
        for i in first_field..n {
            if cost(i) < cost(attacker) {
                attacker = i;
            }
        }
        roles[attacker] = RuleRole::Attacker;
        self.rule.attacker = Some(attacker);
        self.chaser = Some(attacker);

        let def_spot = self.rule_defender_spot(ball);
        let mut defender = None;
        for i in first_field..n {
            if roles[i] == RuleRole::None
                && defender.is_none_or(|d: usize| dist(pos(i), def_spot) < dist(pos(d), def_spot))
            {
                defender = Some(i);
            }
        }
        if let Some(d) = defender {
            roles[d] = RuleRole::Defender;
        }
        let helper_spots = self.rule_helper_spots();
        let mut helper_target = [None; MAX_TEAM_SIZE];
        let mut spot_free = [true; 2];
        for _ in 0..2 {
            let mut best: Option<(usize, usize, f32)> = None;
            for i in first_field..n {
                if roles[i] != RuleRole::None {
                    continue;
                }
                for (k, s) in helper_spots.iter().enumerate() {
                    let d = dist(pos(i), *s);
                    if spot_free[k] && best.is_none_or(|(_, _, bd)| d < bd) {
                        best = Some((i, k, d));
                    }
                }
            }
            let Some((i, k, _)) = best else { break };
            roles[i] = RuleRole::Helper;
            spot_free[k] = false;
            helper_target[i] = Some(helper_spots[k]);
        }
        self.rule.roles = roles;

        // 2.–5. Behaviours.
        let fast = GoToParams {
            max_speed_mm_s: MAX_WHEEL_SPEED_MM_S,
            k_distance_per_s: 6.0,
            k_angle_per_s: 12.0,
            ..self.go_to
        };
        for i in 0..n {
            let r = &truth.theirs[i];
            let here = [r.x_mm, r.y_mm];
            refs[i] = match roles[i] {
                RuleRole::None => [0.0; 2],
                RuleRole::Attacker => {
                    let lead = (dist(here, ball) / 1500.0).min(0.3);
                    let bp = self.clamp_in([ball[0] + bv[0] * lead, ball[1] + bv[1] * lead], 25.0);
                    self.rule_shoot(r, bp, aim, &fast)
                }
                RuleRole::Goalie => self.rule_goalie(r, ball, bv, &fast),
                RuleRole::Defender if self.rule_danger(ball) => {
                    // The ball close to its goal: a second robot on it, clearing it out.
                    let hw = self.geometry.half_width_mm();
                    let away = [ball[0] - 600.0, (ball[1] * 1.5).clamp(-hw, hw)];
                    self.rule_shoot(r, ball, away, &fast)
                }
                RuleRole::Defender => {
                    let t = self.rule_avoid_ball(here, def_spot, ball);
                    go_to_point(pose(r), t, Some(FRAC_PI_2), &fast)
                }
                RuleRole::Helper => {
                    let t = helper_target[i].unwrap_or(here);
                    let t = self.rule_avoid_ball(here, t, ball);
                    go_to_point(pose(r), t, Some(0.0), &fast)
                }
            };
        }

        // 6. Stall watch.
        let now = truth.sim_time_ns;
        let stall_ns = (p.stall_s.max(0.0) as f64 * 1e9) as u64;
        let backoff_ns = (p.backoff_s.max(0.0) as f64 * 1e9) as u64;
        for i in 0..n {
            let here = pos(i);
            let st = &mut self.rule.stall[i];
            if now < st.backoff_until_ns {
                refs[i] = [st.backoff_v; 2];
                st.anchor = here;
                st.since_ns = now;
                continue;
            }
            let v = 0.5 * (refs[i][0] + refs[i][1]);
            if v.abs() < 250.0 || dist(here, st.anchor) > p.stall_radius_mm || now < st.since_ns {
                st.anchor = here;
                st.since_ns = now;
            } else if now - st.since_ns >= stall_ns {
                st.backoff_until_ns = now + backoff_ns;
                st.backoff_v = -v.signum() * 700.0;
                refs[i] = [st.backoff_v; 2];
            }
        }
    }

    /// The ball within reach of its goal, outside the goal area (the goalie's).
    fn rule_danger(&self, ball: [f32; 2]) -> bool {
        let g = &self.geometry;
        let hl = g.half_length_mm();
        let in_area =
            ball[0] > hl - g.goal_area_depth_mm && ball[1].abs() < g.goal_area_width_mm / 2.0;
        ball[0] > hl - 450.0 && !in_area
    }

    fn rule_defender_spot(&self, ball: [f32; 2]) -> [f32; 2] {
        let g = &self.geometry;
        let hl = g.half_length_mm();
        let x = hl - self.rule.params.defender_line_mm;
        let reach = g.goal_area_width_mm / 2.0 + 40.0;
        let y = if ball[0] < x - 30.0 {
            ball[1] * (hl - x) / (hl - ball[0])
        } else {
            ball[1] * 0.5
        };
        [x, y.clamp(-reach, reach)]
    }

    fn rule_helper_spots(&self) -> [[f32; 2]; 2] {
        let g = &self.geometry;
        let p = &self.rule.params;
        let x = p.helper_x_fraction * g.half_length_mm();
        let y = p.helper_y_fraction * g.half_width_mm();
        [[x, y], [x, -y]]
    }

    /// A waypoint round the ball when the straight way to `target` passes it.
    fn rule_avoid_ball(&self, here: [f32; 2], target: [f32; 2], ball: [f32; 2]) -> [f32; 2] {
        let d = sub(target, here);
        let len = dot(d, d).sqrt();
        if len < 1.0 {
            return target;
        }
        let u = [d[0] / len, d[1] / len];
        let rel = sub(ball, here);
        let t = dot(rel, u);
        let side = rel[0] * u[1] - rel[1] * u[0];
        let clear = CONTACT_MM + 30.0;
        if t <= 0.0 || t >= len || side.abs() >= clear {
            return target;
        }
        // Pass the ball on the side the robot already is on.
        let s = if side >= 0.0 { 1.0 } else { -1.0 };
        let perp = [u[1] * s, -u[0] * s];
        self.clamp_in(along(ball, perp, -(clear + 60.0)), 45.0)
    }

    /// Behind the ball on its line to `aim`, then through it.
    fn rule_shoot(
        &self,
        r: &TruthRobot,
        bp: [f32; 2],
        aim: [f32; 2],
        fast: &GoToParams,
    ) -> [f32; 2] {
        let u = unit_or(sub(aim, bp), [-1.0, 0.0]);
        let perp = [-u[1], u[0]];
        let here = [r.x_mm, r.y_mm];
        let rel = sub(here, bp);
        let a = dot(rel, u);
        let lateral = dot(rel, perp);
        let push_heading = u[1].atan2(u[0]);
        let heading_err = wrap_angle((push_heading - r.heading_rad) as f64).abs() as f32;
        let forward = GoToParams {
            allow_reverse: false,
            ..*fast
        };
        let behind = self.clamp_in(along(bp, u, -(CONTACT_MM + 35.0)), 40.0);
        if a <= -CONTACT_MM + 8.0 {
            // Lined up within 35 mm and 0.5 rad: at the camera rate a robot moves 20 mm
            // between decisions, and the 22 mm and 0.35 rad of 1 kHz decisions kept it lining
            // up (+0.30 ± 0.54 goals per round over `basic`, against +1.85 ± 0.84 with these).
            if a > -CONTACT_MM - 60.0 && lateral.abs() < 35.0 && heading_err < 0.5 {
                let push = GoToParams {
                    k_distance_per_s: 20.0,
                    ..forward
                };
                go_to_point(pose(r), along(bp, u, 250.0), None, &push)
            } else {
                go_to_point(pose(r), behind, Some(push_heading), &forward)
            }
        } else {
            // Beside or in front of the ball: round it on this side, to a point level with
            // it (in front) or behind it (beside), then behind it.
            let side = if lateral >= 0.0 { 1.0 } else { -1.0 };
            let out = CONTACT_MM + 70.0;
            let back = if a > 0.0 { 0.0 } else { CONTACT_MM + 40.0 };
            let t = [
                bp[0] - u[0] * back + perp[0] * side * out,
                bp[1] - u[1] * back + perp[1] * side * out,
            ];
            let t = self.clamp_in(t, 45.0);
            if dist(here, t) < 30.0 {
                // The way round is blocked by a wall: straight for the spot behind.
                go_to_point(pose(r), behind, Some(push_heading), &forward)
            } else {
                go_to_point(pose(r), t, None, fast)
            }
        }
    }

    fn rule_goalie(
        &self,
        r: &TruthRobot,
        ball: [f32; 2],
        bv: [f32; 2],
        fast: &GoToParams,
    ) -> [f32; 2] {
        let g = &self.geometry;
        let hl = g.half_length_mm();
        let x = hl - (ROBOT_SIZE_MM / 2.0 + 15.0);
        // A slow ball in front of the goalie inside its goal area: clear it.
        let in_area = ball[0] > hl - g.goal_area_depth_mm - 10.0
            && ball[1].abs() < g.goal_area_width_mm / 2.0;
        let slow = dot(bv, bv) < 400.0 * 400.0;
        if in_area && slow && ball[0] < r.x_mm - 10.0 {
            let away = [hl - 700.0, (ball[1] * 3.0).clamp(-600.0, 600.0)];
            return self.rule_shoot(r, ball, away, fast);
        }
        let reach = (g.goal_width_mm / 2.0 - 15.0).max(0.0);
        // Level with the ball a little ahead (a longer prediction lets bounces and pushes
        // pull the goalie off the centre).
        let y = ball[1] + 0.15 * bv[1];
        let y = if y.is_finite() {
            y.clamp(-reach, reach)
        } else {
            0.0
        };
        go_to_point(pose(r), [x, y], Some(FRAC_PI_2), fast)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn go_to_point_drives_forward_turns_and_stops() {
        let p = GoToParams::default();
        let [l, r] = go_to_point([0.0, 0.0, 0.0], [500.0, 0.0], None, &p);
        assert!(l > 0.0 && (l - r).abs() < 1e-3);
        let [l, r] = go_to_point([0.0, 0.0, 0.0], [0.0, 500.0], None, &p);
        assert!(r > l, "turns left towards +y");
        let [l, r] = go_to_point([0.0, 0.0, 0.0], [-500.0, 0.0], None, &p);
        assert!(l < 0.0 && r < 0.0, "reverses");
        assert_eq!(
            go_to_point([0.0, 0.0, 0.0], [1.0, 0.0], None, &p),
            [0.0, 0.0]
        );
        assert_eq!(
            go_to_point([f32::NAN, 0.0, 0.0], [1.0, 0.0], None, &p),
            [0.0, 0.0]
        );
        for t in [[3000.0, 10.0], [-3000.0, 5.0], [0.0, -3000.0]] {
            let [l, r] = go_to_point([0.0, 0.0, 1.0], t, Some(2.0), &p);
            assert!(l.abs() <= p.max_speed_mm_s + 1e-3 && r.abs() <= p.max_speed_mm_s + 1e-3);
        }
    }

    #[test]
    fn outside_play_commands_zero() {
        let mut o = Opponents::new(OpponentKind::Basic, FieldGeometry::FIVE_A_SIDE, 5);
        let mut t = GroundTruth {
            team_size: 5,
            ..GroundTruth::default()
        };
        t.ball.x_mm = 300.0;
        for phase in [
            GamePhase::PreGame,
            GamePhase::Kickoff,
            GamePhase::Stop,
            GamePhase::Halt,
        ] {
            assert_eq!(o.wheel_refs(&t, phase), [[0.0; 2]; 5]);
        }
        assert_ne!(o.wheel_refs(&t, GamePhase::Play), [[0.0; 2]; 5]);
    }

    fn kickoff_truth(n: usize) -> GroundTruth {
        let g = FieldGeometry::for_team_size(n);
        let mut t = GroundTruth {
            team_size: n as u8,
            ..GroundTruth::default()
        };
        for i in 0..n {
            for (team, r) in [(Team::Us, &mut t.ours[i]), (Team::Them, &mut t.theirs[i])] {
                let [x, y, h] = kickoff_pose(&g, team, i, false);
                *r = TruthRobot {
                    x_mm: x,
                    y_mm: y,
                    heading_rad: h,
                    ..TruthRobot::default()
                };
            }
        }
        t
    }

    #[test]
    fn rule_based_gives_every_robot_one_role_for_every_team_size() {
        assert_eq!(
            "rule-based".parse::<OpponentKind>(),
            Ok(OpponentKind::RuleBased)
        );
        for n in 1..=5 {
            let g = FieldGeometry::for_team_size(n);
            let mut o = Opponents::new(OpponentKind::RuleBased, g, n);
            let mut t = kickoff_truth(n);
            t.ball.x_mm = -150.0;
            t.ball.y_mm = 80.0;
            let refs = o.wheel_refs(&t, GamePhase::Play);
            let roles = *o.rule_based_roles();
            let count = |r| roles.iter().filter(|x| **x == r).count();
            assert_eq!(count(RuleRole::Attacker), 1, "{n}: {roles:?}");
            assert_eq!(count(RuleRole::Goalie), (n >= 2) as usize, "{n}: {roles:?}");
            assert_eq!(
                count(RuleRole::Defender),
                (n >= 3) as usize,
                "{n}: {roles:?}"
            );
            assert_eq!(
                count(RuleRole::Helper),
                n.saturating_sub(3),
                "{n}: {roles:?}"
            );
            assert_eq!(count(RuleRole::None), MAX_TEAM_SIZE - n);
            for (i, w) in refs.iter().enumerate() {
                assert!(w
                    .iter()
                    .all(|v| v.is_finite() && v.abs() <= MAX_WHEEL_SPEED_MM_S));
                if i >= n {
                    assert_eq!(*w, [0.0; 2]);
                }
            }
        }
    }

    #[test]
    fn rule_based_attacker_is_the_robot_behind_the_ball() {
        // Ball at the centre; robot 1 just behind it (towards its own goal, +x), robot 2
        // closer but in front of it (towards ours): 1 must attack.
        let mut o = Opponents::new(OpponentKind::RuleBased, FieldGeometry::FIVE_A_SIDE, 5);
        let mut t = kickoff_truth(5);
        t.theirs[1].x_mm = 120.0;
        t.theirs[1].y_mm = 0.0;
        t.theirs[2].x_mm = -90.0;
        t.theirs[2].y_mm = 10.0;
        o.wheel_refs(&t, GamePhase::Play);
        assert_eq!(o.rule_based_roles()[1], RuleRole::Attacker);
        assert_eq!(o.chaser(), Some(1));
        // Right behind it and facing our goal (−x): it drives forward, through the ball.
        t.theirs[1].x_mm = CONTACT_MM + 20.0;
        t.theirs[1].heading_rad = PI;
        let refs = o.wheel_refs(&t, GamePhase::Play);
        assert!(refs[1][0] > 500.0 && refs[1][1] > 500.0, "{:?}", refs[1]);
    }

    #[test]
    fn rule_based_goalie_stays_on_its_line_level_with_the_ball() {
        let g = FieldGeometry::FIVE_A_SIDE;
        let mut o = Opponents::new(OpponentKind::RuleBased, g, 5);
        let mut t = kickoff_truth(5);
        t.ball.x_mm = 200.0;
        t.ball.y_mm = 150.0;
        t.theirs[0].y_mm = 0.0;
        let refs = o.wheel_refs(&t, GamePhase::Play);
        // Facing +y (π/2) and the ball at +y: it drives forward, along its line.
        assert!(refs[0][0] > 0.0 && refs[0][1] > 0.0, "{:?}", refs[0]);
        t.ball.y_mm = -150.0;
        let refs = o.wheel_refs(&t, GamePhase::Play);
        assert!(refs[0][0] < 0.0 && refs[0][1] < 0.0, "{:?}", refs[0]);
    }
}
