//! Safety accounting from the world's own state, per physics step: how old is the camera
//! frame that the command driving each of our robots was computed from?
//!
//! One age test, two thresholds:
//! * a **safety violation** is a step in which some robot has a non-zero wheel reference
//!   while its command in force came from a frame captured more than `max_command_age +
//!   watchdog` ago (what the stack promises never to happen);
//! * a **stale drive** is a run of consecutive steps in which one robot has a non-zero wheel
//!   reference while its command came from a frame captured more than `max_command_age`
//!   ago. [`SafetyMonitor::take_stale_drive_max_us`] gives, per telemetry interval, the
//!   longest run that was going on or ended in it, at its full length so far.
//!
//! A command whose frame is unknown (frame 0, or captured so long ago that it left the
//! capture ring: more than [`CAPTURE_RING`] frames, 17 s at 60 Hz) counts as infinitely old.
//! Nothing here allocates after [`SafetyMonitor::new`].

use shared_types::MAX_TEAM_SIZE;

use crate::firmware::WheelRef;

/// Capture times of recent frames, by frame number.
pub const CAPTURE_RING: usize = 1024;

/// The safety accounting of the physics loop.
#[derive(Debug, Clone)]
pub struct SafetyMonitor {
    /// `(frame_no, capture_ns)` by `frame_no % CAPTURE_RING`.
    captures: Box<[(u32, u64)]>,
    stale_age_ns: u64,
    violation_age_ns: u64,
    step_ns: u64,
    /// Length so far of each robot's current stale-drive run (0: none).
    runs_ns: [u64; MAX_TEAM_SIZE],
    /// Longest run going on or ended since the last take.
    interval_max_ns: u64,
    /// Some robot violated in the current step.
    violating: bool,
    violations: u64,
}

impl SafetyMonitor {
    /// Commands older than `stale_age_ns` (max_command_age) drive stale, older than
    /// `violation_age_ns` (max_command_age + watchdog) are violations; one physics step is
    /// `step_ns`.
    pub fn new(stale_age_ns: u64, violation_age_ns: u64, step_ns: u64) -> SafetyMonitor {
        SafetyMonitor {
            captures: vec![(0u32, 0u64); CAPTURE_RING].into_boxed_slice(),
            stale_age_ns,
            violation_age_ns,
            step_ns,
            runs_ns: [0; MAX_TEAM_SIZE],
            interval_max_ns: 0,
            violating: false,
            violations: 0,
        }
    }

    /// Remembers when frame `frame_no` (low 32 bits) was captured.
    pub fn record_capture(&mut self, frame_no: u32, capture_ns: u64) {
        if let Some(slot) = self.captures.get_mut(frame_no as usize % CAPTURE_RING) {
            *slot = (frame_no, capture_ns);
        }
    }

    /// When frame `frame_no` was captured, if it is still known (never for frame 0).
    pub fn capture_ns(&self, frame_no: u32) -> Option<u64> {
        if frame_no == 0 {
            return None;
        }
        match self.captures.get(frame_no as usize % CAPTURE_RING) {
            Some(&(f, captured)) if f == frame_no => Some(captured),
            _ => None,
        }
    }

    /// Judges robot `robot`'s wheels `w` in the current step at `now_ns`. Call once per
    /// robot and step, then [`SafetyMonitor::end_step`].
    pub fn observe(&mut self, robot: usize, w: &WheelRef, now_ns: u64) {
        let driving = w.left_mm_s != 0 || w.right_mm_s != 0;
        // The one age test: unknown frames are infinitely old.
        let age_ns = self
            .capture_ns(w.frame_no)
            .map_or(u64::MAX, |c| now_ns.saturating_sub(c));
        if driving && age_ns > self.violation_age_ns {
            self.violating = true;
        }
        let Some(run) = self.runs_ns.get_mut(robot) else {
            return;
        };
        if driving && age_ns > self.stale_age_ns {
            *run += self.step_ns;
            self.interval_max_ns = self.interval_max_ns.max(*run);
        } else {
            *run = 0;
        }
    }

    /// Ends the current step: counts it as a violation if any robot violated in it.
    pub fn end_step(&mut self) {
        if self.violating {
            self.violations += 1;
        }
        self.violating = false;
    }

    /// Steps with a violation so far.
    pub fn safety_violations(&self) -> u64 {
        self.violations
    }

    /// The longest stale drive, µs, that went on or ended since the last call (its whole
    /// length so far); runs still going on count towards the next interval too.
    pub fn take_stale_drive_max_us(&mut self) -> u64 {
        let out = self.interval_max_ns / 1000;
        self.interval_max_ns = self.runs_ns.iter().copied().max().unwrap_or(0);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    const STEP: u64 = MS;

    fn monitor() -> SafetyMonitor {
        // max_command_age 100 ms, watchdog 60 ms, 1 kHz.
        SafetyMonitor::new(100 * MS, 160 * MS, STEP)
    }

    fn driving(frame_no: u32) -> WheelRef {
        WheelRef {
            left_mm_s: 300,
            right_mm_s: 300,
            frame_no,
            accepted_ns: 1,
            in_force: true,
            ..WheelRef::default()
        }
    }

    fn stopped(frame_no: u32) -> WheelRef {
        WheelRef {
            left_mm_s: 0,
            right_mm_s: 0,
            ..driving(frame_no)
        }
    }

    /// Runs `steps` steps from `t0` with robot 0 at `w`; returns the time after.
    fn run(m: &mut SafetyMonitor, w: WheelRef, t0: u64, steps: u64) -> u64 {
        let mut t = t0;
        for _ in 0..steps {
            m.observe(0, &w, t);
            m.end_step();
            t += STEP;
        }
        t
    }

    #[test]
    fn fresh_commands_are_neither_stale_nor_violations() {
        let mut m = monitor();
        m.record_capture(1, 1000 * MS);
        run(&mut m, driving(1), 1000 * MS, 100);
        assert_eq!(m.safety_violations(), 0);
        assert_eq!(m.take_stale_drive_max_us(), 0);
    }

    #[test]
    fn a_stale_run_is_measured_from_the_first_stale_step() {
        let mut m = monitor();
        m.record_capture(1, 1000 * MS);
        // Ages 0..=100 ms are fresh (101 steps), 101..=149 ms stale (49 steps).
        let t = run(&mut m, driving(1), 1000 * MS, 150);
        assert_eq!(m.take_stale_drive_max_us(), 49_000);
        assert_eq!(m.safety_violations(), 0);
        // Still going on: counted again, at its full length, in the next interval.
        run(&mut m, driving(1), t, 10);
        assert_eq!(m.take_stale_drive_max_us(), 59_000);
    }

    #[test]
    fn a_run_that_ended_in_an_interval_is_reported_once_at_full_length() {
        let mut m = monitor();
        m.record_capture(1, 1000 * MS);
        let t = run(&mut m, driving(1), 1101 * MS, 30);
        assert_eq!(m.take_stale_drive_max_us(), 30_000);
        let t = run(&mut m, driving(1), t, 20);
        let t = run(&mut m, stopped(1), t, 5);
        assert_eq!(m.take_stale_drive_max_us(), 50_000);
        run(&mut m, stopped(1), t, 5);
        assert_eq!(m.take_stale_drive_max_us(), 0, "nothing went on");
    }

    #[test]
    fn the_longest_run_of_any_robot_counts() {
        let mut m = monitor();
        m.record_capture(1, 1000 * MS);
        m.record_capture(2, 1000 * MS);
        let mut t = 1200 * MS;
        for step in 0..40 {
            m.observe(0, &driving(1), t);
            m.observe(3, &if step < 25 { driving(2) } else { stopped(2) }, t);
            m.end_step();
            t += STEP;
        }
        // Robot 0: 40 steps stale; robot 3: 25. The violation threshold (160 ms) is passed
        // from the start: every step violates.
        assert_eq!(m.take_stale_drive_max_us(), 40_000);
        assert_eq!(m.safety_violations(), 40);
    }

    #[test]
    fn zero_wheels_on_an_old_command_are_safe() {
        let mut m = monitor();
        m.record_capture(1, 1000 * MS);
        run(&mut m, stopped(1), 5000 * MS, 100);
        assert_eq!(m.safety_violations(), 0);
        assert_eq!(m.take_stale_drive_max_us(), 0);
    }

    #[test]
    fn unknown_frames_count_as_infinitely_old() {
        let mut m = monitor();
        run(&mut m, driving(0), 10 * MS, 3);
        m.record_capture(7, 10 * MS);
        // Frame 7 + CAPTURE_RING replaced it in the ring.
        m.record_capture(7 + CAPTURE_RING as u32, 11 * MS);
        run(&mut m, driving(7), 12 * MS, 2);
        assert_eq!(m.safety_violations(), 5);
        assert_eq!(m.take_stale_drive_max_us(), 5_000);
        assert_eq!(m.capture_ns(0), None);
        assert_eq!(m.capture_ns(7), None);
        assert_eq!(m.capture_ns(7 + CAPTURE_RING as u32), Some(11 * MS));
    }

    #[test]
    fn violations_count_steps_not_robots() {
        let mut m = monitor();
        m.record_capture(1, 0);
        for r in 0..MAX_TEAM_SIZE {
            m.observe(r, &driving(1), 500 * MS);
        }
        m.end_step();
        assert_eq!(m.safety_violations(), 1);
    }
}
