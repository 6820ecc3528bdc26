//! The overhead camera: renders a [`GroundTruth`] into an RGB8 frame as a real top-down
//! camera would see it, with the markings of [`shared_types::markings`].
//!
//! Model: an orthographic top-down view of the whole field, goals included, plus a margin,
//! centred in the image (image column grows with field +x, row grows with field -y), seen
//! through a lens with one radial distortion term (`k1`, in the normalised convention of
//! [`shared_types::markings`]), under a linear lighting gradient (a brightness gain that goes
//! from `1 - g` to `1 + g` across the image), with Gaussian per-pixel, per-channel noise.
//!
//! Cost model: everything static is done in [`Camera::new`]: the world position of every
//! pixel centre (the inverse of the lens), the lit background (floor, surroundings, lines,
//! goals, calibration marks, anti-aliased by 4×4 supersampling at edges) and a table of
//! noise samples. [`Camera::render`] then adds noise to the background, reading the table at
//! a random offset per row, and draws the ball and the robots inside their pixel bounding
//! boxes only, supersampling the pixels that straddle an edge so that blob centroids stay
//! sub-pixel accurate. It never allocates.

use shared_types::markings::{
    lens_norm_px, team_patch_rgb, Rgb, BALL_RGB, FLOOR_RGB, ID_PATCH_RGB, LINE_RGB,
    MARK_CLEARANCE_MM, PATCH_LENGTH_MM, PATCH_OFFSET_MM, PATCH_WIDTH_MM, ROBOT_TOP_RGB,
    SURROUND_RGB,
};
use shared_types::{
    FieldGeometry, FrameHeader, GroundTruth, TruthRobot, BALL_RADIUS_MM, CALIBRATION_MARK_COUNT,
    CALIBRATION_MARK_DIAMETER_MM, LINE_WIDTH_MM, MAX_FRAME_BYTES, MAX_TEAM_SIZE, PIXEL_FORMAT_RGB8,
    ROBOT_SIZE_MM,
};

use crate::rng::Rng;

/// Noise samples in the table; each row reads `width * 3` of them from a random offset.
const NOISE_TABLE_LEN: usize = 1 << 18;

/// Offsets of the 4×4 supersampling grid inside a pixel, in pixels from its centre.
const SUB: [f32; 4] = [-0.375, -0.125, 0.125, 0.375];

/// Camera parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraConfig {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Standard deviation of the per-pixel, per-channel noise, on the 0–255 scale.
    pub noise_sigma: f32,
    /// Lighting gradient: the brightness gain goes linearly from `1 - g` to `1 + g` across
    /// the image, along [`CameraConfig::lighting_angle_rad`].
    pub lighting_gradient: f32,
    /// Direction in the image (from +column towards +row) in which the light gets brighter.
    pub lighting_angle_rad: f32,
    /// Radial distortion coefficient in normalised coordinates (negative: barrel).
    pub distortion_k1: f32,
    /// Seed of the noise.
    pub seed: u64,
    /// The field in view.
    pub geometry: FieldGeometry,
    /// Margin seen around the field and goals.
    pub view_margin_mm: f32,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            width: shared_types::CAMERA_WIDTH_PX,
            height: shared_types::CAMERA_HEIGHT_PX,
            noise_sigma: 4.0,
            lighting_gradient: 0.25,
            lighting_angle_rad: 0.6,
            distortion_k1: -0.03,
            seed: 1,
            geometry: FieldGeometry::FIVE_A_SIDE,
            view_margin_mm: 50.0,
        }
    }
}

/// Errors of [`Camera::new`] and [`Camera::render`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// A configuration value is out of range; the text names it.
    #[error("invalid camera config: {0}")]
    InvalidConfig(&'static str),
    /// The output buffer is smaller than one frame.
    #[error("output buffer holds {got} bytes, a frame needs {needed}")]
    BufferTooSmall {
        /// Bytes one frame needs (`width * height * 3`).
        needed: usize,
        /// Bytes the buffer holds.
        got: usize,
    },
}

/// The renderer. Build once with [`Camera::new`], then call [`Camera::render`] per frame.
pub struct Camera {
    config: CameraConfig,
    width: usize,
    height: usize,
    /// Image centre, pixels.
    centre: [f64; 2],
    /// Lens normalisation radius, pixels.
    norm_px: f64,
    /// Orthographic scale before distortion, pixels per millimetre.
    scale: f64,
    /// Upper bound of the local scale anywhere in the image, pixels per millimetre.
    max_px_per_mm: f32,
    /// World position of every pixel centre, row-major.
    world: Vec<[f32; 2]>,
    /// Lighting gain of every pixel.
    gain: Vec<f32>,
    /// Lit background, RGB8 row-major.
    background: Vec<u8>,
    /// Noise samples.
    noise: Vec<i8>,
    /// Noise table offset of each row in the current frame.
    row_offset: Vec<u32>,
    rng: Rng,
    frames: u64,
}

impl Camera {
    /// Builds the camera and precomputes the pixel geometry, background and noise.
    pub fn new(config: CameraConfig) -> Result<Camera, CameraError> {
        validate(&config)?;
        let width = config.width as usize;
        let height = config.height as usize;
        let g = &config.geometry;
        let view_x = 2.0 * (g.half_length_mm() + g.goal_depth_mm + config.view_margin_mm);
        let view_y = 2.0 * (g.half_width_mm() + config.view_margin_mm);
        let scale = (width as f64 / view_x as f64).min(height as f64 / view_y as f64);
        let centre = [width as f64 / 2.0, height as f64 / 2.0];
        let norm_px = lens_norm_px(config.width) as f64;
        let k1 = config.distortion_k1 as f64;

        // The ideal radius of the farthest image corner, and the lens there.
        let corner_rd = (centre[0].powi(2) + centre[1].powi(2)).sqrt() / norm_px;
        let corner_ri = undistort_radius(corner_rd, k1).ok_or(CameraError::InvalidConfig(
            "distortion_k1 too strong for this image",
        ))?;
        let max_stretch = (1.0 + 3.0 * k1 * corner_ri * corner_ri).max(1.0);

        let mut cam = Camera {
            config,
            width,
            height,
            centre,
            norm_px,
            scale,
            max_px_per_mm: (scale * max_stretch) as f32,
            world: vec![[0.0; 2]; width * height],
            gain: vec![1.0; width * height],
            background: vec![0; width * height * 3],
            noise: vec![0; NOISE_TABLE_LEN + width * 3],
            row_offset: vec![0; height],
            rng: Rng::new(config.seed),
            frames: 0,
        };

        for row in 0..height {
            for col in 0..width {
                let w = cam.pixel_to_world(col as f32 + 0.5, row as f32 + 0.5);
                cam.world[row * width + col] = w;
            }
        }

        let (sin_l, cos_l) = (config.lighting_angle_rad as f64).sin_cos();
        let reach = centre[0] * cos_l.abs() + centre[1] * sin_l.abs();
        for row in 0..height {
            for col in 0..width {
                let du = col as f64 + 0.5 - centre[0];
                let dv = row as f64 + 0.5 - centre[1];
                let t = (du * cos_l + dv * sin_l) / reach;
                cam.gain[row * width + col] = (1.0 + config.lighting_gradient as f64 * t) as f32;
            }
        }

        let field = FieldDrawing::new(&config.geometry);
        for row in 0..height {
            for col in 0..width {
                let idx = row * width + col;
                let [du, dv] = cam.pixel_jacobian(col, row);
                let rho = 0.5 * (norm2(du) + norm2(dv)) + 0.05;
                let [wx, wy] = cam.world[idx];
                let colour = if field.edge_distance(wx, wy) > rho {
                    to_f32(field.sample(wx, wy))
                } else {
                    let mut acc = [0.0f32; 3];
                    for oy in SUB {
                        for ox in SUB {
                            let c = field
                                .sample(wx + du[0] * ox + dv[0] * oy, wy + du[1] * ox + dv[1] * oy);
                            for ch in 0..3 {
                                acc[ch] += c[ch] as f32;
                            }
                        }
                    }
                    acc.map(|a| a / 16.0)
                };
                let gain = cam.gain[idx];
                for (dst, c) in cam.background[idx * 3..idx * 3 + 3].iter_mut().zip(colour) {
                    *dst = (c * gain).round().clamp(0.0, 255.0) as u8;
                }
            }
        }

        let mut noise_rng = Rng::new(config.seed ^ 0x5EED_CA3E_7A5E_0001);
        for n in cam.noise.iter_mut() {
            *n = (noise_rng.normal_f32() * config.noise_sigma)
                .round()
                .clamp(-127.0, 127.0) as i8;
        }
        Ok(cam)
    }

    /// The configuration the camera was built with.
    pub fn config(&self) -> &CameraConfig {
        &self.config
    }

    /// Bytes of one frame: `width * height * 3`.
    pub fn frame_bytes(&self) -> usize {
        self.width * self.height * 3
    }

    /// Frames rendered so far.
    pub fn frames_rendered(&self) -> u64 {
        self.frames
    }

    /// Orthographic scale before distortion, pixels per millimetre.
    pub fn scale_px_per_mm(&self) -> f32 {
        self.scale as f32
    }

    /// A frame header for a frame of this camera (`publish_ns` left 0).
    pub fn frame_header(&self, frame_no: u64, capture_ns: u64) -> FrameHeader {
        FrameHeader {
            frame_no,
            capture_ns,
            publish_ns: 0,
            width: self.config.width,
            height: self.config.height,
            stride_bytes: self.config.width * 3,
            format: PIXEL_FORMAT_RGB8,
        }
    }

    /// Where a field point appears in the image (continuous pixel coordinates, distortion
    /// included). The true camera model, for evaluation.
    pub fn world_to_pixel(&self, x_mm: f32, y_mm: f32) -> [f32; 2] {
        let ui = self.centre[0] + self.scale * x_mm as f64;
        let vi = self.centre[1] - self.scale * y_mm as f64;
        let nx = (ui - self.centre[0]) / self.norm_px;
        let ny = (vi - self.centre[1]) / self.norm_px;
        let f = 1.0 + self.config.distortion_k1 as f64 * (nx * nx + ny * ny);
        [
            (self.centre[0] + self.norm_px * nx * f) as f32,
            (self.centre[1] + self.norm_px * ny * f) as f32,
        ]
    }

    /// The field point seen at continuous pixel coordinates `(u, v)`: the inverse of
    /// [`Camera::world_to_pixel`].
    pub fn pixel_to_world(&self, u: f32, v: f32) -> [f32; 2] {
        let nx = (u as f64 - self.centre[0]) / self.norm_px;
        let ny = (v as f64 - self.centre[1]) / self.norm_px;
        let rd = (nx * nx + ny * ny).sqrt();
        let ratio = if rd > 1e-12 {
            undistort_radius(rd, self.config.distortion_k1 as f64).unwrap_or(rd) / rd
        } else {
            1.0
        };
        let ui = nx * ratio * self.norm_px;
        let vi = ny * ratio * self.norm_px;
        [(ui / self.scale) as f32, (-vi / self.scale) as f32]
    }

    /// Renders `truth` into `out` (RGB8, row-major, no row padding, the first
    /// [`Camera::frame_bytes`] bytes). Objects with non-finite coordinates are not drawn.
    pub fn render(&mut self, truth: &GroundTruth, out: &mut [u8]) -> Result<(), CameraError> {
        let needed = self.frame_bytes();
        if out.len() < needed {
            return Err(CameraError::BufferTooSmall {
                needed,
                got: out.len(),
            });
        }
        let row_bytes = self.width * 3;
        for row in 0..self.height {
            let offset = (self.rng.next_u64() % NOISE_TABLE_LEN as u64) as usize;
            self.row_offset[row] = offset as u32;
            let start = row * row_bytes;
            let dst = &mut out[start..start + row_bytes];
            let src = &self.background[start..start + row_bytes];
            let noise = &self.noise[offset..offset + row_bytes];
            for ((d, &b), &n) in dst.iter_mut().zip(src).zip(noise) {
                *d = (b as i16 + n as i16).clamp(0, 255) as u8;
            }
        }

        let ball = Disc {
            x: truth.ball.x_mm,
            y: truth.ball.y_mm,
            radius: BALL_RADIUS_MM,
            colour: to_f32(BALL_RGB),
        };
        self.draw(&ball, out);
        let team_size = (truth.team_size as usize).min(MAX_TEAM_SIZE);
        for (ours, robots) in [(true, &truth.ours), (false, &truth.theirs)] {
            for (id, robot) in robots.iter().take(team_size).enumerate() {
                self.draw(&RobotTop::new(robot, ours, id), out);
            }
        }
        self.frames += 1;
        Ok(())
    }

    /// Draws one shape over the current frame, inside its pixel bounding box.
    fn draw<S: Shape>(&self, shape: &S, out: &mut [u8]) {
        let [x, y] = shape.centre();
        if !(x.is_finite() && y.is_finite()) || x.abs() > 1e6 || y.abs() > 1e6 {
            return;
        }
        let [pu, pv] = self.world_to_pixel(x, y);
        let half = shape.radius_mm() * self.max_px_per_mm + 2.0;
        let (w, h) = (self.width as f32, self.height as f32);
        let c0 = (pu - half).floor().clamp(0.0, w) as usize;
        let c1 = (pu + half).ceil().clamp(0.0, w) as usize;
        let r0 = (pv - half).floor().clamp(0.0, h) as usize;
        let r1 = (pv + half).ceil().clamp(0.0, h) as usize;
        if c0 >= c1 || r0 >= r1 {
            return;
        }
        let jc = (pu.clamp(0.0, w - 1.0)) as usize;
        let jr = (pv.clamp(0.0, h - 1.0)) as usize;
        let [du, dv] = self.pixel_jacobian(jc, jr);
        let rho = 0.5 * (norm2(du) + norm2(dv)) * 1.1 + 0.05;
        for row in r0..r1 {
            let noise_row = self.row_offset[row] as usize;
            for col in c0..c1 {
                let idx = row * self.width + col;
                let [wx, wy] = self.world[idx];
                let gain = self.gain[idx];
                let byte = idx * 3;
                let noise_at = noise_row + col * 3;
                let colour = if shape.edge_distance(wx, wy) > rho {
                    match shape.sample(wx, wy) {
                        Some(c) => c,
                        None => continue,
                    }
                } else {
                    // What is under the shape: the current pixel without its noise and light.
                    let mut under = [0.0f32; 3];
                    for ch in 0..3 {
                        let lit = out[byte + ch] as f32 - self.noise[noise_at + ch] as f32;
                        under[ch] = lit / gain;
                    }
                    let mut acc = [0.0f32; 3];
                    let mut covered = 0;
                    for oy in SUB {
                        for ox in SUB {
                            let sx = wx + du[0] * ox + dv[0] * oy;
                            let sy = wy + du[1] * ox + dv[1] * oy;
                            let c = match shape.sample(sx, sy) {
                                Some(c) => {
                                    covered += 1;
                                    c
                                }
                                None => under,
                            };
                            for ch in 0..3 {
                                acc[ch] += c[ch];
                            }
                        }
                    }
                    if covered == 0 {
                        continue;
                    }
                    acc.map(|a| a / 16.0)
                };
                for ch in 0..3 {
                    let v = colour[ch] * gain + self.noise[noise_at + ch] as f32;
                    out[byte + ch] = v.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    }

    /// World displacement per pixel step along the columns and along the rows at a pixel.
    fn pixel_jacobian(&self, col: usize, row: usize) -> [[f32; 2]; 2] {
        let w = self.width;
        let (c0, c1) = (col.saturating_sub(1), (col + 1).min(w - 1));
        let (r0, r1) = (row.saturating_sub(1), (row + 1).min(self.height - 1));
        let a = self.world[row * w + c0];
        let b = self.world[row * w + c1];
        let c = self.world[r0 * w + col];
        let d = self.world[r1 * w + col];
        let sc = (c1 - c0).max(1) as f32;
        let sr = (r1 - r0).max(1) as f32;
        [
            [(b[0] - a[0]) / sc, (b[1] - a[1]) / sc],
            [(d[0] - c[0]) / sr, (d[1] - c[1]) / sr],
        ]
    }
}

fn validate(c: &CameraConfig) -> Result<(), CameraError> {
    use CameraError::InvalidConfig;
    if c.width < 16 || c.height < 16 {
        return Err(InvalidConfig("width and height must be at least 16"));
    }
    if (c.width as usize) * (c.height as usize) * 3 > MAX_FRAME_BYTES {
        return Err(InvalidConfig("width * height * 3 exceeds MAX_FRAME_BYTES"));
    }
    if !(c.noise_sigma.is_finite() && (0.0..=50.0).contains(&c.noise_sigma)) {
        return Err(InvalidConfig("noise_sigma must be in [0, 50]"));
    }
    if !(c.lighting_gradient.is_finite() && (0.0..=0.9).contains(&c.lighting_gradient)) {
        return Err(InvalidConfig("lighting_gradient must be in [0, 0.9]"));
    }
    if !c.lighting_angle_rad.is_finite() {
        return Err(InvalidConfig("lighting_angle_rad must be finite"));
    }
    if !(c.distortion_k1.is_finite() && (-0.2..=0.2).contains(&c.distortion_k1)) {
        return Err(InvalidConfig("distortion_k1 must be in [-0.2, 0.2]"));
    }
    if !(c.view_margin_mm.is_finite() && (0.0..=2000.0).contains(&c.view_margin_mm)) {
        return Err(InvalidConfig("view_margin_mm must be in [0, 2000]"));
    }
    let g = &c.geometry;
    let dims = [
        g.length_mm,
        g.width_mm,
        g.goal_width_mm,
        g.goal_depth_mm,
        g.center_circle_radius_mm,
    ];
    if dims.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
        return Err(InvalidConfig("geometry dimensions must be positive"));
    }
    Ok(())
}

/// Solves `ri * (1 + k1 * ri²) = rd` for the ideal radius by Newton's method; `None` where
/// the lens folds over (no monotonic inverse).
fn undistort_radius(rd: f64, k1: f64) -> Option<f64> {
    let mut r = rd;
    for _ in 0..30 {
        let f = r * (1.0 + k1 * r * r) - rd;
        let df = 1.0 + 3.0 * k1 * r * r;
        if df < 0.05 {
            return None;
        }
        let step = f / df;
        r -= step;
        if step.abs() < 1e-13 {
            break;
        }
    }
    let residual = r * (1.0 + k1 * r * r) - rd;
    (residual.abs() < 1e-9 && r >= 0.0).then_some(r)
}

fn norm2(v: [f32; 2]) -> f32 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

fn to_f32(c: Rgb) -> [f32; 3] {
    c.map(|v| v as f32)
}

/// Something drawn per frame over the background.
trait Shape {
    /// Centre in the field frame.
    fn centre(&self) -> [f32; 2];
    /// Radius of a circle around the centre that holds the whole shape.
    fn radius_mm(&self) -> f32;
    /// Colour at a field point, `None` where the shape does not cover it.
    fn sample(&self, x: f32, y: f32) -> Option<[f32; 3]>;
    /// A lower bound of the distance from a field point to the nearest colour edge.
    fn edge_distance(&self, x: f32, y: f32) -> f32;
}

/// The ball, seen from above.
struct Disc {
    x: f32,
    y: f32,
    radius: f32,
    colour: [f32; 3],
}

impl Shape for Disc {
    fn centre(&self) -> [f32; 2] {
        [self.x, self.y]
    }
    fn radius_mm(&self) -> f32 {
        self.radius
    }
    fn sample(&self, x: f32, y: f32) -> Option<[f32; 3]> {
        let (dx, dy) = (x - self.x, y - self.y);
        (dx * dx + dy * dy <= self.radius * self.radius).then_some(self.colour)
    }
    fn edge_distance(&self, x: f32, y: f32) -> f32 {
        let (dx, dy) = (x - self.x, y - self.y);
        ((dx * dx + dy * dy).sqrt() - self.radius).abs()
    }
}

/// A robot's top: black square, team patch behind, id patch in front.
struct RobotTop {
    x: f32,
    y: f32,
    cos: f32,
    sin: f32,
    team: [f32; 3],
    id: [f32; 3],
}

impl RobotTop {
    fn new(robot: &TruthRobot, ours: bool, id: usize) -> RobotTop {
        let (sin, cos) = robot.heading_rad.sin_cos();
        RobotTop {
            x: robot.x_mm,
            y: robot.y_mm,
            cos,
            sin,
            team: to_f32(team_patch_rgb(ours)),
            id: to_f32(ID_PATCH_RGB[id % MAX_TEAM_SIZE]),
        }
    }

    /// Robot-frame coordinates of a field point.
    fn local(&self, x: f32, y: f32) -> (f32, f32) {
        let (dx, dy) = (x - self.x, y - self.y);
        (
            self.cos * dx + self.sin * dy,
            -self.sin * dx + self.cos * dy,
        )
    }
}

/// Chebyshev-style signed distance to an axis-aligned rectangle centred at `(ox, 0)` with
/// half sizes `a`, `b`: negative inside. Its magnitude bounds the Euclidean distance to the
/// boundary from below, which is what the supersampling decision needs.
fn rect_sd(lx: f32, ly: f32, ox: f32, a: f32, b: f32) -> f32 {
    ((lx - ox).abs() - a).max(ly.abs() - b)
}

const HALF_ROBOT: f32 = ROBOT_SIZE_MM / 2.0;
const HALF_PATCH_L: f32 = PATCH_LENGTH_MM / 2.0;
const HALF_PATCH_W: f32 = PATCH_WIDTH_MM / 2.0;

impl Shape for RobotTop {
    fn centre(&self) -> [f32; 2] {
        [self.x, self.y]
    }
    fn radius_mm(&self) -> f32 {
        HALF_ROBOT * core::f32::consts::SQRT_2
    }
    fn sample(&self, x: f32, y: f32) -> Option<[f32; 3]> {
        let (lx, ly) = self.local(x, y);
        if rect_sd(lx, ly, PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W) <= 0.0 {
            Some(self.id)
        } else if rect_sd(lx, ly, -PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W) <= 0.0 {
            Some(self.team)
        } else if rect_sd(lx, ly, 0.0, HALF_ROBOT, HALF_ROBOT) <= 0.0 {
            Some(to_f32(ROBOT_TOP_RGB))
        } else {
            None
        }
    }
    fn edge_distance(&self, x: f32, y: f32) -> f32 {
        let (lx, ly) = self.local(x, y);
        let a = rect_sd(lx, ly, PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W).abs();
        let b = rect_sd(lx, ly, -PATCH_OFFSET_MM, HALF_PATCH_L, HALF_PATCH_W).abs();
        let c = rect_sd(lx, ly, 0.0, HALF_ROBOT, HALF_ROBOT).abs();
        a.min(b).min(c)
    }
}

/// Maximum number of straight line pieces of a field drawing.
const MAX_SEGMENTS: usize = 32;

/// The static field: floor, surroundings, white lines and calibration marks.
struct FieldDrawing {
    geometry: FieldGeometry,
    segments: [[f32; 4]; MAX_SEGMENTS],
    segment_count: usize,
    marks: [[f32; 2]; CALIBRATION_MARK_COUNT],
}

impl FieldDrawing {
    fn new(g: &FieldGeometry) -> FieldDrawing {
        let mut d = FieldDrawing {
            geometry: *g,
            segments: [[0.0; 4]; MAX_SEGMENTS],
            segment_count: 0,
            marks: g.calibration_marks_mm(),
        };
        let hl = g.half_length_mm();
        let hw = g.half_width_mm();
        let c = g.corner_mm;
        let gw = g.goal_width_mm / 2.0;
        let gd = g.goal_depth_mm;
        let ad = g.goal_area_depth_mm;
        let aw = g.goal_area_width_mm / 2.0;
        for s in [-1.0f32, 1.0] {
            // Side lines, corner cuts, goal lines around the goal mouth.
            d.push([-hl + c, s * hw, hl - c, s * hw]);
            d.push([hl - c, s * hw, hl, s * (hw - c)]);
            d.push([-hl + c, s * hw, -hl, s * (hw - c)]);
            d.push([s * hl, hw - c, s * hl, gw]);
            d.push([s * hl, -gw, s * hl, -(hw - c)]);
            // Goal area.
            d.push([s * (hl - ad), -aw, s * (hl - ad), aw]);
            d.push([s * (hl - ad), aw, s * hl, aw]);
            d.push([s * (hl - ad), -aw, s * hl, -aw]);
            // Goal outline.
            d.push([s * hl, gw, s * (hl + gd), gw]);
            d.push([s * hl, -gw, s * (hl + gd), -gw]);
            d.push([s * (hl + gd), -gw, s * (hl + gd), gw]);
        }
        d.push([0.0, -hw, 0.0, hw]);
        d
    }

    fn push(&mut self, s: [f32; 4]) {
        if self.segment_count < MAX_SEGMENTS {
            self.segments[self.segment_count] = s;
            self.segment_count += 1;
        }
    }

    fn inside_field_or_goal(&self, x: f32, y: f32) -> bool {
        let g = &self.geometry;
        let (ax, ay) = (x.abs(), y.abs());
        let (hl, hw) = (g.half_length_mm(), g.half_width_mm());
        let field = ax <= hl && ay <= hw && ax + ay <= hl + hw - g.corner_mm;
        let goal = ax <= hl + g.goal_depth_mm && ay <= g.goal_width_mm / 2.0;
        field || goal
    }

    fn sample(&self, x: f32, y: f32) -> Rgb {
        let mark_r = CALIBRATION_MARK_DIAMETER_MM / 2.0;
        let mut near_mark = false;
        for m in &self.marks {
            let d2 = (x - m[0]).powi(2) + (y - m[1]).powi(2);
            if d2 <= mark_r * mark_r {
                return LINE_RGB;
            }
            near_mark |= d2 <= MARK_CLEARANCE_MM * MARK_CLEARANCE_MM;
        }
        if !near_mark {
            let half_line = LINE_WIDTH_MM / 2.0;
            let on_segment = self.segments[..self.segment_count]
                .iter()
                .any(|s| segment_distance(x, y, s) <= half_line);
            let r = (x * x + y * y).sqrt();
            if on_segment || (r - self.geometry.center_circle_radius_mm).abs() <= half_line {
                return LINE_RGB;
            }
        }
        if self.inside_field_or_goal(x, y) {
            FLOOR_RGB
        } else {
            SURROUND_RGB
        }
    }

    /// Distance to the nearest colour edge. Region borders (floor to surroundings) all lie
    /// under a line, so only line, mark and clearance edges count.
    fn edge_distance(&self, x: f32, y: f32) -> f32 {
        let mark_r = CALIBRATION_MARK_DIAMETER_MM / 2.0;
        let half_line = LINE_WIDTH_MM / 2.0;
        let mut best = f32::INFINITY;
        for m in &self.marks {
            let d = ((x - m[0]).powi(2) + (y - m[1]).powi(2)).sqrt();
            best = best
                .min((d - mark_r).abs())
                .min((d - MARK_CLEARANCE_MM).abs());
        }
        for s in &self.segments[..self.segment_count] {
            best = best.min((segment_distance(x, y, s) - half_line).abs());
        }
        let r = (x * x + y * y).sqrt();
        best.min(((r - self.geometry.center_circle_radius_mm).abs() - half_line).abs())
    }
}

/// Distance from a point to a segment `[x0, y0, x1, y1]`.
fn segment_distance(x: f32, y: f32, s: &[f32; 4]) -> f32 {
    let (dx, dy) = (s[2] - s[0], s[3] - s[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((x - s[0]) * dx + (y - s[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (px, py) = (s[0] + t * dx - x, s[1] + t * dy - y);
    (px * px + py * py).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> CameraConfig {
        CameraConfig::default()
    }

    #[test]
    fn forward_and_inverse_lens_agree() {
        let cam = Camera::new(small()).unwrap();
        for &(x, y) in &[
            (0.0, 0.0),
            (1000.0, 800.0),
            (-1250.0, -900.0),
            (300.0, -50.0),
        ] {
            let p = cam.world_to_pixel(x, y);
            let w = cam.pixel_to_world(p[0], p[1]);
            assert!(
                (w[0] - x).abs() < 0.01 && (w[1] - y).abs() < 0.01,
                "{x},{y} -> {w:?}"
            );
        }
        // Column grows with +x, row grows with -y.
        let a = cam.world_to_pixel(0.0, 0.0);
        let b = cam.world_to_pixel(100.0, 100.0);
        assert!(b[0] > a[0] && b[1] < a[1]);
    }

    #[test]
    fn whole_field_and_goals_are_in_view() {
        let cam = Camera::new(small()).unwrap();
        let g = FieldGeometry::FIVE_A_SIDE;
        let x = g.half_length_mm() + g.goal_depth_mm;
        for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
            let p = cam.world_to_pixel(sx * x, sy * g.half_width_mm());
            assert!(
                p[0] > 0.0 && p[0] < 640.0 && p[1] > 0.0 && p[1] < 480.0,
                "{p:?}"
            );
        }
    }

    #[test]
    fn rejects_bad_config_and_small_buffer() {
        let mut c = small();
        c.noise_sigma = f32::NAN;
        assert!(Camera::new(c).is_err());
        let mut c = small();
        c.width = 0;
        assert!(Camera::new(c).is_err());
        let mut cam = Camera::new(small()).unwrap();
        let mut buf = vec![0u8; 100];
        assert!(matches!(
            cam.render(&GroundTruth::default(), &mut buf),
            Err(CameraError::BufferTooSmall { .. })
        ));
    }

    #[test]
    fn draws_ball_and_patch_colours_where_expected() {
        let mut c = small();
        c.noise_sigma = 0.0;
        c.lighting_gradient = 0.0;
        let mut cam = Camera::new(c).unwrap();
        let mut truth = GroundTruth {
            team_size: 5,
            ..Default::default()
        };
        truth.ball.x_mm = 400.0;
        truth.ball.y_mm = 300.0;
        truth.ours[2] = TruthRobot {
            x_mm: -500.0,
            y_mm: 200.0,
            heading_rad: 0.0,
            ..Default::default()
        };
        for (i, r) in truth.ours.iter_mut().enumerate() {
            if i != 2 {
                r.x_mm = f32::NAN;
            }
        }
        truth.theirs.iter_mut().for_each(|r| r.y_mm = f32::INFINITY);
        let mut buf = vec![0u8; cam.frame_bytes()];
        cam.render(&truth, &mut buf).unwrap();
        let at = |x: f32, y: f32| {
            let p = cam.world_to_pixel(x, y);
            let i = (p[1] as usize * 640 + p[0] as usize) * 3;
            [buf[i], buf[i + 1], buf[i + 2]]
        };
        assert_eq!(at(400.0, 300.0), BALL_RGB);
        assert_eq!(at(-500.0 + PATCH_OFFSET_MM, 200.0), ID_PATCH_RGB[2]);
        assert_eq!(at(-500.0 - PATCH_OFFSET_MM, 200.0), team_patch_rgb(true));
        assert_eq!(at(-500.0, 200.0 + 33.0), ROBOT_TOP_RGB);
        assert_eq!(at(200.0, 500.0), FLOOR_RGB);
        assert_eq!(at(0.0, 0.0), LINE_RGB);
    }
}
