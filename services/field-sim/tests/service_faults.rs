//! The field-sim process serves `soccer/sim/faults`: the test starts the real binary under a
//! prefix of its own, plays robot 0's transmitter on its socket and the fault injector on
//! the request-response service, and reads the effects from the socket, from SimTelemetry
//! and from the exit report. It also checks that field-sim refuses an insecure stack folder.

mod common;

use std::io::Write;
use std::os::unix::net::UnixStream;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{connect, robot0, write_config, FieldSim, PATIENCE};

use runtime::ipc::{Client, Ipc, Qos, RequestError, Subscriber};
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{FaultKind, FaultRequest, FaultResponse, SimTelemetry, NONE_U8};
use srp::{encode, FRAME_LEN};

fn robot0_frame(session: u32, seq: u32, frame_no: u32) -> [u8; FRAME_LEN] {
    let mut b = [0u8; FRAME_LEN];
    encode(&robot0(session, seq, frame_no), &mut b);
    b
}

fn fault(id: u64, kind: FaultKind, robot: u8, duration_ms: u32, param: u32) -> FaultRequest {
    FaultRequest {
        id,
        duration_ms,
        param,
        kind: kind as u8,
        robot,
        _reserved: [0; 6],
    }
}

/// Sends `req`, waiting for field-sim's server to appear if need be.
fn inject(client: &Client<FaultRequest, FaultResponse>, req: FaultRequest) -> FaultResponse {
    let start = Instant::now();
    loop {
        match client.request(req, Duration::from_secs(5)) {
            Ok(r) => {
                assert_eq!(r.id, req.id);
                return r;
            }
            Err(RequestError::NoServer) if start.elapsed() < PATIENCE => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => panic!("fault request {req:?}: {e}"),
        }
    }
}

/// Writes frames until the write fails (the firmware closed its end).
fn wait_closed(s: &mut UnixStream) {
    let start = Instant::now();
    let mut seq = 1_000_000;
    while s.write_all(&robot0_frame(99, seq, 1)).is_ok() {
        seq += 1;
        assert!(start.elapsed() < PATIENCE, "the link was not dropped");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Reads telemetry for `d`; the last one and the largest stale drive seen.
fn watch(telemetry: &Subscriber<SimTelemetry>, d: Duration) -> (SimTelemetry, u64) {
    let end = Instant::now() + d;
    let mut last = SimTelemetry::default();
    let mut stale_max = 0;
    while Instant::now() < end {
        while let Ok(Some(t)) = telemetry.next() {
            stale_max = stale_max.max(t.stale_drive_max_us);
            last = t;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    (last, stale_max)
}

#[test]
fn field_sim_serves_faults_and_reports_stale_drives() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("fsf{}", std::process::id());
    let config = write_config(dir.path(), &prefix);
    let out = dir.path().join("out");
    std::fs::create_dir_all(out.join("proc")).unwrap();
    let mut sim = FieldSim::start(&config, &out, &prefix);
    let socket = dir.path().join(&prefix).join("robot0.sock");

    let ipc = Ipc::new(&prefix, "injector").unwrap();
    let client = ipc
        .client::<FaultRequest, FaultResponse>(names::SIM_FAULTS)
        .unwrap();
    let telemetry = ipc
        .subscriber::<SimTelemetry>(names::SIM_TELEMETRY, Qos::STATE)
        .unwrap();

    // Refusals echo the id, say why, and apply nothing.
    let r = inject(
        &client,
        FaultRequest {
            kind: 42,
            ..fault(1, FaultKind::Clear, 0, 0, 0)
        },
    );
    assert_eq!((r.status, r.applied_ns), (1, 0));
    let r = inject(&client, fault(2, FaultKind::LinkDrop, 7, 1000, 0));
    assert_eq!((r.status, r.applied_ns), (2, 0));
    let r = inject(&client, fault(3, FaultKind::LinkDrop, 0, 0, 0));
    assert_eq!((r.status, r.applied_ns), (3, 0));

    // A robot driving on a command from an old frame (frame 1, captured at the start): a
    // stale drive, and past max_command_age + watchdog a safety violation.
    let mut s = connect(&socket);
    std::thread::sleep(Duration::from_millis(300));
    let t0 = Instant::now();
    let mut seq = 0;
    while t0.elapsed() < Duration::from_millis(700) {
        seq += 1;
        s.write_all(&robot0_frame(5, seq, 1)).unwrap();
        std::thread::sleep(Duration::from_millis(15));
    }
    // The watchdog (60 ms) ends it; the drive went on for about 700 ms.
    let (t, stale_max) = watch(&telemetry, Duration::from_millis(400));
    eprintln!(
        "stale drive of about 700 ms reported as {stale_max} µs; {} violating steps",
        t.safety_violations
    );
    assert!(
        stale_max >= 500_000,
        "longest stale drive {stale_max} µs, expected about 700 ms"
    );
    assert!(stale_max < 5_000_000, "{stale_max} µs");
    assert!(t.safety_violations > 0, "{t:?}");
    assert_eq!(
        t.stale_drive_max_us, 0,
        "over once the robot stopped: {t:?}"
    );
    assert!(
        t.firmware[0].accepted >= u64::from(seq) / 2,
        "{:?}",
        t.firmware[0]
    );

    // A link drop: the connection is closed, new ones are refused until it ends.
    let before = monotonic_ns();
    let r = inject(&client, fault(4, FaultKind::LinkDrop, 0, 600, 0));
    assert_eq!(r.status, 0);
    assert!(
        r.applied_ns >= before && r.applied_ns <= monotonic_ns(),
        "{r:?}"
    );
    wait_closed(&mut s);
    let e = UnixStream::connect(&socket).unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::ConnectionRefused, "{e}");
    let mut s = connect(&socket);
    let up_after_ns = monotonic_ns() - r.applied_ns;
    assert!(up_after_ns >= 590_000_000, "back after {up_after_ns} ns");
    s.write_all(&robot0_frame(6, 1, 1)).unwrap();

    // Every camera frame dropped for 500 ms: frames_dropped counts them.
    let (t_before, _) = watch(&telemetry, Duration::from_millis(150));
    let r = inject(&client, fault(5, FaultKind::CameraDrop, NONE_U8, 500, 1000));
    assert_eq!(r.status, 0);
    let (t_after, _) = watch(&telemetry, Duration::from_millis(800));
    let dropped = t_after.frames_dropped - t_before.frames_dropped;
    eprintln!("link back {up_after_ns} ns after the 600 ms drop was applied; {dropped} frames dropped in 500 ms");
    assert!(
        (15..=32).contains(&dropped),
        "{dropped} frames dropped in 500 ms at 60 Hz"
    );
    assert!(
        t_after.frames_rendered > t_before.frames_rendered,
        "rendering resumed"
    );

    // A power cycle drops the connection too.
    let r = inject(&client, fault(6, FaultKind::PowerCycle, 0, 0, 0));
    assert_eq!(r.status, 0);
    wait_closed(&mut s);

    // A flap of 150 ms halves for 600 ms: down twice (0-150 ms, 300-450 ms), up at the end.
    let r = inject(&client, fault(7, FaultKind::LinkFlap, 0, 600, 150));
    assert_eq!(r.status, 0);
    std::thread::sleep(Duration::from_millis(700));
    drop(connect(&socket));
    let r = inject(&client, fault(8, FaultKind::Clear, NONE_U8, 0, 0));
    assert_eq!(r.status, 0);

    drop((client, telemetry, ipc));
    assert_eq!(sim.stop(), Some(0), "field-sim exits cleanly");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("proc/field-sim.json")).unwrap()).unwrap();
    let f = &report["faults"];
    assert_eq!(f["applied"]["LinkDrop"], 1, "{f}");
    assert_eq!(f["applied"]["CameraDrop"], 1, "{f}");
    assert_eq!(f["applied"]["PowerCycle"], 1, "{f}");
    assert_eq!(f["applied"]["Clear"], 1, "{f}");
    assert_eq!(f["applied"]["LinkFlap"], 1, "{f}");
    assert_eq!(f["refused_unknown_kind"], 1, "{f}");
    assert_eq!(f["refused_no_such_robot"], 1, "{f}");
    assert_eq!(f["refused_bad_parameter"], 1, "{f}");
    // One drop and the flap's two down phases.
    assert_eq!(report["robots"][0]["fault_link_downs"], 3, "{report}");
    assert_eq!(
        report["frames_dropped_fault"].as_u64(),
        Some(t_after.frames_dropped),
        "{report}"
    );
}

#[test]
fn field_sim_refuses_a_stack_folder_others_can_write() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("fsi{}", std::process::id());
    let config = write_config(dir.path(), &prefix);
    let stack_dir = dir.path().join(&prefix);
    std::fs::create_dir(&stack_dir).unwrap();
    std::fs::set_permissions(&stack_dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_field-sim"))
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    runtime::ipc::remove_stack_resources(&prefix);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains(&stack_dir.display().to_string()), "{err}");
    assert!(err.contains("writable by group or others"), "{err}");
    assert!(!stack_dir.join("robot0.sock").exists(), "nothing started");
}
