//! The basic behaviours of §4 of the paper, which turn a role into wheel speeds: target
//! reaching, ball shooting and obstacle avoidance, and on top of them the goalie, the goal
//! area rule and the wall handling.
//!
//! The robot is a differential drive with two symmetric faces (a cube): it may drive either
//! end first, and a heading and its opposite push the ball equally well. Wheel speeds are
//! surface speeds in mm/s; `v = (l + r) / 2`, `ω = (r − l) / WHEEL_BASE_MM`.
//!
//! * **Target reaching** ([`reach`]): move along a travel direction that bends the straight
//!   line to the target into a circular arc arriving along the desired direction (the arc
//!   through robot and target tangent to that direction has chord angle `γ` half way between
//!   start and end tangents, so the start tangent is `2γ − ψ`); the bend is reduced where the
//!   arc would leave the field. The robot turns towards the travel direction with a
//!   proportional law, drives forwards or backwards, whichever is the smaller turn (with
//!   hysteresis), and brakes along a constant-deceleration profile to the requested end
//!   speed. Within the position tolerance it stops translating and turns on the spot to the
//!   requested facing; a second, wider tolerance keeps it from dithering at the edge.
//! * **Obstacle avoidance** ([`deflect`]): tangent-based. For every obstacle nearer than the
//!   target whose safety circle the travel direction would cut, the direction is turned to
//!   the circle's tangent on the side it already leans to; inside a safety circle the
//!   component towards the obstacle is removed. Repeated a few passes for several obstacles.
//!   A safety circle never covers the target (it shrinks), so a target next to a robot stays
//!   reachable.
//! * **Walls** ([`slide_along_walls`]): next to a wall the component of the travel direction
//!   into it is removed, so a robot slides along instead of pushing; the goals count as
//!   walls for robots.
//! * **Ball shooting** ([`shoot`]): the imaginary shooting line runs through the (led) ball
//!   and the target point in the opponent's goal ([`choose_shot_target`]: the point of the
//!   goal mouth whose line passes farthest from the opponents, e.g. away from their goalie).
//!   Until the robot is behind the ball inside a cone around that line it goes to an aiming
//!   point [`AIM_BACK_MM`] behind the ball on the line, arriving along the line and steering
//!   around the ball; once inside the cone it drives through the ball along an arc that
//!   meets the line at the ball, at full speed. Near a wall the line is tilted so that the
//!   aiming point stays on the field ([`shooting_direction`]): the robot then approaches
//!   along the wall.
//! * **Blocking** ([`block`]): an attacker facing a ball that rolls into our goal stands on
//!   its path instead ([`threat_block_point`]).
//! * **Goalie** ([`goalie`]): stays on a line just in front of our goal line, facing along y,
//!   and tracks the ball's y (or where a ball moving towards our goal will cross the line),
//!   clamped to the goal mouth. A slow ball inside our goal area is cleared to the side.
//! * Every robot but the goalie keeps its targets out of our own goal area.

use core::f32::consts::{FRAC_PI_2, PI};

use shared_types::{
    FieldGeometry, BALL_RADIUS_MM, MAX_TEAM_SIZE, MAX_WHEEL_SPEED_MM_S, ROBOT_SIZE_MM,
    WHEEL_BASE_MM,
};

use crate::geom::{
    clamp_to_field, clampf, dist_to_segment, in_own_goal_area, out_of_own_goal_area, wrap_angle,
    wrap_half_turn, Vec2, ROBOT_HALF_MM, WALL_MARGIN_MM,
};

/// Distance of the aiming point behind the ball on the shooting line.
pub const AIM_BACK_MM: f32 = 130.0;
/// Speed at the aiming point, as a fraction of the speed limit: the robot does not stop
/// there but runs on into the drive-through.
pub const AIM_END_SPEED_FRACTION: f32 = 0.5;
/// Half-angle of the cone behind the ball (seen from the robot, around the shooting line)
/// in which the drive-through starts.
pub const PUSH_CONE_RAD: f32 = 0.45;
/// Half-angle of that cone once the drive-through has started.
pub const PUSH_CONE_KEEP_RAD: f32 = 0.75;
/// Share of the robot's travel time (at full speed) by which the ball is led.
pub const LEAD_FRACTION: f32 = 0.6;
/// Longest lead.
pub const MAX_LEAD_S: f32 = 0.4;
/// Inset of the shot target range from each post, beyond the ball's radius.
pub const POST_MARGIN_MM: f32 = 25.0;
/// Clearance between a shot line and an opponent's edge beyond which lines count as equally
/// clear.
pub const SHOT_CLEARANCE_CAP_MM: f32 = 200.0;
/// Centre-to-centre distance at which a robot touches the ball.
pub const BALL_CONTACT_MM: f32 = ROBOT_HALF_MM + BALL_RADIUS_MM;
/// Safety distance kept from other robots (centre to centre): two robots' half diagonals
/// plus a margin.
pub const ROBOT_SAFETY_MM: f32 = ROBOT_SIZE_MM * core::f32::consts::SQRT_2 + 40.0;
/// Safety distance kept from the ball by robots that must not touch it.
pub const BALL_SAFETY_MM: f32 = BALL_CONTACT_MM + 45.0;
/// Clearance kept between non-goalie targets and our goal area.
pub const GOAL_AREA_KEEP_OUT_MM: f32 = ROBOT_HALF_MM + 10.0;

/// A robot's pose in the field frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Pose {
    /// Centre.
    pub pos: Vec2,
    /// Heading, counter-clockwise from +x.
    pub heading_rad: f32,
}

impl Pose {
    /// A pose from its parts.
    pub const fn new(x_mm: f32, y_mm: f32, heading_rad: f32) -> Pose {
        Pose {
            pos: Vec2::new(x_mm, y_mm),
            heading_rad,
        }
    }
}

/// Wheel surface speeds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Wheels {
    /// Left wheel, positive forward.
    pub left_mm_s: f32,
    /// Right wheel, positive forward.
    pub right_mm_s: f32,
}

impl Wheels {
    /// Both wheels stopped.
    pub const STOP: Wheels = Wheels {
        left_mm_s: 0.0,
        right_mm_s: 0.0,
    };

    /// Wheel speeds for forward speed `v_mm_s` and turn rate `omega_rad_s`, saturated to
    /// `max_mm_s` per wheel. The turn keeps priority: the forward speed gives way first, so
    /// a saturated command still turns as asked (up to the wheels' limit).
    pub fn from_unicycle(v_mm_s: f32, omega_rad_s: f32, max_mm_s: f32) -> Wheels {
        let max = clampf(max_mm_s, 0.0, f32::MAX);
        let half = clampf(omega_rad_s * WHEEL_BASE_MM / 2.0, -max, max);
        let room = max - half.abs();
        let v = clampf(v_mm_s, -room, room);
        Wheels {
            left_mm_s: v - half,
            right_mm_s: v + half,
        }
        .sanitized(max)
    }

    /// Non-finite speeds become 0, the rest are clamped to `±max_mm_s`.
    pub fn sanitized(self, max_mm_s: f32) -> Wheels {
        let max = clampf(max_mm_s, 0.0, f32::MAX);
        let f = |w: f32| {
            if w.is_finite() {
                clampf(w, -max, max)
            } else {
                0.0
            }
        };
        Wheels {
            left_mm_s: f(self.left_mm_s),
            right_mm_s: f(self.right_mm_s),
        }
    }

    /// Forward speed.
    pub fn v_mm_s(self) -> f32 {
        (self.left_mm_s + self.right_mm_s) / 2.0
    }

    /// Turn rate.
    pub fn omega_rad_s(self) -> f32 {
        (self.right_mm_s - self.left_mm_s) / WHEEL_BASE_MM
    }
}

/// Tuning of the drive controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveParams {
    /// Wheel speed limit.
    pub max_speed_mm_s: f32,
    /// Deceleration assumed by the braking profile.
    pub brake_mm_s2: f32,
    /// Proportional gain from heading error to turn rate, 1/s.
    pub turn_gain_per_s: f32,
    /// Turn-rate limit.
    pub max_turn_rad_s: f32,
    /// Extra heading error (beyond a quarter turn) before switching which end leads.
    pub reverse_hysteresis_rad: f32,
    /// Default position tolerance for target reaching.
    pub position_tolerance_mm: f32,
    /// Default heading tolerance for target reaching.
    pub heading_tolerance_rad: f32,
}

impl DriveParams {
    /// Defaults for a MiroSot robot limited to `max_speed_mm_s`.
    pub fn new(max_speed_mm_s: f32) -> DriveParams {
        DriveParams {
            max_speed_mm_s,
            brake_mm_s2: 2500.0,
            turn_gain_per_s: 9.0,
            max_turn_rad_s: 18.0,
            reverse_hysteresis_rad: 0.35,
            position_tolerance_mm: 15.0,
            heading_tolerance_rad: 0.08,
        }
    }
}

/// What a robot's controller remembers between frames (hysteresis only).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DriveMemory {
    /// Driving back end first.
    pub reverse: bool,
    /// Inside the position tolerance of the current target.
    pub arrived: bool,
    /// In the drive-through phase of ball shooting.
    pub pushing: bool,
}

/// The facing wanted at a target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Facing {
    /// Any heading.
    Free,
    /// Along this direction, either end first (heading modulo π).
    Axis(f32),
    /// Exactly this heading.
    Exact(f32),
}

/// A target for [`reach`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Where to go.
    pub pos: Vec2,
    /// Travel direction to arrive along (bends the path into an arc), if any.
    pub arrive_along_rad: Option<f32>,
    /// Facing once there.
    pub facing: Facing,
    /// Speed wanted on arrival: 0 to stop there, more to drive through.
    pub end_speed_mm_s: f32,
    /// Position tolerance (stop within it).
    pub tolerance_mm: f32,
    /// Heading tolerance once there.
    pub heading_tolerance_rad: f32,
}

impl Target {
    /// Stop at `pos` with the given facing, default tolerance.
    pub fn stop_at(pos: Vec2, facing: Facing, p: &DriveParams) -> Target {
        let arrive = match facing {
            Facing::Free => None,
            Facing::Axis(a) | Facing::Exact(a) => Some(a),
        };
        Target {
            pos,
            arrive_along_rad: arrive,
            facing,
            end_speed_mm_s: 0.0,
            tolerance_mm: p.position_tolerance_mm,
            heading_tolerance_rad: p.heading_tolerance_rad,
        }
    }
}

/// Largest number of obstacles: every other robot on the field and the ball.
pub const MAX_OBSTACLES: usize = 2 * MAX_TEAM_SIZE + 1;

/// A fixed-capacity set of circular obstacles (centre, safety radius).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacles {
    items: [(Vec2, f32); MAX_OBSTACLES],
    len: usize,
}

impl Default for Obstacles {
    fn default() -> Self {
        Obstacles::new()
    }
}

impl Obstacles {
    /// No obstacles.
    pub const fn new() -> Obstacles {
        Obstacles {
            items: [(Vec2::ZERO, 0.0); MAX_OBSTACLES],
            len: 0,
        }
    }

    /// Adds an obstacle; non-finite ones and those beyond the capacity are ignored.
    pub fn push(&mut self, centre: Vec2, safety_mm: f32) {
        if self.len < MAX_OBSTACLES && centre.is_finite() && safety_mm.is_finite() {
            self.items[self.len] = (centre, safety_mm.max(0.0));
            self.len += 1;
        }
    }

    /// The obstacles.
    pub fn as_slice(&self) -> &[(Vec2, f32)] {
        &self.items[..self.len]
    }

    /// A copy with every safety radius scaled by `k` where the obstacle lies within
    /// `radius_mm` of `near` (used to let the attacker fight for the ball).
    pub fn scaled_near(&self, near: Vec2, radius_mm: f32, k: f32) -> Obstacles {
        let mut out = *self;
        for it in out.items[..out.len].iter_mut() {
            if it.0.dist(near) < radius_mm {
                it.1 *= k;
            }
        }
        out
    }
}

/// Turns the travel direction `dir_rad` from `pos` around the obstacles on the way to
/// `target`. See the module docs. An obstacle's safety circle is shrunk so that it never
/// contains the target (down to nothing): a target next to a robot stays reachable, and
/// the robot then touches it rather than circling for ever.
pub fn deflect(pos: Vec2, dir_rad: f32, target: Vec2, obstacles: &Obstacles) -> f32 {
    let reach_mm = pos.dist(target);
    // What does not depend on the direction, once per obstacle rather than once per pass
    // (the same values: each is a function of the positions only).
    let mut near = [Near::default(); MAX_OBSTACLES];
    let mut count = 0;
    for &(c, r) in obstacles.as_slice() {
        let d = c - pos;
        let dist = d.norm();
        let r = r.min(c.dist(target) - 1.0);
        if r <= 0.0 || (dist - r).partial_cmp(&reach_mm) != Some(core::cmp::Ordering::Less) {
            continue;
        }
        near[count] = Near {
            to_obs: d.angle(),
            inside: dist <= r,
            // Only used outside the circle, where it is what the test needs.
            half: if dist <= r { 0.0 } else { (r / dist).asin() },
        };
        count += 1;
    }
    let near = &near[..count];
    let mut dir = dir_rad;
    for _pass in 0..4 {
        let mut changed = false;
        for o in near {
            let rel = wrap_angle(dir - o.to_obs);
            if o.inside {
                // Inside the safety circle: no component towards the obstacle.
                if rel.abs() < FRAC_PI_2 {
                    dir = o.to_obs + FRAC_PI_2.copysign(if rel == 0.0 { 1.0 } else { rel });
                    changed = true;
                }
                continue;
            }
            if rel.abs() < o.half - 1e-4 {
                dir = o.to_obs + o.half.copysign(if rel == 0.0 { 1.0 } else { rel });
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    wrap_angle(dir)
}

/// An obstacle [`deflect`] may turn from: its direction, whether the robot is inside its
/// (shrunk) safety circle, and otherwise the half angle the circle subtends.
#[derive(Debug, Clone, Copy, Default)]
struct Near {
    to_obs: f32,
    inside: bool,
    half: f32,
}

/// Drives along the travel direction `dir_rad` at up to `speed_mm_s`, either end first.
pub fn drive_along(
    pose: Pose,
    dir_rad: f32,
    speed_mm_s: f32,
    mem: &mut DriveMemory,
    p: &DriveParams,
) -> Wheels {
    let fwd_err = wrap_angle(dir_rad - pose.heading_rad);
    let rev_err = wrap_angle(dir_rad - pose.heading_rad - PI);
    let limit = FRAC_PI_2 + p.reverse_hysteresis_rad;
    if mem.reverse && rev_err.abs() > limit {
        mem.reverse = false;
    } else if !mem.reverse && fwd_err.abs() > limit {
        mem.reverse = true;
    }
    let (err, sign) = if mem.reverse {
        (rev_err, -1.0)
    } else {
        (fwd_err, 1.0)
    };
    let along = err.cos().max(0.0);
    let v = sign * speed_mm_s * along * along;
    let omega = clampf(p.turn_gain_per_s * err, -p.max_turn_rad_s, p.max_turn_rad_s);
    Wheels::from_unicycle(v, omega, p.max_speed_mm_s)
}

/// Turns on the spot to `facing`; stops when within `tol_rad`.
fn turn_to(pose: Pose, facing: Facing, tol_rad: f32, p: &DriveParams) -> Wheels {
    let err = match facing {
        Facing::Free => 0.0,
        Facing::Axis(a) => wrap_half_turn(a - pose.heading_rad),
        Facing::Exact(a) => wrap_angle(a - pose.heading_rad),
    };
    if err.abs() <= tol_rad {
        return Wheels::STOP;
    }
    let omega = clampf(p.turn_gain_per_s * err, -p.max_turn_rad_s, p.max_turn_rad_s);
    Wheels::from_unicycle(0.0, omega, p.max_speed_mm_s)
}

/// The travel direction that bends the line from `pos` to `target` into an arc arriving
/// along `along_rad` (bend limited to `max_bend_rad`).
pub fn arc_direction(pos: Vec2, target: Vec2, along_rad: f32, max_bend_rad: f32) -> f32 {
    let gamma = (target - pos).angle();
    let delta = wrap_angle(gamma - along_rad);
    wrap_angle(gamma + clampf(delta, -max_bend_rad, max_bend_rad))
}

/// How far ahead [`arc_direction_inside`] checks that an arc stays on the field.
pub const ARC_PROBE_MM: f32 = 100.0;

/// [`arc_direction`], with the bend halved (then dropped) while the direction would take the
/// robot off the field within [`ARC_PROBE_MM`]: an arc must not run into a wall.
pub fn arc_direction_inside(
    g: &FieldGeometry,
    pos: Vec2,
    target: Vec2,
    along_rad: f32,
    max_bend_rad: f32,
) -> f32 {
    let lim_x = g.half_length_mm() - ROBOT_HALF_MM;
    let lim_y = g.half_width_mm() - ROBOT_HALF_MM;
    for k in [1.0, 0.5] {
        let dir = arc_direction(pos, target, along_rad, max_bend_rad * k);
        let probe = pos + Vec2::from_angle(dir) * ARC_PROBE_MM;
        if probe.x.abs() <= lim_x && probe.y.abs() <= lim_y {
            return dir;
        }
    }
    (target - pos).angle()
}

/// Within this distance of a wall, a travel direction into the wall is turned along it.
pub const WALL_SLIDE_MM: f32 = 30.0;

/// `dir_rad` with its component into a wall removed when `pos` is within [`WALL_SLIDE_MM`]
/// of where a robot centre meets that wall (the goal mouths are open).
pub fn slide_along_walls(g: &FieldGeometry, pos: Vec2, dir_rad: f32) -> f32 {
    let mut d = Vec2::from_angle(dir_rad);
    let lim_x = g.half_length_mm() - ROBOT_HALF_MM - WALL_SLIDE_MM;
    let lim_y = g.half_width_mm() - ROBOT_HALF_MM - WALL_SLIDE_MM;
    if pos.y.abs() > lim_y && d.y * pos.y > 0.0 {
        d.y = 0.0;
    }
    // Robots have no business in the goals: the end walls count as closed.
    if pos.x.abs() > lim_x && d.x * pos.x > 0.0 {
        d.x = 0.0;
    }
    if d.norm() < 0.2 {
        // Straight into the wall (or a corner): keep the original direction.
        return dir_rad;
    }
    d.angle()
}

/// Target reaching: drives to `t`, around `obstacles`, sliding along walls. See the module
/// docs.
pub fn reach(
    g: &FieldGeometry,
    pose: Pose,
    t: &Target,
    obstacles: &Obstacles,
    mem: &mut DriveMemory,
    p: &DriveParams,
) -> Wheels {
    if !pose.pos.is_finite() || !pose.heading_rad.is_finite() || !t.pos.is_finite() {
        return Wheels::STOP;
    }
    let to = t.pos - pose.pos;
    let rho = to.norm();
    let tol = t.tolerance_mm.max(1.0);
    let stopping = t.end_speed_mm_s <= 0.0;
    if stopping && (rho < tol || (mem.arrived && rho < 2.0 * tol)) {
        mem.arrived = true;
        return turn_to(pose, t.facing, t.heading_tolerance_rad, p);
    }
    mem.arrived = false;
    let mut dir = match t.arrive_along_rad {
        Some(a) if a.is_finite() => arc_direction_inside(g, pose.pos, t.pos, a, 1.2),
        _ => to.angle(),
    };
    dir = deflect(pose.pos, dir, t.pos, obstacles);
    dir = slide_along_walls(g, pose.pos, dir);
    let end = clampf(t.end_speed_mm_s, 0.0, p.max_speed_mm_s);
    let run = (rho - if stopping { tol * 0.5 } else { 0.0 }).max(0.0);
    let speed = (end * end + 2.0 * p.brake_mm_s2 * run).sqrt();
    drive_along(pose, dir, speed.min(p.max_speed_mm_s), mem, p)
}

/// The target point in the opponent's goal for a shot from `ball`: of seven points spread
/// evenly over the goal mouth (inside the posts by the ball's radius and
/// [`POST_MARGIN_MM`], 20 mm behind the goal line), the one whose line from the ball passes
/// farthest from every opponent (the clearance from the robot's edge counts up to
/// [`SHOT_CLEARANCE_CAP_MM`]; beyond that all lines are equally clear). Ties go to the most
/// central point, the +y one first.
pub fn choose_shot_target(g: &FieldGeometry, ball: Vec2, opponents: &[Vec2]) -> Vec2 {
    const N: usize = 7;
    let x = g.half_length_mm() + 20.0;
    let half = (g.goal_width_mm / 2.0 - BALL_RADIUS_MM - POST_MARGIN_MM).max(0.0);
    let mut best = Vec2::new(x, 0.0);
    if !ball.is_finite() {
        return best;
    }
    let mut best_score = f32::NEG_INFINITY;
    // Centre first, then alternately outwards (+y first), so that ties go to the centre.
    for k in 0..N {
        let i = (k as i32 + 1) / 2 * if k % 2 == 1 { 1 } else { -1 };
        let y = half * i as f32 / ((N / 2) as f32);
        let cand = Vec2::new(x, y);
        let mut clear = SHOT_CLEARANCE_CAP_MM;
        for &o in opponents.iter().take(MAX_TEAM_SIZE) {
            if o.is_finite() {
                let d = dist_to_segment(o, ball, cand) - ROBOT_HALF_MM;
                clear = clear.min(d.max(0.0));
            }
        }
        // A slight preference for the centre among equally clear lines.
        let score = clear - 0.02 * y.abs();
        if score > best_score + 1e-3 {
            best_score = score;
            best = cand;
        }
    }
    best
}

/// If the ball rolls towards our goal and would reach the goal line inside the mouth (plus
/// a robot's width) before stopping, the point on its path where a robot at `from` can
/// meet it (never behind the goalie's line).
pub fn threat_block_point(g: &FieldGeometry, from: Vec2, ball: Vec2, vel: Vec2) -> Option<Vec2> {
    if !(ball.is_finite() && vel.is_finite() && from.is_finite()) || vel.x > -300.0 {
        return None;
    }
    let line_x = -g.half_length_mm();
    let t = (line_x - ball.x) / vel.x;
    let y = ball.y + vel.y * t;
    let speed = vel.norm();
    let stop = speed * speed / (2.0 * BALL_DECEL_MM_S2);
    let reaches = ball.dist(Vec2::new(line_x, y)) < stop;
    if !(reaches && y.abs() < g.goal_width_mm / 2.0 + ROBOT_SIZE_MM) {
        return None;
    }
    let at = intercept_ball(g, from, ball, vel, 0.8 * MAX_WHEEL_SPEED_MM_S, 0.0);
    Some(Vec2::new(at.x.max(goalie_line_x(g)), at.y))
}

/// The attacker's answer to a shot at our goal: stand on the ball's path at `at` (from
/// [`threat_block_point`]), across the path; our goal area is allowed.
pub fn block(
    g: &FieldGeometry,
    pose: Pose,
    at: Vec2,
    vel: Vec2,
    obstacles: &Obstacles,
    mem: &mut DriveMemory,
    p: &DriveParams,
) -> Wheels {
    mem.pushing = false;
    let across = vel.angle() + FRAC_PI_2;
    let mut t = Target::stop_at(at, Facing::Axis(across), p);
    t.arrive_along_rad = None;
    t.tolerance_mm = 20.0;
    reach(g, pose, &t, obstacles, mem, p)
}

/// The shooting line's direction at `ball` towards `target`, tilted near the walls so that
/// the aiming point stays on the field: along a side wall the robot approaches along the
/// wall; along an end wall it approaches along that wall, and at our own end pushes away
/// from our goal.
pub fn shooting_direction(g: &FieldGeometry, ball: Vec2, target: Vec2) -> Vec2 {
    let mut u = (target - ball).normalized_or(Vec2::new(1.0, 0.0));
    let lim_y = g.half_width_mm() - ROBOT_HALF_MM - 5.0;
    let lim_x = g.half_length_mm() - ROBOT_HALF_MM - 5.0;
    let aim = ball - u * AIM_BACK_MM;
    if aim.y.abs() > lim_y {
        let s = aim.y.signum();
        let uy = clampf((ball.y - s * lim_y) / AIM_BACK_MM, -1.0, 1.0);
        let ux = (1.0 - uy * uy)
            .max(0.0)
            .sqrt()
            .copysign(if u.x == 0.0 { 1.0 } else { u.x });
        u = Vec2::new(ux, uy);
    }
    let aim = ball - u * AIM_BACK_MM;
    if aim.x.abs() > lim_x {
        let s = aim.x.signum();
        let ux = clampf((ball.x - s * lim_x) / AIM_BACK_MM, -1.0, 1.0);
        let away = if ball.y == 0.0 { 1.0 } else { ball.y.signum() };
        let uy_sign = if s < 0.0 { away } else { -away };
        let uy = (1.0 - ux * ux).max(0.0).sqrt() * uy_sign;
        u = Vec2::new(ux, uy);
    }
    u
}

/// Deceleration assumed for a rolling ball when predicting it.
pub const BALL_DECEL_MM_S2: f32 = 400.0;

/// Where the ball will be in `t_s` (at most 2 s): rolling straight with the constant
/// deceleration [`BALL_DECEL_MM_S2`] until it stops, clamped to the field (wall bounces are
/// not modelled).
pub fn predict_ball(g: &FieldGeometry, ball: Vec2, vel: Vec2, t_s: f32) -> Vec2 {
    let v = if vel.is_finite() { vel } else { Vec2::ZERO };
    let speed = v.norm();
    let t = clampf(t_s, 0.0, 2.0).min(speed / BALL_DECEL_MM_S2);
    let travel = speed * t - 0.5 * BALL_DECEL_MM_S2 * t * t;
    let dir = v.normalized_or(Vec2::ZERO);
    clamp_to_field(g, ball + dir * travel, BALL_RADIUS_MM)
}

/// Where a robot at `from` can meet a rolling ball: the ball's predicted position at the
/// earliest time (in 40 ms steps up to 2 s) at which the robot, at `speed_mm_s` on average
/// and `extra_mm` further to go, gets there; the ball's resting place if never.
pub fn intercept_ball(
    g: &FieldGeometry,
    from: Vec2,
    ball: Vec2,
    vel: Vec2,
    speed_mm_s: f32,
    extra_mm: f32,
) -> Vec2 {
    let speed = speed_mm_s.max(100.0);
    let mut t = 0.0;
    let mut at = ball;
    for _ in 0..50 {
        at = predict_ball(g, ball, vel, t);
        if (from.dist(at) + extra_mm) / speed <= t {
            return at;
        }
        t += 0.04;
    }
    at
}

/// Ball shooting towards `target` (a point in the opponent's goal). `obstacles` holds the
/// other robots (not the ball). `keep_out_of_goal_area`: false only for the goalie.
///
/// The ball is led by its velocity times a share of the robot's travel time
/// ([`LEAD_FRACTION`], at most [`MAX_LEAD_S`]). Inside the cone behind the ball (half-angle
/// [`PUSH_CONE_RAD`], widened to [`PUSH_CONE_KEEP_RAD`] once pushing, or touching it from
/// behind) the robot drives through the ball at full speed along the arc that meets the
/// shooting line at the ball. Elsewhere it goes to the aiming point [`AIM_BACK_MM`] behind
/// the ball on the line, arriving along the line at [`AIM_END_SPEED_FRACTION`] of full speed,
/// around the ball and the other robots; robots near the ball count smaller (the attacker
/// fights for it).
#[allow(clippy::too_many_arguments)]
pub fn shoot(
    g: &FieldGeometry,
    pose: Pose,
    ball: Vec2,
    ball_vel: Vec2,
    target: Vec2,
    obstacles: &Obstacles,
    keep_out_of_goal_area: bool,
    mem: &mut DriveMemory,
    p: &DriveParams,
) -> Wheels {
    if !pose.pos.is_finite() || !pose.heading_rad.is_finite() || !ball.is_finite() {
        return Wheels::STOP;
    }
    let vel = if ball_vel.is_finite() {
        ball_vel
    } else {
        Vec2::ZERO
    };
    let lead_s =
        (pose.pos.dist(ball) / p.max_speed_mm_s.max(100.0) * LEAD_FRACTION).min(MAX_LEAD_S);
    let b = clamp_to_field(g, ball + vel * lead_s, BALL_RADIUS_MM);
    let u = shooting_direction(g, b, target);
    let along = u.angle();
    let to_ball = b - pose.pos;
    let dist = to_ball.norm();
    let s = (pose.pos - b).dot(u);
    let off_line = wrap_angle(to_ball.angle() - along).abs();
    let cone = if mem.pushing {
        PUSH_CONE_KEEP_RAD
    } else {
        PUSH_CONE_RAD
    };
    let behind = s < -0.5 * BALL_CONTACT_MM;
    let touching = dist < BALL_CONTACT_MM + 25.0 && s < 0.0 && off_line < 1.1;
    mem.pushing = (behind && off_line < cone) || (mem.pushing && touching);

    let obs = obstacles.scaled_near(b, 2.5 * ROBOT_SIZE_MM, 0.6);
    let keep = |q: Vec2| {
        let q = clamp_to_field(g, q, ROBOT_HALF_MM);
        if keep_out_of_goal_area {
            out_of_own_goal_area(g, q, GOAL_AREA_KEEP_OUT_MM)
        } else {
            q
        }
    };
    if mem.pushing {
        let through = keep(b + u * (BALL_CONTACT_MM + 60.0));
        let mut dir = if dist > BALL_CONTACT_MM + 10.0 {
            arc_direction(pose.pos, b, along, 0.6)
        } else {
            (through - pose.pos).angle()
        };
        dir = deflect(pose.pos, dir, b, &obs);
        dir = slide_along_walls(g, pose.pos, dir);
        return drive_along(pose, dir, p.max_speed_mm_s, mem, p);
    }
    let aim = keep(b - u * AIM_BACK_MM);
    let mut obs_ball = obs;
    obs_ball.push(b, BALL_SAFETY_MM);
    let t = Target {
        pos: aim,
        arrive_along_rad: Some(along),
        facing: Facing::Axis(along),
        end_speed_mm_s: AIM_END_SPEED_FRACTION * p.max_speed_mm_s,
        tolerance_mm: p.position_tolerance_mm,
        heading_tolerance_rad: p.heading_tolerance_rad,
    };
    reach(g, pose, &t, &obs_ball, mem, p)
}

/// The x of the goalie's line: just in front of our goal line.
pub fn goalie_line_x(g: &FieldGeometry) -> f32 {
    -g.half_length_mm() + ROBOT_HALF_MM + 15.0
}

/// The goalie: tracks the ball's y on its line, clamped to the goal mouth, facing along y;
/// clears a slow ball from inside our goal area. `obstacles` holds the other robots.
pub fn goalie(
    g: &FieldGeometry,
    pose: Pose,
    ball: Vec2,
    ball_vel: Vec2,
    obstacles: &Obstacles,
    mem: &mut DriveMemory,
    p: &DriveParams,
) -> Wheels {
    if !pose.pos.is_finite() || !pose.heading_rad.is_finite() {
        return Wheels::STOP;
    }
    let x = goalie_line_x(g);
    let vel = if ball_vel.is_finite() {
        ball_vel
    } else {
        Vec2::ZERO
    };
    let ball_ok = ball.is_finite();
    let speed = vel.norm();
    if ball_ok && in_own_goal_area(g, ball, 0.0) && ball.x > x - 10.0 && speed < 400.0 {
        let side = if ball.y >= 0.0 { 1.0 } else { -1.0 };
        let out = Vec2::new(0.0, side * g.half_width_mm() * 0.8);
        return shoot(g, pose, ball, vel, out, obstacles, false, mem, p);
    }
    mem.pushing = false;
    let mut y = if ball_ok { ball.y } else { 0.0 };
    if ball_ok && vel.x < -100.0 {
        let t = (x - ball.x) / vel.x;
        if (0.0..1.5).contains(&t) {
            y = ball.y + vel.y * t;
        }
    }
    let lim = g.goal_width_mm / 2.0 - ROBOT_HALF_MM / 2.0;
    let target = Vec2::new(x, clampf(y, -lim, lim));
    let t = Target {
        pos: target,
        arrive_along_rad: None,
        facing: Facing::Axis(FRAC_PI_2),
        end_speed_mm_s: 0.0,
        tolerance_mm: 8.0,
        heading_tolerance_rad: p.heading_tolerance_rad,
    };
    // The goalie drives along its line: aim at the target directly, no arc.
    reach(g, pose, &t, obstacles, mem, p)
}

/// A helper or the defender: goes to its formation target (kept on the field and out of our
/// goal area) with the given facing, around the other robots and the ball.
pub fn position_at(
    g: &FieldGeometry,
    pose: Pose,
    target: Vec2,
    facing: Facing,
    obstacles: &Obstacles,
    mem: &mut DriveMemory,
    p: &DriveParams,
) -> Wheels {
    let pos = out_of_own_goal_area(
        g,
        clamp_to_field(g, target, WALL_MARGIN_MM),
        GOAL_AREA_KEEP_OUT_MM,
    );
    let mut t = Target::stop_at(pos, facing, p);
    // Far from the target, arrive along the straight line; the facing is fixed on the spot.
    t.arrive_along_rad = None;
    t.tolerance_mm = 25.0;
    reach(g, pose, &t, obstacles, mem, p)
}
