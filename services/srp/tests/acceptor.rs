//! The robot's acceptance rules, one test per rule.

use srp::{Acceptor, Frame, Verdict};

const PORT: u8 = 2;
const SERVICE: u16 = 0x0102;

fn frame(session: u32, seq: u32) -> Frame {
    Frame {
        port: PORT,
        service: SERVICE,
        session,
        seq,
        frame_no: seq,
        ttl_ms: 100,
        left_mm_s: 100,
        right_mm_s: 100,
        flags: 0,
        mode: 1,
        sent_ms: 0,
    }
}

#[test]
fn own_frames_in_order_are_accepted() {
    let mut a = Acceptor::new(PORT, SERVICE);
    assert_eq!(a.session(), None);
    for seq in 10..20 {
        assert_eq!(a.accept(&frame(7, seq)), Verdict::Accepted);
    }
    assert_eq!(a.session(), Some(7));
    assert_eq!(a.last_seq(), Some(19));
}

#[test]
fn foreign_port_is_rejected() {
    let mut a = Acceptor::new(PORT, SERVICE);
    let f = Frame {
        port: PORT + 1,
        ..frame(7, 1)
    };
    assert_eq!(a.accept(&f), Verdict::Foreign);
    // A foreign frame does not fix the session.
    assert_eq!(a.session(), None);
}

#[test]
fn foreign_service_is_rejected() {
    let mut a = Acceptor::new(PORT, SERVICE);
    assert_eq!(a.accept(&frame(7, 1)), Verdict::Accepted);
    let f = Frame {
        service: SERVICE ^ 0x8000,
        ..frame(7, 2)
    };
    assert_eq!(a.accept(&f), Verdict::Foreign);
    assert_eq!(a.last_seq(), Some(1));
}

#[test]
fn replayed_frame_is_stale() {
    let mut a = Acceptor::new(PORT, SERVICE);
    assert_eq!(a.accept(&frame(7, 5)), Verdict::Accepted);
    assert_eq!(a.accept(&frame(7, 5)), Verdict::Stale);
}

#[test]
fn older_frame_is_stale() {
    let mut a = Acceptor::new(PORT, SERVICE);
    assert_eq!(a.accept(&frame(7, 5)), Verdict::Accepted);
    assert_eq!(a.accept(&frame(7, 4)), Verdict::Stale);
    assert_eq!(
        a.accept(&frame(7, 5u32.wrapping_sub(1 << 31))),
        Verdict::Stale
    );
    assert_eq!(a.accept(&frame(7, 6)), Verdict::Accepted);
}

#[test]
fn sequence_wraps_around() {
    let mut a = Acceptor::new(PORT, SERVICE);
    assert_eq!(a.accept(&frame(7, u32::MAX - 1)), Verdict::Accepted);
    assert_eq!(a.accept(&frame(7, u32::MAX)), Verdict::Accepted);
    assert_eq!(a.accept(&frame(7, 0)), Verdict::Accepted);
    assert_eq!(a.accept(&frame(7, 1)), Verdict::Accepted);
    assert_eq!(a.accept(&frame(7, u32::MAX)), Verdict::Stale);
}

#[test]
fn first_frame_sets_session_whatever_its_seq() {
    let mut a = Acceptor::new(PORT, SERVICE);
    assert_eq!(a.accept(&frame(9, 1 << 31)), Verdict::Accepted);
    assert_eq!(a.session(), Some(9));
}

#[test]
fn other_session_on_same_connection_is_rejected() {
    let mut a = Acceptor::new(PORT, SERVICE);
    assert_eq!(a.accept(&frame(7, 5)), Verdict::Accepted);
    assert_eq!(a.accept(&frame(8, 100)), Verdict::OldSession);
    assert_eq!(a.session(), Some(7));
    assert_eq!(a.accept(&frame(7, 6)), Verdict::Accepted);
}

#[test]
fn new_connection_accepts_new_session_at_once() {
    let mut a = Acceptor::new(PORT, SERVICE);
    assert_eq!(a.accept(&frame(7, 500)), Verdict::Accepted);
    a.reset_session();
    assert_eq!(a.session(), None);
    // A restarted transmitter starts over with a low sequence number.
    assert_eq!(a.accept(&frame(8, 0)), Verdict::Accepted);
    assert_eq!(a.session(), Some(8));
    assert_eq!(a.accept(&frame(7, 501)), Verdict::OldSession);
}
