//! The supervisor of one stack: spawns every service as its own process (own process
//! group, dies with the launcher), reaps every child, restarts a service that died with a
//! back-off, and gives up when the restart intensity is exceeded (as an OTP supervisor: more
//! than `max_restarts` restarts within `within_s`). Every event is appended, one JSON line
//! per event, to `DIR/supervisor.jsonl`.
//!
//! Liveness: every service reports its loops' progress over the stack's IPC
//! ([`runtime::progress`]). A service whose first report does not come within
//! `supervision.startup_timeout_ms` of its start, or one of whose loops stops moving for
//! `supervision.hang_timeout_ms` after it, is hung ([`Liveness`]): it is killed with SIGKILL
//! (which also ends a SIGSTOPped process) and restarted like one that died, under the same
//! restart intensity, and the kill is its own event (`hung`).
//!
//! A restarted service cleans up the dead node's iceoryx2 resources itself when it creates
//! its node (`runtime::ipc::Ipc::new`), and rejoins without restarting the others.

use std::collections::VecDeque;
use std::fs;
use std::io::Write as _;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context as _};
use runtime::config::{StackConfig, SupervisionSection, EXIT_BAD_CONFIG};
use runtime::ipc::{Ipc, Qos, Subscriber};
use runtime::service::{ready_file, STACK_READY};
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{Progress, MAX_LOOPS};

use crate::reap::{reap_blocking, try_reap, CpuUse};

/// Events log of a run, in the report folder.
pub const EVENTS_FILE: &str = "supervisor.jsonl";

/// The ordered stop ends by this long after it began: whatever is left then is killed.
pub const STOP_DEADLINE: Duration = Duration::from_millis(1800);

/// One supervised service process.
pub struct Service {
    /// Process name (`srp-tx-2`).
    pub name: String,
    /// Binary name.
    pub binary: &'static str,
    /// `--robot` argument.
    pub robot: Option<u8>,
    /// The running child, until reaped.
    pub child: Option<Child>,
    /// Its pid when started.
    pub pid: u32,
    /// Exit code once reaped (signal deaths are 128 + signal).
    pub exit_code: Option<i32>,
    /// CPU use of every incarnation reaped so far.
    pub cpu: CpuUse,
    /// Whether it was asked to stop.
    pub stopping: bool,
    /// Restarts so far.
    pub restarts: u32,
    /// When it died unexpectedly and waits for its restart: the restart time.
    pub restart_at: Option<u64>,
    /// When the running process was started.
    pub started_ns: u64,
    /// What its progress reports said so far.
    pub liveness: Liveness,
    /// It was killed as hung and its death is not reaped yet.
    killed_hung: bool,
    /// Its own restarts within the intensity window (for the back-off).
    recent: VecDeque<u64>,
}

/// Why a service counts as hung.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hang {
    /// No first progress report within the start-up time.
    NoFirstReport {
        /// Time since the start.
        waited_ns: u64,
    },
    /// One of its loops stopped making progress.
    Stalled {
        /// The loop (0: the main loop).
        loop_index: u8,
        /// Time since that loop last moved.
        stalled_ns: u64,
    },
}

/// What one incarnation of a service said about its progress; decides whether it is hung.
/// Pure: the supervisor feeds it the reports and the time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Liveness {
    /// When the first report of this incarnation arrived.
    pub first_ns: Option<u64>,
    /// Loops it reports.
    loops: u8,
    /// The newest count of each loop.
    counts: [u64; MAX_LOOPS],
    /// When each loop's count last changed (as seen by the supervisor).
    moved_ns: [u64; MAX_LOOPS],
}

impl Liveness {
    /// Takes report `p` received at `now_ns`; a report of another pid (an earlier
    /// incarnation) is ignored.
    pub fn observe(&mut self, p: &Progress, pid: u32, now_ns: u64) {
        if p.pid != pid {
            return;
        }
        let loops = usize::from(p.loops).min(MAX_LOOPS);
        let first = self.first_ns.is_none() || usize::from(self.loops) != loops;
        self.first_ns.get_or_insert(now_ns);
        self.loops = loops as u8;
        for k in 0..loops {
            if first || p.wakeups[k] != self.counts[k] {
                self.counts[k] = p.wakeups[k];
                self.moved_ns[k] = now_ns;
            }
        }
    }

    /// Whether the incarnation started at `started_ns` is hung at `now_ns`.
    pub fn hang(&self, now_ns: u64, started_ns: u64, policy: &RestartPolicy) -> Option<Hang> {
        if self.first_ns.is_none() {
            let waited_ns = now_ns.saturating_sub(started_ns);
            return (waited_ns > policy.startup_timeout_ns)
                .then_some(Hang::NoFirstReport { waited_ns });
        }
        (0..usize::from(self.loops))
            .map(|k| (k, now_ns.saturating_sub(self.moved_ns[k])))
            .filter(|&(_, stalled_ns)| stalled_ns > policy.hang_timeout_ns)
            .max_by_key(|&(_, stalled_ns)| stalled_ns)
            .map(|(k, stalled_ns)| Hang::Stalled {
                loop_index: k as u8,
                stalled_ns,
            })
    }
}

/// What happened to a service.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EventKind {
    /// Started (first time or restart).
    Started {
        /// Its pid.
        pid: u32,
        /// 0 for the first start.
        restart: u32,
    },
    /// Died without being asked to stop.
    Died {
        /// Its pid.
        pid: u32,
        /// Exit code, 128 + signal for a signal death.
        code: i32,
        /// When it will be restarted, if it will.
        restart_in_ms: Option<u64>,
    },
    /// Its progress stalled (or never began): it was killed with SIGKILL, and its death
    /// follows as a `Died` event.
    Hung {
        /// Its pid.
        pid: u32,
        /// Why it counts as hung.
        why: Hang,
    },
    /// The restart intensity was exceeded: the stack stops.
    GaveUp {
        /// Why.
        reason: String,
    },
}

/// A supervisor event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Event {
    /// `CLOCK_MONOTONIC` time.
    pub t_ns: u64,
    /// The service.
    pub service: String,
    /// What.
    pub kind: EventKind,
}

impl Event {
    fn json(&self) -> serde_json::Value {
        let mut v = serde_json::json!({"t_ns": self.t_ns, "service": self.service});
        let o = v.as_object_mut().expect("an object");
        match &self.kind {
            EventKind::Started { pid, restart } => {
                o.insert("event".into(), "started".into());
                o.insert("pid".into(), (*pid).into());
                o.insert("restart".into(), (*restart).into());
            }
            EventKind::Died {
                pid,
                code,
                restart_in_ms,
            } => {
                o.insert("event".into(), "died".into());
                o.insert("pid".into(), (*pid).into());
                o.insert("code".into(), (*code).into());
                o.insert("restart_in_ms".into(), serde_json::json!(restart_in_ms));
            }
            EventKind::Hung { pid, why } => {
                o.insert("event".into(), "hung".into());
                o.insert("pid".into(), (*pid).into());
                match why {
                    Hang::NoFirstReport { waited_ns } => {
                        o.insert("why".into(), "no first progress report".into());
                        o.insert("waited_ms".into(), (waited_ns / 1_000_000).into());
                    }
                    Hang::Stalled {
                        loop_index,
                        stalled_ns,
                    } => {
                        o.insert("why".into(), "progress stalled".into());
                        o.insert("loop".into(), (*loop_index).into());
                        o.insert("stalled_ms".into(), (stalled_ns / 1_000_000).into());
                    }
                }
            }
            EventKind::GaveUp { reason } => {
                o.insert("event".into(), "gave-up".into());
                o.insert("reason".into(), reason.clone().into());
            }
        }
        v
    }
}

/// The services of a stack, in start order.
pub fn service_list(config: &StackConfig) -> Vec<Service> {
    let mut list = vec![Service::new("field-sim", "field-sim", None)];
    for r in &config.robots {
        list.push(Service::new(
            &format!("srp-tx-{}", r.id),
            "srp-tx",
            Some(r.id),
        ));
    }
    for (name, bin) in [
        ("control", "control"),
        ("strategy", "strategy"),
        ("vision", "vision"),
    ] {
        list.push(Service::new(name, bin, None));
    }
    list
}

/// The command that starts the binary `exe` as a child of the launcher named `name`: with
/// `--config` and `--out`, no stdin, stdout and stderr appended to `DIR/logs/<name>.log`, in
/// its own process group, told the launcher's pid and log levels, and with SIGCONT as its
/// parent-death signal.
pub fn child_command(
    exe: &Path,
    config_file: &Path,
    out: &Path,
    name: &str,
) -> anyhow::Result<Command> {
    if !exe.exists() {
        bail!(
            "{} is missing: build the whole workspace first (cargo build --release --workspace)",
            exe.display()
        );
    }
    let log_dir = out.join("logs");
    runtime::report::create_private_dir(&log_dir)?;
    let log = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log_dir.join(format!("{name}.log")))?;
    let mut cmd = Command::new(exe);
    cmd.arg("--config")
        .arg(config_file)
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .process_group(0);
    // A child must not outlive the launcher, even a SIGSTOPped one: if soccer dies (even
    // by kill -9), the kernel sends the child SIGCONT, which resumes it, and its handler
    // sees its parent gone and stops as on Ctrl-C (runtime::signals).
    let parent = std::process::id() as libc::pid_t;
    cmd.env(runtime::signals::LAUNCHER_PID_ENV, parent.to_string())
        .envs(runtime::logger::child_env());
    for var in crate::systemd::NOTIFY_ENV {
        cmd.env_remove(var);
    }
    // SAFETY: prctl, getppid and _exit are async-signal-safe; nothing is allocated.
    unsafe {
        cmd.pre_exec(move || {
            libc::prctl(
                libc::PR_SET_PDEATHSIG,
                runtime::signals::LAUNCHER_DIED as libc::c_ulong,
            );
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    Ok(cmd)
}

impl Service {
    fn new(name: &str, binary: &'static str, robot: Option<u8>) -> Service {
        Service {
            name: name.to_string(),
            binary,
            robot,
            child: None,
            pid: 0,
            exit_code: None,
            cpu: CpuUse::default(),
            stopping: false,
            restarts: 0,
            restart_at: None,
            started_ns: 0,
            liveness: Liveness::default(),
            killed_hung: false,
            recent: VecDeque::new(),
        }
    }

    fn spawn(&mut self, bin_dir: &Path, config_file: &Path, out: &Path) -> anyhow::Result<()> {
        let exe = bin_dir.join(self.binary);
        let mut cmd = child_command(&exe, config_file, out, &self.name)?;
        if let Some(id) = self.robot {
            cmd.arg("--robot").arg(id.to_string());
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start {}", exe.display()))?;
        self.pid = child.id();
        self.child = Some(child);
        self.exit_code = None;
        self.stopping = false;
        self.restart_at = None;
        self.started_ns = monotonic_ns();
        self.liveness = Liveness::default();
        self.killed_hung = false;
        Ok(())
    }

    /// Reaps the child if it exited; true if it did just now.
    pub fn reap(&mut self) -> bool {
        let reaped = try_reap(&mut self.child);
        self.reaped(reaped)
    }

    fn reaped(&mut self, reaped: Option<(i32, CpuUse)>) -> bool {
        let Some((code, cpu)) = reaped else {
            return false;
        };
        self.exit_code = Some(code);
        self.cpu.add(cpu);
        true
    }

    /// Sends `sig` to the service's process group (nothing if it is not running).
    pub fn signal(&mut self, sig: libc::c_int) {
        if self.child.is_some() {
            // SAFETY: signalling our own child's process group; the child is not reaped yet,
            // so its pid cannot have been reused.
            unsafe { libc::kill(-(self.pid as i32), sig) };
        }
    }

    /// Whether the process is running (not reaped).
    pub fn running(&self) -> bool {
        self.child.is_some()
    }
}

/// Stops the services of `group` (names or binary names): SIGTERM, wait until `deadline`
/// (`CLOCK_MONOTONIC`), then SIGKILL; every child is reaped.
pub fn stop_group(services: &mut [Service], group: &[&str], deadline: u64) {
    let selected = |s: &Service| group.iter().any(|g| s.name == *g || s.binary == *g);
    for s in services.iter_mut().filter(|s| selected(s)) {
        s.stopping = true;
        s.restart_at = None;
        s.signal(libc::SIGTERM);
    }
    loop {
        let mut alive = 0;
        for s in services.iter_mut().filter(|s| selected(s)) {
            s.reap();
            if s.child.is_some() {
                alive += 1;
            }
        }
        if alive == 0 {
            return;
        }
        if monotonic_ns() >= deadline {
            for s in services.iter_mut().filter(|s| selected(s)) {
                if s.child.is_some() {
                    log::warn!("{} did not stop in time; killing it", s.name);
                    s.signal(libc::SIGKILL);
                    let reaped = reap_blocking(&mut s.child);
                    s.reaped(reaped);
                }
            }
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The restart policy of [`SupervisionSection`], in nanoseconds.
#[derive(Debug, Clone, Copy)]
pub struct RestartPolicy {
    /// Restarts allowed within `window_ns`.
    pub max_restarts: u32,
    /// The intensity window.
    pub window_ns: u64,
    /// First back-off.
    pub backoff_initial_ns: u64,
    /// Back-off cap.
    pub backoff_max_ns: u64,
    /// A loop that did not move for this long is hung.
    pub hang_timeout_ns: u64,
    /// No first progress report this long after the start: hung.
    pub startup_timeout_ns: u64,
}

impl RestartPolicy {
    /// From the config section.
    pub fn from_config(s: &SupervisionSection) -> RestartPolicy {
        let ns = |ms: f64| (ms * 1e6) as u64;
        RestartPolicy {
            max_restarts: s.max_restarts,
            window_ns: (s.within_s * 1e9) as u64,
            backoff_initial_ns: ns(s.backoff_initial_ms),
            backoff_max_ns: ns(s.backoff_max_ms),
            hang_timeout_ns: ns(s.hang_timeout_ms),
            startup_timeout_ns: ns(s.startup_timeout_ms),
        }
    }

    /// The back-off before a restart of a service that was restarted `recent` times within
    /// the window already: initial × 2^recent, capped.
    pub fn backoff_ns(&self, recent: usize) -> u64 {
        let factor = 1u64 << recent.min(20);
        self.backoff_initial_ns
            .saturating_mul(factor)
            .min(self.backoff_max_ns)
    }
}

/// Every restart of the stack within the intensity window: decides whether one more is
/// allowed.
#[derive(Debug, Default)]
pub struct Intensity {
    restarts: VecDeque<u64>,
}

impl Intensity {
    /// Records a restart at `now_ns`; false if it exceeds the policy (more than
    /// `max_restarts` within the window).
    pub fn allow(&mut self, policy: &RestartPolicy, now_ns: u64) -> bool {
        while self
            .restarts
            .front()
            .is_some_and(|t| now_ns.saturating_sub(*t) > policy.window_ns)
        {
            self.restarts.pop_front();
        }
        if self.restarts.len() >= policy.max_restarts as usize {
            return false;
        }
        self.restarts.push_back(now_ns);
        true
    }

    /// Restarts within the window as of the last [`Intensity::allow`].
    pub fn recent(&self) -> usize {
        self.restarts.len()
    }
}

/// One running stack's processes under supervision.
pub struct Stack {
    /// The services, in start order.
    pub services: Vec<Service>,
    bins: PathBuf,
    config_file: PathBuf,
    out: PathBuf,
    policy: RestartPolicy,
    intensity: Intensity,
    events_log: Option<fs::File>,
    /// Why appending to the events log failed (it is not appended to after that).
    pub events_log_error: Option<String>,
    /// Every event so far.
    pub events: Vec<Event>,
    /// `proc/stack.ready` was written: every service has its ports.
    pub assembled: bool,
    prefix: String,
    /// The progress subscriptions, one per service, while the stack runs.
    watch: Option<Watch>,
}

/// The supervisor's own node and its subscription to every service's progress reports.
struct Watch {
    subs: Vec<Subscriber<Progress>>,
    _ipc: Ipc,
}

impl Watch {
    fn new(prefix: &str, services: &[Service]) -> anyhow::Result<Watch> {
        let ipc = Ipc::new(prefix, &format!("supervisor-{}", std::process::id()))?;
        let subs = services
            .iter()
            .map(|s| ipc.subscriber::<Progress>(&names::progress(&s.name), Qos::STATE))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Watch { subs, _ipc: ipc })
    }
}

impl Stack {
    /// A stack of `config`'s services, not started; `config_file` is what the services read.
    pub fn new(
        config: &StackConfig,
        bins: PathBuf,
        config_file: PathBuf,
        out: PathBuf,
    ) -> anyhow::Result<Stack> {
        let events_log = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(out.join(EVENTS_FILE))
            .with_context(|| format!("cannot open {}", out.join(EVENTS_FILE).display()))?;
        Ok(Stack {
            services: service_list(config),
            bins,
            config_file,
            out,
            policy: RestartPolicy::from_config(&config.supervision),
            intensity: Intensity::default(),
            events_log: Some(events_log),
            events_log_error: None,
            events: Vec::new(),
            assembled: false,
            prefix: config.stack.prefix.clone(),
            watch: None,
        })
    }

    fn record(&mut self, service: &str, kind: EventKind) {
        let e = Event {
            t_ns: monotonic_ns(),
            service: service.to_string(),
            kind,
        };
        if let Some(f) = self.events_log.as_mut() {
            // One write per line: a crash leaves whole lines, and a full disk a line cut
            // short, which is cut off.
            let line = format!("{}\n", e.json());
            let whole = f.metadata().map(|m| m.len());
            if let Err(err) = f.write_all(line.as_bytes()) {
                if let Ok(len) = whole {
                    let _ = f.set_len(len);
                }
                log::warn!("cannot append to {EVENTS_FILE}: {err}; events no longer logged");
                self.events_log = None;
                self.events_log_error = Some(err.to_string());
            }
        }
        self.events.push(e);
    }

    /// Starts every service, in order.
    pub fn start_all(&mut self) -> anyhow::Result<()> {
        // Readiness files of an earlier run (or incarnation) into the same folder would
        // announce this stack assembled before it is.
        let proc_dir = self.out.join("proc");
        runtime::report::create_private_dir(&proc_dir)?;
        for entry in fs::read_dir(&proc_dir)?.flatten() {
            if entry.path().extension().is_some_and(|e| e == "ready") {
                fs::remove_file(entry.path())?;
            }
        }
        self.assembled = false;
        if self.watch.is_none() {
            // Subscribed before anyone starts, so no first report is missed.
            self.watch = Some(Watch::new(&self.prefix, &self.services)?);
        }
        for i in 0..self.services.len() {
            self.start(i)?;
            if self.services[i].name == "field-sim" {
                // The world creates the robots' link endpoints; give it a moment.
                std::thread::sleep(Duration::from_millis(150));
            }
        }
        Ok(())
    }

    fn start(&mut self, i: usize) -> anyhow::Result<()> {
        let (bins, cfg, out) = (&self.bins, &self.config_file, &self.out);
        self.services[i].spawn(bins, cfg, out)?;
        let s = &self.services[i];
        let (name, pid, restart) = (s.name.clone(), s.pid, s.restarts);
        self.record(&name, EventKind::Started { pid, restart });
        Ok(())
    }

    /// Index of the service named `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.services.iter().position(|s| s.name == name)
    }

    /// Sends `sig` to the service named `name`; false if there is none running.
    pub fn signal(&mut self, name: &str, sig: libc::c_int) -> bool {
        match self.index(name) {
            Some(i) if self.services[i].running() => {
                self.services[i].signal(sig);
                true
            }
            _ => false,
        }
    }

    /// Records the death of `name` that will not be restarted and the stack's giving up;
    /// returns `reason`.
    fn give_up(&mut self, name: &str, pid: u32, code: i32, reason: String) -> String {
        self.record(
            name,
            EventKind::Died {
                pid,
                code,
                restart_in_ms: None,
            },
        );
        self.record(
            name,
            EventKind::GaveUp {
                reason: reason.clone(),
            },
        );
        reason
    }

    /// Reads every service's progress reports and kills (SIGKILL) the ones that are hung;
    /// their deaths are then reaped and restarted like any other.
    fn check_liveness(&mut self, now: u64) {
        let Some(watch) = self.watch.as_ref() else {
            return;
        };
        let mut hung = Vec::new();
        for (s, sub) in self.services.iter_mut().zip(&watch.subs) {
            while let Ok(Some(p)) = sub.next() {
                s.liveness.observe(&p, s.pid, now);
            }
            if !s.running() || s.stopping || s.killed_hung {
                continue;
            }
            if let Some(why) = s.liveness.hang(now, s.started_ns, &self.policy) {
                hung.push((s.name.clone(), s.pid, why));
                s.signal(libc::SIGKILL);
                // One kill per incarnation: its death is reaped next, and restarted.
                s.killed_hung = true;
            }
        }
        for (name, pid, why) in hung {
            log::warn!("{name} (pid {pid}) is hung ({why:?}); killing it");
            self.record(&name, EventKind::Hung { pid, why });
        }
    }

    /// Reaps what died, kills what hangs, schedules restarts and starts what is due. `Err`
    /// with the reason when the restart intensity is exceeded or a restart cannot be spawned.
    pub fn poll(&mut self) -> Result<(), String> {
        let now = monotonic_ns();
        self.check_liveness(now);
        for i in 0..self.services.len() {
            let s = &mut self.services[i];
            if !s.reap() || s.stopping {
                continue;
            }
            let (name, pid, code) = (s.name.clone(), s.pid, s.exit_code.unwrap_or(-1));
            if code == EXIT_BAD_CONFIG {
                // A bad config does not get better by restarting.
                let reason = format!(
                    "{name} (pid {pid}) refused its config (exit code {code}); see {}/logs/{name}.log",
                    self.out.display()
                );
                return Err(self.give_up(&name, pid, code, reason));
            }
            if !self.intensity.allow(&self.policy, now) {
                let reason = format!(
                    "restart intensity exceeded: {name} (pid {pid}) exited with code {code}, \
                     and {} restarts within {:.0} s is the limit (supervision.max_restarts); \
                     see {}/logs/{name}.log",
                    self.policy.max_restarts,
                    self.policy.window_ns as f64 * 1e-9,
                    self.out.display()
                );
                return Err(self.give_up(&name, pid, code, reason));
            }
            let s = &mut self.services[i];
            while s
                .recent
                .front()
                .is_some_and(|t| now.saturating_sub(*t) > self.policy.window_ns)
            {
                s.recent.pop_front();
            }
            let wait = self.policy.backoff_ns(s.recent.len());
            s.recent.push_back(now);
            s.restart_at = Some(now + wait);
            log::warn!(
                "{name} (pid {pid}) exited with code {code}; restarting it in {} ms",
                wait / 1_000_000
            );
            self.record(
                &name,
                EventKind::Died {
                    pid,
                    code,
                    restart_in_ms: Some(wait / 1_000_000),
                },
            );
        }
        for i in 0..self.services.len() {
            if self.services[i].restart_at.is_some_and(|t| now >= t) {
                self.services[i].restarts += 1;
                if let Err(e) = self.start(i) {
                    return Err(format!("cannot restart {}: {e:#}", self.services[i].name));
                }
            }
        }
        if !self.assembled
            && self
                .services
                .iter()
                .all(|s| ready_file(&self.out, &s.name).exists())
        {
            // Every service has its ports: from here on nobody joins, and each service's
            // steady state may begin (runtime::service::WarmUp).
            let path = self.out.join("proc").join(STACK_READY);
            if let Err(e) = runtime::report::write_atomic(&path, b"") {
                return Err(format!("cannot write {}: {e}", path.display()));
            }
            self.assembled = true;
        }
        Ok(())
    }

    /// Whether every service is alive by the liveness check at `now_ns`: running, its
    /// first progress report in, and none of its loops stalled (a service being restarted,
    /// or one that is starting, is not alive yet). What the systemd watchdog reports.
    pub fn all_alive(&self, now_ns: u64) -> bool {
        self.services.iter().all(|s| {
            s.running()
                && !s.killed_hung
                && s.liveness.first_ns.is_some()
                && s.liveness
                    .hang(now_ns, s.started_ns, &self.policy)
                    .is_none()
        })
    }

    /// Sends `sig` to every running service.
    pub fn signal_all(&mut self, sig: libc::c_int) {
        for s in &mut self.services {
            s.signal(sig);
        }
    }

    /// The ordered stop, begun at `since_ns`: the producers of commands first, then the
    /// transmitters (they send stop frames before closing their links), then the world, each
    /// group given until its share of [`STOP_DEADLINE`] after `since_ns`; whatever is left
    /// at the deadline is killed with SIGKILL. Every child is reaped. Returns the time from
    /// `since_ns` to the last child reaped.
    pub fn stop_all(&mut self, since_ns: u64) -> Duration {
        // A stalled (SIGSTOPped) service cannot act on SIGTERM.
        self.signal_all(libc::SIGCONT);
        let share = STOP_DEADLINE.as_nanos() as u64 / 3;
        stop_group(
            &mut self.services,
            &["vision", "strategy", "control"],
            since_ns + share,
        );
        stop_group(&mut self.services, &["srp-tx"], since_ns + 2 * share);
        stop_group(&mut self.services, &["field-sim"], since_ns + 3 * share);
        // Nobody is left to report progress.
        self.watch = None;
        Duration::from_nanos(monotonic_ns().saturating_sub(since_ns))
    }

    /// `kill -9` of every service at once, every child reaped; nothing is restarted.
    pub fn kill_all(&mut self) {
        for s in &mut self.services {
            s.stopping = true;
            s.restart_at = None;
            s.signal(libc::SIGKILL);
        }
        for i in 0..self.services.len() {
            let s = &mut self.services[i];
            if let Some(c) = s.child.as_mut() {
                let _ = c.wait();
            }
            if s.reap() {
                let (name, pid, code) = (s.name.clone(), s.pid, s.exit_code.unwrap_or(-1));
                self.record(
                    &name,
                    EventKind::Died {
                        pid,
                        code,
                        restart_in_ms: None,
                    },
                );
            }
        }
    }
}

#[cfg(test)]
mod tests;
