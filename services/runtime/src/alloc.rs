//! A counting global allocator. Every service binary installs it with
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;
//! ```
//!
//! and calls [`mark_steady`] once its warm-up is over; [`steady_allocs`] is then the number of
//! heap allocations (including reallocations) the whole process made since.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

static ALLOCS: AtomicU64 = AtomicU64::new(0);
static STEADY_MARK: AtomicU64 = AtomicU64::new(0);
static STEADY: AtomicBool = AtomicBool::new(false);

/// The system allocator, counting allocations.
pub struct CountingAlloc;

// SAFETY: forwards to the system allocator unchanged; the counter is a relaxed atomic.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations since the process started (only counts when [`CountingAlloc`] is installed).
pub fn total_allocs() -> u64 {
    ALLOCS.load(Ordering::Relaxed)
}

/// Marks the end of warm-up: allocations from now on are steady-state allocations.
pub fn mark_steady() {
    STEADY_MARK.store(ALLOCS.load(Ordering::Relaxed), Ordering::Relaxed);
    STEADY.store(true, Ordering::Relaxed);
}

/// Allocations since [`mark_steady`] (0 if it was never called).
pub fn steady_allocs() -> u64 {
    if !STEADY.load(Ordering::Relaxed) {
        return 0;
    }
    ALLOCS.load(Ordering::Relaxed) - STEADY_MARK.load(Ordering::Relaxed)
}

/// Whether [`mark_steady`] was called.
pub fn is_steady() -> bool {
    STEADY.load(Ordering::Relaxed)
}
