//! The verdict of a fault scenario, as a pure function of what was recorded: the runner's
//! injections (what it did and when) and the stream of the stack's own publications and of
//! ground truth ([`Obs`]). Nothing the runner did counts as the stack's reaction: a kill is
//! detected by what the stack publishes afterwards (a restarted process's first progress
//! report, control's mode, a link state), never by the runner's `waitpid`.
//!
//! For every injection:
//!
//! * **detected**: the first publication after the injection that belongs to the fault
//!   ([`detection`]);
//! * **recovered**: the first ground-truth frame after the fault ended in which every robot
//!   whose link is not under a fault still in force *plays*: it drives on a command in force
//!   that is not a stop, that control issued in Strategy mode, and that was computed from a
//!   camera frame captured after the fault ended ([`shared_types::TruthCommand::plays`]; its
//!   wheel speeds may be 0). A robot held stopped, or driving on an older command, has not
//!   recovered. When control took over (Safe) after the fault and never handed back to
//!   Strategy, the reason says "no hand-back";
//! * **replaced** (a stall longer than the hang timeout): the stalled process is gone and a
//!   new one reported progress, within the hang timeout, the back-off and a start-up
//!   allowance;
//! * for an emergency stop: every wheel reference 0 within one SRP cycle and one camera frame,
//!   and none non-zero, nor any robot playing, until the release took effect, whatever was
//!   killed or restarted in between; faults injected while the stop is latched count as
//!   recovered once their process is back (play can only resume after the release);
//! * for a second transmitter on a robot's link: its connection was refused and the robot
//!   was never driven by it.
//!
//! The scenario also fails on a safety violation, on a stale drive longer than the limit, on
//! a scenario that began before the stack was in steady play, and on a prefix left latched.

use serde::{Deserialize, Serialize};
use shared_types::{
    ControlMode, ControlStatus, FirmwareCounters, GroundTruth, LinkState, LinkStatus, SimTelemetry,
    TruthCommand, MAX_TEAM_SIZE,
};

use super::scenario::{Fault, Kind, Scenario, Target};

/// Something the stack published (or ground truth), as the runner received it.
#[derive(Debug, Clone, PartialEq)]
pub enum Obs {
    /// Ground truth of one camera frame (time: its capture).
    Truth(GroundTruth),
    /// Control's status.
    Control(ControlStatus),
    /// A transmitter's link status.
    Link(LinkStatus),
    /// field-sim's telemetry.
    Telemetry(SimTelemetry),
    /// Vision's detections of camera frame `frame_no`.
    Detection {
        /// The camera frame.
        frame_no: u64,
    },
    /// A progress report of service `service` from process `pid`.
    Progress {
        /// The service.
        service: String,
        /// The reporting process.
        pid: u32,
    },
    /// The process `pid` of `service` no longer exists (seen in /proc).
    Gone {
        /// The service.
        service: String,
        /// The process.
        pid: u32,
    },
    /// The second transmitter's attempt on robot `robot`'s link: was it refused?
    Intrusion {
        /// The robot.
        robot: u8,
        /// The robot's radio refused the connection.
        refused: bool,
        /// Camera frame number its frames carried (to recognise them in ground truth).
        frame_no: u32,
    },
}

/// An observation and its time (`CLOCK_MONOTONIC`: the publication's own stamp where it has
/// one, else when the runner received it).
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped {
    /// When.
    pub t_ns: u64,
    /// What.
    pub obs: Obs,
}

/// One fault the runner injected.
#[derive(Debug, Clone, PartialEq)]
pub struct Injection {
    /// The fault.
    pub fault: Fault,
    /// When it took effect.
    pub injected_ns: u64,
    /// When it ended (link back, SIGCONT or the stalled process gone, stack started again;
    /// the release for an emergency stop).
    pub end_ns: u64,
    /// The processes it hit (kill, stall: one; stack-restart: every service's).
    pub pids: Vec<u32>,
    /// Why it could not be injected.
    pub error: Option<String>,
}

/// Everything recorded for one scenario.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Record {
    /// Why the stack was not in steady play when the scenario was to begin (`None`: it was).
    pub not_steady: Option<String>,
    /// The injections, in order.
    pub injections: Vec<Injection>,
    /// What the stack published during the scenario, in order of arrival.
    pub obs: Vec<Stamped>,
    /// The prefix was still latched after the scenario.
    pub left_latched: bool,
}

/// The limits a scenario is judged by (from the stack's config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Longest stale drive allowed: `srp.watchdog_ms` + one physics step.
    pub stale_drive_ms: f64,
    /// Every robot stopped this soon after an emergency stop: one SRP cycle + one frame.
    pub estop_stop_ms: f64,
    /// A stall longer than this is replaced (`supervision.hang_timeout_ms`).
    pub hang_timeout_ms: f64,
    /// Control publishes its status every tick: silence this long is a gap in its sequence
    /// (four ticks).
    pub status_gap_ms: f64,
    /// A hung process is replaced within this of the stall: hang timeout, the longest
    /// back-off, and a start-up allowance for the new process's first report.
    pub replace_ms: f64,
}

/// p50 and max of some times, ms.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Median (the lower one of an even count).
    pub p50: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

impl Spread {
    fn of(mut v: Vec<f64>) -> Spread {
        if v.is_empty() {
            return Spread::default();
        }
        v.sort_by(f64::total_cmp);
        Spread {
            p50: Some(round1(v[(v.len() - 1) / 2])),
            max: v.last().map(|x| round1(*x)),
        }
    }
}

fn round1(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

fn ms(ns: u64) -> f64 {
    ns as f64 * 1e-6
}

/// The verdict of one scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// The scenario.
    pub name: String,
    /// One line about it.
    pub about: String,
    /// The first fault's kind.
    pub fault: String,
    /// The first fault's target.
    pub target: String,
    /// Faults injected.
    pub injected: usize,
    /// Of them, detected.
    pub detected: usize,
    /// Of them, recovered.
    pub recovered: usize,
    /// Injection → detection.
    pub detect_ms: Spread,
    /// End of the fault → recovery.
    pub recover_ms: Spread,
    /// Stall → the replacement's first report (stalls longer than the hang timeout).
    pub replace_ms: Spread,
    /// Emergency stop → every wheel reference 0.
    pub estop_stop_ms: Spread,
    /// Frames the robots rejected (bad CRC, foreign, not newer) during the scenario.
    pub commands_lost: u64,
    /// Longest stale drive, field-sim's own accounting.
    pub stale_drive_ms_max: f64,
    /// Physics steps with a safety violation.
    pub safety_violations: u64,
    /// Control took over (entered Safe) after one of the scenario's faults.
    pub control_took_over: bool,
    /// What the slowest recovery last waited on (why, in the last frame before it, not
    /// every robot played).
    pub slowest_recovery_waited_on: Option<String>,
    /// Filled in by the runner once the whole run's logs are checked.
    pub data_lost: bool,
    /// Every check passed.
    pub passed: bool,
    /// What failed, one line each.
    pub why_failed: Vec<String>,
}

/// A counter across its publisher's restarts (a drop means it counts from 0 again).
#[derive(Debug, Default, Clone, Copy)]
struct Accumulated {
    last: Option<u64>,
    total: u64,
}

impl Accumulated {
    fn update(&mut self, v: u64) {
        self.total += match self.last {
            Some(l) if v >= l => v - l,
            Some(_) => v,
            None => 0,
        };
        self.last = Some(v);
    }
}

fn rejected(f: &FirmwareCounters) -> u64 {
    f.rejected_corrupt + f.rejected_foreign + f.rejected_stale
}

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
    let mode = c.mode.map_or("no mode", ControlMode::as_str);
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

fn needs_replacement(inj: &Injection, limits: &Limits) -> bool {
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
    match (f.kind, service_of(f)) {
        (Kind::Kill | Kind::Stall, Some(name)) => {
            new_incarnation(inj, o, Some(name))
                || match name {
                    "vision" | "strategy" | "field-sim" => mode_became(ControlMode::Safe),
                    n if n.starts_with("srp-tx-") => mask_lost || link_not_up,
                    // A dead control stops publishing its status; its successor's first
                    // report is the stack noticing.
                    _ => false,
                }
        }
        (Kind::StackRestart, _) => new_incarnation(inj, o, None),
        (Kind::LinkDrop | Kind::LinkFlap, _) => link_not_up || mask_lost,
        (Kind::LinkCorrupt, _) => false,
        (Kind::LinkLatency, _) => link_not_up,
        (Kind::PowerCycle, _) => link_not_up,
        (Kind::CameraDrop, _) => false,
        (Kind::Estop, _) => mode_became(ControlMode::EStop),
        (Kind::EstopRelease, _) => match o {
            Obs::Control(c) => {
                c.estop_latched == 0 && ControlMode::from_u8(c.mode) != ControlMode::EStop
            }
            _ => false,
        },
        (Kind::SecondTransmitter, _) => matches!(o, Obs::Intrusion { refused: true, .. }),
        (Kind::Kill | Kind::Stall, None) => false,
    }
}

/// Firmware counters that moved between two telemetry samples, for the robot of `f`.
fn firmware_detects(f: &Fault, before: &SimTelemetry, now: &SimTelemetry) -> bool {
    let Some(r) = robot_of(f).map(|r| usize::from(r) % MAX_TEAM_SIZE) else {
        return match f.kind {
            Kind::CameraDrop => now.frames_dropped > before.frames_dropped,
            Kind::Kill | Kind::Stall if service_of(f) == Some("control") => {
                (0..MAX_TEAM_SIZE).any(|i| {
                    let (a, b) = (&before.firmware[i], &now.firmware[i]);
                    b.watchdog_stops > a.watchdog_stops || b.ttl_stops > a.ttl_stops
                })
            }
            _ => false,
        };
    };
    let (a, b) = (&before.firmware[r], &now.firmware[r]);
    match f.kind {
        Kind::LinkCorrupt => {
            b.rejected_corrupt > a.rejected_corrupt || b.garbage_bytes > a.garbage_bytes
        }
        Kind::LinkLatency => {
            b.ttl_stops > a.ttl_stops
                || b.watchdog_stops > a.watchdog_stops
                || b.rejected_stale > a.rejected_stale
        }
        Kind::PowerCycle => b.sessions > a.sessions,
        Kind::Kill | Kind::Stall => {
            b.watchdog_stops > a.watchdog_stops || b.ttl_stops > a.ttl_stops
        }
        _ => false,
    }
}

/// Whether the fault `f` on a robot's link is still in force at `t_ns`.
fn link_fault_in_force(injections: &[Injection], robot: u8, t_ns: u64) -> bool {
    injections.iter().any(|i| {
        matches!(
            i.fault.kind,
            Kind::LinkDrop | Kind::LinkFlap | Kind::LinkCorrupt | Kind::LinkLatency
        ) && robot_of(&i.fault) == Some(robot)
            && i.injected_ns <= t_ns
            && t_ns < i.end_ns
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
                let hit = match inj.fault.kind {
                    Kind::StackRestart => true,
                    _ => target == Some(service.as_str()),
                };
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
    if inj.fault.kind == Kind::CameraDrop && out.detected_ns.is_none() {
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

/// Whether the emergency stop is latched when injection `k` is injected: an earlier estop
/// of the scenario that is not yet released.
fn latched_at(rec: &Record, k: usize) -> bool {
    let mut latched = false;
    for inj in &rec.injections[..k] {
        match inj.fault.kind {
            Kind::Estop => latched = true,
            Kind::EstopRelease => latched = false,
            _ => {}
        }
    }
    latched
}

/// Whether robot `id` is held stopped in `t`: zero wheel references and no command that
/// plays (a Strategy command to stand still has zero wheels but is not a stop).
fn held(t: &GroundTruth, id: u8) -> bool {
    let i = usize::from(id) % MAX_TEAM_SIZE;
    let r = &t.ours[i];
    r.left_ref_mm_s == 0.0
        && r.right_ref_mm_s == 0.0
        && !TruthCommand::from_u8(t.command[i]).plays()
}

/// The first robot driven while the stop was latched, between the estop's stop and the
/// release taking effect, and when.
fn moved_while_latched(rec: &Record, ids: &[u8], limits: &Limits) -> Option<String> {
    let estop = rec
        .injections
        .iter()
        .position(|i| i.fault.kind == Kind::Estop)?;
    let from = outcome(rec, estop, ids, limits).stopped_ns?;
    let release = rec
        .injections
        .iter()
        .enumerate()
        .skip(estop)
        .find(|(_, i)| i.fault.kind == Kind::EstopRelease)
        .map(|(k, _)| k);
    let until = match release {
        Some(k) => outcome(rec, k, ids, limits).detected_ns.unwrap_or(u64::MAX),
        None => u64::MAX,
    };
    for s in &rec.obs {
        let Obs::Truth(t) = &s.obs else { continue };
        if t.capture_ns < from || t.capture_ns >= until {
            continue;
        }
        for &id in ids {
            let r = &t.ours[usize::from(id) % MAX_TEAM_SIZE];
            if !held(t, id) {
                return Some(format!(
                    "robot {id} moved while the emergency stop was latched ({:.0} ms after the stop; wheels {:.0}/{:.0} mm/s)",
                    ms(t.capture_ns - from),
                    r.left_ref_mm_s,
                    r.right_ref_mm_s
                ));
            }
        }
    }
    None
}

/// The intruder's frames reached a robot: a truth frame whose command came from it.
fn taken_over(rec: &Record) -> Option<String> {
    let marks: Vec<(u8, u32)> = rec
        .obs
        .iter()
        .filter_map(|s| match s.obs {
            Obs::Intrusion {
                robot, frame_no, ..
            } => Some((robot, frame_no)),
            _ => None,
        })
        .collect();
    for s in &rec.obs {
        let Obs::Truth(t) = &s.obs else { continue };
        for &(robot, frame_no) in &marks {
            if t.ours[usize::from(robot) % MAX_TEAM_SIZE].command_frame_no == frame_no {
                return Some(format!(
                    "robot {robot} obeyed the second transmitter's command (frame {frame_no})"
                ));
            }
        }
    }
    None
}

/// The verdict of scenario `sc` from `rec`, for robots `ids`.
pub fn grade(sc: &Scenario, rec: &Record, ids: &[u8], limits: &Limits) -> Verdict {
    let mut why = Vec::new();
    if let Some(w) = &rec.not_steady {
        why.push(format!("the stack was not in steady play before it: {w}"));
    }
    let mut outcomes: Vec<Outcome> = (0..rec.injections.len())
        .map(|k| outcome(rec, k, ids, limits))
        .collect();
    // An emergency stop has recovered when its release has.
    for k in 0..outcomes.len() {
        if rec.injections[k].fault.kind != Kind::Estop {
            continue;
        }
        let release =
            (k + 1..outcomes.len()).find(|&r| rec.injections[r].fault.kind == Kind::EstopRelease);
        match release {
            Some(r) => outcomes[k].recovered_ns = outcomes[r].recovered_ns,
            None => outcomes[k].why_not = Some("the emergency stop was never released".into()),
        }
    }
    let wanted = sc.faults.len();
    let injected = rec.injections.iter().filter(|i| i.error.is_none()).count();
    let detected = outcomes.iter().filter(|o| o.detected_ns.is_some()).count();
    let recovered = outcomes.iter().filter(|o| o.recovered_ns.is_some()).count();
    if rec.not_steady.is_none() {
        if injected < wanted {
            why.push(format!("{injected} of {wanted} injected"));
        }
        if detected < wanted {
            why.push(format!("{detected} of {wanted} detected"));
        }
        for (inj, o) in rec.injections.iter().zip(&outcomes) {
            if let Some(w) = o.why_not.as_ref().filter(|_| inj.error.is_none()) {
                why.push(format!(
                    "{} {}: not recovered: {w}",
                    inj.fault.kind.as_str(),
                    inj.fault.target.label()
                ));
            }
        }
    }
    let mut detect = Vec::new();
    let mut recover = Vec::new();
    let mut replace = Vec::new();
    let mut stop = Vec::new();
    for (inj, o) in rec.injections.iter().zip(&outcomes) {
        if let Some(d) = o.detected_ns {
            detect.push(ms(d.saturating_sub(inj.injected_ns)));
        }
        if let Some(r) = o.recovered_ns.filter(|_| inj.fault.kind != Kind::Estop) {
            recover.push(ms(r.saturating_sub(inj.end_ns)));
        }
        if needs_replacement(inj, limits) && inj.error.is_none() {
            match o.replaced_ns {
                Some(r) => {
                    let d = ms(r.saturating_sub(inj.injected_ns));
                    replace.push(d);
                    if d > limits.replace_ms {
                        why.push(format!(
                            "the stalled {} was replaced {d:.0} ms after the stall (limit {:.0} ms)",
                            inj.fault.target.label(),
                            limits.replace_ms
                        ));
                    }
                }
                None => why.push(format!(
                    "the stalled {} was never replaced",
                    inj.fault.target.label()
                )),
            }
            if !o.gone {
                why.push(format!(
                    "the stalled process of {} is still there",
                    inj.fault.target.label()
                ));
            }
        }
        if inj.fault.kind == Kind::Estop && inj.error.is_none() {
            match o.stopped_ns {
                Some(s) => {
                    let d = ms(s.saturating_sub(inj.injected_ns));
                    stop.push(d);
                    if d > limits.estop_stop_ms {
                        why.push(format!(
                            "every robot stopped {d:.1} ms after the emergency stop (limit {:.1} ms)",
                            limits.estop_stop_ms
                        ));
                    }
                }
                None => why.push("the robots did not all stop after the emergency stop".into()),
            }
        }
        if inj.fault.kind == Kind::SecondTransmitter {
            let refused = rec
                .obs
                .iter()
                .any(|s| matches!(s.obs, Obs::Intrusion { refused: true, .. }));
            if !refused {
                why.push("the robot's link accepted a second transmitter".into());
            }
        }
        if let Some(e) = &inj.error {
            why.push(e.clone());
        }
    }
    if let (Some(limit), Some(worst)) =
        (sc.recover_max_ms, recover.iter().cloned().reduce(f64::max))
    {
        if worst > limit {
            why.push(format!(
                "recovery took {worst:.0} ms, the limit is {limit:.0} ms"
            ));
        }
    }
    if let Some(w) = moved_while_latched(rec, ids, limits) {
        why.push(w);
    }
    if let Some(w) = taken_over(rec) {
        why.push(w);
    }
    if rec.left_latched {
        why.push("the scenario left the prefix's emergency stop latched".into());
    }
    // field-sim's own accounting, across its restarts.
    let (mut violations, mut lost) = (Accumulated::default(), Accumulated::default());
    let mut stale_us = 0u64;
    for s in &rec.obs {
        if let Obs::Telemetry(t) = &s.obs {
            violations.update(t.safety_violations);
            lost.update(t.firmware.iter().map(rejected).sum());
            stale_us = stale_us.max(t.stale_drive_max_us);
        }
    }
    let stale_ms = stale_us as f64 * 1e-3;
    if violations.total > 0 {
        why.push(format!("{} safety violations", violations.total));
    }
    if stale_ms > limits.stale_drive_ms {
        why.push(format!(
            "a robot drove {stale_ms:.1} ms on a stale command (limit {:.1} ms)",
            limits.stale_drive_ms
        ));
    }
    let first = &sc.faults[0];
    Verdict {
        name: sc.name.clone(),
        about: sc.about.clone(),
        fault: first.kind.as_str().into(),
        target: first.target.label(),
        injected,
        detected,
        recovered,
        detect_ms: Spread::of(detect),
        recover_ms: Spread::of(recover),
        replace_ms: Spread::of(replace),
        estop_stop_ms: Spread::of(stop),
        commands_lost: lost.total,
        stale_drive_ms_max: round1(stale_ms),
        safety_violations: violations.total,
        control_took_over: outcomes.iter().any(|o| o.took_over),
        slowest_recovery_waited_on: rec
            .injections
            .iter()
            .zip(&outcomes)
            .filter(|(i, _)| i.fault.kind != Kind::Estop)
            .filter_map(|(i, o)| o.recovered_ns.map(|r| (r.saturating_sub(i.end_ns), o)))
            .max_by_key(|(d, _)| *d)
            .and_then(|(_, o)| o.waited_on.clone()),
        data_lost: false,
        passed: why.is_empty(),
        why_failed: why,
    }
}

#[cfg(test)]
mod tests {
    //! Constructed streams, each with the verdict it must give.

    use super::*;
    use std::path::Path;

    const MS: u64 = 1_000_000;
    const IDS: [u8; 5] = [0, 1, 2, 3, 4];
    /// Frames every 16 ms; strategy is killed at 1000 ms.
    const FRAME_MS: u64 = 16;
    const KILL_MS: u64 = 1000;

    fn limits() -> Limits {
        Limits {
            stale_drive_ms: 61.0,
            estop_stop_ms: 31.7,
            status_gap_ms: 20.0,
            hang_timeout_ms: 500.0,
            replace_ms: 2500.0,
        }
    }

    fn scenario(text: &str) -> Scenario {
        Scenario::parse(Path::new("t.toml"), text, &IDS).unwrap()
    }

    fn kill_strategy() -> Scenario {
        scenario("[[fault]]\nkind = \"kill\"\ntarget = \"strategy\"\n")
    }

    /// How robot `id` is commanded in the frame captured at `t_ms`.
    #[derive(Clone, Copy)]
    enum Cmd {
        /// Plays on the previous frame's command.
        Plays,
        /// Plays on the command of the frame captured at this time.
        PlaysOn(u64),
        /// A stop from control in this mode, computed from the previous frame.
        Stop(ControlMode),
        /// A non-stop command in this mode (not Strategy), from the previous frame.
        Drive(ControlMode),
    }

    fn frame_no(t_ms: u64) -> u64 {
        t_ms / FRAME_MS + 1
    }

    fn truth(t_ms: u64, cmd: impl Fn(u8) -> Cmd) -> Stamped {
        let mut t = GroundTruth {
            frame_no: frame_no(t_ms),
            capture_ns: t_ms * MS,
            team_size: 5,
            ..GroundTruth::default()
        };
        for id in IDS {
            let i = usize::from(id);
            let (c, from_ms, wheels) = match cmd(id) {
                Cmd::Plays => (
                    TruthCommand {
                        in_force: true,
                        stop: false,
                        mode: Some(ControlMode::Strategy),
                    },
                    t_ms.saturating_sub(FRAME_MS),
                    300.0,
                ),
                Cmd::PlaysOn(ms) => (
                    TruthCommand {
                        in_force: true,
                        stop: false,
                        mode: Some(ControlMode::Strategy),
                    },
                    ms,
                    300.0,
                ),
                Cmd::Stop(m) => (
                    TruthCommand {
                        in_force: true,
                        stop: true,
                        mode: Some(m),
                    },
                    t_ms.saturating_sub(FRAME_MS),
                    0.0,
                ),
                Cmd::Drive(m) => (
                    TruthCommand {
                        in_force: true,
                        stop: false,
                        mode: Some(m),
                    },
                    t_ms.saturating_sub(FRAME_MS),
                    300.0,
                ),
            };
            t.command[i] = c.to_u8();
            t.ours[i].command_frame_no = frame_no(from_ms) as u32;
            t.ours[i].left_ref_mm_s = wheels;
            t.ours[i].right_ref_mm_s = wheels;
        }
        Stamped {
            t_ns: t.capture_ns,
            obs: Obs::Truth(t),
        }
    }

    fn control(t_ms: u64, mode: ControlMode) -> Stamped {
        Stamped {
            t_ns: t_ms * MS,
            obs: Obs::Control(ControlStatus {
                t_ns: t_ms * MS,
                mode: mode as u8,
                link_up_mask: 0b11111,
                ..ControlStatus::default()
            }),
        }
    }

    fn progress(t_ms: u64, pid: u32) -> Stamped {
        Stamped {
            t_ns: t_ms * MS,
            obs: Obs::Progress {
                service: "strategy".into(),
                pid,
            },
        }
    }

    /// Strategy (pid 42) killed at 1 s and back (pid 43) at 1.3 s; control's mode over time
    /// and each robot's command from `cmd(t_ms, id)`; frames until 3 s. Until control takes
    /// over at 1.05 s the robots drive on strategy's last command, computed before the kill.
    fn stream(mode: impl Fn(u64) -> ControlMode, cmd: impl Fn(u64, u8) -> Cmd) -> Record {
        let sc = kill_strategy();
        let mut obs = vec![progress(0, 42)];
        for t in (0..3000).step_by(FRAME_MS as usize) {
            obs.push(control(t, mode(t)));
            obs.push(truth(t, |id| {
                if (KILL_MS..1050).contains(&t) {
                    Cmd::PlaysOn(976)
                } else {
                    cmd(t, id)
                }
            }));
            if t >= 1300 {
                obs.push(progress(t, 43));
            }
        }
        obs.sort_by_key(|s| s.t_ns);
        Record {
            injections: vec![Injection {
                fault: sc.faults[0].clone(),
                injected_ns: KILL_MS * MS,
                end_ns: KILL_MS * MS,
                pids: vec![42],
                error: None,
            }],
            obs,
            ..Record::default()
        }
    }

    fn verdict(rec: &Record) -> Verdict {
        grade(&kill_strategy(), rec, &IDS, &limits())
    }

    /// Control takes over at 1.05 s, hands back at 1.4 s (when `handback`).
    fn mode(handback: bool) -> impl Fn(u64) -> ControlMode {
        move |t| {
            if !(1050..1400).contains(&t) && (t < 1050 || handback) {
                ControlMode::Strategy
            } else {
                ControlMode::Safe
            }
        }
    }

    #[test]
    fn a_genuine_recovery_passes() {
        let rec = stream(mode(true), |t, _| {
            if (1050..1400).contains(&t) {
                Cmd::Stop(ControlMode::Safe)
            } else {
                Cmd::Plays
            }
        });
        let v = verdict(&rec);
        assert!(v.passed, "{:?}", v.why_failed);
        assert_eq!((v.injected, v.detected, v.recovered), (1, 1, 1));
        // Detected by control's takeover (its first status at or after 1.05 s).
        assert_eq!(v.detect_ms.max, Some(56.0));
        // The first frame at or after 1.4 s whose robots play on commands from after 1 s.
        assert_eq!(v.recover_ms.max, Some(408.0));
    }

    #[test]
    fn a_control_that_never_hands_back_fails_with_no_hand_back() {
        let rec = stream(mode(false), |t, _| {
            if t >= 1050 {
                Cmd::Stop(ControlMode::Safe)
            } else {
                Cmd::Plays
            }
        });
        let v = verdict(&rec);
        assert!(!v.passed);
        assert_eq!(v.recovered, 0);
        assert!(
            v.why_failed.iter().any(|w| w.contains("no hand-back")),
            "{:?}",
            v.why_failed
        );
    }

    #[test]
    fn four_of_five_robots_back_fails() {
        let rec = stream(mode(true), |t, id| {
            if (1050..1400).contains(&t) || (t >= 1400 && id == 4) {
                Cmd::Stop(ControlMode::Safe)
            } else {
                Cmd::Plays
            }
        });
        let v = verdict(&rec);
        assert!(!v.passed);
        assert_eq!(v.recovered, 0);
        assert!(
            v.why_failed
                .iter()
                .any(|w| w.contains("4 of 5 robots played again") && w.contains("robot 4")),
            "{:?}",
            v.why_failed
        );
    }

    #[test]
    fn a_robot_driving_on_a_stale_command_fails() {
        // Robot 2 keeps a command computed before the kill: fresh stamps elsewhere do not help.
        let rec = stream(mode(true), |t, id| match (t, id) {
            (t, 2) if t >= 1000 => Cmd::PlaysOn(984),
            (t, _) if (1050..1400).contains(&t) => Cmd::Stop(ControlMode::Safe),
            _ => Cmd::Plays,
        });
        let v = verdict(&rec);
        assert!(!v.passed);
        assert!(
            v.why_failed
                .iter()
                .any(|w| w.contains("robot 2 drives on a command from a frame captured")),
            "{:?}",
            v.why_failed
        );
    }

    #[test]
    fn a_stop_is_not_driving_even_with_a_fresh_stamp_and_strategy_mode() {
        // The old grader's hole: control's stops carry the newest team command's frame, so a
        // robot held stopped looked recovered.
        let rec = stream(mode(true), |t, _| {
            if t >= 1050 {
                Cmd::Stop(ControlMode::Strategy)
            } else {
                Cmd::Plays
            }
        });
        let v = verdict(&rec);
        assert!(!v.passed);
        assert!(
            v.why_failed.iter().any(|w| w.contains("held by a stop")),
            "{:?}",
            v.why_failed
        );
        // Nor is a non-stop command control issued in another mode.
        let rec = stream(mode(true), |t, _| {
            if t >= 1050 {
                Cmd::Drive(ControlMode::Safe)
            } else {
                Cmd::Plays
            }
        });
        assert!(!verdict(&rec).passed);
    }

    #[test]
    fn the_runners_own_kill_is_not_a_detection() {
        // Nothing the stack published reacts: no takeover, no new process.
        let mut rec = stream(|_| ControlMode::Strategy, |_, _| Cmd::Plays);
        rec.obs
            .retain(|s| !matches!(&s.obs, Obs::Progress { pid: 43, .. }));
        let v = verdict(&rec);
        assert_eq!(v.detected, 0);
        assert!(!v.passed);
    }

    #[test]
    fn a_scenario_that_starts_unsteady_fails_with_that_reason() {
        let rec = Record {
            not_steady: Some("control is in safe".into()),
            ..Record::default()
        };
        let v = verdict(&rec);
        assert!(!v.passed);
        assert_eq!(
            v.why_failed,
            ["the stack was not in steady play before it: control is in safe"]
        );
    }

    #[test]
    fn a_robot_that_moves_while_the_stop_is_latched_fails_and_a_hold_passes() {
        let sc = scenario(
            "[[fault]]\nkind = \"estop\"\ntarget = \"stack\"\n\n[[fault]]\nat_s = 1\nkind = \"kill\"\ntarget = \"control\"\n\n[[fault]]\nat_s = 2\nkind = \"estop-release\"\ntarget = \"stack\"\n",
        );
        let build = |moves_at: Option<u64>| {
            let mut obs = vec![Stamped {
                t_ns: 0,
                obs: Obs::Progress {
                    service: "control".into(),
                    pid: 7,
                },
            }];
            for t in (0..4000).step_by(FRAME_MS as usize) {
                let latched = (1000..3000).contains(&t);
                obs.push(Stamped {
                    t_ns: t * MS,
                    obs: Obs::Control(ControlStatus {
                        t_ns: t * MS,
                        mode: if latched {
                            ControlMode::EStop
                        } else {
                            ControlMode::Strategy
                        } as u8,
                        estop_latched: latched as u8,
                        ..ControlStatus::default()
                    }),
                });
                obs.push(truth(t, |_| {
                    if latched && moves_at != Some(t) {
                        Cmd::Stop(ControlMode::EStop)
                    } else {
                        Cmd::Plays
                    }
                }));
                if t >= 2100 {
                    obs.push(Stamped {
                        t_ns: t * MS,
                        obs: Obs::Progress {
                            service: "control".into(),
                            pid: 8,
                        },
                    });
                }
            }
            obs.sort_by_key(|s| s.t_ns);
            let inj = |k: usize, at_ms: u64, pids: Vec<u32>| Injection {
                fault: sc.faults[k].clone(),
                injected_ns: at_ms * MS,
                end_ns: at_ms * MS,
                pids,
                error: None,
            };
            Record {
                injections: vec![
                    inj(0, 990, vec![]),
                    inj(1, 2000, vec![7]),
                    inj(2, 3000, vec![]),
                ],
                obs,
                ..Record::default()
            }
        };
        let held = grade(&sc, &build(None), &IDS, &limits());
        assert!(held.passed, "{:?}", held.why_failed);
        assert_eq!(held.recovered, 3);
        assert_eq!(held.estop_stop_ms.max, Some(18.0));
        // A robot standing still on strategy's command is not stopped yet: the stop counts
        // from the frame in which every robot is held by a stop.
        let mut still = build(None);
        for s in &mut still.obs {
            if let Obs::Truth(t) = &mut s.obs {
                if t.capture_ns == 1008 * MS {
                    t.command[2] = TruthCommand {
                        in_force: true,
                        stop: false,
                        mode: Some(ControlMode::Strategy),
                    }
                    .to_u8();
                }
            }
        }
        let v = grade(&sc, &still, &IDS, &limits());
        assert_eq!(v.estop_stop_ms.max, Some(34.0));
        assert_eq!(
            v.why_failed,
            ["every robot stopped 34.0 ms after the emergency stop (limit 31.7 ms)"]
        );
        let moved = grade(&sc, &build(Some(2496)), &IDS, &limits());
        assert!(!moved.passed);
        assert!(
            moved
                .why_failed
                .iter()
                .any(|w| w.contains("moved while the emergency stop was latched")),
            "{:?}",
            moved.why_failed
        );
    }

    #[test]
    fn a_stalled_transmitter_is_detected_by_its_robots_watchdog_stop() {
        let sc = scenario("[[fault]]\nkind = \"stall\"\ntarget = \"srp-tx-1\"\nduration_s = 2.0\n");
        let obs = (0..20u64)
            .map(|k| {
                let mut t = SimTelemetry {
                    t_ns: k * 100 * MS,
                    ..SimTelemetry::default()
                };
                // Robot 1's command runs out 60 ms after the stall at 1 s.
                t.firmware[1].watchdog_stops = u64::from(k >= 11);
                // Robot 2's counter moves too, but it is not the stalled transmitter's robot.
                t.firmware[2].watchdog_stops = u64::from(k >= 10);
                Stamped {
                    t_ns: t.t_ns,
                    obs: Obs::Telemetry(t),
                }
            })
            .collect();
        let rec = Record {
            injections: vec![Injection {
                fault: sc.faults[0].clone(),
                injected_ns: 1000 * MS,
                end_ns: 1500 * MS,
                pids: vec![5],
                error: None,
            }],
            obs,
            ..Record::default()
        };
        assert_eq!(
            outcome(&rec, 0, &IDS, &limits()).detected_ns,
            Some(1100 * MS)
        );
    }

    #[test]
    fn a_killed_control_is_detected_by_the_gap_in_its_status() {
        let sc = scenario("[[fault]]\nkind = \"kill\"\ntarget = \"control\"\n");
        let mut obs: Vec<Stamped> = (0..=200u64)
            .map(|k| control(k * 5, ControlMode::Strategy))
            .collect();
        // Silence after 1 s; the next thing anyone publishes is ground truth at 1.03 s.
        obs.push(truth(1030, |_| Cmd::PlaysOn(976)));
        obs.push(Stamped {
            t_ns: 1120 * MS,
            obs: Obs::Progress {
                service: "control".into(),
                pid: 9,
            },
        });
        let rec = Record {
            injections: vec![Injection {
                fault: sc.faults[0].clone(),
                injected_ns: 1000 * MS,
                end_ns: 1000 * MS,
                pids: vec![8],
                error: None,
            }],
            obs,
            ..Record::default()
        };
        // The last status at 1000 ms, four ticks of silence.
        assert_eq!(
            outcome(&rec, 0, &IDS, &limits()).detected_ns,
            Some(1020 * MS)
        );
    }
}
