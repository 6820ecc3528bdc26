//! The latency report of a run, made from the processes' interval logs
//! (`DIR/latency/<process>.hlog`, written by [`runtime::latency`]).
//!
//! [`report`] reads every log, merges each hop over all its intervals and files (the five
//! srp-tx processes each log `tx_write`), and writes next to the logs:
//!
//! * `DIR/latency/<hop>.hgrm` for every tag: the percentile distribution in the text format
//!   of HdrHistogram's `outputPercentileDistribution` (5 ticks per half distance), with
//!   **values in microseconds** (the logs hold nanoseconds; the output scaling ratio is
//!   1000), so the files load into HdrHistogram's plotter as they are;
//! * `DIR/latency/latency.svg`: latency by percentile, one line per hop, x on HdrHistogram's
//!   percentile scale (`1/(1-p)`, log), y in µs (log);
//! * `DIR/latency/waterfall.svg`: where the time goes from capture to the robot, each hop's
//!   p50 and p99 stacked in pipeline order, and the whole-path hops as measured.
//!
//! It returns a [`LatencyReport`]: a table for the screen ([`LatencyReport::table`]) and the
//! `latency` part of `summary.json` ([`LatencyReport::summary_json`]), all in µs.
//!
//! Tags starting with [`LOOP_PREFIX`] are the lateness of a periodic loop (`loop.physics`:
//! how late each iteration woke); they make the `loops` section, not hops. Period and
//! overruns come from the processes' exit reports: [`LatencyReport::set_loop_timing`] adds
//! them.
//!
//! Coordinated-omission correction is reported, never silent: a hop is corrected if its
//! log marks it (the recorder used `record_corrected`) or the caller says the values were
//! corrected ([`ReportOptions::co_corrected`]).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use hdrhistogram::Histogram;
use runtime::latency::{self, LatencyStats, LogContents};
use serde::{Deserialize, Serialize};
use shared_types::reports::{ExitReport, LoopStats};

use crate::summary::{CoordinatedOmission, LatencySummary, LoopSummary, RecordingSummary};

pub use shared_types::hops::{END_TO_END, LOOP_PREFIX, PIPELINE};

mod hgrm;
pub use hgrm::{percentile_distribution, percentile_rows, PercentileRow};

/// Nanoseconds per output unit: every report value is in microseconds.
pub const US_SCALING: f64 = 1000.0;

/// Percentile ticks per half distance of the `.hgrm` output (HdrHistogram's default).
pub const TICKS_PER_HALF_DISTANCE: u32 = 5;

/// The file name of the plot.
pub const SVG_NAME: &str = "latency.svg";

/// The file name of the waterfall.
pub const WATERFALL_NAME: &str = "waterfall.svg";

/// Errors of [`report`].
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// `DIR/latency/` exists but cannot be listed.
    #[error("listing {path}: {source}")]
    List {
        /// The folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A log could not be read.
    #[error(transparent)]
    Read(#[from] latency::ReadLogError),
}

/// What the caller knows that the logs cannot say.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReportOptions {
    /// The recorded values were already corrected for coordinated omission (for example
    /// measured against the intended send time); every hop is reported as corrected.
    pub co_corrected: bool,
}

/// Percentiles of one histogram, in µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest value (to the histogram's resolution).
    pub max: f64,
    /// Number of values.
    pub count: u64,
}

impl Percentiles {
    /// The percentiles of `h` (values in ns) in µs; all zero if `h` is empty.
    pub fn of(h: &Histogram<u64>) -> Percentiles {
        if h.is_empty() {
            return Percentiles::default();
        }
        let us = |q: f64| h.value_at_quantile(q) as f64 / US_SCALING;
        Percentiles {
            p50: us(0.5),
            p90: us(0.9),
            p99: us(0.99),
            p999: us(0.999),
            max: h.max() as f64 / US_SCALING,
            count: h.len(),
        }
    }
}

/// One hop over the whole run.
#[derive(Debug, Clone)]
pub struct HopReport {
    /// The tag.
    pub name: String,
    /// Its percentiles, µs.
    pub stats: Percentiles,
    /// Whether its values are corrected for coordinated omission.
    pub co_corrected: bool,
    /// The processes that logged it.
    pub processes: Vec<String>,
    /// All its values, ns.
    pub histogram: Histogram<u64>,
}

/// The lateness of one periodic loop (how late each iteration started against its
/// deadline), µs, and what the process reports about the loop.
#[derive(Debug, Clone, Serialize)]
pub struct LoopReport {
    /// The loop, without [`LOOP_PREFIX`] (`physics` for the tag `loop.physics`).
    pub name: String,
    /// Lateness percentiles and count, and the period in µs and overruns (iterations that
    /// missed their deadline) if known ([`LatencyReport::set_loop_timing`]): its entry in
    /// `summary.json`'s `loops`.
    #[serde(flatten)]
    pub stats: LoopSummary,
    /// Whether the lateness is corrected for coordinated omission.
    pub co_corrected: bool,
    /// All its lateness values, ns (empty for a loop known only from
    /// [`LatencyReport::set_loop_timing`]).
    #[serde(skip)]
    pub histogram: Histogram<u64>,
}

/// The latency report of a run.
#[derive(Debug, Clone)]
pub struct LatencyReport {
    /// `DIR/latency/`.
    pub dir: PathBuf,
    /// The logs read.
    pub logs: Vec<PathBuf>,
    /// Hops: the pipeline's in [`PIPELINE`] order, then others by name.
    pub hops: Vec<HopReport>,
    /// Loops, by name.
    pub loops: Vec<LoopReport>,
    /// The caller declared all values corrected ([`ReportOptions::co_corrected`]).
    pub co_corrected_by_caller: bool,
    /// Log lines skipped as truncated or corrupt, over all logs.
    pub skipped_lines: usize,
    /// The logs' counters, summed (from writers that closed cleanly).
    pub recording: LatencyStats,
    /// The files written.
    pub written: Vec<PathBuf>,
    /// The files that could not be written, each with why.
    pub unwritten: Vec<String>,
}

impl LatencyReport {
    /// The hop named `name`.
    pub fn hop(&self, name: &str) -> Option<&HopReport> {
        self.hops.iter().find(|h| h.name == name)
    }

    /// Whether any hop or loop is corrected for coordinated omission.
    pub fn co_corrected(&self) -> bool {
        self.co_corrected_by_caller
            || self.hops.iter().any(|h| h.co_corrected)
            || self.loops.iter().any(|l| l.co_corrected)
    }

    /// The names of the corrected hops and loops (loops with their tag).
    pub fn co_corrected_tags(&self) -> Vec<String> {
        let hops = self.hops.iter().filter(|h| h.co_corrected);
        let loops = self.loops.iter().filter(|l| l.co_corrected);
        hops.map(|h| h.name.clone())
            .chain(loops.map(|l| format!("{LOOP_PREFIX}{}", l.name)))
            .collect()
    }

    /// Adds the period (µs) and overrun count of loop `name` (without [`LOOP_PREFIX`]);
    /// a loop without lateness values is added. Returns the loop.
    pub fn set_loop_timing(&mut self, name: &str, period_us: f64, overruns: u64) -> &LoopReport {
        let i = match self.loops.iter().position(|l| l.name == name) {
            Some(i) => i,
            None => {
                self.loops.push(LoopReport {
                    name: name.to_owned(),
                    stats: LoopSummary::default(),
                    co_corrected: self.co_corrected_by_caller,
                    histogram: latency::new_histogram(),
                });
                self.loops.sort_by(|a, b| a.name.cmp(&b.name));
                self.loops.iter().position(|l| l.name == name).unwrap_or(0)
            }
        };
        let l = &mut self.loops[i];
        l.stats.period = Some(period_us);
        l.stats.overruns = Some(overruns);
        l
    }

    /// A sentence on coordinated-omission correction, for the screen.
    pub fn co_statement(&self) -> String {
        if self.co_corrected_by_caller {
            "coordinated-omission correction: applied to all values (declared by the caller)"
                .to_owned()
        } else if self.co_corrected() {
            format!(
                "coordinated-omission correction: applied to {} (record_corrected); \
                 other hops as measured",
                self.co_corrected_tags().join(", ")
            )
        } else {
            "coordinated-omission correction: not applied (values as measured; stalls may \
             be under-represented)"
                .to_owned()
        }
    }

    /// The report as a table for the screen, µs.
    pub fn table(&self) -> String {
        let mut s = String::new();
        if self.logs.is_empty() {
            let _ = writeln!(s, "latency: no logs in {}", self.dir.display());
            return s;
        }
        let _ = writeln!(
            s,
            "latency (µs) from {} logs in {}",
            self.logs.len(),
            self.dir.display()
        );
        let _ = writeln!(
            s,
            "{:<22} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "hop", "p50", "p90", "p99", "p99.9", "max", "count"
        );
        for h in &self.hops {
            let p = &h.stats;
            let mark = if h.co_corrected && !self.co_corrected_by_caller {
                "*"
            } else {
                ""
            };
            let _ = writeln!(
                s,
                "{:<22} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>10}",
                format!("{}{mark}", h.name),
                p.p50,
                p.p90,
                p.p99,
                p.p999,
                p.max,
                p.count
            );
        }
        if !self.loops.is_empty() {
            let _ = writeln!(
                s,
                "{:<22} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
                "loop lateness", "p50", "p99", "max", "count", "period", "overruns"
            );
            for l in &self.loops {
                let mark = if l.co_corrected && !self.co_corrected_by_caller {
                    "*"
                } else {
                    ""
                };
                let period = l.stats.period.map_or("-".to_owned(), |p| format!("{p:.1}"));
                let overruns = l.stats.overruns.map_or("-".to_owned(), |o| o.to_string());
                let _ = writeln!(
                    s,
                    "{:<22} {:>10.1} {:>10.1} {:>10.1} {:>10} {:>10} {:>10}",
                    format!("{}{mark}", l.name),
                    l.stats.p50,
                    l.stats.p99,
                    l.stats.max,
                    l.stats.count,
                    period,
                    overruns
                );
            }
        }
        let _ = writeln!(s, "{}", self.co_statement());
        if self.co_corrected() && !self.co_corrected_by_caller {
            let _ = writeln!(s, "* corrected for coordinated omission");
        }
        if self.skipped_lines > 0 {
            let _ = writeln!(
                s,
                "{} log lines skipped (truncated or corrupt)",
                self.skipped_lines
            );
        }
        if self.recording.intervals_merged > 0 || self.recording.values_saturated > 0 {
            let _ = writeln!(
                s,
                "recording: {} intervals merged (writer behind), {} values saturated at 60 s",
                self.recording.intervals_merged, self.recording.values_saturated
            );
        }
        s
    }

    /// The `latency_us` and `loops` sections of `summary.json`, µs:
    /// `{"unit": "us", "end_to_end": {p50, p90, p99, p999, max, count} | null,
    ///   "hops": {"<hop>": {...}}, "coordinated_omission": {"corrected": bool, "tags": [...],
    ///   "declared_by_caller": bool}, "recording": {...}}` and
    /// `{"<loop>": {p50, p99, max, count, period, overruns}}`.
    pub fn summary(&self) -> (LatencySummary, BTreeMap<String, LoopSummary>) {
        let loops = self
            .loops
            .iter()
            .map(|l| (l.name.clone(), l.stats))
            .collect();
        let latency = LatencySummary {
            unit: "us".into(),
            end_to_end: self.hop(END_TO_END).map(|h| h.stats),
            hops: self
                .hops
                .iter()
                .map(|h| (h.name.clone(), h.stats))
                .collect(),
            coordinated_omission: CoordinatedOmission {
                corrected: self.co_corrected(),
                tags: self.co_corrected_tags(),
                declared_by_caller: self.co_corrected_by_caller,
            },
            recording: RecordingSummary {
                logs: self.logs.len(),
                skipped_lines: self.skipped_lines as u64,
                intervals_written: self.recording.intervals_written,
                intervals_merged: self.recording.intervals_merged,
                values_saturated: self.recording.values_saturated,
            },
        };
        (latency, loops)
    }
}

/// The position of `name` in report order: the pipeline's hops first, in order, then the
/// rest by name.
fn order_key(name: &str) -> (usize, &str) {
    match PIPELINE.iter().position(|&p| p == name) {
        Some(i) => (i, ""),
        None => (PIPELINE.len(), name),
    }
}

/// Sorts tag names in report order.
pub fn order_hops<S: AsRef<str>>(names: &mut [S]) {
    names.sort_by(|a, b| order_key(a.as_ref()).cmp(&order_key(b.as_ref())));
}

/// Reads the logs in `dir/latency/` and builds the report without writing anything. A
/// missing `dir/latency/` gives an empty report.
pub fn analyse(dir: &Path, options: &ReportOptions) -> Result<LatencyReport, ReportError> {
    let folder = dir.join(latency::LOG_DIR);
    let mut paths = Vec::new();
    match std::fs::read_dir(&folder) {
        Ok(entries) => {
            for entry in entries {
                let entry = entry.map_err(|source| ReportError::List {
                    path: folder.clone(),
                    source,
                })?;
                let path = entry.path();
                let is_log =
                    path.extension().and_then(|e| e.to_str()) == Some(latency::LOG_EXTENSION);
                if is_log && path.is_file() {
                    paths.push(path);
                }
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(source) => {
            return Err(ReportError::List {
                path: folder,
                source,
            })
        }
    }
    paths.sort();
    let mut logs = Vec::with_capacity(paths.len());
    for p in &paths {
        logs.push(latency::read_log(p)?);
    }
    Ok(build(folder, paths, &logs, options))
}

fn process_name(log: &LogContents) -> String {
    log.process.clone().unwrap_or_else(|| {
        log.path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    })
}

fn build(
    folder: PathBuf,
    paths: Vec<PathBuf>,
    logs: &[LogContents],
    options: &ReportOptions,
) -> LatencyReport {
    let merged = latency::merge_all(logs);
    let mut recording = LatencyStats::default();
    for log in logs {
        if let Some(s) = &log.stats {
            recording.add(s);
        }
    }
    let corrected =
        |tag: &str| options.co_corrected || logs.iter().any(|l| l.corrected_tags.contains(tag));
    let mut names: Vec<&String> = merged.keys().collect();
    order_hops(&mut names);
    let mut hops = Vec::new();
    let mut loops = Vec::new();
    for name in names {
        let h = &merged[name];
        if h.is_empty() {
            // A hop its process never used in this run (e.g. a poll loop in event mode).
            continue;
        }
        if let Some(loop_name) = name.strip_prefix(LOOP_PREFIX) {
            let p = Percentiles::of(h);
            loops.push(LoopReport {
                name: loop_name.to_owned(),
                stats: LoopSummary {
                    p50: p.p50,
                    p99: p.p99,
                    max: p.max,
                    count: p.count,
                    period: None,
                    overruns: None,
                },
                co_corrected: corrected(name),
                histogram: h.clone(),
            });
            continue;
        }
        let mut processes: Vec<String> = logs
            .iter()
            .filter(|l| l.tags.contains_key(name.as_str()))
            .map(process_name)
            .collect();
        processes.dedup();
        hops.push(HopReport {
            name: name.clone(),
            stats: Percentiles::of(h),
            co_corrected: corrected(name),
            processes,
            histogram: h.clone(),
        });
    }
    loops.sort_by(|a, b| a.name.cmp(&b.name));
    LatencyReport {
        dir: folder,
        logs: paths,
        hops,
        loops,
        co_corrected_by_caller: options.co_corrected,
        skipped_lines: logs.iter().map(|l| l.skipped.len()).sum(),
        recording,
        written: Vec::new(),
        unwritten: Vec::new(),
    }
}

/// Builds the report ([`analyse`]) and writes `DIR/latency/<tag>.hgrm` for every tag and
/// `DIR/latency/latency.svg` (owner-only, atomically). With no logs, writes nothing.
pub fn report(dir: &Path, options: &ReportOptions) -> Result<LatencyReport, ReportError> {
    let mut r = analyse(dir, options)?;
    if r.logs.is_empty() {
        return Ok(r);
    }
    // A file that cannot be written (a full disk) is left out, whole or absent, and named in
    // `unwritten`; the others are still written.
    let mut unwritten = Vec::new();
    let mut write = |path: PathBuf, text: &str| -> Option<PathBuf> {
        match runtime::report::write_atomic(&path, text.as_bytes()) {
            Ok(()) => Some(path),
            Err(e) => {
                unwritten.push(format!("{}: {e}", path.display()));
                None
            }
        }
    };
    let mut files: BTreeMap<String, &Histogram<u64>> = BTreeMap::new();
    for h in &r.hops {
        files.insert(h.name.clone(), &h.histogram);
    }
    for l in &r.loops {
        files.insert(format!("{LOOP_PREFIX}{}", l.name), &l.histogram);
    }
    let mut written = Vec::new();
    for (tag, h) in &files {
        let path = r.dir.join(format!("{}.hgrm", file_stem(tag)));
        written.extend(write(path, &percentile_distribution(h, US_SCALING)));
    }
    let plotted: Vec<(&str, &Histogram<u64>)> = r
        .hops
        .iter()
        .map(|h| (h.name.as_str(), &h.histogram))
        .collect();
    let run = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let title = if run.is_empty() {
        "Latency by percentile".to_owned()
    } else {
        format!("Latency by percentile — {run}")
    };
    let subtitle = format!("{} logs; {}", r.logs.len(), short_co_statement(&r));
    let svg = svg_plot(&plotted, &title, &subtitle);
    written.extend(write(r.dir.join(SVG_NAME), &svg));
    let title = title.replace("Latency by percentile", "Where the time goes");
    written.extend(write(
        r.dir.join(WATERFALL_NAME),
        &waterfall(&plotted, &title, &subtitle),
    ));
    r.written = written;
    r.unwritten = unwritten;
    Ok(r)
}

/// The plot's statement on coordinated-omission correction (of the plotted hops).
fn short_co_statement(r: &LatencyReport) -> String {
    let corrected: Vec<&str> = r
        .hops
        .iter()
        .filter(|h| h.co_corrected)
        .map(|h| h.name.as_str())
        .collect();
    if r.co_corrected_by_caller {
        "all values corrected for coordinated omission".to_owned()
    } else if corrected.is_empty() {
        "not corrected for coordinated omission".to_owned()
    } else {
        format!(
            "corrected for coordinated omission: {}",
            corrected.join(", ")
        )
    }
}

/// A tag as a file name: characters other than letters, digits, `.`, `_` and `-` become
/// `_`; the empty tag is `untagged`.
pub fn file_stem(tag: &str) -> String {
    if tag.is_empty() {
        return "untagged".to_owned();
    }
    let s: String = tag
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.starts_with('.') {
        format!("_{s}")
    } else {
        s
    }
}

// ----- The plot -----

/// An SVG plot of latency by percentile ([`charts::percentile`]): one line per hop (values
/// in ns), x on HdrHistogram's percentile scale (1/(1-p), log, 0 % … 99.999 %), y in µs
/// (log), the end-to-end line thicker, with a legend giving each hop's p99.
pub fn svg_plot(hops: &[(&str, &Histogram<u64>)], title: &str, subtitle: &str) -> String {
    let lines: Vec<charts::percentile::Line<'_>> = hops
        .iter()
        .map(|(name, h)| charts::percentile::Line {
            name,
            points: charts::percentile::line_points(h.len(), h.max() as f64 / US_SCALING, |q| {
                h.value_at_quantile(q) as f64 / US_SCALING
            }),
            p99_us: Percentiles::of(h).p99,
            width: if *name == END_TO_END { 3.5 } else { 2.0 },
        })
        .collect();
    charts::percentile::render(&lines, title, subtitle)
}

/// The waterfall ([`charts::waterfall`]) of the hops from capture to the robot: every hop of
/// [`PIPELINE`] but the whole-path ones stacked (a hop without values still gets its row),
/// then those measured from capture.
pub fn waterfall(hops: &[(&str, &Histogram<u64>)], title: &str, subtitle: &str) -> String {
    let row = |name: &'static str| {
        let p = hops
            .iter()
            .find(|(n, h)| *n == name && !h.is_empty())
            .map(|(_, h)| Percentiles::of(h));
        charts::waterfall::Row {
            name,
            p50_us: p.as_ref().map_or(f64::NAN, |p| p.p50),
            p99_us: p.as_ref().map_or(f64::NAN, |p| p.p99),
        }
    };
    let whole = [END_TO_END, shared_types::hops::CAPTURE_TO_ROBOT];
    let stacked: Vec<_> = PIPELINE
        .iter()
        .filter(|n| !whole.contains(n))
        .map(|n| row(n))
        .collect();
    let totals: Vec<_> = whole.iter().map(|n| row(n)).collect();
    charts::waterfall::render(&stacked, &totals, title, subtitle)
}

/// The part of an exit report this reads: its loop's counters.
#[derive(Deserialize)]
struct LoopOf {
    #[serde(rename = "loop")]
    loop_stats: LoopStats,
}

/// The latency report of a run folder ([`report`]), with each loop's period and overruns
/// taken from the run's config (`DIR/stack.toml`) and the processes' exit reports
/// (`DIR/proc/<name>.json`) where those exist. Used at the end of `soccer run` and by
/// `soccer report DIR`, so both print the same table.
pub fn run_report(dir: &Path) -> Result<LatencyReport, ReportError> {
    let mut r = report(dir, &ReportOptions::default())?;
    let Ok(config) = runtime::config::StackConfig::load(&dir.join("stack.toml")) else {
        return Ok(r);
    };
    let overruns = |prefix: &str| -> Option<u64> {
        let mut total = None;
        for entry in std::fs::read_dir(dir.join("proc")).ok()?.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let Some(stem) = name.strip_suffix(".json") else {
                continue;
            };
            if stem == prefix
                || stem
                    .strip_prefix(prefix)
                    .is_some_and(|r| r.starts_with('-'))
            {
                let report: Option<ExitReport<LoopOf>> = std::fs::read(entry.path())
                    .ok()
                    .and_then(|b| serde_json::from_slice(&b).ok());
                if let Some(l) = report.and_then(|r| r.body) {
                    *total.get_or_insert(0) += l.loop_stats.overruns;
                }
            }
        }
        total
    };
    let loops = [
        (
            "physics",
            "field-sim",
            1e6 / f64::from(config.physics.rate_hz),
        ),
        ("control", "control", config.control.tick_ms * 1e3),
        ("srp-tx", "srp-tx", config.srp.cycle_ms * 1e3),
    ];
    for (name, process, period_us) in loops {
        if let Some(n) = overruns(process) {
            r.set_loop_timing(name, period_us, n);
        }
    }
    Ok(r)
}

/// `soccer report DIR`: prints the table and writes the files; exit code 0, or 1 with the
/// reason (a missing folder, an unreadable log).
pub fn report_command(dir: &Path) -> i32 {
    if !dir.join(latency::LOG_DIR).is_dir() {
        log::error!(
            "{} has no {}/ folder: not the report folder of a run",
            dir.display(),
            latency::LOG_DIR
        );
        return 1;
    }
    match run_report(dir) {
        Ok(r) => {
            print!("{}", r.table());
            for path in &r.written {
                println!("wrote {}", path.display());
            }
            for what in &r.unwritten {
                log::error!("not written: {what}");
            }
            i32::from(!r.unwritten.is_empty())
        }
        Err(e) => {
            log::error!("{e}");
            1
        }
    }
}

#[cfg(test)]
mod tests;
