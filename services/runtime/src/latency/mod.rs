//! Latency recording and reading, in the standard HdrHistogram interval log format.
//!
//! # Recording
//!
//! Each process creates one [`LatencyLog`] at start-up; it writes
//! `DIR/latency/<process>.hlog` from a writer thread of its own. Every thread that measures
//! takes a [`Recorder`] for the hops it measures. A recorder owns preallocated histograms with
//! fixed bounds ([`LOWEST_NS`] ..= [`HIGHEST_NS`], [`SIGNIFICANT_DIGITS`] significant digits):
//! [`Recorder::record`] only increments a counter, and [`Recorder::tick`], called once per loop,
//! compares one integer until a whole second of `CLOCK_MONOTONIC` has passed. Then it swaps
//! each hop's filled histogram for an empty spare and hands the filled one to the writer
//! through a bounded channel; the writer serialises it, resets it and sends it back. The
//! steady state therefore allocates nothing and never blocks on the disk (see
//! `tests/latency_alloc.rs`). If the writer falls behind and no spare is ready, the hop keeps
//! accumulating into its current interval (the interval simply grows) and the miss is counted
//! in [`LatencyStats::intervals_merged`]; no sample is dropped.
//!
//! The writer thread runs under the normal scheduler (`SCHED_OTHER`) even if the thread that
//! created the log is SCHED_FIFO, so it only gets the time the real-time loops leave.
//!
//! Values are nanoseconds. A value above [`HIGHEST_NS`] is recorded as [`HIGHEST_NS`] and
//! counted in [`LatencyStats::values_saturated`].
//!
//! # The file
//!
//! ```text
//! #[Logged with soccer-stack runtime::latency]
//! #[Histogram log format version 1.3]
//! #[Process: vision]
//! #[StartTime: 1714000000.123 (seconds since epoch)]
//! #[BaseTime: 1714000000.123 (seconds since epoch)]
//! #[MonotonicBaseNs: 81234567890123 (CLOCK_MONOTONIC ns at BaseTime; ...)]
//! #[Values: nanoseconds, ...]
//! "StartTimestamp","Interval_Length","Interval_Max","Interval_Compressed_Histogram"
//! #[MaxValueDivisor: 1000000.000]
//! Tag=vision,0.412,0.588,1.935,HISTFAAAA...
//! Tag=vision,1.000,1.000,2.017,HISTFAAAA...
//! #[CoordinatedOmissionCorrected: strategy]
//! ...
//! #[LatencyStats: intervals_written=120 intervals_merged=0 values_saturated=0 bad_hop=0 write_errors=0]
//! ```
//!
//! One line per second per hop, tagged with the hop's name; each histogram is V2 deflate
//! compressed and base64 encoded, as every HdrHistogram implementation writes it. Each line
//! goes to the kernel as soon as it is complete, in one `write(2)`, so a `kill -9` loses at
//! most the current second. A truncated or corrupt line (a full disk, a power cut) is
//! skipped and counted by [`read_log`]; note that other readers (HdrHistogram_py's
//! `HistogramLogReader`, for one) raise an error on such a line instead.
//!
//! **Timestamps.** `StartTime` and `BaseTime` are both `CLOCK_REALTIME` at creation of the
//! log, in seconds since the epoch; an interval's `StartTimestamp` is seconds since
//! `BaseTime` (the format's convention, which every reader follows). Because the stack's
//! clock is `CLOCK_MONOTONIC`, the header also records `MonotonicBaseNs`, the
//! `CLOCK_MONOTONIC` nanoseconds read at the same moment: an interval starting at `t` s began
//! at `CLOCK_MONOTONIC = MonotonicBaseNs + t * 1e9` ns (ms precision, as the format prints
//! three decimals). [`Interval::start_monotonic_ns`] does this mapping. Interval boundaries
//! are whole seconds of `CLOCK_MONOTONIC`, so intervals of different processes line up.
//!
//! `Interval_Max` is in milliseconds (`MaxValueDivisor` 1e6, the Java writer's default for
//! nanosecond values); it is informational only, the histogram holds the values.
//!
//! A hop recorded with [`Recorder::record_corrected`] (coordinated-omission correction) gets a
//! `#[CoordinatedOmissionCorrected: <hop>]` comment before its first corrected interval;
//! [`LogContents::corrected_tags`] reads it back.
//!
//! If the file already exists (a restarted process), the new log is appended after it with a
//! header of its own, which the format allows.
//!
//! # Reading
//!
//! [`read_log`] returns per tag the intervals in file order; [`merge_tag`] and [`merge_all`]
//! merge intervals of one or many files (the five srp-tx processes each log `tx_write`).

mod base64;
mod read;
mod record;
#[cfg(test)]
mod tests;

pub use read::{
    merge_all, merge_tag, read_log, Interval, LogContents, ReadLogError, SkipReason, SkippedLine,
    UNTAGGED,
};
pub use record::{
    Clock, LatencyError, LatencyLog, LatencyStats, Recorder, RecorderOptions, DEFAULT_SPARES,
};

use hdrhistogram::{Counter, Histogram};

/// The lowest value a histogram distinguishes, in nanoseconds.
pub const LOWEST_NS: u64 = 1;
/// The highest value a histogram tracks, in nanoseconds (60 s). Larger values saturate.
pub const HIGHEST_NS: u64 = 60_000_000_000;
/// Significant decimal digits kept by every histogram (0.1 % resolution).
pub const SIGNIFICANT_DIGITS: u8 = 3;
/// The length of one logged interval, in nanoseconds.
pub const INTERVAL_NS: u64 = 1_000_000_000;
/// The divisor of the `Interval_Max` column (nanoseconds → milliseconds).
pub const MAX_VALUE_DIVISOR: f64 = 1_000_000.0;
/// The file name extension of a latency log.
pub const LOG_EXTENSION: &str = "hlog";
/// The folder inside a run's output folder that holds the latency logs and reports.
pub const LOG_DIR: &str = "latency";

/// A histogram with the log's fixed bounds: [`LOWEST_NS`] ..= [`HIGHEST_NS`],
/// [`SIGNIFICANT_DIGITS`] digits, no auto-resize.
pub fn new_histogram<T: Counter>() -> Histogram<T> {
    // The bounds are constants that satisfy every precondition of `new_with_bounds`
    // (low >= 1, high >= 2 * low, digits <= 5); `bounds_are_valid` tests it.
    match Histogram::new_with_bounds(LOWEST_NS, HIGHEST_NS, SIGNIFICANT_DIGITS) {
        Ok(h) => h,
        Err(e) => unreachable!("constant histogram bounds rejected: {e:?}"),
    }
}

/// The number of sub-buckets of a histogram with `significant_digits` digits, as the
/// reference implementation computes it (printed in the `.hgrm` footer).
pub fn sub_bucket_count(significant_digits: u8) -> u32 {
    let largest_single_unit = 2.0 * 10f64.powi(i32::from(significant_digits));
    1u32 << (largest_single_unit.log2().ceil() as u32)
}
