//! The boundary polygon and the geometry helpers (the model's behaviour is tested in
//! `tests/physics.rs`).

use super::*;

fn field() -> Physics {
    Physics::new(
        FieldGeometry::FIVE_A_SIDE,
        PhysicsParams::default(),
        5,
        &mut Rng::new(1),
    )
}

#[test]
fn boundary_has_four_posts() {
    let p = field();
    let posts: Vec<V2> = p
        .vertices
        .iter()
        .zip(p.reflex.iter())
        .filter(|(_, r)| **r)
        .map(|(v, _)| *v)
        .collect();
    assert_eq!(posts.len(), 4);
    for v in posts {
        assert_eq!(v.x.abs(), 1100.0);
        assert_eq!(v.y.abs(), 200.0);
    }
}

#[test]
fn inward_normals_point_at_the_centre_side() {
    let p = field();
    for w in &p.walls {
        let mid = w.a + w.dir * (0.5 * w.len);
        let probe = mid + w.n * 1.0;
        // A probe just inside every wall is inside the outline.
        let q = p.clamp_inside(probe, 0.0);
        assert!((q - probe).norm2() < 1e-9, "{probe:?} -> {q:?}");
    }
}

#[test]
fn wrap_angle_range() {
    for a in [-10.0, -PI, -1.0, 0.0, 1.0, PI, 7.0, f64::NAN] {
        let w = wrap_angle(a);
        assert!(w > -PI - 1e-12 && w <= PI + 1e-12, "{a} -> {w}");
    }
}

#[test]
fn disc_inside_square_leaves_through_nearest_face() {
    let (ax, ay) = body_axes(0.0);
    let (n, depth, _) = box_disc_contact(V2::ZERO, ax, ay, V2::new(30.0, 5.0), BALL_R).unwrap();
    assert!((n.x - 1.0).abs() < 1e-12 && n.y.abs() < 1e-12);
    assert!((depth - (7.5 + BALL_R)).abs() < 1e-9);
}

#[test]
fn turned_axes_stay_the_headings() {
    // Spinning at the top turn rate, and slower, for a minute of 2 ms and 1 ms steps: the
    // axes turned step by step stay the sine and cosine of the heading.
    for (h, om) in [
        (0.002, 2.0 * MAX_WHEEL / WHEEL_BASE),
        (0.001, -3.7),
        (0.002, 0.01),
    ] {
        let (mut heading, mut axes) = (0.3f64, body_axes(0.3));
        let mut worst: f64 = 0.0;
        for _ in 0..(60.0 / h) as usize {
            heading = wrap_angle(heading + om * h);
            axes = turned(axes.0, heading, om * h);
            let (ax, ay) = body_axes(heading);
            worst = worst.max((axes.0 - ax).norm2().max((axes.1 - ay).norm2()).sqrt());
        }
        assert!(worst < 1e-11, "h {h} om {om}: {worst:e}");
    }
    // The top turn in a 2 ms step is within the series' range.
    const { assert!(2.0 * MAX_WHEEL / WHEEL_BASE * 0.002 <= 0.12) };
    // A longer turn is the heading's own sine and cosine.
    let (ax, ay) = turned(V2::new(1.0, 0.0), 0.5, 0.5);
    assert_eq!((ax, ay), body_axes(0.5));
}
