//! Regions of interest: searching only around the tracks' predictions finds what a full
//! search finds, and an object that is not where its track predicts it (a robot put at its
//! kickoff spot) is found again in the frame that shows it there.

mod common;

use common::*;
use field_sim::physics::Team;
use field_sim::referee::kickoff_pose;
use field_sim::rng::Rng;
use shared_types::{DetectedRobot, TruthRobot, MAX_TEAM_SIZE};
use vision::VisionConfig;

/// The default camera (noise seed 31) and vision searching the whole frame only every
/// `full_search_every` frames, calibrated on the same scenes.
fn rig(full_search_every: u32) -> Rig {
    let mut rig = Rig::with(
        field_sim::camera::CameraConfig {
            seed: 31,
            ..Default::default()
        },
        VisionConfig {
            full_search_every,
            ..Default::default()
        },
    );
    rig.calibrate(&mut Rng::new(6), 300);
    rig
}

fn assert_at(seen: &DetectedRobot, truth: &TruthRobot, what: &str) {
    assert_eq!((seen.valid, seen.frames_unseen), (1, 0), "{what}: {seen:?}");
    let e = ((seen.x_mm - truth.x_mm) as f64).hypot((seen.y_mm - truth.y_mm) as f64);
    let h = angle_error(seen.heading_rad, truth.heading_rad).to_degrees();
    assert!(e < 3.0 && h < 3.0, "{what}: {e:.2} mm, {h:.2} deg off");
}

#[test]
fn regions_and_full_search_give_the_same_detections() {
    let mut full = rig(1);
    let mut roi = rig(30);
    assert_eq!(full.vision.calibration(), roi.vision.calibration());
    let before = roi.vision.stats();
    let frames: u64 = 120;
    for k in 0..frames {
        let truth = moving_scene(k as f32 * PERIOD_NS as f32 * 1e-9);
        let a = full.step(&truth, PERIOD_NS);
        let b = roi.step(&truth, PERIOD_NS);
        assert_eq!(
            full.vision.measurements(),
            roi.vision.measurements(),
            "frame {k}"
        );
        assert_eq!(a, b, "frame {k}");
        assert!(b.ours.iter().chain(&b.theirs).all(|r| r.valid == 1) && b.ball.valid == 1);
    }
    // The regions did the work: every frame but the first (new tracks) and then every
    // 30th (the safety net: frames 0, 30, 60, 90) is searched in regions only, and nothing
    // was missed there.
    let s = roi.vision.stats();
    assert_eq!(s.roi_misses, before.roi_misses, "{s:?}");
    assert_eq!(
        s.roi_frames - before.roi_frames,
        frames - frames.div_ceil(30),
        "{s:?}"
    );
    assert_eq!(full.vision.stats().roi_frames, 0);
}

/// Every frame searched whole, once segmenting every pixel and once coarse first: the same
/// measurements and detections frame by frame, over a match-like sequence and a frame in
/// which every robot is put at its kickoff spot (each object found afresh, nowhere near its
/// track), and the coarse search did every one of those searches.
#[test]
fn a_coarse_full_search_finds_what_segmenting_every_pixel_finds() {
    let plain_rig = || {
        let mut rig = Rig::with(
            field_sim::camera::CameraConfig {
                seed: 31,
                ..Default::default()
            },
            VisionConfig {
                full_search_every: 1,
                coarse_full_search: false,
                ..Default::default()
            },
        );
        rig.calibrate(&mut Rng::new(6), 300);
        rig
    };
    let mut plain = plain_rig();
    let mut coarse = rig(1);
    let before = coarse.vision.stats();
    let g = coarse.camera.config().geometry;
    let frames: u32 = 90;
    for k in 0..frames {
        let mut truth = moving_scene(k as f32 * PERIOD_NS as f32 * 1e-9);
        if k == 45 {
            for (team, robots) in [(Team::Us, &mut truth.ours), (Team::Them, &mut truth.theirs)] {
                for (i, r) in robots.iter_mut().enumerate().take(MAX_TEAM_SIZE) {
                    [r.x_mm, r.y_mm, r.heading_rad] = kickoff_pose(&g, team, i, false);
                }
            }
        }
        let a = plain.step(&truth, PERIOD_NS);
        let b = coarse.step(&truth, PERIOD_NS);
        assert_eq!(
            plain.vision.measurements(),
            coarse.vision.measurements(),
            "frame {k}"
        );
        assert_eq!(a, b, "frame {k}");
        assert!(b.ours.iter().chain(&b.theirs).all(|r| r.valid == 1) && b.ball.valid == 1);
    }
    let s = coarse.vision.stats();
    assert_eq!(
        s.coarse_searches - before.coarse_searches,
        u64::from(frames),
        "{s:?}"
    );
    assert_eq!(plain.vision.stats().coarse_searches, 0);
}

/// Mutation tried: in `Vision::process`, the region result kept when an object is not
/// found in its region (`if self.all_found() || true`): the teleported robots are missing
/// in the frame that shows them at their kickoff spots (found one frame later by the full
/// search a lost track starts), and the test fails on `frames_unseen` 1.
#[test]
fn a_robot_put_at_its_kickoff_spot_is_found_in_the_next_frame() {
    // No periodic full search in this test, and the scan finds nothing outside the
    // regions in this scene: only a miss in a region can start a full search.
    let mut rig = rig(u32::MAX);
    let g = rig.camera.config().geometry;
    let mut k = 0;
    let scene = |k: u32| moving_scene(k as f32 * PERIOD_NS as f32 * 1e-9);
    for _ in 0..40 {
        let d = rig.step(&scene(k), PERIOD_NS);
        k += 1;
        assert!(d.ours.iter().chain(&d.theirs).all(|r| r.frames_unseen == 0));
    }
    let before = rig.vision.stats();
    assert_eq!(before.roi_misses, 0, "{before:?}");
    assert!(before.roi_frames >= 38, "{before:?}");

    // Between two frames the referee puts our robot 0 and their robot 0 on their goal
    // lines (both more than 300 mm from where their tracks predict them).
    let place = |truth: &mut shared_types::GroundTruth| {
        for (team, robot) in [
            (Team::Us, &mut truth.ours[0]),
            (Team::Them, &mut truth.theirs[0]),
        ] {
            let [x, y, heading] = kickoff_pose(&g, team, 0, false);
            *robot = TruthRobot {
                x_mm: x,
                y_mm: y,
                heading_rad: heading,
                ..Default::default()
            };
        }
    };
    for _ in 0..5 {
        let mut truth = scene(k);
        k += 1;
        let jump = |a: &TruthRobot, b: &TruthRobot| (a.x_mm - b.x_mm).hypot(a.y_mm - b.y_mm);
        let moved = [truth.ours[0], truth.theirs[0]];
        place(&mut truth);
        assert!(jump(&moved[0], &truth.ours[0]) > 300.0);
        assert!(jump(&moved[1], &truth.theirs[0]) > 300.0);
        let d = rig.step(&truth, PERIOD_NS);
        assert_at(&d.ours[0], &truth.ours[0], "ours[0]");
        assert_at(&d.theirs[0], &truth.theirs[0], "theirs[0]");
        for id in 1..MAX_TEAM_SIZE {
            assert_at(&d.ours[id], &truth.ours[id], "ours");
            assert_at(&d.theirs[id], &truth.theirs[id], "theirs");
        }
    }
    // One full search, in the frame that showed the jump; regions again after it.
    let after = rig.vision.stats();
    assert_eq!(after.roi_misses - before.roi_misses, 1, "{after:?}");
    assert_eq!(after.full_searches - before.full_searches, 1, "{after:?}");
    assert_eq!(after.roi_frames - before.roi_frames, 4, "{after:?}");
}

/// Mutations tried: `scan_hits_stray` returning false, and the scan sampling only the
/// first half of each band's rows (the stray's rows are never sampled): no scan hit, and
/// the test fails on the first count.
#[test]
fn the_scan_finds_what_no_track_accounts_for_within_one_pass() {
    // No periodic full search: only the scan can start one while every object is found.
    let mut rig = rig(u32::MAX);
    let every = rig.vision.config().scan_every as u64;
    let scene = |k: u64| moving_scene(k as f32 * PERIOD_NS as f32 * 1e-9);
    let mut k = 0;
    for _ in 0..2 * every {
        rig.step(&scene(k), PERIOD_NS);
        k += 1;
    }
    let before = rig.vision.stats();
    assert_eq!(before.scan_hits, 0, "{before:?}");
    assert_eq!(before.roi_misses, 0, "{before:?}");

    // From now on an orange square that no object accounts for (too big to be the ball)
    // sits in the surround at the left edge, within one band of the scan's rows.
    let width = rig.camera.config().width as usize;
    let stray = |frame: &mut [u8]| {
        for row in 200..206 {
            for col in 4..12 {
                frame[(row * width + col) * 3..][..3].copy_from_slice(&shared_types::BALL_RGB);
            }
        }
    };
    for _ in 0..2 * every {
        let d = rig.step_painted(&scene(k), PERIOD_NS, stray);
        k += 1;
        assert!(d.ours.iter().chain(&d.theirs).all(|r| r.valid == 1) && d.ball.valid == 1);
    }
    // Two passes of the scan over the frame: the stray was hit once in each, and each hit
    // made its frame a full search; every other frame was searched in regions only.
    let after = rig.vision.stats();
    assert_eq!(after.scan_hits - before.scan_hits, 2, "{after:?}");
    assert_eq!(after.full_searches - before.full_searches, 2, "{after:?}");
    assert_eq!(
        after.roi_frames - before.roi_frames,
        2 * every - 2,
        "{after:?}"
    );
    assert_eq!(after.roi_misses, 0, "{after:?}");
}
