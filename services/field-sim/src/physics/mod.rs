//! Fixed-step physics of the field: ten differential-drive robots and the ball.
//!
//! # Model
//!
//! * **Field.** The boundary is one closed polygon (16 vertices, counter-clockwise): the side
//!   walls, the 45° corner triangles of [`FieldGeometry::corner_mm`], the end walls and, at
//!   each end, the goal box (mouth [`FieldGeometry::goal_width_mm`] wide, depth
//!   [`FieldGeometry::goal_depth_mm`] behind the goal line). The four goal posts are the
//!   polygon's reflex vertices.
//! * **Robots** are 75 mm squares, driven kinematically: the wheel references are sanitised
//!   (NaN → 0, clamped to ±[`MAX_WHEEL_SPEED_MM_S`]), scaled by a per-wheel gain (1 unless
//!   [`PhysicsParams::wheel_gain_sigma`] > 0) and followed by a first-order motor lag with
//!   time constant [`PhysicsParams::motor_time_constant_s`], discretised exactly
//!   (`w += (target − w)(1 − e^(−dt/τ))`), so the lag is the same at any step rate. The body
//!   moves with `v = (l + r)/2`, `ω = (r − l)/WHEEL_BASE_MM` (midpoint heading integration).
//!   A robot has no momentum of its own: its velocity is whatever its wheels give.
//! * **Robot contacts** (robot–robot and robot–wall) are resolved on positions, with the true
//!   square shapes: robot–robot by the separating-axis test (minimum translation, split
//!   equally, both robots weigh the same); robot–wall by pushing every robot corner out of
//!   every wall half-plane it crossed, and every wall vertex (goal posts) out of the robot.
//!   Contacts translate robots and never rotate them. Because a robot's velocity is derived
//!   from its wheels each step, removing the penetration removes the approaching velocity:
//!   blocked wheels slip, and the robot's *effective* velocity (displacement / dt, in
//!   [`RobotState::vx_mm_s`]) is what contacts see. No contact can add kinetic energy.
//! * **Ball**: a disc of [`BALL_RADIUS_MM`]. Rolling resistance `dv/dt = −(a + k·v)` with
//!   `a` = [`PhysicsParams::ball_rolling_decel_mm_s2`] and `k` =
//!   [`PhysicsParams::ball_viscous_per_s`], integrated exactly for the speed and by the
//!   trapezoid rule for the position (so 500 Hz and 1000 Hz agree). It bounces off walls and
//!   posts with [`PhysicsParams::ball_wall_restitution`] and off robots (oriented square vs
//!   circle) with [`PhysicsParams::ball_robot_restitution`]; contacts are frictionless. A
//!   robot is infinitely heavy for the ball: the ball's normal velocity relative to the
//!   robot's contact point (effective velocity plus `ω × r`) is reversed and scaled by the
//!   restitution, so a moving face pushes and kicks the ball and a stationary robot only
//!   takes energy away. A ball squeezed between two bodies (opposing contact normals in one
//!   step) does not bounce: it takes the mean contact velocity of the squeezing robots minus
//!   any component into a wall, and the robots are pushed back off it (walls win over the
//!   ball, the ball over robots). A ball bouncing in a closing gap can still reach
//!   `(1 + e_r)/(1 − e_r·e_w)` ≈ 2.1× the closing speed before the gap closes, as a real one
//!   would; that energy comes from the driven robot.
//!
//! Steps longer than [`PhysicsParams::max_substep_s`] are split into equal sub-steps; steps
//! longer than 0.25 s are shortened to 0.25 s; a step of NaN, ∞ or ≤ 0 seconds does nothing.
//! The state is `f64`. Nothing here allocates.
//!
//! This file holds the state and the step; `params.rs` the parameters, `walls.rs` the
//! boundary, `robots.rs` the robot contacts, `ball.rs` the ball.

use core::f64::consts::{PI, SQRT_2};
use core::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

use serde::Deserialize;
use shared_types::{
    FieldGeometry, BALL_RADIUS_MM, MAX_TEAM_SIZE, MAX_WHEEL_SPEED_MM_S, ROBOT_SIZE_MM,
    WHEEL_BASE_MM,
};

use crate::rng::Rng;

mod ball;
mod params;
mod robots;
mod walls;

use ball::Contacts;
pub(crate) use params::check;
pub use params::{ParamError, PhysicsParams};
use walls::WallGrid;

/// Robot slots in the simulation: ours are `0..MAX_TEAM_SIZE`, theirs follow.
pub const ROBOT_COUNT: usize = 2 * MAX_TEAM_SIZE;

/// Half the robot's side.
const HALF: f64 = ROBOT_SIZE_MM as f64 / 2.0;
/// Half the robot's diagonal: the radius of the circle around the square.
const HALF_DIAG: f64 = HALF * SQRT_2;
const BALL_R: f64 = BALL_RADIUS_MM as f64;
const MAX_WHEEL: f64 = MAX_WHEEL_SPEED_MM_S as f64;
const WHEEL_BASE: f64 = WHEEL_BASE_MM as f64;
/// Vertices (and walls) of the boundary polygon.
const WALL_COUNT: usize = 16;
/// Relaxation passes over the robot contacts per sub-step.
const CONSTRAINT_PASSES: usize = 3;
/// Longest step simulated; longer steps are shortened.
const MAX_STEP_S: f64 = 0.25;
/// Contacts of the ball remembered within one sub-step.
const MAX_CONTACTS: usize = 24;
/// Below this a length counts as zero.
const EPS: f64 = 1e-9;
/// A squared half turn `h2` at most this (2⁻⁵⁴) makes the midpoint series of
/// [`Physics::substep`] give exactly `sin = half`, `cos = 1`: each correction term is at
/// most `h2` ≤ 2⁻⁵⁴, and `1 − x` for 0 ≤ x ≤ 2⁻⁵⁴ rounds to 1 (2⁻⁵⁴ is half the spacing of
/// the doubles below 1, and the tie goes to the even 1.0). A test checks it at the edge.
const TAYLOR_EXACT_H2: f64 = 1.0 / (1u64 << 54) as f64;

/// One of the two teams.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Team {
    /// Our team: defends the goal at −x, attacks +x.
    Us,
    /// The opponents: defend +x, attack −x.
    Them,
}

impl Team {
    /// The other team.
    pub fn other(self) -> Team {
        match self {
            Team::Us => Team::Them,
            Team::Them => Team::Us,
        }
    }

    /// Slot of robot `index` of this team in [`Physics::robots`].
    pub fn slot(self, index: usize) -> usize {
        match self {
            Team::Us => index,
            Team::Them => MAX_TEAM_SIZE + index,
        }
    }

    /// Wire value of [`shared_types::GameState::kickoff_team`]: 0 us, 1 them.
    pub fn as_u8(self) -> u8 {
        match self {
            Team::Us => 0,
            Team::Them => 1,
        }
    }

    /// +1 for us, −1 for them: the sign of x of the goal the team attacks.
    pub fn attack_sign(self) -> f32 {
        match self {
            Team::Us => 1.0,
            Team::Them => -1.0,
        }
    }
}

/// One robot's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    /// Centre x.
    pub x_mm: f64,
    /// Centre y.
    pub y_mm: f64,
    /// Heading, counter-clockwise from +x, in (−π, π].
    pub heading_rad: f64,
    /// Actual wheel surface speeds `[left, right]`, after the motor lag.
    pub wheel_mm_s: [f64; 2],
    /// Wheel references `[left, right]` in force, sanitised and clamped.
    pub wheel_ref_mm_s: [f64; 2],
    /// Effective velocity x over the last sub-step (after contacts).
    pub vx_mm_s: f64,
    /// Effective velocity y over the last sub-step (after contacts).
    pub vy_mm_s: f64,
    /// Angular velocity over the last sub-step.
    pub omega_rad_s: f64,
}

/// The ball's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BallState {
    /// Centre x.
    pub x_mm: f64,
    /// Centre y.
    pub y_mm: f64,
    /// Velocity x.
    pub vx_mm_s: f64,
    /// Velocity y.
    pub vy_mm_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct V2 {
    x: f64,
    y: f64,
}

impl V2 {
    const ZERO: V2 = V2 { x: 0.0, y: 0.0 };
    fn new(x: f64, y: f64) -> V2 {
        V2 { x, y }
    }
    fn dot(self, o: V2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    fn norm2(self) -> f64 {
        self.dot(self)
    }
}

impl Add for V2 {
    type Output = V2;
    fn add(self, o: V2) -> V2 {
        V2::new(self.x + o.x, self.y + o.y)
    }
}
impl Sub for V2 {
    type Output = V2;
    fn sub(self, o: V2) -> V2 {
        V2::new(self.x - o.x, self.y - o.y)
    }
}
impl Mul<f64> for V2 {
    type Output = V2;
    fn mul(self, k: f64) -> V2 {
        V2::new(self.x * k, self.y * k)
    }
}
impl Neg for V2 {
    type Output = V2;
    fn neg(self) -> V2 {
        V2::new(-self.x, -self.y)
    }
}
impl AddAssign for V2 {
    fn add_assign(&mut self, o: V2) {
        *self = *self + o;
    }
}
impl SubAssign for V2 {
    fn sub_assign(&mut self, o: V2) {
        *self = *self - o;
    }
}

/// One wall segment from `a` along `dir` for `len`, with the field on the `n` side.
#[derive(Debug, Clone, Copy, Default)]
struct Wall {
    a: V2,
    dir: V2,
    n: V2,
    len: f64,
}

/// Field dimensions used in the hot path, in `f64`.
#[derive(Debug, Clone, Copy, Default)]
struct Bounds {
    /// Half length.
    hl: f64,
    /// Half width.
    hw: f64,
    /// Half the goal mouth.
    gw: f64,
    /// Goal depth.
    depth: f64,
    /// Corner triangle side.
    corner: f64,
}

/// The simulated field: robots, ball, walls.
#[derive(Debug, Clone)]
pub struct Physics {
    geometry: FieldGeometry,
    params: PhysicsParams,
    team_size: usize,
    bounds: Bounds,
    walls: [Wall; WALL_COUNT],
    vertices: [V2; WALL_COUNT],
    reflex: [bool; WALL_COUNT],
    robots: [RobotState; ROBOT_COUNT],
    gains: [[f64; 2]; ROBOT_COUNT],
    /// Body axes (x, y) of each robot, refreshed after each kinematic update.
    axes: [(V2, V2); ROBOT_COUNT],
    ball: BallState,
    /// Bit `k` set: slot `k` is active.
    active: u16,
    /// Which walls and vertices a robot near the boundary can touch, by region.
    wall_grid: WallGrid,
    /// The exponentials of the last sub-step length.
    step_cache: StepCache,
    /// The ball's contacts of the current sub-step.
    contacts: Contacts,
}

/// `1 − e^(−h/τ)` (motor lag) and `e^(−k·h)` (ball rolling) for one sub-step length `h`:
/// a fixed step computes its exponentials once. The values are exactly those computed
/// in place.
#[derive(Debug, Clone, Copy)]
struct StepCache {
    h: f64,
    alpha: f64,
    roll_decay: f64,
}

/// Sanitises one wheel reference: NaN → 0, clamp to ±max (infinities included).
pub fn sanitize_wheel_ref(v: f32) -> f64 {
    if v.is_nan() {
        0.0
    } else {
        (v as f64).clamp(-MAX_WHEEL, MAX_WHEEL)
    }
}

pub use shared_types::wrap_angle;

fn body_axes(heading: f64) -> (V2, V2) {
    let (s, c) = heading.sin_cos();
    (V2::new(c, s), V2::new(-s, c))
}

/// The body axes after the forward axis `x` turns by `t` to `heading`: `x` rotated by the
/// Taylor series of `t`'s sine and cosine (to `t⁹` and `t⁸`: below 1e-16 for a turn up to
/// 0.12 rad, a 2 ms sub-step at the top turn rate), instead of the sine and cosine of
/// the heading (11 % of a headless match). Longer turns take [`body_axes`]. Placements set
/// the axes from the heading again, so the two never drift apart by more than rounding.
fn turned(x: V2, heading: f64, t: f64) -> (V2, V2) {
    if t.abs() > 0.12 {
        return body_axes(heading);
    }
    let t2 = t * t;
    let k = |n: f64| t2 * (1.0 / n);
    let s = t * (1.0 - k(6.0) * (1.0 - k(20.0) * (1.0 - k(42.0) * (1.0 - k(72.0)))));
    let c = 1.0 - k(2.0) * (1.0 - k(12.0) * (1.0 - k(30.0) * (1.0 - k(56.0))));
    let ax = V2::new(x.x * c - x.y * s, x.y * c + x.x * s);
    (ax, V2::new(-ax.y, ax.x))
}

fn sign(v: f64) -> f64 {
    if v < 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// Closest contact between a robot square (centre `c`, axes `ax`, `ay`) and a disc of radius
/// `r` at `b`: the normal from robot to disc, the penetration depth and the contact point.
fn box_disc_contact(c: V2, ax: V2, ay: V2, b: V2, r: f64) -> Option<(V2, f64, V2)> {
    let d = b - c;
    let reach = HALF_DIAG + r;
    if d.norm2() >= reach * reach {
        return None;
    }
    let lx = d.dot(ax);
    let ly = d.dot(ay);
    let qx = lx.clamp(-HALF, HALF);
    let qy = ly.clamp(-HALF, HALF);
    let ex = lx - qx;
    let ey = ly - qy;
    let dist2 = ex * ex + ey * ey;
    let (nl, depth, cl) = if dist2 > EPS * EPS {
        if dist2 >= r * r {
            return None;
        }
        let dist = dist2.sqrt();
        (V2::new(ex / dist, ey / dist), r - dist, V2::new(qx, qy))
    } else {
        // The disc's centre is inside the square: leave through the nearest face.
        let px = HALF - lx.abs();
        let py = HALF - ly.abs();
        if px <= py {
            let s = sign(lx);
            (V2::new(s, 0.0), px + r, V2::new(s * HALF, ly))
        } else {
            let s = sign(ly);
            (V2::new(0.0, s), py + r, V2::new(lx, s * HALF))
        }
    };
    let n = ax * nl.x + ay * nl.y;
    let cp = c + ax * cl.x + ay * cl.y;
    Some((n, depth, cp))
}

impl Physics {
    /// A field of `geometry` with `team_size` robots a side (clamped to 1..=5), the robots
    /// parked in a row along the −y wall (ours at x < 0) until placed, the ball at rest on the
    /// centre spot. `rng` is used only
    /// for the wheel gains, and only when [`PhysicsParams::wheel_gain_sigma`] > 0.
    pub fn new(
        geometry: FieldGeometry,
        params: PhysicsParams,
        team_size: usize,
        rng: &mut Rng,
    ) -> Physics {
        let (bounds, vertices, walls, reflex) = Self::build_boundary(&geometry);
        let mut gains = [[1.0; 2]; ROBOT_COUNT];
        let sigma = params.wheel_gain_sigma as f64;
        if sigma.is_finite() && sigma > 0.0 {
            for g in gains.iter_mut() {
                for w in g.iter_mut() {
                    *w = (1.0 + sigma * rng.normal_f32() as f64).clamp(0.5, 1.5);
                }
            }
        }
        let mut physics = Physics {
            geometry,
            params,
            team_size: team_size.clamp(1, MAX_TEAM_SIZE),
            bounds,
            walls,
            vertices,
            reflex,
            robots: [RobotState::default(); ROBOT_COUNT],
            gains,
            axes: [body_axes(0.0); ROBOT_COUNT],
            ball: BallState::default(),
            active: 0,
            wall_grid: WallGrid::build(&bounds, &walls, &vertices),
            step_cache: StepCache {
                h: f64::NAN,
                alpha: 0.0,
                roll_decay: 0.0,
            },
            contacts: Contacts::new(),
        };
        for k in 0..ROBOT_COUNT {
            if physics.is_active_slot(k) {
                physics.active |= 1 << k;
            }
        }
        // Parked in a row along the −y wall, ours on the −x half, until placed.
        let y = -(geometry.half_width_mm() as f64) + HALF + 20.0;
        for i in 0..MAX_TEAM_SIZE {
            let x = 150.0 + 100.0 * i as f64;
            physics.place_robot(Team::Us, i, -x, y, 0.0);
            physics.place_robot(Team::Them, i, x, y, PI);
        }
        physics
    }

    /// The field.
    pub fn geometry(&self) -> &FieldGeometry {
        &self.geometry
    }

    /// The parameters.
    pub fn params(&self) -> &PhysicsParams {
        &self.params
    }

    /// Robots per team.
    pub fn team_size(&self) -> usize {
        self.team_size
    }

    /// Whether a slot of [`Self::robots`] takes part (its index within its team is below the
    /// team size). Inactive robots do not move or collide.
    pub fn is_active_slot(&self, slot: usize) -> bool {
        slot < ROBOT_COUNT && slot % MAX_TEAM_SIZE < self.team_size
    }

    /// All robot slots, ours then theirs.
    pub fn robots(&self) -> &[RobotState; ROBOT_COUNT] {
        &self.robots
    }

    /// Robot `index` of `team`. An index ≥ 5 is taken modulo 5.
    pub fn robot(&self, team: Team, index: usize) -> &RobotState {
        &self.robots[team.slot(index % MAX_TEAM_SIZE)]
    }

    /// The ball.
    pub fn ball(&self) -> &BallState {
        &self.ball
    }

    /// Per-wheel gains `[left, right]` of a slot.
    pub fn wheel_gains(&self, slot: usize) -> [f64; 2] {
        self.gains[slot % ROBOT_COUNT]
    }

    /// Places the ball (non-finite values become 0; kept inside the field).
    pub fn set_ball(&mut self, ball: BallState) {
        let fin = |v: f64| if v.is_finite() { v } else { 0.0 };
        let p = self.clamp_inside(V2::new(fin(ball.x_mm), fin(ball.y_mm)), BALL_R);
        self.ball = BallState {
            x_mm: p.x,
            y_mm: p.y,
            vx_mm_s: fin(ball.vx_mm_s),
            vy_mm_s: fin(ball.vy_mm_s),
        };
        self.cap_ball_speed();
    }

    /// Teleports robot `index` of `team` (picked up and put down: wheels and velocity zero;
    /// references unchanged). Non-finite values become 0; the centre is kept inside the
    /// field. Call [`Self::resolve_overlaps`] after placing several robots.
    pub fn place_robot(&mut self, team: Team, index: usize, x_mm: f64, y_mm: f64, heading: f64) {
        let fin = |v: f64| if v.is_finite() { v } else { 0.0 };
        let p = self.clamp_inside(V2::new(fin(x_mm), fin(y_mm)), HALF);
        let slot = team.slot(index % MAX_TEAM_SIZE);
        let r = &mut self.robots[slot];
        r.x_mm = p.x;
        r.y_mm = p.y;
        r.heading_rad = wrap_angle(heading);
        r.wheel_mm_s = [0.0; 2];
        r.vx_mm_s = 0.0;
        r.vy_mm_s = 0.0;
        r.omega_rad_s = 0.0;
        self.axes[slot] = body_axes(r.heading_rad);
    }

    /// Separates overlapping robots, walls and ball on positions only (after placements).
    pub fn resolve_overlaps(&mut self) {
        self.refresh_axes();
        self.resolve_robot_contacts();
        self.contacts.clear();
        self.ball_walls(0.0);
        for k in 0..ROBOT_COUNT {
            if self.is_active_slot(k) {
                self.robot_off_ball(k, None);
            }
        }
    }

    /// Advances the world by `dt_s` seconds with these wheel references (`[left, right]` per
    /// robot id; entries beyond the team size are ignored).
    pub fn step(
        &mut self,
        dt_s: f64,
        ours: &[[f32; 2]; MAX_TEAM_SIZE],
        theirs: &[[f32; 2]; MAX_TEAM_SIZE],
    ) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let dt = dt_s.min(MAX_STEP_S);
        for i in 0..MAX_TEAM_SIZE {
            for w in 0..2 {
                self.robots[i].wheel_ref_mm_s[w] = sanitize_wheel_ref(ours[i][w]);
                self.robots[MAX_TEAM_SIZE + i].wheel_ref_mm_s[w] = sanitize_wheel_ref(theirs[i][w]);
            }
        }
        let max_sub = self.params.max_substep_s as f64;
        let max_sub = if max_sub.is_finite() && max_sub >= 1e-4 {
            max_sub
        } else {
            0.002
        };
        let n = ((dt / max_sub) - 1e-9).ceil().clamp(1.0, 10_000.0) as usize;
        let h = dt / n as f64;
        for _ in 0..n {
            self.substep(h);
        }
    }

    fn refresh_axes(&mut self) {
        for k in 0..ROBOT_COUNT {
            self.axes[k] = body_axes(self.robots[k].heading_rad);
        }
    }

    /// The exponentials of a sub-step of `h`, computed once per distinct `h`.
    fn step_cache(&mut self, h: f64) -> StepCache {
        if self.step_cache.h != h {
            let tau = self.params.motor_time_constant_s as f64;
            let alpha = if tau > 0.0 {
                1.0 - (-h / tau).exp()
            } else {
                1.0
            };
            let k = self.params.ball_viscous_per_s.max(0.0) as f64;
            self.step_cache = StepCache {
                h,
                alpha,
                roll_decay: (-k * h).exp(),
            };
        }
        self.step_cache
    }

    fn substep(&mut self, h: f64) {
        let alpha = self.step_cache(h).alpha;
        let mut prev = [V2::ZERO; ROBOT_COUNT];
        for (k, p) in prev.iter_mut().enumerate() {
            if self.active & (1 << k) == 0 {
                continue;
            }
            let gains = self.gains[k];
            let r = &mut self.robots[k];
            if r.wheel_mm_s == [0.0; 2] && r.wheel_ref_mm_s == [0.0; 2] {
                // At rest and told to stay: the update below would leave everything as
                // it is (wheels 0, no motion, no turn).
                r.wheel_mm_s = [0.0; 2];
                r.omega_rad_s = 0.0;
                *p = V2::new(r.x_mm, r.y_mm);
                continue;
            }
            for ((wheel, reference), gain) in r
                .wheel_mm_s
                .iter_mut()
                .zip(r.wheel_ref_mm_s.iter())
                .zip(gains.iter())
            {
                let target = (reference * gain).clamp(-MAX_WHEEL, MAX_WHEEL);
                let next = *wheel + (target - *wheel) * alpha;
                *wheel = if next.is_finite() {
                    next.clamp(-MAX_WHEEL, MAX_WHEEL)
                } else {
                    0.0
                };
            }
            let [l, rr] = r.wheel_mm_s;
            let v = 0.5 * (l + rr);
            let om = (rr - l) * (1.0 / WHEEL_BASE);
            *p = V2::new(r.x_mm, r.y_mm);
            // Midpoint heading: rotate the current axis by half the turn (Taylor series to
            // the 5th order; the half turn is below 0.18 rad at 10 ms, error < 1e-9).
            let (cos0, sin0) = (self.axes[k].0.x, self.axes[k].0.y);
            let half = 0.5 * om * h;
            let h2 = half * half;
            let (sh, ch) = if h2 <= TAYLOR_EXACT_H2 {
                // The series' correction terms round away: exactly what it gives.
                (half, 1.0)
            } else {
                // Products with the constants' reciprocals, not divisions (a division's
                // latency was the largest part of the step).
                (
                    half * (1.0 - h2 * (1.0 / 6.0) * (1.0 - h2 * (1.0 / 20.0))),
                    1.0 - h2 * 0.5 * (1.0 - h2 * (1.0 / 12.0)),
                )
            };
            r.x_mm += v * h * (cos0 * ch - sin0 * sh);
            r.y_mm += v * h * (sin0 * ch + cos0 * sh);
            r.omega_rad_s = om;
            if om != 0.0 {
                let heading = wrap_angle(r.heading_rad + om * h);
                // A turn below half an ulp of the heading leaves it, and its axes, as
                // they are (the same bits: the same sine and cosine).
                if heading.to_bits() != r.heading_rad.to_bits() {
                    r.heading_rad = heading;
                    self.axes[k] = turned(self.axes[k].0, heading, om * h);
                }
            }
        }
        self.resolve_robot_contacts();
        let per_s = 1.0 / h;
        for (k, p) in prev.iter().enumerate() {
            if self.active & (1 << k) == 0 {
                continue;
            }
            let r = &mut self.robots[k];
            r.vx_mm_s = (r.x_mm - p.x) * per_s;
            r.vy_mm_s = (r.y_mm - p.y) * per_s;
        }
        self.step_ball(h);
        self.keep_inside();
    }
}

#[cfg(test)]
mod tests;
