//! `soccer run`: launch, supervise, stop, summarise.

use std::fs;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context as _};
use runtime::config::{OpponentKind, StackConfig, EXIT_BAD_CONFIG};
use runtime::ipc::{Ipc, Qos};
use runtime::service::{ready_file, STACK_READY};
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{Detections, GameState, GroundTruth};

use crate::evaluate::Evaluator;
use crate::summary;

/// Arguments of `soccer run`.
#[derive(Debug)]
pub struct RunArgs {
    /// The config file.
    pub config: PathBuf,
    /// Stop after this long.
    pub duration_s: Option<f64>,
    /// Opponent override.
    pub opponent: Option<String>,
    /// Report folder.
    pub out: Option<PathBuf>,
    /// Prefix override.
    pub prefix: Option<String>,
}

/// File in the stack's runtime folder (`<run_dir>/<prefix>/`) naming the report folder of
/// the stack's current (or last) run.
pub const RUN_DIR_FILE: &str = "run-dir";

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
    /// Whether it was asked to stop.
    pub stopping: bool,
    /// Restarts so far.
    pub restarts: u32,
}

/// Runs `soccer run`; returns the exit code.
pub fn run_command(args: RunArgs) -> i32 {
    let mut config = match StackConfig::load(&args.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_CONFIG;
        }
    };
    if let Some(o) = &args.opponent {
        match OpponentKind::parse(o) {
            Some(k) => config.game.opponent = k,
            None => {
                eprintln!("error: --opponent {o:?}: expected still, basic or rule-based");
                return EXIT_BAD_CONFIG;
            }
        }
    }
    if let Some(p) = &args.prefix {
        config.stack.prefix = p.clone();
    }
    if let Err(e) = config.validate(&args.config) {
        eprintln!("error: {e}");
        return EXIT_BAD_CONFIG;
    }
    if let Err(e) = strategy::deploy::check(&config) {
        eprintln!("error: {}: {e}", args.config.display());
        return EXIT_BAD_CONFIG;
    }
    if let Some(d) = args.duration_s {
        if !(d.is_finite() && d > 0.0) {
            eprintln!("error: --duration {d}: must be a positive number of seconds");
            return EXIT_BAD_CONFIG;
        }
    }
    runtime::signals::install();
    match run(&config, &args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            1
        }
    }
}

fn bin_dir() -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the soccer executable")?;
    Ok(exe
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".")))
}

/// Holds the stack's lock file: one stack per prefix.
struct StackLock {
    _file: fs::File,
}

fn lock_stack(dir: &Path, prefix: &str) -> anyhow::Result<StackLock> {
    use std::io::Write;
    use std::os::unix::io::AsRawFd;
    let path = dir.join("lock");
    let mut file = fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .read(true)
        .open(&path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    // SAFETY: flock on a file descriptor we own.
    let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if rc != 0 {
        let holder = fs::read_to_string(&path).unwrap_or_default();
        bail!(
            "a stack with prefix {prefix:?} is already running (pid {}); stop it or pass --prefix OTHER",
            holder.trim()
        );
    }
    file.set_len(0)?;
    write!(file, "{}", std::process::id())?;
    Ok(StackLock { _file: file })
}

fn default_out() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from(format!("out/run-{secs}"))
}

fn service_list(config: &StackConfig) -> Vec<Service> {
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

impl Service {
    fn new(name: &str, binary: &'static str, robot: Option<u8>) -> Service {
        Service {
            name: name.to_string(),
            binary,
            robot,
            child: None,
            pid: 0,
            exit_code: None,
            stopping: false,
            restarts: 0,
        }
    }

    fn spawn(&mut self, bin_dir: &Path, config_file: &Path, out: &Path) -> anyhow::Result<()> {
        let exe = bin_dir.join(self.binary);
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
            .open(log_dir.join(format!("{}.log", self.name)))?;
        let mut cmd = Command::new(&exe);
        cmd.arg("--config")
            .arg(config_file)
            .arg("--out")
            .arg(out)
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .process_group(0);
        if let Some(id) = self.robot {
            cmd.arg("--robot").arg(id.to_string());
        }
        // A child must not outlive the launcher: if soccer dies (even by kill -9), the kernel
        // sends the child SIGTERM and it stops as on Ctrl-C.
        let parent = std::process::id() as libc::pid_t;
        // SAFETY: prctl, getppid and _exit are async-signal-safe; nothing is allocated.
        unsafe {
            cmd.pre_exec(move || {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start {}", exe.display()))?;
        self.pid = child.id();
        self.child = Some(child);
        self.exit_code = None;
        self.stopping = false;
        Ok(())
    }

    /// Reaps the child if it exited; true if it did just now.
    fn reap(&mut self) -> bool {
        let Some(child) = self.child.as_mut() else {
            return false;
        };
        match child.try_wait() {
            Ok(Some(status)) => {
                use std::os::unix::process::ExitStatusExt;
                self.exit_code = Some(
                    status
                        .code()
                        .unwrap_or_else(|| 128 + status.signal().unwrap_or(0)),
                );
                self.child = None;
                true
            }
            _ => false,
        }
    }

    fn signal(&mut self, sig: libc::c_int) {
        if self.child.is_some() {
            // SAFETY: signalling our own child's process group; the child is not reaped yet,
            // so its pid cannot have been reused.
            unsafe { libc::kill(-(self.pid as i32), sig) };
        }
    }
}

/// Stops the services in `names` order groups: SIGTERM, wait up to `grace`, then SIGKILL;
/// every child is reaped.
fn stop_group(services: &mut [Service], group: &[&str], grace: Duration) {
    let selected = |s: &Service| group.iter().any(|g| s.name == *g || s.binary == *g);
    for s in services.iter_mut().filter(|s| selected(s)) {
        s.stopping = true;
        s.signal(libc::SIGTERM);
    }
    let deadline = monotonic_ns() + grace.as_nanos() as u64;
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
                    eprintln!(
                        "warning: {} did not stop within {grace:?}; killing it",
                        s.name
                    );
                    s.signal(libc::SIGKILL);
                    if let Some(c) = s.child.as_mut() {
                        let _ = c.wait();
                    }
                    s.reap();
                    if s.exit_code.is_none() {
                        s.exit_code = Some(128 + libc::SIGKILL);
                    }
                    s.child = None;
                }
            }
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn run(config: &StackConfig, args: &RunArgs) -> anyhow::Result<i32> {
    let prefix = config.stack.prefix.clone();
    let out = args.out.clone().unwrap_or_else(default_out);
    runtime::report::create_private_dir(&out)
        .with_context(|| format!("cannot create {}", out.display()))?;
    let stack_dir = config.stack_dir();
    runtime::report::create_private_dir(&stack_dir)
        .with_context(|| format!("cannot create {}", stack_dir.display()))?;
    let _lock = lock_stack(&stack_dir, &prefix)?;
    // We hold the lock, so nothing of this stack is alive: whatever is left is stale (a run
    // killed with kill -9).
    let stale = runtime::ipc::remove_stack_resources(&prefix);
    if stale > 0 {
        eprintln!("removed {stale} stale iceoryx2 files of stack {prefix:?}");
    }
    // Readiness files of an earlier run into the same folder would announce this stack
    // assembled before it is.
    let proc_dir = out.join("proc");
    runtime::report::create_private_dir(&proc_dir)?;
    for entry in fs::read_dir(&proc_dir)?.flatten() {
        if entry.path().extension().is_some_and(|e| e == "ready") {
            fs::remove_file(entry.path())?;
        }
    }
    // Where this stack reports, for `soccer top` and other tools that attach by prefix.
    runtime::report::write_atomic(
        &stack_dir.join(RUN_DIR_FILE),
        out.canonicalize()
            .unwrap_or(out.clone())
            .as_os_str()
            .as_encoded_bytes(),
    )?;
    let config_file = out.join("stack.toml");
    runtime::report::write_atomic(&config_file, toml::to_string(config)?.as_bytes())?;

    let bins = bin_dir()?;
    let mut services = service_list(config);
    let started = monotonic_ns();
    let result = supervise(config, args, &bins, &config_file, &out, &mut services);

    // Ordered stop: the producers of commands first, then the transmitters (they send stop
    // frames before closing their links), then the world.
    stop_group(
        &mut services,
        &["vision", "strategy", "control"],
        Duration::from_millis(600),
    );
    stop_group(&mut services, &["srp-tx"], Duration::from_millis(600));
    stop_group(&mut services, &["field-sim"], Duration::from_millis(600));
    let wall_s = (monotonic_ns() - started) as f64 * 1e-9;
    let removed = runtime::ipc::remove_stack_resources(&prefix);
    let leftover = runtime::ipc::stack_resources(&prefix).len();

    let (outcome, evaluation, last_game) = result?;
    let mut s = summary::build(summary::Inputs {
        config,
        out: &out,
        wall_s,
        services: &services,
        vision_error: evaluation,
        last_game,
        outcome: &outcome,
        iceoryx2_files_removed: removed,
        iceoryx2_files_left: leftover,
    });
    let latency = match crate::latency_report::run_report(&out) {
        Ok(r) => Some(r),
        Err(e) => {
            eprintln!("warning: latency report: {e}");
            None
        }
    };
    if let (Some(r), Some(obj)) = (&latency, s.as_object_mut()) {
        let mut l = r.summary_json();
        let loops = l.as_object_mut().and_then(|m| m.remove("loops"));
        obj.insert("loops".into(), loops.unwrap_or_default());
        obj.insert("latency_us".into(), l);
    }
    runtime::report::write_json_atomic(&out.join("summary.json"), &s)?;
    summary::print(&s, &out);
    if let Some(r) = &latency {
        print!("{}", r.table());
    }
    Ok(if outcome.failed.is_some() { 1 } else { 0 })
}

/// How supervision ended.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Why the run was stopped early: a service that died.
    pub failed: Option<String>,
    /// Stopped by a signal (Ctrl-C).
    pub interrupted: bool,
}

type SuperviseResult = (Outcome, crate::evaluate::VisionError, Option<GameState>);

fn supervise(
    config: &StackConfig,
    args: &RunArgs,
    bins: &Path,
    config_file: &Path,
    out: &Path,
    services: &mut [Service],
) -> anyhow::Result<SuperviseResult> {
    let ipc = Ipc::new(&config.stack.prefix, "soccer")?;
    // The evaluator's inputs: created before the services so no frame is missed.
    let truth_sub = ipc.subscriber::<GroundTruth>(names::GROUND_TRUTH, Qos::STREAM)?;
    let det_sub = ipc.subscriber::<Detections>(names::DETECTIONS, Qos::STREAM)?;
    let game_sub = ipc.subscriber::<GameState>(names::GAME_STATE, Qos::STATE)?;
    let mut evaluator = Evaluator::new();
    let mut last_game = None;

    for s in services.iter_mut() {
        s.spawn(bins, config_file, out)?;
        if s.name == "field-sim" {
            // The world creates the robots' link endpoints; give it a moment.
            std::thread::sleep(Duration::from_millis(150));
        }
    }
    let start = monotonic_ns();
    let end = args
        .duration_s
        .map(|d| start.saturating_add((d * 1e9) as u64))
        .unwrap_or(u64::MAX);
    let mut outcome = Outcome::default();
    let mut stack_ready = false;
    eprintln!(
        "stack {:?} running: {} processes, opponent {}, report in {}{}",
        config.stack.prefix,
        services.len(),
        config.game.opponent.as_str(),
        out.display(),
        match args.duration_s {
            Some(d) => format!(", for {d} s"),
            None => ", until Ctrl-C".to_string(),
        }
    );
    while monotonic_ns() < end {
        if runtime::signals::requested() {
            outcome.interrupted = true;
            break;
        }
        while let Ok(Some(t)) = truth_sub.next() {
            evaluator.add_truth(t);
        }
        while let Ok(Some(d)) = det_sub.next() {
            evaluator.add_detection(&d);
        }
        if let Ok(Some((g, _))) = game_sub.latest() {
            last_game = Some(g);
        }
        for s in services.iter_mut() {
            if s.reap() {
                let why = format!(
                    "{} (pid {}) exited with code {} during the run; see {}/logs/{}.log",
                    s.name,
                    s.pid,
                    s.exit_code.unwrap_or(-1),
                    out.display(),
                    s.name
                );
                eprintln!("error: {why}");
                outcome.failed.get_or_insert(why);
            }
        }
        if outcome.failed.is_some() {
            break;
        }
        if !stack_ready && services.iter().all(|s| ready_file(out, &s.name).exists()) {
            // Every service has its ports: from here on nobody joins, and each service's
            // steady state may begin (runtime::service::WarmUp).
            runtime::report::write_atomic(&out.join("proc").join(STACK_READY), b"")?;
            stack_ready = true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // The steady state of every service ends before anyone leaves (while this process
    // still holds its ports, too).
    for s in services.iter_mut() {
        s.signal(runtime::signals::STACK_STOPPING);
    }
    // Drain what is left in the buffers.
    while let Ok(Some(t)) = truth_sub.next() {
        evaluator.add_truth(t);
    }
    while let Ok(Some(d)) = det_sub.next() {
        evaluator.add_detection(&d);
    }
    Ok((outcome, evaluator.result(), last_game))
}
