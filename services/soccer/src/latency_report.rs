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
//!   percentile scale (`1/(1-p)`, log), y in µs (log).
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
use serde::Serialize;
use serde_json::{json, Value};

pub use shared_types::hops::{END_TO_END, LOOP_PREFIX, PIPELINE};

/// Nanoseconds per output unit: every report value is in microseconds.
pub const US_SCALING: f64 = 1000.0;

/// Percentile ticks per half distance of the `.hgrm` output (HdrHistogram's default).
pub const TICKS_PER_HALF_DISTANCE: u32 = 5;

/// The file name of the plot.
pub const SVG_NAME: &str = "latency.svg";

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
    /// A report file could not be written.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// What the caller knows that the logs cannot say.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReportOptions {
    /// The recorded values were already corrected for coordinated omission (for example
    /// measured against the intended send time); every hop is reported as corrected.
    pub co_corrected: bool,
}

/// Percentiles of one histogram, in µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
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
    /// Median lateness.
    pub p50: f64,
    /// 99th percentile of lateness.
    pub p99: f64,
    /// Largest lateness.
    pub max: f64,
    /// Iterations measured.
    pub count: u64,
    /// The loop's period in µs, if known ([`LatencyReport::set_loop_timing`]).
    pub period: Option<f64>,
    /// Overruns (iterations that missed their deadline), if known.
    pub overruns: Option<u64>,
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
                    p50: 0.0,
                    p99: 0.0,
                    max: 0.0,
                    count: 0,
                    period: None,
                    overruns: None,
                    co_corrected: self.co_corrected_by_caller,
                    histogram: latency::new_histogram(),
                });
                self.loops.sort_by(|a, b| a.name.cmp(&b.name));
                self.loops.iter().position(|l| l.name == name).unwrap_or(0)
            }
        };
        let l = &mut self.loops[i];
        l.period = Some(period_us);
        l.overruns = Some(overruns);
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
                let period = l.period.map_or("-".to_owned(), |p| format!("{p:.1}"));
                let overruns = l.overruns.map_or("-".to_owned(), |o| o.to_string());
                let _ = writeln!(
                    s,
                    "{:<22} {:>10.1} {:>10.1} {:>10.1} {:>10} {:>10} {:>10}",
                    format!("{}{mark}", l.name),
                    l.p50,
                    l.p99,
                    l.max,
                    l.count,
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

    /// The `latency` section of `summary.json`, µs:
    /// `{"unit": "us", "end_to_end": {p50, p90, p99, p999, max, count} | null,
    ///   "hops": {"<hop>": {...}}, "loops": {"<loop>": {p50, p99, max, count, period,
    ///   overruns}}, "coordinated_omission": {"corrected": bool, "tags": [...],
    ///   "declared_by_caller": bool}, "recording": {...}}`.
    pub fn summary_json(&self) -> Value {
        let hops: serde_json::Map<String, Value> = self
            .hops
            .iter()
            .map(|h| (h.name.clone(), percentiles_json(&h.stats)))
            .collect();
        let loops: serde_json::Map<String, Value> = self
            .loops
            .iter()
            .map(|l| {
                (
                    l.name.clone(),
                    json!({
                        "p50": l.p50,
                        "p99": l.p99,
                        "max": l.max,
                        "count": l.count,
                        "period": l.period,
                        "overruns": l.overruns,
                    }),
                )
            })
            .collect();
        let end_to_end = self
            .hop(END_TO_END)
            .map_or(Value::Null, |h| percentiles_json(&h.stats));
        json!({
            "unit": "us",
            "end_to_end": end_to_end,
            "hops": hops,
            "loops": loops,
            "coordinated_omission": {
                "corrected": self.co_corrected(),
                "tags": self.co_corrected_tags(),
                "declared_by_caller": self.co_corrected_by_caller,
            },
            "recording": {
                "logs": self.logs.len(),
                "skipped_lines": self.skipped_lines,
                "intervals_written": self.recording.intervals_written,
                "intervals_merged": self.recording.intervals_merged,
                "values_saturated": self.recording.values_saturated,
            },
        })
    }
}

fn percentiles_json(p: &Percentiles) -> Value {
    json!({
        "p50": p.p50,
        "p90": p.p90,
        "p99": p.p99,
        "p999": p.p999,
        "max": p.max,
        "count": p.count,
    })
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
                p50: p.p50,
                p99: p.p99,
                max: p.max,
                count: p.count,
                period: None,
                overruns: None,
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
    }
}

/// Builds the report ([`analyse`]) and writes `DIR/latency/<tag>.hgrm` for every tag and
/// `DIR/latency/latency.svg` (owner-only, atomically). With no logs, writes nothing.
pub fn report(dir: &Path, options: &ReportOptions) -> Result<LatencyReport, ReportError> {
    let mut r = analyse(dir, options)?;
    if r.logs.is_empty() {
        return Ok(r);
    }
    let write = |path: PathBuf, text: &str| -> Result<PathBuf, ReportError> {
        runtime::report::write_atomic(&path, text.as_bytes()).map_err(|source| {
            ReportError::Write {
                path: path.clone(),
                source,
            }
        })?;
        Ok(path)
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
        written.push(write(path, &percentile_distribution(h, US_SCALING))?);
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
    written.push(write(r.dir.join(SVG_NAME), &svg)?);
    r.written = written;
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

/// One row of a percentile distribution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PercentileRow {
    /// The highest value equivalent to the bucket reached, in the histogram's unit.
    pub value: u64,
    /// The percentile tick, 0 ..= 100.
    pub percentile: f64,
    /// Values up to and including the bucket.
    pub total_count: u64,
}

/// The next percentile tick after `to` (HdrHistogram's `PercentileIterator`): the distance
/// to 100 % is halved again and again, and each half is cut into `ticks_per_half_distance`
/// equal steps.
fn next_tick(to: f64, ticks_per_half_distance: u32) -> f64 {
    let halvings = ((100.0 / (100.0 - to)).ln() / 2f64.ln()) as u32;
    let ticks = f64::from(ticks_per_half_distance) * 2f64.powi(halvings.saturating_add(1) as i32);
    to + 100.0 / ticks
}

/// The rows of `h`'s percentile distribution, computed as the reference implementation
/// (Java `PercentileIterator`) does, in percent units: a row whenever the cumulative
/// percentage reaches the next tick, several per bucket if the bucket spans several ticks;
/// the last bucket gives one row at its tick and one at 100 %. (`Histogram::iter_quantiles`
/// steps in quantile units, whose rounding moves some rows to the next bucket.)
pub fn percentile_rows(h: &Histogram<u64>, ticks_per_half_distance: u32) -> Vec<PercentileRow> {
    let total = h.len();
    let mut rows = Vec::new();
    if total == 0 {
        return rows;
    }
    let ticks = ticks_per_half_distance.max(1);
    let mut to = 0.0_f64;
    let mut cum: u64 = 0;
    for v in h.iter_recorded() {
        cum = cum.saturating_add(v.count_at_value());
        let value = v.value_iterated_to();
        let last = cum >= total;
        while 100.0 * cum as f64 / total as f64 >= to {
            rows.push(PercentileRow {
                value,
                percentile: to,
                total_count: cum,
            });
            if last {
                break;
            }
            let next = next_tick(to, ticks);
            to = if next > to { next } else { 100.0 };
        }
        if last {
            rows.push(PercentileRow {
                value,
                percentile: 100.0,
                total_count: cum,
            });
            break;
        }
    }
    rows
}

/// The percentile distribution of `h` in the text format of HdrHistogram's
/// `outputPercentileDistribution`: values divided by `value_scaling` (1000 turns ns into
/// µs), [`TICKS_PER_HALF_DISTANCE`] ticks per half distance, and the mean, max and bucket
/// footer.
pub fn percentile_distribution(h: &Histogram<u64>, value_scaling: f64) -> String {
    let digits = usize::from(h.sigfig());
    let mut s = String::new();
    let _ = write!(
        s,
        "{:>12} {:>14} {:>10} {:>14}\n\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    );
    for row in percentile_rows(h, TICKS_PER_HALF_DISTANCE) {
        let value = row.value as f64 / value_scaling;
        let q = row.percentile / 100.0;
        let total = row.total_count;
        if row.percentile != 100.0 {
            let _ = writeln!(
                s,
                "{value:12.digits$} {q:2.12} {total:10} {:14.2}",
                1.0 / (1.0 - q)
            );
        } else {
            let _ = writeln!(s, "{value:12.digits$} {q:2.12} {total:10}");
        }
    }
    let _ = writeln!(
        s,
        "#[Mean    = {:12.digits$}, StdDeviation   = {:12.digits$}]",
        h.mean() / value_scaling,
        h.stdev() / value_scaling
    );
    let _ = writeln!(
        s,
        "#[Max     = {:12.digits$}, Total count    = {:12}]",
        h.max() as f64 / value_scaling,
        h.len()
    );
    let _ = writeln!(
        s,
        "#[Buckets = {:12}, SubBuckets     = {:12}]",
        h.buckets(),
        latency::sub_bucket_count(h.sigfig())
    );
    s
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
                let v: Value = std::fs::read(entry.path())
                    .ok()
                    .and_then(|b| serde_json::from_slice(&b).ok())?;
                if let Some(n) = v.pointer("/loop/overruns").and_then(Value::as_u64) {
                    *total.get_or_insert(0) += n;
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
        eprintln!(
            "error: {} has no {}/ folder: not the report folder of a run",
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
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, UNIX_EPOCH};

    use runtime::latency::{Clock, LatencyLog, RecorderOptions, INTERVAL_NS};

    use super::*;

    const BASE_NS: u64 = 7_000 * INTERVAL_NS;
    const MS: u64 = 1_000_000;

    fn options(start_ns: u64) -> RecorderOptions {
        RecorderOptions {
            clock: Clock::Manual { start_ns },
            ..RecorderOptions::default()
        }
    }

    /// Writes a run folder: vision and strategy logs, five srp-tx logs and a field-sim log
    /// with a corrected loop, over three seconds.
    fn sample_run(dir: &Path) {
        static VISION: [&str; 3] = ["camera_to_vision", "vision", "loop.vision"];
        static STRATEGY: [&str; 3] = ["zz_custom", "strategy", "end_to_end"];
        static TX: [&str; 2] = ["tx_write", "tx_slot_wait"];
        static SIM: [&str; 1] = ["loop.physics"];
        let realtime = UNIX_EPOCH + Duration::from_secs(1_700_000_000);
        let run = |process: &str,
                   hops: &'static [&'static str],
                   f: &mut dyn FnMut(&mut runtime::latency::Recorder, u64)| {
            let log = LatencyLog::create_at(dir, process, BASE_NS, realtime).unwrap();
            let mut rec = log.recorder_with(hops, options(BASE_NS)).unwrap();
            let mut t = BASE_NS;
            for i in 0..3_000 {
                f(&mut rec, i);
                t += MS;
                rec.tick(t);
            }
            rec.finish(t);
            log.close().unwrap();
        };
        run("vision", &VISION, &mut |r, i| {
            r.record(0, 40_000 + i % 100 * 100);
            r.record(1, 2_000_000 + i % 500 * 2_000);
            r.record(2, 5_000 + i % 20 * 1_000);
        });
        run("strategy", &STRATEGY, &mut |r, i| {
            r.record(0, 1_000 + i);
            r.record(1, 300_000 + i % 300 * 1_000);
            r.record(2, 8_000_000 + i % 1000 * 4_000);
        });
        for robot in 0..5u64 {
            run(&format!("srp-tx-{robot}"), &TX, &mut |r, i| {
                r.record(0, 80_000 + robot * 1_000 + i % 10);
                r.record(1, 1_000_000 + i % 4_000 * 1_000);
            });
        }
        run("field-sim", &SIM, &mut |r, i| {
            // A 5 ms stall every second hides 4 iterations of the 1 ms loop.
            let late = if i % 1000 == 0 {
                5 * MS
            } else {
                3_000 + i % 50 * 100
            };
            r.record_corrected(0, late, MS);
        });
    }

    /// A minimal well-formedness check of XML: every tag closed in order, attributes
    /// quoted, no stray `<` or `&`.
    fn assert_well_formed(xml: &str) {
        let mut stack: Vec<String> = Vec::new();
        let mut rest = xml;
        let mut roots = 0;
        while let Some(i) = rest.find(['<', '&']) {
            let (text, tail) = rest.split_at(i);
            assert!(!text.contains('>'), "stray > in {text:?}");
            if tail.starts_with('&') {
                let end = tail.find(';').expect("unterminated entity");
                let entity = &tail[1..end];
                assert!(
                    ["amp", "lt", "gt", "quot", "apos"].contains(&entity),
                    "entity {entity}"
                );
                rest = &tail[end + 1..];
                continue;
            }
            let end = tail.find('>').expect("unterminated tag");
            let tag = &tail[1..end];
            rest = &tail[end + 1..];
            if tag.starts_with('?') {
                assert!(tag.ends_with('?'));
                continue;
            }
            assert_eq!(
                tag.matches('"').count() % 2,
                0,
                "unbalanced quotes in <{tag}>"
            );
            assert!(!tag.contains('<'), "< inside <{tag}>");
            if let Some(name) = tag.strip_prefix('/') {
                assert_eq!(
                    stack.pop().as_deref(),
                    Some(name.trim()),
                    "closing </{name}>"
                );
                continue;
            }
            let name = tag
                .split(|c: char| c.is_whitespace() || c == '/')
                .next()
                .unwrap()
                .to_owned();
            if stack.is_empty() {
                roots += 1;
            }
            if !tag.ends_with('/') {
                stack.push(name);
            }
        }
        assert!(stack.is_empty(), "unclosed {stack:?}");
        assert_eq!(roots, 1);
    }

    #[test]
    fn hgrm_has_the_reference_layout_and_the_right_median() {
        let mut h = latency::new_histogram::<u64>();
        for i in 1..=1000u64 {
            h.record(i * 1_000).unwrap(); // 1 µs .. 1000 µs
        }
        let text = percentile_distribution(&h, US_SCALING);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "       Value     Percentile TotalCount 1/(1-Percentile)"
        );
        assert_eq!(lines[1], "");
        // The first row is the minimum at percentile 0.
        assert_eq!(
            lines[2],
            "       1.000 0.000000000000          1           1.00"
        );
        let median = lines
            .iter()
            .find(|l| l.split_whitespace().nth(1) == Some("0.500000000000"))
            .expect("a 50 % row");
        let cols: Vec<&str> = median.split_whitespace().collect();
        let expected = h.highest_equivalent(500_000) as f64 / US_SCALING;
        assert_eq!(cols[0], format!("{expected:.3}"));
        assert!((expected - 500.0).abs() / 500.0 < 0.001);
        assert_eq!(cols[2], "500");
        assert_eq!(cols[3], "2.00");
        assert_eq!(median.len(), 12 + 1 + 14 + 1 + 10 + 1 + 14);
        // The last row is 100 %, without 1/(1-p).
        let last = lines[lines.len() - 4];
        assert_eq!(last.split_whitespace().nth(1), Some("1.000000000000"));
        assert_eq!(last.split_whitespace().count(), 3);
        assert_eq!(last.split_whitespace().nth(2), Some("1000"));
        let n = lines.len();
        assert_eq!(
            lines[n - 3],
            format!(
                "#[Mean    = {:12.3}, StdDeviation   = {:12.3}]",
                h.mean() / 1000.0,
                h.stdev() / 1000.0
            )
        );
        assert_eq!(
            lines[n - 2],
            format!(
                "#[Max     = {:12.3}, Total count    = {:12}]",
                h.max() as f64 / 1000.0,
                1000
            )
        );
        assert_eq!(
            lines[n - 1],
            format!(
                "#[Buckets = {:12}, SubBuckets     = {:12}]",
                h.buckets(),
                2048
            )
        );
        // Ticks: 10 per decade of 1/(1-p) up to 50 %, then 5 per half distance.
        let percentiles: Vec<&str> = lines[2..n - 3]
            .iter()
            .map(|l| l.split_whitespace().nth(1).unwrap())
            .collect();
        assert_eq!(
            &percentiles[..8],
            &[
                "0.000000000000",
                "0.100000000000",
                "0.200000000000",
                "0.300000000000",
                "0.400000000000",
                "0.500000000000",
                "0.550000000000",
                "0.600000000000",
            ]
        );
    }

    #[test]
    fn a_tick_reached_exactly_is_reported_in_that_bucket() {
        // 600 values, 180 of them (exactly 30 %) at or below 55 µs: the 30 % row is the
        // 55 µs bucket with 180 values (quantile steps of 0.1 would sum to 0.30000000000000004
        // and move it to the next bucket).
        let mut h = latency::new_histogram::<u64>();
        h.record_n(55_000, 180).unwrap();
        h.record_n(56_000, 420).unwrap();
        let rows = percentile_rows(&h, TICKS_PER_HALF_DISTANCE);
        let r30 = rows
            .iter()
            .find(|r| (r.percentile - 30.0).abs() < 1e-9)
            .unwrap();
        assert_eq!(r30.total_count, 180);
        assert_eq!(r30.value, h.highest_equivalent(55_000));
        let last = rows.last().unwrap();
        assert_eq!((last.percentile, last.total_count), (100.0, 600));
        // The last bucket: one row at the next tick (40 %), then 100 %.
        let before = rows[rows.len() - 2];
        assert_eq!(before.value, last.value);
        assert!((before.percentile - 40.0).abs() < 1e-9, "{rows:?}");
        assert_eq!(rows.len(), 4 + 2);
    }

    #[test]
    fn ticks_halve_the_distance_five_at_a_time() {
        let mut to = 0.0;
        let mut ticks = vec![];
        for _ in 0..16 {
            ticks.push(to);
            to = next_tick(to, 5);
        }
        let want = [
            0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 77.5, 80.0, 82.5,
            85.0, 87.5,
        ];
        for (t, w) in ticks.iter().zip(want) {
            assert!((t - w).abs() < 1e-9, "{ticks:?}");
        }
    }

    #[test]
    fn hgrm_of_an_empty_histogram_is_header_and_footer() {
        let h = latency::new_histogram::<u64>();
        let text = percentile_distribution(&h, US_SCALING);
        assert_eq!(text.lines().count(), 5);
        assert!(text.contains("Total count    =            0]"));
    }

    #[test]
    fn report_writes_hgrm_svg_and_summary() {
        let dir = tempfile::tempdir().unwrap();
        sample_run(dir.path());
        let r = report(dir.path(), &ReportOptions::default()).unwrap();
        assert_eq!(r.logs.len(), 8);
        assert_eq!(r.skipped_lines, 0);
        let names: Vec<&str> = r.hops.iter().map(|h| h.name.as_str()).collect();
        assert_eq!(
            names,
            vec![
                "camera_to_vision",
                "vision",
                "strategy",
                "tx_slot_wait",
                "tx_write",
                "end_to_end",
                "zz_custom",
            ]
        );
        let tx = r.hop("tx_write").unwrap();
        assert_eq!(tx.stats.count, 5 * 3_000);
        assert_eq!(tx.processes.len(), 5);
        let vision = r.hop("vision").unwrap();
        assert_eq!(vision.stats.count, 3_000);
        // 2 ms + (i % 500) * 2 µs: median near 2.5 ms.
        assert!(
            (vision.stats.p50 - 2_500.0).abs() < 5.0,
            "{:?}",
            vision.stats
        );
        assert!(vision.stats.max >= 2_998.0 && vision.stats.max <= 3_001.0);

        // The loops.
        let loops: Vec<&str> = r.loops.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(loops, vec!["physics", "vision"]);
        let physics = &r.loops[0];
        assert!(physics.co_corrected);
        assert!(!r.loops[1].co_corrected);
        assert!(r.co_corrected());
        assert_eq!(r.co_corrected_tags(), vec!["loop.physics"]);

        // One .hgrm per tag and the plot.
        for tag in names.iter().chain(["loop.physics", "loop.vision"].iter()) {
            let p = dir.path().join(format!("latency/{tag}.hgrm"));
            let text = std::fs::read_to_string(&p).unwrap();
            assert!(text.starts_with("       Value     Percentile TotalCount 1/(1-Percentile)\n\n"));
            assert!(text.contains("#[Buckets = "));
        }
        assert_eq!(r.written.len(), names.len() + 2 + 1);
        let svg = std::fs::read_to_string(dir.path().join("latency/latency.svg")).unwrap();
        assert_well_formed(&svg);
        assert_eq!(svg.matches("<polyline").count(), names.len());
        for name in &names {
            assert!(svg.contains(&format!("<title>{name}</title>")), "{name}");
        }
        assert!(svg.contains("99.999%"));
        assert!(svg.contains("Latency (µs, log scale)"));
        // Only a loop is corrected, and loops are not plotted.
        assert!(svg.contains("not corrected for coordinated omission"));

        // The table.
        let table = r.table();
        assert!(table.contains("p99.9"));
        assert!(table.lines().any(|l| l.starts_with("tx_write ")));
        assert!(table.lines().any(|l| l.starts_with("physics* ")));
        assert!(table.contains("coordinated-omission correction: applied to loop.physics"));
    }

    #[test]
    fn summary_json_has_the_agreed_keys() {
        let dir = tempfile::tempdir().unwrap();
        sample_run(dir.path());
        let mut r = analyse(dir.path(), &ReportOptions::default()).unwrap();
        r.set_loop_timing("physics", 1_000.0, 3);
        r.set_loop_timing("camera", 16_666.7, 0);
        let v = r.summary_json();
        let keys = |v: &Value| -> Vec<String> {
            let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
            k.sort();
            k
        };
        let stats_keys = vec!["count", "max", "p50", "p90", "p99", "p999"];
        assert_eq!(keys(&v["end_to_end"]), stats_keys);
        assert_eq!(v["unit"], "us");
        assert_eq!(v["end_to_end"]["count"], 3_000);
        for hop in [
            "camera_to_vision",
            "vision",
            "tx_write",
            "end_to_end",
            "zz_custom",
        ] {
            assert_eq!(keys(&v["hops"][hop]), stats_keys, "{hop}");
        }
        assert!(v["hops"].get("loop.physics").is_none());
        let loop_keys = vec!["count", "max", "overruns", "p50", "p99", "period"];
        assert_eq!(keys(&v["loops"]["physics"]), loop_keys);
        assert_eq!(v["loops"]["physics"]["period"], 1_000.0);
        assert_eq!(v["loops"]["physics"]["overruns"], 3);
        assert_eq!(v["loops"]["physics"]["count"], 3_000 + 3 * 4);
        assert_eq!(v["loops"]["vision"]["period"], Value::Null);
        assert_eq!(v["loops"]["camera"]["count"], 0);
        assert!(v["coordinated_omission"]["corrected"].as_bool().unwrap());
        assert_eq!(v["coordinated_omission"]["tags"], json!(["loop.physics"]));
        assert_eq!(v["recording"]["logs"], 8);
        let p99 = v["hops"]["vision"]["p99"].as_f64().unwrap();
        assert!((p99 - 2_990.0).abs() < 5.0, "{p99}");
    }

    #[test]
    fn caller_declared_correction_covers_every_hop() {
        let dir = tempfile::tempdir().unwrap();
        sample_run(dir.path());
        let r = analyse(dir.path(), &ReportOptions { co_corrected: true }).unwrap();
        assert!(r.hops.iter().all(|h| h.co_corrected));
        assert!(r.co_statement().contains("applied to all values"));
        assert!(
            r.summary_json()["coordinated_omission"]["declared_by_caller"]
                .as_bool()
                .unwrap()
        );
    }

    #[test]
    fn without_correction_the_report_says_so() {
        static H: [&str; 1] = ["end_to_end"];
        let dir = tempfile::tempdir().unwrap();
        let log = LatencyLog::create_at(dir.path(), "p", BASE_NS, UNIX_EPOCH).unwrap();
        let mut rec = log.recorder_with(&H, options(BASE_NS)).unwrap();
        rec.record(0, 12_345);
        rec.finish(BASE_NS + MS);
        log.close().unwrap();
        let r = report(dir.path(), &ReportOptions::default()).unwrap();
        assert!(!r.co_corrected());
        assert!(r
            .table()
            .contains("coordinated-omission correction: not applied"));
        assert!(!r.summary_json()["coordinated_omission"]["corrected"]
            .as_bool()
            .unwrap());
        assert_eq!(r.summary_json()["end_to_end"]["count"], 1);
        let svg = std::fs::read_to_string(dir.path().join("latency/latency.svg")).unwrap();
        assert_well_formed(&svg);
        assert_eq!(svg.matches("<polyline").count(), 1);
    }

    #[test]
    fn no_logs_is_an_empty_report_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let r = report(dir.path(), &ReportOptions::default()).unwrap();
        assert!(r.hops.is_empty() && r.loops.is_empty() && r.written.is_empty());
        assert!(r.table().starts_with("latency: no logs in"));
        assert_eq!(r.summary_json()["end_to_end"], Value::Null);
        assert!(!dir.path().join("latency").exists());
    }

    #[test]
    fn truncated_log_still_reports() {
        let dir = tempfile::tempdir().unwrap();
        sample_run(dir.path());
        let path = dir.path().join("latency/vision.hlog");
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap();
        std::io::Write::write_all(&mut f, b"Tag=vision,3.000,1.000,2.0,HISTFAAAA").unwrap();
        drop(f);
        let r = analyse(dir.path(), &ReportOptions::default()).unwrap();
        assert_eq!(r.skipped_lines, 1);
        assert_eq!(r.hop("vision").unwrap().stats.count, 3_000);
        assert!(r.table().contains("1 log lines skipped"));
    }

    #[test]
    fn hops_are_ordered_by_pipeline_then_name() {
        let mut names = vec![
            "zeta",
            "link",
            "alpha",
            "camera_to_vision",
            "capture_to_robot",
        ];
        order_hops(&mut names);
        assert_eq!(
            names,
            vec![
                "camera_to_vision",
                "link",
                "capture_to_robot",
                "alpha",
                "zeta"
            ]
        );
    }

    #[test]
    fn file_stems_are_safe() {
        assert_eq!(file_stem("loop.physics"), "loop.physics");
        assert_eq!(file_stem("a/b\\c"), "a_b_c");
        assert_eq!(file_stem(".."), "_..");
        assert_eq!(file_stem(""), "untagged");
    }

    #[test]
    fn svg_escapes_names_and_handles_empty_input() {
        let mut h = latency::new_histogram::<u64>();
        h.record(1_000).unwrap();
        let svg = svg_plot(&[("a<b&c", &h)], "t & <u>", "s");
        assert_well_formed(&svg);
        assert!(svg.contains("a&lt;b&amp;c"));
        let empty = svg_plot(&[], "t", "s");
        assert_well_formed(&empty);
        assert!(empty.contains("no values"));
        assert_eq!(empty.matches("<polyline").count(), 0);
    }
}
