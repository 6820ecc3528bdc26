//! Calibration from frames alone, under other lenses, lighting, noise and fields, and with
//! calibration marks covered by robots.

mod common;

use common::*;
use field_sim::camera::CameraConfig;
use field_sim::rng::Rng;
use shared_types::{FieldGeometry, GroundTruth, TruthRobot, ROBOT_SIZE_MM};
use vision::VisionConfig;

/// Calibrates, then checks k1, the reprojection against the true camera, and detection of
/// `scenes` random scenes. Returns (k1 error, max reprojection px, robot p99 mm, heading p99°).
fn calibrate_and_measure(
    camera: CameraConfig,
    vision: VisionConfig,
    scenes: usize,
) -> (f64, f64, f64, f64) {
    let mut rng = Rng::new(camera.seed ^ 99);
    let mut rig = Rig::with(camera, vision);
    let frames = rig.calibrate(&mut rng, 400);
    let model = *rig.vision.calibration().unwrap();
    let g = camera.geometry;
    let mut worst: f64 = 0.0;
    let (hl, hw) = (g.half_length_mm() + g.goal_depth_mm, g.half_width_mm());
    for ix in -10..=10 {
        for iy in -10..=10 {
            let (x, y) = (hl * ix as f32 / 10.0, hw * iy as f32 / 10.0);
            let t = rig.camera.world_to_pixel(x, y);
            let e = model.project(x as f64, y as f64);
            worst = worst.max(((t[0] as f64 - e[0]).powi(2) + (t[1] as f64 - e[1]).powi(2)).sqrt());
        }
    }
    let (mut pos, mut head) = (Vec::new(), Vec::new());
    let team = vision.team_size;
    for _ in 0..scenes {
        let truth = random_scene_of(&mut rng, &g, team);
        let d = rig.step(&truth, 1_000_000_000);
        for (seen, real) in [(&d.ours, &truth.ours), (&d.theirs, &truth.theirs)] {
            for id in 0..team {
                assert_eq!(
                    (seen[id].valid, seen[id].frames_unseen),
                    (1, 0),
                    "robot {id} not seen"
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
        assert_eq!(d.ball.valid, 1);
        pos.push(
            ((d.ball.x_mm - truth.ball.x_mm) as f64).hypot((d.ball.y_mm - truth.ball.y_mm) as f64),
        );
    }
    let k1_err = (model.k1 - camera.distortion_k1 as f64).abs();
    let (p99, h99) = (percentile(&mut pos, 99.0), percentile(&mut head, 99.0));
    eprintln!(
        "k1 {:+.3} gradient {:.2} noise {:.1} field {}x{}: calibrated in {frames} frames, k1 {:+.5} \
         (err {k1_err:.5}), max reprojection {worst:.3} px, position p99 {p99:.3} mm, heading p99 {h99:.3} deg",
        camera.distortion_k1, camera.lighting_gradient, camera.noise_sigma, g.length_mm, g.width_mm, model.k1
    );
    (k1_err, worst, p99, h99)
}

#[test]
fn recovers_k1_across_lenses_lighting_and_noise() {
    let cases = [
        (-0.06, 0.35, 2.2, 6.0),
        (0.0, 0.10, -0.8, 3.0),
        (0.025, 0.30, 4.0, 5.0),
        (-0.03, 0.25, 0.6, 4.0),
    ];
    for (i, (k1, gradient, angle, noise)) in cases.into_iter().enumerate() {
        let camera = CameraConfig {
            distortion_k1: k1,
            lighting_gradient: gradient,
            lighting_angle_rad: angle,
            noise_sigma: noise,
            seed: 100 + i as u64,
            ..CameraConfig::default()
        };
        let (k1_err, worst, p99, h99) = calibrate_and_measure(camera, VisionConfig::default(), 40);
        assert!(k1_err < 0.004, "case {i}: k1 error {k1_err}");
        assert!(worst < 0.5, "case {i}: reprojection {worst} px");
        assert!(p99 <= 10.0 && h99 <= 5.0, "case {i}: {p99} mm, {h99} deg");
    }
}

#[test]
fn three_a_side_field() {
    let geometry = FieldGeometry::THREE_A_SIDE;
    let camera = CameraConfig {
        geometry,
        seed: 33,
        ..CameraConfig::default()
    };
    let vision = VisionConfig::new(640, 480, geometry, 3);
    let (k1_err, worst, p99, h99) = calibrate_and_measure(camera, vision, 40);
    assert!(
        k1_err < 0.004 && worst < 0.5,
        "k1 error {k1_err}, reprojection {worst}"
    );
    assert!(p99 <= 10.0 && h99 <= 5.0, "{p99} mm, {h99} deg");
}

#[test]
fn calibrates_on_a_static_scene_with_marks_covered() {
    let g = FieldGeometry::FIVE_A_SIDE;
    let marks = g.calibration_marks_mm();
    let mut truth = GroundTruth {
        team_size: 5,
        ..Default::default()
    };
    let robot = |x: f32, y: f32, h: f32| TruthRobot {
        x_mm: x,
        y_mm: y,
        heading_rad: h,
        ..Default::default()
    };
    // Three marks fully covered, two half covered (a robot edge across the dot), and the
    // ball on the centre spot, for every frame.
    let half = ROBOT_SIZE_MM / 2.0;
    truth.ours[0] = robot(marks[1][0], marks[1][1], 0.3);
    truth.ours[1] = robot(marks[5][0], marks[5][1], 2.0);
    truth.ours[2] = robot(marks[8][0] + half, marks[8][1], 0.0);
    truth.ours[3] = robot(-300.0, 100.0, -1.0);
    truth.ours[4] = robot(-600.0, -300.0, 1.0);
    truth.theirs[0] = robot(marks[10][0], marks[10][1], -2.5);
    truth.theirs[1] = robot(
        marks[12][0],
        marks[12][1] - half,
        std::f32::consts::FRAC_PI_2,
    );
    truth.theirs[2] = robot(400.0, 200.0, 0.5);
    truth.theirs[3] = robot(700.0, -200.0, 3.0);
    truth.theirs[4] = robot(200.0, -500.0, -0.2);
    truth.ball.x_mm = marks[0][0];
    truth.ball.y_mm = marks[0][1];

    let mut rig = Rig::new(5);
    let mut calibrated_after = None;
    for k in 0..200 {
        if rig.step(&truth, PERIOD_NS).calibrated == 1 {
            calibrated_after = Some(k + 1);
            break;
        }
    }
    let frames = calibrated_after.expect("calibrated on a static scene");
    let model = *rig.vision.calibration().unwrap();
    eprintln!(
        "static scene, 5 marks covered: calibrated in {frames} frames with {} marks, k1 {:+.5}, rms {:.3} px",
        model.marks_used, model.k1, model.rms_px
    );
    assert!(
        model.marks_used <= 10,
        "covered marks were used: {}",
        model.marks_used
    );
    assert!((model.k1 + 0.03).abs() < 0.005, "k1 {}", model.k1);
    let d = rig.step(&truth, PERIOD_NS);
    for (seen, real) in [(&d.ours, &truth.ours), (&d.theirs, &truth.theirs)] {
        for id in 0..5 {
            let e = ((seen[id].x_mm - real[id].x_mm) as f64)
                .hypot((seen[id].y_mm - real[id].y_mm) as f64);
            assert!(seen[id].valid == 1 && e < 3.0, "robot {id}: {e} mm");
        }
    }
}
