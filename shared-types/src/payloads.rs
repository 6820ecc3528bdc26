//! Every IPC payload. Each is `#[repr(C)]`, fixed size, free of implicit padding (checked by
//! the `const` assertions at the bottom) and documented field by field in the README.

use iceoryx2::prelude::ZeroCopySend;

use crate::geometry::MAX_TEAM_SIZE;

mod faults;
mod stamps;
pub use faults::*;
pub use stamps::*;

/// Pixel format of [`FrameHeader::format`]: 8-bit R, G, B, row-major, no row padding.
pub const PIXEL_FORMAT_RGB8: u32 = 1;
/// Default camera width.
pub const CAMERA_WIDTH_PX: u32 = 640;
/// Default camera height.
pub const CAMERA_HEIGHT_PX: u32 = 480;
/// Largest frame the camera service carries (1280 × 960 RGB).
pub const MAX_FRAME_BYTES: usize = 1280 * 960 * 3;

/// Marks an id field that names nothing (no robot, no frame).
pub const NONE_U8: u8 = u8::MAX;

/// User header of a camera frame. The payload is a `[u8]` slice of
/// `height * stride_bytes` bytes in [`PIXEL_FORMAT_RGB8`].
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::FrameHeader")]
#[repr(C)]
pub struct FrameHeader {
    /// Camera frame counter, from 1, incremented by one per rendered frame.
    pub frame_no: u64,
    /// Capture (exposure) time of the frame.
    pub capture_ns: u64,
    /// Time the frame was handed to the transport.
    pub publish_ns: u64,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Bytes per row.
    pub stride_bytes: u32,
    /// Pixel format, [`PIXEL_FORMAT_RGB8`].
    pub format: u32,
}

/// Per-hop trace that travels with the data: when this hop received its input and when it
/// published its output. With the capture time it gives every hop's latency.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::HopStamp")]
#[repr(C)]
pub struct HopStamp {
    /// Camera frame the data was computed from (0: none).
    pub frame_no: u64,
    /// Capture time of that camera frame.
    pub capture_ns: u64,
    /// When this hop received its input.
    pub recv_ns: u64,
    /// When this hop published its output.
    pub publish_ns: u64,
}

/// One robot as seen by vision, in the field frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::DetectedRobot")]
#[repr(C)]
pub struct DetectedRobot {
    /// Centre x.
    pub x_mm: f32,
    /// Centre y.
    pub y_mm: f32,
    /// Heading, counter-clockwise from +x, in (-π, π].
    pub heading_rad: f32,
    /// Velocity x, from the tracker.
    pub vx_mm_s: f32,
    /// Velocity y, from the tracker.
    pub vy_mm_s: f32,
    /// Angular velocity, from the tracker.
    pub omega_rad_s: f32,
    /// Robot id within its team (0..team size); for opponents the id patch seen.
    pub id: u8,
    /// 1 when seen in this frame or predicted by the tracker for a short while, else 0.
    pub valid: u8,
    /// Frames since the robot was last measured (0: measured in this frame).
    pub frames_unseen: u8,
    /// Always 0.
    pub _reserved: u8,
}

/// The ball as seen by vision.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::DetectedBall")]
#[repr(C)]
pub struct DetectedBall {
    /// Centre x.
    pub x_mm: f32,
    /// Centre y.
    pub y_mm: f32,
    /// Velocity x, from the tracker.
    pub vx_mm_s: f32,
    /// Velocity y, from the tracker.
    pub vy_mm_s: f32,
    /// 1 when seen or predicted, else 0.
    pub valid: u8,
    /// Frames since last measured.
    pub frames_unseen: u8,
    /// Always 0.
    pub _reserved: [u8; 2],
}

/// Vision output: one message per processed camera frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::Detections")]
#[repr(C)]
pub struct Detections {
    /// Frame trace (frame number, capture time, vision receive and publish times).
    pub stamp: HopStamp,
    /// The ball.
    pub ball: DetectedBall,
    /// Our robots, indexed by robot id.
    pub ours: [DetectedRobot; MAX_TEAM_SIZE],
    /// Opponents, in no particular order.
    pub theirs: [DetectedRobot; MAX_TEAM_SIZE],
    /// 1 once the camera calibration has converged; detections before that are invalid.
    pub calibrated: u8,
    /// Always 0.
    pub _reserved: [u8; 3],
}

/// Roles of §2.1 of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Role {
    /// No role: not in play.
    None = 0,
    /// Goes for the ball and shoots.
    Attacker = 1,
    /// Guards our goal.
    Goalie = 2,
    /// One of the two helpers at the formation positions.
    Helper = 3,
    /// Guards in front of the goalie.
    Defender = 4,
}

impl Role {
    /// From the wire value; unknown values are `None`.
    pub fn from_u8(v: u8) -> Role {
        match v {
            1 => Role::Attacker,
            2 => Role::Goalie,
            3 => Role::Helper,
            4 => Role::Defender,
            _ => Role::None,
        }
    }
}

/// Helper formations (Fig. 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Formation {
    /// Helpers on both sides of the attacker, half way to the opponent's goal line.
    Attack = 0,
    /// Helpers aligned with the attacker.
    Normal = 1,
    /// Helpers on both sides, half way between our goal and the attacker.
    Defense = 2,
}

/// Defender positions (Fig. 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum DefenderPosition {
    /// In front of the goal area, on the left (+y) side.
    Left = 0,
    /// In front of the goal area, centred on the ball's line to our goal.
    Middle = 1,
    /// In front of the goal area, on the right (-y) side.
    Right = 2,
}

/// A wheel command for one robot.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::WheelCommand")]
#[repr(C)]
pub struct WheelCommand {
    /// Left wheel surface speed, positive forward.
    pub left_mm_s: f32,
    /// Right wheel surface speed, positive forward.
    pub right_mm_s: f32,
    /// [`Role`] as u8.
    pub role: u8,
    /// 1 if this robot is commanded, 0 if it is left out.
    pub active: u8,
    /// Always 0.
    pub _reserved: [u8; 2],
}

/// Strategy output: one message per detection message.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::TeamCommand")]
#[repr(C)]
pub struct TeamCommand {
    /// Frame trace (frame, capture time, strategy receive and publish times).
    pub stamp: HopStamp,
    /// Per robot id.
    pub robots: [WheelCommand; MAX_TEAM_SIZE],
    /// [`Formation`] as u8.
    pub formation: u8,
    /// [`DefenderPosition`] as u8.
    pub defender_position: u8,
    /// Robot id of the attacker, or [`NONE_U8`].
    pub attacker: u8,
    /// Always 0.
    pub _reserved: [u8; 9],
}

/// Control's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ControlMode {
    /// Waiting for links before kickoff.
    Connecting = 0,
    /// Forwarding strategy's commands.
    Strategy = 1,
    /// Strategy (or vision) is stale or silent: control commands the safe behaviour (stop).
    Safe = 2,
    /// Referee says stop or halt, or the game has not started: robots stand still.
    Stopped = 3,
    /// Emergency stop: every robot stopped until the stack is restarted.
    EStop = 4,
}

impl ControlMode {
    /// How many modes there are: an exhaustive match, so a new mode does not compile until
    /// it is counted here, and then not until it is listed in [`ControlMode::ALL`].
    pub const COUNT: usize = match ControlMode::Connecting {
        ControlMode::Connecting
        | ControlMode::Strategy
        | ControlMode::Safe
        | ControlMode::Stopped
        | ControlMode::EStop => 5,
    };

    /// Every mode, each at its wire value.
    pub const ALL: [ControlMode; ControlMode::COUNT] = [
        ControlMode::Connecting,
        ControlMode::Strategy,
        ControlMode::Safe,
        ControlMode::Stopped,
        ControlMode::EStop,
    ];

    /// The name used in reports (control's `ticks_by_mode`), fault verdicts and on screen.
    pub fn name(self) -> &'static str {
        match self {
            ControlMode::Connecting => "connecting",
            ControlMode::Strategy => "strategy",
            ControlMode::Safe => "safe",
            ControlMode::Stopped => "stopped",
            ControlMode::EStop => "estop",
        }
    }

    /// From the wire value; unknown values are `Safe`.
    pub fn from_u8(v: u8) -> ControlMode {
        Self::ALL
            .get(usize::from(v))
            .copied()
            .unwrap_or(ControlMode::Safe)
    }
}

// `ALL` holds each mode at its wire value.
const _: () = {
    let mut i = 0;
    while i < ControlMode::ALL.len() {
        assert!(
            ControlMode::ALL[i] as usize == i,
            "ControlMode::ALL is in wire order"
        );
        i += 1;
    }
};

impl core::fmt::Display for ControlMode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not one of [`ControlMode::ALL`]'s.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownControlMode(pub String);

impl core::fmt::Display for UnknownControlMode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "unknown control mode `{}`: expected one of ", self.0)?;
        for (i, m) in ControlMode::ALL.iter().enumerate() {
            let sep = if i == 0 { "" } else { ", " };
            write!(f, "{sep}{m}")?;
        }
        Ok(())
    }
}

impl std::error::Error for UnknownControlMode {}

impl core::str::FromStr for ControlMode {
    type Err = UnknownControlMode;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ControlMode::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownControlMode(s.to_string()))
    }
}

/// Control output for one robot: what its transmitter sends.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::RobotCommand")]
#[repr(C)]
pub struct RobotCommand {
    /// Frame trace (frame, capture time, control receive and publish times). A stop command
    /// that control issued on its own carries the newest frame it knew of.
    pub stamp: HopStamp,
    /// Left wheel speed after control's limits.
    pub left_mm_s: f32,
    /// Right wheel speed after control's limits.
    pub right_mm_s: f32,
    /// Robot id.
    pub robot_id: u8,
    /// [`ControlMode`] as u8.
    pub mode: u8,
    /// [`Role`] as u8.
    pub role: u8,
    /// Always 0.
    pub _reserved: [u8; 5],
}

/// Link states of the connection-maintenance procedure (Fig. 13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum LinkState {
    /// Not connected and not trying.
    Disconnected = 0,
    /// Opening the link.
    Connecting = 1,
    /// Connected and streaming commands.
    Connected = 2,
    /// The link broke (write error, reset, stall).
    Lost = 3,
    /// Waiting before the next attempt.
    Backoff = 4,
}

impl LinkState {
    /// From the wire value; unknown values are `Lost`.
    pub fn from_u8(v: u8) -> LinkState {
        match v {
            0 => LinkState::Disconnected,
            1 => LinkState::Connecting,
            2 => LinkState::Connected,
            4 => LinkState::Backoff,
            _ => LinkState::Lost,
        }
    }
}

/// A transmitter's link state and counters, published on every change and at least every
/// 100 ms.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::LinkStatus")]
#[repr(C)]
pub struct LinkStatus {
    /// Time of this status.
    pub t_ns: u64,
    /// SRP frames written in full.
    pub frames_sent: u64,
    /// Bytes written.
    pub bytes_sent: u64,
    /// Successful connections.
    pub connects: u32,
    /// Failed attempts and broken links.
    pub failures: u32,
    /// Link session id of the current connection.
    pub session_id: u32,
    /// Camera frame of the last command sent.
    pub last_frame_no: u32,
    /// Robot id.
    pub robot_id: u8,
    /// [`LinkState`] as u8.
    pub state: u8,
    /// Always 0.
    pub _reserved: [u8; 6],
}

/// Control's status, published every supervision tick.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::ControlStatus")]
#[repr(C)]
pub struct ControlStatus {
    /// Time of this status.
    pub t_ns: u64,
    /// Supervision ticks so far.
    pub ticks: u64,
    /// Times control took over from strategy.
    pub takeovers: u32,
    /// Commands dropped because they were older than `max_command_age`.
    pub stale_dropped: u32,
    /// [`ControlMode`] as u8.
    pub mode: u8,
    /// 1 when every link is up or the link wait timed out: the team is ready for kickoff.
    pub ready: u8,
    /// Bit i set: robot i is in play (its link is up).
    pub in_play_mask: u8,
    /// Bit i set: robot i's link is connected.
    pub link_up_mask: u8,
    /// 1 while the prefix's emergency stop is latched (every robot held stopped until a
    /// person releases it with `soccer estop --release`).
    pub estop_latched: u8,
    /// Always 0.
    pub _reserved: [u8; 3],
}

/// Referee phases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum GamePhase {
    /// Before the first kickoff: waiting for both teams to be ready.
    PreGame = 0,
    /// Robots are at kickoff positions and must stand still until play starts.
    Kickoff = 1,
    /// The ball is in play.
    Play = 2,
    /// Play stopped (after a goal, before a free ball): robots stand still.
    Stop = 3,
    /// Match over or halted.
    Halt = 4,
}

impl GamePhase {
    /// The name shown on screen (`soccer top`) and in the launcher's status line.
    pub fn name(self) -> &'static str {
        match self {
            GamePhase::PreGame => "pre-game",
            GamePhase::Kickoff => "kickoff",
            GamePhase::Play => "play",
            GamePhase::Stop => "stop",
            GamePhase::Halt => "halt",
        }
    }

    /// From the wire value; unknown values are `Halt`.
    pub fn from_u8(v: u8) -> GamePhase {
        match v {
            0 => GamePhase::PreGame,
            1 => GamePhase::Kickoff,
            2 => GamePhase::Play,
            3 => GamePhase::Stop,
            _ => GamePhase::Halt,
        }
    }
}

/// Referee output, published on every change and every 100 ms.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::GameState")]
#[repr(C)]
pub struct GameState {
    /// Time of this state.
    pub t_ns: u64,
    /// Match clock: time spent in play.
    pub match_clock_ms: u64,
    /// Goals for us.
    pub score_us: u32,
    /// Goals for the opponents.
    pub score_them: u32,
    /// Free balls called so far.
    pub free_balls: u32,
    /// [`GamePhase`] as u8.
    pub phase: u8,
    /// 0: we kick off next, 1: they do.
    pub kickoff_team: u8,
    /// Always 0.
    pub _reserved: [u8; 2],
}

/// One robot in the ground truth.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::TruthRobot")]
#[repr(C)]
pub struct TruthRobot {
    /// Centre x.
    pub x_mm: f32,
    /// Centre y.
    pub y_mm: f32,
    /// Heading.
    pub heading_rad: f32,
    /// Actual left wheel speed.
    pub left_mm_s: f32,
    /// Actual right wheel speed.
    pub right_mm_s: f32,
    /// Left wheel reference (what the firmware drives).
    pub left_ref_mm_s: f32,
    /// Right wheel reference.
    pub right_ref_mm_s: f32,
    /// Camera frame of the command in force (0: none). Our robots only.
    pub command_frame_no: u32,
}

/// The ball in the ground truth.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::TruthBall")]
#[repr(C)]
pub struct TruthBall {
    /// Centre x.
    pub x_mm: f32,
    /// Centre y.
    pub y_mm: f32,
    /// Velocity x.
    pub vx_mm_s: f32,
    /// Velocity y.
    pub vy_mm_s: f32,
}

/// Ground truth at the capture time of one camera frame. For evaluation only: nothing in the
/// control path (vision, strategy, control, srp-tx) may open this service.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::GroundTruth")]
#[repr(C)]
pub struct GroundTruth {
    /// The camera frame this truth belongs to.
    pub frame_no: u64,
    /// Its capture time.
    pub capture_ns: u64,
    /// Simulated time since start.
    pub sim_time_ns: u64,
    /// The ball.
    pub ball: TruthBall,
    /// Our robots by id.
    pub ours: [TruthRobot; MAX_TEAM_SIZE],
    /// Opponents by index.
    pub theirs: [TruthRobot; MAX_TEAM_SIZE],
    /// Robots per team in this match.
    pub team_size: u8,
    /// Our robots by id: the command in force as the robot's firmware received it, one byte
    /// each ([`TruthCommand`]: in force, stop flag, the control mode it was issued in).
    pub command: [u8; MAX_TEAM_SIZE],
    /// Always 0.
    pub _reserved: [u8; 2],
}

/// What one byte of [`GroundTruth::command`] says about a robot's command in force.
///
/// | bits | meaning |
/// |---|---|
/// | 0–2 | the [`ControlMode`] the command was issued in, as the SRP frame carried it; 7: none (the transmitter had no command from control) |
/// | 3 | the command is a stop (stop or closing flag, or a time-to-live of 0) |
/// | 4–6 | 0 |
/// | 7 | a command is in force; 0: none (no frame accepted yet, or it ran out by time-to-live or watchdog) |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TruthCommand {
    /// A command is in force.
    pub in_force: bool,
    /// It is a stop.
    pub stop: bool,
    /// The control mode it was issued in (`None`: the transmitter had no command).
    pub mode: Option<ControlMode>,
}

impl TruthCommand {
    /// Bit 7 of the byte.
    pub const IN_FORCE: u8 = 0x80;
    /// Bit 3 of the byte.
    pub const STOP: u8 = 0x08;
    /// Bits 0–2 of the byte.
    pub const MODE_MASK: u8 = 0x07;
    /// The mode value that means "no command from control".
    pub const MODE_NONE: u8 = 0x07;

    /// The byte. A command that is not in force is 0.
    pub fn to_u8(self) -> u8 {
        if !self.in_force {
            return 0;
        }
        let mode = self
            .mode
            .map_or(Self::MODE_NONE, |m| m as u8 & Self::MODE_MASK);
        Self::IN_FORCE | if self.stop { Self::STOP } else { 0 } | mode
    }

    /// From the byte.
    pub fn from_u8(b: u8) -> TruthCommand {
        if b & Self::IN_FORCE == 0 {
            return TruthCommand::default();
        }
        let m = b & Self::MODE_MASK;
        TruthCommand {
            in_force: true,
            stop: b & Self::STOP != 0,
            mode: (m != Self::MODE_NONE).then(|| ControlMode::from_u8(m)),
        }
    }

    /// A command in force that control issued in [`ControlMode::Strategy`] and that is not a
    /// stop: the robot plays (its wheel speeds may be 0).
    pub fn plays(self) -> bool {
        self.in_force && !self.stop && self.mode == Some(ControlMode::Strategy)
    }
}

/// Counters of one robot's firmware (sr_listening), as its telemetry (and, by these field
/// names, in field-sim's exit report).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, serde::Serialize, serde::Deserialize,
)]
#[type_name("soccer::FirmwareCounters")]
#[repr(C)]
pub struct FirmwareCounters {
    /// Frames accepted.
    pub accepted: u64,
    /// Frames rejected: bad CRC or malformed.
    pub rejected_corrupt: u64,
    /// Frames rejected: another robot's port or service number.
    pub rejected_foreign: u64,
    /// Frames rejected: not newer than the last of this session, or of an old session.
    pub rejected_stale: u64,
    /// Bytes skipped while resynchronising.
    pub garbage_bytes: u64,
    /// Times the watchdog set the wheels to zero.
    pub watchdog_stops: u64,
    /// Times a frame's time-to-live ran out.
    pub ttl_stops: u64,
    /// Link sessions seen (connections accepted with at least one valid frame).
    pub sessions: u32,
    /// Camera frame of the last accepted command.
    pub last_frame_no: u32,
}

/// Simulator telemetry, published at 10 Hz.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::SimTelemetry")]
#[repr(C)]
pub struct SimTelemetry {
    /// Time of this telemetry.
    pub t_ns: u64,
    /// Physics steps done.
    pub physics_steps: u64,
    /// Physics steps that started late by more than one period.
    pub physics_overruns: u64,
    /// Camera frames rendered and published.
    pub frames_rendered: u64,
    /// Physics steps in which one of our robots drove on a command computed from a frame
    /// captured more than `max_command_age + watchdog` ago.
    pub safety_violations: u64,
    /// Per robot id.
    pub firmware: [FirmwareCounters; MAX_TEAM_SIZE],
    /// The longest stale drive, µs, that was going on at any time during the last telemetry
    /// interval (its whole length so far, not only the part in this interval): a stretch of
    /// physics steps in which one of our robots had a non-zero wheel reference while the
    /// command in force came from a frame captured more than `max_command_age` ago.
    pub stale_drive_max_us: u64,
    /// Camera frames the fault injector dropped so far (not rendered).
    pub frames_dropped: u64,
}

/// An emergency stop request (`soccer/control/estop`): control stops every robot and latches
/// the stop for the stack's prefix; every robot stays stopped, across restarts, until a person
/// releases it (`soccer estop --release`).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::EStop")]
#[repr(C)]
pub struct EStop {
    /// When it was requested (`CLOCK_MONOTONIC`).
    pub t_ns: u64,
    /// Pid of the requesting process.
    pub pid: u32,
    /// Always 0.
    pub _reserved: [u8; 4],
}

/// Most loops one process reports in [`Progress`].
pub const MAX_LOOPS: usize = 8;

/// A process's liveness report (`soccer/proc/<name>/progress`), published by its main loop at
/// most every [`PROGRESS_PERIOD_NS`] and on its first wake-up. Each steady-state loop of the
/// process counts its own wake-ups (on input or on deadline) in its slot of `wakeups`; the
/// supervisor kills a process whose slots stop moving.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::Progress")]
#[repr(C)]
pub struct Progress {
    /// When the report was published.
    pub t_ns: u64,
    /// Pid of the reporting process (a restarted process has a new one).
    pub pid: u32,
    /// Loops in use: slots `0..loops` of `wakeups`.
    pub loops: u8,
    /// Always 0.
    pub _reserved: [u8; 3],
    /// Wake-ups so far, per loop (slot 0: the main loop).
    pub wakeups: [u64; MAX_LOOPS],
}

/// The longest time between two [`Progress`] reports of a live main loop: it reports on the
/// first wake-up after this much time passed.
pub const PROGRESS_PERIOD_NS: u64 = 50_000_000;

const _: () = {
    assert!(core::mem::size_of::<FrameHeader>() == 40);
    assert!(core::mem::size_of::<HopStamp>() == 32);
    assert!(core::mem::size_of::<DetectedRobot>() == 28);
    assert!(core::mem::size_of::<DetectedBall>() == 20);
    assert!(core::mem::size_of::<Detections>() == 32 + 20 + 2 * 5 * 28 + 4);
    assert!(core::mem::size_of::<WheelCommand>() == 12);
    assert!(core::mem::size_of::<TeamCommand>() == 32 + 60 + 12);
    assert!(core::mem::size_of::<RobotCommand>() == 48);
    assert!(core::mem::size_of::<LinkStatus>() == 48);
    assert!(core::mem::size_of::<ControlStatus>() == 32);
    assert!(core::mem::size_of::<GameState>() == 32);
    assert!(core::mem::size_of::<TruthRobot>() == 32);
    assert!(core::mem::size_of::<TruthBall>() == 16);
    assert!(core::mem::size_of::<GroundTruth>() == 24 + 16 + 10 * 32 + 8);
    assert!(core::mem::size_of::<FirmwareCounters>() == 64);
    assert!(core::mem::size_of::<SimTelemetry>() == 40 + 5 * 64 + 16);
    assert!(core::mem::size_of::<EStop>() == 16);
    assert!(core::mem::size_of::<Progress>() == 16 + 8 * MAX_LOOPS);
};
