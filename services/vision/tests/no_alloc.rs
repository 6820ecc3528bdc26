//! After construction, neither rendering nor processing allocates: counted by a global
//! allocator that counts only on the thread that asks for it.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::*;
use field_sim::rng::Rng;

struct ThreadCounting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: forwards to the system allocator; the bookkeeping touches only const-initialised
// thread locals, which never allocate.
unsafe impl GlobalAlloc for ThreadCounting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: ThreadCounting = ThreadCounting;

#[test]
fn render_and_process_do_not_allocate() {
    let mut rng = Rng::new(9);
    let mut rig = Rig::new(21);
    let g = rig.camera.config().geometry;
    let scenes: Vec<_> = (0..80).map(|_| random_scene(&mut rng, &g)).collect();
    let garbage: Vec<u8> = (0..rig.frame.len()).map(|_| rng.next_u64() as u8).collect();

    COUNTING.with(|c| c.set(true));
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
    let header = rig.header();
    rig.vision.process(&header, &garbage);
    rig.vision.process(
        &shared_types::FrameHeader {
            width: 10,
            ..header
        },
        &garbage,
    );
    COUNTING.with(|c| c.set(false));

    assert!(rig.vision.is_calibrated());
    let n = COUNT.with(|c| c.get());
    assert_eq!(n, 0, "{n} allocations in render/process");
}
