//! The results: `ipc-compare.json` and the table on stdout.

use serde::ser::{SerializeMap, SerializeSeq};
use serde_json::{json, Value};

use super::{Measured, Outcome, Transport, FRAME_BYTES, SMALL_BYTES};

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
samples go into an HdrHistogram (3 significant digits).";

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
    fn of(m: &Measured) -> Stats {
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

/// One line of the report.
#[derive(Debug, Clone)]
pub struct Entry {
    /// The transport.
    pub transport: Transport,
    /// Message size.
    pub payload_bytes: usize,
    /// The percentiles, or why there are none.
    pub result: Result<Stats, Missing>,
    /// Messages lost (UDP).
    pub lost: u64,
    /// What else the reader should know.
    pub notes: Vec<String>,
}

impl Entry {
    /// The entry of `outcome`.
    pub fn new(transport: Transport, payload_bytes: usize, outcome: Outcome) -> Entry {
        match outcome {
            Outcome::Measured(m, notes) => Entry {
                transport,
                payload_bytes,
                result: Ok(Stats::of(&m)),
                lost: m.lost,
                notes,
            },
            Outcome::Skipped(reason) => {
                Entry::missing(transport, payload_bytes, Missing::Skipped(reason))
            }
        }
    }

    /// The entry of a transport without percentiles.
    pub fn missing(transport: Transport, payload_bytes: usize, why: Missing) -> Entry {
        Entry {
            transport,
            payload_bytes,
            result: Err(why),
            lost: 0,
            notes: Vec::new(),
        }
    }

    fn to_json(&self) -> Json {
        let mut o: Vec<(&str, Json)> = vec![
            ("transport", self.transport.id().into()),
            ("payload_bytes", self.payload_bytes.into()),
        ];
        match &self.result {
            Ok(s) => o.extend([
                ("p50_ns", s.p50_ns.into()),
                ("p99_ns", s.p99_ns.into()),
                ("p999_ns", s.p999_ns.into()),
                ("max_ns", s.max_ns.into()),
                ("min_ns", s.min_ns.into()),
                ("mean_ns", json!((s.mean_ns * 10.0).round() / 10.0).into()),
                ("count", s.count.into()),
                ("lost", self.lost.into()),
            ]),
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
    /// Samples of the 64-byte message per transport.
    pub small_samples: usize,
    /// Samples of the frame per transport.
    pub frame_samples: usize,
    /// Samples discarded first.
    pub warmup: usize,
    /// Gap between an acknowledgement and the next message, µs.
    pub gap_us: u64,
    /// SCHED_FIFO priority of producer and consumer, 0 for the normal scheduler.
    pub rt_priority: u8,
}

/// A whole run.
#[derive(Debug, Clone)]
pub struct Report {
    /// Where.
    pub machine: Machine,
    /// How many.
    pub settings: Settings,
    /// What was measured.
    pub entries: Vec<Entry>,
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
    ("own_hop_vs_iceoryx2_event_frame_p50", "at most", 1.25),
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

    fn stats(&self, transport: Transport, payload: usize) -> Option<&Stats> {
        self.entries
            .iter()
            .find(|e| e.transport == transport && e.payload_bytes == payload)
            .and_then(|e| e.result.as_ref().ok())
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
                ]),
            ),
            (
                "entries",
                Json::Array(self.entries.iter().map(Entry::to_json).collect()),
            ),
            ("ratios", ratios),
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
            "{:<18} {:>9} {:>10} {:>10} {:>10} {:>10} {:>7} {:>5}",
            "transport", "payload", "p50 µs", "p99 µs", "p99.9 µs", "max µs", "count", "lost"
        );
        for e in &self.entries {
            let payload = format!("{} B", e.payload_bytes);
            match &e.result {
                Ok(s) => {
                    let _ = writeln!(
                        t,
                        "{:<18} {:>9} {:>10} {:>10} {:>10} {:>10} {:>7} {:>5}",
                        e.transport.id(),
                        payload,
                        us(s.p50_ns),
                        us(s.p99_ns),
                        us(s.p999_ns),
                        us(s.max_ns),
                        s.count,
                        e.lost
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
        for (k, v) in self.ratios() {
            let v = v.map_or("n/a".to_string(), |v| format!("{v:.2}"));
            let _ = writeln!(t, "{k:<38} {v:>6}");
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
