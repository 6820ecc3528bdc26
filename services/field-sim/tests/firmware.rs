//! The robot firmware (sr_listening) against a real Unix stream socket in a temp dir.
//!
//! Wheel checks pass explicit instants to `wheel_ref`, so no test depends on how fast it
//! runs; the only timing asserted is a lower bound (airtime), which no scheduling delay can
//! break. The drive rule counts the robot's clock in whole ms: a command runs for its TTL or
//! watchdog from the ms in which it was accepted ([`accepted_ms_ns`]).

use std::io::{ErrorKind, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::{Duration, Instant};

use field_sim::firmware::{FirmwareConfig, FirmwareError, FirmwareHandle, WheelRef};
use shared_types::time::monotonic_ns;
use shared_types::FirmwareCounters;
use srp::{encode, Frame, FLAG_STOP, FRAME_LEN};

const PORT: u8 = 4;
const SERVICE: u16 = 0x0204;
const MS: u64 = 1_000_000;
const PATIENCE: Duration = Duration::from_secs(10);

fn config(dir: &Path, watchdog_ms: u32) -> FirmwareConfig {
    FirmwareConfig {
        robot_id: 1,
        port: PORT,
        service: SERVICE,
        socket_path: dir.join("robot1.sock"),
        baud: 115_200,
        watchdog_ms,
        seed: 1,
    }
}

fn frame(session: u32, seq: u32, ttl_ms: u16) -> Frame {
    Frame {
        port: PORT,
        service: SERVICE,
        session,
        seq,
        frame_no: 1000 + seq,
        ttl_ms,
        left_mm_s: 400 + seq as i16,
        right_mm_s: -300,
        flags: 0,
        mode: 1,
        // Stamped when built, as the transmitter does.
        sent_ms: (shared_types::time::monotonic_ns() / 1_000_000) as u16,
    }
}

fn bytes(f: &Frame) -> [u8; FRAME_LEN] {
    let mut b = [0u8; FRAME_LEN];
    encode(f, &mut b);
    b
}

fn send(s: &mut UnixStream, f: &Frame) {
    s.write_all(&bytes(f)).expect("write frame");
}

fn wait_counters(h: &FirmwareHandle, what: &str, pred: impl Fn(&FirmwareCounters) -> bool) {
    let start = Instant::now();
    loop {
        let c = h.counters();
        if pred(&c) {
            return;
        }
        assert!(
            start.elapsed() < PATIENCE,
            "timed out waiting for {what}: {c:?}"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Waits until the command of `frame_no` is in force, without evaluating stops at the real
/// time (an instant of 0 is never past any deadline).
fn wait_command(h: &FirmwareHandle, frame_no: u32) -> WheelRef {
    let start = Instant::now();
    loop {
        let w = h.wheel_ref(0);
        if w.frame_no == frame_no {
            return w;
        }
        assert!(
            start.elapsed() < PATIENCE,
            "timed out waiting for frame {frame_no}: {w:?}"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The start of the ms in which the command of `w` was accepted, ns: its TTL and watchdog run
/// from there.
fn accepted_ms_ns(w: &WheelRef) -> u64 {
    w.accepted_ns / MS * MS
}

/// Connects to the robot's socket, waiting while it is not (yet, or again) bound.
fn connect_retry(path: &Path) -> UnixStream {
    let start = Instant::now();
    loop {
        match UnixStream::connect(path) {
            Ok(s) => return s,
            Err(e) => {
                assert!(start.elapsed() < PATIENCE, "cannot connect: {e:?}");
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
}

/// Writes frames until the firmware's side of the connection is gone.
fn wait_dropped(s: &mut UnixStream) {
    let start = Instant::now();
    let f = bytes(&Frame::default());
    while s.write_all(&f).is_ok() {
        assert!(start.elapsed() < PATIENCE, "connection was not dropped");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn valid_frames_are_accepted_and_set_the_wheels() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = FirmwareHandle::spawn(config(dir.path(), 10_000)).expect("spawn");
    let mode = std::fs::metadata(h.socket_path())
        .expect("socket")
        .permissions()
        .mode();
    assert_eq!(mode & 0o777, 0o600);

    let mut s = UnixStream::connect(h.socket_path()).expect("connect");
    for seq in 1..=3 {
        send(&mut s, &frame(77, seq, 10_000));
    }
    let w = wait_command(&h, 1003);
    assert_eq!((w.left_mm_s, w.right_mm_s), (403, -300));
    assert!(w.accepted_ns > 0);
    let c = h.counters();
    assert_eq!(c.accepted, 3);
    assert_eq!(c.sessions, 1);
    assert_eq!(c.last_frame_no, 1003);
    assert_eq!(
        c.rejected_corrupt + c.rejected_foreign + c.rejected_stale,
        0
    );
    h.shutdown().expect("shutdown");
}

#[test]
fn foreign_corrupt_and_replayed_frames_are_counted_as_rejected() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = FirmwareHandle::spawn(config(dir.path(), 10_000)).expect("spawn");
    let mut s = UnixStream::connect(h.socket_path()).expect("connect");

    s.write_all(&[0x00, 0x11, 0x22]).expect("garbage");
    send(&mut s, &frame(5, 10, 10_000));
    send(
        &mut s,
        &Frame {
            port: PORT + 1,
            ..frame(5, 11, 10_000)
        },
    );
    send(
        &mut s,
        &Frame {
            service: SERVICE + 1,
            ..frame(5, 12, 10_000)
        },
    );
    let mut corrupt = bytes(&frame(5, 13, 10_000));
    corrupt[21] ^= 0x04;
    s.write_all(&corrupt).expect("corrupt");
    send(&mut s, &frame(5, 10, 10_000)); // replay
    send(&mut s, &frame(5, 9, 10_000)); // older
    send(&mut s, &frame(6, 50, 10_000)); // another session on this connection
    send(&mut s, &frame(5, 14, 10_000));

    wait_counters(&h, "second accepted frame", |c| c.accepted == 2);
    let c = h.counters();
    assert_eq!(c.rejected_foreign, 2);
    assert_eq!(c.rejected_corrupt, 1);
    assert_eq!(c.rejected_stale, 3);
    // The 3 garbage bytes, and the corrupt frame's bytes after its sync.
    assert_eq!(c.garbage_bytes, 3 + (FRAME_LEN as u64 - 2));
    let w = wait_command(&h, 1014);
    assert_eq!(w.left_mm_s, 414);
    h.shutdown().expect("shutdown");
}

#[test]
fn watchdog_zeroes_the_wheels() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = FirmwareHandle::spawn(config(dir.path(), 200)).expect("spawn");
    let mut s = UnixStream::connect(h.socket_path()).expect("connect");
    send(&mut s, &frame(1, 1, u16::MAX));
    let w = wait_command(&h, 1001);
    let t = accepted_ms_ns(&w);
    assert_eq!(h.wheel_ref(t + 200 * MS - 1).left_mm_s, 401);
    assert_eq!(h.wheel_ref(t + 200 * MS), WheelRef::default());
    assert_eq!(h.wheel_ref(t + 900 * MS), WheelRef::default());
    let c = h.counters();
    assert_eq!((c.watchdog_stops, c.ttl_stops), (1, 0));

    // A new frame drives again, and its own timeout is counted again.
    send(&mut s, &frame(1, 2, u16::MAX));
    let w = wait_command(&h, 1002);
    assert_eq!(h.wheel_ref(w.accepted_ns).left_mm_s, 402);
    assert_eq!(
        h.wheel_ref(accepted_ms_ns(&w) + 200 * MS),
        WheelRef::default()
    );
    assert_eq!(h.counters().watchdog_stops, 2);
    h.shutdown().expect("shutdown");
}

#[test]
fn ttl_zeroes_the_wheels() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = FirmwareHandle::spawn(config(dir.path(), 10_000)).expect("spawn");
    let mut s = UnixStream::connect(h.socket_path()).expect("connect");
    send(&mut s, &frame(1, 1, 50));
    let w = wait_command(&h, 1001);
    let t = accepted_ms_ns(&w);
    assert_eq!(h.wheel_ref(t + 50 * MS - 1).right_mm_s, -300);
    assert_eq!(h.wheel_ref(t + 50 * MS), WheelRef::default());
    let c = h.counters();
    assert_eq!((c.watchdog_stops, c.ttl_stops), (0, 1));
    h.shutdown().expect("shutdown");
}

#[test]
fn stop_frame_stops_at_once_without_counting_a_timeout() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = FirmwareHandle::spawn(config(dir.path(), 10_000)).expect("spawn");
    let mut s = UnixStream::connect(h.socket_path()).expect("connect");
    send(&mut s, &frame(1, 1, 5_000));
    wait_command(&h, 1001);
    send(
        &mut s,
        &Frame {
            flags: FLAG_STOP,
            ..frame(1, 2, 5_000)
        },
    );
    let w = wait_command(&h, 1002);
    assert_eq!((w.left_mm_s, w.right_mm_s), (0, 0));
    let w = h.wheel_ref(w.accepted_ns + 60_000 * MS);
    assert_eq!((w.left_mm_s, w.right_mm_s), (0, 0));
    let c = h.counters();
    assert_eq!((c.accepted, c.watchdog_stops, c.ttl_stops), (2, 0, 0));
    h.shutdown().expect("shutdown");
}

#[test]
fn reconnect_with_a_new_session_is_accepted_at_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = FirmwareHandle::spawn(config(dir.path(), 10_000)).expect("spawn");
    let mut a = UnixStream::connect(h.socket_path()).expect("connect a");
    send(&mut a, &frame(111, 500, 10_000));
    wait_command(&h, 1500);
    drop(a);

    // A restarted transmitter: new connection, new session, sequence from 0.
    let mut b = connect_retry(h.socket_path());
    send(&mut b, &frame(222, 0, 10_000));
    wait_command(&h, 1000);
    // The old session is not accepted on the new connection.
    send(&mut b, &frame(111, 501, 10_000));
    send(&mut b, &frame(222, 1, 10_000));
    wait_command(&h, 1001);
    let c = h.counters();
    assert_eq!((c.accepted, c.sessions, c.rejected_stale), (3, 2, 1));
    h.shutdown().expect("shutdown");
}

#[test]
fn a_second_transmitter_is_refused_while_the_first_holds_the_link() {
    // Mutation: keeping the listening socket open while a connection is held (the old
    // "a new connection replaces the old one") lets the second transmitter connect and take
    // the robot over, and this test fails.
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = FirmwareHandle::spawn(config(dir.path(), 10_000)).expect("spawn");
    let mut a = UnixStream::connect(h.socket_path()).expect("connect a");
    send(&mut a, &frame(111, 1, 10_000));
    // Accepted: the firmware holds a's connection and has closed its listening socket.
    wait_command(&h, 1001);

    for seq in 2..=4 {
        let e = UnixStream::connect(h.socket_path()).expect_err("a second transmitter");
        assert_eq!(e.kind(), ErrorKind::ConnectionRefused, "{e:?}");
        assert!(h.socket_path().exists(), "the socket file stays");
        // The robot keeps obeying the first.
        send(&mut a, &frame(111, seq, 10_000));
        let w = wait_command(&h, 1000 + seq);
        assert_eq!(w.left_mm_s, 400 + seq as i16);
    }
    let c = h.counters();
    assert_eq!((c.accepted, c.sessions), (4, 1), "{c:?}");

    // Once the first transmitter is gone, the next one is accepted: a new session.
    drop(a);
    let mut b = connect_retry(h.socket_path());
    send(&mut b, &frame(222, 1, 10_000));
    let w = wait_command(&h, 1001);
    assert_eq!(w.left_mm_s, 401);
    let c = h.counters();
    assert_eq!((c.accepted, c.sessions), (5, 2), "{c:?}");
    // And while b holds the link, a third is refused again.
    let e = UnixStream::connect(h.socket_path()).expect_err("a third transmitter");
    assert_eq!(e.kind(), ErrorKind::ConnectionRefused, "{e:?}");
    h.shutdown().expect("shutdown");
}

#[test]
fn a_new_connection_keeps_the_transit_baseline_and_a_power_cycle_forgets_it() {
    // Mutation: resetting the transit baseline with the session on each new connection (as
    // SRP v2 did) lets the slow transmitter drive on its first frame, and this test fails.
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = FirmwareHandle::spawn(config(dir.path(), 10_000)).expect("spawn");
    let mut a = UnixStream::connect(h.socket_path()).expect("connect a");
    for seq in 1..=5 {
        send(&mut a, &frame(1, seq, 1_000));
    }
    wait_command(&h, 1005);
    drop(a);

    // A transmitter that connects while the link is 300 ms slower than it was: its frames
    // (TTL 100 ms) arrive 300 ms later than the fastest since power-up and are stale, the
    // first of the new connection too.
    let slow = |seq: u32| Frame {
        sent_ms: frame(2, seq, 100).sent_ms.wrapping_sub(300),
        ..frame(2, seq, 100)
    };
    let mut b = connect_retry(h.socket_path());
    for seq in 1..=5 {
        send(&mut b, &slow(seq));
    }
    wait_counters(&h, "five stale frames", |c| c.rejected_stale == 5);
    let c = h.counters();
    assert_eq!((c.accepted, c.sessions), (5, 2), "{c:?}");
    assert_eq!(
        h.wheel_ref(0).frame_no,
        1005,
        "still the first transmitter's command"
    );

    // A power cycle forgets the baseline: the first frame after it sets a new one.
    h.power_cycle();
    wait_dropped(&mut b);
    let mut b = connect_retry(h.socket_path());
    send(&mut b, &slow(6));
    let w = wait_command(&h, 1006);
    assert_eq!(w.left_mm_s, 406);
    h.shutdown().expect("shutdown");
}

#[test]
fn acceptance_comes_no_earlier_than_the_airtime() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = FirmwareHandle::spawn(config(dir.path(), 10_000)).expect("spawn");
    let mut s = UnixStream::connect(h.socket_path()).expect("connect");
    // 32 bytes · 10 bits at 115200 baud.
    let airtime_ns = FRAME_LEN as u64 * 10 * 1_000_000_000 / 115_200;
    for seq in 1..=3 {
        let t_write = monotonic_ns();
        send(&mut s, &frame(9, seq, 10_000));
        let w = wait_command(&h, 1000 + seq);
        assert!(
            w.accepted_ns - t_write >= airtime_ns,
            "accepted {} ns after the write, airtime is {airtime_ns} ns",
            w.accepted_ns - t_write
        );
    }
    h.shutdown().expect("shutdown");
}

#[test]
fn power_cycle_stops_drops_the_link_and_accepts_a_new_connection() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = FirmwareHandle::spawn(config(dir.path(), 10_000)).expect("spawn");
    let mut s = UnixStream::connect(h.socket_path()).expect("connect");
    send(&mut s, &frame(3, 40, 10_000));
    wait_command(&h, 1040);

    h.power_cycle();
    assert_eq!(h.wheel_ref(0), WheelRef::default());
    wait_dropped(&mut s);

    // The same transmitter session on a new connection starts over.
    let mut s = connect_retry(h.socket_path());
    send(&mut s, &frame(3, 1, 10_000));
    let w = wait_command(&h, 1001);
    assert_eq!(w.left_mm_s, 401);
    let c = h.counters();
    assert_eq!((c.accepted, c.sessions), (2, 2));
    h.shutdown().expect("shutdown");
}

#[test]
fn socket_file_lifecycle() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cfg = config(dir.path(), 1_000);
    // A stale socket from a crashed run is replaced.
    let stale = std::os::unix::net::UnixListener::bind(&cfg.socket_path).expect("stale");
    drop(stale);
    assert!(cfg.socket_path.exists());
    let mut h = FirmwareHandle::spawn(cfg.clone()).expect("spawn over a stale socket");
    let s = UnixStream::connect(&cfg.socket_path).expect("connect");
    h.shutdown().expect("shutdown");
    h.shutdown().expect("second shutdown is a no-op");
    assert!(!cfg.socket_path.exists());
    drop(s);

    // Anything that is not a socket is left alone.
    std::fs::write(&cfg.socket_path, b"not a socket").expect("write file");
    match FirmwareHandle::spawn(cfg.clone()) {
        Err(FirmwareError::PathInUse { .. }) => {}
        other => panic!("expected PathInUse, got {other:?}"),
    }
    assert!(cfg.socket_path.exists());

    let bad = FirmwareConfig { baud: 0, ..cfg };
    assert!(matches!(
        FirmwareHandle::spawn(bad),
        Err(FirmwareError::InvalidConfig { .. })
    ));
}
