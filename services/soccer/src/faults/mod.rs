//! `soccer faults`: runs fault scenarios (`config/faults/*.toml`) against a live stack and
//! writes `DIR/faults.json`, `DIR/faults.md` and a table.
//!
//! The runner is the supervisor of the stack it starts (process faults: `kill -9`,
//! SIGSTOP/SIGCONT, the whole stack killed and restarted), the client of field-sim's fault
//! service (link and camera faults, power cycles), an emergency-stop sender, and, for one
//! scenario, a second transmitter. It records what it injected and when, and everything the
//! stack publishes and ground truth ([`observe`]); the verdict is a pure function of that
//! record ([`grade`]), never of what the runner did.
//!
//! Every scenario starts from a stack in steady play (links up, control forwarding strategy,
//! every robot playing on fresh commands); one that is not steady after a scenario is
//! replaced by a fresh stack, so one failure does not fail the scenarios after it. No
//! scenario may leave the prefix's emergency stop latched.

pub mod grade;
pub mod observe;
mod report;
pub mod scenario;

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context as _;
use runtime::config::{StackConfig, EXIT_BAD_CONFIG};
use runtime::ipc::Ipc;
use runtime::prefix::Latch;
use shared_types::time::monotonic_ns;
use shared_types::{FaultKind, NONE_U8};

use crate::estop::EStopSender;
use crate::launch::{self, Outcome};
use crate::supervisor::{EventKind, Stack};
use grade::{Injection, Limits, Obs, Record};
use observe::Observer;
pub use report::{Report, SupervisionNote};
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

/// How long a (fresh) stack may take to reach steady play.
const START_TIMEOUT_NS: u64 = 40_000_000_000;
/// How long after a scenario the stack may take to be in steady play again before it is
/// replaced by a fresh one.
const STEADY_TIMEOUT_NS: u64 = 10_000_000_000;
/// Quiet time after a scenario, before the next one.
const SETTLE_NS: u64 = 1_500_000_000;
/// Observation recorded before a scenario's first fault.
const PRE_ROLL_NS: u64 = 300_000_000;
/// Observation kept after a scenario's last fault settled (the tail of the stale-drive
/// accounting).
const TAIL_NS: u64 = 500_000_000;
/// How long a new process may take from its start to its first progress report, on top of
/// the hang timeout and the back-off, for a stalled one to count as replaced in time.
const START_ALLOWANCE_MS: f64 = 1000.0;
/// The runner's poll period.
const POLL: Duration = Duration::from_millis(2);
/// How often the grader's view of an injection is brought up to date while waiting.
const GRADE_EVERY_NS: u64 = 50_000_000;

/// Runs `soccer faults`; returns the exit code (0 all passed, 1 a scenario failed or the
/// run broke, 2 bad config or scenario file).
pub fn faults_command(args: FaultsArgs) -> i32 {
    let mut config = match crate::load_config(&args.config, args.prefix.as_deref()) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let opponent = args.opponent.as_deref().unwrap_or("basic");
    match crate::launch::parse_opponent(opponent) {
        Ok(k) => config.game.opponent = k,
        Err(e) => {
            log::error!("{e}");
            return EXIT_BAD_CONFIG;
        }
    }
    // A long match: the referee must not end it in the middle of the campaign.
    config.game.half_minutes = config.game.half_minutes.max(60.0);
    if let Err(e) = config.validate(&args.config) {
        log::error!("{e}");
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
                log::error!("{e}");
                return EXIT_BAD_CONFIG;
            }
        },
        Err(e) => {
            log::error!("{e}");
            return EXIT_BAD_CONFIG;
        }
    };
    // The campaign kills on purpose: its own kills (and the hung processes its long stalls
    // make the supervisor kill) must not use up the restart intensity that guards against
    // real crash loops, so each planned one gets one more restart.
    let hang_ms = config.supervision.hang_timeout_ms;
    let planned = scenarios
        .iter()
        .flat_map(|s| &s.faults)
        .filter(|f| f.kind == Kind::Kill || (f.kind == Kind::Stall && f.duration_s * 1e3 > hang_ms))
        .count() as u32;
    config.supervision.max_restarts += planned;
    runtime::signals::install();
    match run(&config, &args, &scenarios) {
        Ok(true) => 0,
        Ok(false) => 1,
        Err(e) => {
            log::error!("{e:#}");
            1
        }
    }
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

/// Whether process `pid` still exists (a zombie does not count: it is dead, not yet reaped).
fn process_exists(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat
            .rsplit(')')
            .next()
            .is_some_and(|r| r.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

/// Everything a scenario needs from the running stack.
struct Harness {
    ids: Vec<u8>,
    config: StackConfig,
    limits: Limits,
    stack: Stack,
    observer: Observer,
    estop: EStopSender,
    latch: Latch,
    world: WorldFaults,
    /// Processes hit by a fault that must be seen gone: (service, pid).
    watched: Vec<(String, u32)>,
    /// Fresh stacks started because one was not in steady play after a scenario.
    fresh_stacks: u32,
    interrupted: bool,
    failed: Option<String>,
    _ipc: Ipc,
}

impl Harness {
    /// One poll of everything: the supervisor (restarts, hung processes), the stack's
    /// publications, and the processes a fault hit.
    fn poll(&mut self, rec: &mut Record) {
        if runtime::signals::requested() {
            self.interrupted = true;
        }
        if let Err(why) = self.stack.poll() {
            if self.failed.is_none() {
                log::error!("{why}");
            }
            self.failed.get_or_insert(why);
        }
        self.observer.poll();
        let mut i = 0;
        while i < self.watched.len() {
            if process_exists(self.watched[i].1) {
                i += 1;
            } else {
                let (service, pid) = self.watched.swap_remove(i);
                self.observer.note(Obs::Gone { service, pid });
            }
        }
        rec.obs.extend(self.observer.take());
    }

    fn broken(&self) -> bool {
        self.interrupted || self.failed.is_some()
    }

    /// Polls until `until_ns`, or until the run breaks.
    fn idle_until(&mut self, until_ns: u64, rec: &mut Record) {
        while monotonic_ns() < until_ns && !self.broken() {
            self.poll(rec);
            std::thread::sleep(POLL);
        }
    }

    /// Waits until the stack is in steady play; why not, if it was not within `timeout_ns`.
    fn wait_steady(&mut self, timeout_ns: u64) -> Option<String> {
        let end = monotonic_ns() + timeout_ns;
        let mut scratch = Record::default();
        loop {
            self.poll(&mut scratch);
            scratch.obs.clear();
            let why = self.observer.not_steady(&self.ids);
            if why.is_none() || monotonic_ns() >= end || self.broken() {
                return why;
            }
            std::thread::sleep(POLL);
        }
    }

    /// Stops the stack and starts a fresh one (nothing of the old one's state survives but
    /// the prefix's latch).
    fn fresh_stack(&mut self) -> Option<String> {
        self.fresh_stacks += 1;
        log::info!("faults: starting a fresh stack");
        self.stack.stop_all(monotonic_ns());
        if let Err(e) = self.stack.start_all() {
            return Some(format!("cannot start a fresh stack: {e:#}"));
        }
        self.wait_steady(START_TIMEOUT_NS)
    }

    /// The pid of service `name`, if it runs.
    fn pid_of(&self, name: &str) -> Option<u32> {
        self.stack
            .index(name)
            .filter(|&i| self.stack.services[i].running())
            .map(|i| self.stack.services[i].pid)
    }

    /// Injects `f`, recording into `rec` while a stall lasts; returns the injection.
    fn inject(&mut self, f: &Fault, rec: &mut Record) -> Injection {
        let now = monotonic_ns();
        let duration_ns = (f.duration_s * 1e9) as u64;
        let mut inj = Injection {
            fault: f.clone(),
            injected_ns: now,
            end_ns: now,
            pids: Vec::new(),
            error: None,
        };
        let robot = match f.target {
            Target::Robot(id) => id,
            _ => NONE_U8,
        };
        // The scenario's parser let through only what the kind takes (0 otherwise).
        let ms = (f.duration_s * 1e3) as u32;
        // The process a kill or a stall hits (the parser checked that its target is one).
        let hit = match &f.target {
            Target::Service(name) => self.pid_of(name).map(|pid| (name.clone(), pid)),
            Target::Robot(_) | Target::Camera | Target::Stack => None,
        };
        match f.kind {
            Kind::World(kind) => match self.world.inject(kind, robot, ms, f.param) {
                Ok(applied) => {
                    inj.injected_ns = applied;
                    inj.end_ns = applied + duration_ns;
                }
                Err(e) => inj.error = Some(e),
            },
            Kind::Kill | Kind::Stall => match hit {
                None => inj.error = Some(format!("{} is not running", f.target.label())),
                Some((name, pid)) => {
                    inj.pids.push(pid);
                    self.watched.push((name.clone(), pid));
                    if f.kind == Kind::Kill {
                        self.stack.signal(&name, libc::SIGKILL);
                    } else {
                        inj.end_ns = self.stall(&name, pid, now + duration_ns, rec);
                    }
                }
            },
            Kind::StackRestart => {
                inj.pids = self
                    .stack
                    .services
                    .iter()
                    .filter(|s| s.running())
                    .map(|s| s.pid)
                    .collect();
                self.stack.kill_all();
                if let Err(e) = self.stack.start_all() {
                    inj.error = Some(format!("cannot start the stack again: {e:#}"));
                }
                inj.end_ns = monotonic_ns();
            }
            Kind::Estop => {
                if self.estop.send() == 0 {
                    inj.error = Some("no control subscribed to the emergency stop".into());
                }
            }
            Kind::EstopRelease => {
                if let Err(e) = self.latch.clear() {
                    inj.error = Some(format!(
                        "cannot release {}: {e}",
                        self.latch.path().display()
                    ));
                }
            }
            Kind::SecondTransmitter => {
                inj.end_ns = now + duration_ns;
                self.intrude(robot, inj.end_ns, rec);
            }
        }
        inj
    }

    /// SIGSTOP of `name` (process `pid`) until `until_ns`, unless the supervisor replaces
    /// it first, everything else watched meanwhile; returns when the stall ended.
    fn stall(&mut self, name: &str, pid: u32, until_ns: u64, rec: &mut Record) -> u64 {
        self.stack.signal(name, libc::SIGSTOP);
        let mut gone_at = None;
        while monotonic_ns() < until_ns && !self.broken() {
            self.poll(rec);
            if gone_at.is_none() && self.pid_of(name) != Some(pid) {
                gone_at = Some(monotonic_ns());
            }
            std::thread::sleep(POLL);
        }
        // Only the stalled process is continued, never its successor.
        if self.pid_of(name) == Some(pid) {
            self.stack.signal(name, libc::SIGCONT);
        }
        gone_at.unwrap_or_else(monotonic_ns)
    }

    /// A second transmitter on robot `id`'s link until `until_ns`: it connects as srp-tx
    /// does and, if the robot's radio lets it, sends it drive commands of its own (marked by
    /// their frame number, so ground truth shows whether the robot obeyed them).
    fn intrude(&mut self, id: u8, until_ns: u64, rec: &mut Record) {
        use std::io::Write as _;
        let Some(robot) = self.config.robot(id).cloned() else {
            return;
        };
        let path = self.config.endpoint_path(&robot);
        let frame_no = 0xFFFF_0000 | u32::from(id);
        let mut seq = 1u32;
        let mut next_try = 0u64;
        while monotonic_ns() < until_ns && !self.broken() {
            self.poll(rec);
            let now = monotonic_ns();
            if now >= next_try {
                next_try = now + 100_000_000;
                match std::os::unix::net::UnixStream::connect(&path) {
                    Ok(mut stream) => {
                        self.observer.note(Obs::Intrusion {
                            robot: id,
                            refused: false,
                            frame_no,
                        });
                        let _ = stream.set_nonblocking(true);
                        let mut buf = [0u8; srp::FRAME_LEN];
                        for _ in 0..10 {
                            seq = seq.wrapping_add(1);
                            let f = srp::Frame {
                                port: robot.port,
                                service: robot.service,
                                session: 0x1A7E_0000 | u32::from(id),
                                seq,
                                frame_no,
                                ttl_ms: 100,
                                left_mm_s: 300,
                                right_mm_s: 300,
                                flags: 0,
                                mode: shared_types::ControlMode::Strategy as u8,
                                sent_ms: (monotonic_ns() / 1_000_000) as u16,
                            };
                            srp::encode(&f, &mut buf);
                            let _ = stream.write_all(&buf);
                        }
                    }
                    Err(e) => self.observer.note(Obs::Intrusion {
                        robot: id,
                        refused: e.raw_os_error() == Some(libc::ECONNREFUSED),
                        frame_no,
                    }),
                }
            }
            std::thread::sleep(POLL);
        }
    }

    /// Runs one scenario's timeline to the end and returns its record.
    fn run_scenario(&mut self, sc: &Scenario) -> Record {
        let mut rec = Record {
            not_steady: self.wait_steady(STEADY_TIMEOUT_NS),
            ..Record::default()
        };
        if rec.not_steady.is_some() {
            return rec;
        }
        // What the stack published just before the first fault: the base its reactions are
        // measured from (the telemetry's counters come at 10 Hz).
        self.idle_until(monotonic_ns() + PRE_ROLL_NS, &mut rec);
        let start = monotonic_ns();
        let timeout = (sc.timeout_s * 1e9) as u64;
        for f in &sc.faults {
            self.idle_until(start + (f.at_s * 1e9) as u64, &mut rec);
            if self.broken() {
                break;
            }
            log::info!(
                "faults: {}: {} {}",
                sc.name,
                f.kind.as_str(),
                f.target.label()
            );
            let inj = self.inject(f, &mut rec);
            let k = rec.injections.len();
            rec.injections.push(inj);
            if rec.injections[k].error.is_some() {
                continue;
            }
            // Until the stack's reaction is complete as the grader sees it, or the timeout.
            let mut next_grade = 0u64;
            loop {
                self.poll(&mut rec);
                let now = monotonic_ns();
                if now >= next_grade {
                    next_grade = now + GRADE_EVERY_NS;
                    let o = grade::outcome(&rec, k, &self.ids, &self.limits);
                    if o.settled(&rec.injections[k], &self.limits) {
                        break;
                    }
                }
                let inj = &rec.injections[k];
                if now > inj.end_ns.max(inj.injected_ns) + timeout || self.broken() {
                    break;
                }
                std::thread::sleep(POLL);
            }
        }
        self.idle_until(monotonic_ns() + TAIL_NS, &mut rec);
        rec.left_latched = self.latch.is_set();
        if rec.left_latched {
            // No scenario may leave the prefix latched: the next one starts released.
            let _ = self.latch.clear();
        }
        rec
    }
}

fn ms(ns: u64) -> f64 {
    ns as f64 * 1e-6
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
        // A hung process stopped writing when its progress stalled, not when it was killed.
        let mut stalled_since = None;
        for e in stack.events.iter().filter(|e| e.service == s.name) {
            match e.kind {
                EventKind::Started { .. } => {
                    started = Some(e.t_ns);
                    stalled_since = None;
                }
                EventKind::Hung { why, .. } => {
                    stalled_since = Some(match why {
                        crate::supervisor::Hang::Stalled { stalled_ns, .. } => {
                            e.t_ns.saturating_sub(stalled_ns)
                        }
                        crate::supervisor::Hang::NoFirstReport { .. } => e.t_ns,
                    });
                }
                EventKind::Died { .. } => {
                    let Some(t0) = started.take() else { continue };
                    let end = stalled_since.take().unwrap_or(e.t_ns).min(e.t_ns);
                    if end < t0 + 2_500_000_000 {
                        continue;
                    }
                    let reached = ends.iter().filter(|&&x| x >= t0 && x <= e.t_ns).max();
                    match reached {
                        Some(&x) if end.saturating_sub(x) <= 1_500_000_000 => {}
                        Some(&x) => problems.push(format!(
                            "{}: the log of the incarnation that died at +{:.1} s ends {:.1} s before it stopped",
                            s.name,
                            ms(e.t_ns) * 1e-3,
                            ms(end.saturating_sub(x)) * 1e-3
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
    let mut prepared = launch::prepare(config, &out)?;
    let stack = launch::new_stack(config, &prepared)?;
    let ipc = Ipc::new(&config.stack.prefix, "soccer-faults")?;
    let ids: Vec<u8> = config.robots.iter().map(|r| r.id).collect();
    let services: Vec<String> = stack.services.iter().map(|s| s.name.clone()).collect();
    let observer = Observer::new(&ipc, &ids, &services)?;
    // For `soccer top` during a campaign: subscribed before any service starts (crate::relay).
    let relay = crate::relay::Relay::start(config)?;
    let estop = EStopSender::new(&ipc, config)?;
    let client = ipc
        .client::<shared_types::FaultRequest, shared_types::FaultResponse>(
            shared_types::services::SIM_FAULTS,
        )
        .context("the fault service")?;
    let sv = &config.supervision;
    let limits = Limits {
        stale_drive_ms: config.srp.watchdog_ms as f64 + 1e3 / config.physics.rate_hz as f64,
        estop_stop_ms: config.srp.cycle_ms + 1e3 / config.camera.rate_hz as f64,
        hang_timeout_ms: sv.hang_timeout_ms,
        status_gap_ms: 4.0 * config.control.tick_ms,
        replace_ms: sv.hang_timeout_ms + sv.backoff_max_ms + START_ALLOWANCE_MS,
    };
    let mut h = Harness {
        ids: ids.clone(),
        config: config.clone(),
        limits,
        stack,
        observer,
        estop,
        latch: Latch::new(&config.stack.prefix, "soccer faults"),
        world: WorldFaults { client, next_id: 0 },
        watched: Vec::new(),
        fresh_stacks: 0,
        interrupted: false,
        failed: None,
        _ipc: ipc,
    };
    let started = monotonic_ns();
    if h.latch.is_set() {
        // A campaign cannot run latched; it says so rather than release a stop it did not set.
        anyhow::bail!(
            "the emergency stop of prefix {:?} is latched ({}); release it with `soccer estop --release` first",
            config.stack.prefix,
            h.latch.path().display()
        );
    }
    h.stack.start_all()?;
    log::info!(
        "stack {:?} started for {} fault scenario(s); report in {}",
        config.stack.prefix,
        scenarios.len(),
        out.display()
    );
    if let Some(why) = h.wait_steady(START_TIMEOUT_NS) {
        h.failed.get_or_insert(format!(
            "the stack did not reach steady play within {} s: {why}",
            START_TIMEOUT_NS / 1_000_000_000
        ));
    }
    // Past the services' warm-up: the first scenario starts on a settled stack.
    let mut scratch = Record::default();
    h.idle_until(monotonic_ns() + SETTLE_NS, &mut scratch);
    let mut verdicts = Vec::new();
    let n = scenarios.len();
    for (i, sc) in scenarios.iter().enumerate() {
        if h.broken() {
            break;
        }
        log::info!("faults: scenario {}/{n}: {}", i + 1, sc.name);
        let rec = h.run_scenario(sc);
        let v = grade::grade(sc, &rec, &ids, &h.limits);
        log::info!(
            "faults: scenario {}/{n}: {}: {}",
            i + 1,
            sc.name,
            if v.passed {
                "passed".to_string()
            } else {
                format!("FAILED: {}", v.why_failed.join("; "))
            }
        );
        verdicts.push(v);
        h.idle_until(monotonic_ns() + SETTLE_NS, &mut scratch);
        scratch.obs.clear();
        // The next scenario starts from steady play: a stack that does not get back to it is
        // replaced, so one failure does not fail the scenarios after it.
        if !h.broken() && h.wait_steady(STEADY_TIMEOUT_NS).is_some() {
            if let Some(why) = h.fresh_stack() {
                log::warn!("the fresh stack is not in steady play: {why}");
            }
        }
    }
    h.stack.signal_all(runtime::signals::STACK_STOPPING);
    h.stack.stop_all(monotonic_ns());
    // The runner's own ports go before the stack's files are removed.
    let Harness {
        stack,
        failed,
        interrupted,
        observer,
        estop,
        world,
        fresh_stacks,
        limits,
        _ipc,
        ..
    } = h;
    drop((observer, estop, world, _ipc, relay));
    let wall_s = (monotonic_ns() - started) as f64 * 1e-9;
    let (removed, left) = launch::remove_resources(&prepared.prefix);
    let outcome = Outcome {
        failed,
        interrupted,
        ..Outcome::default()
    };
    launch::write_summary(
        crate::summary::Inputs {
            config,
            out: &out,
            wall_s,
            services: &stack.services,
            vision_error: crate::evaluate::VisionError::default(),
            last_game: None,
            outcome: &outcome,
            iceoryx2_files_removed: removed,
            iceoryx2_files_left: left,
            events_log_error: stack.events_log_error.clone(),
            recording: None,
            recorder_cpu: None,
            idle_poll_cpu: None,
        },
        prepared.reserve.as_mut(),
    )?;
    let problems = data_problems(&out, &stack);
    let data_lost = !problems.is_empty();
    for v in &mut verdicts {
        v.data_lost = data_lost;
        if data_lost {
            v.why_failed.push("data lost".into());
            v.passed = false;
        }
    }
    let all_ran = verdicts.len() == scenarios.len();
    let passed = all_ran
        && outcome.failed.is_none()
        && !outcome.interrupted
        && verdicts.iter().all(|v| v.passed);
    let report = Report {
        passed,
        not_run: scenarios[verdicts.len()..]
            .iter()
            .map(|s| s.name.clone())
            .collect(),
        scenarios: verdicts,
        data_lost,
        data_problems: problems,
        limits,
        limits_note: "stale_drive_ms = srp.watchdog_ms + one physics step; estop_stop_ms = one SRP cycle + one camera frame (ground truth's resolution); replace_ms = hang_timeout_ms + backoff_max_ms + 1 s for the new process to start and report".into(),
        failure: outcome.failed.clone(),
        interrupted: outcome.interrupted,
        opponent: config.game.opponent.name().into(),
        supervision: SupervisionNote {
            max_restarts: config.supervision.max_restarts,
            within_s: config.supervision.within_s,
            hang_timeout_ms: config.supervision.hang_timeout_ms,
            handback_commands: config.control.handback_commands,
            note: "max_restarts is the config's plus one per planned kill and per stall longer than the hang timeout".into(),
        },
        fresh_stacks,
        wall_s: (wall_s * 10.0).round() / 10.0,
    };
    runtime::report::write_json_atomic(&out.join("faults.json"), &report)?;
    runtime::report::write_atomic(&out.join("faults.md"), report::markdown(&report).as_bytes())?;
    print!("{}", report::table(&report));
    println!("faults: {}", out.join("faults.json").display());
    Ok(passed)
}
