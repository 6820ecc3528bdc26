//! What the fault runner watches: the state changes the stack itself publishes (control's
//! mode and link masks, each transmitter's link state, each robot's firmware counters in
//! field-sim's telemetry, gaps in vision's frame numbers) and the ground truth that says
//! when every robot drives again on fresh commands. The stack grades nothing about itself:
//! this module only turns its publications into time-stamped signals.

use std::collections::VecDeque;

use runtime::ipc::{Ipc, IpcError, Qos, Subscriber};
use shared_types::services as names;
use shared_types::{
    ControlMode, ControlStatus, Detections, FirmwareCounters, GroundTruth, LinkState, LinkStatus,
    SimTelemetry, MAX_TEAM_SIZE,
};

/// Ground-truth frames remembered to map a command's frame number to its capture time.
const FRAME_MEMORY: usize = 1024;

/// A state change the stack published.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Signal {
    /// Control's mode changed.
    ControlMode(ControlMode),
    /// Control's link-up mask changed.
    LinkMask(u8),
    /// A transmitter's link state changed.
    LinkState {
        /// The robot.
        robot: u8,
        /// Its new state.
        state: LinkState,
    },
    /// A robot's firmware counter went up.
    Firmware {
        /// The robot.
        robot: u8,
        /// Which counter.
        counter: &'static str,
    },
    /// Vision's detections skipped camera frames.
    FrameGap,
    /// The supervisor saw a service die.
    Died(String),
}

/// A signal and when it happened (the publication's own `CLOCK_MONOTONIC` stamp).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stamped {
    /// When.
    pub t_ns: u64,
    /// What.
    pub signal: Signal,
}

/// A counter that survives its publisher's restart (a drop to a lower value is a restart:
/// the new value counts from zero).
#[derive(Debug, Default, Clone, Copy)]
pub struct Accumulated {
    last: Option<u64>,
    /// The total so far.
    pub total: u64,
}

impl Accumulated {
    /// Takes the newest published value.
    pub fn update(&mut self, v: u64) {
        self.total += match self.last {
            Some(l) if v >= l => v - l,
            Some(_) => v,
            None => 0,
        };
        self.last = Some(v);
    }
}

fn counters(f: &FirmwareCounters) -> [(&'static str, u64); 7] {
    [
        ("rejected_corrupt", f.rejected_corrupt),
        ("rejected_foreign", f.rejected_foreign),
        ("rejected_stale", f.rejected_stale),
        ("garbage_bytes", f.garbage_bytes),
        ("watchdog_stops", f.watchdog_stops),
        ("ttl_stops", f.ttl_stops),
        ("sessions", f.sessions as u64),
    ]
}

/// The runner's subscriptions and what it learned from them.
pub struct Observer {
    truth_sub: Subscriber<GroundTruth>,
    control_sub: Subscriber<ControlStatus>,
    link_subs: Vec<(u8, Subscriber<LinkStatus>)>,
    telemetry_sub: Subscriber<SimTelemetry>,
    detections_sub: Subscriber<Detections>,
    frames: VecDeque<(u32, u64)>,
    control: Option<ControlStatus>,
    links: [Option<LinkState>; MAX_TEAM_SIZE],
    telemetry: Option<SimTelemetry>,
    last_detection: Option<u64>,
    /// Signals since the last [`Observer::take_signals`].
    signals: Vec<Stamped>,
    /// Ground truth since the last [`Observer::take_truths`].
    truths: Vec<GroundTruth>,
    /// Telemetry samples (time, stale-drive µs) since the last take.
    stale_drive: Vec<(u64, u64)>,
    /// field-sim's safety violations, across restarts.
    pub safety_violations: Accumulated,
    /// Frames the robots rejected (corrupt, foreign, stale), across restarts.
    pub rejected: Accumulated,
}

impl Observer {
    /// Subscribes on `ipc` to everything the runner watches, for robots `ids`.
    pub fn new(ipc: &Ipc, ids: &[u8]) -> Result<Observer, IpcError> {
        let mut link_subs = Vec::with_capacity(ids.len());
        for &id in ids {
            link_subs.push((id, ipc.subscriber(&names::link_status(id), Qos::STATE)?));
        }
        Ok(Observer {
            truth_sub: ipc.subscriber(names::GROUND_TRUTH, Qos::STREAM)?,
            control_sub: ipc.subscriber(names::CONTROL_STATUS, Qos::STATE)?,
            link_subs,
            telemetry_sub: ipc.subscriber(names::SIM_TELEMETRY, Qos::STATE)?,
            detections_sub: ipc.subscriber(names::DETECTIONS, Qos::STREAM)?,
            frames: VecDeque::with_capacity(FRAME_MEMORY),
            control: None,
            links: [None; MAX_TEAM_SIZE],
            telemetry: None,
            last_detection: None,
            signals: Vec::new(),
            truths: Vec::new(),
            stale_drive: Vec::new(),
            safety_violations: Accumulated::default(),
            rejected: Accumulated::default(),
        })
    }

    fn emit(&mut self, t_ns: u64, signal: Signal) {
        self.signals.push(Stamped { t_ns, signal });
    }

    /// Adds a signal from outside the stack's publications (the supervisor's events).
    pub fn add(&mut self, t_ns: u64, signal: Signal) {
        self.emit(t_ns, signal);
    }

    /// Reads everything published since the last poll.
    pub fn poll(&mut self) {
        while let Ok(Some(t)) = self.truth_sub.next() {
            let no = t.frame_no as u32;
            if self.frames.back().is_some_and(|(last, _)| no < *last) {
                // field-sim restarted: frame numbers start again.
                self.frames.clear();
            }
            if self.frames.len() == FRAME_MEMORY {
                self.frames.pop_front();
            }
            self.frames.push_back((no, t.capture_ns));
            self.truths.push(t);
        }
        while let Ok(Some(c)) = self.control_sub.next() {
            let before = self.control;
            if before.is_none_or(|b| b.mode != c.mode) {
                self.emit(c.t_ns, Signal::ControlMode(ControlMode::from_u8(c.mode)));
            }
            if before.is_none_or(|b| b.link_up_mask != c.link_up_mask) {
                self.emit(c.t_ns, Signal::LinkMask(c.link_up_mask));
            }
            self.control = Some(c);
        }
        for i in 0..self.link_subs.len() {
            let id = self.link_subs[i].0;
            while let Ok(Some(l)) = self.link_subs[i].1.next() {
                let state = LinkState::from_u8(l.state);
                let slot = &mut self.links[id as usize % MAX_TEAM_SIZE];
                if *slot != Some(state) {
                    *slot = Some(state);
                    self.emit(l.t_ns, Signal::LinkState { robot: id, state });
                }
            }
        }
        while let Ok(Some(t)) = self.telemetry_sub.next() {
            if let Some(before) = self.telemetry {
                for id in 0..MAX_TEAM_SIZE {
                    let (old, new) = (counters(&before.firmware[id]), counters(&t.firmware[id]));
                    for ((name, a), (_, b)) in old.iter().zip(new.iter()) {
                        if b > a {
                            self.emit(
                                t.t_ns,
                                Signal::Firmware {
                                    robot: id as u8,
                                    counter: name,
                                },
                            );
                        }
                    }
                }
            }
            self.safety_violations.update(t.safety_violations);
            self.rejected.update(
                t.firmware
                    .iter()
                    .map(|f| f.rejected_corrupt + f.rejected_foreign + f.rejected_stale)
                    .sum(),
            );
            self.stale_drive.push((t.t_ns, t.stale_drive_max_us));
            self.telemetry = Some(t);
        }
        while let Ok(Some(d)) = self.detections_sub.next() {
            let no = d.stamp.frame_no;
            if self.last_detection.is_some_and(|last| no > last + 1) {
                self.emit(d.stamp.publish_ns, Signal::FrameGap);
            }
            self.last_detection = Some(no);
        }
    }

    /// The signals since the last call.
    pub fn take_signals(&mut self) -> Vec<Stamped> {
        std::mem::take(&mut self.signals)
    }

    /// The ground truth since the last call.
    pub fn take_truths(&mut self) -> Vec<GroundTruth> {
        std::mem::take(&mut self.truths)
    }

    /// The (time, stale-drive µs) telemetry samples since the last call.
    pub fn take_stale_drive(&mut self) -> Vec<(u64, u64)> {
        std::mem::take(&mut self.stale_drive)
    }

    /// The capture time of camera frame `frame_no`, if it is recent enough to remember.
    pub fn capture_of(&self, frame_no: u32) -> Option<u64> {
        if frame_no == 0 {
            return None;
        }
        self.frames
            .iter()
            .rev()
            .find(|(no, _)| *no == frame_no)
            .map(|(_, t)| *t)
    }

    /// Whether, in `t`, every robot of `ids` drives on a command computed from a frame
    /// captured at or after `since_ns`.
    pub fn all_fresh_since(&self, t: &GroundTruth, ids: &[u8], since_ns: u64) -> bool {
        ids.iter().all(|&id| {
            self.capture_of(t.ours[id as usize % MAX_TEAM_SIZE].command_frame_no)
                .is_some_and(|c| c >= since_ns)
        })
    }

    /// Whether every link is connected as far as its transmitter says.
    pub fn links_connected(&self, ids: &[u8]) -> bool {
        ids.iter()
            .all(|&id| self.links[id as usize % MAX_TEAM_SIZE] == Some(LinkState::Connected))
    }

    /// Control's newest mode.
    pub fn control_mode(&self) -> Option<ControlMode> {
        self.control.map(|c| ControlMode::from_u8(c.mode))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_accumulated_counter_survives_a_restart() {
        let mut a = Accumulated::default();
        for v in [5, 7, 7, 2, 4] {
            a.update(v);
        }
        // 5 is the base; +2, +0, restart at 2 (+2), +2.
        assert_eq!(a.total, 6);
    }
}
