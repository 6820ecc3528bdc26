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

use core::f64::consts::{PI, SQRT_2};
use core::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

use serde::Deserialize;
use shared_types::{
    FieldGeometry, BALL_RADIUS_MM, MAX_TEAM_SIZE, MAX_WHEEL_SPEED_MM_S, ROBOT_SIZE_MM,
    WHEEL_BASE_MM,
};

use crate::rng::Rng;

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

/// A parameter out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The named parameter has a value outside its allowed range.
    #[error("`{name}` = {value} is out of range: expected {expected}")]
    OutOfRange {
        /// Parameter (config key) name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
}

pub(crate) fn check(
    name: &'static str,
    value: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), ParamError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ParamError::OutOfRange {
            name,
            value,
            expected,
        })
    }
}

/// Physics parameters. Defaults are documented per field; see the module docs for the model.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsParams {
    /// Motor time constant (first-order lag from wheel reference to wheel speed). Default
    /// 0.04 s; 0 means no lag.
    pub motor_time_constant_s: f32,
    /// Constant part of the ball's rolling deceleration. Default 300 mm/s² (0.3 m/s², the
    /// middle of the 0.1–0.6 m/s² that public simulators use).
    pub ball_rolling_decel_mm_s2: f32,
    /// Viscous part of the ball's deceleration, per second of speed. Default 0.1 /s (adds
    /// 0.1 m/s² at 1 m/s).
    pub ball_viscous_per_s: f32,
    /// Ball–wall coefficient of restitution. Default 0.6.
    pub ball_wall_restitution: f32,
    /// Ball–robot coefficient of restitution. Default 0.5.
    pub ball_robot_restitution: f32,
    /// Safety cap on the ball speed. Default 6000 mm/s (a robot kick reaches about 3 m/s).
    pub max_ball_speed_mm_s: f32,
    /// Longest sub-step; longer steps are split. Default 0.002 s (so 500 Hz and 1 kHz steps
    /// are taken whole).
    pub max_substep_s: f32,
    /// Standard deviation of the per-wheel gain (drawn once from the seed, clamped to
    /// 0.5–1.5): robots that do not drive quite straight in open loop. Default 0.
    pub wheel_gain_sigma: f32,
}

impl Default for PhysicsParams {
    fn default() -> Self {
        PhysicsParams {
            motor_time_constant_s: 0.04,
            ball_rolling_decel_mm_s2: 300.0,
            ball_viscous_per_s: 0.1,
            ball_wall_restitution: 0.6,
            ball_robot_restitution: 0.5,
            max_ball_speed_mm_s: 6000.0,
            max_substep_s: 0.002,
            wheel_gain_sigma: 0.0,
        }
    }
}

impl PhysicsParams {
    /// Checks every parameter's range; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ParamError> {
        let p = self;
        let t = p.motor_time_constant_s as f64;
        check(
            "motor_time_constant_s",
            t,
            (0.0..=10.0).contains(&t),
            "0 ..= 10",
        )?;
        let a = p.ball_rolling_decel_mm_s2 as f64;
        check(
            "ball_rolling_decel_mm_s2",
            a,
            (0.0..=1e5).contains(&a),
            "0 ..= 100000",
        )?;
        let k = p.ball_viscous_per_s as f64;
        check(
            "ball_viscous_per_s",
            k,
            (0.0..=100.0).contains(&k),
            "0 ..= 100",
        )?;
        let e = p.ball_wall_restitution as f64;
        check(
            "ball_wall_restitution",
            e,
            (0.0..=1.0).contains(&e),
            "0 ..= 1",
        )?;
        let e = p.ball_robot_restitution as f64;
        check(
            "ball_robot_restitution",
            e,
            (0.0..=1.0).contains(&e),
            "0 ..= 1",
        )?;
        let v = p.max_ball_speed_mm_s as f64;
        check("max_ball_speed_mm_s", v, v > 0.0, "> 0")?;
        let s = p.max_substep_s as f64;
        check(
            "max_substep_s",
            s,
            (1e-4..=0.01).contains(&s),
            "0.0001 ..= 0.01",
        )?;
        let g = p.wheel_gain_sigma as f64;
        check("wheel_gain_sigma", g, (0.0..=0.5).contains(&g), "0 ..= 0.5")?;
        Ok(())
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

#[derive(Debug, Clone, Copy, Default)]
struct Contact {
    /// Normal, from the body to the ball.
    n: V2,
    /// Velocity of the body's contact point.
    v: V2,
    /// A robot (else a wall or post).
    robot: bool,
}

/// Contacts of the ball within one sub-step, in a fixed array.
struct Contacts {
    list: [Contact; MAX_CONTACTS],
    len: usize,
}

impl Contacts {
    fn new() -> Contacts {
        Contacts {
            list: [Contact::default(); MAX_CONTACTS],
            len: 0,
        }
    }
    fn push(&mut self, n: V2, v: V2, robot: bool) {
        if self.len < MAX_CONTACTS {
            self.list[self.len] = Contact { n, v, robot };
            self.len += 1;
        }
    }
    fn as_slice(&self) -> &[Contact] {
        &self.list[..self.len]
    }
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

/// Margin (mm) a robot may be pushed by walls within one [`Physics::robot_walls`] before
/// the candidates of its starting cell no longer cover it (then every wall is checked).
const WALL_GRID_SLACK_MM: f64 = 20.0;

/// For each cell of a grid over the field, the walls and vertices whose contact test in
/// [`Physics::robot_walls`] can pass for a robot centre anywhere in the cell (dilated by
/// [`WALL_GRID_SLACK_MM`]). Every other wall and vertex would be skipped by that test's
/// own early exits, so skipping them by the grid gives exactly the same result.
#[derive(Debug, Clone)]
struct WallGrid {
    x0: f64,
    y0: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    /// Per cell: wall bits (low 16) and vertex bits (high 16).
    masks: Vec<u32>,
}

impl WallGrid {
    fn build(bounds: &Bounds, walls: &[Wall; WALL_COUNT], vertices: &[V2; WALL_COUNT]) -> WallGrid {
        let margin = 2.0 * HALF_DIAG + 10.0;
        let x0 = -(bounds.hl + bounds.depth) - margin;
        let y0 = -bounds.hw - margin;
        let w = 2.0 * (bounds.hl + bounds.depth + margin);
        let h = 2.0 * (bounds.hw + margin);
        let cell = (w.max(h) / 64.0).max(25.0);
        let nx = (w / cell).ceil() as usize;
        let ny = (h / cell).ceil() as usize;
        let mut masks = vec![0u32; nx * ny];
        let eps = 1e-6;
        let deep = ROBOT_SIZE_MM as f64;
        for iy in 0..ny {
            for ix in 0..nx {
                let slack = WALL_GRID_SLACK_MM + eps;
                let bx0 = x0 + ix as f64 * cell - slack;
                let by0 = y0 + iy as f64 * cell - slack;
                let bx1 = x0 + (ix + 1) as f64 * cell + slack;
                let by1 = y0 + (iy + 1) as f64 * cell + slack;
                let corners = [
                    V2::new(bx0, by0),
                    V2::new(bx1, by0),
                    V2::new(bx0, by1),
                    V2::new(bx1, by1),
                ];
                let mut m = 0u32;
                for (i, wall) in walls.iter().enumerate() {
                    if wall.len <= EPS {
                        continue;
                    }
                    // The test passes where -deep-HD < s < HD and -HD <= t <= len+HD: a
                    // rectangle in the wall's frame. Separating axes: dir, n, x, y.
                    let (s_lo, s_hi) = (-deep - HALF_DIAG - eps, HALF_DIAG + eps);
                    let (t_lo, t_hi) = (-HALF_DIAG - eps, wall.len + HALF_DIAG + eps);
                    let proj = |u: V2| {
                        corners
                            .iter()
                            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
                                let v = (*c - wall.a).dot(u);
                                (lo.min(v), hi.max(v))
                            })
                    };
                    let (sl, sh) = proj(wall.n);
                    let (tl, th) = proj(wall.dir);
                    if sh < s_lo || sl > s_hi || th < t_lo || tl > t_hi {
                        continue;
                    }
                    // The rectangle's own extent along x and y.
                    let rect = [
                        wall.a + wall.n * s_lo + wall.dir * t_lo,
                        wall.a + wall.n * s_lo + wall.dir * t_hi,
                        wall.a + wall.n * s_hi + wall.dir * t_lo,
                        wall.a + wall.n * s_hi + wall.dir * t_hi,
                    ];
                    let rx0 = rect.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
                    let rx1 = rect.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max);
                    let ry0 = rect.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
                    let ry1 = rect.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
                    if rx1 < bx0 || rx0 > bx1 || ry1 < by0 || ry0 > by1 {
                        continue;
                    }
                    m |= 1 << i;
                }
                for (i, v) in vertices.iter().enumerate() {
                    // The test passes where |v - c| < HD on both axes.
                    if v.x + HALF_DIAG + eps < bx0
                        || v.x - HALF_DIAG - eps > bx1
                        || v.y + HALF_DIAG + eps < by0
                        || v.y - HALF_DIAG - eps > by1
                    {
                        continue;
                    }
                    m |= 1 << (16 + i);
                }
                masks[iy * nx + ix] = m;
            }
        }
        WallGrid {
            x0,
            y0,
            inv_cell: 1.0 / cell,
            nx,
            ny,
            masks,
        }
    }

    /// The candidates at `p`; every wall and vertex outside the grid. (A point rounded into
    /// a neighbouring cell is still covered: the cells are dilated by the slack.)
    fn candidates(&self, p: V2) -> u32 {
        let fx = (p.x - self.x0) * self.inv_cell;
        let fy = (p.y - self.y0) * self.inv_cell;
        if fx >= 0.0 && fy >= 0.0 && (fx as usize) < self.nx && (fy as usize) < self.ny {
            self.masks[fy as usize * self.nx + fx as usize]
        } else {
            u32::MAX
        }
    }
}

/// Sanitises one wheel reference: NaN → 0, clamp to ±max (infinities included).
pub fn sanitize_wheel_ref(v: f32) -> f64 {
    if v.is_nan() {
        0.0
    } else {
        (v as f64).clamp(-MAX_WHEEL, MAX_WHEEL)
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    if !a.is_finite() {
        return 0.0;
    }
    let mut w = a % (2.0 * PI);
    if w <= -PI {
        w += 2.0 * PI;
    } else if w > PI {
        w -= 2.0 * PI;
    }
    w
}

fn body_axes(heading: f64) -> (V2, V2) {
    let (s, c) = heading.sin_cos();
    (V2::new(c, s), V2::new(-s, c))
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

    #[allow(clippy::type_complexity)]
    fn build_boundary(
        g: &FieldGeometry,
    ) -> (Bounds, [V2; WALL_COUNT], [Wall; WALL_COUNT], [bool; 16]) {
        let hl = g.half_length_mm() as f64;
        let hw = g.half_width_mm() as f64;
        let c = (g.corner_mm as f64).clamp(0.0, hw.min(hl));
        let gw = (g.goal_width_mm as f64 / 2.0).clamp(0.0, hw - c);
        let d = (g.goal_depth_mm as f64).max(0.0);
        // Counter-clockwise, so the field is to the left of every wall.
        let v = [
            V2::new(-hl + c, -hw),
            V2::new(hl - c, -hw),
            V2::new(hl, -hw + c),
            V2::new(hl, -gw),
            V2::new(hl + d, -gw),
            V2::new(hl + d, gw),
            V2::new(hl, gw),
            V2::new(hl, hw - c),
            V2::new(hl - c, hw),
            V2::new(-hl + c, hw),
            V2::new(-hl, hw - c),
            V2::new(-hl, gw),
            V2::new(-hl - d, gw),
            V2::new(-hl - d, -gw),
            V2::new(-hl, -gw),
            V2::new(-hl, -hw + c),
        ];
        let mut walls = [Wall::default(); WALL_COUNT];
        for i in 0..WALL_COUNT {
            let a = v[i];
            let b = v[(i + 1) % WALL_COUNT];
            let e = b - a;
            let len = e.norm2().sqrt();
            let dir = if len > EPS { e * (1.0 / len) } else { V2::ZERO };
            walls[i] = Wall {
                a,
                dir,
                n: V2::new(-dir.y, dir.x),
                len,
            };
        }
        let mut reflex = [false; WALL_COUNT];
        for (i, r) in reflex.iter_mut().enumerate() {
            let prev = walls[(i + WALL_COUNT - 1) % WALL_COUNT].dir;
            let next = walls[i].dir;
            // A right turn on a counter-clockwise boundary: a corner sticking into the field.
            *r = prev.x * next.y - prev.y * next.x < -EPS;
        }
        let bounds = Bounds {
            hl,
            hw,
            gw,
            depth: d,
            corner: c,
        };
        (bounds, v, walls, reflex)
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
        let mut contacts = Contacts::new();
        self.ball_walls(&mut contacts, 0.0);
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
            let om = (rr - l) / WHEEL_BASE;
            *p = V2::new(r.x_mm, r.y_mm);
            // Midpoint heading: rotate the current axis by half the turn (Taylor series to
            // the 5th order; the half turn is below 0.18 rad at 10 ms, error < 1e-9).
            let (cos0, sin0) = (self.axes[k].0.x, self.axes[k].0.y);
            let half = 0.5 * om * h;
            let h2 = half * half;
            let sh = half * (1.0 - h2 / 6.0 * (1.0 - h2 / 20.0));
            let ch = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0);
            r.x_mm += v * h * (cos0 * ch - sin0 * sh);
            r.y_mm += v * h * (sin0 * ch + cos0 * sh);
            r.omega_rad_s = om;
            if om != 0.0 {
                r.heading_rad = wrap_angle(r.heading_rad + om * h);
                self.axes[k] = body_axes(r.heading_rad);
            }
        }
        self.resolve_robot_contacts();
        for (k, p) in prev.iter().enumerate() {
            if self.active & (1 << k) == 0 {
                continue;
            }
            let r = &mut self.robots[k];
            r.vx_mm_s = (r.x_mm - p.x) / h;
            r.vy_mm_s = (r.y_mm - p.y) / h;
        }
        self.step_ball(h);
        self.keep_inside();
    }

    /// Relaxation over robot–robot and robot–wall contacts. After the first pass only pairs
    /// with a robot that moved in the previous pass, and walls against robots that a pair
    /// moved in this pass, are looked at again.
    fn resolve_robot_contacts(&mut self) {
        let active = self.active;
        let mut dirty = active;
        for _ in 0..CONSTRAINT_PASSES {
            let mut pushed: u16 = 0;
            for i in 0..ROBOT_COUNT {
                if active & (1 << i) == 0 {
                    continue;
                }
                // The pairs (i, j > i) to look at, in order of j: both active, one dirty.
                let mut todo = active & !((2u16 << i) - 1);
                if dirty & (1 << i) == 0 {
                    todo &= dirty;
                }
                // Only those within reach: the others fail `separate_robots`' first test.
                let mut near = self.near_mask(i, todo);
                while near != 0 {
                    let j = near.trailing_zeros() as usize;
                    near &= near - 1;
                    if self.separate_robots(i, j) {
                        pushed |= (1 << i) | (1 << j);
                        // Robot i moved: the rest of its row from its new position.
                        near = self.near_mask(i, todo & !((2u16 << j) - 1));
                    }
                }
            }
            let check_walls = (dirty | pushed) & active;
            let mut walled: u16 = 0;
            for k in 0..ROBOT_COUNT {
                if check_walls & (1 << k) != 0 && self.robot_walls(k) {
                    walled |= 1 << k;
                }
            }
            dirty = pushed | walled;
            if dirty == 0 {
                break;
            }
        }
    }

    /// The robots of `candidates` closer than two circumradii to robot `i` on both axes,
    /// exactly as the first test of [`Self::separate_robots`] computes it.
    fn near_mask(&self, i: usize, candidates: u16) -> u16 {
        if candidates == 0 {
            return 0;
        }
        let (xi, yi) = (self.robots[i].x_mm, self.robots[i].y_mm);
        // Branch-free over the slots from the lowest to the highest candidate, then masked.
        let first = candidates.trailing_zeros() as usize;
        let end = (u16::BITS - candidates.leading_zeros()) as usize;
        let mut out = 0u16;
        for (j, r) in self.robots[..end.min(ROBOT_COUNT)]
            .iter()
            .enumerate()
            .skip(first)
        {
            let near =
                ((r.x_mm - xi).abs() < 2.0 * HALF_DIAG) & ((r.y_mm - yi).abs() < 2.0 * HALF_DIAG);
            out |= (near as u16) << j;
        }
        out & candidates
    }

    /// Whether a body of radius `reach` at `p` may touch the boundary (false: certainly not).
    fn near_boundary(&self, p: V2, reach: f64) -> bool {
        let Bounds {
            hl, hw, corner: c, ..
        } = self.bounds;
        let r = reach + 1.0;
        !(p.x.abs() < hl - r
            && p.y.abs() < hw - r
            && p.x.abs() + p.y.abs() < hl + hw - c - r * SQRT_2)
    }

    /// Separating-axis test of two squares; pushes them apart equally along the axis of
    /// least overlap. Returns whether they overlapped.
    fn separate_robots(&mut self, i: usize, j: usize) -> bool {
        let pi = V2::new(self.robots[i].x_mm, self.robots[i].y_mm);
        let pj = V2::new(self.robots[j].x_mm, self.robots[j].y_mm);
        let d = pj - pi;
        // Farther apart than two circumradii on one axis is farther apart in norm: the
        // same early exit, without the multiplications.
        if d.x.abs() >= 2.0 * HALF_DIAG || d.y.abs() >= 2.0 * HALF_DIAG {
            return false;
        }
        if d.norm2() >= 4.0 * HALF_DIAG * HALF_DIAG {
            return false;
        }
        let (aix, aiy) = self.axes[i];
        let (ajx, ajy) = self.axes[j];
        let mut best = f64::INFINITY;
        let mut best_n = V2::ZERO;
        for u in [aix, aiy, ajx, ajy] {
            let ri = HALF * (aix.dot(u).abs() + aiy.dot(u).abs());
            let rj = HALF * (ajx.dot(u).abs() + ajy.dot(u).abs());
            let dist = d.dot(u);
            let overlap = ri + rj - dist.abs();
            if overlap <= 0.0 {
                return false;
            }
            if overlap < best {
                best = overlap;
                best_n = if dist >= 0.0 { u } else { -u };
            }
        }
        let push = best_n * (0.5 * best);
        self.robots[i].x_mm -= push.x;
        self.robots[i].y_mm -= push.y;
        self.robots[j].x_mm += push.x;
        self.robots[j].y_mm += push.y;
        true
    }

    /// Pushes robot `k` out of the boundary: its corners out of the wall half-planes, then
    /// the boundary's vertices (goal posts) out of its square. Returns whether it moved.
    #[inline(always)]
    fn robot_walls(&mut self, k: usize) -> bool {
        let c0 = V2::new(self.robots[k].x_mm, self.robots[k].y_mm);
        if !self.near_boundary(c0, HALF_DIAG) {
            return false;
        }
        self.robot_walls_near(k, c0)
    }

    /// [`Self::robot_walls`] for a robot at `c0` near the boundary.
    #[inline(never)]
    fn robot_walls_near(&mut self, k: usize, c0: V2) -> bool {
        let (ax, ay) = self.axes[k];
        let mut c = c0;
        let (hx, hy) = (ax * HALF, ay * HALF);
        let corners = [hx + hy, hx - hy, hy - hx, -hx - hy];
        let deep = ROBOT_SIZE_MM as f64;
        let candidates = self.wall_grid.candidates(c0);
        // Still within the slack of the starting cell: the grid's candidates cover `c`.
        let covered = |c: V2| {
            (c.x - c0.x).abs() <= WALL_GRID_SLACK_MM && (c.y - c0.y).abs() <= WALL_GRID_SLACK_MM
        };
        let mut i = 0;
        while i < WALL_COUNT {
            if covered(c) {
                // Straight to the next candidate wall.
                let rest = (candidates & 0xFFFF) >> i;
                if rest == 0 {
                    break;
                }
                i += rest.trailing_zeros() as usize;
            }
            let w = &self.walls[i];
            i += 1;
            if w.len <= EPS {
                continue;
            }
            let rel = c - w.a;
            let s = rel.dot(w.n);
            if s >= HALF_DIAG || s <= -deep - HALF_DIAG {
                continue;
            }
            let t = rel.dot(w.dir);
            if t < -HALF_DIAG || t > w.len + HALF_DIAG {
                continue;
            }
            // Deepest corner behind this wall, within its extent.
            let mut pen = 0.0;
            for o in &corners {
                let sc = s + o.dot(w.n);
                if sc >= 0.0 || sc <= -deep || -sc <= pen {
                    continue;
                }
                let tc = t + o.dot(w.dir);
                if (0.0..=w.len).contains(&tc) {
                    pen = -sc;
                }
            }
            if pen > 0.0 {
                c += w.n * pen;
            }
        }
        let mut i = 0;
        while i < WALL_COUNT {
            if covered(c) {
                let rest = (candidates >> 16) >> i;
                if rest == 0 {
                    break;
                }
                i += rest.trailing_zeros() as usize;
            }
            let v = &self.vertices[i];
            i += 1;
            let dv = *v - c;
            if dv.x.abs() >= HALF_DIAG || dv.y.abs() >= HALF_DIAG {
                continue;
            }
            let lx = dv.dot(ax);
            let ly = dv.dot(ay);
            if lx.abs() < HALF && ly.abs() < HALF {
                let px = HALF - lx.abs();
                let py = HALF - ly.abs();
                if px <= py {
                    c -= ax * (sign(lx) * px);
                } else {
                    c -= ay * (sign(ly) * py);
                }
            }
        }
        self.robots[k].x_mm = c.x;
        self.robots[k].y_mm = c.y;
        c != c0
    }

    fn step_ball(&mut self, h: f64) {
        self.roll_ball(h);
        let mut contacts = Contacts::new();
        self.ball_walls(&mut contacts, self.params.ball_wall_restitution as f64);
        for k in 0..ROBOT_COUNT {
            if self.active & (1 << k) != 0 {
                self.ball_robot(k, &mut contacts);
            }
        }
        // A robot may have pushed the ball into a wall: put it back without a bounce.
        self.ball_walls(&mut contacts, 0.0);
        let list = contacts.as_slice();
        let mut squeezed = false;
        for (i, a) in list.iter().enumerate() {
            for b in &list[i + 1..] {
                squeezed |= a.n.dot(b.n) < -0.5;
            }
        }
        if squeezed {
            // Squeezed: no bounce. The ball moves with the squeezing robots (their mean
            // contact velocity) except into a wall: walls win, and robots are pushed back.
            let mut v = V2::new(self.ball.vx_mm_s, self.ball.vy_mm_s);
            let (mut sum, mut robots) = (V2::ZERO, 0usize);
            for c in list.iter().filter(|c| c.robot) {
                sum += c.v;
                robots += 1;
            }
            if robots > 0 {
                v = sum * (1.0 / robots as f64);
            }
            for c in list.iter().filter(|c| !c.robot) {
                let vn = v.dot(c.n);
                if vn < 0.0 {
                    v -= c.n * vn;
                }
            }
            self.ball.vx_mm_s = v.x;
            self.ball.vy_mm_s = v.y;
        }
        if contacts.len > 0 {
            for k in 0..ROBOT_COUNT {
                if self.active & (1 << k) != 0 {
                    self.robot_off_ball(k, Some(h));
                }
            }
        }
        self.cap_ball_speed();
    }

    /// Rolling resistance: exact speed decay, trapezoid-rule position.
    fn roll_ball(&mut self, h: f64) {
        let decay = self.step_cache(h).roll_decay;
        let b = &mut self.ball;
        let speed = (b.vx_mm_s * b.vx_mm_s + b.vy_mm_s * b.vy_mm_s).sqrt();
        if speed.is_nan() || speed <= EPS {
            b.vx_mm_s = 0.0;
            b.vy_mm_s = 0.0;
            return;
        }
        let a = self.params.ball_rolling_decel_mm_s2.max(0.0) as f64;
        let k = self.params.ball_viscous_per_s.max(0.0) as f64;
        let (next, travel_time) = if k > EPS {
            let q = a / k;
            let next = (speed + q) * decay - q;
            if next > 0.0 {
                (next, h)
            } else {
                // Stops within the step, after ln((v + q)/q)/k.
                (0.0, (((speed + q) / q).ln() / k).min(h))
            }
        } else {
            let next = speed - a * h;
            if next > 0.0 {
                (next, h)
            } else {
                (0.0, if a > 0.0 { (speed / a).min(h) } else { h })
            }
        };
        let dist = 0.5 * (speed + next) * travel_time;
        let ux = b.vx_mm_s / speed;
        let uy = b.vy_mm_s / speed;
        b.x_mm += ux * dist;
        b.y_mm += uy * dist;
        b.vx_mm_s = ux * next;
        b.vy_mm_s = uy * next;
    }

    /// Ball against the boundary with restitution `e`; records the contacts.
    fn ball_walls(&mut self, contacts: &mut Contacts, e: f64) {
        let mut p = V2::new(self.ball.x_mm, self.ball.y_mm);
        if !self.near_boundary(p, BALL_R) {
            return;
        }
        let mut v = V2::new(self.ball.vx_mm_s, self.ball.vy_mm_s);
        for w in &self.walls {
            if w.len <= EPS {
                continue;
            }
            let rel = p - w.a;
            let t = rel.dot(w.dir);
            if t < 0.0 || t > w.len {
                continue;
            }
            let s = rel.dot(w.n);
            if s >= BALL_R || s <= -2.0 * BALL_R {
                continue;
            }
            p += w.n * (BALL_R - s);
            let vn = v.dot(w.n);
            if vn < 0.0 {
                v -= w.n * ((1.0 + e) * vn);
            }
            contacts.push(w.n, V2::ZERO, false);
        }
        for (vertex, reflex) in self.vertices.iter().zip(self.reflex.iter()) {
            if !reflex {
                continue;
            }
            let d = p - *vertex;
            let d2 = d.norm2();
            if !(EPS * EPS..BALL_R * BALL_R).contains(&d2) {
                continue;
            }
            let n = d * (1.0 / d2.sqrt());
            p = *vertex + n * BALL_R;
            let vn = v.dot(n);
            if vn < 0.0 {
                v -= n * ((1.0 + e) * vn);
            }
            contacts.push(n, V2::ZERO, false);
        }
        self.ball = BallState {
            x_mm: p.x,
            y_mm: p.y,
            vx_mm_s: v.x,
            vy_mm_s: v.y,
        };
    }

    /// Ball against robot `k`: pushes the ball out and applies the restitution to the
    /// approaching velocity relative to the robot's contact point.
    fn ball_robot(&mut self, k: usize, contacts: &mut Contacts) {
        let r = self.robots[k];
        let c = V2::new(r.x_mm, r.y_mm);
        let (ax, ay) = self.axes[k];
        let b = V2::new(self.ball.x_mm, self.ball.y_mm);
        let Some((n, depth, cp)) = box_disc_contact(c, ax, ay, b, BALL_R) else {
            return;
        };
        let arm = cp - c;
        let v_cp = V2::new(r.vx_mm_s, r.vy_mm_s) + V2::new(-arm.y, arm.x) * r.omega_rad_s;
        let p = b + n * depth;
        let mut v = V2::new(self.ball.vx_mm_s, self.ball.vy_mm_s);
        let rel = (v - v_cp).dot(n);
        if rel < 0.0 {
            v -= n * ((1.0 + self.params.ball_robot_restitution as f64) * rel);
        }
        self.ball = BallState {
            x_mm: p.x,
            y_mm: p.y,
            vx_mm_s: v.x,
            vy_mm_s: v.y,
        };
        contacts.push(n, v_cp, true);
    }

    /// Moves robot `k` off the ball if they overlap (the ball is held by something else).
    /// The robot must not end up in a wall for it: walls win over the ball. With the
    /// sub-step `h`, the robot's effective velocity is corrected for the move.
    fn robot_off_ball(&mut self, k: usize, h: Option<f64>) {
        let c = V2::new(self.robots[k].x_mm, self.robots[k].y_mm);
        let (ax, ay) = self.axes[k];
        let b = V2::new(self.ball.x_mm, self.ball.y_mm);
        // Rounding of the ball's own push-out leaves overlaps of ~1e-13 mm: not a contact.
        if let Some((n, depth, _)) = box_disc_contact(c, ax, ay, b, BALL_R - 1e-6) {
            self.robots[k].x_mm -= n.x * depth;
            self.robots[k].y_mm -= n.y * depth;
            self.robot_walls(k);
            if let Some(h) = h {
                let r = &mut self.robots[k];
                r.vx_mm_s += (r.x_mm - c.x) / h;
                r.vy_mm_s += (r.y_mm - c.y) / h;
            }
        }
    }

    fn cap_ball_speed(&mut self) {
        let b = &mut self.ball;
        if !(b.vx_mm_s.is_finite() && b.vy_mm_s.is_finite()) {
            b.vx_mm_s = 0.0;
            b.vy_mm_s = 0.0;
        }
        let max = self.params.max_ball_speed_mm_s as f64;
        let s2 = b.vx_mm_s * b.vx_mm_s + b.vy_mm_s * b.vy_mm_s;
        if max > 0.0 && s2 > max * max {
            let k = max / s2.sqrt();
            b.vx_mm_s *= k;
            b.vy_mm_s *= k;
        }
    }

    /// Keeps a point `margin` inside the field's outline (goal boxes included), ignoring the
    /// goal posts. A safety net only; contacts normally keep bodies inside.
    fn clamp_inside(&self, p: V2, margin: f64) -> V2 {
        let Bounds {
            hl,
            hw,
            gw,
            depth: d,
            corner: c,
        } = self.bounds;
        let mut x = if p.x.is_finite() { p.x } else { 0.0 };
        let mut y = if p.y.is_finite() { p.y } else { 0.0 };
        let ymax = (hw - margin).max(0.0);
        y = y.clamp(-ymax, ymax);
        let xmax = if y.abs() <= gw - margin {
            hl + d - margin
        } else {
            hl - margin
        }
        .max(0.0);
        x = x.clamp(-xmax, xmax);
        // Corner triangles: |x| + |y| ≤ hl + hw − c − margin·√2.
        let excess = x.abs() + y.abs() - (hl + hw - c - margin * SQRT_2);
        if excess > 0.0 && x.abs() <= hl && c > 0.0 {
            x -= sign(x) * excess * 0.5;
            y -= sign(y) * excess * 0.5;
        }
        V2::new(x, y)
    }

    /// Safety net after every sub-step: non-finite state reset, centres inside the outline.
    fn keep_inside(&mut self) {
        for k in 0..ROBOT_COUNT {
            if self.active & (1 << k) == 0 {
                continue;
            }
            let r = self.robots[k];
            let c = V2::new(r.x_mm, r.y_mm);
            // Away from the boundary the clamp returns the point itself.
            if self.near_boundary(c, 0.0) {
                let p = self.clamp_inside(c, 0.0);
                let r = &mut self.robots[k];
                r.x_mm = p.x;
                r.y_mm = p.y;
            }
            let r = &mut self.robots[k];
            if !r.heading_rad.is_finite() {
                r.heading_rad = 0.0;
                self.axes[k] = body_axes(0.0);
            }
        }
        let b = V2::new(self.ball.x_mm, self.ball.y_mm);
        if self.near_boundary(b, 0.0) {
            let p = self.clamp_inside(b, 0.0);
            self.ball.x_mm = p.x;
            self.ball.y_mm = p.y;
        }
        self.cap_ball_speed();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field() -> Physics {
        Physics::new(
            FieldGeometry::FIVE_A_SIDE,
            PhysicsParams::default(),
            5,
            &mut Rng::new(1),
        )
    }

    #[test]
    fn boundary_has_four_posts() {
        let p = field();
        let posts: Vec<V2> = p
            .vertices
            .iter()
            .zip(p.reflex.iter())
            .filter(|(_, r)| **r)
            .map(|(v, _)| *v)
            .collect();
        assert_eq!(posts.len(), 4);
        for v in posts {
            assert_eq!(v.x.abs(), 1100.0);
            assert_eq!(v.y.abs(), 200.0);
        }
    }

    #[test]
    fn inward_normals_point_at_the_centre_side() {
        let p = field();
        for w in &p.walls {
            let mid = w.a + w.dir * (0.5 * w.len);
            let probe = mid + w.n * 1.0;
            // A probe just inside every wall is inside the outline.
            let q = p.clamp_inside(probe, 0.0);
            assert!((q - probe).norm2() < 1e-9, "{probe:?} -> {q:?}");
        }
    }

    #[test]
    fn wrap_angle_range() {
        for a in [-10.0, -PI, -1.0, 0.0, 1.0, PI, 7.0, f64::NAN] {
            let w = wrap_angle(a);
            assert!(w > -PI - 1e-12 && w <= PI + 1e-12, "{a} -> {w}");
        }
    }

    #[test]
    fn disc_inside_square_leaves_through_nearest_face() {
        let (ax, ay) = body_axes(0.0);
        let (n, depth, _) = box_disc_contact(V2::ZERO, ax, ay, V2::new(30.0, 5.0), BALL_R).unwrap();
        assert!((n.x - 1.0).abs() < 1e-12 && n.y.abs() < 1e-12);
        assert!((depth - (7.5 + BALL_R)).abs() < 1e-9);
    }
}
