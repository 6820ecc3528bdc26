//! Renders frames of a fixed scene (ten robots and the ball) and prints what one frame costs.
//!
//! `cargo run --release -p field-sim --example camera_render -- [FRAMES] [--clean] [--dump FILE]`
//!
//! For instruction counts per frame, run it under callgrind with collection only inside
//! `Camera::render`:
//! `valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*Camera*render*'
//! target/release/examples/camera_render 20` and divide the total by the frames.
//! `--clean` renders without noise and lighting gradient (for comparing images),
//! `--dump FILE` writes the last frame's raw RGB8 bytes to FILE. As in the stack:
//! `--gap-ms MS` sleeps between frames (16.7 at 60 Hz), `--buffers N` renders into N
//! frame buffers in turn (as into the publisher's pool of loaned samples), `--spin` waits
//! out the gap busy instead of asleep (so the core never idles).

use std::time::Instant;

use field_sim::camera::{Camera, CameraConfig};
use shared_types::{GroundTruth, TruthRobot, MAX_TEAM_SIZE};

/// The scene: robots spread over the field at assorted headings, one pair in contact, the
/// ball near a robot.
fn scene() -> GroundTruth {
    let mut t = GroundTruth {
        team_size: MAX_TEAM_SIZE as u8,
        ..Default::default()
    };
    t.ball.x_mm = 312.5;
    t.ball.y_mm = -141.0;
    let spots: [(f32, f32, f32); 2 * MAX_TEAM_SIZE] = [
        (-950.0, 10.0, 0.0),
        (-500.0, 420.0, 0.7),
        (-420.0, -530.0, 2.1),
        (-120.0, 80.0, -1.2),
        (260.0, -120.0, 3.0),
        (180.0, 610.0, 1.57),
        (620.0, -300.0, -2.6),
        (700.0, 220.0, 0.3),
        (1000.0, -760.0, -0.4),
        (261.0, -45.0, 0.05),
    ];
    for (i, &(x, y, h)) in spots.iter().enumerate() {
        let r = TruthRobot {
            x_mm: x,
            y_mm: y,
            heading_rad: h,
            ..Default::default()
        };
        if i < MAX_TEAM_SIZE {
            t.ours[i] = r;
        } else {
            t.theirs[i - MAX_TEAM_SIZE] = r;
        }
    }
    t
}

/// The scene of frame `i` when it moves: every object shifted by up to 10 mm and every
/// robot turned, by amounts that differ from frame to frame.
fn moved(t: &GroundTruth, i: usize) -> GroundTruth {
    let mut t = *t;
    let wobble = |k: usize| (((i * 7919 + k * 104_729) % 1000) as f32 / 1000.0 - 0.5) * 20.0;
    t.ball.x_mm += wobble(0);
    t.ball.y_mm += wobble(1);
    for (k, r) in t.ours.iter_mut().chain(t.theirs.iter_mut()).enumerate() {
        r.x_mm += wobble(2 * k + 2);
        r.y_mm += wobble(2 * k + 3);
        r.heading_rad += wobble(k + 40) * 0.05;
    }
    t
}

fn main() {
    let mut frames = 200usize;
    let mut clean = false;
    let mut dump = None;
    let mut gap_ms = 0.0f64;
    let mut buffers = 1usize;
    let mut spin = false;
    let mut moving = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--clean" => clean = true,
            "--dump" => dump = args.next(),
            "--spin" => spin = true,
            "--move" => moving = true,
            "--gap-ms" => {
                gap_ms = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .expect("--gap-ms MS")
            }
            "--buffers" => {
                buffers = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .expect("--buffers N");
            }
            n => frames = n.parse().expect("FRAMES is a number"),
        }
    }
    let mut config = CameraConfig::default();
    if clean {
        config.noise_sigma = 0.0;
        config.lighting_gradient = 0.0;
    }
    let built = Instant::now();
    let mut cam = Camera::new(config).expect("camera");
    let build_ms = built.elapsed().as_secs_f64() * 1e3;
    let still = scene();
    let mut pool = vec![vec![0u8; cam.frame_bytes()]; buffers.max(1)];
    let mut us = Vec::with_capacity(frames);
    for i in 0..frames {
        if gap_ms > 0.0 {
            let gap = std::time::Duration::from_secs_f64(gap_ms * 1e-3);
            if spin {
                let t = Instant::now();
                while t.elapsed() < gap {
                    std::hint::spin_loop();
                }
            } else {
                std::thread::sleep(gap);
            }
        }
        let truth = if moving { moved(&still, i) } else { still };
        let k = i % pool.len();
        let t0 = Instant::now();
        cam.render(&truth, &mut pool[k]).expect("render");
        us.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    let out = &pool[(frames.max(1) - 1) % pool.len()];
    us.sort_by(f64::total_cmp);
    let checksum = out
        .iter()
        .fold(0u64, |h, &b| h.wrapping_mul(31).wrapping_add(b as u64));
    if !us.is_empty() {
        println!(
            "{frames} frames: min {:.1} us, p50 {:.1} us, p90 {:.1} us (build {build_ms:.0} ms, last frame checksum {checksum:016x})",
            us[0],
            us[us.len() / 2],
            us[us.len() * 9 / 10],
        );
    }
    if let Some(path) = dump {
        std::fs::write(&path, out).expect("write the frame");
    }
}
