//! Tracking of moving objects at 60 Hz: velocity, turn rate, coasting when unseen.

mod common;

use common::*;
use field_sim::rng::Rng;

#[test]
fn tracks_velocity_and_coasts_when_unseen() {
    let mut rig = Rig::new(11);
    rig.calibrate(&mut Rng::new(3), 300);
    let dt = PERIOD_NS as f32 * 1e-9;
    let (mut pos, mut vel, mut omega, mut ball_v) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let frames = 90;
    for k in 0..frames {
        let t = k as f32 * dt;
        let truth = moving_scene(t);
        let d = rig.step(&truth, PERIOD_NS);
        if k < 20 {
            continue; // filters converge
        }
        for id in 0..5 {
            let (o, r) = (&d.ours[id], &truth.ours[id]);
            assert_eq!((o.valid, o.frames_unseen), (1, 0));
            pos.push(((o.x_mm - r.x_mm) as f64).hypot((o.y_mm - r.y_mm) as f64));
            let w = 4.0 * if id % 2 == 0 { 1.0 } else { -1.0 };
            let a = w * t + id as f32;
            let (vx, vy) = (-150.0 * w * a.sin(), 150.0 * w * a.cos());
            vel.push(((o.vx_mm_s - vx) as f64).hypot((o.vy_mm_s - vy) as f64));
            omega.push((o.omega_rad_s - w).abs() as f64);
            let th = &d.theirs[id];
            vel.push(((th.vx_mm_s - 800.0) as f64).hypot(th.vy_mm_s as f64));
        }
        ball_v.push(((d.ball.vx_mm_s + 1000.0) as f64).hypot(d.ball.vy_mm_s as f64));
    }
    eprintln!(
        "tracked position error [mm] (circling robots): {}",
        summary(&mut pos.clone())
    );
    eprintln!(
        "tracked velocity error [mm/s] (robots): {}",
        summary(&mut vel.clone())
    );
    eprintln!(
        "tracked turn-rate error [rad/s]: {}",
        summary(&mut omega.clone())
    );
    eprintln!(
        "tracked ball velocity error [mm/s]: {}",
        summary(&mut ball_v.clone())
    );
    assert!(percentile(&mut pos, 99.0) < 3.0);
    assert!(percentile(&mut vel, 99.0) < 120.0);
    assert!(percentile(&mut omega, 99.0) < 1.0);
    assert!(percentile(&mut ball_v, 99.0) < 120.0);

    // Robot ours[2] and the ball leave the view (not drawn): predicted for a few frames,
    // then invalid.
    let max_unseen = rig.vision.config().max_frames_unseen;
    for k in 0..(max_unseen as usize + 2) {
        let t = (frames + k) as f32 * dt;
        let mut truth = moving_scene(t);
        truth.ours[2].x_mm = f32::NAN;
        truth.ball.x_mm = f32::NAN;
        let d = rig.step(&truth, PERIOD_NS);
        let unseen = k as u8 + 1;
        if unseen <= max_unseen {
            assert_eq!((d.ours[2].valid, d.ours[2].frames_unseen), (1, unseen));
            assert_eq!((d.ball.valid, d.ball.frames_unseen), (1, unseen));
        } else {
            assert_eq!(d.ours[2].valid, 0);
            assert_eq!(d.ball.valid, 0);
        }
        assert_eq!((d.ours[1].valid, d.ours[1].frames_unseen), (1, 0));
    }
}
