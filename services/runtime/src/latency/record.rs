//! The recording side: [`LatencyLog`] (the file and its writer thread) and [`Recorder`] (one
//! per measuring thread). See the module documentation of [`crate::latency`].

use std::collections::HashSet;
use std::fs::{File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use crossbeam_channel::{self as channel, Receiver, Sender, TrySendError};
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::Histogram;

use super::{new_histogram, HIGHEST_NS, INTERVAL_NS, LOG_DIR, LOG_EXTENSION, MAX_VALUE_DIVISOR};

/// Spare histograms per hop by default: one can wait in the writer's queue while the other
/// is ready for the next swap.
pub const DEFAULT_SPARES: usize = 2;

/// Capacity of the channel from the recorders to the writer, in intervals. It is allocated
/// once, when the log is created.
const QUEUE_INTERVALS: usize = 1024;

/// Capacity of the line buffer of the writer (one line is flushed as soon as it is complete).
const LINE_BUFFER_BYTES: usize = 64 * 1024;

/// Errors of [`LatencyLog::create`], [`LatencyLog::recorder`] and [`LatencyLog::close`].
#[derive(Debug, thiserror::Error)]
pub enum LatencyError {
    /// The process name cannot be a file name (empty, `.`/`..`, or contains `/` or NUL).
    #[error("invalid process name {0:?} for a latency log")]
    InvalidProcess(String),
    /// `DIR/latency/` could not be created.
    #[error("creating {path}: {source}")]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// The log file could not be opened or its header written.
    #[error("writing {path}: {source}")]
    Open {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// The writer thread could not be started.
    #[error("starting the latency writer thread: {0}")]
    Spawn(io::Error),
    /// A recorder was asked for no hops.
    #[error("a latency recorder needs at least one hop")]
    NoHops,
    /// A hop name is empty or contains a character a tag cannot hold (`,`, space, CR, LF).
    #[error("invalid hop name {0:?}: tags must be non-empty, without ',', ' ', CR or LF")]
    InvalidHop(String),
    /// Writing intervals failed (the first error; later intervals were still attempted).
    #[error("writing {path}: {source} ({count} intervals not written)")]
    Write {
        /// The log file.
        path: PathBuf,
        /// The first error.
        source: io::Error,
        /// How many intervals failed.
        count: u64,
    },
    /// The writer thread panicked.
    #[error("the latency writer thread of {0} panicked")]
    WriterPanicked(PathBuf),
}

pub use shared_types::reports::LatencyStats;

/// The `#[LatencyStats: ...]` comment body: a log's counters, its last line.
pub(crate) fn stats_comment(s: LatencyStats) -> String {
    format!(
        "[LatencyStats: intervals_written={} intervals_merged={} values_saturated={} \
         bad_hop={} write_errors={}]",
        s.intervals_written, s.intervals_merged, s.values_saturated, s.bad_hop, s.write_errors
    )
}

/// Parses the body of a `#[LatencyStats: ...]` comment (without `#`).
pub(crate) fn parse_stats_comment(line: &str) -> Option<LatencyStats> {
    let body = line.strip_prefix("[LatencyStats: ")?.strip_suffix(']')?;
    let mut s = LatencyStats::default();
    for field in body.split(' ') {
        let (key, value) = field.split_once('=')?;
        let value: u64 = value.parse().ok()?;
        match key {
            "intervals_written" => s.intervals_written = value,
            "intervals_merged" => s.intervals_merged = value,
            "values_saturated" => s.values_saturated = value,
            "bad_hop" => s.bad_hop = value,
            "write_errors" => s.write_errors = value,
            _ => {}
        }
    }
    Some(s)
}

#[derive(Default)]
struct SharedStats {
    intervals_written: AtomicU64,
    intervals_merged: AtomicU64,
    values_saturated: AtomicU64,
    bad_hop: AtomicU64,
    write_errors: AtomicU64,
}

impl SharedStats {
    fn snapshot(&self) -> LatencyStats {
        LatencyStats {
            intervals_written: self.intervals_written.load(Ordering::Relaxed),
            intervals_merged: self.intervals_merged.load(Ordering::Relaxed),
            values_saturated: self.values_saturated.load(Ordering::Relaxed),
            bad_hop: self.bad_hop.load(Ordering::Relaxed),
            write_errors: self.write_errors.load(Ordering::Relaxed),
        }
    }
}

/// One finished interval of one hop, on its way to the writer.
struct Filled {
    tag: &'static str,
    start_ns: u64,
    end_ns: u64,
    corrected: bool,
    /// `None` for an interval without samples (the writer logs its own empty histogram, so
    /// the recorder keeps its current one and needs no spare).
    hist: Option<Histogram<u32>>,
    /// Where the writer returns `hist` once it is reset; `None` when the recorder is done.
    recycle: Option<Sender<Histogram<u32>>>,
}

/// The time source of a recorder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// `CLOCK_MONOTONIC` ([`shared_types::time::monotonic_ns`]): `tick` and `finish` must be
    /// given times of this clock. Dropping an unfinished recorder reads it.
    Monotonic,
    /// Times supplied by the caller only, starting at the given ns (tests, replays). Dropping
    /// an unfinished recorder ends its last interval at the last time given to `tick`.
    Manual {
        /// The start of the first interval.
        start_ns: u64,
    },
}

/// How a [`Recorder`] is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecorderOptions {
    /// Spare histograms per hop (at least 1; more absorb a slower writer).
    pub spares_per_hop: usize,
    /// The time source.
    pub clock: Clock,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        RecorderOptions {
            spares_per_hop: DEFAULT_SPARES,
            clock: Clock::Monotonic,
        }
    }
}

/// The latency log of one process: `DIR/latency/<process>.hlog` and its writer thread.
///
/// `LatencyLog` is `Sync`: recorders can be taken from any thread. Call [`LatencyLog::close`]
/// after every recorder is finished or dropped; it waits for them (the writer ends when the
/// last recorder is gone). Dropping a `LatencyLog` without `close` lets the writer run on
/// until the recorders are gone.
pub struct LatencyLog {
    path: PathBuf,
    monotonic_base_ns: u64,
    tx: Sender<Filled>,
    writer: JoinHandle<Result<(), (io::Error, u64)>>,
    stats: Arc<SharedStats>,
}

impl std::fmt::Debug for LatencyLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LatencyLog")
            .field("path", &self.path)
            .field("monotonic_base_ns", &self.monotonic_base_ns)
            .finish_non_exhaustive()
    }
}

/// The path of the latency log of `process` in the run folder `dir`.
pub(crate) fn log_path(dir: &Path, process: &str) -> PathBuf {
    dir.join(LOG_DIR).join(format!("{process}.{LOG_EXTENSION}"))
}

fn valid_process(process: &str) -> bool {
    !process.is_empty()
        && process != "."
        && process != ".."
        && !process.contains('/')
        && !process.contains('\0')
}

fn valid_hop(hop: &str) -> bool {
    !hop.is_empty() && Tag::new(hop).is_some()
}

impl LatencyLog {
    /// Creates `dir/latency/` (0700) and `dir/latency/<process>.hlog` (0600, appended to if
    /// it exists), writes the header, and starts the writer thread. Uses the clocks now.
    pub fn create(dir: &Path, process: &str) -> Result<LatencyLog, LatencyError> {
        // Read both clocks back to back: the pair maps monotonic times to wall-clock times.
        let monotonic_ns = shared_types::time::monotonic_ns();
        let realtime = SystemTime::now();
        Self::create_at(dir, process, monotonic_ns, realtime)
    }

    /// [`LatencyLog::create`] with the clocks given: `monotonic_base_ns` is the
    /// `CLOCK_MONOTONIC` time that corresponds to `realtime` (the `StartTime`/`BaseTime`).
    pub fn create_at(
        dir: &Path,
        process: &str,
        monotonic_base_ns: u64,
        realtime: SystemTime,
    ) -> Result<LatencyLog, LatencyError> {
        if !valid_process(process) {
            return Err(LatencyError::InvalidProcess(process.to_owned()));
        }
        let folder = dir.join(LOG_DIR);
        crate::report::create_private_dir(&folder).map_err(|source| LatencyError::CreateDir {
            path: folder.clone(),
            source,
        })?;
        let path = log_path(dir, process);
        let open_err = |source| LatencyError::Open {
            path: path.clone(),
            source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .append(true)
            .create(true)
            .mode(0o600)
            .open(&path)
            .map_err(open_err)?;
        let header = header(process, monotonic_base_ns, realtime);
        // A previous log killed mid-line: end its line so the new header stands alone.
        let mut prefix = "";
        let len = file.metadata().map_err(open_err)?.len();
        if len > 0 {
            let mut last = [0u8; 1];
            file.seek(SeekFrom::Start(len - 1)).map_err(open_err)?;
            file.read_exact(&mut last).map_err(open_err)?;
            if last[0] != b'\n' {
                prefix = "\n";
            }
        }
        file.write_all(format!("{prefix}{header}").as_bytes())
            .map_err(open_err)?;

        let (tx, rx) = channel::bounded(QUEUE_INTERVALS);
        let stats = Arc::new(SharedStats::default());
        let writer_stats = Arc::clone(&stats);
        let writer = std::thread::Builder::new()
            .name(format!("latency-{process}"))
            .spawn(move || run_writer(file, rx, monotonic_base_ns, writer_stats))
            .map_err(LatencyError::Spawn)?;
        Ok(LatencyLog {
            path,
            monotonic_base_ns,
            tx,
            writer,
            stats,
        })
    }

    /// The log file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The `CLOCK_MONOTONIC` ns that interval timestamp 0 of this log stands for.
    pub fn monotonic_base_ns(&self) -> u64 {
        self.monotonic_base_ns
    }

    /// The counters so far (recorders publish theirs at each interval boundary).
    pub fn stats(&self) -> LatencyStats {
        self.stats.snapshot()
    }

    /// A recorder for `hops` (indices into `hops` name them in [`Recorder::record`]) on
    /// `CLOCK_MONOTONIC`, with [`DEFAULT_SPARES`] spares per hop. Allocates all its histograms.
    pub fn recorder(&self, hops: &'static [&'static str]) -> Result<Recorder, LatencyError> {
        self.recorder_with(hops, RecorderOptions::default())
    }

    /// A recorder for `hops` built as `options` say.
    pub fn recorder_with(
        &self,
        hops: &'static [&'static str],
        options: RecorderOptions,
    ) -> Result<Recorder, LatencyError> {
        if hops.is_empty() {
            return Err(LatencyError::NoHops);
        }
        if let Some(bad) = hops.iter().find(|h| !valid_hop(h)) {
            return Err(LatencyError::InvalidHop((*bad).to_owned()));
        }
        let tx = self.tx.clone();
        let spares = options.spares_per_hop.max(1);
        let owned = hops.len() * (1 + spares);
        let (recycle_tx, recycle_rx) = channel::bounded(owned);
        let mut pool = Vec::with_capacity(owned);
        for _ in 0..hops.len() * spares {
            pool.push(new_histogram());
        }
        let start_ns = match options.clock {
            Clock::Monotonic => shared_types::time::monotonic_ns(),
            Clock::Manual { start_ns } => start_ns,
        };
        let hop_states = hops
            .iter()
            .map(|&tag| HopState {
                tag,
                hist: new_histogram(),
                start_ns,
                corrected: false,
            })
            .collect();
        Ok(Recorder {
            hops: hop_states,
            pool,
            tx,
            recycle_tx,
            recycle_rx,
            deadline_ns: next_boundary(start_ns),
            last_ns: start_ns,
            clock: options.clock,
            local: LatencyStats::default(),
            stats: Arc::clone(&self.stats),
            finished: false,
        })
    }

    /// [`close`](Self::close) for a service at its end: intervals that could not be written
    /// (a full disk) do not fail the service. They are warned about once and stay counted in
    /// `write_errors`, which the exit report carries and `soccer run` lists; only a writer
    /// that panicked is an error.
    pub fn close_counted(self) -> Result<LatencyStats, LatencyError> {
        let stats = Arc::clone(&self.stats);
        match self.close() {
            Err(e @ LatencyError::Write { .. }) => {
                log::warn!("{e}");
                Ok(stats.snapshot())
            }
            other => other,
        }
    }

    /// Waits until every recorder is finished or dropped, then for the writer to write the
    /// last intervals and the stats line, and returns the counters.
    pub fn close(self) -> Result<LatencyStats, LatencyError> {
        let LatencyLog {
            path,
            tx,
            writer,
            stats,
            ..
        } = self;
        // The writer ends when the last sender is gone: this one and the recorders'.
        drop(tx);
        match writer.join() {
            Err(_) => Err(LatencyError::WriterPanicked(path)),
            Ok(Err((source, count))) => Err(LatencyError::Write {
                path,
                source,
                count,
            }),
            Ok(Ok(())) => Ok(stats.snapshot()),
        }
    }
}

/// The header lines of a log (ends with the legend line).
fn header(process: &str, monotonic_base_ns: u64, realtime: SystemTime) -> String {
    let epoch_s = match realtime.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_secs_f64(),
        Err(_) => 0.0,
    };
    format!(
        "#[Logged with soccer-stack runtime::latency]\n\
         #[Histogram log format version 1.3]\n\
         #[Process: {process}]\n\
         #[StartTime: {epoch_s:.3} (seconds since epoch)]\n\
         #[BaseTime: {epoch_s:.3} (seconds since epoch)]\n\
         #[MonotonicBaseNs: {monotonic_base_ns} (CLOCK_MONOTONIC ns at BaseTime; an interval \
         starting at t s began at CLOCK_MONOTONIC ns = MonotonicBaseNs + t * 1e9)]\n\
         #[Values: nanoseconds; histograms cover {low}..{high} ns with {digits} significant \
         digits, larger values saturate; Interval_Max in ms]\n\
         \"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\"Interval_Compressed_Histogram\"\n",
        low = super::LOWEST_NS,
        high = HIGHEST_NS,
        digits = super::SIGNIFICANT_DIGITS,
    )
}

/// The first whole second of the interval grid strictly after `ns`.
fn next_boundary(ns: u64) -> u64 {
    (ns / INTERVAL_NS)
        .saturating_add(1)
        .saturating_mul(INTERVAL_NS)
}

/// The log file written a whole line at a time (appended). A line that does not fit (a full
/// disk) is cut off the file again and dropped, so the file only ever holds whole lines; the
/// error goes to the caller, which counts the interval as not written.
struct WholeLines {
    file: File,
    /// The line being assembled (the interval log writer writes a line in pieces).
    line: Vec<u8>,
    /// Bytes of whole lines in the file.
    len: u64,
}

impl WholeLines {
    fn new(file: File) -> WholeLines {
        let len = file.metadata().map(|m| m.len()).unwrap_or(0);
        WholeLines {
            file,
            line: Vec::with_capacity(LINE_BUFFER_BYTES),
            len,
        }
    }
}

impl Write for WholeLines {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.line.extend_from_slice(buf);
        let Some(end) = self.line.iter().rposition(|&b| b == b'\n') else {
            return Ok(buf.len());
        };
        let written = self.file.write_all(&self.line[..=end]);
        match written {
            Ok(()) => {
                self.len += end as u64 + 1;
                self.line.drain(..=end);
                Ok(buf.len())
            }
            Err(e) => {
                // Whatever part of it reached the file goes again (append mode: the next
                // line starts at the new end).
                let _ = self.file.set_len(self.len);
                self.line.clear();
                Err(e)
            }
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// The writer thread: one line per interval, each flushed when complete. Returns the first
/// write error and how many intervals failed.
fn run_writer(
    file: File,
    rx: Receiver<Filled>,
    monotonic_base_ns: u64,
    stats: Arc<SharedStats>,
) -> Result<(), (io::Error, u64)> {
    crate::rt::helper_thread("latency writer");
    // Compressing and writing allocate; that is this thread's job, not a loop's.
    crate::alloc::exempt_current_thread(crate::alloc::LATENCY_WRITER);
    let mut out = WholeLines::new(file);
    let mut serializer = V2DeflateSerializer::new();
    let mut first_error: Option<io::Error> = None;
    let mut failures: u64 = 0;
    let mut note = |e: io::Error, failures: &mut u64| {
        *failures += 1;
        stats.write_errors.fetch_add(1, Ordering::Relaxed);
        if first_error.is_none() {
            first_error = Some(e);
        }
    };
    let mut log = match IntervalLogWriterBuilder::new()
        .with_max_value_divisor(MAX_VALUE_DIVISOR)
        .begin_log_with(&mut out, &mut serializer)
    {
        Ok(log) => Some(log),
        Err(e) => {
            note(e, &mut failures);
            None
        }
    };
    let empty: Histogram<u32> = new_histogram();
    let mut corrected: HashSet<&'static str> = HashSet::new();
    for msg in rx.iter() {
        let tag = Tag::new(msg.tag);
        if let Some(log) = log.as_mut() {
            if msg.corrected && corrected.insert(msg.tag) {
                let line = format!("[CoordinatedOmissionCorrected: {}]", msg.tag);
                if let Err(e) = log.write_comment(&line) {
                    note(e, &mut failures);
                }
            }
            let start = Duration::from_nanos(msg.start_ns.saturating_sub(monotonic_base_ns));
            let length = Duration::from_nanos(msg.end_ns.saturating_sub(msg.start_ns));
            let hist = msg.hist.as_ref().unwrap_or(&empty);
            match log.write_histogram(hist, start, length, tag) {
                Ok(()) => {
                    stats.intervals_written.fetch_add(1, Ordering::Relaxed);
                }
                Err(e) => note(io::Error::other(e.to_string()), &mut failures),
            }
        } else {
            failures += 1;
            stats.write_errors.fetch_add(1, Ordering::Relaxed);
        }
        if let (Some(mut hist), Some(recycle)) = (msg.hist, msg.recycle) {
            hist.reset();
            // The recycle channel holds every histogram its recorder owns, so it is never
            // full; if the recorder is gone the histogram is simply freed here.
            let _ = recycle.try_send(hist);
        }
    }
    if let Some(mut log) = log {
        let line = stats_comment(stats.snapshot());
        if let Err(e) = log.write_comment(&line) {
            note(e, &mut failures);
        }
    }
    drop(out);
    match first_error {
        Some(e) => Err((e, failures)),
        None => Ok(()),
    }
}

struct HopState {
    tag: &'static str,
    hist: Histogram<u32>,
    start_ns: u64,
    corrected: bool,
}

/// Records the latencies of one thread: for each of its hops a current histogram and
/// spares, all allocated when it is built. `Send`; not shared between threads.
///
/// Call [`Recorder::record`] for every sample and [`Recorder::tick`] once per loop. At the
/// end call [`Recorder::finish`] (or drop it) so the partial last interval is written.
pub struct Recorder {
    hops: Vec<HopState>,
    pool: Vec<Histogram<u32>>,
    tx: Sender<Filled>,
    recycle_tx: Sender<Histogram<u32>>,
    recycle_rx: Receiver<Histogram<u32>>,
    deadline_ns: u64,
    last_ns: u64,
    clock: Clock,
    /// Counters not yet published to the log's shared counters.
    local: LatencyStats,
    stats: Arc<SharedStats>,
    finished: bool,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("hops", &self.hops.iter().map(|h| h.tag).collect::<Vec<_>>())
            .field("deadline_ns", &self.deadline_ns)
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// The index of `hop` among this recorder's hops.
    pub fn hop_index(&self, hop: &str) -> Option<usize> {
        self.hops.iter().position(|h| h.tag == hop)
    }

    /// Records one latency of hop `hop` (an index into the recorder's hops), in ns. Never
    /// allocates; a value above [`HIGHEST_NS`] is recorded as [`HIGHEST_NS`] and counted; an
    /// unknown hop index is ignored and counted.
    #[inline]
    pub fn record(&mut self, hop: usize, value_ns: u64) {
        let value = self.clamp(value_ns);
        match self.hops.get_mut(hop) {
            Some(h) => h.hist.saturating_record(value),
            None => self.local.bad_hop += 1,
        }
    }

    /// Records one latency with coordinated-omission correction: if `value_ns` exceeds
    /// `expected_interval_ns` (the period at which samples should arrive), the samples that a
    /// stall hid are added too (`value - interval`, `value - 2 interval`, … down to
    /// `interval`), as hdrhistogram's `record_correct` does. That costs
    /// `value / interval` increments. `expected_interval_ns == 0` means no correction. The
    /// hop is marked corrected in the log.
    #[inline]
    pub fn record_corrected(&mut self, hop: usize, value_ns: u64, expected_interval_ns: u64) {
        let value = self.clamp(value_ns);
        match self.hops.get_mut(hop) {
            Some(h) => {
                h.corrected = true;
                if h.hist.record_correct(value, expected_interval_ns).is_err() {
                    // Unreachable: every corrected value lies below the clamped `value`.
                    h.hist.saturating_record(value);
                }
            }
            None => self.local.bad_hop += 1,
        }
    }

    #[inline]
    fn clamp(&mut self, value_ns: u64) -> u64 {
        if value_ns > HIGHEST_NS {
            self.local.values_saturated += 1;
            HIGHEST_NS
        } else {
            value_ns
        }
    }

    /// Call once per loop with the current time (of the recorder's [`Clock`]). Until the next
    /// whole second this is a store and a comparison; at the boundary it hands the finished
    /// intervals to the writer without blocking and without allocating.
    #[inline]
    pub fn tick(&mut self, now_ns: u64) {
        self.last_ns = now_ns;
        if now_ns >= self.deadline_ns {
            self.rotate(now_ns);
        }
    }

    #[cold]
    fn rotate(&mut self, now_ns: u64) {
        // Histograms the writer has reset come back here; `pool` has room for all of them.
        while let Ok(h) = self.recycle_rx.try_recv() {
            if self.pool.len() < self.pool.capacity() {
                self.pool.push(h);
            }
        }
        for i in 0..self.hops.len() {
            let hop = &mut self.hops[i];
            if hop.hist.is_empty() {
                let msg = Filled {
                    tag: hop.tag,
                    start_ns: hop.start_ns,
                    end_ns: now_ns,
                    corrected: hop.corrected,
                    hist: None,
                    recycle: None,
                };
                // A full queue only delays an empty interval: the next one covers the time.
                if self.tx.try_send(msg).is_ok() {
                    hop.start_ns = now_ns;
                }
                continue;
            }
            let Some(spare) = self.pool.pop() else {
                self.local.intervals_merged += 1;
                continue;
            };
            let full = std::mem::replace(&mut hop.hist, spare);
            let msg = Filled {
                tag: hop.tag,
                start_ns: hop.start_ns,
                end_ns: now_ns,
                corrected: hop.corrected,
                hist: Some(full),
                recycle: Some(self.recycle_tx.clone()),
            };
            match self.tx.try_send(msg) {
                Ok(()) => hop.start_ns = now_ns,
                Err(TrySendError::Full(msg) | TrySendError::Disconnected(msg)) => {
                    // Take the filled histogram back (nothing was recorded into the spare in
                    // between) and keep accumulating.
                    if let Some(full) = msg.hist {
                        let spare = std::mem::replace(&mut hop.hist, full);
                        self.pool.push(spare);
                    }
                    self.local.intervals_merged += 1;
                }
            }
        }
        self.deadline_ns = next_boundary(now_ns);
        self.publish();
    }

    fn publish(&mut self) {
        let l = std::mem::take(&mut self.local);
        let s = &self.stats;
        if l.intervals_merged > 0 {
            s.intervals_merged
                .fetch_add(l.intervals_merged, Ordering::Relaxed);
        }
        if l.values_saturated > 0 {
            s.values_saturated
                .fetch_add(l.values_saturated, Ordering::Relaxed);
        }
        if l.bad_hop > 0 {
            s.bad_hop.fetch_add(l.bad_hop, Ordering::Relaxed);
        }
    }

    /// Writes the partial last interval of every hop that has samples (ending at `now_ns`)
    /// and publishes the counters. May block briefly on the writer's queue: call it at
    /// shutdown, not in the loop.
    pub fn finish(mut self, now_ns: u64) {
        self.finish_at(now_ns);
    }

    fn finish_at(&mut self, now_ns: u64) {
        if self.finished {
            return;
        }
        self.finished = true;
        for hop in std::mem::take(&mut self.hops) {
            if hop.hist.is_empty() {
                continue;
            }
            let msg = Filled {
                tag: hop.tag,
                start_ns: hop.start_ns,
                end_ns: now_ns.max(hop.start_ns),
                corrected: hop.corrected,
                hist: Some(hop.hist),
                recycle: None,
            };
            // Blocking send: the writer drains the queue; it fails only if the writer is gone.
            let _ = self.tx.send(msg);
        }
        self.publish();
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let now = match self.clock {
            Clock::Monotonic => shared_types::time::monotonic_ns(),
            Clock::Manual { .. } => self.last_ns,
        };
        self.finish_at(now);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_is_shared_and_recorders_move_between_threads() {
        fn send_sync<T: Send + Sync>() {}
        fn send<T: Send>() {}
        send_sync::<LatencyLog>();
        send::<Recorder>();
    }

    #[test]
    fn stats_comment_round_trips() {
        let s = LatencyStats {
            intervals_written: 7,
            intervals_merged: 1,
            values_saturated: 2,
            bad_hop: 3,
            write_errors: 4,
        };
        let line = stats_comment(s);
        assert_eq!(parse_stats_comment(&line), Some(s));
    }

    #[test]
    fn boundaries_are_whole_seconds_after() {
        assert_eq!(next_boundary(0), INTERVAL_NS);
        assert_eq!(next_boundary(INTERVAL_NS - 1), INTERVAL_NS);
        assert_eq!(next_boundary(INTERVAL_NS), 2 * INTERVAL_NS);
        assert_eq!(next_boundary(u64::MAX), u64::MAX);
    }

    #[test]
    fn rejects_bad_names() {
        let dir = tempfile::tempdir().unwrap();
        for bad in ["", ".", "..", "a/b"] {
            assert!(matches!(
                LatencyLog::create(dir.path(), bad),
                Err(LatencyError::InvalidProcess(_))
            ));
        }
        let log = LatencyLog::create(dir.path(), "p").unwrap();
        static EMPTY: [&str; 0] = [];
        static SPACE: [&str; 2] = ["ok", "not ok"];
        static COMMA: [&str; 1] = ["a,b"];
        static BLANK: [&str; 1] = [""];
        assert!(matches!(log.recorder(&EMPTY), Err(LatencyError::NoHops)));
        for hops in [&SPACE[..], &COMMA[..], &BLANK[..]] {
            assert!(matches!(
                log.recorder(hops),
                Err(LatencyError::InvalidHop(_))
            ));
        }
        log.close().unwrap();
    }
}
