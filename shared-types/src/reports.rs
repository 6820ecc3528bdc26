//! The exit report every service process writes (`DIR/proc/<name>.json`) and the launcher
//! reads back for `summary.json`: one struct shared by writer and reader, so the two cannot
//! drift. The JSON shapes are the README's; `tests/reports.rs` reads reports written before
//! these structs existed and writes them out unchanged.

use serde::{Deserialize, Serialize};

use crate::ControlMode;

/// Counters of a loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LoopStats {
    /// Wake-ups.
    pub iterations: u64,
    /// Ticks that woke more than one period late (the missed ticks were skipped).
    pub overruns: u64,
    /// Ticks skipped because of overruns.
    pub skipped_ticks: u64,
    /// Largest wake-up lateness seen.
    pub max_lateness_ns: u64,
}

/// Counters of one latency log, summed over all its recorders.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LatencyStats {
    /// Interval histograms written to the file.
    pub intervals_written: u64,
    /// Interval boundaries at which a hop could not hand over its histogram (no spare back
    /// from the writer, or its queue full) and kept accumulating into the same interval.
    pub intervals_merged: u64,
    /// Values above the histograms' highest trackable value, recorded as that value.
    pub values_saturated: u64,
    /// Calls with a hop index the recorder does not have (ignored).
    pub bad_hop: u64,
    /// Intervals the writer failed to write.
    pub write_errors: u64,
}

impl LatencyStats {
    /// Adds `other` field by field.
    pub fn add(&mut self, other: &LatencyStats) {
        self.intervals_written += other.intervals_written;
        self.intervals_merged += other.intervals_merged;
        self.values_saturated += other.values_saturated;
        self.bad_hop += other.bad_hop;
        self.write_errors += other.write_errors;
    }
}

/// What every process's exit report says about the process, whatever the service: the
/// service's own fields (`body`) are flattened beside these. A service whose body failed
/// reports `error` and no body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExitReport<T> {
    /// The service's own fields.
    #[serde(flatten)]
    pub body: Option<T>,
    /// Why the service failed (its body returned an error).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The process's name (`srp-tx-3`).
    pub name: String,
    /// Its pid.
    pub pid: u32,
    /// Its exit code.
    pub exit_code: i32,
    /// Heap allocations in its steady state; `None` if it never reached one (nothing was
    /// measured).
    pub steady_allocs: Option<u64>,
    /// Heap allocations of the whole run.
    pub total_allocs: u64,
    /// It reached its steady state.
    pub steady_marked: bool,
    /// Threads whose allocations are not counted.
    pub exempt_threads: Vec<String>,
}

/// What a stage's driver counts for it (`runtime::stage`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StageCounts {
    /// The loop.
    #[serde(rename = "loop")]
    pub loop_stats: LoopStats,
    /// The latency log.
    pub latency: LatencyStats,
    /// Failed port operations (a loan, a send, a receive).
    pub port_errors: u64,
}

/// Three counts by formation or by defender position.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ByFormation {
    /// Attack formation.
    pub attack: u64,
    /// Normal formation.
    pub normal: u64,
    /// Defense formation.
    pub defense: u64,
}

/// Three counts by defender position.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ByDefenderPosition {
    /// Left.
    pub left: u64,
    /// Middle.
    pub middle: u64,
    /// Right.
    pub right: u64,
}

/// vision's exit report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct VisionReport {
    /// Loop, latency and port counters.
    #[serde(flatten)]
    pub counts: StageCounts,
    /// Frames processed (detections published).
    pub frames_processed: u64,
    /// Frames dropped because a newer one was waiting.
    pub frames_skipped: u64,
    /// Wake-ups on the deadline, with no frame.
    pub deadline_misses: u64,
    /// The camera calibration converged.
    pub calibrated: bool,
    /// At which frame it did (0: never).
    pub calibrated_at_frame: u64,
    /// Frames refused (bad header or size).
    pub rejected_frames: u64,
    /// Frames with too many blobs to trust.
    pub cluttered_frames: u64,
    /// Frames used for calibration.
    pub calibration_frames: u64,
    /// Frames segmented whole: calibration, a lost or unseen object, a miss in its region,
    /// and the periodic safety net (`None` in reports from before regions of interest).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub full_searches: Option<u64>,
    /// Frames in which only the regions of interest around the tracks were segmented.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roi_frames: Option<u64>,
    /// Frames whose region search missed an object, so the whole frame was searched too.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roi_misses: Option<u64>,
    /// Of the full searches, those that classified a sparse grid first and segmented only
    /// around what it found (`None` in reports from before the coarse search).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coarse_searches: Option<u64>,
    /// Full searches made because the safety net's scan hit a pixel outside every region
    /// (`None` in reports from before the scan).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scan_hits: Option<u64>,
}

/// The formation policy's part of strategy's exit report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PolicyReport {
    /// The policy file base (`None`: the built-in choice).
    pub source: Option<String>,
    /// The learning rule (`zsq`, `qlambda`, `minimaxq`), if a policy is loaded.
    pub algorithm: Option<String>,
    /// Online learning was on.
    pub learn_online: bool,
    /// Choices made.
    pub decisions: u64,
    /// Updates learnt online.
    pub transitions: u64,
    /// Attacker changes seen by the policy.
    pub attacker_changes: u64,
    /// Choices by formation.
    pub formations: ByFormation,
    /// Choices by defender position.
    pub defender_positions: ByDefenderPosition,
    /// The files written at the end (`None`: none).
    pub saved: Option<Vec<String>>,
    /// Why saving failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub save_error: Option<String>,
}

/// strategy's exit report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StrategyReport {
    /// Loop, latency and port counters.
    #[serde(flatten)]
    pub counts: StageCounts,
    /// Team commands published.
    pub commands: u64,
    /// Detections dropped because a newer one was waiting.
    pub detections_skipped: u64,
    /// Wake-ups on the deadline, with no detections.
    pub deadline_misses: u64,
    /// Times the attacker role changed hands.
    pub attacker_changes: u64,
    /// Frames by formation.
    pub formation_frames: ByFormation,
    /// Frames by defender position.
    pub defender_position_frames: ByDefenderPosition,
    /// The formation policy.
    pub policy: PolicyReport,
}

/// Supervision ticks by control mode, indexed by the mode's wire value. In JSON, an object
/// keyed by [`ControlMode::name`] in [`ControlMode::ALL`]'s order, so the names are written
/// once, on the enum.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TicksByMode(pub [u64; ControlMode::COUNT]);

impl TicksByMode {
    /// The ticks spent in `mode`.
    pub fn get(&self, mode: ControlMode) -> u64 {
        self.0[mode as usize]
    }
}

impl Serialize for TicksByMode {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(ControlMode::COUNT))?;
        for m in ControlMode::ALL {
            map.serialize_entry(m.name(), &self.get(m))?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for TicksByMode {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let by_name = std::collections::BTreeMap::<String, u64>::deserialize(d)?;
        let mut ticks = [None; ControlMode::COUNT];
        for (name, n) in by_name {
            let mode: ControlMode = name.parse().map_err(D::Error::custom)?;
            ticks[mode as usize] = Some(n);
        }
        let mut out = [0; ControlMode::COUNT];
        for m in ControlMode::ALL {
            out[m as usize] = ticks[m as usize].ok_or_else(|| D::Error::missing_field(m.name()))?;
        }
        Ok(TicksByMode(out))
    }
}

/// control's exit report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ControlReport {
    /// Loop, latency and port counters.
    #[serde(flatten)]
    pub counts: StageCounts,
    /// Team commands received.
    pub commands_in: u64,
    /// Robot commands published.
    pub commands_out: u64,
    /// Emergency stops received.
    pub estop_requests: u64,
    /// Releases of the latch seen.
    pub estop_releases: u64,
    /// Failed writes of the latch.
    pub estop_latch_write_errors: u64,
    /// Ticks by mode.
    pub ticks_by_mode: TicksByMode,
}

/// One transmitter's exit report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SrpTxReport {
    /// Loop, latency and port counters.
    #[serde(flatten)]
    pub counts: StageCounts,
    /// The robot.
    pub robot: u8,
    /// SRP frames written in full.
    pub frames_sent: u64,
    /// Of them, stop frames.
    pub stop_frames: u64,
    /// Stop and closing frames written at shutdown.
    pub goodbye_frames: u32,
    /// Successful connections.
    pub connects: u32,
    /// Failed attempts and broken links.
    pub failures: u32,
    /// `srp.mode`.
    pub mode: String,
}

/// A robot's firmware counters and fault effects in field-sim's exit report.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RobotReport {
    /// Robot id.
    pub id: u8,
    /// Its firmware's counters at the end, as its telemetry carried them.
    #[serde(flatten)]
    pub firmware: crate::FirmwareCounters,
    /// Bytes a corruption fault flipped.
    pub fault_bytes_corrupted: u64,
    /// Connections a link fault closed.
    pub fault_connections_dropped: u64,
    /// Times a link fault took the link down.
    pub fault_link_downs: u64,
    /// The last frame the robot accepted carried the closing flag: its transmitter closed
    /// the link in order. Missing in reports written before it existed (false).
    #[serde(default)]
    pub last_frame_closing: bool,
}

/// Fault requests field-sim served.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FaultsServed {
    /// Applied requests by kind (the `FaultKind` names).
    pub applied: std::collections::BTreeMap<String, u64>,
    /// Refused: unknown kind.
    pub refused_unknown_kind: u64,
    /// Refused: no such robot.
    pub refused_no_such_robot: u64,
    /// Refused: bad parameter.
    pub refused_bad_parameter: u64,
}

/// The score.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Score {
    /// Our goals.
    pub us: u32,
    /// Theirs.
    pub them: u32,
}

/// The match as field-sim's referee left it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MatchReport {
    /// Time in play.
    pub match_clock_ms: u64,
    /// Free balls called.
    pub free_balls: u32,
    /// `GamePhase` as u8.
    pub phase: u8,
    /// Our team said it was ready.
    pub team_ready: bool,
}

/// field-sim's exit report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FieldSimReport {
    /// The physics loop.
    #[serde(rename = "loop")]
    pub loop_stats: LoopStats,
    /// The latency log.
    pub latency: LatencyStats,
    /// Physics steps run.
    pub physics_steps: u64,
    /// Camera frames captured.
    pub frames_captured: u64,
    /// Of them, rendered and published.
    pub frames_rendered: u64,
    /// Dropped because the camera thread was still busy.
    pub frames_dropped_busy_camera: u64,
    /// Dropped by a camera fault.
    pub frames_dropped_fault: u64,
    /// Physics steps with a safety violation.
    pub safety_violations: u64,
    /// Fault requests served.
    pub faults: FaultsServed,
    /// The score.
    pub score: Score,
    /// The match.
    pub game: MatchReport,
    /// Our robots simulated here.
    pub robots: Vec<RobotReport>,
}

/// One channel of the recorder's exit report.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordedChannel {
    /// The topic: the iceoryx2 service recorded (`soccer/robot/2/link`).
    pub topic: String,
    /// Messages written to the file.
    pub messages: u64,
    /// Bytes of message data written (CDR, header included).
    pub bytes: u64,
    /// Messages received but not written: the recorder's queue (or its pool of frame
    /// buffers) was full.
    pub dropped: u64,
}

/// The recorder's exit report (`soccer run --record FILE.mcap`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecorderReport {
    /// The MCAP file.
    pub file: String,
    /// Every channel, in the file's channel order.
    pub channels: Vec<RecordedChannel>,
    /// Messages written, all channels.
    pub messages: u64,
    /// Messages dropped, all channels.
    pub dropped: u64,
    /// The file's size at the end.
    pub file_bytes: u64,
    /// The file was finished: summary section, footer and end magic written.
    pub finished: bool,
    /// Why writing stopped early, if it did (the file then ends at its last whole record).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub write_error: Option<String>,
    /// Camera frames seen (recorded or not; every N-th is recorded).
    pub frames_seen: u64,
    /// Camera frames whose numbers were skipped between two seen (a camera-drop fault, or
    /// frames lost before the recorder received them: the frame service buffers two).
    pub frames_unseen: u64,
    /// Gaps in the stage input stamps' `seq` (a message lost before the recorder received
    /// it: its subscriber's buffer overflowed).
    pub stage_input_gaps: u64,
    /// The receive loop.
    #[serde(rename = "loop")]
    pub loop_stats: LoopStats,
    /// Failed receives.
    pub port_errors: u64,
    /// CPU time the whole process used (both threads), user and system, ms.
    pub cpu_ms: f64,
}
