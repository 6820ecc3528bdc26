//! The IPC hot path allocates nothing once ports exist: publish (a loan), receive, wait and
//! frame publish make no heap allocation. With iceoryx2's stock `ipc::Service` every loan
//! would allocate one block; `runtime::stack_service` pools those blocks.

use std::time::Duration;

use runtime::ipc::{Ipc, Qos};
use shared_types::{RobotCommand, TeamCommand};

#[global_allocator]
static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;

/// The allocation counter is the process's: tests that count run one at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn count<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = runtime::alloc::total_allocs();
    let r = f();
    (r, runtime::alloc::total_allocs() - before)
}

#[test]
fn publish_receive_and_wait_do_not_allocate() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("noalloc{}", std::process::id());
    let ipc = Ipc::new(&prefix, "test").unwrap();
    let p = ipc.publisher::<TeamCommand>("t/team", Qos::STREAM).unwrap();
    let s = ipc
        .subscriber::<TeamCommand>("t/team", Qos::STREAM)
        .unwrap();
    let p2 = ipc
        .publisher::<RobotCommand>("t/robot", Qos::STATE)
        .unwrap();
    let s2 = ipc
        .subscriber::<RobotCommand>("t/robot", Qos::STATE)
        .unwrap();
    let frames = ipc.frame_publisher("t/frame", 1 << 20).unwrap();
    let fs = ipc.frame_subscriber("t/frame").unwrap();
    // Warm up.
    for _ in 0..10 {
        p.publish(TeamCommand::default()).unwrap();
        p2.publish(RobotCommand::default()).unwrap();
        frames.publish_with(1000, |_, px| px.fill(1)).unwrap();
        s.wait(Duration::from_millis(1));
        s.latest().unwrap();
        s2.latest().unwrap();
        fs.latest().unwrap();
    }
    let (_, a) = count(|| {
        for _ in 0..100 {
            p.publish(TeamCommand::default()).unwrap();
        }
    });
    let (_, b) = count(|| {
        for _ in 0..100 {
            s.next().unwrap();
        }
    });
    let (_, c) = count(|| {
        for _ in 0..100 {
            s.wait(Duration::from_micros(10));
        }
    });
    let (_, d) = count(|| {
        for _ in 0..100 {
            frames.publish_with(1000, |_, px| px.fill(2)).unwrap();
            let _ = fs.latest().unwrap();
        }
    });
    let (_, e) = count(|| {
        for _ in 0..100 {
            s2.latest().unwrap();
        }
    });
    drop((p, s, p2, s2, frames, fs));
    drop(ipc);
    runtime::ipc::remove_stack_resources(&prefix);
    assert_eq!(
        (a, b, c, d, e),
        (0, 0, 0, 0, 0),
        "publish, next, wait, frame publish+receive, latest(empty)"
    );
}

/// field-sim publishes from two threads (the camera's frames and truth, the physics loop's
/// game state and telemetry), so sooner or later two loans are live at once, which warm-up
/// (where they happened not to overlap) never showed: that must not allocate either. (It
/// did: one allocation per field-sim run, in the pool of loan blocks.)
#[test]
fn a_second_loan_while_one_is_live_does_not_allocate_after_a_sequential_warm_up() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let prefix = format!("noalloc2{}", std::process::id());
    let ipc = Ipc::new(&prefix, "test").unwrap();
    let p = ipc.publisher::<TeamCommand>("t/team", Qos::STREAM).unwrap();
    let frames = ipc.frame_publisher("t/frame", 1 << 20).unwrap();
    // Warm up one loan at a time.
    for _ in 0..10 {
        p.publish(TeamCommand::default()).unwrap();
        frames.publish_with(1000, |_, px| px.fill(1)).unwrap();
    }
    let mut nested = u64::MAX;
    let (_, outer) = count(|| {
        frames
            .publish_with(1000, |_, px| {
                px.fill(2);
                // The frame's loan is live while the other publisher loans.
                let (_, n) = count(|| p.publish(TeamCommand::default()).unwrap());
                nested = n;
            })
            .unwrap();
    });
    drop((p, frames));
    drop(ipc);
    runtime::ipc::remove_stack_resources(&prefix);
    assert_eq!(
        (nested, outer),
        (0, 0),
        "loan during a live loan, whole frame publish"
    );
}
