//! The results: `ipc-compare.json` and the table on stdout.

use serde::ser::{SerializeMap, SerializeSeq};
use serde_json::{json, Value};

use super::reps::{self, Rep, Step};
use super::{Measured, Transport, FRAME_BYTES, SMALL_BYTES};

/// How the numbers were taken, in the report.
pub const METHOD: &str = "One-way latency. Producer and consumer are separate processes \
(the cache-line floor: two threads), pinned to different cores. For each message the producer \
writes every byte of it (a sequence number, a checksum and a body that depends on the \
sequence number), then stamps t0 = CLOCK_MONOTONIC into it and hands it to the transport; \
where the transport lets the producer write into shared memory (iceoryx2 slices, the \
project's frame publisher, Zenoh SHM) the message is written there in place, and where the \
API takes a value (iceoryx2 64 B fixed type, the project's Publisher::publish) the loan and \
copy are timed. The consumer, once it has the message, reads every byte of it and checks the \
checksum, then takes t1 = CLOCK_MONOTONIC (shared by all processes of the machine); t1 - t0 \
is one sample. So a transport that copies pays for its copies, and one that does not still \
pays for moving the bytes to the consumer's core. Ping-pong: the consumer acknowledges each \
message over a pipe outside the timed region, and the producer sends the next one only \
after the acknowledgement and a gap, so messages never queue and a sleeping consumer is \
asleep when its message comes. With --rt-priority both run under SCHED_FIFO, as the \
services can, so that other work on the machine does not preempt them. The first `warmup` samples of each transport are discarded; \
samples go into an HdrHistogram (3 significant digits). A run has `reps` repetitions, \
interleaved: each repetition measures every transport once, at each size in turn, in the \
order of `order` (A B A B ...), each with its own processes and its own warm-up; an entry's \
p50_ns, p99_ns and p999_ns are the medians of its repetitions' own (listed in `reps`), \
min_ns and max_ns are over every sample, mean_ns and count over every sample. A ratio is \
that of two entries' medians; `ratio_reps` gives the same ratio within each repetition, \
whose two measurements were taken seconds apart.";

/// A JSON value whose objects keep their keys in the order given (serde_json's own map
/// sorts them unless its `preserve_order` feature is on, which would reorder every other
/// crate's output too).
#[derive(Debug, Clone)]
pub enum Json {
    /// A number, string, bool or null.
    Leaf(Value),
    /// An object, keys in order.
    Object(Vec<(String, Json)>),
    /// An array.
    Array(Vec<Json>),
}

impl Json {
    fn object<'a>(fields: impl IntoIterator<Item = (&'a str, Json)>) -> Json {
        Json::Object(
            fields
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
        )
    }
}

impl<T: Into<Value>> From<T> for Json {
    fn from(v: T) -> Json {
        Json::Leaf(v.into())
    }
}

impl serde::Serialize for Json {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Json::Leaf(v) => v.serialize(s),
            Json::Object(fields) => {
                let mut m = s.serialize_map(Some(fields.len()))?;
                for (k, v) in fields {
                    m.serialize_entry(k, v)?;
                }
                m.end()
            }
            Json::Array(items) => {
                let mut a = s.serialize_seq(Some(items.len()))?;
                for v in items {
                    a.serialize_element(v)?;
                }
                a.end()
            }
        }
    }
}

/// The machine the run was on.
#[derive(Debug, Clone)]
pub struct Machine {
    /// CPUs online.
    pub cores: usize,
    /// `uname -r`.
    pub kernel: String,
    /// The CPU's model name.
    pub cpu: String,
    /// The producer's core, if pinned.
    pub producer_core: Option<usize>,
    /// The consumer's core, if pinned.
    pub consumer_core: Option<usize>,
    /// `/proc/loadavg` at the start and at the end of the run: other work on the machine
    /// shows in the tails.
    pub loadavg: [String; 2],
    /// Share of CPU time the hypervisor took from this machine during the run, percent
    /// (`steal` of `/proc/stat`), if known: stolen time shows in the tails.
    pub steal_percent: Option<f64>,
}

/// The machine-wide CPU times of `/proc/stat`: (steal, total), in ticks.
pub fn cpu_ticks() -> Option<(u64, u64)> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    let ticks: Vec<u64> = line
        .split_whitespace()
        .skip(1)
        .take(8)
        .filter_map(|t| t.parse().ok())
        .collect();
    (ticks.len() == 8).then(|| (ticks[7], ticks.iter().sum()))
}

impl Machine {
    /// `/proc/loadavg` now.
    pub fn loadavg() -> String {
        std::fs::read_to_string("/proc/loadavg")
            .map(|s| s.trim().to_string())
            .unwrap_or_default()
    }

    /// This machine, with the cores the run pins to, and the load average and CPU ticks
    /// ([`cpu_ticks`]) at its start.
    pub fn detect(
        producer_core: Option<usize>,
        consumer_core: Option<usize>,
        loadavg_at_start: String,
        ticks_at_start: Option<(u64, u64)>,
    ) -> Machine {
        let steal_percent = match (ticks_at_start, cpu_ticks()) {
            (Some((s0, t0)), Some((s1, t1))) if t1 > t0 => {
                Some(((s1 - s0) as f64 * 1000.0 / (t1 - t0) as f64).round() / 10.0)
            }
            _ => None,
        };
        let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|s| s.trim().to_string())
            .unwrap_or_default();
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_default();
        Machine {
            // SAFETY: sysconf has no preconditions.
            cores: unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) }.max(1) as usize,
            kernel,
            cpu,
            producer_core,
            consumer_core,
            loadavg: [loadavg_at_start, Machine::loadavg()],
            steal_percent,
        }
    }
}

/// Percentiles of one transport at one payload size, ns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// Median.
    pub p50_ns: u64,
    /// 99th percentile.
    pub p99_ns: u64,
    /// 99.9th percentile.
    pub p999_ns: u64,
    /// Largest sample.
    pub max_ns: u64,
    /// Smallest sample.
    pub min_ns: u64,
    /// Mean.
    pub mean_ns: f64,
    /// Samples.
    pub count: u64,
}

impl Stats {
    /// The percentiles of one measurement.
    pub fn of(m: &Measured) -> Stats {
        let h = &m.histogram;
        Stats {
            p50_ns: h.value_at_quantile(0.5),
            p99_ns: h.value_at_quantile(0.99),
            p999_ns: h.value_at_quantile(0.999),
            max_ns: h.max(),
            min_ns: h.min(),
            mean_ns: h.mean(),
            count: h.len(),
        }
    }
}

/// Why an entry has no percentiles.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Missing {
    /// Not measured on purpose (for example: not built in).
    Skipped(String),
    /// The measurement failed.
    Failed(String),
}

/// The repetitions of one transport at one size.
#[derive(Debug, Clone)]
pub struct Measurements {
    /// Each repetition, in the order they were measured.
    pub reps: Vec<Rep>,
    /// What the entry reports of them ([`reps::summarise`]).
    pub summary: Stats,
    /// Messages lost (UDP) in all repetitions, not in the percentiles.
    pub lost: u64,
}

/// One line of the report: one transport at one size, over its repetitions.
#[derive(Debug, Clone)]
pub struct Entry {
    /// The transport.
    pub transport: Transport,
    /// Message size.
    pub payload_bytes: usize,
    /// The repetitions, or why there are none.
    pub result: Result<Measurements, Missing>,
    /// What else the reader should know.
    pub notes: Vec<String>,
}

impl Entry {
    /// The entry of the repetitions `reps` (at least one).
    pub fn measured(
        transport: Transport,
        payload_bytes: usize,
        reps: Vec<Rep>,
        notes: Vec<String>,
    ) -> Entry {
        Entry {
            transport,
            payload_bytes,
            result: Ok(Measurements {
                summary: reps::summarise(&reps),
                lost: reps.iter().map(|r| r.lost).sum(),
                reps,
            }),
            notes,
        }
    }

    /// The entry of a transport without percentiles.
    pub fn missing(transport: Transport, payload_bytes: usize, why: Missing) -> Entry {
        Entry {
            transport,
            payload_bytes,
            result: Err(why),
            notes: Vec::new(),
        }
    }

    /// The smallest and the largest of the repetitions' p50.
    fn p50_spread(m: &Measurements) -> (u64, u64) {
        let p50s = m.reps.iter().map(|r| r.stats.p50_ns);
        (p50s.clone().min().unwrap_or(0), p50s.max().unwrap_or(0))
    }

    fn to_json(&self) -> Json {
        let mean = |ns: f64| Json::from(json!((ns * 10.0).round() / 10.0));
        let mut o: Vec<(&str, Json)> = vec![
            ("transport", self.transport.id().into()),
            ("payload_bytes", self.payload_bytes.into()),
        ];
        match &self.result {
            Ok(m) => {
                let s = &m.summary;
                let (lo, hi) = Entry::p50_spread(m);
                let reps = m
                    .reps
                    .iter()
                    .map(|r| {
                        Json::object([
                            ("rep", r.rep.into()),
                            ("position", r.position.into()),
                            ("p50_ns", r.stats.p50_ns.into()),
                            ("p99_ns", r.stats.p99_ns.into()),
                            ("p999_ns", r.stats.p999_ns.into()),
                            ("max_ns", r.stats.max_ns.into()),
                            ("min_ns", r.stats.min_ns.into()),
                            ("mean_ns", mean(r.stats.mean_ns)),
                            ("count", r.stats.count.into()),
                            ("lost", r.lost.into()),
                        ])
                    })
                    .collect();
                o.extend([
                    ("p50_ns", s.p50_ns.into()),
                    ("p99_ns", s.p99_ns.into()),
                    ("p999_ns", s.p999_ns.into()),
                    ("max_ns", s.max_ns.into()),
                    ("min_ns", s.min_ns.into()),
                    ("mean_ns", mean(s.mean_ns)),
                    ("count", s.count.into()),
                    ("lost", m.lost.into()),
                    ("p50_ns_min_rep", lo.into()),
                    ("p50_ns_max_rep", hi.into()),
                    ("reps", Json::Array(reps)),
                ]);
            }
            Err(Missing::Skipped(reason)) => o.push(("skipped", reason.as_str().into())),
            Err(Missing::Failed(reason)) => o.push(("failed", reason.as_str().into())),
        }
        o.push(("description", self.transport.description().into()));
        if !self.notes.is_empty() {
            o.push(("notes", json!(self.notes).into()));
        }
        Json::object(o)
    }
}

/// The settings of a run, for the report.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Samples of the 64-byte message per transport and repetition.
    pub small_samples: usize,
    /// Samples of the frame per transport and repetition.
    pub frame_samples: usize,
    /// Samples discarded first, per transport and repetition.
    pub warmup: usize,
    /// Gap between an acknowledgement and the next message, µs.
    pub gap_us: u64,
    /// SCHED_FIFO priority of producer and consumer, 0 for the normal scheduler.
    pub rt_priority: u8,
    /// Repetitions of every transport at every size.
    pub reps: usize,
}

/// A whole run.
#[derive(Debug, Clone)]
pub struct Report {
    /// Where.
    pub machine: Machine,
    /// How many.
    pub settings: Settings,
    /// What was measured: one entry per transport and size.
    pub entries: Vec<Entry>,
    /// Every measurement, in the order it was taken.
    pub order: Vec<Step>,
}

/// A ratio of two entries' percentiles.
#[derive(Debug, Clone, Copy)]
struct Ratio {
    key: &'static str,
    numerator: (Transport, usize),
    denominator: (Transport, usize),
    percentile: fn(&Stats) -> u64,
}

const RATIOS: [Ratio; 10] = [
    Ratio {
        key: "own_hop_vs_iceoryx2_event_p50",
        numerator: (Transport::OwnHop, SMALL_BYTES),
        denominator: (Transport::IoxEvent, SMALL_BYTES),
        percentile: |s| s.p50_ns,
    },
    Ratio {
        key: "own_hop_vs_iceoryx2_event_frame_p50",
        numerator: (Transport::OwnHop, FRAME_BYTES),
        denominator: (Transport::IoxEvent, FRAME_BYTES),
        percentile: |s| s.p50_ns,
    },
    Ratio {
        key: "uds_vs_iceoryx2_frame_p50",
        numerator: (Transport::Uds, FRAME_BYTES),
        denominator: (Transport::IoxEvent, FRAME_BYTES),
        percentile: |s| s.p50_ns,
    },
    Ratio {
        key: "uds_vs_iceoryx2_frame_p99",
        numerator: (Transport::Uds, FRAME_BYTES),
        denominator: (Transport::IoxEvent, FRAME_BYTES),
        percentile: |s| s.p99_ns,
    },
    Ratio {
        key: "uds_vs_iceoryx2_poll_frame_p50",
        numerator: (Transport::Uds, FRAME_BYTES),
        denominator: (Transport::IoxPoll, FRAME_BYTES),
        percentile: |s| s.p50_ns,
    },
    Ratio {
        key: "uds_vs_iceoryx2_poll_frame_p99",
        numerator: (Transport::Uds, FRAME_BYTES),
        denominator: (Transport::IoxPoll, FRAME_BYTES),
        percentile: |s| s.p99_ns,
    },
    Ratio {
        key: "uds_4mib_vs_iceoryx2_frame_p50",
        numerator: (Transport::UdsBig, FRAME_BYTES),
        denominator: (Transport::IoxEvent, FRAME_BYTES),
        percentile: |s| s.p50_ns,
    },
    Ratio {
        key: "uds_4mib_vs_iceoryx2_frame_p99",
        numerator: (Transport::UdsBig, FRAME_BYTES),
        denominator: (Transport::IoxEvent, FRAME_BYTES),
        percentile: |s| s.p99_ns,
    },
    Ratio {
        key: "uds_vs_own_hop_frame_p50",
        numerator: (Transport::Uds, FRAME_BYTES),
        denominator: (Transport::OwnHop, FRAME_BYTES),
        percentile: |s| s.p50_ns,
    },
    Ratio {
        key: "uds_vs_own_hop_frame_p99",
        numerator: (Transport::Uds, FRAME_BYTES),
        denominator: (Transport::OwnHop, FRAME_BYTES),
        percentile: |s| s.p99_ns,
    },
];

/// The thresholds: (ratio key, "at most" or "at least", bound).
const CHECKS: [(&str, &str, f64); 4] = [
    ("own_hop_vs_iceoryx2_event_p50", "at most", 1.25),
    ("own_hop_vs_iceoryx2_event_frame_p50", "at most", 1.05),
    ("uds_vs_iceoryx2_frame_p50", "at least", 3.0),
    ("uds_vs_iceoryx2_frame_p99", "at least", 3.0),
];

impl Report {
    /// The entries that failed.
    pub fn failures(&self) -> Vec<&Entry> {
        self.entries
            .iter()
            .filter(|e| matches!(e.result, Err(Missing::Failed(_))))
            .collect()
    }

    fn measurements(&self, transport: Transport, payload: usize) -> Option<&Measurements> {
        self.entries
            .iter()
            .find(|e| e.transport == transport && e.payload_bytes == payload)
            .and_then(|e| e.result.as_ref().ok())
    }

    fn stats(&self, transport: Transport, payload: usize) -> Option<&Stats> {
        self.measurements(transport, payload).map(|m| &m.summary)
    }

    /// Every ratio within each repetition (numerator and denominator of the same
    /// repetition, measured seconds apart), by key, in the order of the repetitions.
    pub fn rep_ratios(&self) -> Vec<(&'static str, Vec<f64>)> {
        RATIOS
            .iter()
            .map(|r| {
                let n = self.measurements(r.numerator.0, r.numerator.1);
                let d = self.measurements(r.denominator.0, r.denominator.1);
                let mut v = Vec::new();
                if let (Some(n), Some(d)) = (n, d) {
                    for nr in &n.reps {
                        let dr = d.reps.iter().find(|dr| dr.rep == nr.rep);
                        if let Some(dr) = dr.filter(|dr| (r.percentile)(&dr.stats) > 0) {
                            v.push(
                                (r.percentile)(&nr.stats) as f64 / (r.percentile)(&dr.stats) as f64,
                            );
                        }
                    }
                }
                (r.key, v)
            })
            .collect()
    }

    /// Every ratio that both of its entries allow, by key.
    pub fn ratios(&self) -> Vec<(&'static str, Option<f64>)> {
        RATIOS
            .iter()
            .map(|r| {
                let n = self.stats(r.numerator.0, r.numerator.1);
                let d = self.stats(r.denominator.0, r.denominator.1);
                let v = match (n, d) {
                    (Some(n), Some(d)) if (r.percentile)(d) > 0 => {
                        Some((r.percentile)(n) as f64 / (r.percentile)(d) as f64)
                    }
                    _ => None,
                };
                (r.key, v)
            })
            .collect()
    }

    fn checks(&self) -> Vec<(String, Option<bool>)> {
        let ratios = self.ratios();
        CHECKS
            .iter()
            .map(|(key, how, bound)| {
                let v = ratios.iter().find(|(k, _)| k == key).and_then(|(_, v)| *v);
                let pass = v.map(|v| {
                    if *how == "at most" {
                        v <= *bound
                    } else {
                        v >= *bound
                    }
                });
                (format!("{key} {how} {bound}"), pass)
            })
            .collect()
    }

    /// `ipc-compare.json`.
    pub fn to_json(&self) -> Json {
        let m = &self.machine;
        let ratios = Json::object(self.ratios().into_iter().map(|(k, v)| {
            let v = v.map_or(Value::Null, |v| json!((v * 1000.0).round() / 1000.0));
            (k, v.into())
        }));
        let round = |v: f64| json!((v * 1000.0).round() / 1000.0);
        let rep_ratios = Json::object(self.rep_ratios().into_iter().map(|(k, v)| {
            let lo = v.iter().copied().reduce(f64::min);
            let hi = v.iter().copied().reduce(f64::max);
            let field = |x: Option<f64>| Json::from(x.map_or(Value::Null, round));
            let spread = Json::object([
                ("median", field(reps::median_f64(&v))),
                ("min", field(lo)),
                ("max", field(hi)),
                (
                    "reps",
                    Json::Array(v.iter().map(|&x| round(x).into()).collect()),
                ),
            ]);
            (k, spread)
        }));
        let order = Json::Array(
            self.order
                .iter()
                .map(|s| {
                    Json::object([
                        ("rep", s.rep.into()),
                        ("transport", s.transport.id().into()),
                        ("payload_bytes", s.payload.into()),
                    ])
                })
                .collect(),
        );
        let checks = Json::Object(
            self.checks()
                .into_iter()
                .map(|(k, v)| (k, v.map_or(Value::Null, Value::Bool).into()))
                .collect(),
        );
        Json::object([
            ("method", METHOD.into()),
            (
                "machine",
                Json::object([
                    ("cores", m.cores.into()),
                    ("kernel", m.kernel.as_str().into()),
                    ("cpu", m.cpu.as_str().into()),
                    ("producer_core", json!(m.producer_core).into()),
                    ("consumer_core", json!(m.consumer_core).into()),
                    ("loadavg_start", m.loadavg[0].as_str().into()),
                    ("loadavg_end", m.loadavg[1].as_str().into()),
                    ("steal_percent", json!(m.steal_percent).into()),
                ]),
            ),
            (
                "settings",
                Json::object([
                    ("samples_64_bytes", self.settings.small_samples.into()),
                    ("samples_frame", self.settings.frame_samples.into()),
                    ("warmup", self.settings.warmup.into()),
                    ("gap_us", self.settings.gap_us.into()),
                    ("rt_priority", self.settings.rt_priority.into()),
                    ("reps", self.settings.reps.into()),
                ]),
            ),
            ("order", order),
            (
                "entries",
                Json::Array(self.entries.iter().map(Entry::to_json).collect()),
            ),
            ("ratios", ratios),
            ("ratio_reps", rep_ratios),
            ("checks", checks),
        ])
    }

    /// The table printed on stdout, latencies in µs.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let us = |ns: u64| format!("{:.2}", ns as f64 / 1000.0);
        let mut t = String::new();
        let m = &self.machine;
        let _ = writeln!(
            t,
            "{} cores ({}), kernel {}, producer on core {}, consumer on core {}, {}; \
             load average {} at start, {} at end; hypervisor steal {}",
            m.cores,
            m.cpu,
            m.kernel,
            m.producer_core.map_or("-".to_string(), |c| c.to_string()),
            m.consumer_core.map_or("-".to_string(), |c| c.to_string()),
            match self.settings.rt_priority {
                0 => "normal scheduler".to_string(),
                p => format!("SCHED_FIFO {p}"),
            },
            m.loadavg[0],
            m.loadavg[1],
            m.steal_percent
                .map_or("unknown".to_string(), |s| format!("{s:.1} %"))
        );
        let _ = writeln!(
            t,
            "{} repetitions, interleaved (each measures every transport once); p50, p99 and \
             p99.9 are medians over them, \"p50 of reps\" their lowest and highest p50, max and \
             count over every sample",
            self.settings.reps
        );
        let _ = writeln!(
            t,
            "{:<18} {:>9} {:>10} {:>17} {:>10} {:>10} {:>10} {:>7} {:>5}",
            "transport",
            "payload",
            "p50 µs",
            "p50 of reps µs",
            "p99 µs",
            "p99.9 µs",
            "max µs",
            "count",
            "lost"
        );
        for e in &self.entries {
            let payload = format!("{} B", e.payload_bytes);
            match &e.result {
                Ok(m) => {
                    let s = &m.summary;
                    let (lo, hi) = Entry::p50_spread(m);
                    let _ = writeln!(
                        t,
                        "{:<18} {:>9} {:>10} {:>17} {:>10} {:>10} {:>10} {:>7} {:>5}",
                        e.transport.id(),
                        payload,
                        us(s.p50_ns),
                        format!("{}–{}", us(lo), us(hi)),
                        us(s.p99_ns),
                        us(s.p999_ns),
                        us(s.max_ns),
                        s.count,
                        m.lost
                    );
                }
                Err(why) => {
                    let (what, reason) = match why {
                        Missing::Skipped(r) => ("skipped", r),
                        Missing::Failed(r) => ("FAILED", r),
                    };
                    let _ = writeln!(
                        t,
                        "{:<18} {:>9}   {what}: {reason}",
                        e.transport.id(),
                        payload
                    );
                }
            }
        }
        let _ = writeln!(t);
        let _ = writeln!(
            t,
            "{:<45} {:>11} {:>11}",
            "ratio of the medians, and within each repetition", "rep median", "rep min–max"
        );
        let within = self.rep_ratios();
        for (k, v) in self.ratios() {
            let v = v.map_or("n/a".to_string(), |v| format!("{v:.2}"));
            let reps = within
                .iter()
                .find(|(key, _)| *key == k)
                .map_or(&[][..], |(_, r)| r.as_slice());
            let median = reps::median_f64(reps).map_or("n/a".to_string(), |m| format!("{m:.2}"));
            let spread = match (
                reps.iter().copied().reduce(f64::min),
                reps.iter().copied().reduce(f64::max),
            ) {
                (Some(lo), Some(hi)) => format!("{lo:.2}–{hi:.2}"),
                _ => "n/a".to_string(),
            };
            let _ = writeln!(t, "{k:<38} {v:>6} {median:>11} {spread:>11}");
        }
        for (k, pass) in self.checks() {
            let verdict = match pass {
                Some(true) => "yes",
                Some(false) => "NO",
                None => "n/a",
            };
            let _ = writeln!(t, "{k:<50} {verdict}");
        }
        t
    }
}
