//! A counting global allocator. Every service binary installs it with
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;
//! ```
//!
//! and calls [`mark_steady`] once its warm-up is over; [`steady_allocs`] is then the number of
//! heap allocations (including reallocations) the whole process made since.
//!
//! Debugging aid: with `SOCCER_ALLOC_TRACE=N` in the environment, the first N steady-state
//! allocations print a backtrace to stderr, so the allocating call site can be found.

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write as _;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

static ALLOCS: AtomicU64 = AtomicU64::new(0);
static STEADY_MARK: AtomicU64 = AtomicU64::new(0);
static STEADY: AtomicBool = AtomicBool::new(false);
static TRACE_LEFT: AtomicU64 = AtomicU64::new(0);
static STEADY_END: AtomicU64 = AtomicU64::new(u64::MAX);
static ENDED: AtomicBool = AtomicBool::new(false);

thread_local! {
    static IN_TRACE: core::cell::Cell<bool> = const { core::cell::Cell::new(false) };
    static EXEMPT: core::cell::Cell<bool> = const { core::cell::Cell::new(false) };
}

/// Most threads a process may exempt.
const MAX_EXEMPT: usize = 8;
/// The names of the exempt threads, in the order they were exempted.
static EXEMPT_NAMES: std::sync::Mutex<[Option<&'static str>; MAX_EXEMPT]> =
    std::sync::Mutex::new([None; MAX_EXEMPT]);

/// The latency-log writer thread's name in [`exempt_threads`].
pub const LATENCY_WRITER: &str = "latency-writer";

/// Stops counting the calling thread's allocations: for helper threads whose job is to
/// allocate off the loops (the latency log writer compresses histograms). Loop threads never
/// call this. `name` is listed by [`exempt_threads`] (and in every process's exit report),
/// so that what is not counted is in plain view.
pub fn exempt_current_thread(name: &'static str) {
    let _ = EXEMPT.try_with(|e| e.set(true));
    let mut names = EXEMPT_NAMES.lock().unwrap_or_else(|e| e.into_inner());
    if !names.contains(&Some(name)) {
        if let Some(slot) = names.iter_mut().find(|s| s.is_none()) {
            *slot = Some(name);
        }
    }
}

/// The names of the threads whose allocations are not counted (each name once).
pub fn exempt_threads() -> Vec<&'static str> {
    let names = EXEMPT_NAMES.lock().unwrap_or_else(|e| e.into_inner());
    names.iter().flatten().copied().collect()
}

fn count() {
    if EXEMPT.try_with(|e| e.get()).unwrap_or(false) {
        return;
    }
    ALLOCS.fetch_add(1, Ordering::Relaxed);
    if STEADY.load(Ordering::Relaxed) && TRACE_LEFT.load(Ordering::Relaxed) > 0 {
        trace();
    }
}

#[cold]
fn trace() {
    let _ = IN_TRACE.try_with(|busy| {
        if busy.get() {
            return;
        }
        busy.set(true);
        if TRACE_LEFT
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |n| n.checked_sub(1))
            .is_ok()
        {
            // A backtrace is many lines: announced by a log line, written as it is after it.
            log::warn!("steady-state allocation (SOCCER_ALLOC_TRACE); its backtrace follows");
            let bt = std::backtrace::Backtrace::force_capture();
            let _ = writeln!(std::io::stderr(), "{bt}");
        }
        busy.set(false);
    });
}

/// The system allocator, counting allocations.
pub struct CountingAlloc;

// SAFETY: forwards to the system allocator unchanged; the counter is a relaxed atomic.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations since the process started (only counts when [`CountingAlloc`] is installed).
pub fn total_allocs() -> u64 {
    ALLOCS.load(Ordering::Relaxed)
}

/// Marks the end of warm-up: allocations from now on are steady-state allocations.
pub fn mark_steady() {
    if ENDED.load(Ordering::Relaxed) {
        return;
    }
    let trace = std::env::var("SOCCER_ALLOC_TRACE")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .unwrap_or(0);
    TRACE_LEFT.store(trace, Ordering::Relaxed);
    STEADY_MARK.store(ALLOCS.load(Ordering::Relaxed), Ordering::Relaxed);
    STEADY.store(true, Ordering::Relaxed);
}

/// Marks the end of the steady state (the service's loop has ended; shutdown allocates
/// freely). Allocations after this are not steady-state allocations.
/// Only the first call counts.
pub fn end_steady() {
    ENDED.store(true, Ordering::Relaxed);
    if STEADY.load(Ordering::Relaxed) {
        let now = ALLOCS.load(Ordering::Relaxed);
        if STEADY_END
            .compare_exchange(u64::MAX, now, Ordering::Relaxed, Ordering::Relaxed)
            .is_ok()
        {
            TRACE_LEFT.store(0, Ordering::Relaxed);
        }
    }
}

/// Allocations since [`mark_steady`]; `None` if the process never reached its steady state
/// (then nothing was measured, which is not the same as nothing allocated).
pub fn steady_allocs() -> Option<u64> {
    if !STEADY.load(Ordering::Relaxed) {
        return None;
    }
    Some(
        ALLOCS
            .load(Ordering::Relaxed)
            .min(STEADY_END.load(Ordering::Relaxed))
            - STEADY_MARK.load(Ordering::Relaxed),
    )
}

/// Whether [`mark_steady`] was called.
pub fn is_steady() -> bool {
    STEADY.load(Ordering::Relaxed)
}
