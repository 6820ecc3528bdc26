//! Transit-time tracking at the robot, for a one-way link whose two clocks are not
//! synchronised.
//!
//! The robot cannot know a frame's absolute transit time, but it can compare transit times:
//! `d = arrival − sent_ms` (robot ms minus the transmitter's ms, modulo 2¹⁶) is the transit
//! time plus an unknown constant, the clock offset. The baseline is the smallest `d` seen,
//! the fastest the link has been; a frame whose `d` is above it arrived that much later than
//! the link can deliver ([`Transit::lateness_ms`]). The drive rule ([`crate::Drive`]) takes
//! that lateness off the frame's time-to-live.
//!
//! # The rule
//!
//! * The first frame after power-up sets the baseline.
//! * A frame at or below the baseline lowers it to its own `d`, at once.
//! * The baseline rises by 1 ms once a window of [`WINDOW_MS`] = 4 s of the robot's clock has
//!   passed in which every frame arrived later than it (so it never rises above any of them).
//!   A window starts at the first frame after power-up, at every frame at or below the
//!   baseline, and at the frame that ended the previous window. So it rises by at most 1 ms
//!   per 4 s, [`DRIFT_PPM`] = 250 ppm: it follows the two clocks drifting apart by up to
//!   250 ppm (a little less when frames are sparse, as a window ends only at a frame), and a
//!   sustained extra latency is absorbed at that rate only (100 ms in 400 s).
//! * It is kept for the robot's whole power-on: [`Transit::reset`] belongs to power-up, not to
//!   a new connection. A connection that starts while the link is slow would otherwise take
//!   the slow link as its baseline, and a transmitter that reconnects during a latency spike
//!   would drive on stale commands.
//!
//! Differences are taken modulo 2¹⁶ ms: frames up to 32.767 s later than the baseline are told
//! apart from faster ones.
//!
//! # What a one-way link cannot know
//!
//! A frame carries only the transmitter's clock, so `d` mixes transit and offset. A link that
//! is slow from the first frame on is indistinguishable from a fast link whose clocks differ by
//! that much more: the baseline is only right if the first frame after power-up arrives at the
//! link's floor `F` (its fastest transit). In the same way, a stretch of delayed frames is
//! indistinguishable from the clocks drifting apart: a baseline that follows a drift of ρ must
//! rise into a stretch of delayed frames at ρ, while the true floor may meanwhile fall at ρ
//! (the clocks drifting the other way). After `x` ms of delayed frames the baseline may stand up
//! to `2·ρ·x` above the floor, and a frame's time-to-live is shortened that much too little.
//! With a watchdog `W`, a command therefore stays within `max_command_age + W` of its capture as
//! long as no stretch of delayed frames lasts longer than `(W − F) / (2·ρ)`: 20 s for
//! `W − F` = 10 ms, 1000 s for 500 ms. [`crate::Drive`] states the guarantee in full.
//!
//! The baseline belongs to one transmitter clock. srp-tx stamps frames with the PC's
//! `CLOCK_MONOTONIC`, which a restarted srp-tx shares; a transmitter on another clock (another
//! PC, or the PC rebooted) looks earlier or later by the difference of the offsets: earlier,
//! and it sets a new baseline with its first frame (which must then arrive at the floor, as
//! after power-up); later, and its frames are refused as stale until the robot is power
//! cycled.

/// The length of a baseline window, robot ms: the baseline rises by at most 1 ms per window.
pub const WINDOW_MS: u64 = 4000;
/// The rise rate the window allows, ppm: 1 ms per [`WINDOW_MS`].
pub const DRIFT_PPM: u64 = 1_000_000 / WINDOW_MS;

/// The transit-time baseline of one robot for its power-on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Transit {
    /// Smallest `arrival − sent` (mod 2¹⁶), after the rises.
    base: Option<u16>,
    /// Start of the current window, robot ms: every frame since arrived later than `base`.
    window_start_ms: u64,
}

impl Transit {
    /// No baseline yet.
    pub const fn new() -> Self {
        Transit {
            base: None,
            window_start_ms: 0,
        }
    }

    /// Forgets the baseline: at power-up only (see the module docs for why not per
    /// connection).
    pub fn reset(&mut self) {
        *self = Transit::new();
    }

    /// The baseline, `arrival − sent` modulo 2¹⁶ ms, once a frame arrived.
    pub fn baseline(&self) -> Option<u16> {
        self.base
    }

    /// Records a frame sent at `sent_ms` (the transmitter's clock) that arrived at `now_ms`
    /// (the robot's clock, ms; it may wrap around `u64`); returns how much later than the
    /// baseline it arrived, ms (against the baseline before this frame moved it).
    pub fn lateness_ms(&mut self, now_ms: u64, sent_ms: u16) -> u16 {
        let d = (now_ms as u16).wrapping_sub(sent_ms);
        let late = match self.base {
            None => 0,
            Some(base) => d.wrapping_sub(base) as i16,
        };
        if late <= 0 {
            // The first frame, or one at or below the baseline: the new baseline, and a new
            // window.
            self.base = Some(d);
            self.window_start_ms = now_ms;
            return 0;
        }
        if now_ms.wrapping_sub(self.window_start_ms) >= WINDOW_MS {
            // Every frame of the window, this one included, was at least 1 ms late.
            self.base = self.base.map(|b| b.wrapping_add(1));
            self.window_start_ms = now_ms;
        }
        late as u16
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
        // The robot's clock runs 200 ppm fast: +1 ms of apparent transit every 5 s, for
        // 300 s, across several 65.5 s wraps of both clocks.
        let mut worst = 0;
        for i in 0..30_000u64 {
            let sent = i * 10;
            let now = sent + 3 + sent / 5000 + 7_000;
            worst = worst.max(t.lateness_ms(now, sent as u16));
        }
        assert!(worst <= 2, "the baseline lags the drift by {worst} ms");
    }

    #[test]
    fn a_sustained_extra_delay_is_absorbed_at_1_ms_per_4_s() {
        // Mutation: WINDOW_MS = 1000 (the v2 allowance) absorbs 4 ms per 4 s and fails.
        let mut t = Transit::new();
        assert_eq!(t.lateness_ms(1_000, 0), 0);
        // From now on every frame is 100 ms later than the first, for 40 s, one per 10 ms:
        // windows end at 4 s, 8 s, …, 39.9 s, ten rises of 1 ms.
        let mut last = 0;
        for i in 1..=4_000u64 {
            let sent = i * 10;
            last = t.lateness_ms(1_000 + sent + 100, sent as u16);
        }
        assert_eq!(last, 100 - 10);
    }

    #[test]
    fn the_robot_clock_may_wrap_around_u64() {
        let mut t = Transit::new();
        let start = u64::MAX - 2_000;
        assert_eq!(t.lateness_ms(start.wrapping_add(3), 0), 0);
        // Every later frame 50 ms late; the window that began before the wrap ends 4 s later,
        // after it.
        for sent in (10..=3_950u64).step_by(10) {
            let now = start.wrapping_add(sent + 3 + 50);
            assert_eq!(t.lateness_ms(now, sent as u16), 50, "sent {sent}");
        }
        assert_eq!(t.lateness_ms(start.wrapping_add(4_013), 3_960), 49);
    }

    #[test]
    fn reset_forgets_the_baseline() {
        let mut t = Transit::new();
        t.lateness_ms(1000, 0);
        assert_eq!(t.lateness_ms(2100, 1000), 100);
        t.reset();
        assert_eq!(t.lateness_ms(3200, 2000), 0);
        assert_eq!(t.baseline(), Some(1200));
    }
}
