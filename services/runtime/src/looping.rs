//! Loop drivers. A [`Periodic`] loop sleeps to absolute deadlines on `CLOCK_MONOTONIC`
//! (`clock_nanosleep` with `TIMER_ABSTIME`), so its period does not drift; when it wakes
//! more than a whole period late it counts an overrun and skips the missed ticks instead of
//! catching up in a burst.

use shared_types::time::monotonic_ns;

pub use shared_types::reports::LoopStats;

/// A fixed-period loop.
#[derive(Debug)]
pub struct Periodic {
    period_ns: u64,
    next_ns: u64,
    stats: LoopStats,
}

/// Sleeps until the absolute `CLOCK_MONOTONIC` time `t_ns`.
pub fn sleep_until(t_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (t_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: valid timespec; EINTR simply returns early, which callers tolerate.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        );
    }
}

impl Periodic {
    /// A loop of `period_ns` whose first tick is one period from now.
    pub fn new(period_ns: u64) -> Periodic {
        let period_ns = period_ns.max(1);
        Periodic {
            period_ns,
            next_ns: monotonic_ns() + period_ns,
            stats: LoopStats::default(),
        }
    }

    /// A loop whose ticks fall on `phase_ns + k * period_ns`, so several processes can share
    /// one schedule (the SRP slots).
    pub fn with_phase(period_ns: u64, phase_ns: u64) -> Periodic {
        let period_ns = period_ns.max(1);
        let now = monotonic_ns();
        let phase = phase_ns % period_ns;
        let base = now - now % period_ns + phase;
        let next_ns = if base > now { base } else { base + period_ns };
        Periodic {
            period_ns,
            next_ns,
            stats: LoopStats::default(),
        }
    }

    /// The period.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The deadline of the next tick.
    pub fn next_deadline_ns(&self) -> u64 {
        self.next_ns
    }

    /// Sleeps until the next tick and returns its scheduled time and the wake-up lateness.
    pub fn wait(&mut self) -> (u64, u64) {
        sleep_until(self.next_ns);
        let scheduled = self.next_ns;
        let lateness = monotonic_ns().saturating_sub(scheduled);
        self.advance(lateness);
        (scheduled, lateness)
    }

    /// The tick due at `now_ns`, if one is (its scheduled time and lateness), for a loop that
    /// sleeps on something else (an input's event) until [`Periodic::next_deadline_ns`].
    /// Counts it as [`Periodic::wait`] does: an overrun when a whole period late, the missed
    /// ticks skipped.
    pub fn due(&mut self, now_ns: u64) -> Option<(u64, u64)> {
        if now_ns < self.next_ns {
            return None;
        }
        let scheduled = self.next_ns;
        let lateness = now_ns - scheduled;
        self.advance(lateness);
        Some((scheduled, lateness))
    }

    /// Counts a tick woken `lateness` after its time and moves to the next one.
    fn advance(&mut self, lateness: u64) {
        self.stats.iterations += 1;
        self.stats.max_lateness_ns = self.stats.max_lateness_ns.max(lateness);
        if lateness >= self.period_ns {
            let missed = lateness / self.period_ns;
            self.stats.overruns += 1;
            self.stats.skipped_ticks += missed;
            self.next_ns += (missed + 1) * self.period_ns;
        } else {
            self.next_ns += self.period_ns;
        }
    }

    /// A loop whose first tick is at `first_ns` (for a mock clock).
    pub fn starting_at(period_ns: u64, first_ns: u64) -> Periodic {
        Periodic {
            period_ns: period_ns.max(1),
            next_ns: first_ns,
            stats: LoopStats::default(),
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> LoopStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_advance_by_whole_periods() {
        let mut p = Periodic::new(1_000_000);
        let (a, _) = p.wait();
        let (b, _) = p.wait();
        assert_eq!((b - a) % 1_000_000, 0);
        assert!(b > a);
        assert_eq!(p.stats().iterations, 2);
    }

    #[test]
    fn a_late_loop_counts_an_overrun_and_skips_instead_of_catching_up() {
        let mut p = Periodic::new(1_000_000);
        p.wait();
        std::thread::sleep(std::time::Duration::from_millis(5));
        let (scheduled, lateness) = p.wait();
        let s = p.stats();
        // However loaded the machine, the second tick woke at least 5 ms late.
        assert!(lateness >= 4_000_000, "{lateness}");
        assert!(s.overruns >= 1);
        assert!(s.skipped_ticks >= 4);
        // The next deadline lies beyond the late wake-up: no burst of catch-up ticks.
        assert!(p.next_deadline_ns() > scheduled + lateness);
    }

    #[test]
    fn phased_loops_share_a_grid() {
        let p = Periodic::with_phase(10_000_000, 2_000_000);
        assert_eq!(p.next_deadline_ns() % 10_000_000, 2_000_000);
    }
}
