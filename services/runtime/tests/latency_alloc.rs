//! Recording latencies allocates nothing in the steady state: `record`, `record_corrected`
//! and `tick`, across many interval boundaries (where histograms are handed to the writer
//! and spares come back), make no heap allocation on the recording thread.
//!
//! `test_support::ThreadCounting` counts only on the measuring thread: the writer thread
//! allocates freely (serialising, compressing, formatting) at the same time, and that is
//! allowed. `runtime::alloc::CountingAlloc` counts every thread, so it cannot tell the two
//! apart.

use std::time::{Duration, UNIX_EPOCH};

use runtime::latency::{read_log, Clock, LatencyLog, RecorderOptions, INTERVAL_NS};

#[global_allocator]
static ALLOC: test_support::ThreadCounting = test_support::ThreadCounting;

/// Heap operations (allocations, reallocations and frees) made by `f` on this thread.
fn heap_ops_of(f: impl FnOnce()) -> u64 {
    test_support::heap_ops(f).1.total()
}

static HOPS: [&str; 3] = ["vision", "vision_to_strategy", "loop.vision"];

#[test]
fn latency_record_and_tick_do_not_allocate_across_interval_boundaries() {
    const MS: u64 = 1_000_000;
    // The counter counts: one allocation and one free.
    assert_eq!(heap_ops_of(|| drop(std::hint::black_box(vec![0u8; 64]))), 2);
    let dir = tempfile::tempdir().unwrap();
    let base = 1_000 * INTERVAL_NS;
    let log = LatencyLog::create_at(
        dir.path(),
        "vision",
        base,
        UNIX_EPOCH + Duration::from_secs(1_700_000_000),
    )
    .unwrap();
    let mut rec = log
        .recorder_with(
            &HOPS,
            RecorderOptions {
                clock: Clock::Manual { start_ns: base },
                ..RecorderOptions::default()
            },
        )
        .unwrap();
    let mut t = base;
    let step = |rec: &mut runtime::latency::Recorder, t: &mut u64, i: u64| {
        rec.record(0, 150_000 + (i % 500) * 1_000);
        rec.record(1, 8_000 + i % 50);
        rec.record_corrected(2, 20_000 + (i % 7) * 400_000, 2 * MS);
        rec.record(99, 1); // an unknown hop: counted, not a panic, not an allocation
        rec.record(0, u64::MAX); // saturates
        *t += MS;
        rec.tick(*t);
    };
    // Warm-up: a few boundaries.
    let mut i = 0;
    while t < base + 3 * INTERVAL_NS {
        step(&mut rec, &mut t, i);
        i += 1;
    }
    // Steady state: 20 more boundaries at a 1 kHz loop. The writer gets a little time at
    // each boundary, as a real 1 s interval would give it plenty.
    let steady_from = i;
    let ops = heap_ops_of(|| {
        while t < base + 23 * INTERVAL_NS {
            step(&mut rec, &mut t, i);
            i += 1;
            if t.is_multiple_of(INTERVAL_NS) {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
    });
    assert_eq!(
        ops, 0,
        "steady-state heap operations on the recording thread"
    );
    let steady_samples = i - steady_from;
    assert_eq!(steady_samples, 20_000);

    rec.finish(t);
    let stats = log.close().unwrap();
    assert_eq!(stats.bad_hop, i);
    assert_eq!(stats.values_saturated, i);
    // The steady state really crossed boundaries: every second was written (or merged into
    // the next interval, never lost).
    let read = read_log(&dir.path().join("latency/vision.hlog")).unwrap();
    for hop in ["vision", "vision_to_strategy"] {
        let intervals = &read.tags[hop];
        assert!(
            intervals.len() >= 12,
            "{hop}: {} intervals",
            intervals.len()
        );
        let per_hop = if hop == "vision" { 2 * i } else { i };
        assert_eq!(read.merged(hop).unwrap().len(), per_hop);
    }
    assert!(read.corrected_tags.contains("loop.vision"));
    assert_eq!(stats.intervals_written, read.interval_count() as u64);
}
