//! What the workspace's tests share.
//!
//! [`ThreadCounting`] is the one allocator of the no-allocation tests. A test binary
//! installs it with
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOC: test_support::ThreadCounting = test_support::ThreadCounting;
//! ```
//!
//! and measures a closure with [`heap_ops`], or takes differences of [`this_thread`]. It counts on the calling thread only, so a
//! helper thread that allocates on purpose at the same time (the latency log's writer) does
//! not show up in the count. The services' own allocator, which counts the whole process
//! from the steady-state mark on, is `runtime::alloc::CountingAlloc`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    // Const initialisers: touching them never allocates and they have no destructor.
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static FREES: Cell<u64> = const { Cell::new(0) };
}

fn bump(counter: &'static std::thread::LocalKey<Cell<u64>>) {
    let _ = counter.try_with(|c| c.set(c.get() + 1));
}

/// The system allocator, counting the calling thread's allocations (including zeroed ones
/// and reallocations) and frees.
pub struct ThreadCounting;

// SAFETY: every call is forwarded to the system allocator unchanged; the bookkeeping only
// touches const-initialised thread-local cells.
unsafe impl GlobalAlloc for ThreadCounting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump(&ALLOCS);
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        bump(&FREES);
        // SAFETY: the caller's contract, passed on.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump(&ALLOCS);
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump(&ALLOCS);
        // SAFETY: the caller's contract, passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Heap operations a closure made on the calling thread.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct HeapOps {
    /// Allocations, zeroed allocations and reallocations.
    pub allocs: u64,
    /// Frees.
    pub frees: u64,
}

impl HeapOps {
    /// Allocations and frees together.
    pub fn total(self) -> u64 {
        self.allocs + self.frees
    }
}

/// The heap operations this thread has made so far (counted where [`ThreadCounting`] is the
/// global allocator).
pub fn this_thread() -> HeapOps {
    HeapOps {
        allocs: ALLOCS.try_with(Cell::get).unwrap_or(0),
        frees: FREES.try_with(Cell::get).unwrap_or(0),
    }
}

/// Runs `f` and returns what it gave and the heap operations it made on this thread. Counts
/// only where [`ThreadCounting`] is the global allocator (else both counts are 0).
pub fn heap_ops<R>(f: impl FnOnce() -> R) -> (R, HeapOps) {
    let before = this_thread();
    let r = f();
    let after = this_thread();
    let ops = HeapOps {
        allocs: after.allocs - before.allocs,
        frees: after.frees - before.frees,
    };
    (r, ops)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static ALLOC: ThreadCounting = ThreadCounting;

    #[test]
    fn counts_this_threads_heap_operations_only() {
        let ((), none) = heap_ops(|| {
            let x = [0u8; 64];
            std::hint::black_box(&x);
        });
        assert_eq!(none, HeapOps::default());
        let ((), ops) = heap_ops(|| {
            let mut v: Vec<u8> = Vec::with_capacity(4);
            v.extend_from_slice(&[1; 64]);
            std::hint::black_box(&v);
        });
        assert_eq!(
            ops,
            HeapOps {
                allocs: 2,
                frees: 1
            }
        );
        // Spawning allocates on this thread; what the spawned thread allocates is not counted.
        std::thread::spawn(|| ()).join().unwrap();
        let ((), spawn_only) = heap_ops(|| std::thread::spawn(|| ()).join().unwrap());
        let ((), other) = heap_ops(|| {
            std::thread::spawn(|| {
                std::hint::black_box(vec![0u8; 1024]);
            })
            .join()
            .unwrap();
        });
        assert_eq!(other, spawn_only);
    }
}
