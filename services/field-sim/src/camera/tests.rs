use super::*;
use shared_types::markings::{
    team_patch_rgb, BALL_RGB, FLOOR_RGB, ID_PATCH_RGB, LINE_RGB, PATCH_OFFSET_MM, PATCH_WIDTH_MM,
    ROBOT_TOP_RGB,
};
use shared_types::{TruthRobot, BALL_RADIUS_MM};

fn small() -> CameraConfig {
    CameraConfig::default()
}

/// No noise, no lighting gradient: every pixel is its colour mix exactly.
fn clean() -> CameraConfig {
    CameraConfig {
        noise_sigma: 0.0,
        lighting_gradient: 0.0,
        ..CameraConfig::default()
    }
}

/// Centroid (pixels) of how much of `colour` each pixel holds, in the box of `half` pixels
/// around `at`: a pixel's chroma projected on the colour's, so that neutral pixels (floor,
/// lines, a robot's black top) weigh nothing and a pixel that mixes the colour with a neutral
/// weighs its share of the colour.
fn centroid(buf: &[u8], colour: [u8; 3], at: [f32; 2], half: i32) -> [f64; 2] {
    let chroma = |c: [f64; 3]| {
        let m = (c[0] + c[1] + c[2]) / 3.0;
        c.map(|v| v - m)
    };
    let want = chroma(colour.map(f64::from));
    let norm: f64 = want.iter().map(|v| v * v).sum();
    let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
    for dv in -half..=half {
        for du in -half..=half {
            let (u, v) = (at[0] as i32 + du, at[1] as i32 + dv);
            let i = (v as usize * 640 + u as usize) * 3;
            let got = chroma([buf[i], buf[i + 1], buf[i + 2]].map(f64::from));
            let dot: f64 = got.iter().zip(&want).map(|(a, b)| a * b).sum();
            let w = (dot / norm).clamp(0.0, 1.0);
            sw += w;
            su += w * (u as f64 + 0.5);
            sv += w * (v as f64 + 0.5);
        }
    }
    [su / sw, sv / sw]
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
fn the_local_map_is_the_lens_near_a_shape() {
    let cam = Camera::new(small()).unwrap();
    let (w, h) = (cam.width as f64, cam.height as f64);
    // The centre, an edge and the corners, where the distortion bends most.
    for &(u0, v0) in &[
        (w / 2.0, h / 2.0),
        (20.3, h / 2.0),
        (15.5, 12.25),
        (w - 14.0, h - 16.5),
    ] {
        let map = cam.lens.local_map(u0, v0);
        let mut worst = 0.0f64;
        for dv in -16..=16 {
            for du in -16..=16 {
                let (du, dv) = (du as f64 + 0.5, dv as f64 + 0.5);
                let exact = cam.lens.pixel_to_world(u0 + du, v0 + dv);
                let near = map.at(du, dv);
                worst = worst.max((exact[0] - near[0]).hypot(exact[1] - near[1]));
            }
        }
        // A fortieth of a pixel of about 4 mm (0.055 mm measured at the corners, where the
        // affine map alone is off by 1.25 mm).
        assert!(worst < 0.1, "at {u0},{v0}: off by {worst} mm");
    }
}

#[test]
fn the_jacobian_is_the_lens_derivative() {
    let cam = Camera::new(small()).unwrap();
    for &(x, y) in &[
        (0.0, 0.0),
        (1000.0, 800.0),
        (-1150.0, -850.0),
        (300.0, -50.0),
    ] {
        let [du, dv] = cam.lens.world_per_pixel(x, y);
        let p = cam.lens.world_to_pixel(x, y);
        // Central differences through the inverse lens, along the columns and along the rows.
        let h = 1e-3;
        let diff =
            |a: [f64; 2], b: [f64; 2]| [(b[0] - a[0]) / (2.0 * h), (b[1] - a[1]) / (2.0 * h)];
        let along_cols = diff(
            cam.lens.pixel_to_world(p[0] - h, p[1]),
            cam.lens.pixel_to_world(p[0] + h, p[1]),
        );
        let along_rows = diff(
            cam.lens.pixel_to_world(p[0], p[1] - h),
            cam.lens.pixel_to_world(p[0], p[1] + h),
        );
        for (step, d) in [(du, along_cols), (dv, along_rows)] {
            assert!(
                (step[0] - d[0]).abs() < 1e-5 && (step[1] - d[1]).abs() < 1e-5,
                "at {x},{y}: {step:?} vs {d:?}"
            );
        }
    }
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
    let mut cam = Camera::new(clean()).unwrap();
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

/// The anti-aliased blobs sit where the lens puts the shapes: the ball's and both patches'
/// centroids within 0.08 px (0.3 mm) of their true image positions, near the middle and near
/// the corners (where the lens bends most), at headings off the pixel grid (measured: 0.05 px
/// at worst, the 1/16 steps of 4×4 supersampling). Guards the map of each shape onto the
/// pixels and the supersampling of edge pixels: drawn with hard edges (every pixel its
/// centre's colour), the ball's centroid was 0.11 px off and this failed.
#[test]
fn blob_centroids_are_sub_pixel_accurate() {
    let mut cam = Camera::new(clean()).unwrap();
    let scale = cam.scale_px_per_mm();
    let mut worst = 0.0f64;
    for (x, y, heading) in [
        (150.0f32, -250.0f32, 0.4f32),
        (-1000.0, 770.0, -2.3),
        (1020.0, -760.0, 1.1),
        (-30.0, 420.0, 2.9),
    ] {
        let mut truth = GroundTruth {
            team_size: 1,
            ..Default::default()
        };
        // The ball well away from the robot, so that neither blob reaches the other's box.
        truth.ball.x_mm = x + if x > 0.0 { -150.0 } else { 150.0 };
        truth.ball.y_mm = y + 0.3;
        truth.ours[0] = TruthRobot {
            x_mm: x,
            y_mm: y,
            heading_rad: heading,
            ..Default::default()
        };
        truth.theirs[0].x_mm = f32::NAN;
        let mut buf = vec![0u8; cam.frame_bytes()];
        cam.render(&truth, &mut buf).unwrap();
        let (s, c) = heading.sin_cos();
        let patch_half = (PATCH_WIDTH_MM * scale) as i32 / 2 + 3;
        let checks = [
            (
                BALL_RGB,
                cam.world_to_pixel(truth.ball.x_mm, truth.ball.y_mm),
                (BALL_RADIUS_MM * scale) as i32 + 3,
            ),
            (
                ID_PATCH_RGB[0],
                cam.world_to_pixel(x + c * PATCH_OFFSET_MM, y + s * PATCH_OFFSET_MM),
                patch_half,
            ),
            (
                team_patch_rgb(true),
                cam.world_to_pixel(x - c * PATCH_OFFSET_MM, y - s * PATCH_OFFSET_MM),
                patch_half,
            ),
        ];
        for (colour, at, half) in checks {
            let got = centroid(&buf, colour, at, half);
            let err = ((got[0] - at[0] as f64).powi(2) + (got[1] - at[1] as f64).powi(2)).sqrt();
            worst = worst.max(err);
            assert!(
                err < 0.08,
                "{colour:?} of the robot at {x},{y}: centroid {got:?}, true {at:?}"
            );
        }
    }
    println!("worst blob centroid error: {worst:.4} px");
}
