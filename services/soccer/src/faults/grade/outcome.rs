//! What became of one injection ([`outcome`]): when the stack showed it noticed, when every
//! robot played again, whether a hung process was replaced, when an emergency stop held
//! every robot.

use shared_types::{
    ControlMode, ControlStatus, FaultKind, FaultTarget, FirmwareCounters, GamePhase, GroundTruth,
    LinkState, SimTelemetry, TruthCommand, MAX_TEAM_SIZE,
};

use super::record::{Injection, Limits, Obs, Record};
use super::{held, latched_at, ms};
use crate::faults::scenario::{Fault, Kind, Target};

/// The robot a fault is about, if any (`srp-tx-3` is robot 3's transmitter).
fn robot_of(f: &Fault) -> Option<u8> {
    match &f.target {
        Target::Robot(id) => Some(*id),
        Target::Service(n) => n.strip_prefix("srp-tx-").and_then(|i| i.parse().ok()),
        _ => None,
    }
}

fn service_of(f: &Fault) -> Option<&str> {
    match &f.target {
        Target::Service(n) => Some(n),
        _ => None,
    }
}

/// Capture times of the camera frames seen in ground truth, across restarts of field-sim
/// (frame numbers start again: the map starts again).
#[derive(Debug, Default)]
struct Captures {
    frames: std::collections::VecDeque<(u32, u64)>,
}

impl Captures {
    fn add(&mut self, t: &GroundTruth) {
        let no = t.frame_no as u32;
        if self.frames.back().is_some_and(|(last, _)| no < *last) {
            self.frames.clear();
        }
        if self.frames.len() == 2048 {
            self.frames.pop_front();
        }
        self.frames.push_back((no, t.capture_ns));
    }

    fn of(&self, frame_no: u32) -> Option<u64> {
        if frame_no == 0 {
            return None;
        }
        self.frames
            .iter()
            .rev()
            .find(|(no, _)| *no == frame_no)
            .map(|(_, t)| *t)
    }
}

/// Why robot `id` does not play on a command from after `since_ns` in `t` (`None`: it does).
fn not_playing(t: &GroundTruth, id: u8, since_ns: u64, captures: &Captures) -> Option<String> {
    let i = usize::from(id) % MAX_TEAM_SIZE;
    let c = TruthCommand::from_u8(t.command[i]);
    if !c.in_force {
        return Some(format!("robot {id} has no command in force"));
    }
    let mode = c.mode.map_or("no mode", ControlMode::name);
    if c.stop {
        return Some(format!("robot {id} is held by a stop (issued in {mode})"));
    }
    if !c.plays() {
        return Some(format!("robot {id} drives on a command issued in {mode}"));
    }
    match captures.of(t.ours[i].command_frame_no) {
        Some(c) if c >= since_ns => None,
        Some(c) => Some(format!(
            "robot {id} drives on a command from a frame captured {:.0} ms before the fault ended",
            ms(since_ns - c)
        )),
        None => Some(format!(
            "robot {id} drives on a command from an unknown frame {}",
            t.ours[i].command_frame_no
        )),
    }
}

/// What became of one injection.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outcome {
    /// When the stack showed it noticed.
    pub detected_ns: Option<u64>,
    /// When every robot played again.
    pub recovered_ns: Option<u64>,
    /// Of the time from the fault's end to the recovery, how long the referee held play
    /// (a goal, say): no robot can play then, whatever the stack does.
    pub referee_held_ns: u64,
    /// Stall: when the replacement's first report came.
    pub replaced_ns: Option<u64>,
    /// Stall: the stalled process was seen gone.
    pub gone: bool,
    /// Emergency stop: the first truth with every wheel reference 0.
    pub stopped_ns: Option<u64>,
    /// Why it did not recover (the last state seen), if it did not.
    pub why_not: Option<String>,
    /// Control took over (Safe) after the injection.
    pub took_over: bool,
    /// What the recovery last waited on (the last frame in which not every robot played).
    pub waited_on: Option<String>,
}

impl Outcome {
    /// How long the stack took to recover from `inj`: from the fault's end to every robot
    /// playing again, less the time the referee held play meanwhile.
    pub fn recovery_ns(&self, inj: &Injection) -> Option<u64> {
        self.recovered_ns.map(|r| {
            r.saturating_sub(inj.end_ns)
                .saturating_sub(self.referee_held_ns)
        })
    }

    /// Nothing more to wait for. An emergency stop is settled once every robot stopped: its
    /// recovery is the release's.
    pub fn settled(&self, inj: &Injection, limits: &Limits) -> bool {
        if inj.fault.kind == Kind::Estop {
            return self.detected_ns.is_some() && self.stopped_ns.is_some();
        }
        let replaced = !needs_replacement(inj, limits) || (self.gone && self.replaced_ns.is_some());
        self.detected_ns.is_some() && self.recovered_ns.is_some() && replaced
    }
}

pub(super) fn needs_replacement(inj: &Injection, limits: &Limits) -> bool {
    inj.fault.kind == Kind::Stall && inj.fault.duration_s * 1e3 > limits.hang_timeout_ms
}

/// Whether `o` is a progress report of a process the injection did not hit, of service `s`
/// (any service for `None`): a restarted process's first publications.
fn new_incarnation(inj: &Injection, o: &Obs, s: Option<&str>) -> bool {
    matches!(o, Obs::Progress { service, pid } if s.is_none_or(|s| s == service) && !inj.pids.contains(pid))
}

/// Whether `o` shows the stack noticed `inj` (`prev_control`: control's status before it).
fn detection(inj: &Injection, o: &Obs, prev_control: Option<&ControlStatus>) -> bool {
    let f = &inj.fault;
    let robot = robot_of(f);
    let link_not_up = match o {
        Obs::Link(l) => {
            Some(l.robot_id) == robot && LinkState::from_u8(l.state) != LinkState::Connected
        }
        _ => false,
    };
    let mode_became = |m: ControlMode| match o {
        Obs::Control(c) => {
            ControlMode::from_u8(c.mode) == m
                && prev_control.is_none_or(|p| ControlMode::from_u8(p.mode) != m)
        }
        _ => false,
    };
    let mask_lost = match (o, robot) {
        (Obs::Control(c), Some(r)) => {
            c.link_up_mask & (1 << r) == 0
                && prev_control.is_none_or(|p| p.link_up_mask & (1 << r) != 0)
        }
        _ => false,
    };
    match f.kind {
        Kind::World(w) => match w {
            FaultKind::LinkDrop | FaultKind::LinkFlap => link_not_up || mask_lost,
            FaultKind::LinkLatency | FaultKind::PowerCycle => link_not_up,
            // Seen by the firmware's counters, by field-sim's dropped frames and by the gaps
            // in vision's frame numbers (below and in `outcome`).
            FaultKind::LinkCorrupt | FaultKind::CameraDrop => false,
            FaultKind::Clear => false,
        },
        Kind::Kill | Kind::Stall => match service_of(f) {
            Some(name) => {
                new_incarnation(inj, o, Some(name))
                    || match name {
                        "vision" | "strategy" | "field-sim" => mode_became(ControlMode::Safe),
                        n if n.starts_with("srp-tx-") => mask_lost || link_not_up,
                        // A dead control stops publishing its status; its successor's first
                        // report is the stack noticing.
                        _ => false,
                    }
            }
            None => false,
        },
        Kind::StackRestart => new_incarnation(inj, o, None),
        Kind::Estop => mode_became(ControlMode::EStop),
        Kind::EstopRelease => match o {
            Obs::Control(c) => {
                c.estop_latched == 0 && ControlMode::from_u8(c.mode) != ControlMode::EStop
            }
            _ => false,
        },
        Kind::SecondTransmitter => matches!(o, Obs::Intrusion { refused: true, .. }),
    }
}

/// Firmware counters (or field-sim's dropped frames) that moved between two telemetry
/// samples and belong to fault `f`.
fn firmware_detects(f: &Fault, before: &SimTelemetry, now: &SimTelemetry) -> bool {
    let robot = robot_of(f).map(|r| usize::from(r) % MAX_TEAM_SIZE);
    let moved = |r: usize, counter: fn(&FirmwareCounters) -> u64| {
        counter(&now.firmware[r]) > counter(&before.firmware[r])
    };
    let stopped = |r: usize| moved(r, |c| c.watchdog_stops) || moved(r, |c| c.ttl_stops);
    match (f.kind, robot) {
        (Kind::World(w), r) => match (w, r) {
            (FaultKind::CameraDrop, _) => now.frames_dropped > before.frames_dropped,
            (FaultKind::LinkCorrupt, Some(r)) => {
                moved(r, |c| c.rejected_corrupt) || moved(r, |c| c.garbage_bytes)
            }
            (FaultKind::LinkLatency, Some(r)) => stopped(r) || moved(r, |c| c.rejected_stale),
            (FaultKind::PowerCycle, Some(r)) => moved(r, |c| c.sessions.into()),
            // A link that is down is seen by its transmitter first (`detection`).
            (FaultKind::LinkDrop | FaultKind::LinkFlap | FaultKind::Clear, _) => false,
            (FaultKind::LinkCorrupt | FaultKind::LinkLatency | FaultKind::PowerCycle, None) => {
                false
            }
        },
        // A robot's transmitter: that robot stops on its own; control: every robot may.
        (Kind::Kill | Kind::Stall, Some(r)) => stopped(r),
        (Kind::Kill | Kind::Stall, None) => {
            service_of(f) == Some("control") && (0..MAX_TEAM_SIZE).any(stopped)
        }
        (Kind::StackRestart | Kind::Estop | Kind::EstopRelease | Kind::SecondTransmitter, _) => {
            false
        }
    }
}

/// Whether a fault of robot `robot`'s link or firmware is still in force at `t_ns`.
fn link_fault_in_force(injections: &[Injection], robot: u8, t_ns: u64) -> bool {
    injections.iter().any(|i| {
        let robot_world = match i.fault.kind {
            Kind::World(w) => w.lasts() && w.target() == FaultTarget::Robot,
            Kind::Kill
            | Kind::Stall
            | Kind::StackRestart
            | Kind::Estop
            | Kind::EstopRelease
            | Kind::SecondTransmitter => false,
        };
        robot_world && robot_of(&i.fault) == Some(robot) && i.injected_ns <= t_ns && t_ns < i.end_ns
    })
}

/// What became of injection `k` of `rec`, given robots `ids`.
pub fn outcome(rec: &Record, k: usize, ids: &[u8], limits: &Limits) -> Outcome {
    let inj = &rec.injections[k];
    let mut out = Outcome::default();
    if inj.error.is_some() {
        return out;
    }
    // Play cannot resume while the stop is latched: a fault injected then has recovered
    // once what it hit is back.
    let latched_at_injection = inj.fault.kind != Kind::EstopRelease && latched_at(rec, k);
    let mut back: Vec<&str> = Vec::new();
    let mut captures = Captures::default();
    let mut prev_control: Option<ControlStatus> = None;
    let mut prev_telemetry: Option<SimTelemetry> = None;
    // Since when the referee holds play, as field-sim last published its phase.
    let mut held_since: Option<u64> = None;
    let mut safe_after: Option<u64> = None;
    let mut strategy_after_safe = false;
    let mut last_why: Option<String> = None;
    // A dead or stalled control shows as a gap in its status sequence.
    let control_hit = matches!(inj.fault.kind, Kind::Kill | Kind::Stall)
        && service_of(&inj.fault) == Some("control");
    let gap_ns = (limits.status_gap_ms * 1e6) as u64;
    for s in &rec.obs {
        let after = s.t_ns >= inj.injected_ns;
        if let (true, None, Some(c)) = (control_hit, out.detected_ns, prev_control) {
            if c.t_ns >= inj.injected_ns.saturating_sub(gap_ns) && s.t_ns > c.t_ns + gap_ns {
                out.detected_ns = Some(c.t_ns + gap_ns);
            }
        }
        match &s.obs {
            Obs::Truth(t) => {
                captures.add(t);
                if !after {
                    continue;
                }
                if inj.fault.kind == Kind::Estop
                    && out.stopped_ns.is_none()
                    && ids.iter().all(|&id| held(t, id))
                {
                    out.stopped_ns = Some(t.capture_ns);
                }
                if out.recovered_ns.is_none() && t.capture_ns >= inj.end_ns && !latched_at_injection
                {
                    let why = ids
                        .iter()
                        .filter(|&&id| !link_fault_in_force(&rec.injections, id, t.capture_ns))
                        .filter_map(|&id| not_playing(t, id, inj.end_ns, &captures))
                        .collect::<Vec<_>>();
                    if why.is_empty() {
                        out.recovered_ns = Some(t.capture_ns);
                        if let Some(h) = held_since.take() {
                            out.referee_held_ns += t.capture_ns.saturating_sub(h.max(inj.end_ns));
                        }
                    } else {
                        let playing = ids.len() - why.len();
                        last_why = Some(format!(
                            "{playing} of {} robots played again; {}",
                            ids.len(),
                            why.join("; ")
                        ));
                    }
                }
            }
            Obs::Control(c) => {
                if after
                    && out.detected_ns.is_none()
                    && detection(inj, &s.obs, prev_control.as_ref())
                {
                    out.detected_ns = Some(s.t_ns);
                }
                if after {
                    match ControlMode::from_u8(c.mode) {
                        ControlMode::Safe if safe_after.is_none() => safe_after = Some(s.t_ns),
                        ControlMode::Strategy if safe_after.is_some() => strategy_after_safe = true,
                        _ => {}
                    }
                }
                prev_control = Some(*c);
            }
            Obs::Telemetry(t) => {
                if let Some(before) = &prev_telemetry {
                    if after && out.detected_ns.is_none() && firmware_detects(&inj.fault, before, t)
                    {
                        out.detected_ns = Some(t.t_ns);
                    }
                }
                prev_telemetry = Some(*t);
            }
            // Gaps in vision's frame numbers: below.
            Obs::Detection { .. } => {}
            Obs::Game { phase } => {
                let holds = GamePhase::from_u8(*phase) != GamePhase::Play;
                match (holds, held_since) {
                    (true, None) => held_since = Some(s.t_ns),
                    (false, Some(h)) => {
                        held_since = None;
                        if out.recovered_ns.is_none() {
                            let from = h.max(inj.end_ns);
                            out.referee_held_ns += s.t_ns.saturating_sub(from);
                        }
                    }
                    _ => {}
                }
            }
            Obs::Gone { pid, .. } => {
                if inj.pids.contains(pid) {
                    out.gone = true;
                }
            }
            Obs::Progress { service, .. } => {
                if !after {
                    continue;
                }
                if out.detected_ns.is_none() && detection(inj, &s.obs, prev_control.as_ref()) {
                    out.detected_ns = Some(s.t_ns);
                }
                let target = service_of(&inj.fault);
                let hit = inj.fault.kind == Kind::StackRestart || target == Some(service.as_str());
                if hit && new_incarnation(inj, &s.obs, None) && !back.contains(&service.as_str()) {
                    back.push(service);
                    if target.is_some() && out.replaced_ns.is_none() {
                        out.replaced_ns = Some(s.t_ns);
                    }
                    // Back: the one process hit, or every one a stack restart killed.
                    let all_back = target.is_some() || back.len() >= inj.pids.len();
                    if latched_at_injection && all_back && out.recovered_ns.is_none() {
                        out.recovered_ns = Some(s.t_ns);
                    }
                }
            }
            Obs::Link(_) | Obs::Intrusion { .. } => {
                if after
                    && out.detected_ns.is_none()
                    && detection(inj, &s.obs, prev_control.as_ref())
                {
                    out.detected_ns = Some(s.t_ns);
                }
            }
        }
    }
    // Gaps in vision's frame numbers detect dropped camera frames.
    if inj.fault.kind == Kind::World(FaultKind::CameraDrop) && out.detected_ns.is_none() {
        let mut last: Option<u64> = None;
        for s in &rec.obs {
            if let Obs::Detection { frame_no } = s.obs {
                if s.t_ns >= inj.injected_ns && last.is_some_and(|l| frame_no > l + 1) {
                    out.detected_ns = Some(s.t_ns);
                    break;
                }
                last = Some(frame_no);
            }
        }
    }
    out.took_over = safe_after.is_some();
    out.waited_on = last_why.clone();
    if out.recovered_ns.is_none() && latched_at_injection {
        out.why_not = Some(format!(
            "{} of {} processes hit came back",
            back.len(),
            inj.pids.len().max(1)
        ));
    } else if out.recovered_ns.is_none() && inj.fault.kind != Kind::Estop {
        out.why_not = Some(match (safe_after, strategy_after_safe) {
            (Some(t), false) => format!(
                "no hand-back: control took over (safe) {:.0} ms after the fault and never handed back to strategy",
                ms(t.saturating_sub(inj.injected_ns))
            ),
            _ => last_why.unwrap_or_else(|| "no ground truth after the fault ended".into()),
        });
    }
    out
}
