//! The transmitter's half of the drive rule: a frame's send time and time-to-live.

/// Nanoseconds per millisecond.
const NS_PER_MS: u64 = 1_000_000;

/// When a frame says it was sent ([`crate::Frame::sent_ms`]) and how long its command may
/// drive ([`crate::Frame::ttl_ms`]), for a frame made at one instant of the transmitter's clock.
///
/// Both are rounded towards the robot's side of safety, so that
/// `sent_ms ≥ now` and `sent_ms + ttl_ms ≤ capture + max_age` hold exactly (in the
/// transmitter's ms, before the modulo): the stamp never claims the frame left earlier than it
/// did (the robot would think the link faster than it is), and the time-to-live never reaches
/// past the command's age limit. [`crate::Drive`]'s guarantee rests on both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Stamp {
    /// The transmitter's clock at the instant the frame is made, rounded up to the ms, modulo
    /// 2¹⁶.
    pub sent_ms: u16,
    /// What is left of the command's `max_age` at `sent_ms`, rounded down to the ms (at most
    /// `u16::MAX`); 0 when less than 1 ms is left: the frame must be a stop.
    pub ttl_ms: u16,
}

impl Stamp {
    /// The stamp of a frame made at `now_ns` (the transmitter's clock, ns, e.g.
    /// `CLOCK_MONOTONIC`) for a command computed from a camera frame captured at `capture_ns`
    /// (the same clock) that must not drive once it is `max_age_ns` old. A capture time after
    /// `now_ns` counts as `now_ns`.
    pub fn new(now_ns: u64, capture_ns: u64, max_age_ns: u64) -> Stamp {
        let sent_ms = now_ns.div_ceil(NS_PER_MS);
        let deadline_ns = capture_ns.min(now_ns).saturating_add(max_age_ns);
        let left_ns = deadline_ns.saturating_sub(sent_ms.saturating_mul(NS_PER_MS));
        Stamp {
            sent_ms: sent_ms as u16,
            ttl_ms: (left_ns / NS_PER_MS).min(u64::from(u16::MAX)) as u16,
        }
    }

    /// The stamp of a stop frame made at `now_ns`: time-to-live 0.
    pub fn stop(now_ns: u64) -> Stamp {
        Stamp {
            sent_ms: now_ns.div_ceil(NS_PER_MS) as u16,
            ttl_ms: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = NS_PER_MS;

    #[test]
    fn whole_ms_are_exact() {
        let s = Stamp::new(130 * MS, 100 * MS, 100 * MS);
        assert_eq!(
            s,
            Stamp {
                sent_ms: 130,
                ttl_ms: 70
            }
        );
    }

    #[test]
    fn the_send_time_rounds_up_and_the_ttl_counts_from_it() {
        // Made at 130.2 ms: stamped 131, and 69 ms are left of the age at 131 (69.0).
        let s = Stamp::new(130 * MS + 200_000, 100 * MS, 100 * MS);
        assert_eq!(
            s,
            Stamp {
                sent_ms: 131,
                ttl_ms: 69
            }
        );
        // Captured at 100.5 ms: 69.5 ms left at 131, rounded down.
        let s = Stamp::new(130 * MS + 200_000, 100 * MS + 500_000, 100 * MS);
        assert_eq!(
            s,
            Stamp {
                sent_ms: 131,
                ttl_ms: 69
            }
        );
    }

    #[test]
    fn less_than_a_ms_left_at_the_stamp_is_ttl_0() {
        // 0.4 ms of age left at 199.6 ms, none at the stamp 200.
        assert_eq!(Stamp::new(199_600_000, 100 * MS, 100 * MS).ttl_ms, 0);
        assert_eq!(Stamp::new(200 * MS, 100 * MS, 100 * MS).ttl_ms, 0);
        assert_eq!(Stamp::new(900 * MS, 100 * MS, 100 * MS).ttl_ms, 0);
        assert_eq!(Stamp::new(199 * MS, 100 * MS, 100 * MS).ttl_ms, 1);
    }

    #[test]
    fn extremes_do_not_overflow() {
        let s = Stamp::new(u64::MAX, u64::MAX, u64::MAX);
        assert_eq!(s.ttl_ms, 0);
        let s = Stamp::new(5 * MS, 9 * MS, 100_000 * MS);
        assert_eq!(
            s,
            Stamp {
                sent_ms: 5,
                ttl_ms: u16::MAX
            }
        );
        assert_eq!(
            Stamp::stop(70_000 * MS + 1).sent_ms,
            (70_001u64 % 65_536) as u16
        );
    }
}
