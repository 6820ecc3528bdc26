//! Per-frame cost of `Vision::process` in a match-like sequence: the real camera renders
//! ten moving robots and a rolling ball, vision calibrates, then the frames are processed
//! one after another at 60 Hz. Every frame is rendered before the measured loop, so the
//! loop (`steady`) is vision alone: run it under a profiler or an instruction counter,
//!
//! ```sh
//! cargo build --release -p vision --example frame_cost
//! valgrind --tool=callgrind --toggle-collect='*frame_cost*steady*' \
//!     target/release/examples/frame_cost 120
//! ```
//!
//! and divide the instructions by the frames it prints. A second argument sets
//! `VisionConfig::full_search_every` (1: every frame searched whole), a third a pause in
//! milliseconds before each frame (16.7: as at 60 Hz in the stack, where the caches go cold
//! between frames). It prints the wall-clock time per frame too, and its percentiles in
//! region frames and in full searches (measurements, on a shared machine only rough ones).

use std::time::Instant;

use field_sim::camera::{Camera, CameraConfig};
use field_sim::rng::Rng;
use shared_types::{Detections, GroundTruth, TruthRobot, MAX_TEAM_SIZE};
use vision::{Vision, VisionConfig};

const PERIOD_NS: u64 = 16_666_667;

/// Robots on circles and lines, the ball rolling: every object moves every frame.
fn scene(t: f32) -> GroundTruth {
    let mut truth = GroundTruth {
        team_size: MAX_TEAM_SIZE as u8,
        ..Default::default()
    };
    for id in 0..MAX_TEAM_SIZE {
        let (cx, cy) = (-800.0 + 400.0 * id as f32, 350.0);
        let w = if id % 2 == 0 { 4.0 } else { -4.0 };
        let a = w * t + id as f32;
        truth.ours[id] = TruthRobot {
            x_mm: cx + 150.0 * a.cos(),
            y_mm: cy + 150.0 * a.sin(),
            heading_rad: a + w.signum() * std::f32::consts::FRAC_PI_2,
            ..Default::default()
        };
        truth.theirs[id] = TruthRobot {
            x_mm: -900.0 + 600.0 * (0.8 * t).sin(),
            y_mm: -780.0 + 180.0 * id as f32,
            heading_rad: 0.3 * id as f32,
            ..Default::default()
        };
    }
    truth.ball.x_mm = 900.0 * (0.7 * t).cos();
    truth.ball.y_mm = 100.0;
    truth
}

/// The measured loop: every frame through `process`, in order.
#[inline(never)]
/// Processes `frames`, sleeping `gap` before each, and returns the last detections and
/// each frame's time (µs) in a region frame or a full search.
fn steady(
    vision: &mut Vision,
    camera: &Camera,
    frames: &[Vec<u8>],
    first: u64,
    gap: std::time::Duration,
) -> (Detections, [Vec<f64>; 2]) {
    let mut last = Detections::default();
    let mut times = [Vec::new(), Vec::new()];
    for (k, f) in frames.iter().enumerate() {
        if !gap.is_zero() {
            std::thread::sleep(gap);
        }
        let n = first + k as u64;
        let header = camera.frame_header(n, n * PERIOD_NS);
        let full = vision.stats().full_searches;
        let t = Instant::now();
        last = vision.process(&header, f);
        let us = t.elapsed().as_secs_f64() * 1e6;
        times[usize::from(vision.stats().full_searches > full)].push(us);
    }
    (last, times)
}

/// `p50 / p90 / p99` of `v`, µs.
fn percentiles(v: &mut [f64]) -> String {
    if v.is_empty() {
        return "none".into();
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q) as usize];
    format!(
        "{} frames, p50 {:.0} / p90 {:.0} / p99 {:.0} us",
        v.len(),
        at(0.5),
        at(0.9),
        at(0.99)
    )
}

fn main() {
    let frames: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(600);
    let mut config = VisionConfig::default();
    if let Some(n) = std::env::args().nth(2).and_then(|a| a.parse().ok()) {
        config.full_search_every = n;
    }
    let mut camera = Camera::new(CameraConfig::default()).expect("camera");
    let mut vision = Vision::new(config).expect("vision");
    let mut frame = vec![0u8; camera.frame_bytes()];
    let mut rng = Rng::new(5);
    let mut n = 0u64;
    // Calibration on a still scene with the ball moved about.
    while !vision.is_calibrated() && n < 600 {
        n += 1;
        let mut truth = scene(0.0);
        truth.ball.x_mm = rng.range_f32(-900.0, 900.0);
        camera.render(&truth, &mut frame).expect("render");
        vision.process(&camera.frame_header(n, n * PERIOD_NS), &frame);
    }
    assert!(vision.is_calibrated(), "vision did not calibrate");
    let rendered: Vec<Vec<u8>> = (0..frames)
        .map(|k| {
            let mut f = vec![0u8; camera.frame_bytes()];
            let t = k as f32 * PERIOD_NS as f32 * 1e-9;
            camera.render(&scene(t), &mut f).expect("render");
            f
        })
        .collect();
    let gap_ms: f64 = std::env::args()
        .nth(3)
        .and_then(|a| a.parse().ok())
        .unwrap_or(0.0);
    let gap = std::time::Duration::from_secs_f64(gap_ms * 1e-3);
    let t0 = Instant::now();
    let (last, [mut regions, mut full]) = steady(&mut vision, &camera, &rendered, n + 1, gap);
    let per_frame_us =
        (t0.elapsed().as_secs_f64() - gap.as_secs_f64() * frames as f64) * 1e6 / frames as f64;
    let valid = last
        .ours
        .iter()
        .chain(&last.theirs)
        .filter(|r| r.valid == 1);
    println!(
        "frames {frames}, calibrated after {n}, {per_frame_us:.1} us per frame, \
         last frame: ball valid {}, robots valid {}",
        last.ball.valid,
        valid.count()
    );
    println!("region frames: {}", percentiles(&mut regions));
    println!("full searches: {}", percentiles(&mut full));
    println!("{:?}", vision.stats());
}
