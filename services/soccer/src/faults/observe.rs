//! What the fault runner watches: everything the stack publishes that a verdict may rest on
//! (control's status, each transmitter's link status, field-sim's telemetry and game phase, vision's
//! detections, every service's progress reports) and ground truth, recorded as a stream of
//! time-stamped observations ([`super::grade::Stamped`]) for the pure grader, plus the newest
//! state of each for the runner's own pacing (is the stack in steady play?).

use runtime::ipc::{Ipc, IpcError, Qos, Subscriber};
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{
    ControlMode, ControlStatus, Detections, GameState, GroundTruth, LinkState, LinkStatus,
    Progress, SimTelemetry, TruthCommand, MAX_TEAM_SIZE,
};

use super::grade::{Obs, Stamped};

/// The runner's subscriptions and the newest state they gave.
pub struct Observer {
    truth_sub: Subscriber<GroundTruth>,
    control_sub: Subscriber<ControlStatus>,
    link_subs: Vec<(u8, Subscriber<LinkStatus>)>,
    telemetry_sub: Subscriber<SimTelemetry>,
    game_sub: Subscriber<GameState>,
    detections_sub: Subscriber<Detections>,
    progress_subs: Vec<(String, Subscriber<Progress>)>,
    /// Observations since the last [`Observer::take`].
    stream: Vec<Stamped>,
    control: Option<ControlStatus>,
    links: [Option<LinkState>; MAX_TEAM_SIZE],
    truth: Option<GroundTruth>,
    /// Capture time of each recent frame, for the steady-play test.
    frames: std::collections::VecDeque<(u32, u64)>,
    /// The newest pid that reported, per service (same order as `progress_subs`).
    pub pids: Vec<Option<u32>>,
}

impl Observer {
    /// Subscribes on `ipc` to everything the runner watches, for robots `ids` and the
    /// services `services`.
    pub fn new(ipc: &Ipc, ids: &[u8], services: &[String]) -> Result<Observer, IpcError> {
        let mut link_subs = Vec::with_capacity(ids.len());
        for &id in ids {
            link_subs.push((id, ipc.subscriber(&names::link_status(id), Qos::STATE)?));
        }
        let mut progress_subs = Vec::with_capacity(services.len());
        for s in services {
            progress_subs.push((s.clone(), ipc.subscriber(&names::progress(s), Qos::STATE)?));
        }
        Ok(Observer {
            truth_sub: ipc.subscriber(names::GROUND_TRUTH, Qos::STREAM)?,
            control_sub: ipc.subscriber(names::CONTROL_STATUS, Qos::STATE)?,
            link_subs,
            telemetry_sub: ipc.subscriber(names::SIM_TELEMETRY, Qos::STATE)?,
            game_sub: ipc.subscriber(names::GAME_STATE, Qos::STATE)?,
            detections_sub: ipc.subscriber(names::DETECTIONS, Qos::STREAM)?,
            pids: vec![None; services.len()],
            progress_subs,
            stream: Vec::new(),
            control: None,
            links: [None; MAX_TEAM_SIZE],
            truth: None,
            frames: std::collections::VecDeque::with_capacity(256),
        })
    }

    fn push(&mut self, t_ns: u64, obs: Obs) {
        self.stream.push(Stamped { t_ns, obs });
    }

    /// Adds an observation of the runner's own (a process seen gone, the second
    /// transmitter's attempt).
    pub fn note(&mut self, obs: Obs) {
        self.push(monotonic_ns(), obs);
    }

    /// Reads everything published since the last poll.
    pub fn poll(&mut self) {
        while let Ok(Some(t)) = self.truth_sub.next() {
            let no = t.frame_no as u32;
            if self.frames.back().is_some_and(|(last, _)| no < *last) {
                self.frames.clear();
            }
            if self.frames.len() == 256 {
                self.frames.pop_front();
            }
            self.frames.push_back((no, t.capture_ns));
            self.truth = Some(t);
            self.push(t.capture_ns, Obs::Truth(t));
        }
        while let Ok(Some(c)) = self.control_sub.next() {
            self.control = Some(c);
            self.push(c.t_ns, Obs::Control(c));
        }
        for i in 0..self.link_subs.len() {
            let id = self.link_subs[i].0;
            while let Ok(Some(l)) = self.link_subs[i].1.next() {
                self.links[usize::from(id) % MAX_TEAM_SIZE] = Some(LinkState::from_u8(l.state));
                self.push(l.t_ns, Obs::Link(l));
            }
        }
        while let Ok(Some(t)) = self.telemetry_sub.next() {
            self.push(t.t_ns, Obs::Telemetry(t));
        }
        while let Ok(Some(g)) = self.game_sub.next() {
            self.push(g.t_ns, Obs::Game { phase: g.phase });
        }
        while let Ok(Some(d)) = self.detections_sub.next() {
            self.push(
                d.stamp.publish_ns,
                Obs::Detection {
                    frame_no: d.stamp.frame_no,
                },
            );
        }
        for i in 0..self.progress_subs.len() {
            while let Ok(Some(p)) = self.progress_subs[i].1.next() {
                self.pids[i] = Some(p.pid);
                let service = self.progress_subs[i].0.clone();
                self.push(
                    p.t_ns,
                    Obs::Progress {
                        service,
                        pid: p.pid,
                    },
                );
            }
        }
    }

    /// The observations since the last call, in order of arrival.
    pub fn take(&mut self) -> Vec<Stamped> {
        std::mem::take(&mut self.stream)
    }

    /// Why the stack is not in steady play (`None`: it is): every link connected, control
    /// forwarding strategy and not latched, and every robot of `ids` playing on a command
    /// from a frame of the last 200 ms.
    pub fn not_steady(&self, ids: &[u8]) -> Option<String> {
        if let Some(id) = ids
            .iter()
            .find(|&&id| self.links[usize::from(id) % MAX_TEAM_SIZE] != Some(LinkState::Connected))
        {
            return Some(format!("robot {id}'s link is not connected"));
        }
        let Some(c) = self.control else {
            return Some("no status from control".into());
        };
        if c.estop_latched != 0 {
            return Some("the emergency stop is latched".into());
        }
        let mode = ControlMode::from_u8(c.mode);
        if mode != ControlMode::Strategy {
            return Some(format!("control is in {}", mode.name()));
        }
        let Some(t) = self.truth else {
            return Some("no ground truth".into());
        };
        let since = t.capture_ns.saturating_sub(200_000_000);
        for &id in ids {
            let i = usize::from(id) % MAX_TEAM_SIZE;
            let fresh = self
                .frames
                .iter()
                .rev()
                .find(|(no, _)| *no == t.ours[i].command_frame_no)
                .is_some_and(|(_, c)| *c >= since);
            if !TruthCommand::from_u8(t.command[i]).plays() || !fresh {
                return Some(format!("robot {id} does not play on a fresh command"));
            }
        }
        None
    }
}
