//! field-sim's faults against the whole running stack (`soccer run`): a link drop is seen by
//! the robot's transmitter, which reconnects by itself once the link is back; corrupted
//! bytes are rejected at the robot; latency, dropped camera frames and a power cycle are
//! survived; and through all of it no robot drives on a stale command (SimTelemetry's
//! `stale_drive_max_us` stays within the watchdog plus one physics step, no safety
//! violation). Times are printed; the assertions on them are generous bounds.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use latency_tests::{soccer_bin, unique_prefix, workspace_root};
use runtime::ipc::{Client, Ipc, Qos, Subscriber};
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{
    FaultKind, FaultRequest, FaultResponse, LinkState, LinkStatus, SimTelemetry, NONE_U8,
};

const MS: u64 = 1_000_000;

/// Stops the stack (SIGINT, as Ctrl-C) and removes its files, whatever happened.
struct Stack {
    child: Option<Child>,
    prefix: String,
}

impl Drop for Stack {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            // SAFETY: signalling our own child, not yet reaped.
            unsafe { libc::kill(c.id() as i32, libc::SIGINT) };
            let _ = c.wait();
        }
        latency_tests::remove_prefix(&self.prefix);
    }
}

fn wait_for(what: &str, patience: Duration, mut f: impl FnMut() -> bool) {
    let start = Instant::now();
    while !f() {
        assert!(start.elapsed() < patience, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn inject(
    client: &Client<FaultRequest, FaultResponse>,
    id: u64,
    kind: FaultKind,
    robot: u8,
    duration_ms: u32,
    param: u32,
) -> u64 {
    let req = FaultRequest {
        id,
        duration_ms,
        param,
        kind: kind as u8,
        robot,
        _reserved: [0; 6],
    };
    let r = client
        .request(req, Duration::from_secs(2))
        .unwrap_or_else(|e| panic!("{kind:?}: {e}"));
    assert_eq!((r.id, r.status), (id, 0), "{kind:?} refused");
    assert!(r.applied_ns > 0);
    r.applied_ns
}

/// What the test watches while faults are in force.
struct Watch {
    telemetry: Subscriber<SimTelemetry>,
    link1: Subscriber<LinkStatus>,
    last: SimTelemetry,
    first: Option<SimTelemetry>,
    stale_max_us: u64,
    link1_state: LinkState,
    /// (time, state) of every change of robot 1's link state.
    link1_changes: Vec<(u64, LinkState)>,
}

impl Watch {
    fn poll(&mut self) {
        while let Ok(Some(t)) = self.telemetry.next() {
            self.stale_max_us = self.stale_max_us.max(t.stale_drive_max_us);
            self.first.get_or_insert(t);
            self.last = t;
        }
        while let Ok(Some(l)) = self.link1.next() {
            let s = LinkState::from_u8(l.state);
            if s != self.link1_state {
                self.link1_state = s;
                self.link1_changes.push((monotonic_ns(), s));
            }
        }
    }

    fn for_ms(&mut self, ms: u64) {
        let end = Instant::now() + Duration::from_millis(ms);
        while Instant::now() < end {
            self.poll();
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

#[test]
fn the_running_stack_survives_every_sim_fault_without_a_stale_drive() {
    let out = tempfile::tempdir().unwrap();
    let prefix = unique_prefix("simf");
    let child = Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args([
            "run",
            "--duration",
            "18",
            "--opponent",
            "still",
            "--prefix",
            &prefix,
        ])
        .arg("--out")
        .arg(out.path())
        .stdin(Stdio::null())
        .spawn()
        .expect("soccer runs");
    let mut stack = Stack {
        child: Some(child),
        prefix: prefix.clone(),
    };
    let ready = out.path().join("proc").join("stack.ready");
    wait_for("the stack", Duration::from_secs(20), || ready.exists());

    let ipc = Ipc::new(&prefix, "fault-test").unwrap();
    let client = ipc
        .client::<FaultRequest, FaultResponse>(names::SIM_FAULTS)
        .unwrap();
    let mut w = Watch {
        telemetry: ipc
            .subscriber::<SimTelemetry>(names::SIM_TELEMETRY, Qos::STATE)
            .unwrap(),
        link1: ipc
            .subscriber::<LinkStatus>(&names::link_status(1), Qos::STATE)
            .unwrap(),
        last: SimTelemetry::default(),
        first: None,
        stale_max_us: 0,
        link1_state: LinkState::Disconnected,
        link1_changes: Vec::new(),
    };
    wait_for("robot 1 connected", Duration::from_secs(10), || {
        w.poll();
        w.link1_state == LinkState::Connected
    });
    w.for_ms(1000);
    let before = w.last;

    // Robot 1's link is down for 1.5 s.
    let dropped_at = inject(&client, 1, FaultKind::LinkDrop, 1, 1500, 0);
    w.link1_changes.clear();
    w.for_ms(1500);
    let back_at = dropped_at + 1500 * MS;
    wait_for("robot 1 streaming again", Duration::from_secs(5), || {
        w.poll();
        w.link1_state == LinkState::Connected && monotonic_ns() > back_at
    });
    let changes: Vec<(f64, LinkState)> = w
        .link1_changes
        .iter()
        .map(|(t, s)| ((*t as f64 - dropped_at as f64) / 1e6, *s))
        .collect();
    eprintln!("robot 1 link states after the drop (ms after it was applied): {changes:?}");
    let lost_after_ms = changes
        .iter()
        .find(|(_, s)| *s != LinkState::Connected)
        .map(|(t, _)| *t)
        .expect("the transmitter noticed the drop");
    let reconnected_ms = changes
        .iter()
        .rev()
        .find(|(_, s)| *s == LinkState::Connected)
        .map(|(t, _)| *t - 1500.0)
        .expect("connected again");
    eprintln!(
        "link drop: noticed by srp-tx-1 after {lost_after_ms:.1} ms; connected again {reconnected_ms:.1} ms after the link came back"
    );
    assert!(lost_after_ms < 500.0, "{changes:?}");
    assert!(reconnected_ms < 1500.0, "{changes:?}");

    // Corrupted bytes, latency, dropped frames and a power cycle, at once.
    inject(&client, 2, FaultKind::LinkCorrupt, 2, 2000, 50);
    inject(&client, 3, FaultKind::LinkLatency, 3, 2000, 30);
    inject(&client, 4, FaultKind::CameraDrop, NONE_U8, 2000, 200);
    inject(&client, 5, FaultKind::PowerCycle, 4, 0, 0);
    w.for_ms(2500);
    inject(&client, 6, FaultKind::Clear, NONE_U8, 0, 0);
    w.for_ms(1000);
    let after = w.last;
    let corrupt = after.firmware[2].rejected_corrupt - before.firmware[2].rejected_corrupt;
    let garbage = after.firmware[2].garbage_bytes - before.firmware[2].garbage_bytes;
    let dropped = after.frames_dropped - before.frames_dropped;
    eprintln!(
        "corruption: robot 2 rejected {corrupt} frames, skipped {garbage} bytes; camera: {dropped} frames dropped; robot 4 sessions {} -> {}; longest stale drive {} µs; safety violations {}",
        before.firmware[4].sessions,
        after.firmware[4].sessions,
        w.stale_max_us,
        after.safety_violations
    );
    assert!(corrupt > 0, "corrupted frames rejected at the robot");
    assert!(dropped > 5, "{dropped} frames dropped");
    assert!(
        after.firmware[4].sessions > before.firmware[4].sessions,
        "robot 4 restarted and was reconnected"
    );
    assert!(
        after.firmware[1].sessions > before.firmware[1].sessions,
        "robot 1 reconnected"
    );
    assert!(
        w.stale_max_us <= 61_000,
        "a robot drove {} µs on a stale command",
        w.stale_max_us
    );
    assert_eq!(after.safety_violations, 0);

    drop((client, w, ipc));
    let status = stack.child.take().unwrap().wait().unwrap();
    assert!(status.success(), "soccer run exited with {status}");
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["safety_violations"], 0, "{}", s["safety_violations"]);
    for p in s["processes"].as_array().unwrap() {
        assert_eq!(p["exit_code"], 0, "{p}");
    }
    let report: serde_json::Value = serde_json::from_slice(
        &std::fs::read(Path::new(out.path()).join("proc/field-sim.json")).unwrap(),
    )
    .unwrap();
    eprintln!("field-sim faults: {}", report["faults"]);
    assert_eq!(report["faults"]["applied"]["LinkDrop"], 1);
}
