//! What the grader is given: the runner's injections and the stack's publications and
//! ground truth as they arrived ([`Record`]), and the limits from the stack's config.

use serde::{Deserialize, Serialize};
use shared_types::{ControlStatus, GroundTruth, LinkStatus, SimTelemetry};

use crate::faults::scenario::Fault;

/// Something the stack published (or ground truth), as the runner received it.
#[derive(Debug, Clone, PartialEq)]
pub enum Obs {
    /// Ground truth of one camera frame (time: its capture).
    Truth(GroundTruth),
    /// Control's status.
    Control(ControlStatus),
    /// A transmitter's link status.
    Link(LinkStatus),
    /// field-sim's telemetry.
    Telemetry(SimTelemetry),
    /// The referee's game phase (`GamePhase` wire value), from field-sim's game state.
    Game {
        /// The phase.
        phase: u8,
    },
    /// Vision's detections of camera frame `frame_no`.
    Detection {
        /// The camera frame.
        frame_no: u64,
    },
    /// A progress report of service `service` from process `pid`.
    Progress {
        /// The service.
        service: String,
        /// The reporting process.
        pid: u32,
    },
    /// The process `pid` of `service` no longer exists (seen in /proc).
    Gone {
        /// The service.
        service: String,
        /// The process.
        pid: u32,
    },
    /// The second transmitter's attempt on robot `robot`'s link: was it refused?
    Intrusion {
        /// The robot.
        robot: u8,
        /// The robot's radio refused the connection.
        refused: bool,
        /// Camera frame number its frames carried (to recognise them in ground truth).
        frame_no: u32,
    },
}

/// An observation and its time (`CLOCK_MONOTONIC`: the publication's own stamp where it has
/// one, else when the runner received it).
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped {
    /// When.
    pub t_ns: u64,
    /// What.
    pub obs: Obs,
}

/// One fault the runner injected.
#[derive(Debug, Clone, PartialEq)]
pub struct Injection {
    /// The fault.
    pub fault: Fault,
    /// When it took effect.
    pub injected_ns: u64,
    /// When it ended (link back, SIGCONT or the stalled process gone, stack started again;
    /// the release for an emergency stop).
    pub end_ns: u64,
    /// The processes it hit (kill, stall: one; stack-restart: every service's).
    pub pids: Vec<u32>,
    /// Why it could not be injected.
    pub error: Option<String>,
}

/// Everything recorded for one scenario.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Record {
    /// Why the stack was not in steady play when the scenario was to begin (`None`: it was).
    pub not_steady: Option<String>,
    /// The injections, in order.
    pub injections: Vec<Injection>,
    /// What the stack published during the scenario, in order of arrival.
    pub obs: Vec<Stamped>,
    /// The prefix was still latched after the scenario.
    pub left_latched: bool,
}

/// The limits a scenario is judged by (from the stack's config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Longest stale drive allowed: `srp.watchdog_ms` + one physics step.
    pub stale_drive_ms: f64,
    /// Every robot stopped this soon after an emergency stop: one SRP cycle + one frame.
    pub estop_stop_ms: f64,
    /// A stall longer than this is replaced (`supervision.hang_timeout_ms`).
    pub hang_timeout_ms: f64,
    /// Control publishes its status every tick: silence this long is a gap in its sequence
    /// (four ticks).
    pub status_gap_ms: f64,
    /// A hung process is replaced within this of the stall: hang timeout, the longest
    /// back-off, and a start-up allowance for the new process's first report.
    pub replace_ms: f64,
}
