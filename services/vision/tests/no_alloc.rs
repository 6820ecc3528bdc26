//! After construction, neither rendering nor processing allocates (full searches, regions of
//! interest, a miss in a region, garbage): counted on this thread by the shared test
//! allocator.

mod common;

use common::*;
use field_sim::rng::Rng;

#[global_allocator]
static ALLOC: test_support::ThreadCounting = test_support::ThreadCounting;

#[test]
fn render_and_process_do_not_allocate() {
    let mut rng = Rng::new(9);
    let mut rig = Rig::new(21);
    let g = rig.camera.config().geometry;
    let scenes: Vec<_> = (0..80).map(|_| random_scene(&mut rng, &g)).collect();
    let garbage: Vec<u8> = (0..rig.frame.len()).map(|_| rng.next_u64() as u8).collect();

    let before = test_support::this_thread();
    // Calibration frames, detection frames, a garbage and a wrong-size frame.
    for (k, scene) in scenes.iter().enumerate() {
        rig.step(
            scene,
            if k % 10 == 0 {
                1_000_000_000
            } else {
                PERIOD_NS
            },
        );
    }
    // The same scene again: searched in regions of interest only.
    for _ in 0..5 {
        rig.step(&scenes[scenes.len() - 1], PERIOD_NS);
    }
    let header = rig.header();
    rig.vision.process(&header, &garbage);
    rig.vision.process(
        &shared_types::FrameHeader {
            width: 10,
            ..header
        },
        &garbage,
    );
    let n = test_support::this_thread().allocs - before.allocs;

    assert!(rig.vision.is_calibrated());
    assert!(
        rig.vision.stats().roi_frames >= 4,
        "{:?}",
        rig.vision.stats()
    );
    assert_eq!(n, 0, "{n} allocations in render/process");
}
