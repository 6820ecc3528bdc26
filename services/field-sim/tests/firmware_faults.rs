//! Link faults at the robot firmware, against a real Unix stream socket in a temp dir: a
//! dropped link closes the connection and refuses new ones until it comes back, corrupted
//! bytes are rejected (deterministically for a seed), latency delays acceptance without
//! piling up, and garbage never stalls the firmware.
//!
//! Timing is asserted as lower bounds, and upper bounds only where they are an order of
//! magnitude away from what a wrong model would give.

use std::io::{ErrorKind, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::{Duration, Instant};

use field_sim::faults::LinkFaults;
use field_sim::firmware::{FirmwareConfig, FirmwareHandle, WheelRef};
use field_sim::rng::Rng;
use shared_types::time::monotonic_ns;
use shared_types::FirmwareCounters;
use srp::{encode, Frame, FRAME_LEN};

const PORT: u8 = 7;
const SERVICE: u16 = 0x0307;
const MS: u64 = 1_000_000;
const PATIENCE: Duration = Duration::from_secs(10);

fn config(dir: &Path, baud: u32, seed: u64) -> FirmwareConfig {
    FirmwareConfig {
        robot_id: 2,
        port: PORT,
        service: SERVICE,
        socket_path: dir.join("robot2.sock"),
        baud,
        watchdog_ms: 10_000,
        seed,
    }
}

fn frame(session: u32, seq: u32) -> Frame {
    Frame {
        port: PORT,
        service: SERVICE,
        session,
        seq,
        frame_no: 5000 + seq,
        ttl_ms: 10_000,
        left_mm_s: 100,
        right_mm_s: 100,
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
        std::thread::sleep(Duration::from_micros(200));
    }
}

const DOWN: LinkFaults = LinkFaults {
    down: true,
    corrupt_per_mille: 0,
    latency_ns: 0,
};

#[test]
fn a_dropped_link_closes_the_connection_and_refuses_new_ones_until_it_is_back() {
    let dir = tempfile::tempdir().unwrap();
    let h = FirmwareHandle::spawn(config(dir.path(), 115_200, 1)).unwrap();
    let mut s = UnixStream::connect(h.socket_path()).unwrap();
    s.write_all(&bytes(&frame(1, 1))).unwrap();
    wait_command(&h, 5001);

    h.set_link_faults(DOWN);
    // The transmitter's writes fail (reset or broken pipe) once the firmware closed its end.
    let start = Instant::now();
    let err = loop {
        match s.write_all(&bytes(&frame(1, 2))) {
            Ok(()) => {
                assert!(start.elapsed() < PATIENCE, "connection was not closed");
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) => break e,
        }
    };
    assert!(
        matches!(
            err.kind(),
            ErrorKind::BrokenPipe | ErrorKind::ConnectionReset
        ),
        "{err:?}"
    );
    // New connections are refused while the link is down; the socket file stays.
    for _ in 0..3 {
        let e = UnixStream::connect(h.socket_path()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::ConnectionRefused, "{e:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(h.socket_path().exists());
    // The wheels are not stopped by the drop itself: TTL and watchdog do that.
    assert_eq!(h.wheel_ref(0).frame_no, 5001);

    h.set_link_faults(LinkFaults::default());
    let start = Instant::now();
    let mut s = loop {
        match UnixStream::connect(h.socket_path()) {
            Ok(s) => break s,
            Err(e) => {
                assert!(start.elapsed() < PATIENCE, "never accepted again: {e:?}");
                std::thread::sleep(Duration::from_millis(2));
            }
        }
    };
    s.write_all(&bytes(&frame(2, 1))).unwrap();
    wait_command(&h, 5001);
    wait_counters(&h, "a second session", |c| c.sessions == 2);
    let mode = {
        use std::os::unix::fs::PermissionsExt;
        std::fs::metadata(h.socket_path())
            .unwrap()
            .permissions()
            .mode()
    };
    assert_eq!(mode & 0o777, 0o600, "the re-bound socket is owner-only too");
    let f = h.fault_effects();
    assert_eq!((f.link_downs, f.connections_dropped), (1, 1));
}

#[test]
fn a_link_that_is_down_before_anyone_connects_refuses_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let h = FirmwareHandle::spawn(config(dir.path(), 115_200, 1)).unwrap();
    h.set_link_faults(DOWN);
    let start = Instant::now();
    while UnixStream::connect(h.socket_path()).is_ok() {
        assert!(start.elapsed() < PATIENCE, "connections still accepted");
        std::thread::sleep(Duration::from_millis(1));
    }
    // (A connection made before the thread took the link down may have been dropped.)
    assert_eq!(h.fault_effects().link_downs, 1);
}

/// Sends `stream` with the link corrupting `per_mille`, closes the connection and waits
/// until every byte is accounted for; returns the counters and the bytes flipped.
fn run_corrupted(seed: u64, per_mille: u32, stream: &[u8]) -> (FirmwareCounters, u64) {
    let dir = tempfile::tempdir().unwrap();
    let h = FirmwareHandle::spawn(config(dir.path(), 2_000_000, seed)).unwrap();
    h.set_link_faults(LinkFaults {
        down: false,
        corrupt_per_mille: per_mille,
        latency_ns: 0,
    });
    let mut s = UnixStream::connect(h.socket_path()).unwrap();
    s.write_all(stream).unwrap();
    drop(s);
    let total = stream.len() as u64;
    // A closed connection discards a partial frame as skipped, so every byte ends up in a
    // frame, a rejected sync, or the skipped count.
    wait_counters(&h, "every byte accounted for", |c| {
        let ok = c.accepted + c.rejected_foreign + c.rejected_stale;
        32 * ok + 2 * c.rejected_corrupt + c.garbage_bytes == total
    });
    (h.counters(), h.fault_effects().bytes_corrupted)
}

#[test]
fn corruption_flips_the_asked_share_of_bytes_and_is_deterministic_for_a_seed() {
    let n = 400u32;
    let mut stream = Vec::new();
    for seq in 1..=n {
        stream.extend_from_slice(&bytes(&frame(9, seq)));
    }
    let (a, flipped_a) = run_corrupted(42, 50, &stream);
    let (b, flipped_b) = run_corrupted(42, 50, &stream);
    assert_eq!(
        (a, flipped_a),
        (b, flipped_b),
        "same seed, same bytes: same outcome"
    );
    let total = stream.len() as f64;
    let share = flipped_a as f64 / total * 1000.0;
    assert!((35.0..65.0).contains(&share), "{share} ‰ flipped");
    // A frame survives only if none of its 32 bytes was hit: about 0.95^32 = 19 %.
    assert!(a.accepted > 0 && a.accepted < u64::from(n) / 2, "{a:?}");
    assert!(a.rejected_corrupt > 0, "{a:?}");
    assert_eq!(
        a.rejected_foreign, 0,
        "CRC-32 catches every corrupted frame: {a:?}"
    );
    let (c, _) = run_corrupted(43, 50, &stream);
    assert_ne!(a, c, "another seed flips other bytes");
    let (all, flipped_all) = run_corrupted(1, 1000, &stream);
    assert_eq!(flipped_all, stream.len() as u64);
    assert_eq!(all.accepted, 0, "{all:?}");
}

#[test]
fn latency_delays_every_frame_by_its_amount_without_piling_up() {
    let dir = tempfile::tempdir().unwrap();
    let h = FirmwareHandle::spawn(config(dir.path(), 115_200, 1)).unwrap();
    h.set_link_faults(LinkFaults {
        down: false,
        corrupt_per_mille: 0,
        latency_ns: 100 * MS,
    });
    let mut s = UnixStream::connect(h.socket_path()).unwrap();
    let airtime_ns = 32 * 10_000_000_000u64.div_ceil(115_200);
    let mut sent = Vec::new();
    for seq in 1..=10 {
        sent.push(monotonic_ns());
        s.write_all(&bytes(&frame(3, seq))).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let last = wait_command(&h, 5010);
    // Frame 10's acceptance; the first ones were replaced already, so look at the last.
    let delay = last.accepted_ns - sent[9];
    assert!(
        delay >= 100 * MS + airtime_ns,
        "accepted {} ms after it was sent",
        delay as f64 / 1e6
    );
    // A model that waited the latency per read would put frame 10 a second late.
    assert!(
        delay < 600 * MS,
        "latency piled up: {} ms",
        delay as f64 / 1e6
    );
    wait_counters(&h, "all ten", |c| c.accepted == 10);

    // Back to no latency: a new frame lands after its airtime only.
    h.set_link_faults(LinkFaults::default());
    std::thread::sleep(Duration::from_millis(150));
    let t = monotonic_ns();
    s.write_all(&bytes(&frame(3, 11))).unwrap();
    let w = wait_command(&h, 5011);
    assert!(w.accepted_ns - t >= airtime_ns);
    assert!(w.accepted_ns - t < 100 * MS, "latency still in force");
}

#[test]
fn arbitrary_garbage_never_stalls_the_firmware() {
    let dir = tempfile::tempdir().unwrap();
    let h = FirmwareHandle::spawn(config(dir.path(), 10_000_000, 1)).unwrap();
    let mut rng = Rng::new(2024);
    let mut s = UnixStream::connect(h.socket_path()).unwrap();
    let mut seq = 0;
    for round in 0..8 {
        // Garbage rich in sync bytes, then a valid frame.
        let garbage: Vec<u8> = (0..8192)
            .map(|_| match rng.next_u64() % 8 {
                0 => 0xA5,
                1 => 0x5A,
                _ => rng.next_u64() as u8,
            })
            .collect();
        s.write_all(&garbage).unwrap();
        seq += 1000;
        s.write_all(&bytes(&frame(4, seq))).unwrap();
        let w = wait_command(&h, 5000 + seq);
        assert_eq!(w.left_mm_s, 100, "round {round}");
    }
    let c = h.counters();
    assert!(c.garbage_bytes > 0 && c.rejected_corrupt > 0, "{c:?}");
}
