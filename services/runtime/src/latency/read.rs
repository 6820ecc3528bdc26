//! The reading side: [`read_log`] and the merging helpers.

use std::collections::{BTreeMap, BTreeSet};
use std::io;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::Duration;

use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use hdrhistogram::serialization::Deserializer;
use hdrhistogram::Histogram;

use super::base64;
use super::record::{parse_stats_comment, LatencyStats};

/// The key under which [`LogContents::tags`] keeps intervals that carry no tag.
pub const UNTAGGED: &str = "";

/// The cookie of a V2 deflate-compressed histogram (word size 8), big-endian.
const V2_COMPRESSED_COOKIE: u32 = 0x1c84_9314;

/// Errors of [`read_log`].
#[derive(Debug, thiserror::Error)]
pub enum ReadLogError {
    /// The file could not be read.
    #[error("reading {path}: {source}")]
    Io {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
}

/// Why a line of a log was skipped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SkipReason {
    /// The last line has no line end and does not decode: a writer killed mid-line.
    Truncated,
    /// Not a comment, legend or interval line (or not UTF-8).
    Unparseable,
    /// The histogram field is not base64.
    BadBase64,
    /// The histogram field does not decode to a histogram (cut short or corrupt).
    BadHistogram,
}

/// A skipped line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SkippedLine {
    /// 1-based line number.
    pub line: usize,
    /// Why.
    pub reason: SkipReason,
}

/// One interval histogram of a log.
#[derive(Debug, Clone)]
pub struct Interval {
    /// The interval's start as written: seconds since `base_time` (ms precision).
    pub start: Duration,
    /// The interval's length.
    pub length: Duration,
    /// The `BaseTime` in force for this line (seconds since the epoch), if the log has one.
    pub base_time: Option<Duration>,
    /// The `MonotonicBaseNs` in force for this line, if the log has one.
    pub monotonic_base_ns: Option<u64>,
    /// The values (ns for logs written by [`super::LatencyLog`]).
    pub histogram: Histogram<u64>,
}

impl Interval {
    /// The `CLOCK_MONOTONIC` ns at which the interval started (ms precision), if the log
    /// records its monotonic base.
    pub fn start_monotonic_ns(&self) -> Option<u64> {
        let base = self.monotonic_base_ns?;
        Some(base.saturating_add(duration_ns(self.start)))
    }

    /// The `CLOCK_MONOTONIC` ns at which the interval ended (ms precision).
    pub fn end_monotonic_ns(&self) -> Option<u64> {
        Some(
            self.start_monotonic_ns()?
                .saturating_add(duration_ns(self.length)),
        )
    }

    /// The wall-clock start (since the epoch), if the log has a `BaseTime`.
    pub fn start_since_epoch(&self) -> Option<Duration> {
        Some(self.base_time? + self.start)
    }
}

fn duration_ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// What [`read_log`] found in one log.
#[derive(Debug, Clone, Default)]
pub struct LogContents {
    /// The file read.
    pub path: PathBuf,
    /// The process named by the first `#[Process: ...]` line.
    pub process: Option<String>,
    /// The first `StartTime` (seconds since the epoch).
    pub start_time: Option<Duration>,
    /// Per tag, its intervals in file order ([`UNTAGGED`] for lines without a tag).
    pub tags: BTreeMap<String, Vec<Interval>>,
    /// Tags marked `#[CoordinatedOmissionCorrected: <tag>]`.
    pub corrected_tags: BTreeSet<String>,
    /// The sum of the `#[LatencyStats: ...]` lines (one per writer that closed cleanly).
    pub stats: Option<LatencyStats>,
    /// Lines that could not be used.
    pub skipped: Vec<SkippedLine>,
}

impl LogContents {
    /// Parses the bytes of a log; `path` only labels the result. Never fails and never
    /// panics: lines that cannot be used are skipped and listed in `skipped`.
    pub fn parse(path: &Path, bytes: &[u8]) -> LogContents {
        let mut contents = LogContents {
            path: path.to_owned(),
            ..LogContents::default()
        };
        let mut state = SegmentState::default();
        let mut scratch = Vec::new();
        let mut number = 0;
        let mut rest = bytes;
        while !rest.is_empty() {
            number += 1;
            let (line, complete) = match rest.iter().position(|&b| b == b'\n') {
                Some(i) => {
                    let line = &rest[..=i];
                    rest = &rest[i + 1..];
                    (line, true)
                }
                None => {
                    let line = rest;
                    rest = &[];
                    (line, false)
                }
            };
            if let Err(reason) = contents.parse_line(line, complete, &mut state, &mut scratch) {
                let reason = if complete {
                    reason
                } else {
                    SkipReason::Truncated
                };
                contents.skipped.push(SkippedLine {
                    line: number,
                    reason,
                });
            }
        }
        contents
    }

    fn parse_line(
        &mut self,
        line: &[u8],
        complete: bool,
        state: &mut SegmentState,
        scratch: &mut Vec<u8>,
    ) -> Result<(), SkipReason> {
        let text = std::str::from_utf8(line).map_err(|_| SkipReason::Unparseable)?;
        let trimmed = text.trim_end_matches(['\n', '\r']);
        if trimmed.is_empty() || trimmed.starts_with("\"StartTimestamp\"") {
            return Ok(());
        }
        let owned;
        // The interval parser wants a line end; a last line without one gets it added, and
        // is kept if it decodes completely.
        let line: &[u8] = if complete {
            line
        } else {
            owned = format!("{trimmed}\n");
            owned.as_bytes()
        };
        if let Some(comment) = trimmed.strip_prefix('#') {
            if comment.starts_with("[StartTime: ") || comment.starts_with("[BaseTime: ") {
                match IntervalLogIterator::new(line).next() {
                    Some(Ok(LogEntry::StartTime(t))) => {
                        self.start_time.get_or_insert(t);
                    }
                    Some(Ok(LogEntry::BaseTime(t))) => {
                        state.base_time = Some(t);
                        state.monotonic_base_ns = None;
                    }
                    _ => return Err(SkipReason::Unparseable),
                }
            } else if let Some(v) = bracketed(comment, "Process") {
                self.process.get_or_insert_with(|| v.to_owned());
            } else if let Some(v) = bracketed(comment, "MonotonicBaseNs") {
                let ns = v.split(' ').next().unwrap_or("");
                state.monotonic_base_ns = Some(ns.parse().map_err(|_| SkipReason::Unparseable)?);
            } else if let Some(v) = bracketed(comment, "CoordinatedOmissionCorrected") {
                self.corrected_tags.insert(v.to_owned());
            } else if comment.starts_with("[LatencyStats: ") {
                let s = parse_stats_comment(comment).ok_or(SkipReason::Unparseable)?;
                self.stats.get_or_insert_with(LatencyStats::default).add(&s);
            }
            return Ok(());
        }
        let entry = match IntervalLogIterator::new(line).next() {
            Some(Ok(LogEntry::Interval(entry))) => entry,
            _ => return Err(SkipReason::Unparseable),
        };
        if !base64::decode_into(entry.encoded_histogram().as_bytes(), scratch) {
            return Err(SkipReason::BadBase64);
        }
        let histogram = decode_histogram(scratch).ok_or(SkipReason::BadHistogram)?;
        let tag = entry.tag().map(|t| t.as_str()).unwrap_or(UNTAGGED);
        self.tags.entry(tag.to_owned()).or_default().push(Interval {
            start: entry.start_timestamp(),
            length: entry.duration(),
            base_time: state.base_time,
            monotonic_base_ns: state.monotonic_base_ns,
            histogram,
        });
        Ok(())
    }

    /// All intervals of `tag` merged, or `None` if the log has no such tag.
    pub fn merged(&self, tag: &str) -> Option<Histogram<u64>> {
        merge_tag(std::slice::from_ref(self), tag)
    }

    /// The number of intervals read, over all tags.
    pub fn interval_count(&self) -> usize {
        self.tags.values().map(Vec::len).sum()
    }
}

/// The value of a `[Key: value]` comment (without the `#`).
fn bracketed<'a>(comment: &'a str, key: &str) -> Option<&'a str> {
    comment
        .strip_prefix('[')?
        .strip_prefix(key)?
        .strip_prefix(": ")?
        .strip_suffix(']')
}

/// The `BaseTime` and monotonic base in force while reading (a log may hold several
/// headers, one per writer that appended to it).
#[derive(Default)]
struct SegmentState {
    base_time: Option<Duration>,
    monotonic_base_ns: Option<u64>,
}

/// Decodes a serialised histogram. A compressed payload whose length field disagrees with
/// the bytes present (a line cut short) is rejected before decoding.
fn decode_histogram(bytes: &[u8]) -> Option<Histogram<u64>> {
    let word = |i: usize| -> Option<u32> {
        let b: [u8; 4] = bytes.get(i..i + 4)?.try_into().ok()?;
        Some(u32::from_be_bytes(b))
    };
    if word(0)? == V2_COMPRESSED_COOKIE {
        let payload = usize::try_from(word(4)?).ok()?;
        if bytes.len() != payload.checked_add(8)? {
            return None;
        }
    }
    // The deserializer returns errors for malformed input; the unwind guard keeps a reader
    // alive should some corrupt input reach a panic inside the library all the same.
    panic::catch_unwind(AssertUnwindSafe(|| {
        Deserializer::new()
            .deserialize::<u64, _>(&mut &bytes[..])
            .ok()
    }))
    .ok()
    .flatten()
}

/// Reads a latency log. Fails only if the file cannot be read; lines that cannot be used
/// (a truncated or corrupt last line, for example) are skipped and counted.
pub fn read_log(path: &Path) -> Result<LogContents, ReadLogError> {
    let bytes = std::fs::read(path).map_err(|source| ReadLogError::Io {
        path: path.to_owned(),
        source,
    })?;
    Ok(LogContents::parse(path, &bytes))
}

/// An empty histogram to merge into: the log's bounds, resizing for foreign logs whose
/// histograms reach higher.
fn merge_target() -> Histogram<u64> {
    let mut h = super::new_histogram::<u64>();
    h.auto(true);
    h
}

/// All intervals of `tag` in all `logs` merged into one histogram, or `None` if no log has
/// the tag.
pub fn merge_tag(logs: &[LogContents], tag: &str) -> Option<Histogram<u64>> {
    let mut merged: Option<Histogram<u64>> = None;
    for log in logs {
        if let Some(intervals) = log.tags.get(tag) {
            let target = merged.get_or_insert_with(merge_target);
            for interval in intervals {
                // Cannot fail: the target resizes to any value.
                let _ = target.add(&interval.histogram);
            }
        }
    }
    merged
}

/// Every tag of all `logs`, each merged over all intervals and files.
pub fn merge_all(logs: &[LogContents]) -> BTreeMap<String, Histogram<u64>> {
    let tags: BTreeSet<&String> = logs.iter().flat_map(|l| l.tags.keys()).collect();
    tags.into_iter()
        .filter_map(|t| Some((t.clone(), merge_tag(logs, t)?)))
        .collect()
}
