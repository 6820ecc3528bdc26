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

/// What to send in a slot, from the latest command and its age.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outgoing {
    /// Wheel speeds.
    pub wheels: [i16; 2],
    /// Time-to-live for the robot.
    pub ttl_ms: u16,
    /// The camera frame the command came from (low 32 bits; 0 if none).
    pub frame_no: u32,
    /// True for a stop frame.
    pub stop: bool,
    /// The frame's mode byte ([`srp::Frame::mode`]): the [`ControlMode`] the command was
    /// issued in, or [`srp::MODE_NONE`] when there is no command.
    pub mode: u8,
}

/// Chooses the frame for a slot: the command while it is younger than `max_age_ns` (its
/// time-to-live is what is left of that age, so the robot itself stops when the command
/// becomes too old), else stop.
pub fn outgoing(
    cmd: Option<&RobotCommand>,
    now_ns: u64,
    max_age_ns: u64,
    latched: bool,
) -> Outgoing {
    let stop = |frame_no: u32, mode: u8| Outgoing {
        wheels: [0, 0],
        ttl_ms: 0,
        frame_no,
        stop: true,
        mode,
    };
    let Some(c) = cmd else {
        return stop(0, srp::MODE_NONE);
    };
    let mode = ControlMode::from_u8(c.mode);
    let frame_no = c.stamp.frame_no as u32;
    let age = now_ns.saturating_sub(c.stamp.capture_ns);
    // A Strategy command plays even at zero speed (it is not a stop: the robot stands where
    // strategy wants it); anything else, and anything while the stop is latched, is a stop.
    if latched || mode != ControlMode::Strategy || age >= max_age_ns {
        return stop(frame_no, mode as u8);
    }
    let ttl_ms = ((max_age_ns - age) / 1_000_000).clamp(1, u16::MAX as u64) as u16;
    let w = |v: f32| v.round().clamp(i16::MIN as f32, i16::MAX as f32) as i16;
    Outgoing {
        wheels: [w(c.left_mm_s), w(c.right_mm_s)],
        ttl_ms,
        frame_no,
        stop: false,
        mode: mode as u8,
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
        assert_eq!(o.wheels, [300, -300]);
        assert_eq!(o.ttl_ms, 70);
        assert_eq!(o.frame_no, 42);
        assert!(!o.stop);
    }

    #[test]
    fn a_command_past_max_age_becomes_stop() {
        let o = outgoing(Some(&cmd(100 * MS, 300.0)), 200 * MS, 100 * MS, false);
        assert!(o.stop);
        assert_eq!(o.wheels, [0, 0]);
        assert_eq!(o.ttl_ms, 0);
    }

    #[test]
    fn no_command_or_a_control_stop_is_stop() {
        assert!(outgoing(None, 0, 100 * MS, false).stop);
        let mut c = cmd(100 * MS, 300.0);
        c.mode = ControlMode::Safe as u8;
        assert!(outgoing(Some(&c), 101 * MS, 100 * MS, false).stop);
    }

    #[test]
    fn a_strategy_command_at_zero_speed_plays_and_the_latch_stops_everything() {
        let o = outgoing(Some(&cmd(100 * MS, 0.0)), 110 * MS, 100 * MS, false);
        assert!(!o.stop, "standing still where strategy wants is not a stop");
        assert_eq!((o.wheels, o.ttl_ms), ([0, 0], 90));
        assert_eq!(o.mode, ControlMode::Strategy as u8);
        let o = outgoing(Some(&cmd(100 * MS, 300.0)), 110 * MS, 100 * MS, true);
        assert!(o.stop);
        assert_eq!((o.wheels, o.ttl_ms), ([0, 0], 0));
    }
}
