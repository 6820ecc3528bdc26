//! Ground truth carries each of our robots' command in force as its firmware received it
//! (`GroundTruth::command`, a `TruthCommand` byte): the test starts the real field-sim binary
//! under a prefix of its own, plays robot 0's transmitter on its socket, and reads ground
//! truth as the fault grader does.
//!
//! Mutation: filling `truth.command` with 0 in field-sim's physics loop (or leaving the
//! firmware's `WheelRef::mode` at `None`) fails this test.

mod common;

use std::io::Write;
use std::os::unix::net::UnixStream;
use std::time::Instant;

use common::{connect, robot0, write_config, FieldSim, PATIENCE};
use runtime::ipc::{Ipc, Qos, Subscriber};
use shared_types::services as names;
use shared_types::{ControlMode, GroundTruth, TruthCommand};
use srp::{encode, Frame, FLAG_STOP, FRAME_LEN, MODE_NONE};

fn send(s: &mut UnixStream, f: &Frame) {
    let mut b = [0u8; FRAME_LEN];
    encode(f, &mut b);
    s.write_all(&b).expect("write frame");
}

/// Waits for a ground truth in which robot 0's command is `want` (sending `keep` every
/// 15 ms meanwhile, if given); returns robot 1's command byte in it.
fn wait_truth(
    truth: &Subscriber<GroundTruth>,
    want: TruthCommand,
    mut keep: Option<(&mut UnixStream, &mut dyn FnMut() -> Frame)>,
) -> u8 {
    let start = Instant::now();
    let mut seen = TruthCommand::default();
    loop {
        while let Ok(Some(t)) = truth.next() {
            seen = TruthCommand::from_u8(t.command[0]);
            if seen == want {
                return t.command[1];
            }
        }
        assert!(
            start.elapsed() < PATIENCE,
            "robot 0's command never became {want:?}; last {seen:?}"
        );
        if let Some((s, next)) = keep.as_mut() {
            send(s, &next());
        }
        std::thread::sleep(std::time::Duration::from_millis(15));
    }
}

#[test]
fn ground_truth_carries_each_robots_command_in_force() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("fst{}", std::process::id());
    let config = write_config(dir.path(), &prefix);
    let out = dir.path().join("out");
    std::fs::create_dir_all(out.join("proc")).unwrap();
    let _sim = FieldSim::start(&config, &out, &prefix);
    let socket = dir.path().join(&prefix).join("robot0.sock");
    let ipc = Ipc::new(&prefix, "grader").unwrap();
    let truth = ipc
        .subscriber::<GroundTruth>(names::GROUND_TRUTH, Qos::STREAM)
        .unwrap();

    // Nothing accepted yet: no command in force.
    wait_truth(&truth, TruthCommand::default(), None);

    let mut s = connect(&socket);
    let mut seq = 0u32;
    // A Strategy command with zero wheel speeds, not a stop: the robot plays.
    let mut playing = || {
        seq += 1;
        Frame {
            left_mm_s: 0,
            right_mm_s: 0,
            mode: ControlMode::Strategy as u8,
            ..robot0(7, seq, 100 + seq)
        }
    };
    let plays = TruthCommand {
        in_force: true,
        stop: false,
        mode: Some(ControlMode::Strategy),
    };
    let robot1 = wait_truth(&truth, plays, Some((&mut s, &mut playing)));
    assert_eq!(robot1, 0, "robot 1 has no transmitter: nothing in force");
    assert!(plays.plays());

    // A stop control issued in Safe mode: in force, a stop, Safe.
    let mut next_seq = 1_000u32;
    let mut stop_in = |mode: u8| {
        next_seq += 1;
        Frame {
            flags: FLAG_STOP,
            ttl_ms: 0,
            left_mm_s: 0,
            right_mm_s: 0,
            mode,
            ..robot0(7, next_seq, 2_000 + next_seq)
        }
    };
    send(&mut s, &stop_in(ControlMode::Safe as u8));
    wait_truth(
        &truth,
        TruthCommand {
            in_force: true,
            stop: true,
            mode: Some(ControlMode::Safe),
        },
        None,
    );
    // The transmitter's own stop, with no command from control.
    send(&mut s, &stop_in(MODE_NONE));
    wait_truth(
        &truth,
        TruthCommand {
            in_force: true,
            stop: true,
            mode: None,
        },
        None,
    );

    // Playing again, then silence: the command runs out (watchdog 60 ms, TTL 1 s) and
    // nothing is in force any more.
    let mut last_seq = 5_000u32;
    let mut driving = || {
        last_seq += 1;
        Frame {
            mode: ControlMode::Strategy as u8,
            ..robot0(7, last_seq, last_seq)
        }
    };
    wait_truth(&truth, plays, Some((&mut s, &mut driving)));
    wait_truth(&truth, TruthCommand::default(), None);
}
