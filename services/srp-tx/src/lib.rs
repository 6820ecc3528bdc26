//! `srp-tx` is one robot's transmitter (the paper's SRP, §5.3, Fig. 12): in its own slot of
//! a fixed round-robin cycle it sends the robot's latest command, repeatedly even when
//! unchanged — but never a command older than `max_command_age`: past that it sends stop.
//! It makes and keeps the connection ([`machine`], Fig. 13) over a real byte stream
//! ([`link`]: a Unix socket or a serial tty), publishes the link state for control, and
//! sends stop frames before it closes the link at shutdown.
//!
//! It must never decide what a robot does: it only carries control's commands, or stop.

pub mod link;
pub mod machine;
pub mod service;

use shared_types::{ControlMode, RobotCommand};
use srp::Stamp;

/// What to send in a slot, from the latest command and its age.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outgoing {
    /// Wheel speeds.
    pub wheels: [i16; 2],
    /// Time-to-live for the robot ([`Stamp::ttl_ms`]; 0 for a stop).
    pub ttl_ms: u16,
    /// The camera frame the command came from (low 32 bits; 0 if none).
    pub frame_no: u32,
    /// True for a stop frame.
    pub stop: bool,
    /// The frame's mode byte ([`srp::Frame::mode`]): the [`ControlMode`] the command was
    /// issued in, or [`srp::MODE_NONE`] when there is no command.
    pub mode: u8,
    /// The frame's send time ([`srp::Frame::sent_ms`]): the instant the TTL was computed at,
    /// rounded up ([`Stamp`]).
    pub sent_ms: u16,
}

impl Outgoing {
    /// A stop frame made at `now_ns` for camera frame `frame_no`, issued in `mode`.
    pub fn stop(frame_no: u32, mode: u8, now_ns: u64) -> Outgoing {
        Outgoing {
            wheels: [0, 0],
            ttl_ms: 0,
            frame_no,
            stop: true,
            mode,
            sent_ms: Stamp::stop(now_ns).sent_ms,
        }
    }
}

/// Chooses the frame for a slot at `now_ns`. It is a stop iff there is no command (mode
/// [`srp::MODE_NONE`]), the emergency stop is `latched`, the command was not issued in
/// [`ControlMode::Strategy`], or it is older than `max_age_ns` — to the ms of the frame's
/// stamp: less than 1 ms of its age is left when the frame says it was sent. Otherwise the
/// command travels with its wheel speeds (zero speeds too: a Strategy command to stand still
/// is not a stop) and a time-to-live of what is left of that age ([`Stamp::new`]), so the
/// robot itself stops when the command becomes too old. A mode byte control does not know
/// counts as [`ControlMode::Safe`], as [`ControlMode::from_u8`] reads it.
pub fn outgoing(
    cmd: Option<&RobotCommand>,
    now_ns: u64,
    max_age_ns: u64,
    latched: bool,
) -> Outgoing {
    let Some(c) = cmd else {
        return Outgoing::stop(0, srp::MODE_NONE, now_ns);
    };
    let frame_no = c.stamp.frame_no as u32;
    let mode = ControlMode::from_u8(c.mode);
    let stamp = Stamp::new(now_ns, c.stamp.capture_ns, max_age_ns);
    if latched || mode != ControlMode::Strategy || stamp.ttl_ms == 0 {
        return Outgoing::stop(frame_no, mode as u8, now_ns);
    }
    let w = |v: f32| v.round().clamp(i16::MIN as f32, i16::MAX as f32) as i16;
    Outgoing {
        wheels: [w(c.left_mm_s), w(c.right_mm_s)],
        ttl_ms: stamp.ttl_ms,
        frame_no,
        stop: false,
        mode: mode as u8,
        sent_ms: stamp.sent_ms,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn cmd(capture: u64, v: f32) -> RobotCommand {
        let mut c = RobotCommand {
            left_mm_s: v,
            right_mm_s: -v,
            mode: ControlMode::Strategy as u8,
            ..Default::default()
        };
        c.stamp.capture_ns = capture;
        c.stamp.frame_no = 42;
        c
    }

    #[test]
    fn a_fresh_command_is_sent_with_the_rest_of_its_age_as_ttl() {
        let o = outgoing(Some(&cmd(100 * MS, 300.4)), 130 * MS, 100 * MS, false);
        assert_eq!(
            o,
            Outgoing {
                wheels: [300, -300],
                ttl_ms: 70,
                frame_no: 42,
                stop: false,
                mode: ControlMode::Strategy as u8,
                sent_ms: 130,
            }
        );
    }

    #[test]
    fn the_ttl_counts_from_the_send_time_rounded_up() {
        // Made at 130.2 ms: says 131, and 69 ms of the age are left then.
        let o = outgoing(
            Some(&cmd(100 * MS, 300.0)),
            130 * MS + 200_000,
            100 * MS,
            false,
        );
        assert_eq!((o.sent_ms, o.ttl_ms, o.stop), (131, 69, false));
    }

    #[test]
    fn a_command_past_max_age_becomes_stop() {
        let o = outgoing(Some(&cmd(100 * MS, 300.0)), 200 * MS, 100 * MS, false);
        assert!(o.stop);
        assert_eq!(o.wheels, [0, 0]);
        assert_eq!(o.ttl_ms, 0);
        assert_eq!((o.frame_no, o.mode), (42, ControlMode::Strategy as u8));
        // Less than 1 ms left at the stamp (199.5 ms says 200): a stop too.
        let o = outgoing(Some(&cmd(100 * MS, 300.0)), 199_500_000, 100 * MS, false);
        assert!(o.stop);
        let o = outgoing(Some(&cmd(100 * MS, 300.0)), 199 * MS, 100 * MS, false);
        assert_eq!((o.stop, o.ttl_ms), (false, 1));
    }

    #[test]
    fn no_command_is_a_stop_without_a_mode() {
        let o = outgoing(None, 5 * MS + 1, 100 * MS, false);
        assert_eq!(o, Outgoing::stop(0, srp::MODE_NONE, 5 * MS + 1));
        assert_eq!((o.stop, o.mode, o.sent_ms), (true, 0xFF, 6));
    }

    #[test]
    fn a_command_control_did_not_issue_in_strategy_is_a_stop_in_its_mode() {
        for mode in [
            ControlMode::Connecting,
            ControlMode::Safe,
            ControlMode::Stopped,
            ControlMode::EStop,
        ] {
            let mut c = cmd(100 * MS, 300.0);
            c.mode = mode as u8;
            let o = outgoing(Some(&c), 101 * MS, 100 * MS, false);
            assert!(o.stop, "{mode:?}");
            assert_eq!((o.mode, o.wheels, o.ttl_ms), (mode as u8, [0, 0], 0));
        }
        // A mode byte control does not know is read as Safe.
        let mut c = cmd(100 * MS, 300.0);
        c.mode = 9;
        let o = outgoing(Some(&c), 101 * MS, 100 * MS, false);
        assert_eq!((o.stop, o.mode), (true, ControlMode::Safe as u8));
    }

    #[test]
    fn the_latch_stops_even_a_fresh_strategy_command() {
        let o = outgoing(Some(&cmd(100 * MS, 300.0)), 101 * MS, 100 * MS, true);
        assert!(o.stop);
        assert_eq!((o.wheels, o.ttl_ms), ([0, 0], 0));
    }

    #[test]
    fn a_strategy_command_to_stand_still_is_not_a_stop() {
        // The robot plays (the fault grader counts it): zero wheels, but a TTL.
        let o = outgoing(Some(&cmd(100 * MS, 0.0)), 130 * MS, 100 * MS, false);
        assert!(!o.stop);
        assert_eq!((o.wheels, o.ttl_ms, o.mode), ([0, 0], 70, 1));
    }
}
