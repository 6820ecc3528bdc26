//! `soccer faults`: runs fault scenarios (`config/faults/*.toml`) against a live stack and
//! writes `DIR/faults.json`, `DIR/faults.md` and a table.
//!
//! The runner is the supervisor of the stack it starts (process faults: `kill -9`,
//! SIGSTOP/SIGCONT, the whole stack killed and restarted) and the client of field-sim's
//! fault service (link and camera faults, power cycles). It records what it injected and
//! when; everything else is read from what the stack publishes ([`observe`]):
//!
//! * **detected**: the first state change the stack publishes after the fault that belongs
//!   to it (a supervisor event, control's mode or link mask, a transmitter's link state, a
//!   robot's firmware counters, a gap in vision's frame numbers);
//! * **recovered**: the first ground-truth frame in which every robot drives on a command
//!   computed from a frame captured after the fault ended;
//! * **stale_drive_ms_max**: the longest stretch, from field-sim's own accounting at the
//!   physics rate, in which a robot had a non-zero wheel reference on a command from a frame
//!   older than `max_command_age`;
//! * **commands_lost**: SRP frames that reached a robot and were rejected (bad CRC, foreign,
//!   stale); frames inside a connection that broke cannot be counted by either end;
//! * **data_lost**: an interval log or report of the run missing, or a process's log
//!   ending more than a second before the process died.

pub mod observe;
pub mod scenario;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context as _;
use runtime::config::{OpponentKind, StackConfig, EXIT_BAD_CONFIG};
use runtime::ipc::Ipc;
use serde_json::{json, Value};
use shared_types::time::monotonic_ns;
use shared_types::{ControlMode, FaultKind, LinkState, MAX_TEAM_SIZE, NONE_U8};

use crate::estop::EStopSender;
use crate::launch::{self, Outcome};
use crate::supervisor::{EventKind, Stack};
use observe::{Observer, Signal, Stamped};
use scenario::{Fault, Kind, Scenario, Target};

/// Arguments of `soccer faults`.
#[derive(Debug)]
pub struct FaultsArgs {
    /// The stack config.
    pub config: PathBuf,
    /// `all` or names separated by commas.
    pub scenario: String,
    /// The scenario folder (default: `faults/` beside the config).
    pub faults_dir: Option<PathBuf>,
    /// Report folder.
    pub out: PathBuf,
    /// Prefix override.
    pub prefix: Option<String>,
    /// Opponent override (default `basic`: fewer goals, so fewer referee stops).
    pub opponent: Option<String>,
}

/// How long the stack may take to reach steady play before the first scenario.
const START_TIMEOUT_NS: u64 = 40_000_000_000;
/// Quiet time after a scenario recovered, before the next one.
const SETTLE_NS: u64 = 1_500_000_000;
/// How long before a scenario the stack must be in steady play (or this much waited).
const STEADY_TIMEOUT_NS: u64 = 15_000_000_000;
/// The runner's poll period.
const POLL: Duration = Duration::from_millis(2);

/// Runs `soccer faults`; returns the exit code (0 all passed, 1 a scenario failed or the
/// run broke, 2 bad config or scenario file).
pub fn faults_command(args: FaultsArgs) -> i32 {
    let mut config = match StackConfig::load(&args.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_CONFIG;
        }
    };
    if let Some(p) = &args.prefix {
        config.stack.prefix = p.clone();
    }
    let opponent = args.opponent.as_deref().unwrap_or("basic");
    match OpponentKind::parse(opponent) {
        Some(k) => config.game.opponent = k,
        None => {
            eprintln!("error: --opponent {opponent:?}: expected still, basic or rule-based");
            return EXIT_BAD_CONFIG;
        }
    }
    // A long match: the referee must not end it in the middle of the campaign.
    config.game.half_minutes = config.game.half_minutes.max(60.0);
    if let Err(e) = config.validate(&args.config) {
        eprintln!("error: {e}");
        return EXIT_BAD_CONFIG;
    }
    let dir = args.faults_dir.clone().unwrap_or_else(|| {
        args.config
            .parent()
            .unwrap_or(Path::new("."))
            .join("faults")
    });
    let ids: Vec<u8> = config.robots.iter().map(|r| r.id).collect();
    let scenarios = match scenario::load_dir(&dir, &ids) {
        Ok(all) => match scenario::select(all, &args.scenario) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: {e}");
                return EXIT_BAD_CONFIG;
            }
        },
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_CONFIG;
        }
    };
    // The campaign kills on purpose: its own kills must not use up the restart intensity
    // that guards against real crash loops, so each planned kill gets one more restart.
    let planned_kills = scenarios
        .iter()
        .flat_map(|s| &s.faults)
        .filter(|f| f.kind == Kind::Kill)
        .count() as u32;
    config.supervision.max_restarts += planned_kills;
    runtime::signals::install();
    match run(&config, &args, &scenarios) {
        Ok(passed) => {
            if passed {
                0
            } else {
                1
            }
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            1
        }
    }
}

/// One injected fault and what became of it.
#[derive(Debug, Clone)]
struct Injection {
    fault: Fault,
    injected_ns: u64,
    /// When the fault ended (SIGCONT, link back, stack restarted).
    end_ns: u64,
    detected_ns: Option<u64>,
    recovered_ns: Option<u64>,
    /// Estop only: the first ground truth with every wheel reference zero.
    stopped_ns: Option<u64>,
    /// Why it could not be injected.
    error: Option<String>,
}

/// The result of one scenario.
#[derive(Debug, Clone)]
struct Outcomes {
    scenario: Scenario,
    injections: Vec<Injection>,
    safety_violations: u64,
    stale_drive_us_max: u64,
    commands_lost: u64,
}

/// Everything a scenario needs from the running stack.
struct Harness {
    ids: Vec<u8>,
    stack: Stack,
    observer: Observer,
    estop: EStopSender,
    world: WorldFaults,
    seen_events: usize,
    interrupted: bool,
    failed: Option<String>,
    _ipc: Ipc,
}

/// The client of field-sim's fault service.
struct WorldFaults {
    client: runtime::ipc::Client<shared_types::FaultRequest, shared_types::FaultResponse>,
    next_id: u64,
}

impl WorldFaults {
    /// Asks field-sim for a fault; returns when it took effect.
    fn inject(
        &mut self,
        kind: FaultKind,
        robot: u8,
        duration_ms: u32,
        param: u32,
    ) -> Result<u64, String> {
        self.next_id += 1;
        let req = shared_types::FaultRequest {
            id: self.next_id,
            duration_ms,
            param,
            kind: kind as u8,
            robot,
            _reserved: [0; 6],
        };
        let resp = self
            .client
            .request(req, Duration::from_secs(2))
            .map_err(|e| format!("field-sim's fault service: {e}"))?;
        match resp.status {
            0 if resp.id == req.id => Ok(resp.applied_ns),
            0 => Err(format!(
                "field-sim answered request {} for {}",
                resp.id, req.id
            )),
            s => Err(format!("field-sim refused the fault (status {s})")),
        }
    }
}

impl Harness {
    /// One poll of everything: the supervisor (restarts), the stack's publications.
    fn poll(&mut self) {
        if runtime::signals::requested() {
            self.interrupted = true;
        }
        if let Err(why) = self.stack.poll() {
            if self.failed.is_none() {
                eprintln!("error: {why}");
            }
            self.failed.get_or_insert(why);
        }
        for e in &self.stack.events[self.seen_events..] {
            if let EventKind::Died { .. } = e.kind {
                self.observer.add(e.t_ns, Signal::Died(e.service.clone()));
            }
        }
        self.seen_events = self.stack.events.len();
        self.observer.poll();
    }

    fn broken(&self) -> bool {
        self.interrupted || self.failed.is_some()
    }

    /// Polls until `until_ns`, or until the run breaks.
    /// Polls until `until_ns`, or until the run breaks; returns the longest stale drive
    /// field-sim reported meanwhile, µs.
    fn idle_until(&mut self, until_ns: u64) -> u64 {
        let mut stale_max = 0;
        while monotonic_ns() < until_ns && !self.broken() {
            self.poll();
            self.observer.take_signals();
            self.observer.take_truths();
            for (_, us) in self.observer.take_stale_drive() {
                stale_max = stale_max.max(us);
            }
            std::thread::sleep(POLL);
        }
        stale_max
    }

    /// Waits until every link is connected, control forwards strategy, and every robot
    /// drives on a command from the last 200 ms; false if that did not happen in `timeout`.
    fn wait_steady(&mut self, timeout_ns: u64) -> bool {
        let end = monotonic_ns() + timeout_ns;
        while monotonic_ns() < end && !self.broken() {
            self.poll();
            self.observer.take_signals();
            self.observer.take_stale_drive();
            let truths = self.observer.take_truths();
            if let Some(t) = truths.last() {
                let fresh = self.observer.all_fresh_since(
                    t,
                    &self.ids,
                    t.capture_ns.saturating_sub(200_000_000),
                );
                if fresh
                    && self.observer.links_connected(&self.ids)
                    && self.observer.control_mode() == Some(ControlMode::Strategy)
                {
                    return true;
                }
            }
            std::thread::sleep(POLL);
        }
        false
    }

    /// Injects `f`; returns the injection (with its error if it could not be injected).
    fn inject(&mut self, f: &Fault) -> Injection {
        let now = monotonic_ns();
        let duration_ns = (f.duration_s * 1e9) as u64;
        let mut inj = Injection {
            fault: f.clone(),
            injected_ns: now,
            end_ns: now,
            detected_ns: None,
            recovered_ns: None,
            stopped_ns: None,
            error: None,
        };
        let robot = match f.target {
            Target::Robot(id) => id,
            _ => NONE_U8,
        };
        let world = |kind| (kind, robot, (f.duration_s * 1e3) as u32, f.param);
        let request = match f.kind {
            Kind::LinkDrop => Some(world(FaultKind::LinkDrop)),
            Kind::LinkFlap => Some(world(FaultKind::LinkFlap)),
            Kind::LinkCorrupt => Some(world(FaultKind::LinkCorrupt)),
            Kind::LinkLatency => Some(world(FaultKind::LinkLatency)),
            Kind::CameraDrop => Some(world(FaultKind::CameraDrop)),
            Kind::PowerCycle => Some((FaultKind::PowerCycle, robot, 0, 0)),
            _ => None,
        };
        if let Some((kind, robot, ms, param)) = request {
            match self.world.inject(kind, robot, ms, param) {
                Ok(applied) => {
                    inj.injected_ns = applied;
                    inj.end_ns = applied + duration_ns;
                }
                Err(e) => inj.error = Some(e),
            }
            return inj;
        }
        match (&f.kind, &f.target) {
            (Kind::Kill, Target::Service(name)) => {
                if !self.stack.signal(name, libc::SIGKILL) {
                    inj.error = Some(format!("{name} is not running"));
                }
            }
            (Kind::Stall, Target::Service(name)) => {
                if self.stack.signal(name, libc::SIGSTOP) {
                    // Stalled for the duration; everything else keeps being watched.
                    let until = now + duration_ns;
                    while monotonic_ns() < until && !self.broken() {
                        self.poll();
                        self.route_signals(std::slice::from_mut(&mut inj));
                        std::thread::sleep(POLL);
                    }
                    self.stack.signal(name, libc::SIGCONT);
                    inj.end_ns = monotonic_ns();
                } else {
                    inj.error = Some(format!("{name} is not running"));
                }
            }
            (Kind::StackRestart, _) => {
                self.stack.kill_all();
                if let Err(e) = self.stack.start_all() {
                    inj.error = Some(format!("cannot start the stack again: {e:#}"));
                }
            }
            (Kind::Estop, _) => {
                if self.estop.send() == 0 {
                    inj.error = Some("no control subscribed to the emergency stop".into());
                }
            }
            _ => inj.error = Some("kind and target do not fit".into()),
        }
        inj
    }

    /// Marks detection for every pending injection that a new signal belongs to.
    fn route_signals(&mut self, pending: &mut [Injection]) {
        let signals = self.observer.take_signals();
        for inj in pending.iter_mut().filter(|i| i.detected_ns.is_none()) {
            if let Some(s) = signals
                .iter()
                .find(|s| s.t_ns >= inj.injected_ns && detects(&inj.fault, s))
            {
                inj.detected_ns = Some(s.t_ns);
            }
        }
    }

    /// Runs one scenario's timeline to the end and returns what became of each fault.
    fn run_scenario(&mut self, sc: &Scenario) -> Outcomes {
        let start = monotonic_ns();
        let safety_before = self.observer.safety_violations.total;
        let rejected_before = self.observer.rejected.total;
        let mut stale_max = 0u64;
        let mut done: Vec<Injection> = Vec::new();
        for f in &sc.faults {
            let at = start + (f.at_s * 1e9) as u64;
            stale_max = stale_max.max(self.idle_until(at));
            if self.broken() {
                break;
            }
            eprintln!(
                "faults: {}: {} {}",
                sc.name,
                f.kind.as_str(),
                f.target.label()
            );
            let mut inj = self.inject(f);
            if inj.error.is_some() {
                done.push(inj);
                continue;
            }
            let timeout = (sc.timeout_s * 1e9) as u64;
            let mut estop_restart_pending = f.kind == Kind::Estop;
            loop {
                self.poll();
                self.route_signals(std::slice::from_mut(&mut inj));
                for (_, us) in self.observer.take_stale_drive() {
                    stale_max = stale_max.max(us);
                }
                for t in self.observer.take_truths() {
                    if f.kind == Kind::Estop
                        && inj.stopped_ns.is_none()
                        && t.capture_ns >= inj.injected_ns
                        && self.ids.iter().all(|&id| {
                            let r = &t.ours[id as usize % MAX_TEAM_SIZE];
                            r.left_ref_mm_s == 0.0 && r.right_ref_mm_s == 0.0
                        })
                    {
                        inj.stopped_ns = Some(t.capture_ns);
                    }
                    if !estop_restart_pending
                        && inj.recovered_ns.is_none()
                        && self.observer.all_fresh_since(&t, &self.ids, inj.end_ns)
                    {
                        inj.recovered_ns = Some(t.capture_ns);
                    }
                }
                if estop_restart_pending && inj.detected_ns.is_some() && inj.stopped_ns.is_some() {
                    // Estop is final: the way out is a restart of the stack.
                    estop_restart_pending = false;
                    self.stack.stop_all();
                    if let Err(e) = self.stack.start_all() {
                        inj.error = Some(format!("cannot start the stack again: {e:#}"));
                        break;
                    }
                    inj.end_ns = monotonic_ns();
                }
                let now = monotonic_ns();
                if (inj.detected_ns.is_some() && inj.recovered_ns.is_some())
                    || now > inj.end_ns.max(inj.injected_ns) + timeout
                    || self.broken()
                {
                    break;
                }
                std::thread::sleep(POLL);
            }
            done.push(inj);
        }
        // Settle, still accounting the stale drive of the tail.
        stale_max = stale_max.max(self.idle_until(monotonic_ns() + SETTLE_NS / 3));
        Outcomes {
            scenario: sc.clone(),
            injections: done,
            safety_violations: self.observer.safety_violations.total - safety_before,
            stale_drive_us_max: stale_max,
            commands_lost: self.observer.rejected.total - rejected_before,
        }
    }
}

/// Whether signal `s` is the stack's reaction to fault `f`.
fn detects(f: &Fault, s: &Stamped) -> bool {
    let robot = match f.target {
        Target::Robot(id) => Some(id),
        Target::Service(ref n) => n.strip_prefix("srp-tx-").and_then(|i| i.parse().ok()),
        _ => None,
    };
    let link_not_up = |sig: &Signal| matches!(sig, Signal::LinkState { robot: r, state } if Some(*r) == robot && *state != LinkState::Connected);
    let firmware = |names: &[&str]| matches!(&s.signal, Signal::Firmware { robot: r, counter } if Some(*r) == robot && names.contains(counter));
    match (&f.kind, &f.target) {
        (Kind::Kill, Target::Service(name)) => s.signal == Signal::Died(name.clone()),
        (Kind::StackRestart, _) => matches!(s.signal, Signal::Died(_)),
        (Kind::Stall, Target::Service(name)) if name.starts_with("srp-tx-") => {
            firmware(&["watchdog_stops", "ttl_stops"])
                || matches!(s.signal, Signal::LinkMask(m) if robot.is_some_and(|r| m & (1 << r) == 0))
        }
        (Kind::Stall, Target::Service(name)) if name == "control" => {
            matches!(&s.signal, Signal::Firmware { counter, .. } if *counter == "watchdog_stops" || *counter == "ttl_stops")
        }
        (Kind::Stall, _) => s.signal == Signal::ControlMode(ControlMode::Safe),
        (Kind::LinkDrop | Kind::LinkFlap, _) => link_not_up(&s.signal),
        (Kind::LinkCorrupt, _) => firmware(&["rejected_corrupt", "garbage_bytes"]),
        (Kind::LinkLatency, _) => {
            firmware(&["ttl_stops", "watchdog_stops", "rejected_stale"]) || link_not_up(&s.signal)
        }
        (Kind::PowerCycle, _) => firmware(&["sessions"]) || link_not_up(&s.signal),
        (Kind::CameraDrop, _) => s.signal == Signal::FrameGap,
        (Kind::Estop, _) => s.signal == Signal::ControlMode(ControlMode::EStop),
        (Kind::Kill, _) => false,
    }
}

fn ms(ns: u64) -> f64 {
    ns as f64 * 1e-6
}

/// p50 and max of `v` (ms), null when empty.
fn p50_max(mut v: Vec<f64>) -> Value {
    if v.is_empty() {
        return json!({"p50": null, "max": null});
    }
    v.sort_by(f64::total_cmp);
    let p50 = v[(v.len() - 1) / 2];
    json!({"p50": round1(p50), "max": round1(*v.last().unwrap_or(&p50))})
}

fn round1(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

/// The limits a scenario is judged by.
struct Limits {
    stale_drive_ms: f64,
    estop_stop_ms: f64,
}

fn scenario_json(o: &Outcomes, limits: &Limits, data_lost: bool) -> Value {
    let inj = &o.injections;
    let injected = inj.iter().filter(|i| i.error.is_none()).count();
    let detected = inj.iter().filter(|i| i.detected_ns.is_some()).count();
    let recovered = inj.iter().filter(|i| i.recovered_ns.is_some()).count();
    let detect: Vec<f64> = inj
        .iter()
        .filter_map(|i| i.detected_ns.map(|d| ms(d.saturating_sub(i.injected_ns))))
        .collect();
    let recover: Vec<f64> = inj
        .iter()
        .filter_map(|i| i.recovered_ns.map(|r| ms(r.saturating_sub(i.end_ns))))
        .collect();
    let stale_ms = o.stale_drive_us_max as f64 * 1e-3;
    let mut why = Vec::new();
    if injected < o.scenario.faults.len() {
        why.push(format!(
            "{} of {} injected",
            injected,
            o.scenario.faults.len()
        ));
    }
    if detected < o.scenario.faults.len() {
        why.push(format!(
            "{detected} of {} detected",
            o.scenario.faults.len()
        ));
    }
    if recovered < o.scenario.faults.len() {
        why.push(format!(
            "{recovered} of {} recovered",
            o.scenario.faults.len()
        ));
    }
    if let (Some(limit), Some(worst)) = (
        o.scenario.recover_max_ms,
        recover.iter().cloned().reduce(f64::max),
    ) {
        if worst > limit {
            why.push(format!(
                "recovery took {worst:.0} ms, the limit is {limit:.0} ms"
            ));
        }
    }
    if o.safety_violations > 0 {
        why.push(format!("{} safety violations", o.safety_violations));
    }
    if stale_ms > limits.stale_drive_ms {
        why.push(format!(
            "a robot drove {stale_ms:.1} ms on a stale command (limit {:.1} ms)",
            limits.stale_drive_ms
        ));
    }
    let mut stop_ms = Vec::new();
    for i in inj.iter().filter(|i| i.fault.kind == Kind::Estop) {
        match i.stopped_ns {
            Some(s) => {
                let d = ms(s.saturating_sub(i.injected_ns));
                if d > limits.estop_stop_ms {
                    why.push(format!(
                        "every robot stopped {d:.1} ms after the emergency stop (limit {:.1} ms)",
                        limits.estop_stop_ms
                    ));
                }
                stop_ms.push(d);
            }
            None => why.push("the robots did not all stop after the emergency stop".into()),
        }
    }
    for e in inj.iter().filter_map(|i| i.error.as_ref()) {
        why.push(e.clone());
    }
    if data_lost {
        why.push("data lost".into());
    }
    let first = &o.scenario.faults[0];
    let mut v = json!({
        "name": o.scenario.name,
        "about": o.scenario.about,
        "fault": first.kind.as_str(),
        "target": first.target.label(),
        "injected": injected,
        "detected": detected,
        "recovered": recovered,
        "detect_ms": p50_max(detect),
        "recover_ms": p50_max(recover),
        "commands_lost": o.commands_lost,
        "stale_drive_ms_max": round1(stale_ms),
        "safety_violations": o.safety_violations,
        "data_lost": data_lost,
        "passed": why.is_empty(),
        "why_failed": why,
    });
    if !stop_ms.is_empty() {
        v["estop_stop_ms"] = p50_max(stop_ms);
    }
    v
}

/// Checks that every log and report of the run is there and that no process's log ends
/// more than a second before the process died; returns the problems found.
fn data_problems(out: &Path, stack: &Stack) -> Vec<String> {
    let mut problems = Vec::new();
    for f in ["summary.json", "stack.toml", crate::supervisor::EVENTS_FILE] {
        if !out.join(f).is_file() {
            problems.push(format!("{f} is missing"));
        }
    }
    if !out.join("latency").join("end_to_end.hgrm").is_file() {
        problems.push("latency/end_to_end.hgrm is missing".into());
    }
    for s in &stack.services {
        let path = out.join(runtime::latency::LOG_DIR).join(format!(
            "{}.{}",
            s.name,
            runtime::latency::LOG_EXTENSION
        ));
        let log = match runtime::latency::read_log(&path) {
            Ok(l) => l,
            Err(e) => {
                problems.push(format!("{}: {e}", path.display()));
                continue;
            }
        };
        // Every death of this service: the log must reach within a second (plus the writer's
        // flush) of it, if the incarnation lived long enough to write a whole second.
        let ends: Vec<u64> = log
            .tags
            .values()
            .flatten()
            .filter_map(|i| {
                i.start_monotonic_ns()
                    .map(|s| s + i.length.as_nanos() as u64)
            })
            .collect();
        let mut started = None;
        for e in stack.events.iter().filter(|e| e.service == s.name) {
            match e.kind {
                EventKind::Started { .. } => started = Some(e.t_ns),
                EventKind::Died { .. } => {
                    let Some(t0) = started.take() else { continue };
                    if e.t_ns < t0 + 2_500_000_000 {
                        continue;
                    }
                    let reached = ends.iter().filter(|&&x| x >= t0 && x <= e.t_ns).max();
                    match reached {
                        Some(&x) if e.t_ns - x <= 1_500_000_000 => {}
                        Some(&x) => problems.push(format!(
                            "{}: the log of the incarnation that died at +{:.1} s ends {:.1} s before its death",
                            s.name,
                            ms(e.t_ns) * 1e-3,
                            ms(e.t_ns - x) * 1e-3
                        )),
                        None => problems.push(format!(
                            "{}: no interval of the incarnation that died",
                            s.name
                        )),
                    }
                }
                EventKind::GaveUp { .. } => {}
            }
        }
    }
    problems
}

fn run(config: &StackConfig, args: &FaultsArgs, scenarios: &[Scenario]) -> anyhow::Result<bool> {
    let out = args.out.clone();
    let prepared = launch::prepare(config, &out)?;
    let stack = launch::new_stack(config, &prepared)?;
    let ipc = Ipc::new(&config.stack.prefix, "soccer-faults")?;
    let ids: Vec<u8> = config.robots.iter().map(|r| r.id).collect();
    let observer = Observer::new(&ipc, &ids)?;
    let estop = EStopSender::new(&ipc)?;
    let client = ipc
        .client::<shared_types::FaultRequest, shared_types::FaultResponse>(
            shared_types::services::SIM_FAULTS,
        )
        .context("the fault service")?;
    let mut h = Harness {
        ids,
        stack,
        observer,
        estop,
        world: WorldFaults { client, next_id: 0 },
        seen_events: 0,
        interrupted: false,
        failed: None,
        _ipc: ipc,
    };
    let started = monotonic_ns();
    h.stack.start_all()?;
    eprintln!(
        "stack {:?} started for {} fault scenario(s); report in {}",
        config.stack.prefix,
        scenarios.len(),
        out.display()
    );
    let mut results = Vec::new();
    if !h.wait_steady(START_TIMEOUT_NS) {
        h.failed
            .get_or_insert("the stack did not reach steady play (links up, strategy forwarded, fresh commands) within 40 s".into());
    }
    // Past the services' warm-up: the first scenario starts on a settled stack.
    h.idle_until(monotonic_ns() + SETTLE_NS);
    for sc in scenarios {
        if h.broken() {
            break;
        }
        if !h.wait_steady(STEADY_TIMEOUT_NS) {
            eprintln!(
                "warning: {}: the stack was not in steady play before it",
                sc.name
            );
        }
        results.push(h.run_scenario(sc));
        h.idle_until(monotonic_ns() + SETTLE_NS);
    }
    h.stack.signal_all(runtime::signals::STACK_STOPPING);
    h.stack.stop_all();
    // The runner's own ports go before the stack's files are removed.
    let Harness {
        stack,
        failed,
        interrupted,
        observer,
        estop,
        world,
        _ipc,
        ..
    } = h;
    drop((observer, estop, world, _ipc));
    let wall_s = (monotonic_ns() - started) as f64 * 1e-9;
    let (removed, left) = launch::remove_resources(&prepared.prefix);
    let outcome = Outcome {
        failed,
        interrupted,
    };
    launch::write_summary(crate::summary::Inputs {
        config,
        out: &out,
        wall_s,
        services: &stack.services,
        vision_error: crate::evaluate::VisionError::default(),
        last_game: None,
        outcome: &outcome,
        iceoryx2_files_removed: removed,
        iceoryx2_files_left: left,
    })?;
    let problems = data_problems(&out, &stack);
    let data_lost = !problems.is_empty();
    let limits = Limits {
        stale_drive_ms: config.srp.watchdog_ms as f64 + 1e3 / config.physics.rate_hz as f64,
        estop_stop_ms: config.srp.cycle_ms + 1e3 / config.camera.rate_hz as f64,
    };
    let list: Vec<Value> = results
        .iter()
        .map(|o| scenario_json(o, &limits, data_lost))
        .collect();
    let all_ran = results.len() == scenarios.len();
    let passed = all_ran
        && outcome.failed.is_none()
        && !outcome.interrupted
        && list.iter().all(|s| s["passed"] == true);
    let report = json!({
        "passed": passed,
        "scenarios": list,
        "data_lost": data_lost,
        "data_problems": problems,
        "limits": {
            "stale_drive_ms": limits.stale_drive_ms,
            "estop_stop_ms": limits.estop_stop_ms,
            "note": "stale_drive_ms = srp.watchdog_ms + one physics step; estop_stop_ms = one SRP cycle + one camera frame (ground truth's resolution)",
        },
        "not_run": scenarios[results.len()..].iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
        "failure": outcome.failed,
        "interrupted": outcome.interrupted,
        "opponent": config.game.opponent.as_str(),
        "supervision": {
            "max_restarts": config.supervision.max_restarts,
            "within_s": config.supervision.within_s,
            "note": "the config's max_restarts plus one per planned kill",
        },
        "wall_s": round1(wall_s),
    });
    runtime::report::write_json_atomic(&out.join("faults.json"), &report)?;
    let md = markdown(&report);
    runtime::report::write_atomic(&out.join("faults.md"), md.as_bytes())?;
    print!("{}", table(&report));
    println!("faults: {}", out.join("faults.json").display());
    Ok(passed)
}

fn num(v: &Value) -> String {
    match v.as_f64() {
        Some(x) => format!("{x:.1}"),
        None => "-".into(),
    }
}

/// The table printed at the end.
pub fn table(report: &Value) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<16} {:>3}/{:>3}/{:>3} {:>9} {:>9} {:>10} {:>10} {:>8} {:>6} {:>5}  result",
        "scenario",
        "inj",
        "det",
        "rec",
        "detect50",
        "detectMax",
        "recover50",
        "recoverMax",
        "staleMs",
        "lost",
        "viol"
    );
    for sc in report["scenarios"].as_array().into_iter().flatten() {
        let _ = writeln!(
            s,
            "{:<16} {:>3}/{:>3}/{:>3} {:>9} {:>9} {:>10} {:>10} {:>8} {:>6} {:>5}  {}",
            sc["name"].as_str().unwrap_or("?"),
            sc["injected"],
            sc["detected"],
            sc["recovered"],
            num(&sc["detect_ms"]["p50"]),
            num(&sc["detect_ms"]["max"]),
            num(&sc["recover_ms"]["p50"]),
            num(&sc["recover_ms"]["max"]),
            num(&sc["stale_drive_ms_max"]),
            sc["commands_lost"],
            sc["safety_violations"],
            if sc["passed"] == true {
                "passed".to_string()
            } else {
                format!(
                    "FAILED: {}",
                    sc["why_failed"]
                        .as_array()
                        .map(|w| w
                            .iter()
                            .filter_map(|x| x.as_str())
                            .collect::<Vec<_>>()
                            .join("; "))
                        .unwrap_or_default()
                )
            }
        );
    }
    let _ = writeln!(
        s,
        "data lost: {}   passed: {}",
        report["data_lost"], report["passed"]
    );
    s
}

fn markdown(report: &Value) -> String {
    let mut s = String::from("# Fault campaign\n\n");
    let _ = writeln!(
        s,
        "Passed: **{}**. Opponent `{}`, {} s. Times in ms: detect from injection, recover from the fault's end.\n",
        report["passed"],
        report["opponent"].as_str().unwrap_or("?"),
        report["wall_s"]
    );
    s.push_str("| scenario | fault | target | injected | detected | recovered | detect p50 / max | recover p50 / max | stale drive max | commands lost | safety violations | passed |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|\n");
    for sc in report["scenarios"].as_array().into_iter().flatten() {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} / {} | {} / {} | {} | {} | {} | {} |",
            sc["name"].as_str().unwrap_or("?"),
            sc["fault"].as_str().unwrap_or("?"),
            sc["target"].as_str().unwrap_or("?"),
            sc["injected"],
            sc["detected"],
            sc["recovered"],
            num(&sc["detect_ms"]["p50"]),
            num(&sc["detect_ms"]["max"]),
            num(&sc["recover_ms"]["p50"]),
            num(&sc["recover_ms"]["max"]),
            num(&sc["stale_drive_ms_max"]),
            sc["commands_lost"],
            sc["safety_violations"],
            if sc["passed"] == true {
                "yes"
            } else {
                "**no**"
            }
        );
    }
    let mut notes = Vec::new();
    for sc in report["scenarios"].as_array().into_iter().flatten() {
        for w in sc["why_failed"].as_array().into_iter().flatten() {
            notes.push(format!(
                "- {}: {}",
                sc["name"].as_str().unwrap_or("?"),
                w.as_str().unwrap_or("")
            ));
        }
    }
    for p in report["data_problems"].as_array().into_iter().flatten() {
        notes.push(format!("- data: {}", p.as_str().unwrap_or("")));
    }
    if !notes.is_empty() {
        s.push_str("\n## Failures\n\n");
        s.push_str(&notes.join("\n"));
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(kind: Kind, target: Target) -> Fault {
        Fault {
            at_s: 0.0,
            kind,
            target,
            duration_s: 1.0,
            param: 1,
        }
    }

    fn at(signal: Signal) -> Stamped {
        Stamped { t_ns: 1, signal }
    }

    #[test]
    fn each_fault_is_detected_by_its_own_signals_only() {
        let kill = fault(Kind::Kill, Target::Service("vision".into()));
        assert!(detects(&kill, &at(Signal::Died("vision".into()))));
        assert!(!detects(&kill, &at(Signal::Died("strategy".into()))));
        assert!(!detects(&kill, &at(Signal::ControlMode(ControlMode::Safe))));

        let stall = fault(Kind::Stall, Target::Service("strategy".into()));
        assert!(detects(&stall, &at(Signal::ControlMode(ControlMode::Safe))));
        assert!(!detects(
            &stall,
            &at(Signal::ControlMode(ControlMode::Stopped))
        ));

        let stall_tx = fault(Kind::Stall, Target::Service("srp-tx-1".into()));
        let wd = |robot| Signal::Firmware {
            robot,
            counter: "watchdog_stops",
        };
        assert!(detects(&stall_tx, &at(wd(1))));
        assert!(!detects(&stall_tx, &at(wd(2))));
        assert!(detects(&stall_tx, &at(Signal::LinkMask(0b11101))));
        assert!(!detects(&stall_tx, &at(Signal::LinkMask(0b11111))));

        let drop = fault(Kind::LinkDrop, Target::Robot(3));
        let link = |robot, state| Signal::LinkState { robot, state };
        assert!(detects(&drop, &at(link(3, LinkState::Lost))));
        assert!(!detects(&drop, &at(link(3, LinkState::Connected))));
        assert!(!detects(&drop, &at(link(2, LinkState::Lost))));

        let corrupt = fault(Kind::LinkCorrupt, Target::Robot(0));
        assert!(detects(
            &corrupt,
            &at(Signal::Firmware {
                robot: 0,
                counter: "rejected_corrupt"
            })
        ));
        assert!(!detects(
            &corrupt,
            &at(Signal::Firmware {
                robot: 0,
                counter: "sessions"
            })
        ));

        let camera = fault(Kind::CameraDrop, Target::Camera);
        assert!(detects(&camera, &at(Signal::FrameGap)));
        let estop = fault(Kind::Estop, Target::Stack);
        assert!(detects(
            &estop,
            &at(Signal::ControlMode(ControlMode::EStop))
        ));
        let restart = fault(Kind::StackRestart, Target::Stack);
        assert!(detects(&restart, &at(Signal::Died("field-sim".into()))));
    }

    #[test]
    fn p50_and_max() {
        assert_eq!(
            p50_max(vec![3.0, 1.0, 2.0]),
            json!({"p50": 2.0, "max": 3.0})
        );
        assert_eq!(p50_max(vec![]), json!({"p50": null, "max": null}));
    }
}
