//! What moves: the ball and the robots' tops, drawn over the noisy background each frame.
//!
//! A shape is drawn in its own frame (centred on it, turned with its heading), at the field
//! position of each pixel centre: through the lens to second order about the shape's
//! centre ([`LocalMap`]), a few multiply-adds per pixel and no memory read. Over the few
//! pixels of one shape the lens is as good as affine, so the lens's jacobian at the shape's
//! centre gives, once per shape, the subsample offsets inside a pixel and, per row, the
//! span of pixels the shape can reach; only those are visited. A pixel's 4×4 subsamples lie in a small
//! box around its centre: a shape part that holds the whole box, or none of it, is decided
//! without testing a subsample, and only the parts whose edge crosses the box test their
//! subsamples. A pixel whose subsamples all see one colour takes it; the others are mixed
//! with what lies under them by the share each colour covers, so blob centroids stay
//! sub-pixel accurate. The image is the same as testing every subsample of every pixel.

use shared_types::markings::{
    team_patch_rgb, BALL_RGB, ID_PATCH_RGB, PATCH_LENGTH_MM, PATCH_OFFSET_MM, PATCH_WIDTH_MM,
    ROBOT_TOP_RGB,
};
use shared_types::{TruthRobot, BALL_RADIUS_MM, MAX_TEAM_SIZE, ROBOT_SIZE_MM};

use super::lens::{Lens, Light, LocalMap};
use super::noise::Noise;
use super::SUB;

/// Colours a shape can have; a shape with fewer leaves the rest unused.
const COLOURS: usize = 3;

/// Subsamples of a supersampled pixel.
const SUBSAMPLES: usize = SUB.len() * SUB.len();

/// Something drawn per frame over the background, described in its own frame.
pub(super) trait Shape {
    /// Centre in the field frame.
    fn centre(&self) -> [f32; 2];
    /// Sine and cosine of the angle of the shape's frame in the field frame.
    fn sin_cos(&self) -> (f32, f32);
    /// Radius of a circle around the centre that holds the whole shape.
    fn radius_mm(&self) -> f32;
    /// Half the side of the square `|x|, |y| <= half` of the shape's frame that holds it.
    fn half_extent_mm(&self) -> f32;
    /// The colours, indexed as [`Shape::shade`] indexes them.
    fn colours(&self) -> &[[f32; 3]; COLOURS];
    /// What the subsamples of the pixel centred at `(x, y)` of the shape's frame see: the
    /// same as testing each subsample at `(x + sub.x[i], y + sub.y[i])`.
    fn shade(&self, x: f32, y: f32, sub: &Subsamples) -> Shade;
}

/// What the subsamples of one pixel see of a shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Shade {
    /// Every subsample sees this colour, or none sees the shape (`None`).
    Solid(Option<usize>),
    /// How many subsamples each colour covers.
    Mixed([u32; COLOURS]),
}

impl Shade {
    /// The shade of the given subsample masks, one per colour, earlier colours on top.
    fn of_masks(masks: [u16; COLOURS]) -> Shade {
        let mut above = 0u16;
        let mut counts = [0u32; COLOURS];
        for (count, mask) in counts.iter_mut().zip(masks) {
            *count = (mask & !above).count_ones();
            above |= mask;
        }
        if above == 0 {
            return Shade::Solid(None);
        }
        match counts.iter().position(|&c| c == SUBSAMPLES as u32) {
            Some(c) => Shade::Solid(Some(c)),
            None => Shade::Mixed(counts),
        }
    }
}

/// A pixel's subsample offsets in a shape's frame, and how far they reach.
pub(super) struct Subsamples {
    pub x: [f32; SUBSAMPLES],
    pub y: [f32; SUBSAMPLES],
    /// Bounds of `|x[i]|` and `|y[i]|`, with room for the rounding of `x + x[i]`.
    pub reach: [f32; 2],
    /// Bound of `|(x[i], y[i])|`, with the same room.
    pub radius: f32,
}

impl Subsamples {
    /// The 4×4 grid of [`SUB`] offsets for a pixel whose column and row steps in the
    /// shape's frame are `per_col` and `per_row`.
    fn new(per_col: [f32; 2], per_row: [f32; 2]) -> Subsamples {
        let mut x = [0.0f32; SUBSAMPLES];
        let mut y = [0.0f32; SUBSAMPLES];
        for (i, (sx, sy)) in x.iter_mut().zip(y.iter_mut()).enumerate() {
            let (ox, oy) = (SUB[i % SUB.len()], SUB[i / SUB.len()]);
            *sx = per_col[0] * ox + per_row[0] * oy;
            *sy = per_col[1] * ox + per_row[1] * oy;
        }
        let room = |v: f32| v * 1.001 + 1e-3;
        let max_abs = |v: &[f32]| v.iter().fold(0.0f32, |m, e| m.max(e.abs()));
        let radius = x
            .iter()
            .zip(&y)
            .fold(0.0f32, |m, (a, b)| m.max(norm2([*a, *b])));
        Subsamples {
            reach: [room(max_abs(&x)), room(max_abs(&y))],
            radius: room(radius),
            x,
            y,
        }
    }
}

/// The frame being drawn and what drawing on it needs.
pub(super) struct Canvas<'a> {
    pub lens: &'a Lens,
    pub light: &'a Light,
    pub noise: &'a Noise,
    pub width: usize,
    pub height: usize,
    /// Upper bound of the local scale anywhere in the image, pixels per millimetre.
    pub max_px_per_mm: f32,
    /// The frame, `width * height * 3` bytes, background and noise already in.
    pub out: &'a mut [u8],
}

impl Canvas<'_> {
    /// Draws one shape over the frame, inside its pixel bounding box. A shape whose centre
    /// is not finite (or absurdly far) is not drawn.
    pub fn draw<S: Shape>(&mut self, shape: &S) {
        let [x, y] = shape.centre();
        if !(x.is_finite() && y.is_finite()) || x.abs() > 1e6 || y.abs() > 1e6 {
            return;
        }
        let [pu, pv] = self
            .lens
            .world_to_pixel(x as f64, y as f64)
            .map(|p| p as f32);
        let half = shape.radius_mm() * self.max_px_per_mm + 2.0;
        let (w, h) = (self.width as f32, self.height as f32);
        let c0 = (pu - half).floor().clamp(0.0, w) as usize;
        let c1 = (pu + half).ceil().clamp(0.0, w) as usize;
        let r0 = (pv - half).floor().clamp(0.0, h) as usize;
        let r1 = (pv + half).ceil().clamp(0.0, h) as usize;
        if c0 >= c1 || r0 >= r1 {
            return;
        }

        // The shape's frame coordinates of pixel centres: a step per column and per row.
        let [du, dv] = self.lens.world_per_pixel(x as f64, y as f64);
        let (sin, cos) = shape.sin_cos();
        let turn = |w: [f64; 2]| {
            let (wx, wy) = (w[0] as f32, w[1] as f32);
            [cos * wx + sin * wy, -sin * wx + cos * wy]
        };
        let (per_col, per_row) = (turn(du), turn(dv));
        if !per_col.iter().chain(&per_row).all(|v| v.is_finite()) {
            // A heading that is not a number: nothing to draw.
            return;
        }
        let (oc, or) = (c0 as f32 + 0.5 - pu, r0 as f32 + 0.5 - pv);
        let origin = [
            oc * per_col[0] + or * per_row[0],
            oc * per_col[1] + or * per_row[1],
        ];
        // How far the farthest subsample lies from the pixel centre, with room for rounding.
        let reach = SUB[SUB.len() - 1] * (norm2(per_col) + norm2(per_row));
        let rho = reach * 1.01 + 0.01;
        // The row spans come from the affine map, which is off by far less than a pixel over
        // a shape: half a pixel more on every side.
        let span_room = rho + 0.5 * (norm2(per_col) + norm2(per_row));
        let sub = Subsamples::new(per_col, per_row);

        // Pixel centres in the shape's frame, to second order about (pu, pv).
        let local = {
            let m = self.lens.local_map(pu as f64, pv as f64);
            let (s, c) = (f64::from(sin), f64::from(cos));
            let at = [m.at[0] - f64::from(x), m.at[1] - f64::from(y)];
            LocalMap { at, ..m }.map(|w| [c * w[0] + s * w[1], -s * w[0] + c * w[1]])
        };
        let colours = shape.colours();
        let row_bytes = self.width * 3;
        let light = *self.light;
        for row in r0..r1 {
            let noise = self.noise.row(row);
            let Some(out) = self.out.get_mut(row * row_bytes..(row + 1) * row_bytes) else {
                return;
            };
            if noise.len() < row_bytes {
                return;
            }
            let k = (row - r0) as f32;
            let at_c0 = [origin[0] + k * per_row[0], origin[1] + k * per_row[1]];
            let Some((first, last)) = row_span(at_c0, per_col, shape.half_extent_mm() + span_room)
            else {
                continue;
            };
            let (first, last) = (c0 + first, (c0 + last + 1).min(c1));
            // Along the row the frame position is p + du·(q + du·s), du the column offset.
            let dv = row as f64 + 0.5 - f64::from(pv);
            let p = local.at(0.0, dv).map(|v| v as f32);
            let q: [f32; 2] = std::array::from_fn(|i| (local.cols[i] + local.cr[i] * dv) as f32);
            let s: [f32; 2] = local.cc.map(|v| (0.5 * v) as f32);
            let mut du = first as f32 + 0.5 - pu;
            let mut gain = light.at(first, row);
            for col in first..last {
                let lx = p[0] + du * (q[0] + du * s[0]);
                let ly = p[1] + du * (q[1] + du * s[1]);
                du += 1.0;
                let px = &mut out[col * 3..col * 3 + 3];
                let n = &noise[col * 3..col * 3 + 3];
                match shape.shade(lx, ly, &sub) {
                    Shade::Solid(None) => {}
                    Shade::Solid(Some(c)) => {
                        let c = &colours[c];
                        for ch in 0..3 {
                            px[ch] = to_u8(c[ch] * gain + f32::from(n[ch]));
                        }
                    }
                    Shade::Mixed(counts) => {
                        // What is under the shape, without its noise: mixed in by the share
                        // of the subsamples the shape leaves uncovered.
                        let covered: u32 = counts.iter().sum();
                        let under = (SUBSAMPLES as u32 - covered) as f32 / SUBSAMPLES as f32;
                        let share = gain / SUBSAMPLES as f32;
                        for ch in 0..3 {
                            let mut lit = 0.0;
                            for (count, c) in counts.iter().zip(colours) {
                                lit += *count as f32 * c[ch];
                            }
                            let noise = f32::from(n[ch]);
                            let below = f32::from(px[ch]) - noise;
                            px[ch] = to_u8(lit * share + under * below + noise);
                        }
                    }
                }
                gain += light.per_col;
            }
        }
    }
}

/// The pixels of one row (column steps from the row's first pixel of the box) whose centres
/// lie inside the square `|x|, |y| <= half` of the shape's frame, given the frame
/// coordinates `at` of the first pixel and the step `per_col`; `None` if there are none.
fn row_span(at: [f32; 2], per_col: [f32; 2], half: f32) -> Option<(usize, usize)> {
    let (mut lo, mut hi) = (0.0f32, f32::INFINITY);
    for (a, s) in at.into_iter().zip(per_col) {
        if s.abs() < 1e-9 {
            if a.abs() > half {
                return None;
            }
            continue;
        }
        let (p, q) = ((-half - a) / s, (half - a) / s);
        lo = lo.max(p.min(q));
        hi = hi.min(p.max(q));
    }
    // Widened by a hair, so that rounding never drops a pixel the square reaches.
    let (lo, hi) = ((lo - 1e-3).ceil().max(0.0), (hi + 1e-3).floor());
    (lo <= hi).then(|| (lo as usize, hi.min(1e6) as usize))
}

/// Rounds a value to the nearest byte, saturating at 0 and 255 (`as` saturates).
#[inline(always)]
fn to_u8(v: f32) -> u8 {
    (v + 0.5) as u8
}

fn norm2(v: [f32; 2]) -> f32 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

fn rgb(c: [u8; 3]) -> [f32; 3] {
    c.map(f32::from)
}

/// The ball, seen from above.
pub(super) struct Disc {
    x: f32,
    y: f32,
    radius: f32,
    colours: [[f32; 3]; COLOURS],
}

impl Disc {
    /// The ball at `(x, y)`.
    pub fn ball(x: f32, y: f32) -> Disc {
        Disc {
            x,
            y,
            radius: BALL_RADIUS_MM,
            colours: [rgb(BALL_RGB); COLOURS],
        }
    }
}

impl Shape for Disc {
    fn centre(&self) -> [f32; 2] {
        [self.x, self.y]
    }
    fn sin_cos(&self) -> (f32, f32) {
        (0.0, 1.0)
    }
    fn radius_mm(&self) -> f32 {
        self.radius
    }
    fn half_extent_mm(&self) -> f32 {
        self.radius
    }
    fn colours(&self) -> &[[f32; 3]; COLOURS] {
        &self.colours
    }
    fn shade(&self, x: f32, y: f32, sub: &Subsamples) -> Shade {
        let d = norm2([x, y]) - self.radius;
        if d.abs() > sub.radius {
            return Shade::Solid((d <= 0.0).then_some(0));
        }
        let mask = lanes::disc(sub, x, y, self.radius * self.radius);
        Shade::of_masks([mask, 0, 0])
    }
}

const HALF_ROBOT: f32 = ROBOT_SIZE_MM / 2.0;
const HALF_PATCH_L: f32 = PATCH_LENGTH_MM / 2.0;
const HALF_PATCH_W: f32 = PATCH_WIDTH_MM / 2.0;

/// A robot's top: black square, team patch behind, id patch in front. Colours: id patch,
/// team patch, top.
pub(super) struct RobotTop {
    x: f32,
    y: f32,
    sin: f32,
    cos: f32,
    colours: [[f32; 3]; COLOURS],
}

impl RobotTop {
    /// Robot `id` of our team (`ours`) or theirs, as ground truth has it.
    pub fn new(robot: &TruthRobot, ours: bool, id: usize) -> RobotTop {
        let (sin, cos) = robot.heading_rad.sin_cos();
        RobotTop {
            x: robot.x_mm,
            y: robot.y_mm,
            sin,
            cos,
            colours: [
                rgb(ID_PATCH_RGB[id % MAX_TEAM_SIZE]),
                rgb(team_patch_rgb(ours)),
                rgb(ROBOT_TOP_RGB),
            ],
        }
    }
}

/// Which of the subsamples of the pixel centred at `(x, y)` lie in the closed axis-aligned
/// rectangle centred at `(ox, 0)` with half sizes `a`, `b` (bit `i` for subsample `i`).
/// A rectangle that holds the subsamples' whole box, or misses it, tests none of them.
#[inline(always)]
fn rect_mask(x: f32, y: f32, sub: &Subsamples, ox: f32, a: f32, b: f32) -> u16 {
    let (dx, dy) = ((x - ox).abs(), y.abs());
    let [rx, ry] = sub.reach;
    if dx + rx <= a && dy + ry <= b {
        return u16::MAX;
    }
    if dx - rx > a || dy - ry > b {
        return 0;
    }
    lanes::rect(sub, x, y, ox, a, b)
}

/// The subsample tests, four subsamples at a time where the target has SSE (every x86_64
/// does). Each gives bit `i` for subsample `i` at `(x + sub.x[i], y + sub.y[i])`, with the
/// same float operations in the same order as the one-by-one definitions (tested).
mod lanes {
    use super::Subsamples;

    #[cfg(target_arch = "x86_64")]
    use std::arch::x86_64::*;

    /// In the closed rectangle `|x - ox| <= a`, `|y| <= b`.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub fn rect(sub: &Subsamples, x: f32, y: f32, ox: f32, a: f32, b: f32) -> u16 {
        // SAFETY: SSE and SSE2 are part of every x86_64; nothing here touches memory.
        unsafe {
            let abs = _mm_castsi128_ps(_mm_set1_epi32(0x7fff_ffff));
            let (vx, vy, vox) = (_mm_set1_ps(x), _mm_set1_ps(y), _mm_set1_ps(ox));
            let (va, vb) = (_mm_set1_ps(a), _mm_set1_ps(b));
            each_four(sub, |sx, sy| {
                let dx = _mm_and_ps(_mm_sub_ps(_mm_add_ps(sx, vx), vox), abs);
                let dy = _mm_and_ps(_mm_add_ps(sy, vy), abs);
                _mm_and_ps(_mm_cmple_ps(dx, va), _mm_cmple_ps(dy, vb))
            })
        }
    }

    /// In the closed disc of squared radius `r2` about the origin.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub fn disc(sub: &Subsamples, x: f32, y: f32, r2: f32) -> u16 {
        // SAFETY: as in `rect`.
        unsafe {
            let (vx, vy, vr2) = (_mm_set1_ps(x), _mm_set1_ps(y), _mm_set1_ps(r2));
            each_four(sub, |sx, sy| {
                let (px, py) = (_mm_add_ps(sx, vx), _mm_add_ps(sy, vy));
                _mm_cmple_ps(_mm_add_ps(_mm_mul_ps(px, px), _mm_mul_ps(py, py)), vr2)
            })
        }
    }

    /// The mask of `test` over the subsamples, four at a time.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn each_four(sub: &Subsamples, test: impl Fn(__m128, __m128) -> __m128) -> u16 {
        let mut mask = 0u16;
        for (k, (xs, ys)) in sub.x.chunks_exact(4).zip(sub.y.chunks_exact(4)).enumerate() {
            // SAFETY: each chunk holds exactly four f32, and SSE is part of every x86_64.
            unsafe {
                let (sx, sy) = (_mm_loadu_ps(xs.as_ptr()), _mm_loadu_ps(ys.as_ptr()));
                mask |= (_mm_movemask_ps(test(sx, sy)) as u16) << (4 * k);
            }
        }
        mask
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub fn rect(sub: &Subsamples, x: f32, y: f32, ox: f32, a: f32, b: f32) -> u16 {
        one_by_one(sub, |sx, sy| {
            (sx + x - ox).abs() <= a && (sy + y).abs() <= b
        })
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub fn disc(sub: &Subsamples, x: f32, y: f32, r2: f32) -> u16 {
        one_by_one(sub, |sx, sy| {
            let (px, py) = (sx + x, sy + y);
            px * px + py * py <= r2
        })
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn one_by_one(sub: &Subsamples, test: impl Fn(f32, f32) -> bool) -> u16 {
        let mut mask = 0u16;
        for (i, (&sx, &sy)) in sub.x.iter().zip(&sub.y).enumerate() {
            mask |= u16::from(test(sx, sy)) << i;
        }
        mask
    }
}

impl Shape for RobotTop {
    fn centre(&self) -> [f32; 2] {
        [self.x, self.y]
    }
    fn sin_cos(&self) -> (f32, f32) {
        (self.sin, self.cos)
    }
    fn radius_mm(&self) -> f32 {
        HALF_ROBOT * core::f32::consts::SQRT_2
    }
    fn half_extent_mm(&self) -> f32 {
        HALF_ROBOT
    }
    fn colours(&self) -> &[[f32; 3]; COLOURS] {
        &self.colours
    }
    fn shade(&self, x: f32, y: f32, sub: &Subsamples) -> Shade {
        Shade::of_masks([
            rect_mask(x, y, sub, PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W),
            rect_mask(x, y, sub, -PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W),
            rect_mask(x, y, sub, 0.0, HALF_ROBOT, HALF_ROBOT),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Every subsample tested, with no shortcut: the definition [`Shape::shade`] keeps.
    fn brute_force(
        masks: impl Fn(f32, f32) -> [bool; COLOURS],
        x: f32,
        y: f32,
        sub: &Subsamples,
    ) -> Shade {
        let mut m = [0u16; COLOURS];
        for (i, (sx, sy)) in sub.x.iter().zip(&sub.y).enumerate() {
            for (mask, inside) in m.iter_mut().zip(masks(sx + x, sy + y)) {
                *mask |= u16::from(inside) << i;
            }
        }
        Shade::of_masks(m)
    }

    fn in_rect(x: f32, y: f32, ox: f32, a: f32, b: f32) -> bool {
        (x - ox).abs() <= a && y.abs() <= b
    }

    #[test]
    fn shading_is_testing_every_subsample() {
        let mut rng = Rng::new(11);
        let robot = RobotTop::new(&TruthRobot::default(), true, 1);
        let ball = Disc::ball(0.0, 0.0);
        let (mut mixed, mut solid) = (0, 0);
        for _ in 0..200 {
            // A pixel of 3–5 mm, turned and a little sheared, as the lens makes it.
            let (size, turn) = (rng.range_f32(3.0, 5.0), rng.range_f32(-3.2, 3.2));
            let (s, c) = turn.sin_cos();
            let shear = rng.range_f32(-0.05, 0.05);
            let sub = Subsamples::new([c * size, s * size], [-s * size + shear, c * size]);
            for _ in 0..100 {
                let (x, y) = (rng.range_f32(-45.0, 45.0), rng.range_f32(-45.0, 45.0));
                let want = brute_force(
                    |x, y| {
                        [
                            in_rect(x, y, PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W),
                            in_rect(x, y, -PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W),
                            in_rect(x, y, 0.0, HALF_ROBOT, HALF_ROBOT),
                        ]
                    },
                    x,
                    y,
                    &sub,
                );
                let got = robot.shade(x, y, &sub);
                assert_eq!(got, want, "robot at {x},{y}, pixel {size} mm turned {turn}");
                let r2 = BALL_RADIUS_MM * BALL_RADIUS_MM;
                let want = brute_force(|x, y| [x * x + y * y <= r2, false, false], x, y, &sub);
                assert_eq!(ball.shade(x, y, &sub), want, "ball at {x},{y}");
                match want {
                    Shade::Mixed(_) => mixed += 1,
                    Shade::Solid(_) => solid += 1,
                }
            }
        }
        // Both kinds were met, many times over.
        assert!(mixed > 500 && solid > 5000, "{mixed} mixed, {solid} solid");
    }
}
