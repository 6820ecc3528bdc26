//! The robot's acceptance rules (the paper's sr_listening filter), as a small state machine.

use crate::frame::{seq_newer, Frame};

/// What the robot does with a frame that decoded correctly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Verdict {
    /// Meant for this robot, of the current session, and newer than the last accepted one.
    Accepted,
    /// Another robot's port or service number.
    Foreign,
    /// Of the current session, but its sequence number is not newer than the last accepted
    /// one (a replay, a duplicate or a reordered frame).
    Stale,
    /// Of another session than the one this connection started with.
    OldSession,
}

/// The acceptance rules of one robot:
///
/// 1. a frame whose port or service is not the robot's own is [`Verdict::Foreign`];
/// 2. the first such frame after [`Acceptor::reset_session`] fixes the session and is
///    accepted whatever its sequence number;
/// 3. a later frame of another session is [`Verdict::OldSession`] (a restarted transmitter
///    opens a new connection, which resets the session, so it is never locked out);
/// 4. a frame of the session is accepted iff its sequence number is newer, with
///    wrap-around ([`seq_newer`]), than the last accepted one; otherwise [`Verdict::Stale`].
///
/// Rejected frames change nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Acceptor {
    port: u8,
    service: u16,
    /// `(session, last accepted seq)` once a frame was accepted on this connection.
    current: Option<(u32, u32)>,
}

impl Acceptor {
    /// The rules of the robot with this port and service number, with no session yet.
    pub const fn new(port: u8, service: u16) -> Self {
        Acceptor {
            port,
            service,
            current: None,
        }
    }

    /// Forgets the session: call on every new connection and at power-up.
    pub fn reset_session(&mut self) {
        self.current = None;
    }

    /// The session of this connection, once a frame was accepted.
    pub fn session(&self) -> Option<u32> {
        self.current.map(|(session, _)| session)
    }

    /// Sequence number of the last accepted frame of this connection.
    pub fn last_seq(&self) -> Option<u32> {
        self.current.map(|(_, seq)| seq)
    }

    /// Judges `frame` and, if it is accepted, records its session and sequence number.
    pub fn accept(&mut self, frame: &Frame) -> Verdict {
        if frame.port != self.port || frame.service != self.service {
            return Verdict::Foreign;
        }
        match self.current {
            None => {}
            Some((session, _)) if session != frame.session => return Verdict::OldSession,
            Some((_, last)) if !seq_newer(frame.seq, last) => return Verdict::Stale,
            Some(_) => {}
        }
        self.current = Some((frame.session, frame.seq));
        Verdict::Accepted
    }
}
