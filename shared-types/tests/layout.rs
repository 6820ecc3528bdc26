//! The README documents every payload's byte layout. The tables are generated here from the
//! structs themselves (`offset_of!`, `size_of`), and the README must contain them verbatim,
//! so the documentation cannot drift from the code.
//! Print them with `cargo test -p shared-types --test layout -- --nocapture`.

use core::mem::{offset_of, size_of};
use shared_types::*;

macro_rules! table {
    ($t:ty, $( $field:ident : $ty:literal ),* $(,)?) => {{
        let mut s = format!("`{}` — {} bytes\n\n| offset | field | type |\n|---:|---|---|\n",
            stringify!($t), size_of::<$t>());
        $( s.push_str(&format!("| {} | `{}` | {} |\n", offset_of!($t, $field), stringify!($field), $ty)); )*
        s
    }};
}

fn tables() -> Vec<String> {
    vec![
        table!(FrameHeader, frame_no: "u64", capture_ns: "u64", publish_ns: "u64", width: "u32", height: "u32", stride_bytes: "u32", format: "u32 (1 = RGB8)"),
        table!(HopStamp, frame_no: "u64", capture_ns: "u64", recv_ns: "u64", publish_ns: "u64"),
        table!(DetectedRobot, x_mm: "f32", y_mm: "f32", heading_rad: "f32", vx_mm_s: "f32", vy_mm_s: "f32", omega_rad_s: "f32", id: "u8", valid: "u8", frames_unseen: "u8", _reserved: "u8"),
        table!(DetectedBall, x_mm: "f32", y_mm: "f32", vx_mm_s: "f32", vy_mm_s: "f32", valid: "u8", frames_unseen: "u8", _reserved: "[u8; 2]"),
        table!(Detections, stamp: "HopStamp", ball: "DetectedBall", ours: "[DetectedRobot; 5]", theirs: "[DetectedRobot; 5]", calibrated: "u8", _reserved: "[u8; 3]"),
        table!(WheelCommand, left_mm_s: "f32", right_mm_s: "f32", role: "u8 (Role)", active: "u8", _reserved: "[u8; 2]"),
        table!(TeamCommand, stamp: "HopStamp", robots: "[WheelCommand; 5]", formation: "u8 (Formation)", defender_position: "u8 (DefenderPosition)", attacker: "u8 (id or 255)", _reserved: "[u8; 9]"),
        table!(RobotCommand, stamp: "HopStamp", left_mm_s: "f32", right_mm_s: "f32", robot_id: "u8", mode: "u8 (ControlMode)", role: "u8 (Role)", _reserved: "[u8; 5]"),
        table!(LinkStatus, t_ns: "u64", frames_sent: "u64", bytes_sent: "u64", connects: "u32", failures: "u32", session_id: "u32", last_frame_no: "u32", robot_id: "u8", state: "u8 (LinkState)", _reserved: "[u8; 6]"),
        table!(ControlStatus, t_ns: "u64", ticks: "u64", takeovers: "u32", stale_dropped: "u32", mode: "u8 (ControlMode)", ready: "u8", in_play_mask: "u8", link_up_mask: "u8", estop_latched: "u8", _reserved: "[u8; 3]"),
        table!(GameState, t_ns: "u64", match_clock_ms: "u64", score_us: "u32", score_them: "u32", free_balls: "u32", phase: "u8 (GamePhase)", kickoff_team: "u8", _reserved: "[u8; 2]"),
        table!(TruthRobot, x_mm: "f32", y_mm: "f32", heading_rad: "f32", left_mm_s: "f32", right_mm_s: "f32", left_ref_mm_s: "f32", right_ref_mm_s: "f32", command_frame_no: "u32"),
        table!(TruthBall, x_mm: "f32", y_mm: "f32", vx_mm_s: "f32", vy_mm_s: "f32"),
        table!(GroundTruth, frame_no: "u64", capture_ns: "u64", sim_time_ns: "u64", ball: "TruthBall", ours: "[TruthRobot; 5]", theirs: "[TruthRobot; 5]", team_size: "u8", command: "[u8; 5] (TruthCommand)", _reserved: "[u8; 2]"),
        table!(FirmwareCounters, accepted: "u64", rejected_corrupt: "u64", rejected_foreign: "u64", rejected_stale: "u64", garbage_bytes: "u64", watchdog_stops: "u64", ttl_stops: "u64", sessions: "u32", last_frame_no: "u32"),
        table!(SimTelemetry, t_ns: "u64", physics_steps: "u64", physics_overruns: "u64", frames_rendered: "u64", safety_violations: "u64", firmware: "[FirmwareCounters; 5]", stale_drive_max_us: "u64", frames_dropped: "u64"),
        table!(FaultRequest, id: "u64", duration_ms: "u32", param: "u32", kind: "u8 (FaultKind)", robot: "u8 (id or 255)", _reserved: "[u8; 6]"),
        table!(FaultResponse, id: "u64", applied_ns: "u64", status: "u8", _reserved: "[u8; 7]"),
        table!(EStop, t_ns: "u64", pid: "u32", _reserved: "[u8; 4]"),
        table!(Progress, t_ns: "u64", pid: "u32", loops: "u8", _reserved: "[u8; 3]", wakeups: "[u64; 8]"),
        table!(InputUse, id: "u64", taken: "u32", skipped: "u32"),
        table!(StageInputs, seq: "u64", started_ns: "u64", wake_ns: "u64", clock_ns: "[u64; 2]", tick_ns: "u64", tick_late_ns: "u64", main: "InputUse", sent: "u32", flags: "u8 (1 tick, 2 tick asked for, 4 latched, 8 latch set, 16 latch set failed)", inputs: "u8", clock_readings: "u8", _reserved: "u8", side: "[InputUse; 8]"),
    ]
}

#[test]
fn the_readme_documents_every_payload_layout() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md"))
        .expect("README.md");
    let tables = tables();
    for t in &tables {
        println!("{t}");
    }
    for t in &tables {
        assert!(
            readme.contains(t),
            "README.md lacks or has a stale table:\n{t}"
        );
    }
}
