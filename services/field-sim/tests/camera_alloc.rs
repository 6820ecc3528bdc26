//! Rendering a frame never allocates and never panics, whatever ground truth holds
//! (counted on the rendering thread only: the harness's threads allocate when they like).

use field_sim::camera::{Camera, CameraConfig};
use field_sim::rng::Rng;
use shared_types::{GroundTruth, TruthRobot, MAX_TEAM_SIZE};

#[global_allocator]
static ALLOC: test_support::ThreadCounting = test_support::ThreadCounting;

/// A scene of arbitrary bit patterns: NaN, infinities, huge and tiny values, any team size.
fn garbage(rng: &mut Rng) -> GroundTruth {
    let mut f = || f32::from_bits(rng.next_u64() as u32);
    let mut t = GroundTruth {
        team_size: 0,
        ..Default::default()
    };
    t.ball.x_mm = f();
    t.ball.y_mm = f();
    for r in t.ours.iter_mut().chain(t.theirs.iter_mut()) {
        *r = TruthRobot {
            x_mm: f(),
            y_mm: f(),
            heading_rad: f(),
            ..Default::default()
        };
    }
    t.team_size = (rng.next_u64() % 256) as u8;
    t
}

/// A scene on and around the field: robots at the image's edges and corners, half outside,
/// overlapping each other, at any heading.
fn plausible(rng: &mut Rng) -> GroundTruth {
    let mut t = GroundTruth {
        team_size: MAX_TEAM_SIZE as u8,
        ..Default::default()
    };
    t.ball.x_mm = rng.range_f32(-1400.0, 1400.0);
    t.ball.y_mm = rng.range_f32(-1100.0, 1100.0);
    for r in t.ours.iter_mut().chain(t.theirs.iter_mut()) {
        *r = TruthRobot {
            x_mm: rng.range_f32(-1400.0, 1400.0),
            y_mm: rng.range_f32(-1100.0, 1100.0),
            heading_rad: rng.range_f32(-40.0, 40.0),
            ..Default::default()
        };
    }
    t
}

#[test]
fn render_never_allocates_or_panics_on_any_ground_truth() {
    let mut cam = Camera::new(CameraConfig::default()).unwrap();
    let mut out = vec![0u8; cam.frame_bytes()];
    let mut rng = Rng::new(14);
    // The counter counts.
    let probe = test_support::this_thread().allocs;
    drop(std::hint::black_box(vec![1u8; 16]));
    assert!(test_support::this_thread().allocs > probe);

    let before = test_support::this_thread().allocs;
    for k in 0..400 {
        let truth = if k % 2 == 0 {
            garbage(&mut rng)
        } else {
            plausible(&mut rng)
        };
        cam.render(&truth, &mut out).unwrap();
    }
    // A buffer too small is an error, not a panic (and allocates nothing either).
    let short = out.len() - 1;
    assert!(cam
        .render(&GroundTruth::default(), &mut out[..short])
        .is_err());
    let allocs = test_support::this_thread().allocs - before;
    assert_eq!(allocs, 0, "render allocated {allocs} times");
    assert_eq!(cam.frames_rendered(), 400);
}
