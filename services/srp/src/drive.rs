//! The robot's drive rule: which command is in force, and until when.
//!
//! [`Drive`] is what a robot does with the frames its [`crate::Acceptor`] accepted: the
//! firmware feeds it every accepted frame ([`Drive::offer`]) and asks it for the wheels at
//! every control step ([`Drive::poll`]). It owns the robot's [`Transit`] baseline, so it lives
//! for the robot's power-on ([`Drive::power_up`]); a new connection resets only the acceptor.
//!
//! # The rule
//!
//! Times are the robot's clock in whole ms (`u64`, wrapping allowed).
//!
//! 1. A frame that orders a stop ([`Frame::stops_now`]: stop or closing flag, or TTL 0) is
//!    in force at once, with zero wheels, until the next accepted frame.
//! 2. Otherwise its lateness `l` over the baseline ([`Transit::lateness_ms`]) comes off its
//!    TTL: `remaining = ttl − l`. A frame with nothing left (`l ≥ ttl`) spent its whole TTL in
//!    transit: it is refused as stale ([`Offer::Stale`]) and the command in force stays.
//! 3. Else it is in force from its acceptance `a` until `a + min(remaining, watchdog)`
//!    ([`Ends::Ttl`] if `remaining ≤ watchdog`, else [`Ends::Watchdog`]), or until the next
//!    accepted frame replaces it, whichever comes first. Once it ran out the wheels stay zero
//!    until a frame is accepted.
//!
//! Frames of every kind, stop frames included, update the baseline.
//!
//! # The guarantee
//!
//! Let `F` be the link's floor, the smallest transit time (from the instant the transmitter
//! makes a frame to the robot's acceptance of it), `W` the watchdog, and ρ = 250 ppm
//! ([`crate::transit::DRIFT_PPM`]). A frame is *at the floor* when its transit is `F`, *delayed*
//! otherwise. Assume:
//!
//! * **A1** the first frame after power-up arrives at the floor;
//! * **A2** every stretch of delayed frames is short: no delayed frame arrives more than
//!   `(W − F) / (2·ρ)` after the last frame that arrived at the floor (20 s for `W − F` =
//!   10 ms), and none more than 32.767 s later than the floor;
//! * **A3** the robot's clock and the transmitter's drift apart by at most ρ;
//! * **A4** the transmitter stamps every frame with [`crate::Stamp`] (send time rounded up,
//!   TTL counted from it and rounded down), at the instant it makes the frame;
//! * `F < W`.
//!
//! Then the robot never drives on a command whose camera frame was captured more than
//! `max_command_age + W` ago. Why: [`crate::Stamp`] makes `sent + ttl ≤ capture + max_age`,
//! and the rule drives until `accept + ttl − (accept − sent − baseline) = sent + ttl +
//! baseline`, with no rounding on the robot's side (acceptance, baseline and deadline all on
//! its whole-ms clock). So a command drives at most `F + ε` past `capture + max_age`, where ε
//! is how far the baseline stands above the floor. ε ≤ 0 after each frame at the floor (A1
//! for the first); from there on the baseline rises by at most 1 ms per 4 s of robot time and
//! the floor falls by at most ρ (A3), so `ε ≤ 2·ρ·x` after `x` ms of delayed frames, which A2
//! keeps below `W − F` (with the rises rounded down, by more than the ρ·W the robot's clock
//! can lose over one drive). Without A1 or A2 no one-way rule can do better (see
//! [`crate::transit`]): a link slow from the first frame on, or slow for longer, is
//! indistinguishable from a fast one whose clocks differ by that much. The watchdog still
//! bounds how long one frame drives.
//!
//! `services/srp/tests/drive.rs` checks this on simulated links (arbitrary clock offsets and
//! drift within ±ρ, TTLs as [`crate::Stamp`] makes them, delayed stretches up to A2's limit,
//! connections breaking and power cycles), and that on a healthy link (no extra delay, drift
//! within ±200 ppm) every non-stop frame whose TTL exceeds the ms rounding and the baseline's
//! step ([`HEALTHY_LATENESS_MS`]) is accepted.

use crate::frame::Frame;
use crate::transit::Transit;

/// The largest lateness a frame at the floor shows while the clocks drift apart by at most
/// 200 ppm: the two clocks count whole ms (1 ms), and the baseline steps after a rising floor
/// 1 ms at a time (1 ms). On such a healthy link every non-stop frame with a TTL above this
/// is accepted. Closer to the allowance of 250 ppm the baseline can fall further behind, as
/// its windows end only at frames and span reconnections: frames are then refused early
/// (their TTL shortened by more than the transit), never accepted late.
pub const HEALTHY_LATENESS_MS: u16 = 2;

/// Why a command in force ran out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Ends {
    /// Its time-to-live (what transit left of it) ran out first.
    Ttl,
    /// No frame was accepted within the watchdog.
    Watchdog,
}

/// The command in force, as its frame carried it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Command {
    /// Left wheel surface speed; 0 for a stop.
    pub left_mm_s: i16,
    /// Right wheel surface speed; 0 for a stop.
    pub right_mm_s: i16,
    /// The frame's camera frame number.
    pub frame_no: u32,
    /// The frame's mode byte ([`Frame::mode`]).
    pub mode: u8,
    /// The frame ordered a stop ([`Frame::stops_now`]); it holds until replaced.
    pub stop: bool,
    /// When it was accepted, robot ms.
    pub accepted_ms: u64,
    /// How long after `accepted_ms` it runs out (0 for a stop, which does not run out).
    pub hold_ms: u64,
    /// What ends it (meaningless for a stop).
    pub ends: Ends,
}

impl Command {
    /// The wheels it drives: zero for a stop.
    pub fn wheels(&self) -> [i16; 2] {
        if self.stop {
            [0, 0]
        } else {
            [self.left_mm_s, self.right_mm_s]
        }
    }

    /// Whether it is still in force at `now_ms`. An instant before the acceptance (as the
    /// clock wraps, within 2⁶³ ms) counts as the acceptance.
    fn holds_at(&self, now_ms: u64) -> bool {
        if self.stop {
            return true;
        }
        let elapsed = now_ms.wrapping_sub(self.accepted_ms) as i64;
        elapsed < 0 || (elapsed as u64) < self.hold_ms
    }
}

/// What [`Drive::offer`] did with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Offer {
    /// It is the command in force now.
    Taken,
    /// It spent its whole time-to-live in transit; the command in force is unchanged.
    Stale,
}

/// What [`Drive::poll`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Poll {
    /// The command in force, if one is (none yet, or the last one ran out).
    pub command: Option<Command>,
    /// `Some` once, at the first poll that found the command in force run out.
    pub ended: Option<Ends>,
}

impl Poll {
    /// The wheels to drive: the command in force's, or zero.
    pub fn wheels(&self) -> [i16; 2] {
        self.command.map_or([0, 0], |c| c.wheels())
    }
}

/// The drive rule of one robot for its power-on (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Drive {
    watchdog_ms: u64,
    transit: Transit,
    command: Option<Command>,
    /// The command in `command` ran out (and the poll that saw it reported it).
    expired: bool,
}

impl Drive {
    /// A robot just powered up, with this watchdog (ms): no command, no baseline.
    pub const fn new(watchdog_ms: u32) -> Drive {
        Drive {
            watchdog_ms: watchdog_ms as u64,
            transit: Transit::new(),
            command: None,
            expired: false,
        }
    }

    /// Power-up (again): the command in force and the transit baseline are gone.
    pub fn power_up(&mut self) {
        *self = Drive::new(self.watchdog_ms as u32);
    }

    /// The transit baseline.
    pub fn transit(&self) -> &Transit {
        &self.transit
    }

    /// Takes `frame`, which the robot's [`crate::Acceptor`] accepted at `now_ms`: a stop is
    /// in force at once; another frame is in force for what transit left of its TTL (capped
    /// by the watchdog), or refused as stale if nothing is left.
    pub fn offer(&mut self, now_ms: u64, frame: &Frame) -> Offer {
        let late = self.transit.lateness_ms(now_ms, frame.sent_ms);
        let stop = frame.stops_now();
        let (hold_ms, ends) = if stop {
            (0, Ends::Ttl)
        } else {
            let Some(left) = Transit::remaining_ttl_ms(frame.ttl_ms, late) else {
                return Offer::Stale;
            };
            let left = u64::from(left);
            if left <= self.watchdog_ms {
                (left, Ends::Ttl)
            } else {
                (self.watchdog_ms, Ends::Watchdog)
            }
        };
        let (left_mm_s, right_mm_s) = if stop {
            (0, 0)
        } else {
            (frame.left_mm_s, frame.right_mm_s)
        };
        self.command = Some(Command {
            left_mm_s,
            right_mm_s,
            frame_no: frame.frame_no,
            mode: frame.mode,
            stop,
            accepted_ms: now_ms,
            hold_ms,
            ends,
        });
        self.expired = false;
        Offer::Taken
    }

    /// The command in force at `now_ms`, reporting once when it ran out. An instant before
    /// the last acceptance does not end the command; once it ran out, no instant brings it
    /// back.
    pub fn poll(&mut self, now_ms: u64) -> Poll {
        let Some(c) = self.command else {
            return Poll {
                command: None,
                ended: None,
            };
        };
        if self.expired {
            return Poll {
                command: None,
                ended: None,
            };
        }
        if c.holds_at(now_ms) {
            return Poll {
                command: Some(c),
                ended: None,
            };
        }
        self.expired = true;
        Poll {
            command: None,
            ended: Some(c.ends),
        }
    }
}
