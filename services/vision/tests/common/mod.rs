//! Shared helpers of the vision tests: random scenes, rendering, error statistics.
#![allow(dead_code)]

use std::f32::consts::PI;

use field_sim::camera::{Camera, CameraConfig};
use field_sim::rng::Rng;
use shared_types::{
    Detections, FieldGeometry, FrameHeader, GroundTruth, TruthRobot, MAX_TEAM_SIZE, ROBOT_SIZE_MM,
};
use vision::{Vision, VisionConfig};

/// Nominal camera period, ns.
pub const PERIOD_NS: u64 = 16_666_667;

/// Robot centres at least this far apart never overlap, whatever their headings.
pub const ROBOT_CLEARANCE_MM: f32 = ROBOT_SIZE_MM * std::f32::consts::SQRT_2 + 2.0;
/// Ball centre to robot centre, never overlapping.
pub const BALL_CLEARANCE_MM: f32 = ROBOT_SIZE_MM / std::f32::consts::SQRT_2 + 22.0;

/// A random 5-vs-5 scene: every robot and the ball inside the field, nothing overlapping.
pub fn random_scene(rng: &mut Rng, geometry: &FieldGeometry) -> GroundTruth {
    random_scene_of(rng, geometry, MAX_TEAM_SIZE)
}

/// A random scene with `team_size` robots a side.
pub fn random_scene_of(rng: &mut Rng, geometry: &FieldGeometry, team_size: usize) -> GroundTruth {
    let mut truth = GroundTruth {
        team_size: team_size as u8,
        ..Default::default()
    };
    let xr = geometry.half_length_mm() - 60.0;
    let yr = geometry.half_width_mm() - 60.0;
    let mut placed: Vec<[f32; 2]> = Vec::new();
    for k in 0..2 * team_size {
        let p = loop {
            let p = [rng.range_f32(-xr, xr), rng.range_f32(-yr, yr)];
            if placed
                .iter()
                .all(|q| (p[0] - q[0]).hypot(p[1] - q[1]) >= ROBOT_CLEARANCE_MM)
            {
                break p;
            }
        };
        placed.push(p);
        let robot = TruthRobot {
            x_mm: p[0],
            y_mm: p[1],
            heading_rad: rng.range_f32(-PI, PI),
            ..Default::default()
        };
        if k < team_size {
            truth.ours[k] = robot;
        } else {
            truth.theirs[k - team_size] = robot;
        }
    }
    let b = loop {
        let b = [rng.range_f32(-xr, xr), rng.range_f32(-yr, yr)];
        if placed
            .iter()
            .all(|q| (b[0] - q[0]).hypot(b[1] - q[1]) >= BALL_CLEARANCE_MM)
        {
            break b;
        }
    };
    truth.ball.x_mm = b[0];
    truth.ball.y_mm = b[1];
    truth
}

/// Robots of our team on circles of radius 150 mm at 0.6 m/s, theirs on straight lines at
/// 0.8 m/s, the ball rolling between them at 1 m/s; `t` in seconds.
pub fn moving_scene(t: f32) -> GroundTruth {
    let mut truth = GroundTruth {
        team_size: 5,
        ..Default::default()
    };
    for id in 0..5 {
        // Circles of radius 150 mm at 0.6 m/s (4 rad/s), centres spread over the field.
        let (cx, cy) = (-800.0 + 400.0 * id as f32, 350.0);
        let w = 4.0 * if id % 2 == 0 { 1.0 } else { -1.0 };
        let a = w * t + id as f32;
        truth.ours[id] = TruthRobot {
            x_mm: cx + 150.0 * a.cos(),
            y_mm: cy + 150.0 * a.sin(),
            heading_rad: a + w.signum() * std::f32::consts::FRAC_PI_2,
            ..Default::default()
        };
        // Straight lines at 0.8 m/s, constant heading, clear of the circles.
        truth.theirs[id] = TruthRobot {
            x_mm: -900.0 + 800.0 * t,
            y_mm: -780.0 + 180.0 * id as f32,
            heading_rad: 0.0,
            ..Default::default()
        };
    }
    // Rolling between the two groups at 1 m/s.
    truth.ball.x_mm = 900.0 - 1000.0 * t;
    truth.ball.y_mm = 100.0;
    truth.ball.vx_mm_s = -1000.0;
    truth
}

/// The default camera and vision, plus a frame buffer.
pub struct Rig {
    pub camera: Camera,
    pub vision: Vision,
    pub frame: Vec<u8>,
    pub frame_no: u64,
    pub capture_ns: u64,
}

impl Rig {
    /// The default camera (with this noise seed) and default vision.
    pub fn new(seed: u64) -> Rig {
        Rig::with(
            CameraConfig {
                seed,
                ..CameraConfig::default()
            },
            VisionConfig::default(),
        )
    }

    /// A camera and vision of these configurations.
    pub fn with(camera: CameraConfig, vision: VisionConfig) -> Rig {
        let camera = Camera::new(camera).expect("camera");
        let vision = Vision::new(vision).expect("vision");
        let frame = vec![0u8; camera.frame_bytes()];
        Rig {
            camera,
            vision,
            frame,
            frame_no: 0,
            capture_ns: 1_000_000_000,
        }
    }

    /// Renders `truth` and processes it; `gap_ns` is the time since the previous frame.
    pub fn step(&mut self, truth: &GroundTruth, gap_ns: u64) -> Detections {
        self.step_painted(truth, gap_ns, |_| {})
    }

    /// As [`Rig::step`], with `paint` changing the rendered frame before vision sees it.
    pub fn step_painted(
        &mut self,
        truth: &GroundTruth,
        gap_ns: u64,
        paint: impl FnOnce(&mut [u8]),
    ) -> Detections {
        self.frame_no += 1;
        self.capture_ns += gap_ns;
        self.camera.render(truth, &mut self.frame).expect("render");
        paint(&mut self.frame);
        let header = self.header();
        self.vision.process(&header, &self.frame)
    }

    pub fn header(&self) -> FrameHeader {
        self.camera.frame_header(self.frame_no, self.capture_ns)
    }

    /// Feeds random scenes until vision is calibrated; returns the frames it took.
    pub fn calibrate(&mut self, rng: &mut Rng, max_frames: usize) -> usize {
        let g = self.camera.config().geometry;
        let team = self.vision.config().team_size;
        for k in 0..max_frames {
            let scene = random_scene_of(rng, &g, team);
            let d = self.step(&scene, PERIOD_NS);
            if d.calibrated == 1 {
                return k + 1;
            }
        }
        panic!("vision did not calibrate within {max_frames} frames");
    }
}

/// Smallest angle between two headings, radians.
pub fn angle_error(a: f32, b: f32) -> f32 {
    shared_types::wrap_angle_f32(a - b).abs()
}

/// Percentile (0..=100) of unsorted samples.
pub fn percentile(samples: &mut [f64], p: f64) -> f64 {
    if samples.is_empty() {
        return f64::NAN;
    }
    samples.sort_by(f64::total_cmp);
    let idx = ((p / 100.0) * (samples.len() - 1) as f64).round() as usize;
    samples[idx.min(samples.len() - 1)]
}

/// "p50 … p99 … max" of samples, for the test output.
pub fn summary(samples: &mut [f64]) -> String {
    format!(
        "n={} p50={:.3} p90={:.3} p99={:.3} max={:.3}",
        samples.len(),
        percentile(samples, 50.0),
        percentile(samples, 90.0),
        percentile(samples, 99.0),
        percentile(samples, 100.0)
    )
}
