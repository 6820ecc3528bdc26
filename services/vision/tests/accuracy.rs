//! End to end: the default (noisy, distorted, unevenly lit) camera renders random scenes,
//! vision calibrates from the frames alone, then finds every object. Prints the error
//! percentiles and the render and process times (measured, never asserted).

mod common;

use std::f32::consts::PI;
use std::time::Instant;

use common::*;
use field_sim::rng::Rng;
use shared_types::{GroundTruth, TruthRobot, BALL_RADIUS_MM, MAX_TEAM_SIZE, ROBOT_SIZE_MM};

#[test]
fn random_scenes_are_detected_accurately_after_calibration() {
    let mut rng = Rng::new(2024);
    let t0 = Instant::now();
    let camera =
        field_sim::camera::Camera::new(field_sim::camera::CameraConfig::default()).unwrap();
    let t1 = Instant::now();
    let vision = vision::Vision::new(vision::VisionConfig::default()).unwrap();
    eprintln!(
        "construction: Camera::new {:.1} ms, Vision::new {:.1} ms",
        (t1 - t0).as_secs_f64() * 1e3,
        t1.elapsed().as_secs_f64() * 1e3
    );
    drop((camera, vision));
    let mut rig = Rig::new(7);
    let g = rig.camera.config().geometry;
    let frames = rig.calibrate(&mut rng, 300);
    let model = *rig.vision.calibration().expect("calibrated");
    let true_k1 = rig.camera.config().distortion_k1 as f64;
    eprintln!(
        "calibration: {frames} frames, k1 = {:.5} (true {true_k1}), rms {:.3} px over {} marks",
        model.k1, model.rms_px, model.marks_used
    );
    assert!(
        (model.k1 - true_k1).abs() < 0.004,
        "k1 {} vs {true_k1}",
        model.k1
    );

    // Reprojection of the calibrated model against the true camera, over the whole view.
    let mut reproj = Vec::new();
    for ix in -12..=12 {
        for iy in -9..=9 {
            let (x, y) = (ix as f32 * 100.0, iy as f32 * 100.0);
            let t = rig.camera.world_to_pixel(x, y);
            let e = model.project(x as f64, y as f64);
            reproj.push(((t[0] as f64 - e[0]).powi(2) + (t[1] as f64 - e[1]).powi(2)).sqrt());
        }
    }
    eprintln!(
        "calibration reprojection error vs true camera [px]: {}",
        summary(&mut reproj)
    );

    let scenes = 400;
    let (mut ball_err, mut robot_err, mut heading_err) = (Vec::new(), Vec::new(), Vec::new());
    let (mut render_us, mut process_us) = (Vec::new(), Vec::new());
    let mut missing = Vec::new();
    for s in 0..scenes {
        let truth = random_scene(&mut rng, &g);
        // A gap longer than the trackers bridge: every scene starts fresh tracks.
        rig.frame_no += 1;
        rig.capture_ns += 1_000_000_000;
        let t0 = Instant::now();
        rig.camera.render(&truth, &mut rig.frame).unwrap();
        let t1 = Instant::now();
        let header = rig.header();
        let d = rig.vision.process(&header, &rig.frame);
        let t2 = Instant::now();
        render_us.push((t1 - t0).as_secs_f64() * 1e6);
        process_us.push((t2 - t1).as_secs_f64() * 1e6);

        assert_eq!(d.calibrated, 1);
        assert_eq!(
            (d.stamp.frame_no, d.stamp.capture_ns),
            (header.frame_no, header.capture_ns)
        );
        if d.ball.valid == 1 && d.ball.frames_unseen == 0 {
            ball_err.push(
                ((d.ball.x_mm - truth.ball.x_mm) as f64)
                    .hypot((d.ball.y_mm - truth.ball.y_mm) as f64),
            );
        } else {
            missing.push(format!(
                "scene {s}: ball at {:?}",
                (truth.ball.x_mm, truth.ball.y_mm)
            ));
        }
        for (team, seen, real) in [
            ("ours", &d.ours, &truth.ours),
            ("theirs", &d.theirs, &truth.theirs),
        ] {
            for id in 0..MAX_TEAM_SIZE {
                let (r, t) = (&seen[id], &real[id]);
                if r.valid == 1 && r.frames_unseen == 0 && r.id as usize == id {
                    robot_err.push(((r.x_mm - t.x_mm) as f64).hypot((r.y_mm - t.y_mm) as f64));
                    heading_err.push(angle_error(r.heading_rad, t.heading_rad).to_degrees() as f64);
                } else {
                    missing.push(format!(
                        "scene {s}: {team}[{id}] at ({:.0}, {:.0}, {:.2})",
                        t.x_mm, t.y_mm, t.heading_rad
                    ));
                }
            }
        }
    }
    eprintln!(
        "ball position error [mm]: {}",
        summary(&mut ball_err.clone())
    );
    eprintln!(
        "robot position error [mm]: {}",
        summary(&mut robot_err.clone())
    );
    eprintln!(
        "robot heading error [deg]: {}",
        summary(&mut heading_err.clone())
    );
    eprintln!("render time [us]: {}", summary(&mut render_us));
    eprintln!("process time [us]: {}", summary(&mut process_us));
    assert!(
        missing.is_empty(),
        "not detected ({}): {:#?}",
        missing.len(),
        &missing[..missing.len().min(20)]
    );
    assert!(percentile(&mut ball_err, 99.0) <= 10.0);
    assert!(percentile(&mut robot_err, 99.0) <= 10.0);
    assert!(percentile(&mut heading_err, 99.0) <= 5.0);
}

/// Robots in contact (side by side, nose to nose, nose to tail) and the ball touching a
/// robot's front, as in a scramble for the ball.
fn crowded_scene(rng: &mut Rng) -> GroundTruth {
    let mut truth = GroundTruth {
        team_size: MAX_TEAM_SIZE as u8,
        ..Default::default()
    };
    let contact = ROBOT_SIZE_MM + 1.0;
    let mut centres: Vec<[f32; 2]> = Vec::new();
    for i in 0..MAX_TEAM_SIZE {
        let c = loop {
            let c = [rng.range_f32(-900.0, 900.0), rng.range_f32(-700.0, 700.0)];
            if centres
                .iter()
                .all(|q| (c[0] - q[0]).hypot(c[1] - q[1]) > 320.0)
            {
                break c;
            }
        };
        centres.push(c);
        let h = rng.range_f32(-PI, PI);
        let (s, co) = h.sin_cos();
        let mode = if i == 0 {
            0
        } else {
            (rng.next_u64() % 3) as usize
        };
        let (offset, partner_heading) = match mode {
            0 => ([-s * contact, co * contact], h),     // side by side
            1 => ([co * contact, s * contact], h + PI), // nose to nose
            _ => ([-co * contact, -s * contact], h),    // nose to tail
        };
        truth.ours[i] = TruthRobot {
            x_mm: c[0],
            y_mm: c[1],
            heading_rad: h,
            ..Default::default()
        };
        truth.theirs[i] = TruthRobot {
            x_mm: c[0] + offset[0],
            y_mm: c[1] + offset[1],
            heading_rad: partner_heading,
            ..Default::default()
        };
        if i == 0 {
            let d = ROBOT_SIZE_MM / 2.0 + BALL_RADIUS_MM + 1.0;
            truth.ball.x_mm = c[0] + co * d;
            truth.ball.y_mm = c[1] + s * d;
        }
    }
    truth
}

#[test]
fn robots_in_contact_and_ball_at_a_robot_are_separated() {
    let mut rng = Rng::new(77);
    let mut rig = Rig::new(13);
    rig.calibrate(&mut rng, 300);
    let (mut pos, mut head, mut ball) = (Vec::new(), Vec::new(), Vec::new());
    for s in 0..200 {
        let truth = crowded_scene(&mut rng);
        let d = rig.step(&truth, 1_000_000_000);
        for (seen, real) in [(&d.ours, &truth.ours), (&d.theirs, &truth.theirs)] {
            for id in 0..MAX_TEAM_SIZE {
                assert_eq!(
                    (seen[id].valid, seen[id].frames_unseen),
                    (1, 0),
                    "scene {s} robot {id}"
                );
                pos.push(
                    ((seen[id].x_mm - real[id].x_mm) as f64)
                        .hypot((seen[id].y_mm - real[id].y_mm) as f64),
                );
                head.push(
                    angle_error(seen[id].heading_rad, real[id].heading_rad).to_degrees() as f64,
                );
            }
        }
        assert_eq!(d.ball.valid, 1, "scene {s} ball");
        ball.push(
            ((d.ball.x_mm - truth.ball.x_mm) as f64).hypot((d.ball.y_mm - truth.ball.y_mm) as f64),
        );
    }
    eprintln!(
        "crowded: robot position error [mm]: {}",
        summary(&mut pos.clone())
    );
    eprintln!(
        "crowded: robot heading error [deg]: {}",
        summary(&mut head.clone())
    );
    eprintln!(
        "crowded: ball position error [mm]: {}",
        summary(&mut ball.clone())
    );
    assert!(percentile(&mut pos, 99.0) <= 10.0);
    assert!(percentile(&mut head, 99.0) <= 5.0);
    assert!(percentile(&mut ball, 99.0) <= 10.0);
}
