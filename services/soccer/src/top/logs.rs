//! The processes' latency interval logs, read incrementally, and what a frame takes from
//! them: each hop's newest interval, each loop's overruns.

use std::collections::BTreeMap;
use std::fs;
use std::io::{self, Read, Seek, SeekFrom};
use std::path::PathBuf;

use runtime::config::StackConfig;
use runtime::latency::{Interval, LogContents, LOG_EXTENSION};
use shared_types::hops::{self, LOOP_PREFIX};

use super::SAME_INTERVAL_NS;

/// One log followed incrementally.
pub(super) struct LogTail {
    path: PathBuf,
    /// Bytes consumed: up to the end of the last complete line.
    pub(super) offset: u64,
    /// The last `#[BaseTime: …]` line consumed, and the `#[MonotonicBaseNs: …]` line after
    /// it: prepended to each new chunk so its intervals know their monotonic times.
    base_line: String,
    monotonic_line: String,
    /// The newest interval of each tag.
    pub(super) last: BTreeMap<String, Interval>,
}

impl LogTail {
    pub(super) fn new(path: PathBuf) -> LogTail {
        LogTail {
            path,
            offset: 0,
            base_line: String::new(),
            monotonic_line: String::new(),
            last: BTreeMap::new(),
        }
    }

    /// Reads the complete lines appended since the last call.
    pub(super) fn refresh(&mut self) -> io::Result<()> {
        let mut file = fs::File::open(&self.path)?;
        let len = file.metadata()?.len();
        if len < self.offset {
            // Replaced or truncated: start over.
            *self = LogTail::new(self.path.clone());
        }
        file.seek(SeekFrom::Start(self.offset))?;
        let mut bytes = Vec::new();
        file.take(len - self.offset).read_to_end(&mut bytes)?;
        let Some(end) = bytes.iter().rposition(|&b| b == b'\n') else {
            return Ok(());
        };
        let chunk = &bytes[..=end];
        self.offset += chunk.len() as u64;
        let mut text = Vec::with_capacity(chunk.len() + 256);
        text.extend_from_slice(self.base_line.as_bytes());
        text.extend_from_slice(self.monotonic_line.as_bytes());
        text.extend_from_slice(chunk);
        for line in chunk.split_inclusive(|&b| b == b'\n') {
            if line.starts_with(b"#[BaseTime: ") {
                self.base_line = String::from_utf8_lossy(line).into_owned();
                self.monotonic_line.clear();
            } else if line.starts_with(b"#[MonotonicBaseNs: ") {
                self.monotonic_line = String::from_utf8_lossy(line).into_owned();
            }
        }
        let contents = LogContents::parse(&self.path, &text);
        for (tag, mut intervals) in contents.tags {
            if let Some(i) = intervals.pop() {
                self.last.insert(tag, i);
            }
        }
        Ok(())
    }
}

/// Every log in `DIR/latency/`, by process name.
pub(super) struct Logs {
    dir: PathBuf,
    tails: BTreeMap<String, LogTail>,
}

impl Logs {
    pub(super) fn new(dir: PathBuf) -> Logs {
        Logs {
            dir,
            tails: BTreeMap::new(),
        }
    }

    /// Picks up new logs and reads what every log gained.
    pub(super) fn refresh(&mut self) {
        if let Ok(entries) = fs::read_dir(&self.dir) {
            for e in entries.flatten() {
                let path = e.path();
                if path.extension().is_some_and(|x| x == LOG_EXTENSION) {
                    if let Some(stem) = path.file_stem().and_then(|s| s.to_str()) {
                        self.tails
                            .entry(stem.to_owned())
                            .or_insert_with(|| LogTail::new(path.clone()));
                    }
                }
            }
        }
        for tail in self.tails.values_mut() {
            // A log that cannot be read now keeps what it had.
            let _ = tail.refresh();
        }
    }

    /// The newest interval of `tag` of process `process`.
    pub(super) fn last(&self, process: &str, tag: &str) -> Option<&Interval> {
        self.tails.get(process)?.last.get(tag)
    }

    /// The newest interval of `tag` merged over the logs that have it (only those that
    /// ended about together: a log that stopped is left out), and when it ended.
    pub(super) fn last_merged(
        &self,
        tag: &str,
    ) -> Option<(hdrhistogram::Histogram<u64>, Option<u64>)> {
        let found: Vec<&Interval> = self
            .tails
            .values()
            .filter_map(|t| t.last.get(tag))
            .collect();
        let newest = found.iter().filter_map(|i| i.end_monotonic_ns()).max();
        let mut merged = runtime::latency::new_histogram::<u64>();
        merged.auto(true);
        let mut any = false;
        for i in found {
            let current = match (newest, i.end_monotonic_ns()) {
                (Some(n), Some(e)) => e + SAME_INTERVAL_NS >= n,
                _ => true,
            };
            if current {
                // Cannot fail: the target resizes.
                let _ = merged.add(&i.histogram);
                any = true;
            }
        }
        any.then_some((merged, newest))
    }

    /// Every tag of every log.
    pub(super) fn tags(&self) -> std::collections::BTreeSet<&str> {
        self.tails
            .values()
            .flat_map(|t| t.last.keys().map(String::as_str))
            .collect()
    }
}

/// Samples in `h` at or above `threshold_ns`. For a loop's lateness that is the ticks that
/// woke a whole period late; the loops record with coordinated-omission correction, so a
/// tick late by k periods counts k (the ticks it missed).
pub(super) fn count_at_least(h: &hdrhistogram::Histogram<u64>, threshold_ns: u64) -> u64 {
    h.iter_recorded()
        .filter(|v| v.value_iterated_to() >= threshold_ns)
        .map(|v| v.count_at_value())
        .sum()
}

/// A loop tag's period in this config.
fn loop_period_ns(config: &StackConfig, tag: &str) -> Option<u64> {
    let ms = |v: f64| (v * 1e6) as u64;
    match tag {
        hops::LOOP_PHYSICS => Some(1_000_000_000 / u64::from(config.physics.rate_hz.max(1))),
        hops::LOOP_CONTROL => Some(ms(config.control.tick_ms)),
        hops::LOOP_SRP_TX => Some(ms(config.srp.cycle_ms)),
        hops::LOOP_VISION_POLL => Some(ms(config.vision.poll_period_ms)),
        hops::LOOP_STRATEGY_POLL => Some(ms(config.strategy.poll_period_ms)),
        _ => None,
    }
    .filter(|&p| p > 0)
}

/// Overruns of `process`'s loops in their newest intervals, if it logs a loop.
pub(super) fn loop_overruns(config: &StackConfig, logs: &Logs, process: &str) -> Option<u64> {
    let tail = logs.tails.get(process)?;
    let mut total = None;
    for (tag, interval) in tail.last.range(LOOP_PREFIX.to_owned()..) {
        if !tag.starts_with(LOOP_PREFIX) {
            break;
        }
        // An empty loop interval is a loop that does not run (vision's poll loop in event
        // mode): no overruns to show.
        if interval.histogram.is_empty() {
            continue;
        }
        if let Some(period) = loop_period_ns(config, tag) {
            *total.get_or_insert(0) += count_at_least(&interval.histogram, period);
        }
    }
    total
}

/// Samples per second of an interval.
pub(super) fn interval_rate(i: &Interval) -> Option<f64> {
    let s = i.length.as_secs_f64();
    (s > 0.0).then(|| i.histogram.len() as f64 / s)
}
