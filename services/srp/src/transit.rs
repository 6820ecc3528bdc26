//! Transit-time tracking at the robot, for a one-way link whose two clocks are not
//! synchronised.
//!
//! The robot cannot know a frame's absolute transit time, but it can compare transit times:
//! `d = arrival − sent_ms` is the transit time plus an unknown constant (the clock offset).
//! The smallest `d` of the session is the baseline, the fastest the link has been; a frame
//! whose `d` is above it arrived that much later than the link can deliver. That extra delay
//! is taken off the frame's time-to-live ([`Transit::remaining_ttl_ms`]).
//!
//! The baseline falls at once to a faster frame and otherwise rises by 1 ms per second when
//! every frame of that second was later than it, so it follows a clock drift of up to 1000
//! ppm, and a sustained extra delay is absorbed only slowly (150 ms in 150 s). Everything is
//! modulo 2¹⁶ ms; delays differences up to ±32 s are told apart.

/// The baseline window, ms.
const WINDOW_MS: u64 = 1000;

/// Transit-time baseline of one link session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Transit {
    /// Smallest `arrival − sent` (mod 2¹⁶) of the session.
    base: Option<u16>,
    /// Start of the current window, robot ms.
    window_start_ms: u64,
    /// Smallest lateness in the current window.
    window_min: u16,
}

impl Transit {
    /// No baseline yet.
    pub const fn new() -> Self {
        Transit {
            base: None,
            window_start_ms: 0,
            window_min: u16::MAX,
        }
    }

    /// Forgets the baseline: call with [`crate::Acceptor::reset_session`].
    pub fn reset(&mut self) {
        *self = Transit::new();
    }

    /// Records a frame sent at `sent_ms` (transmitter's clock) that arrived at `now_ms`
    /// (the robot's clock); returns how much later than the baseline it arrived, ms.
    pub fn lateness_ms(&mut self, now_ms: u64, sent_ms: u16) -> u16 {
        let d = (now_ms as u16).wrapping_sub(sent_ms);
        let Some(base) = self.base else {
            self.base = Some(d);
            self.window_start_ms = now_ms;
            self.window_min = u16::MAX;
            return 0;
        };
        let late = d.wrapping_sub(base) as i16;
        if late <= 0 {
            self.base = Some(d);
            self.window_min = 0;
            return 0;
        }
        let late = late as u16;
        self.window_min = self.window_min.min(late);
        if now_ms.saturating_sub(self.window_start_ms) >= WINDOW_MS {
            if self.window_min > 0 && self.window_min != u16::MAX {
                self.base = Some(base.wrapping_add(1));
            }
            self.window_start_ms = now_ms;
            self.window_min = u16::MAX;
        }
        late
    }

    /// The time-to-live left of a frame with `ttl_ms` that arrived `late_ms` late: `None`
    /// if it spent all of it in transit.
    pub fn remaining_ttl_ms(ttl_ms: u16, late_ms: u16) -> Option<u16> {
        ttl_ms.checked_sub(late_ms).filter(|t| *t > 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_frame_sets_the_baseline_and_a_faster_one_lowers_it() {
        let mut t = Transit::new();
        // Robot clock 10 000 ms ahead of the transmitter's, 3 ms transit.
        assert_eq!(t.lateness_ms(10_103, 100), 0);
        assert_eq!(t.lateness_ms(10_208, 200), 5, "5 ms slower than the first");
        assert_eq!(t.lateness_ms(10_302, 300), 0, "faster: the new baseline");
        assert_eq!(t.lateness_ms(10_404, 400), 2);
    }

    #[test]
    fn a_latency_spike_shows_as_lateness_and_ends_with_it() {
        let mut t = Transit::new();
        let mut sent = 0u64;
        let mut late = |t: &mut Transit, extra: u64| {
            sent += 10;
            t.lateness_ms(sent + 3 + extra + 50_000, sent as u16)
        };
        for _ in 0..100 {
            assert_eq!(late(&mut t, 0), 0);
        }
        for _ in 0..50 {
            assert_eq!(late(&mut t, 150), 150);
        }
        assert_eq!(late(&mut t, 0), 0);
        assert_eq!(Transit::remaining_ttl_ms(100, 150), None);
        assert_eq!(Transit::remaining_ttl_ms(100, 30), Some(70));
        assert_eq!(Transit::remaining_ttl_ms(100, 100), None);
    }

    #[test]
    fn the_baseline_follows_a_drifting_clock_and_survives_wrap_around() {
        let mut t = Transit::new();
        // The robot's clock runs 500 ppm fast: +1 ms of apparent transit every 2 s, for
        // 300 s, across several 65.5 s wraps of both clocks.
        let mut worst = 0;
        for i in 0..30_000u64 {
            let sent = i * 10;
            let now = sent + 3 + sent / 2000 + 7_000;
            worst = worst.max(t.lateness_ms(now, sent as u16));
        }
        assert!(worst <= 2, "the baseline lags the drift by {worst} ms");
    }

    #[test]
    fn reset_forgets_the_baseline() {
        let mut t = Transit::new();
        t.lateness_ms(1000, 0);
        assert_eq!(t.lateness_ms(2100, 1000), 100);
        t.reset();
        assert_eq!(t.lateness_ms(3200, 2000), 0);
    }
}
