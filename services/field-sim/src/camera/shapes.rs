//! What moves: the ball and the robots' tops, drawn over the noisy background each frame.
//!
//! A shape is drawn in its own frame (centred on it, turned with its heading), at the field
//! position of each pixel centre (through the lens, precomputed). Over the few pixels of one
//! shape the lens is as good as affine, so the lens's jacobian at the shape's centre gives,
//! once per shape, the subsample offsets inside a pixel and, per row, the span of pixels
//! the shape can reach; only those are visited. A pixel whose centre is farther from every
//! colour edge than its subsamples reach (all the distances below are 1-Lipschitz, so then
//! every subsample sees the same colour) takes the colour at its centre; the others are 4×4
//! supersampled and mixed with what lies under them, so blob centroids stay sub-pixel
//! accurate.

use shared_types::markings::{
    team_patch_rgb, BALL_RGB, ID_PATCH_RGB, PATCH_LENGTH_MM, PATCH_OFFSET_MM, PATCH_WIDTH_MM,
    ROBOT_TOP_RGB,
};
use shared_types::{TruthRobot, BALL_RADIUS_MM, MAX_TEAM_SIZE, ROBOT_SIZE_MM};

use super::lens::{Lens, Light};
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
    /// The colours, indexed as [`Shape::at`] and [`Shape::cover`] index them.
    fn colours(&self) -> &[[f32; 3]; COLOURS];
    /// At a point of the shape's frame: a lower bound of the distance to the nearest colour
    /// edge that changes by at most the distance moved, and the colour there (`None`
    /// outside the shape).
    fn at(&self, x: f32, y: f32) -> (f32, Option<usize>);
    /// How many of the subsamples at `(x[i], y[i])` each colour covers.
    fn cover(&self, x: &[f32; SUBSAMPLES], y: &[f32; SUBSAMPLES]) -> [u32; COLOURS];
}

/// The frame being drawn and what drawing on it needs.
pub(super) struct Canvas<'a> {
    pub lens: &'a Lens,
    /// Field position of every pixel centre, row-major.
    pub world: &'a [[f32; 2]],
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
        let mut sub_x = [0.0f32; SUBSAMPLES];
        let mut sub_y = [0.0f32; SUBSAMPLES];
        for (i, (sx, sy)) in sub_x.iter_mut().zip(sub_y.iter_mut()).enumerate() {
            let (ox, oy) = (SUB[i % SUB.len()], SUB[i / SUB.len()]);
            *sx = per_col[0] * ox + per_row[0] * oy;
            *sy = per_col[1] * ox + per_row[1] * oy;
        }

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
            let Some(world) = self
                .world
                .get(row * self.width + first..row * self.width + last)
            else {
                return;
            };
            let mut gain = light.at(first, row);
            for (col, w) in (first..last).zip(world) {
                let (dx, dy) = (w[0] - x, w[1] - y);
                let (lx, ly) = (cos * dx + sin * dy, -sin * dx + cos * dy);
                let (edge, inside) = shape.at(lx, ly);
                let px = &mut out[col * 3..col * 3 + 3];
                let n = &noise[col * 3..col * 3 + 3];
                if edge > rho {
                    if let Some(c) = inside {
                        let c = &colours[c];
                        for ch in 0..3 {
                            px[ch] = to_u8(c[ch] * gain + f32::from(n[ch]));
                        }
                    }
                } else {
                    let mut xs = sub_x;
                    let mut ys = sub_y;
                    xs.iter_mut().for_each(|v| *v += lx);
                    ys.iter_mut().for_each(|v| *v += ly);
                    let counts = shape.cover(&xs, &ys);
                    let covered: u32 = counts.iter().sum();
                    if covered > 0 {
                        // What is under the shape, without its noise: mixed in by the share
                        // of the subsamples the shape leaves uncovered.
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
    fn at(&self, x: f32, y: f32) -> (f32, Option<usize>) {
        let d = (x * x + y * y).sqrt() - self.radius;
        (d.abs(), (d <= 0.0).then_some(0))
    }
    fn cover(&self, x: &[f32; SUBSAMPLES], y: &[f32; SUBSAMPLES]) -> [u32; COLOURS] {
        let r2 = self.radius * self.radius;
        let mut n = 0;
        for (x, y) in x.iter().zip(y) {
            n += u32::from(x * x + y * y <= r2);
        }
        [n, 0, 0]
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

/// Chebyshev-style signed distance to an axis-aligned rectangle centred at `(ox, 0)` with
/// half sizes `a`, `b`: negative inside. Its magnitude bounds the Euclidean distance to the
/// boundary from below, and it changes by at most the distance moved.
#[inline(always)]
fn rect_sd(x: f32, y: f32, ox: f32, a: f32, b: f32) -> f32 {
    ((x - ox).abs() - a).max(y.abs() - b)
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
    fn at(&self, x: f32, y: f32) -> (f32, Option<usize>) {
        let id = rect_sd(x, y, PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W);
        let team = rect_sd(x, y, -PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W);
        let top = rect_sd(x, y, 0.0, HALF_ROBOT, HALF_ROBOT);
        let edge = id.abs().min(team.abs()).min(top.abs());
        let colour = if id <= 0.0 {
            Some(0)
        } else if team <= 0.0 {
            Some(1)
        } else if top <= 0.0 {
            Some(2)
        } else {
            None
        };
        (edge, colour)
    }
    fn cover(&self, x: &[f32; SUBSAMPLES], y: &[f32; SUBSAMPLES]) -> [u32; COLOURS] {
        let (mut id, mut team, mut top) = (0, 0, 0);
        for (&x, &y) in x.iter().zip(y) {
            let in_id = rect_sd(x, y, PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W) <= 0.0;
            let in_team = rect_sd(x, y, -PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W) <= 0.0;
            let in_top = rect_sd(x, y, 0.0, HALF_ROBOT, HALF_ROBOT) <= 0.0;
            id += u32::from(in_id);
            team += u32::from(in_team & !in_id);
            top += u32::from(in_top & !in_id & !in_team);
        }
        [id, team, top]
    }
}
