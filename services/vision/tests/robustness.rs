//! Bad input never panics: garbage pixels, wrong sizes and formats, short buffers; and a
//! padded stride gives the same detections.

mod common;

use common::*;
use field_sim::rng::Rng;
use shared_types::{FrameHeader, PIXEL_FORMAT_RGB8};
use vision::{FrameStatus, Vision, VisionConfig};

fn garbage(rng: &mut Rng, len: usize) -> Vec<u8> {
    (0..len).map(|_| rng.next_u64() as u8).collect()
}

#[test]
fn garbage_before_calibration_does_not_calibrate_or_panic() {
    let mut rng = Rng::new(1);
    let mut vision = Vision::new(VisionConfig::default()).unwrap();
    let header = FrameHeader {
        frame_no: 1,
        capture_ns: 1,
        publish_ns: 0,
        width: 640,
        height: 480,
        stride_bytes: 1920,
        format: PIXEL_FORMAT_RGB8,
    };
    for k in 0..40u64 {
        let frame = match k % 4 {
            0 => garbage(&mut rng, 640 * 480 * 3),
            1 => vec![255u8; 640 * 480 * 3],
            2 => vec![0u8; 640 * 480 * 3],
            // Sparse white specks on black: many dot-like blobs, no consistent pattern.
            _ => {
                let mut f = vec![0u8; 640 * 480 * 3];
                for _ in 0..200 {
                    let i = (rng.next_u64() % (640 * 480)) as usize * 3;
                    f[i..i + 3].fill(230);
                }
                f
            }
        };
        let h = FrameHeader {
            frame_no: k + 1,
            capture_ns: (k + 1) * 16_000_000,
            ..header
        };
        let d = vision.process(&h, &frame);
        assert_eq!(d.calibrated, 0);
        assert_eq!(d.stamp.frame_no, k + 1);
    }
    assert!(!vision.is_calibrated());
}

#[test]
fn bad_frames_after_calibration_coast_and_never_panic() {
    let mut rng = Rng::new(2);
    let mut rig = Rig::new(3);
    rig.calibrate(&mut rng, 300);
    let truth = random_scene(&mut rng, &rig.camera.config().geometry);
    let good = rig.step(&truth, PERIOD_NS);
    assert_eq!(good.ours[0].valid, 1);

    let header = rig.header();
    let full = rig.frame.clone();
    let cases: Vec<(FrameHeader, Vec<u8>, FrameStatus)> = vec![
        (
            FrameHeader {
                width: 320,
                ..header
            },
            full.clone(),
            FrameStatus::WrongSize,
        ),
        (
            FrameHeader {
                height: 0,
                ..header
            },
            full.clone(),
            FrameStatus::WrongSize,
        ),
        (
            FrameHeader {
                stride_bytes: 100,
                ..header
            },
            full.clone(),
            FrameStatus::WrongSize,
        ),
        (
            FrameHeader {
                format: 99,
                ..header
            },
            full.clone(),
            FrameStatus::WrongFormat,
        ),
        (header, full[..1000].to_vec(), FrameStatus::ShortBuffer),
        (header, Vec::new(), FrameStatus::ShortBuffer),
        (
            FrameHeader {
                stride_bytes: u32::MAX,
                ..header
            },
            full.clone(),
            FrameStatus::ShortBuffer,
        ),
    ];
    for (k, (h, pixels, status)) in cases.into_iter().enumerate() {
        let d = rig.vision.process(&h, &pixels);
        assert_eq!(rig.vision.last_status(), status, "case {k}");
        assert_eq!(d.calibrated, 1);
        // Nothing seen: tracks are predicted and count the frame as unseen, then drop.
        let unseen = (k + 1) as u8;
        let want = if unseen <= rig.vision.config().max_frames_unseen {
            (1, unseen)
        } else {
            (0, 0)
        };
        assert_eq!((d.ours[0].valid, d.ours[0].frames_unseen), want, "case {k}");
    }

    // Garbage pixels of the right size: processed or rejected as cluttered, no panic.
    for k in 0..5 {
        rig.frame_no += 1;
        rig.capture_ns += PERIOD_NS;
        let pixels = garbage(&mut rng, rig.frame.len());
        let d = rig.vision.process(&rig.header(), &pixels);
        assert!(
            matches!(
                rig.vision.last_status(),
                FrameStatus::Processed | FrameStatus::TooCluttered
            ),
            "garbage {k}"
        );
        assert_eq!(d.stamp.frame_no, rig.frame_no);
    }
    let s = rig.vision.stats();
    eprintln!("stats after bad frames: {s:?}");
    assert_eq!(s.rejected_frames, 7);

    // And it recovers on the next good frame.
    let d = rig.step(&truth, PERIOD_NS);
    for id in 0..5 {
        let e =
            (d.ours[id].x_mm - truth.ours[id].x_mm).hypot(d.ours[id].y_mm - truth.ours[id].y_mm);
        assert!(
            d.ours[id].valid == 1 && d.ours[id].frames_unseen == 0 && e < 3.0,
            "robot {id}: {e}"
        );
    }
}

#[test]
fn padded_rows_give_the_same_detections() {
    let mut rng = Rng::new(4);
    let mut rig = Rig::new(8);
    rig.calibrate(&mut rng, 300);
    let truth = random_scene(&mut rng, &rig.camera.config().geometry);
    let plain = rig.step(&truth, 1_000_000_000);
    let header = rig.header();
    let stride = 640 * 3 + 64;
    let mut padded = vec![0xAAu8; stride * 480];
    for row in 0..480 {
        padded[row * stride..row * stride + 1920]
            .copy_from_slice(&rig.frame[row * 1920..(row + 1) * 1920]);
    }
    let mut other = Vision::new(VisionConfig::default()).unwrap();
    // Calibrate a second vision on the same frames would take time; instead process the
    // padded frame with the first one after a gap, so its tracks restart from this frame.
    let h = FrameHeader {
        frame_no: header.frame_no + 1,
        capture_ns: header.capture_ns + 1_000_000_000,
        stride_bytes: stride as u32,
        ..header
    };
    let d = rig.vision.process(&h, &padded);
    assert_eq!(rig.vision.last_status(), FrameStatus::Processed);
    assert_eq!(d.ours, plain.ours);
    assert_eq!(d.theirs, plain.theirs);
    assert_eq!(d.ball, plain.ball);
    // An uncalibrated vision reports nothing valid.
    let d = other.process(&h, &padded);
    assert_eq!(d.calibrated, 0);
    assert!(d.ours.iter().all(|r| r.valid == 0) && d.ball.valid == 0);
}

#[test]
fn rejects_bad_configs() {
    for c in [
        VisionConfig {
            width: 0,
            ..Default::default()
        },
        VisionConfig {
            team_size: 0,
            ..Default::default()
        },
        VisionConfig {
            team_size: 6,
            ..Default::default()
        },
        VisionConfig {
            calibration_frames: 0,
            ..Default::default()
        },
        VisionConfig {
            full_search_every: 0,
            ..Default::default()
        },
    ] {
        assert!(Vision::new(c).is_err(), "{c:?}");
    }
}
