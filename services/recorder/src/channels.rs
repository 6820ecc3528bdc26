//! What a recording holds: one channel per iceoryx2 service recorded, its topic the
//! service's name, its schema the payload's ([`crate::msgs`], [`crate::image`]), and which
//! of the payload's own times is its messages' log time.

use runtime::config::StackConfig;
use runtime::ipc::Qos;
use shared_types::services as names;
use shared_types::{
    ControlStatus, Detections, EStop, GameState, GroundTruth, Identified, LinkStatus, RobotCommand,
    SimTelemetry, StageInputs, TeamCommand,
};

use crate::msgs::{Message, TypeDef};

/// The stages whose input stamps are recorded (`soccer/<stage>/inputs`).
pub const STAGES_WITH_INPUTS: [&str; 2] = ["strategy", "control"];

/// A payload's publish time (`CLOCK_MONOTONIC` ns): a recorded message's log time.
pub trait Stamped {
    /// The time.
    fn publish_ns(&self) -> u64;

    /// For a payload numbered within a run of its publisher: the run and the number
    /// (`StageInputs`: `started_ns` and `seq`), so that a gap can be counted.
    fn run_and_seq(&self) -> Option<(u64, u64)> {
        None
    }
}

// The publish time a payload carries is its id within its service (`Identified`, one
// mapping for the recorder and the replay).
macro_rules! stamped {
    ($($t:ty),* $(,)?) => {$(
        impl Stamped for $t {
            fn publish_ns(&self) -> u64 {
                Identified::id(self)
            }
        }
    )*};
}

stamped!(
    Detections,
    TeamCommand,
    RobotCommand,
    LinkStatus,
    ControlStatus,
    EStop,
    GameState,
    SimTelemetry,
    GroundTruth,
);

impl Stamped for StageInputs {
    /// The stage publishes its stamps after its work: its last clock reading (or the
    /// wake-up's time, without one) is the nearest time it carries.
    fn publish_ns(&self) -> u64 {
        self.clock_ns.iter().copied().fold(self.wake_ns, u64::max)
    }

    fn run_and_seq(&self) -> Option<(u64, u64)> {
        Some((self.started_ns, self.seq))
    }
}

/// What a channel carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `Detections`.
    Detections,
    /// `TeamCommand`.
    TeamCommand,
    /// `RobotCommand` of one robot.
    RobotCommand,
    /// `LinkStatus` of one robot.
    LinkStatus,
    /// `ControlStatus`.
    ControlStatus,
    /// `EStop`.
    EStop,
    /// `GameState`.
    GameState,
    /// `SimTelemetry`.
    SimTelemetry,
    /// `GroundTruth`.
    GroundTruth,
    /// `StageInputs` of one stage.
    StageInputs,
    /// Camera frames, as `sensor_msgs/msg/Image`.
    Frame,
}

impl Kind {
    /// The schema's definition (`None` for frames).
    pub fn def(self) -> Option<&'static TypeDef> {
        Some(match self {
            Kind::Detections => Detections::DEF,
            Kind::TeamCommand => TeamCommand::DEF,
            Kind::RobotCommand => RobotCommand::DEF,
            Kind::LinkStatus => LinkStatus::DEF,
            Kind::ControlStatus => ControlStatus::DEF,
            Kind::EStop => EStop::DEF,
            Kind::GameState => GameState::DEF,
            Kind::SimTelemetry => SimTelemetry::DEF,
            Kind::GroundTruth => GroundTruth::DEF,
            Kind::StageInputs => StageInputs::DEF,
            Kind::Frame => return None,
        })
    }

    /// The schema name.
    pub fn schema_name(self) -> String {
        match self.def() {
            Some(d) => d.schema_name(),
            None => crate::image::SCHEMA_NAME.to_string(),
        }
    }

    /// The full schema text.
    pub fn schema_text(self) -> String {
        match self.def() {
            Some(d) => d.schema_text(),
            None => crate::image::schema_text(),
        }
    }

    /// The QoS the service's publishers use (whoever opens a service first creates it, and
    /// the recorder opens every one before the services start).
    pub fn qos(self, config: &StackConfig) -> Qos {
        match self {
            Kind::Detections | Kind::TeamCommand | Kind::GroundTruth | Kind::StageInputs => {
                Qos::STREAM
            }
            Kind::RobotCommand
            | Kind::LinkStatus
            | Kind::ControlStatus
            | Kind::GameState
            | Kind::SimTelemetry => Qos::STATE,
            Kind::EStop => Qos::many_senders(config.control.estop_senders),
            // The frame service has its own QoS (runtime::ipc).
            Kind::Frame => Qos::STREAM,
        }
    }
}

/// One channel of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Spec {
    /// The topic: the iceoryx2 service's name.
    pub topic: String,
    /// What it carries.
    pub kind: Kind,
}

/// Every channel a recording of `config`'s stack has, in the file's order; the camera only
/// when `frames_every` > 0.
pub fn list(config: &StackConfig, frames_every: u32) -> Vec<Spec> {
    let spec = |topic: &str, kind| Spec {
        topic: topic.to_string(),
        kind,
    };
    let mut v = vec![
        spec(names::DETECTIONS, Kind::Detections),
        spec(names::TEAM_COMMAND, Kind::TeamCommand),
    ];
    for r in &config.robots {
        v.push(spec(&names::robot_command(r.id), Kind::RobotCommand));
    }
    for r in &config.robots {
        v.push(spec(&names::link_status(r.id), Kind::LinkStatus));
    }
    v.extend([
        spec(names::CONTROL_STATUS, Kind::ControlStatus),
        spec(names::ESTOP, Kind::EStop),
        spec(names::GAME_STATE, Kind::GameState),
        spec(names::SIM_TELEMETRY, Kind::SimTelemetry),
        spec(names::GROUND_TRUTH, Kind::GroundTruth),
    ]);
    for s in STAGES_WITH_INPUTS {
        v.push(spec(&names::stage_inputs(s), Kind::StageInputs));
    }
    if frames_every > 0 {
        v.push(spec(names::CAMERA_FRAME, Kind::Frame));
    }
    v
}
