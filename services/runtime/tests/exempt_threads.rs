//! What the steady-state allocation count leaves out is listed: the latency-log writer thread,
//! whose job is to compress and write histograms off the loops, and nothing else. Every
//! process's exit report carries the same list (`exempt_threads`).

use std::time::Duration;

#[global_allocator]
static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;

#[test]
fn the_latency_writer_is_the_only_exempt_thread() {
    assert!(runtime::alloc::exempt_threads().is_empty());
    let dir = tempfile::tempdir().unwrap();
    let log = runtime::latency::LatencyLog::create(dir.path(), "p").unwrap();
    // The writer exempts itself when it starts.
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while runtime::alloc::exempt_threads().is_empty() && std::time::Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(
        runtime::alloc::exempt_threads(),
        [runtime::alloc::LATENCY_WRITER]
    );
    // A second log's writer has the same name: listed once.
    let other = runtime::latency::LatencyLog::create(dir.path(), "q").unwrap();
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(
        runtime::alloc::exempt_threads(),
        [runtime::alloc::LATENCY_WRITER]
    );
    let _ = log.close();
    let _ = other.close();
}

#[test]
fn a_process_that_never_reached_its_steady_state_reports_nothing_measured() {
    // This test binary never marks steady: "not measured" is not "nothing allocated".
    assert_eq!(runtime::alloc::steady_allocs(), None);
}
