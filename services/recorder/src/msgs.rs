//! The recorded payloads as ROS 2 messages: one schema per payload type (`ros2msg` text,
//! named `soccer_msgs/msg/<Type>`, nested types appended the ROS 2 way), and their CDR
//! encoding.
//!
//! Every payload is `#[repr(C)]` with its padding made explicit and each field at its
//! natural alignment, so plain CDR (XCDR1, little endian: each primitive aligned to its size
//! relative to the data after the 4-byte encapsulation header, structs and fixed arrays
//! without alignment of their own) lays the fields out exactly as the struct does. A
//! message's data is therefore the header `00 01 00 00` followed by the struct's bytes, and
//! decoding is a copy. `tests/layout.rs` proves it for every type: it parses each schema,
//! computes the CDR offset of every field, and compares them with `offset_of!` and
//! `size_of` of the Rust structs.
//!
//! Only types whose fields are all integers and floats are recorded (no `bool`, no enum),
//! so every bit pattern of a message's bytes is a valid value: [`Message`] is an `unsafe`
//! trait that says so, implemented here once per type with the reason.

use shared_types::{
    ControlStatus, DetectedBall, DetectedRobot, Detections, EStop, FirmwareCounters, GameState,
    GroundTruth, HopStamp, InputUse, LinkStatus, RobotCommand, SimTelemetry, StageInputs,
    TeamCommand, TruthBall, TruthRobot, WheelCommand,
};

/// The CDR encapsulation header of every message: plain CDR, little endian, no options.
pub const CDR_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The ROS 2 package every soccer schema belongs to.
pub const PACKAGE: &str = "soccer_msgs";

/// The separator ROS 2 puts before each nested definition in a message's full text.
pub const SEPARATOR: &str =
    "================================================================================";

/// One message type's definition: its name and its fields in `ros2msg` syntax, and the
/// types it nests.
#[derive(Debug)]
pub struct TypeDef {
    /// The type's name, without package (`Detections`).
    pub name: &'static str,
    /// Its fields, one per line (`float32 x_mm`).
    pub fields: &'static str,
    /// The types its fields use, directly.
    pub nested: &'static [&'static TypeDef],
}

impl TypeDef {
    /// The schema name: `soccer_msgs/msg/<name>`.
    pub fn schema_name(&self) -> String {
        format!("{PACKAGE}/msg/{}", self.name)
    }

    /// The full schema text: the fields, then each nested type (every level, each once, in
    /// the order first used) after the ROS 2 separator and `MSG: soccer_msgs/<name>`.
    pub fn schema_text(&self) -> String {
        let mut text = self.fields.to_string();
        let mut seen: Vec<&'static str> = Vec::new();
        let mut todo: Vec<&'static TypeDef> = self.nested.to_vec();
        while !todo.is_empty() {
            let t = todo.remove(0);
            if seen.contains(&t.name) {
                continue;
            }
            seen.push(t.name);
            text.push_str(SEPARATOR);
            text.push('\n');
            text.push_str(&format!("MSG: {PACKAGE}/{}\n", t.name));
            text.push_str(t.fields);
            todo.extend(t.nested.iter().copied());
        }
        text
    }
}

/// A payload type that is recorded as a message.
///
/// # Safety
///
/// `Self` is `#[repr(C)]`, has no padding bytes, and every bit pattern of
/// `size_of::<Self>()` bytes is a valid `Self` (its fields are integers, floats and arrays
/// and structs of them: no `bool`, no enum, no reference).
pub unsafe trait Message: Copy + 'static {
    /// Its definition.
    const DEF: &'static TypeDef;
}

macro_rules! typedef {
    ($static:ident, $name:literal, [$($nested:ident),*], $fields:literal) => {
        /// The definition of the type of the same name.
        pub static $static: TypeDef = TypeDef {
            name: $name,
            fields: $fields,
            nested: &[$(&$nested),*],
        };
    };
}

typedef!(
    HOP_STAMP,
    "HopStamp",
    [],
    "uint64 frame_no
uint64 capture_ns
uint64 recv_ns
uint64 publish_ns
"
);

typedef!(
    DETECTED_ROBOT,
    "DetectedRobot",
    [],
    "float32 x_mm
float32 y_mm
float32 heading_rad
float32 vx_mm_s
float32 vy_mm_s
float32 omega_rad_s
uint8 id
uint8 valid
uint8 frames_unseen
uint8 reserved
"
);

typedef!(
    DETECTED_BALL,
    "DetectedBall",
    [],
    "float32 x_mm
float32 y_mm
float32 vx_mm_s
float32 vy_mm_s
uint8 valid
uint8 frames_unseen
uint8[2] reserved
"
);

typedef!(
    DETECTIONS,
    "Detections",
    [HOP_STAMP, DETECTED_BALL, DETECTED_ROBOT],
    "# vision's detections of one camera frame (shared_types::Detections)
soccer_msgs/HopStamp stamp
soccer_msgs/DetectedBall ball
soccer_msgs/DetectedRobot[5] ours
soccer_msgs/DetectedRobot[5] theirs
uint8 calibrated
uint8[3] reserved
"
);

typedef!(
    WHEEL_COMMAND,
    "WheelCommand",
    [],
    "float32 left_mm_s
float32 right_mm_s
uint8 role
uint8 active
uint8[2] reserved
"
);

typedef!(
    TEAM_COMMAND,
    "TeamCommand",
    [HOP_STAMP, WHEEL_COMMAND],
    "# strategy's command for the team (shared_types::TeamCommand)
soccer_msgs/HopStamp stamp
soccer_msgs/WheelCommand[5] robots
uint8 formation
uint8 defender_position
uint8 attacker
uint8[9] reserved
"
);

typedef!(
    ROBOT_COMMAND,
    "RobotCommand",
    [HOP_STAMP],
    "# control's command for one robot (shared_types::RobotCommand)
soccer_msgs/HopStamp stamp
float32 left_mm_s
float32 right_mm_s
uint8 robot_id
uint8 mode
uint8 role
uint8[5] reserved
"
);

typedef!(
    LINK_STATUS,
    "LinkStatus",
    [],
    "# a transmitter's link (shared_types::LinkStatus)
uint64 t_ns
uint64 frames_sent
uint64 bytes_sent
uint32 connects
uint32 failures
uint32 session_id
uint32 last_frame_no
uint8 robot_id
uint8 state
uint8[6] reserved
"
);

typedef!(
    CONTROL_STATUS,
    "ControlStatus",
    [],
    "# control's status (shared_types::ControlStatus)
uint64 t_ns
uint64 ticks
uint32 takeovers
uint32 stale_dropped
uint8 mode
uint8 ready
uint8 in_play_mask
uint8 link_up_mask
uint8 estop_latched
uint8[3] reserved
"
);

typedef!(
    GAME_STATE,
    "GameState",
    [],
    "# the referee's game state (shared_types::GameState)
uint64 t_ns
uint64 match_clock_ms
uint32 score_us
uint32 score_them
uint32 free_balls
uint8 phase
uint8 kickoff_team
uint8[2] reserved
"
);

typedef!(
    TRUTH_ROBOT,
    "TruthRobot",
    [],
    "float32 x_mm
float32 y_mm
float32 heading_rad
float32 left_mm_s
float32 right_mm_s
float32 left_ref_mm_s
float32 right_ref_mm_s
uint32 command_frame_no
"
);

typedef!(
    TRUTH_BALL,
    "TruthBall",
    [],
    "float32 x_mm
float32 y_mm
float32 vx_mm_s
float32 vy_mm_s
"
);

typedef!(
    GROUND_TRUTH,
    "GroundTruth",
    [TRUTH_BALL, TRUTH_ROBOT],
    "# the simulated world at a frame's capture time (shared_types::GroundTruth)
uint64 frame_no
uint64 capture_ns
uint64 sim_time_ns
soccer_msgs/TruthBall ball
soccer_msgs/TruthRobot[5] ours
soccer_msgs/TruthRobot[5] theirs
uint8 team_size
uint8[5] command
uint8[2] reserved
"
);

typedef!(
    FIRMWARE_COUNTERS,
    "FirmwareCounters",
    [],
    "uint64 accepted
uint64 rejected_corrupt
uint64 rejected_foreign
uint64 rejected_stale
uint64 garbage_bytes
uint64 watchdog_stops
uint64 ttl_stops
uint32 sessions
uint32 last_frame_no
"
);

typedef!(
    SIM_TELEMETRY,
    "SimTelemetry",
    [FIRMWARE_COUNTERS],
    "# field-sim's telemetry (shared_types::SimTelemetry)
uint64 t_ns
uint64 physics_steps
uint64 physics_overruns
uint64 frames_rendered
uint64 safety_violations
soccer_msgs/FirmwareCounters[5] firmware
uint64 stale_drive_max_us
uint64 frames_dropped
"
);

typedef!(
    E_STOP,
    "EStop",
    [],
    "# an emergency stop request (shared_types::EStop)
uint64 t_ns
uint32 pid
uint8[4] reserved
"
);

typedef!(
    INPUT_USE,
    "InputUse",
    [],
    "uint64 id
uint32 taken
uint32 skipped
"
);

typedef!(
    STAGE_INPUTS,
    "StageInputs",
    [INPUT_USE],
    "# what one wake-up of a stage used (shared_types::StageInputs)
uint64 seq
uint64 started_ns
uint64 wake_ns
uint64[2] clock_ns
uint64 tick_ns
uint64 tick_late_ns
soccer_msgs/InputUse main
uint32 sent
uint8 flags
uint8 inputs
uint8 clock_readings
uint8 reserved
soccer_msgs/InputUse[8] side
"
);

macro_rules! message {
    ($($t:ty => $def:ident: $why:literal;)*) => {$(
        // SAFETY: see the literal; the layout test checks size and offsets.
        #[doc = $why]
        unsafe impl Message for $t {
            const DEF: &'static TypeDef = &$def;
        }
    )*};
}

message! {
    HopStamp => HOP_STAMP: "u64 fields only.";
    DetectedRobot => DETECTED_ROBOT: "f32 and u8 fields only (`valid` is a u8, not a bool).";
    DetectedBall => DETECTED_BALL: "f32 and u8 fields only.";
    Detections => DETECTIONS: "HopStamp, DetectedBall, DetectedRobot and u8 fields only.";
    WheelCommand => WHEEL_COMMAND: "f32 and u8 fields only (`role` is a u8, not the enum).";
    TeamCommand => TEAM_COMMAND: "HopStamp, WheelCommand and u8 fields only (formation, defender position: u8).";
    RobotCommand => ROBOT_COMMAND: "HopStamp, f32 and u8 fields only (mode, role: u8).";
    LinkStatus => LINK_STATUS: "u64, u32 and u8 fields only (state: u8).";
    ControlStatus => CONTROL_STATUS: "u64, u32 and u8 fields only (mode: u8).";
    GameState => GAME_STATE: "u64, u32 and u8 fields only (phase: u8).";
    TruthRobot => TRUTH_ROBOT: "f32 and u32 fields only.";
    TruthBall => TRUTH_BALL: "f32 fields only.";
    GroundTruth => GROUND_TRUTH: "u64, TruthBall, TruthRobot and u8 fields only (command: the TruthCommand bytes, u8).";
    FirmwareCounters => FIRMWARE_COUNTERS: "u64 and u32 fields only.";
    SimTelemetry => SIM_TELEMETRY: "u64 and FirmwareCounters fields only.";
    EStop => E_STOP: "u64, u32 and u8 fields only.";
    InputUse => INPUT_USE: "u64 and u32 fields only.";
    StageInputs => STAGE_INPUTS: "u64, u32, u8 and InputUse fields only (flags: u8).";
}

/// Every type definition, top-level and nested.
pub static ALL_DEFS: [&TypeDef; 18] = [
    &HOP_STAMP,
    &DETECTED_ROBOT,
    &DETECTED_BALL,
    &DETECTIONS,
    &WHEEL_COMMAND,
    &TEAM_COMMAND,
    &ROBOT_COMMAND,
    &LINK_STATUS,
    &CONTROL_STATUS,
    &GAME_STATE,
    &TRUTH_ROBOT,
    &TRUTH_BALL,
    &GROUND_TRUTH,
    &FIRMWARE_COUNTERS,
    &SIM_TELEMETRY,
    &E_STOP,
    &INPUT_USE,
    &STAGE_INPUTS,
];

/// The definition whose schema name is `schema_name` (`soccer_msgs/msg/Detections`).
pub fn def_by_schema_name(schema_name: &str) -> Option<&'static TypeDef> {
    let name = schema_name.strip_prefix(PACKAGE)?.strip_prefix("/msg/")?;
    ALL_DEFS.iter().copied().find(|d| d.name == name)
}

/// The bytes of `v`.
pub fn bytes_of<T: Message>(v: &T) -> &[u8] {
    // SAFETY: `T: Message` has no padding, so all its size_of bytes are initialised.
    unsafe { core::slice::from_raw_parts((v as *const T).cast::<u8>(), size_of::<T>()) }
}

/// The size of `T`'s message data: header and struct.
pub const fn encoded_len<T: Message>() -> usize {
    CDR_HEADER.len() + size_of::<T>()
}

/// `v` as a message: the CDR header and the struct's bytes.
pub fn encode<T: Message>(v: &T) -> Vec<u8> {
    let mut out = vec![0; encoded_len::<T>()];
    let n = encode_into(v, &mut out).expect("sized for it");
    out.truncate(n);
    out
}

/// `out` is too small for the message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{need} bytes needed, {have} available")]
pub struct TooSmall {
    /// The message's size.
    pub need: usize,
    /// `out`'s.
    pub have: usize,
}

/// Writes `v` as a message into the start of `out` and returns its length; allocates
/// nothing.
pub fn encode_into<T: Message>(v: &T, out: &mut [u8]) -> Result<usize, TooSmall> {
    let need = encoded_len::<T>();
    if out.len() < need {
        return Err(TooSmall {
            need,
            have: out.len(),
        });
    }
    out[..CDR_HEADER.len()].copy_from_slice(&CDR_HEADER);
    out[CDR_HEADER.len()..need].copy_from_slice(bytes_of(v));
    Ok(need)
}

/// Why message data does not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// It does not start with [`CDR_HEADER`].
    #[error("not little-endian plain CDR: header {0:02x?}")]
    Header(Vec<u8>),
    /// Its length is not the type's.
    #[error("{len} bytes, {expected} expected for {schema}")]
    Length {
        /// The data's length.
        len: usize,
        /// The type's message size.
        expected: usize,
        /// The type's schema name.
        schema: String,
    },
}

/// The value of message data `data` (header checked, then the struct's bytes copied).
pub fn decode<T: Message>(data: &[u8]) -> Result<T, DecodeError> {
    if data.len() < CDR_HEADER.len() || data[..CDR_HEADER.len()] != CDR_HEADER {
        return Err(DecodeError::Header(
            data[..data.len().min(CDR_HEADER.len())].to_vec(),
        ));
    }
    if data.len() != encoded_len::<T>() {
        return Err(DecodeError::Length {
            len: data.len(),
            expected: encoded_len::<T>(),
            schema: T::DEF.schema_name(),
        });
    }
    // SAFETY: the length is size_of::<T>() after the header, and every bit pattern is a
    // valid T (`Message`'s contract); the read is unaligned.
    Ok(unsafe { core::ptr::read_unaligned(data[CDR_HEADER.len()..].as_ptr().cast::<T>()) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_is_the_cdr_header_and_the_struct_and_decodes_back() {
        let mut c = RobotCommand::default();
        c.stamp.frame_no = 7;
        c.left_mm_s = -1.5;
        c.robot_id = 3;
        let data = encode(&c);
        assert_eq!(&data[..4], &CDR_HEADER);
        assert_eq!(data.len(), 4 + 48);
        assert_eq!(&data[4..12], &7u64.to_le_bytes());
        assert_eq!(decode::<RobotCommand>(&data), Ok(c));
        let mut buf = [0u8; 100];
        assert_eq!(encode_into(&c, &mut buf), Ok(52));
        assert_eq!(&buf[..52], &data[..]);
        assert_eq!(
            encode_into(&c, &mut buf[..10]),
            Err(TooSmall { need: 52, have: 10 })
        );
    }

    #[test]
    fn bad_data_is_refused_with_the_reason() {
        let data = encode(&GameState::default());
        assert!(matches!(
            decode::<GameState>(&data[..20]),
            Err(DecodeError::Length {
                len: 20,
                expected: 36,
                ..
            })
        ));
        let mut be = data.clone();
        be[1] = 0;
        assert!(matches!(
            decode::<GameState>(&be),
            Err(DecodeError::Header(_))
        ));
        assert!(decode::<LinkStatus>(&data).is_err());
    }

    #[test]
    fn the_full_text_appends_every_nested_type_once_in_the_ros2_way() {
        let t = DETECTIONS.schema_text();
        assert!(t.starts_with("# vision's detections"));
        assert_eq!(t.matches(SEPARATOR).count(), 3);
        assert_eq!(t.matches("MSG: soccer_msgs/DetectedRobot\n").count(), 1);
        assert!(t.contains(&format!(
            "{SEPARATOR}\nMSG: soccer_msgs/HopStamp\nuint64 frame_no\n"
        )));
        assert_eq!(DETECTIONS.schema_name(), "soccer_msgs/msg/Detections");
        assert_eq!(
            def_by_schema_name("soccer_msgs/msg/StageInputs").map(|d| d.name),
            Some("StageInputs")
        );
        assert!(def_by_schema_name("sensor_msgs/msg/Image").is_none());
    }
}
