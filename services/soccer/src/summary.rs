//! The run's `summary.json` ([`Summary`]), built from every process's exit report
//! (`DIR/proc/<name>.json`, read as the typed [`shared_types::reports`]), the launcher's own
//! evaluation and its supervision record. `tests/summary.rs` reads summaries written before
//! this struct existed and writes them out unchanged.

use std::collections::BTreeMap;
use std::path::Path;

use runtime::config::StackConfig;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use shared_types::reports::{
    ByDefenderPosition, ByFormation, ExitReport, FieldSimReport, MatchReport, Score,
    StrategyReport, VisionReport,
};
use shared_types::GameState;

use crate::evaluate::VisionError;
use crate::latency_report::Percentiles;
use crate::launch::{Outcome, Service};
use crate::reap::CpuUse;

/// What the summary is made of.
pub struct Inputs<'a> {
    /// The run's config.
    pub config: &'a StackConfig,
    /// The report folder.
    pub out: &'a Path,
    /// Wall time from the first start to the last stop.
    pub wall_s: f64,
    /// The services, reaped.
    pub services: &'a [Service],
    /// Vision against truth.
    pub vision_error: VisionError,
    /// The newest game state the launcher saw.
    pub last_game: Option<GameState>,
    /// How supervision ended.
    pub outcome: &'a Outcome,
    /// Files of this stack removed after the stop.
    pub iceoryx2_files_removed: usize,
    /// Files of this stack still there after cleanup.
    pub iceoryx2_files_left: usize,
    /// Why the supervisor's event log stopped, if it did.
    pub events_log_error: Option<String>,
    /// The recording (`soccer run --record`), if there was one.
    pub recording: Option<RecordSummary>,
    /// The recorder's CPU use, if there was one.
    pub recorder_cpu: Option<CpuUse>,
    /// The idle-poll spinners' CPU use, if there were any.
    pub idle_poll_cpu: Option<CpuUse>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Wall time from the first start to the last stop, s.
    pub duration_s: f64,
    /// The opposing team.
    pub opponent: String,
    /// Robots per team.
    pub team_size: usize,
    /// The stack's prefix.
    pub prefix: String,
    /// The score.
    pub score: Score,
    /// Every service process.
    pub processes: Vec<ProcessSummary>,
    /// Camera frames.
    pub frames: Frames,
    /// What each process cost: CPU time and context switches (absent in summaries from
    /// before it was measured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu: Option<CpuSummary>,
    /// Our robots' firmware counters.
    pub robots: Vec<RobotSummary>,
    /// Vision against ground truth.
    pub vision_error: VisionError,
    /// Physics steps with a safety violation.
    pub safety_violations: u64,
    /// The match as the referee left it (`null` without field-sim's report).
    #[serde(rename = "match")]
    pub game: Option<MatchReport>,
    /// Stopped by a signal.
    pub interrupted: bool,
    /// Why the run was stopped early.
    pub failure: Option<String>,
    /// Restarts of all services.
    pub restarts: u32,
    /// From the stop request to the last service reaped, ms.
    pub stop_ms: Option<f64>,
    /// The prefix's emergency stop.
    pub estop: EStopSummary,
    /// The supervisor's event log (in the report folder).
    pub supervisor_events: String,
    /// The stack's iceoryx2 files.
    pub iceoryx2: Iceoryx2Summary,
    /// The formation policy (`null` without strategy's report).
    pub strategy: Option<StrategySummary>,
    /// The latency report (absent if it could not be made).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency_us: Option<LatencySummary>,
    /// Each periodic loop's lateness (absent with `latency_us`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loops: Option<BTreeMap<String, LoopSummary>>,
    /// The MCAP recording (absent without `--record`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recording: Option<RecordSummary>,
    /// What the run could not write (a full disk): one line per file or log, naming it and
    /// saying why. Absent when everything was written; any entry makes `soccer run` exit 1.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unwritten: Vec<String>,
}

/// One service process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessSummary {
    /// Its name.
    pub name: String,
    /// Its last pid.
    pub pid: u32,
    /// Its exit code (`null` if it was never reaped).
    pub exit_code: Option<i32>,
    /// Its restarts.
    pub restarts: u32,
    /// Its steady-state allocations (`null`: not measured).
    pub steady_allocs: Option<u64>,
    /// Its exit report exists.
    pub report: bool,
}

/// Each process's CPU use over the run (every incarnation of a restarted service, killed
/// ones too: the kernel's accounting of the reaped child), and the launcher's own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CpuSummary {
    /// The per-frame denominator: camera frames rendered.
    pub frames: u64,
    /// The services, the recorder, the launcher (`soccer`, with its relay thread) and the
    /// launcher's idle-poll spinners (`idle-poll`, with `stack.idle_poll_cpus`).
    pub processes: Vec<ProcessCpu>,
    /// All of them together but the spinners: the stack's own work. The spinners' time is
    /// what their cores had left over.
    pub total: ProcessCpu,
}

/// One process's CPU use over the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessCpu {
    /// The process.
    pub name: String,
    /// User-mode CPU time, s.
    pub user_s: f64,
    /// Kernel-mode CPU time, s.
    pub system_s: f64,
    /// CPU time over the run's wall time: the share of one core (2.0 = two whole cores).
    pub core_share: f64,
    /// Voluntary context switches (waits).
    pub voluntary_switches: u64,
    /// Involuntary context switches (preemptions).
    pub involuntary_switches: u64,
    /// Both kinds per camera frame (`null` without frames).
    pub switches_per_frame: Option<f64>,
}

impl CpuSummary {
    fn new(mut processes: Vec<(String, CpuUse)>, wall_s: f64, frames: u64) -> CpuSummary {
        let mut total = CpuUse::default();
        for (name, c) in &processes {
            if name != crate::idle_poll::NAME {
                total.add(*c);
            }
        }
        processes.push(("total".into(), total));
        let round = |x: f64, d: f64| (x * d).round() / d;
        let mut rows: Vec<ProcessCpu> = processes
            .into_iter()
            .map(|(name, c)| ProcessCpu {
                name,
                user_s: round(c.user_s, 1e3),
                system_s: round(c.system_s, 1e3),
                core_share: if wall_s > 0.0 {
                    round(c.cpu_s() / wall_s, 1e4)
                } else {
                    0.0
                },
                voluntary_switches: c.voluntary_switches,
                involuntary_switches: c.involuntary_switches,
                switches_per_frame: (frames > 0)
                    .then(|| round(c.switches() as f64 / frames as f64, 1e2)),
            })
            .collect();
        let total = rows.pop().expect("the total row");
        CpuSummary {
            frames,
            processes: rows,
            total,
        }
    }
}

/// Camera frames.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Frames {
    /// Rendered by field-sim.
    pub rendered: u64,
    /// Processed by vision.
    pub processed: u64,
}

/// One robot's firmware counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RobotSummary {
    /// Robot id.
    pub id: u8,
    /// Frames accepted.
    pub accepted: u64,
    /// Frames rejected, all reasons.
    pub rejected: u64,
    /// Watchdog stops.
    pub watchdog_stops: u64,
    /// Time-to-live stops.
    pub ttl_stops: u64,
    /// Rejected: bad CRC or malformed.
    pub rejected_corrupt: u64,
    /// Rejected: another robot's.
    pub rejected_foreign: u64,
    /// Rejected: not newer or stale.
    pub rejected_stale: u64,
    /// Link sessions.
    pub sessions: u32,
}

/// The prefix's emergency stop when the stack started and when it stopped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EStopSummary {
    /// Latched at the start.
    pub latched_at_start: bool,
    /// Latched at the end.
    pub latched_at_end: bool,
}

/// The stack's iceoryx2 files after the stop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Iceoryx2Summary {
    /// Removed.
    pub files_removed_at_stop: usize,
    /// Still there.
    pub files_left: usize,
}

/// The formation policy's decisions, from strategy's exit report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StrategySummary {
    /// The policy file base (`null`: the built-in choice).
    pub policy: Option<String>,
    /// Its learning rule.
    pub algorithm: Option<String>,
    /// Online learning was on.
    pub learn_online: bool,
    /// Choices made.
    pub decisions: u64,
    /// Choices by formation.
    pub formations: ByFormation,
    /// Choices by defender position.
    pub defender_positions: ByDefenderPosition,
    /// Updates learnt online.
    pub transitions: u64,
    /// Files written at the end.
    pub saved: Option<Vec<String>>,
    /// Why saving failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub save_error: Option<String>,
}

/// Which hops are corrected for coordinated omission.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CoordinatedOmission {
    /// Some are.
    pub corrected: bool,
    /// Which.
    pub tags: Vec<String>,
    /// The caller declared every value corrected.
    pub declared_by_caller: bool,
}

/// The MCAP recording of a run (`soccer run --record FILE.mcap`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordSummary {
    /// The file.
    pub file: String,
    /// Messages written, by topic (every channel, 0 included).
    pub channels: BTreeMap<String, u64>,
    /// Messages written, all channels.
    pub messages: u64,
    /// Messages the recorder received but could not queue (its queue was full).
    pub dropped: u64,
    /// The file was finished (summary and footer written).
    pub finished: bool,
    /// The file's size.
    pub file_bytes: u64,
    /// The recorder's exit code (`null`: never reaped).
    pub exit_code: Option<i32>,
    /// Why the recording ended early or is not whole, if it did or is not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ended: Option<String>,
}

/// What the logs held.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordingSummary {
    /// Interval logs read.
    pub logs: usize,
    /// Lines skipped (unreadable).
    pub skipped_lines: u64,
    /// Intervals written.
    pub intervals_written: u64,
    /// Intervals merged into the next.
    pub intervals_merged: u64,
    /// Values above the histograms' range.
    pub values_saturated: u64,
}

/// The latency report's section of the summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LatencySummary {
    /// `"us"`.
    pub unit: String,
    /// Capture → the robot's frame on the link (`null` if not logged).
    pub end_to_end: Option<Percentiles>,
    /// Every hop.
    pub hops: BTreeMap<String, Percentiles>,
    /// Coordinated-omission correction.
    pub coordinated_omission: CoordinatedOmission,
    /// What the logs held.
    pub recording: RecordingSummary,
}

/// A periodic loop's lateness, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LoopSummary {
    /// Median lateness.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
    /// Iterations.
    pub count: u64,
    /// The loop's period (`null` if not known).
    pub period: Option<f64>,
    /// Overruns (`null` if not known).
    pub overruns: Option<u64>,
}

/// The exit report of process `name`, if it wrote one that reads as `T`'s.
fn read_report<T: DeserializeOwned>(out: &Path, name: &str) -> Option<ExitReport<T>> {
    let path = runtime::report::process_report_path(out, name);
    let bytes = std::fs::read(&path).ok()?;
    serde_json::from_slice(&bytes).ok()
}

/// Whether process `name` wrote an exit report (of any shape).
fn has_report(out: &Path, name: &str) -> bool {
    read_report::<serde_json::Value>(out, name).is_some()
}

/// Builds the summary (without the latency sections: [`crate::launch::write_summary`] adds
/// them).
pub fn build(i: Inputs<'_>) -> Summary {
    let sim = read_report::<FieldSimReport>(i.out, "field-sim").and_then(|r| r.body);
    let vision = read_report::<VisionReport>(i.out, "vision").and_then(|r| r.body);
    let strategy = read_report::<StrategyReport>(i.out, "strategy").and_then(|r| r.body);
    let processes = i
        .services
        .iter()
        .map(|s| {
            let steady_allocs =
                read_report::<serde_json::Value>(i.out, &s.name).and_then(|r| r.steady_allocs);
            ProcessSummary {
                name: s.name.clone(),
                pid: s.pid,
                exit_code: s.exit_code,
                restarts: s.restarts,
                steady_allocs,
                report: has_report(i.out, &s.name),
            }
        })
        .collect();
    let unwritten = i
        .services
        .iter()
        .filter_map(|s| {
            let Some(r) = read_report::<serde_json::Value>(i.out, &s.name) else {
                return Some(format!(
                    "proc/{}.json: not written (see logs/{}.log)",
                    s.name, s.name
                ));
            };
            let lost = r.body.as_ref()?["latency"]["write_errors"].as_u64()?;
            (lost > 0).then(|| {
                format!(
                    "latency/{}.hlog: {lost} intervals not written (the rest is whole)",
                    s.name
                )
            })
        })
        .chain(i.events_log_error.map(|e| {
            format!(
                "{}: {e}; later events are missing",
                crate::supervisor::EVENTS_FILE
            )
        }))
        .chain(i.recording.as_ref().filter(|r| !r.finished).map(|r| {
            format!(
                "{}: not finished ({}); it holds every whole record written",
                r.file,
                r.ended.as_deref().unwrap_or("no reason known")
            )
        }))
        .collect();
    let score = match &sim {
        Some(s) => s.score,
        None => {
            let g = i.last_game.unwrap_or_default();
            Score {
                us: g.score_us,
                them: g.score_them,
            }
        }
    };
    let robots = sim
        .iter()
        .flat_map(|s| &s.robots)
        .map(|r| {
            let f = &r.firmware;
            RobotSummary {
                id: r.id,
                accepted: f.accepted,
                rejected: f.rejected_corrupt + f.rejected_foreign + f.rejected_stale,
                watchdog_stops: f.watchdog_stops,
                ttl_stops: f.ttl_stops,
                rejected_corrupt: f.rejected_corrupt,
                rejected_foreign: f.rejected_foreign,
                rejected_stale: f.rejected_stale,
                sessions: f.sessions,
            }
        })
        .collect();
    let rendered = sim.as_ref().map_or(0, |s| s.frames_rendered);
    let mut cpu: Vec<(String, CpuUse)> =
        i.services.iter().map(|s| (s.name.clone(), s.cpu)).collect();
    if let Some(c) = i.recorder_cpu {
        cpu.push((crate::record::NAME.to_string(), c));
    }
    // The spinners are the launcher's threads, reported on their own row.
    let mut launcher = CpuUse::of_self();
    if let Some(c) = i.idle_poll_cpu {
        launcher.sub(c);
        cpu.push((crate::idle_poll::NAME.to_string(), c));
    }
    cpu.push(("soccer".to_string(), launcher));
    Summary {
        duration_s: (i.wall_s * 1000.0).round() / 1000.0,
        opponent: i.config.game.opponent.name().to_string(),
        team_size: i.config.game.team_size,
        prefix: i.config.stack.prefix.clone(),
        score,
        processes,
        frames: Frames {
            rendered,
            processed: vision.as_ref().map_or(0, |v| v.frames_processed),
        },
        cpu: Some(CpuSummary::new(cpu, i.wall_s, rendered)),
        robots,
        vision_error: i.vision_error,
        safety_violations: sim.as_ref().map_or(0, |s| s.safety_violations),
        game: sim.as_ref().map(|s| s.game),
        interrupted: i.outcome.interrupted,
        failure: i.outcome.failed.clone(),
        restarts: i.services.iter().map(|s| s.restarts).sum(),
        stop_ms: i.outcome.stop_ms.map(|ms| (ms * 10.0).round() / 10.0),
        estop: EStopSummary {
            latched_at_start: i.outcome.estop_latched_at_start,
            latched_at_end: runtime::prefix::Latch::new(&i.config.stack.prefix, "soccer").is_set(),
        },
        supervisor_events: crate::supervisor::EVENTS_FILE.to_string(),
        iceoryx2: Iceoryx2Summary {
            files_removed_at_stop: i.iceoryx2_files_removed,
            files_left: i.iceoryx2_files_left,
        },
        strategy: strategy.map(|s| {
            let p = s.policy;
            StrategySummary {
                policy: p.source,
                algorithm: p.algorithm,
                learn_online: p.learn_online,
                decisions: p.decisions,
                formations: p.formations,
                defender_positions: p.defender_positions,
                transitions: p.transitions,
                saved: p.saved,
                save_error: p.save_error,
            }
        }),
        latency_us: None,
        loops: None,
        recording: i.recording,
        unwritten,
    }
}

/// Prints the score and a short summary.
pub fn print(s: &Summary, out: &Path) {
    println!(
        "score: us {} - {} them   ({} opponent, {:.1} s)",
        s.score.us, s.score.them, s.opponent, s.duration_s
    );
    println!(
        "frames: {} rendered, {} processed by vision",
        s.frames.rendered, s.frames.processed
    );
    println!(
        "vision error p99: ball {:.1} mm, robots {:.1} mm, heading {:.1} deg",
        s.vision_error.ball_mm_p99, s.vision_error.robot_mm_p99, s.vision_error.heading_deg_p99
    );
    for r in &s.robots {
        println!(
            "robot {}: {} frames accepted, {} rejected, {} watchdog stops",
            r.id, r.accepted, r.rejected, r.watchdog_stops
        );
    }
    for p in &s.processes {
        let steady = match p.steady_allocs {
            None => "NOT MEASURED (never reached its steady state)".to_string(),
            Some(n) => n.to_string(),
        };
        let exit = p.exit_code.map_or("null".to_string(), |c| c.to_string());
        println!(
            "process {:<10} pid {:<7} exit {exit:<4} steady allocations {steady}",
            p.name, p.pid,
        );
    }
    let cpu = s
        .cpu
        .iter()
        .flat_map(|c| c.processes.iter().chain([&c.total]));
    if let Some(c) = &s.cpu {
        println!(
            "cpu (share of one core; context switches per frame of {}):",
            c.frames
        );
    }
    for c in cpu {
        println!(
            "  {:<10} user {:>7.2} s  system {:>7.2} s  {:>5.1} %  switches/frame {}",
            c.name,
            c.user_s,
            c.system_s,
            c.core_share * 100.0,
            c.switches_per_frame
                .map_or("-".to_string(), |x| format!("{x:.1}")),
        );
    }
    if let Some(st) = &s.strategy {
        println!(
            "strategy: policy {}, {} decisions: formations attack {} / normal {} / defense {}, defender left {} / middle {} / right {}",
            st.policy.as_deref().unwrap_or("built-in"),
            st.decisions,
            st.formations.attack,
            st.formations.normal,
            st.formations.defense,
            st.defender_positions.left,
            st.defender_positions.middle,
            st.defender_positions.right,
        );
    }
    println!("safety violations: {}", s.safety_violations);
    if let Some(r) = &s.recording {
        println!(
            "recording: {} messages on {} channels, {} dropped, {:.1} MB, {} ({})",
            r.messages,
            r.channels.len(),
            r.dropped,
            r.file_bytes as f64 / 1e6,
            if r.finished {
                "finished"
            } else {
                "NOT FINISHED"
            },
            r.file
        );
    }
    if let Some(ms) = s.stop_ms {
        println!("stopped in {ms:.0} ms");
    }
    if s.estop.latched_at_end {
        println!(
            "EMERGENCY STOP LATCHED: the robots stay stopped at the next start until `soccer estop --release`"
        );
    }
    if let Some(f) = &s.failure {
        println!("FAILED: {f}");
    }
    if !s.unwritten.is_empty() {
        println!("NOT WRITTEN ({}):", out.display());
        for u in &s.unwritten {
            println!("  {u}");
        }
    }
    println!("summary: {}", out.join("summary.json").display());
}
