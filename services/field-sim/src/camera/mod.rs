//! The overhead camera: renders a [`GroundTruth`] into an RGB8 frame as a real top-down
//! camera would see it, with the markings of [`shared_types::markings`].
//!
//! Model: an orthographic top-down view of the whole field, goals included, plus a margin,
//! centred in the image (image column grows with field +x, row grows with field -y), seen
//! through a lens with one radial distortion term (`k1`, in the normalised convention of
//! [`shared_types::markings`]), under a linear lighting gradient (a brightness gain that goes
//! from `1 - g` to `1 + g` across the image), with Gaussian per-pixel, per-channel noise.
//!
//! Cost model: everything static is done in [`Camera::new`]: the lit background (floor,
//! surroundings, lines, goals, calibration marks, anti-aliased by 4×4 supersampling at
//! edges, `field.rs`) and a table of noise samples (`noise.rs`). [`Camera::render`] then
//! writes background plus noise in one vectorised pass, reading the small table at a random
//! offset per row and frame, and draws only what moves, the ball and the robots
//! (`shapes.rs`): each in its own frame, only over the pixels of each row it can reach,
//! placing pixel centres by the lens to second order about the shape (`lens.rs`), and
//! testing subsamples only where an edge crosses a pixel, so that blob centroids stay
//! sub-pixel accurate. It reads no per-pixel table but the background, and never
//! allocates.

mod field;
mod lens;
mod noise;
mod shapes;
#[cfg(test)]
mod tests;

use shared_types::markings::lens_norm_px;
use shared_types::{
    FieldGeometry, FrameHeader, GroundTruth, MAX_FRAME_BYTES, MAX_TEAM_SIZE, PIXEL_FORMAT_RGB8,
};

use crate::rng::Rng;
use lens::{undistort_radius, Lens, Light};
use noise::Noise;
use shapes::{Canvas, Disc, RobotTop};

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
    lens: Lens,
    light: Light,
    /// Upper bound of the local scale anywhere in the image, pixels per millimetre.
    max_px_per_mm: f32,
    /// Lit background, RGB8 row-major.
    background: Vec<u8>,
    noise: Noise,
    frames: u64,
}

impl Camera {
    /// Builds the camera and precomputes the background and the noise table.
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

        let lens = Lens {
            centre,
            norm_px,
            scale,
            k1,
        };
        let light = Light::new(
            centre,
            config.lighting_gradient as f64,
            config.lighting_angle_rad as f64,
        );
        let mut world = Vec::with_capacity(width * height);
        for row in 0..height {
            for col in 0..width {
                let w = lens.pixel_to_world(col as f64 + 0.5, row as f64 + 0.5);
                world.push(w.map(|c| c as f32));
            }
        }
        let background = field::background(g, &lens, &light, &world, width, height);
        Ok(Camera {
            config,
            width,
            height,
            lens,
            light,
            max_px_per_mm: (scale * max_stretch) as f32,
            background,
            noise: Noise::new(
                config.noise_sigma,
                config.seed ^ 0x5EED_CA3E_7A5E_0001,
                Rng::new(config.seed),
                width * 3,
                height,
            ),
            frames: 0,
        })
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
        self.lens.scale as f32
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
        self.lens
            .world_to_pixel(x_mm as f64, y_mm as f64)
            .map(|p| p as f32)
    }

    /// The field point seen at continuous pixel coordinates `(u, v)`: the inverse of
    /// [`Camera::world_to_pixel`].
    pub fn pixel_to_world(&self, u: f32, v: f32) -> [f32; 2] {
        self.lens
            .pixel_to_world(u as f64, v as f64)
            .map(|w| w as f32)
    }

    /// Renders `truth` into `out` (RGB8, row-major, no row padding, the first
    /// [`Camera::frame_bytes`] bytes). Objects with non-finite coordinates are not drawn.
    pub fn render(&mut self, truth: &GroundTruth, out: &mut [u8]) -> Result<(), CameraError> {
        let needed = self.frame_bytes();
        let Some(out) = out.get_mut(..needed) else {
            return Err(CameraError::BufferTooSmall {
                needed,
                got: out.len(),
            });
        };
        self.noise.add(&self.background, out);
        let mut canvas = Canvas {
            lens: &self.lens,
            light: &self.light,
            noise: &self.noise,
            width: self.width,
            height: self.height,
            max_px_per_mm: self.max_px_per_mm,
            out,
        };
        canvas.draw(&Disc::ball(truth.ball.x_mm, truth.ball.y_mm));
        let team_size = (truth.team_size as usize).min(MAX_TEAM_SIZE);
        for (ours, robots) in [(true, &truth.ours), (false, &truth.theirs)] {
            for (id, robot) in robots.iter().take(team_size).enumerate() {
                canvas.draw(&RobotTop::new(robot, ours, id));
            }
        }
        self.frames += 1;
        Ok(())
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
