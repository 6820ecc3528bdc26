//! Physics behaviours: rolling, bounces, contacts, limits, rate independence.

use field_sim::physics::{BallState, Physics, PhysicsParams, Team, ROBOT_COUNT};
use field_sim::rng::Rng;
use shared_types::{
    FieldGeometry, BALL_RADIUS_MM, MAX_TEAM_SIZE, MAX_WHEEL_SPEED_MM_S, ROBOT_SIZE_MM,
};

const DT: f64 = 0.001;
const ZERO: [[f32; 2]; MAX_TEAM_SIZE] = [[0.0; 2]; MAX_TEAM_SIZE];
const G: FieldGeometry = FieldGeometry::FIVE_A_SIDE;

fn physics() -> Physics {
    Physics::new(G, PhysicsParams::default(), 5, &mut Rng::new(1))
}

fn ball(x: f64, y: f64, vx: f64, vy: f64) -> BallState {
    BallState {
        x_mm: x,
        y_mm: y,
        vx_mm_s: vx,
        vy_mm_s: vy,
    }
}

fn speed(b: &BallState) -> f64 {
    b.vx_mm_s.hypot(b.vy_mm_s)
}

/// Runs `steps` steps with no robot driving; checks the ball's speed never rises and
/// returns the ball after each step.
fn roll_and_check_no_speedup(p: &mut Physics, steps: usize) -> Vec<BallState> {
    let mut out = Vec::with_capacity(steps);
    let mut last = speed(p.ball());
    for i in 0..steps {
        p.step(DT, &ZERO, &ZERO);
        let s = speed(p.ball());
        assert!(s <= last + 1e-9, "step {i}: speed rose from {last} to {s}");
        last = s;
        out.push(*p.ball());
    }
    out
}

/// The robot's four corners.
fn corners(x: f64, y: f64, h: f64) -> [(f64, f64); 4] {
    let (s, c) = h.sin_cos();
    let e = ROBOT_SIZE_MM as f64 / 2.0;
    let mut out = [(0.0, 0.0); 4];
    for (k, (sx, sy)) in [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)]
        .into_iter()
        .enumerate()
    {
        out[k] = (x + e * (sx * c - sy * s), y + e * (sx * s + sy * c));
    }
    out
}

/// Whether a point is inside the field outline (goals included) with `tol` slack.
fn inside_field(x: f64, y: f64, tol: f64) -> bool {
    let hl = G.half_length_mm() as f64;
    let hw = G.half_width_mm() as f64;
    let gw = G.goal_width_mm as f64 / 2.0;
    let d = G.goal_depth_mm as f64;
    let c = G.corner_mm as f64;
    let xmax = if y.abs() <= gw + tol { hl + d } else { hl };
    y.abs() <= hw + tol
        && x.abs() <= xmax + tol
        && (x.abs() > hl || x.abs() + y.abs() <= hl + hw - c + tol * std::f64::consts::SQRT_2)
}

#[test]
fn rolling_ball_decelerates_monotonically_and_stops() {
    let mut p = physics();
    p.set_ball(ball(-800.0, 0.0, 1000.0, 0.0));
    let trace = roll_and_check_no_speedup(&mut p, 4000);
    let stop = trace
        .iter()
        .position(|b| speed(b) == 0.0)
        .expect("the ball stops");
    // From 1 m/s with 0.3 m/s² + 0.1/s: stops after ln(4/3)/0.1 ≈ 2.88 s, ≈ 1.37 m.
    assert!((2850..=2900).contains(&stop), "stopped after {stop} ms");
    let travelled = trace[stop].x_mm + 800.0;
    assert!((travelled - 1369.4).abs() < 5.0, "travelled {travelled}");
    assert!(trace[stop..].iter().all(|b| *b == trace[stop]));
    assert!(trace.iter().all(|b| b.y_mm == 0.0));
}

#[test]
fn ball_bouncing_off_walls_leaves_no_faster() {
    let hl = G.half_length_mm() as f64;
    let hw = G.half_width_mm() as f64;
    let cases = [
        ("side wall, square", ball(0.0, 600.0, 0.0, 1500.0)),
        ("side wall, oblique", ball(-200.0, 600.0, 900.0, 1200.0)),
        (
            "end wall beside the goal",
            ball(-900.0, 500.0, -1500.0, 0.0),
        ),
        (
            "corner triangle",
            ball(hl - 300.0, hw - 300.0, 1200.0, 1200.0),
        ),
        ("goal post", ball(hl - 400.0, 200.0, 1500.0, 0.0)),
        ("back of the goal", ball(hl + 40.0, 0.0, 800.0, 300.0)),
    ];
    for (name, b0) in cases {
        let mut p = physics();
        p.set_ball(b0);
        let trace = roll_and_check_no_speedup(&mut p, 3000);
        // It did bounce: some velocity component reversed.
        let reversed = trace
            .iter()
            .any(|b| b.vx_mm_s * b0.vx_mm_s < 0.0 || b.vy_mm_s * b0.vy_mm_s < 0.0);
        assert!(reversed, "{name}: no bounce");
        for b in &trace {
            assert!(
                inside_field(b.x_mm, b.y_mm, -BALL_RADIUS_MM as f64 + 0.01),
                "{name}: ball at {b:?} is in a wall"
            );
        }
    }
}

#[test]
fn side_wall_restitution_is_applied() {
    let mut p = physics();
    p.set_ball(ball(0.0, 700.0, 0.0, 1000.0));
    let mut before = 0.0;
    let mut after = None;
    for _ in 0..1000 {
        let vy = p.ball().vy_mm_s;
        p.step(DT, &ZERO, &ZERO);
        if vy > 0.0 && p.ball().vy_mm_s < 0.0 {
            before = vy;
            after = Some(-p.ball().vy_mm_s);
            break;
        }
    }
    let after = after.expect("bounced");
    assert!((after / before - 0.6).abs() < 0.01, "{before} -> {after}");
}

#[test]
fn ball_hitting_a_stationary_robot_leaves_no_faster() {
    for heading in [0.0, 0.3, std::f64::consts::FRAC_PI_4, 2.0] {
        for offset in [0.0, 20.0, 45.0, 60.0] {
            let mut p = physics();
            p.place_robot(Team::Us, 0, 0.0, 0.0, heading);
            p.set_ball(ball(-400.0, offset, 1500.0, 0.0));
            let trace = roll_and_check_no_speedup(&mut p, 2000);
            let r = p.robot(Team::Us, 0);
            assert_eq!((r.x_mm, r.y_mm, r.heading_rad), (0.0, 0.0, heading));
            if offset < 40.0 {
                assert!(
                    trace
                        .iter()
                        .any(|b| b.vx_mm_s < 0.0 || b.vy_mm_s.abs() > 1.0),
                    "heading {heading}, offset {offset}: the ball went through"
                );
            }
        }
    }
}

#[test]
fn wheel_speeds_never_exceed_the_limit() {
    let mut p = physics();
    let big = 10.0 * MAX_WHEEL_SPEED_MM_S;
    let ours = [
        [big, big],
        [-big, big],
        [f32::NAN, f32::NAN],
        [f32::INFINITY, f32::NEG_INFINITY],
        [f32::NAN, big],
    ];
    let theirs = [[big, -big]; MAX_TEAM_SIZE];
    for (i, team) in [
        (0, Team::Us),
        (1, Team::Us),
        (2, Team::Us),
        (3, Team::Us),
        (4, Team::Us),
    ]
    .into_iter()
    .chain((0..5).map(|i| (i, Team::Them)))
    {
        let x = if team == Team::Us { -500.0 } else { 500.0 };
        p.place_robot(team, i, x, -600.0 + 300.0 * i as f64, 0.0);
    }
    let max = MAX_WHEEL_SPEED_MM_S as f64;
    for _ in 0..3000 {
        p.step(DT, &ours, &theirs);
        for r in p.robots() {
            for w in r.wheel_mm_s.iter().chain(r.wheel_ref_mm_s.iter()) {
                assert!(w.is_finite() && w.abs() <= max, "{r:?}");
            }
            assert!(r.x_mm.is_finite() && r.y_mm.is_finite() && r.heading_rad.is_finite());
        }
    }
    // NaN is treated as 0: robot 2 never moved.
    let r = p.robot(Team::Us, 2);
    assert_eq!(r.wheel_mm_s, [0.0, 0.0]);
    assert_eq!(r.wheel_ref_mm_s, [0.0, 0.0]);
    assert_eq!((r.x_mm, r.y_mm), (-500.0, 0.0));
    let w = p.robot(Team::Us, 0).wheel_mm_s;
    assert!(w.iter().all(|w| (w - max).abs() < 1e-6), "{w:?}");
}

#[test]
fn motor_lag_reaches_63_percent_after_one_time_constant() {
    for dt in [0.001, 0.002] {
        let mut p = physics();
        let tau = p.params().motor_time_constant_s as f64;
        let mut ours = ZERO;
        ours[0] = [1000.0, 1000.0];
        let steps = (tau / dt).round() as usize;
        for _ in 0..steps {
            p.step(dt, &ours, &ZERO);
        }
        let w = p.robot(Team::Us, 0).wheel_mm_s;
        assert!((w[0] - 632.1).abs() < 1.0, "dt {dt}: {w:?}");
        assert_eq!(w[0], w[1]);
    }
}

fn kinetic(p: &Physics) -> f64 {
    p.robots()
        .iter()
        .enumerate()
        .filter(|(k, _)| p.is_active_slot(*k))
        .map(|(_, r)| r.vx_mm_s * r.vx_mm_s + r.vy_mm_s * r.vy_mm_s)
        .sum()
}

#[test]
fn robots_colliding_head_on_gain_no_kinetic_energy() {
    for (a, b) in [(1000.0f32, 1000.0f32), (1200.0, 300.0), (800.0, 0.0)] {
        let mut p = Physics::new(G, PhysicsParams::default(), 2, &mut Rng::new(3));
        p.place_robot(Team::Us, 0, -300.0, 0.0, 0.0);
        p.place_robot(Team::Them, 0, 300.0, 3.0, std::f64::consts::PI);
        p.set_ball(ball(0.0, 500.0, 0.0, 0.0));
        let mut ours = ZERO;
        let mut theirs = ZERO;
        ours[0] = [a, a];
        theirs[0] = [b, b];
        let mut max_free = 0.0f64;
        let mut touched = None;
        for step in 0..1500 {
            p.step(DT, &ours, &theirs);
            let ra = p.robot(Team::Us, 0);
            let rb = p.robot(Team::Them, 0);
            let gap = rb.x_mm - ra.x_mm;
            assert!(
                gap > ROBOT_SIZE_MM as f64 - 0.5,
                "robots overlap: gap {gap}"
            );
            let ke = kinetic(&p);
            // Never more than the wheels give; once in contact, clearly less than before.
            let free = ra.wheel_mm_s[0].powi(2) + rb.wheel_mm_s[0].powi(2);
            assert!(ke <= free + 1e-6, "({a}, {b}) step {step}: {ke} > {free}");
            match touched {
                None if gap > ROBOT_SIZE_MM as f64 + 0.01 => max_free = max_free.max(ke),
                None => touched = Some(step),
                Some(t) if step > t + 50 => {
                    assert!(ke < 0.6 * max_free, "({a}, {b}): {ke} vs {max_free} before");
                }
                Some(_) => {}
            }
        }
        assert!(touched.is_some());
    }
}

#[test]
fn a_robot_pushes_the_ball_along() {
    let mut p = physics();
    p.place_robot(Team::Us, 0, -300.0, 0.0, 0.0);
    p.set_ball(ball(
        -300.0 + 37.5 + BALL_RADIUS_MM as f64 + 1.0,
        0.0,
        0.0,
        0.0,
    ));
    let mut ours = ZERO;
    ours[0] = [600.0, 600.0];
    let mut top = 0.0f64;
    for _ in 0..1000 {
        p.step(DT, &ours, &ZERO);
        top = top.max(speed(p.ball()));
        let r = p.robot(Team::Us, 0);
        assert!(p.ball().x_mm > r.x_mm, "ball stays ahead");
    }
    let b = p.ball();
    assert!(b.x_mm > 100.0, "ball pushed to {b:?}");
    assert!(b.y_mm.abs() < 5.0);
    // A face moving at 600 mm/s gives the ball at most (1 + e) · 600.
    assert!(top <= 1.5 * 600.0 + 1.0, "top ball speed {top}");
    assert!(top > 600.0);
}

#[test]
fn a_turning_robot_kicks_with_its_contact_point_speed() {
    let mut p = physics();
    p.place_robot(Team::Us, 0, 0.0, 0.0, 0.0);
    // Ball right beside the robot's front-left corner: spinning in place sweeps it.
    p.set_ball(ball(20.0, 37.5 + BALL_RADIUS_MM as f64 + 2.0, 0.0, 0.0));
    let mut ours = ZERO;
    ours[0] = [-1200.0, 1200.0];
    let mut top = 0.0f64;
    for _ in 0..500 {
        p.step(DT, &ours, &ZERO);
        top = top.max(speed(p.ball()));
    }
    // ω ≤ 2400/68 rad/s at ≤ 53 mm from the centre: contact speed ≤ 1.87 m/s.
    let bound = 1.5 * 2400.0 / 68.0 * (37.5 * std::f64::consts::SQRT_2) + 1.0;
    assert!(top > 100.0, "the ball was hit: {top}");
    assert!(top <= bound, "{top} > {bound}");
}

#[test]
fn stopping_distance_is_the_same_at_500_and_1000_hz() {
    let run = |dt: f64| {
        let mut p = physics();
        p.set_ball(ball(-900.0, 300.0, 1200.0, 0.0));
        let steps = (5.0 / dt) as usize;
        for _ in 0..steps {
            p.step(dt, &ZERO, &ZERO);
        }
        assert_eq!(speed(p.ball()), 0.0);
        p.ball().x_mm + 900.0
    };
    let fast = run(0.001);
    let slow = run(0.002);
    assert!((fast - slow).abs() / fast < 0.01, "{fast} vs {slow}");
    // The same at an irregular step (split into sub-steps).
    let odd = run(0.0037);
    assert!((fast - odd).abs() / fast < 0.02, "{fast} vs {odd}");
}

#[test]
fn bodies_stay_in_the_field_and_robots_do_not_overlap_under_random_driving() {
    let mut p = physics();
    let mut rng = Rng::new(11);
    for (k, team) in [Team::Us, Team::Them].into_iter().enumerate() {
        for i in 0..5 {
            let x = -800.0 + 400.0 * i as f64 + rng.range_f32(-50.0, 50.0) as f64;
            let y = -400.0 + 800.0 * k as f64 + rng.range_f32(-50.0, 50.0) as f64;
            p.place_robot(team, i, x, y, rng.range_f32(-3.0, 3.0) as f64);
        }
    }
    p.resolve_overlaps();
    p.set_ball(ball(0.0, 0.0, 2000.0, 700.0));
    let mut ours = ZERO;
    let mut theirs = ZERO;
    let max = MAX_WHEEL_SPEED_MM_S;
    for step in 0..30_000 {
        if step % 400 == 0 {
            for r in ours.iter_mut().chain(theirs.iter_mut()) {
                *r = [rng.range_f32(-max, max), rng.range_f32(-max, max)];
            }
        }
        p.step(DT, &ours, &theirs);
        let b = p.ball();
        assert!(
            inside_field(b.x_mm, b.y_mm, -BALL_RADIUS_MM as f64 + 0.5),
            "step {step}: ball {b:?}"
        );
        assert!(speed(b) <= p.params().max_ball_speed_mm_s as f64);
        for k in 0..ROBOT_COUNT {
            let r = p.robots()[k];
            for (x, y) in corners(r.x_mm, r.y_mm, r.heading_rad) {
                assert!(
                    inside_field(x, y, 1.0),
                    "step {step}: robot {k} corner ({x}, {y})"
                );
            }
            for j in (k + 1)..ROBOT_COUNT {
                let o = p.robots()[j];
                let d = (r.x_mm - o.x_mm).hypot(r.y_mm - o.y_mm);
                assert!(
                    d > ROBOT_SIZE_MM as f64 - 2.0,
                    "step {step}: {k} and {j} at {d}"
                );
            }
        }
    }
}

#[test]
fn bad_steps_do_nothing() {
    let mut p = physics();
    p.set_ball(ball(0.0, 0.0, 500.0, 0.0));
    let before = *p.ball();
    let mut ours = ZERO;
    ours[0] = [500.0, 500.0];
    for dt in [0.0, -0.001, f64::NAN, f64::INFINITY] {
        p.step(dt, &ours, &ZERO);
    }
    assert_eq!(*p.ball(), before);
    p.set_ball(ball(f64::NAN, 1e9, f64::INFINITY, 0.0));
    let b = p.ball();
    assert!(inside_field(b.x_mm, b.y_mm, 0.0) && b.vx_mm_s == 0.0);
}

#[test]
fn a_ball_pinned_against_a_wall_or_a_robot_gains_no_speed() {
    let hw = G.half_width_mm() as f64;
    // Against the side wall, then between two robots driving at each other.
    for between_robots in [false, true] {
        let mut p = physics();
        let mut ours = ZERO;
        let mut theirs = ZERO;
        if between_robots {
            p.place_robot(Team::Us, 0, -200.0, 300.0, 0.0);
            p.place_robot(Team::Them, 0, 200.0, 300.0, std::f64::consts::PI);
            p.set_ball(ball(0.0, 300.0, 0.0, 0.0));
            ours[0] = [1000.0, 1000.0];
            theirs[0] = [1000.0, 1000.0];
        } else {
            p.place_robot(Team::Us, 0, 0.0, hw - 300.0, std::f64::consts::FRAC_PI_2);
            p.set_ball(ball(0.0, hw - 200.0, 0.0, 0.0));
            ours[0] = [1000.0, 1000.0];
        }
        let mut top = 0.0f64;
        for step in 0..2000 {
            if step == 1000 {
                // Back off: the ball must stay where it was squeezed.
                ours[0] = [-1000.0, -1000.0];
                theirs[0] = [-1000.0, -1000.0];
            }
            p.step(DT, &ours, &theirs);
            let b = *p.ball();
            top = top.max(speed(&b));
            assert!(inside_field(b.x_mm, b.y_mm, -BALL_RADIUS_MM as f64 + 0.01));
        }
        // A ball bouncing in a closing gap may reach (1 + e_r)/(1 − e_r·e_w) of the closing
        // speed (energy from the driven robot); never more.
        assert!(
            top <= 1.5 / (1.0 - 0.5 * 0.6) * 1000.0 + 1.0,
            "pinned ball reached {top}"
        );
        assert!(speed(p.ball()) < 200.0, "ball left at {:?}", p.ball());
    }
}
