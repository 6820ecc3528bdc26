//! The drive rule as the firmware's shared state applies it: wheels, the command in force,
//! TTL and watchdog stops, modes.

use super::*;
use srp::{Frame, Offer};

const MS: u64 = 1_000_000;
const T0: u64 = 1_000 * MS;

fn frame(ttl_ms: u16, flags: u8, mode: u8) -> Frame {
    Frame {
        frame_no: 9,
        ttl_ms,
        left_mm_s: 300,
        right_mm_s: -200,
        flags,
        mode,
        // Sent at the robot's T0 on a fast link: no lateness.
        sent_ms: (T0 / MS) as u16,
        ..Frame::default()
    }
}

fn state_with(f: Frame) -> State {
    let mut st = State::new(100);
    assert_eq!(st.drive.offer(T0 / MS, &f), Offer::Taken);
    st.accepted_ns = T0;
    st
}

#[test]
fn no_command_means_zero_wheels_and_nothing_in_force() {
    let mut st = State::new(100);
    assert_eq!(st.evaluate(5), WheelRef::default());
}

#[test]
fn the_command_in_force_carries_its_frame_mode_and_acceptance() {
    let mut st = state_with(frame(50, 0, ControlMode::Strategy as u8));
    let w = st.evaluate(T0 + 10 * MS);
    assert_eq!(
        w,
        WheelRef {
            left_mm_s: 300,
            right_mm_s: -200,
            frame_no: 9,
            accepted_ns: T0,
            in_force: true,
            stop: false,
            mode: Some(ControlMode::Strategy),
        }
    );
}

#[test]
fn ttl_shorter_than_watchdog_counts_a_ttl_stop_once() {
    let mut st = state_with(frame(50, 0, 1));
    assert_eq!(st.evaluate(T0 + 50 * MS - 1).left_mm_s, 300);
    assert_eq!(st.evaluate(T0 + 50 * MS), WheelRef::default());
    assert_eq!(st.evaluate(T0 + 60 * MS), WheelRef::default());
    // An earlier instant after the stop does not bring the command back.
    assert_eq!(st.evaluate(T0), WheelRef::default());
    assert_eq!((st.counters.ttl_stops, st.counters.watchdog_stops), (1, 0));
}

#[test]
fn watchdog_shorter_than_ttl_counts_a_watchdog_stop_once() {
    let mut st = state_with(frame(5_000, 0, 1));
    assert_eq!(st.evaluate(T0 + 100 * MS - 1).right_mm_s, -200);
    assert_eq!(st.evaluate(T0 + 100 * MS), WheelRef::default());
    assert_eq!(st.evaluate(T0 + 200 * MS), WheelRef::default());
    assert_eq!((st.counters.ttl_stops, st.counters.watchdog_stops), (0, 1));
}

#[test]
fn explicit_stop_is_a_command_in_force_with_zero_wheels_and_no_stop_count() {
    let mut st = state_with(frame(0, srp::FLAG_STOP, MODE_NONE));
    for t in [T0, T0 + 9_000 * MS] {
        let w = st.evaluate(t);
        assert_eq!((w.left_mm_s, w.right_mm_s, w.frame_no), (0, 0, 9));
        assert!(w.in_force && w.stop);
        assert_eq!(w.mode, None, "the transmitter had no command from control");
    }
    assert_eq!((st.counters.ttl_stops, st.counters.watchdog_stops), (0, 0));
}

#[test]
fn every_mode_byte_maps_to_its_control_mode() {
    for (byte, mode) in [
        (0, ControlMode::Connecting),
        (1, ControlMode::Strategy),
        (2, ControlMode::Safe),
        (3, ControlMode::Stopped),
        (4, ControlMode::EStop),
    ] {
        let mut st = state_with(frame(50, srp::FLAG_STOP, byte));
        assert_eq!(st.evaluate(T0).mode, Some(mode));
    }
}
