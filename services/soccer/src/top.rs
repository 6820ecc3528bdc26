//! `soccer top`: a live view of a running stack, refreshed each second.
//!
//! It attaches by prefix ([`crate::attach`]): the prefix's home names the launcher and the
//! run's report folder DIR. From there top reads two sources, both
//! without writing anything the stack uses:
//!
//! * the processes' latency interval logs `DIR/latency/<process>.hlog` (one histogram per
//!   hop and second), read incrementally from where the last refresh stopped: the newest
//!   interval of each hop gives p50/p99 and the count, the newest interval of each loop
//!   (`loop.*`) the overruns;
//! * the stack's state services over iceoryx2, as a node `top-<pid>` with subscribers only:
//!   game state (score, phase, match clock), simulator telemetry (physics steps, frames,
//!   the firmware's counters), control's status and each robot's link status. Rates are the
//!   change of a counter between two samples divided by the change of their timestamps.
//!
//! [`render`] turns a [`View`] into the screen's text; it is pure, so a test can check the
//! rows. `--once` prints one frame (after sampling for about a second, to have rates) and
//! exits; otherwise the frame is redrawn each second until `q`, Ctrl-C or the stack stops.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::io::{self, Read, Seek, SeekFrom, Write as _};
use std::path::{Path, PathBuf};
use std::time::Duration;

use runtime::config::{StackConfig, EXIT_BAD_CONFIG};
use runtime::ipc::{Ipc, Qos, Subscriber};
use runtime::latency::{Interval, LogContents, LOG_DIR, LOG_EXTENSION};
use shared_types::hops::{self, LOOP_PREFIX, PIPELINE};
use shared_types::services;
use shared_types::time::monotonic_ns;
use shared_types::{
    ControlMode, ControlStatus, GamePhase, GameState, LinkState, LinkStatus, SimTelemetry,
    MAX_TEAM_SIZE,
};

use crate::estop::EStopSender;

/// Arguments of `soccer top`.
#[derive(Debug, Clone)]
pub struct TopArgs {
    /// The stack config (for `run_dir` and `prefix`).
    pub config: PathBuf,
    /// Prefix override.
    pub prefix: Option<String>,
    /// Report folder override (default: the one the prefix's `run-dir` names).
    pub dir: Option<PathBuf>,
    /// Print one frame and exit.
    pub once: bool,
}

/// Time between two frames.
const REFRESH: Duration = Duration::from_secs(1);
/// How long the subscribers get to receive the services' last samples before the first
/// frame is sampled.
const SETTLE: Duration = Duration::from_millis(300);
/// A hop whose newest interval ended longer ago than this is marked stale.
const STALE_NS: u64 = 3_000_000_000;
/// Intervals of one tag in several logs (the five srp-tx) are merged if they ended within
/// this of the newest one; older ones belong to a process that stopped logging.
const SAME_INTERVAL_NS: u64 = 1_500_000_000;

/// Runs `soccer top`; returns the exit code (0 after `q`/Ctrl-C or when the stack stops,
/// 1 when no stack is running or attaching fails, 2 for a bad config).
pub fn top_command(args: TopArgs) -> i32 {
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
    let stack = match locate(&config, args.dir.as_deref()) {
        Ok(s) => s,
        Err(msg) => {
            eprintln!("{msg}");
            return 1;
        }
    };
    runtime::signals::install();
    match run(&stack, args.once) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

/// The running stack top attaches to.
type Stack = crate::attach::Running;

/// Finds the running stack, and that some of its services are up.
fn locate(config: &StackConfig, dir: Option<&Path>) -> Result<Stack, String> {
    let stack = crate::attach::locate(config, dir)?;
    if crate::attach::ready_processes(&stack.dir) == 0 {
        return Err(format!(
            "no stack {:?} is running: no process is ready in {} (is the stack still starting?)",
            stack.prefix,
            stack.dir.join("proc").display()
        ));
    }
    Ok(stack)
}

fn run(stack: &Stack, once: bool) -> Result<i32, runtime::ipc::IpcError> {
    let mut live = Live::attach(stack)?;
    let mut logs = Logs::new(stack.dir.join(LOG_DIR));
    let mut rates = RateBase::default();
    wait(SETTLE, None);
    live.poll();
    rates.update(&live);
    if once {
        wait(REFRESH, None);
        live.poll();
        logs.refresh();
        let view = build_view(stack, &live, &mut rates, &logs);
        print!("{}", render(&view));
        let _ = io::stdout().flush();
        return Ok(0);
    }
    let terminal = RawTerminal::enter();
    let keys = terminal.is_some();
    let mut out = io::stdout();
    loop {
        live.poll();
        logs.refresh();
        let view = build_view(stack, &live, &mut rates, &logs);
        // Only input processing is changed: output still turns `\n` into `\r\n`.
        let _ = write!(out, "\x1b[H\x1b[2J{}", render(&view));
        if keys {
            let _ = write!(out, "\nq quits, e emergency stop{}", live.estop_note);
        }
        let _ = out.flush();
        if runtime::prefix::launcher_pid(&stack.prefix).is_none() {
            drop(terminal);
            println!("\nstack {:?} stopped", stack.prefix);
            return Ok(0);
        }
        match wait(REFRESH, keys.then_some(libc::STDIN_FILENO)) {
            Some(Action::Quit) => break,
            Some(Action::EStop) => live.estop(stack),
            None if runtime::signals::requested() => break,
            None => {}
        }
    }
    drop(terminal);
    println!();
    Ok(0)
}

/// What a key does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Action {
    /// Leave top.
    Quit,
    /// Emergency stop of every robot (`e`).
    EStop,
}

/// The action of a key byte, if any.
fn action_for(byte: u8) -> Option<Action> {
    match byte {
        b'q' | b'Q' | 0x03 => Some(Action::Quit),
        b'e' | b'E' => Some(Action::EStop),
        _ => None,
    }
}

/// Sleeps `d`, in steps short enough to notice Ctrl-C; with `keys`, reads key bytes from
/// that descriptor meanwhile and returns the first key's action.
fn wait(d: Duration, keys: Option<libc::c_int>) -> Option<Action> {
    let end = monotonic_ns() + d.as_nanos() as u64;
    loop {
        let now = monotonic_ns();
        if now >= end || runtime::signals::requested() {
            return None;
        }
        let step_ms = ((end - now) / 1_000_000).clamp(1, 100) as libc::c_int;
        match keys {
            Some(fd) => {
                let mut pfd = libc::pollfd {
                    fd,
                    events: libc::POLLIN,
                    revents: 0,
                };
                // SAFETY: one valid pollfd.
                let n = unsafe { libc::poll(&mut pfd, 1, step_ms) };
                if n > 0 && pfd.revents & libc::POLLIN != 0 {
                    let mut buf = [0u8; 16];
                    // SAFETY: reading into a buffer we own, within its length.
                    let got = unsafe { libc::read(fd, buf.as_mut_ptr().cast(), buf.len()) };
                    if got > 0 {
                        if let Some(a) = buf[..got as usize].iter().find_map(|&b| action_for(b)) {
                            return Some(a);
                        }
                    }
                }
            }
            None => std::thread::sleep(Duration::from_millis(step_ms as u64)),
        }
    }
}

/// The terminal in non-canonical mode without echo (Ctrl-C still raises SIGINT), restored
/// when dropped.
struct RawTerminal {
    saved: libc::termios,
}

impl RawTerminal {
    /// Switches stdin's terminal, or returns `None` if stdin is not a terminal.
    fn enter() -> Option<RawTerminal> {
        let fd = libc::STDIN_FILENO;
        // SAFETY: isatty/tcgetattr/tcsetattr on stdin with a termios we own.
        unsafe {
            if libc::isatty(fd) != 1 {
                return None;
            }
            let mut saved: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(fd, &mut saved) != 0 {
                return None;
            }
            let mut raw = saved;
            raw.c_lflag &= !(libc::ICANON | libc::ECHO);
            raw.c_cc[libc::VMIN] = 0;
            raw.c_cc[libc::VTIME] = 0;
            if libc::tcsetattr(fd, libc::TCSANOW, &raw) != 0 {
                return None;
            }
            Some(RawTerminal { saved })
        }
    }
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        // SAFETY: restores the attributes read in `enter`.
        unsafe {
            libc::tcsetattr(libc::STDIN_FILENO, libc::TCSANOW, &self.saved);
        }
    }
}

/// The stack's state services, subscribed to read-only.
struct Live {
    game_sub: Subscriber<GameState>,
    telemetry_sub: Subscriber<SimTelemetry>,
    control_sub: Subscriber<ControlStatus>,
    link_subs: Vec<(u8, Subscriber<LinkStatus>)>,
    game: Option<GameState>,
    telemetry: Option<SimTelemetry>,
    control: Option<ControlStatus>,
    links: BTreeMap<u8, LinkStatus>,
    /// Created on the first `e`: a top that only watches holds no emergency-stop sender.
    estop: Option<EStopSender>,
    /// What the last `e` did, shown under the view.
    estop_note: String,
    _ipc: Ipc,
}

impl Live {
    fn attach(stack: &Stack) -> Result<Live, runtime::ipc::IpcError> {
        let ipc = Ipc::new(&stack.prefix, &format!("top-{}", std::process::id()))?;
        let mut link_subs = Vec::new();
        for r in &stack.config.robots {
            link_subs.push((
                r.id,
                ipc.subscriber::<LinkStatus>(&services::link_status(r.id), Qos::STATE)?,
            ));
        }
        Ok(Live {
            game_sub: ipc.subscriber(services::GAME_STATE, Qos::STATE)?,
            telemetry_sub: ipc.subscriber(services::SIM_TELEMETRY, Qos::STATE)?,
            control_sub: ipc.subscriber(services::CONTROL_STATUS, Qos::STATE)?,
            link_subs,
            game: None,
            telemetry: None,
            control: None,
            links: BTreeMap::new(),
            estop: None,
            estop_note: String::new(),
            _ipc: ipc,
        })
    }

    /// Sends the emergency stop and notes whether control confirmed it.
    fn estop(&mut self, stack: &Stack) {
        if self.estop.is_none() {
            match EStopSender::new(&self._ipc, &stack.config) {
                Ok(s) => self.estop = Some(s),
                Err(e) => {
                    self.estop_note = format!("   emergency stop NOT sent: {e}");
                    return;
                }
            }
        }
        let Some(sender) = self.estop.as_ref() else {
            return;
        };
        self.estop_note = match sender.stop_and_confirm(Duration::from_secs(1)) {
            Some(d) => format!(
                "   EMERGENCY STOP confirmed by control in {:.1} ms",
                d.as_secs_f64() * 1e3
            ),
            None => "   emergency stop NOT confirmed by control within 1 s".to_string(),
        };
    }

    /// Takes the newest sample of every service (a failed receive keeps the last one).
    fn poll(&mut self) {
        if let Ok(Some((v, _))) = self.game_sub.latest() {
            self.game = Some(v);
        }
        if let Ok(Some((v, _))) = self.telemetry_sub.latest() {
            self.telemetry = Some(v);
        }
        if let Ok(Some((v, _))) = self.control_sub.latest() {
            self.control = Some(v);
        }
        for (id, sub) in &self.link_subs {
            if let Ok(Some((v, _))) = sub.latest() {
                self.links.insert(*id, v);
            }
        }
    }
}

/// The samples of the previous frame, the base of the counter rates.
#[derive(Default)]
struct RateBase {
    telemetry: Option<SimTelemetry>,
    links: BTreeMap<u8, LinkStatus>,
    /// The last rates computed, kept while no newer sample arrived.
    physics: Option<f64>,
    frames: Option<f64>,
    link_frames: BTreeMap<u8, Option<f64>>,
}

/// `(now - before) / (t_now - t_before)` per second; `None` without time between them.
fn rate(before: u64, now: u64, t_before_ns: u64, t_now_ns: u64) -> Option<f64> {
    (t_now_ns > t_before_ns)
        .then(|| now.saturating_sub(before) as f64 * 1e9 / (t_now_ns - t_before_ns) as f64)
}

impl RateBase {
    /// Computes the rates from the base to `live`'s samples (where newer), then makes them
    /// the base.
    fn update(&mut self, live: &Live) {
        if let (Some(b), Some(n)) = (&self.telemetry, &live.telemetry) {
            if n.t_ns > b.t_ns {
                self.physics = rate(b.physics_steps, n.physics_steps, b.t_ns, n.t_ns);
                self.frames = rate(b.frames_rendered, n.frames_rendered, b.t_ns, n.t_ns);
            }
        }
        if live.telemetry.is_some() {
            self.telemetry = live.telemetry;
        }
        for (id, n) in &live.links {
            if let Some(b) = self.links.get(id) {
                if n.t_ns > b.t_ns {
                    self.link_frames
                        .insert(*id, rate(b.frames_sent, n.frames_sent, b.t_ns, n.t_ns));
                }
            }
            self.links.insert(*id, *n);
        }
    }
}

/// One log followed incrementally.
struct LogTail {
    path: PathBuf,
    /// Bytes consumed: up to the end of the last complete line.
    offset: u64,
    /// The last `#[BaseTime: …]` line consumed, and the `#[MonotonicBaseNs: …]` line after
    /// it: prepended to each new chunk so its intervals know their monotonic times.
    base_line: String,
    monotonic_line: String,
    /// The newest interval of each tag.
    last: BTreeMap<String, Interval>,
}

impl LogTail {
    fn new(path: PathBuf) -> LogTail {
        LogTail {
            path,
            offset: 0,
            base_line: String::new(),
            monotonic_line: String::new(),
            last: BTreeMap::new(),
        }
    }

    /// Reads the complete lines appended since the last call.
    fn refresh(&mut self) -> io::Result<()> {
        let mut file = fs::File::open(&self.path)?;
        let len = file.metadata()?.len();
        if len < self.offset {
            // Replaced or truncated: start over.
            *self = LogTail::new(self.path.clone());
        }
        file.seek(SeekFrom::Start(self.offset))?;
        let mut bytes = Vec::new();
        file.take(len - self.offset).read_to_end(&mut bytes)?;
        let Some(end) = bytes.iter().rposition(|&b| b == b'\n') else {
            return Ok(());
        };
        let chunk = &bytes[..=end];
        self.offset += chunk.len() as u64;
        let mut text = Vec::with_capacity(chunk.len() + 256);
        text.extend_from_slice(self.base_line.as_bytes());
        text.extend_from_slice(self.monotonic_line.as_bytes());
        text.extend_from_slice(chunk);
        for line in chunk.split_inclusive(|&b| b == b'\n') {
            if line.starts_with(b"#[BaseTime: ") {
                self.base_line = String::from_utf8_lossy(line).into_owned();
                self.monotonic_line.clear();
            } else if line.starts_with(b"#[MonotonicBaseNs: ") {
                self.monotonic_line = String::from_utf8_lossy(line).into_owned();
            }
        }
        let contents = LogContents::parse(&self.path, &text);
        for (tag, mut intervals) in contents.tags {
            if let Some(i) = intervals.pop() {
                self.last.insert(tag, i);
            }
        }
        Ok(())
    }
}

/// Every log in `DIR/latency/`, by process name.
struct Logs {
    dir: PathBuf,
    tails: BTreeMap<String, LogTail>,
}

impl Logs {
    fn new(dir: PathBuf) -> Logs {
        Logs {
            dir,
            tails: BTreeMap::new(),
        }
    }

    /// Picks up new logs and reads what every log gained.
    fn refresh(&mut self) {
        if let Ok(entries) = fs::read_dir(&self.dir) {
            for e in entries.flatten() {
                let path = e.path();
                if path.extension().is_some_and(|x| x == LOG_EXTENSION) {
                    if let Some(stem) = path.file_stem().and_then(|s| s.to_str()) {
                        self.tails
                            .entry(stem.to_owned())
                            .or_insert_with(|| LogTail::new(path.clone()));
                    }
                }
            }
        }
        for tail in self.tails.values_mut() {
            // A log that cannot be read now keeps what it had.
            let _ = tail.refresh();
        }
    }

    /// The newest interval of `tag` of process `process`.
    fn last(&self, process: &str, tag: &str) -> Option<&Interval> {
        self.tails.get(process)?.last.get(tag)
    }

    /// The newest interval of `tag` merged over the logs that have it (only those that
    /// ended about together: a log that stopped is left out), and when it ended.
    fn last_merged(&self, tag: &str) -> Option<(hdrhistogram::Histogram<u64>, Option<u64>)> {
        let found: Vec<&Interval> = self
            .tails
            .values()
            .filter_map(|t| t.last.get(tag))
            .collect();
        let newest = found.iter().filter_map(|i| i.end_monotonic_ns()).max();
        let mut merged = runtime::latency::new_histogram::<u64>();
        merged.auto(true);
        let mut any = false;
        for i in found {
            let current = match (newest, i.end_monotonic_ns()) {
                (Some(n), Some(e)) => e + SAME_INTERVAL_NS >= n,
                _ => true,
            };
            if current {
                // Cannot fail: the target resizes.
                let _ = merged.add(&i.histogram);
                any = true;
            }
        }
        any.then_some((merged, newest))
    }

    /// Every tag of every log.
    fn tags(&self) -> std::collections::BTreeSet<&str> {
        self.tails
            .values()
            .flat_map(|t| t.last.keys().map(String::as_str))
            .collect()
    }
}

/// Samples in `h` at or above `threshold_ns`. For a loop's lateness that is the ticks that
/// woke a whole period late; the loops record with coordinated-omission correction, so a
/// tick late by k periods counts k (the ticks it missed).
fn count_at_least(h: &hdrhistogram::Histogram<u64>, threshold_ns: u64) -> u64 {
    h.iter_recorded()
        .filter(|v| v.value_iterated_to() >= threshold_ns)
        .map(|v| v.count_at_value())
        .sum()
}

/// A loop tag's period in this config.
fn loop_period_ns(config: &StackConfig, tag: &str) -> Option<u64> {
    let ms = |v: f64| (v * 1e6) as u64;
    match tag {
        hops::LOOP_PHYSICS => Some(1_000_000_000 / u64::from(config.physics.rate_hz.max(1))),
        hops::LOOP_CONTROL => Some(ms(config.control.tick_ms)),
        hops::LOOP_SRP_TX => Some(ms(config.srp.cycle_ms)),
        hops::LOOP_VISION_POLL => Some(ms(config.vision.poll_period_ms)),
        hops::LOOP_STRATEGY_POLL => Some(ms(config.strategy.poll_period_ms)),
        _ => None,
    }
    .filter(|&p| p > 0)
}

/// Overruns of `process`'s loops in their newest intervals, if it logs a loop.
fn loop_overruns(config: &StackConfig, logs: &Logs, process: &str) -> Option<u64> {
    let tail = logs.tails.get(process)?;
    let mut total = None;
    for (tag, interval) in tail.last.range(LOOP_PREFIX.to_owned()..) {
        if !tag.starts_with(LOOP_PREFIX) {
            break;
        }
        // An empty loop interval is a loop that does not run (vision's poll loop in event
        // mode): no overruns to show.
        if interval.histogram.is_empty() {
            continue;
        }
        if let Some(period) = loop_period_ns(config, tag) {
            *total.get_or_insert(0) += count_at_least(&interval.histogram, period);
        }
    }
    total
}

/// Samples per second of an interval.
fn interval_rate(i: &Interval) -> Option<f64> {
    let s = i.length.as_secs_f64();
    (s > 0.0).then(|| i.histogram.len() as f64 / s)
}

fn build_view(stack: &Stack, live: &Live, rates: &mut RateBase, logs: &Logs) -> View {
    rates.update(live);
    let config = &stack.config;
    let mut processes = vec![
        ProcessRow {
            name: "field-sim".into(),
            rate_per_s: rates.physics,
            counted: "physics steps",
            overruns: loop_overruns(config, logs, "field-sim"),
            overruns_total: live.telemetry.map(|t| t.physics_overruns),
        },
        ProcessRow {
            name: "field-sim".into(),
            rate_per_s: rates.frames,
            counted: "camera frames",
            overruns: None,
            overruns_total: None,
        },
    ];
    for (name, hop, counted) in [
        ("vision", hops::VISION, "frames"),
        ("strategy", hops::STRATEGY, "detections"),
        ("control", hops::CONTROL, "team commands"),
    ] {
        processes.push(ProcessRow {
            name: name.into(),
            rate_per_s: logs.last(name, hop).and_then(interval_rate),
            counted,
            overruns: loop_overruns(config, logs, name),
            overruns_total: None,
        });
    }
    for r in &config.robots {
        let name = format!("srp-tx-{}", r.id);
        processes.push(ProcessRow {
            rate_per_s: rates.link_frames.get(&r.id).copied().flatten(),
            counted: "SRP frames",
            overruns: loop_overruns(config, logs, &name),
            overruns_total: None,
            name,
        });
    }

    let now = monotonic_ns();
    let tags = logs.tags();
    let mut hop_names: Vec<&str> = PIPELINE
        .iter()
        .copied()
        .filter(|h| tags.contains(h))
        .collect();
    hop_names.extend(
        tags.iter()
            .copied()
            .filter(|t| !PIPELINE.contains(t) && !t.starts_with(LOOP_PREFIX) && !t.is_empty()),
    );
    let hops = hop_names
        .into_iter()
        .filter_map(|name| {
            let (h, end) = logs.last_merged(name)?;
            let nonempty = !h.is_empty();
            Some(HopRow {
                name: name.to_owned(),
                p50_ns: nonempty.then(|| h.value_at_quantile(0.50)),
                p99_ns: nonempty.then(|| h.value_at_quantile(0.99)),
                count: h.len(),
                stale: end.is_some_and(|e| now.saturating_sub(e) > STALE_NS),
            })
        })
        .collect();

    let robots = config
        .robots
        .iter()
        .map(|r| {
            let fw = live
                .telemetry
                .filter(|_| usize::from(r.id) < MAX_TEAM_SIZE)
                .map(|t| t.firmware[usize::from(r.id)]);
            RobotRow {
                id: r.id,
                link: live.links.get(&r.id).map(|l| LinkState::from_u8(l.state)),
                frames_per_s: rates.link_frames.get(&r.id).copied().flatten(),
                accepted: fw.map(|f| f.accepted),
                rejected: fw.map(|f| f.rejected_corrupt + f.rejected_foreign + f.rejected_stale),
                watchdog_stops: fw.map(|f| f.watchdog_stops),
            }
        })
        .collect();

    View {
        prefix: stack.prefix.clone(),
        dir: stack.dir.clone(),
        game: live.game.map(|g| GameView {
            clock_ms: g.match_clock_ms,
            phase: GamePhase::from_u8(g.phase),
            us: g.score_us,
            them: g.score_them,
        }),
        control: live.control.map(|c| ControlView {
            mode: ControlMode::from_u8(c.mode),
            in_play_mask: c.in_play_mask,
            link_up_mask: c.link_up_mask,
        }),
        processes,
        hops,
        robots,
    }
}

/// Everything one frame shows.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// The stack prefix.
    pub prefix: String,
    /// The run's report folder.
    pub dir: PathBuf,
    /// The referee's state, if one arrived.
    pub game: Option<GameView>,
    /// Control's status, if one arrived.
    pub control: Option<ControlView>,
    /// One row per process rate.
    pub processes: Vec<ProcessRow>,
    /// One row per hop with a log, in pipeline order.
    pub hops: Vec<HopRow>,
    /// One row per robot.
    pub robots: Vec<RobotRow>,
}

/// The referee's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GameView {
    /// Match clock.
    pub clock_ms: u64,
    /// Phase.
    pub phase: GamePhase,
    /// Goals for us.
    pub us: u32,
    /// Goals for them.
    pub them: u32,
}

/// Control's status.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlView {
    /// Mode.
    pub mode: ControlMode,
    /// Bit i: robot i in play.
    pub in_play_mask: u8,
    /// Bit i: robot i's link up.
    pub link_up_mask: u8,
}

/// One process rate.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessRow {
    /// Process name.
    pub name: String,
    /// Per second, if known.
    pub rate_per_s: Option<f64>,
    /// What the rate counts.
    pub counted: &'static str,
    /// Loop overruns in the newest logged second, if the process logs a loop.
    pub overruns: Option<u64>,
    /// Overruns since start, where the process publishes them.
    pub overruns_total: Option<u64>,
}

/// One hop's newest interval.
#[derive(Debug, Clone, PartialEq)]
pub struct HopRow {
    /// Hop name.
    pub name: String,
    /// Median, ns (`None` when the interval is empty).
    pub p50_ns: Option<u64>,
    /// 99th percentile, ns.
    pub p99_ns: Option<u64>,
    /// Samples in the interval.
    pub count: u64,
    /// The newest interval is more than a few seconds old (its process stopped logging).
    pub stale: bool,
}

/// One robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotRow {
    /// Robot id.
    pub id: u8,
    /// Its transmitter's link state, if one arrived.
    pub link: Option<LinkState>,
    /// SRP frames written per second.
    pub frames_per_s: Option<f64>,
    /// Frames the firmware accepted.
    pub accepted: Option<u64>,
    /// Frames the firmware rejected (corrupt, foreign, stale).
    pub rejected: Option<u64>,
    /// Watchdog stops.
    pub watchdog_stops: Option<u64>,
}

fn phase_name(p: GamePhase) -> &'static str {
    match p {
        GamePhase::PreGame => "pre-game",
        GamePhase::Kickoff => "kickoff",
        GamePhase::Play => "play",
        GamePhase::Stop => "stop",
        GamePhase::Halt => "halt",
    }
}

fn link_name(s: LinkState) -> &'static str {
    match s {
        LinkState::Disconnected => "disconnected",
        LinkState::Connecting => "connecting",
        LinkState::Connected => "connected",
        LinkState::Lost => "lost",
        LinkState::Backoff => "backoff",
    }
}

fn opt<T: ToString>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_else(|| "-".into())
}

fn opt_rate(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.1}")).unwrap_or_else(|| "-".into())
}

fn opt_us(ns: Option<u64>) -> String {
    ns.map(|v| format!("{:.1}", v as f64 / 1000.0))
        .unwrap_or_else(|| "-".into())
}

/// The frame's text: plain lines of at most 100 columns (the report folder's line aside).
pub fn render(v: &View) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "soccer top  stack {:?}  report {}",
        v.prefix,
        v.dir.display()
    );
    match &v.game {
        Some(g) => {
            let tenths = g.clock_ms / 100;
            let _ = write!(
                s,
                "match {}:{:02}.{}  phase {}  score: us {} - {} them",
                tenths / 600,
                tenths / 10 % 60,
                tenths % 10,
                phase_name(g.phase),
                g.us,
                g.them
            );
        }
        None => s.push_str("match -  phase -  score: -"),
    }
    if let Some(c) = &v.control {
        let _ = write!(
            s,
            "  control {} ({} in play, {} links up)",
            ControlMode::as_str(c.mode),
            c.in_play_mask.count_ones(),
            c.link_up_mask.count_ones()
        );
    }
    s.push_str("\n\n");

    let _ = writeln!(
        s,
        "{:<12} {:>8}  {:<15} {:>13} {:>14}",
        "process", "rate/s", "counting", "overruns/s", "overruns total"
    );
    for p in &v.processes {
        let _ = writeln!(
            s,
            "{:<12} {:>8}  {:<15} {:>13} {:>14}",
            p.name,
            opt_rate(p.rate_per_s),
            p.counted,
            opt(p.overruns),
            opt(p.overruns_total)
        );
    }
    s.push('\n');

    let _ = writeln!(
        s,
        "{:<20} {:>10} {:>10} {:>7}",
        "hop", "p50 µs", "p99 µs", "count"
    );
    if v.hops.is_empty() {
        s.push_str("(no latency intervals logged yet)\n");
    }
    for h in &v.hops {
        let _ = writeln!(
            s,
            "{:<20} {:>10} {:>10} {:>7}{}",
            h.name,
            opt_us(h.p50_ns),
            opt_us(h.p99_ns),
            h.count,
            if h.stale { "  (stale)" } else { "" }
        );
    }
    s.push('\n');

    let _ = writeln!(
        s,
        "{:<6} {:<13} {:>9} {:>10} {:>9} {:>15}",
        "robot", "link", "frames/s", "accepted", "rejected", "watchdog stops"
    );
    for r in &v.robots {
        let _ = writeln!(
            s,
            "{:<6} {:<13} {:>9} {:>10} {:>9} {:>15}",
            r.id,
            r.link.map(link_name).unwrap_or("-"),
            opt_rate(r.frames_per_s),
            opt(r.accepted),
            opt(r.rejected),
            opt(r.watchdog_stops)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view() -> View {
        View {
            prefix: "soccer".into(),
            dir: PathBuf::from("/tmp/out/run"),
            game: Some(GameView {
                clock_ms: 83_456,
                phase: GamePhase::Play,
                us: 3,
                them: 1,
            }),
            control: Some(ControlView {
                mode: ControlMode::Strategy,
                in_play_mask: 0b11111,
                link_up_mask: 0b11011,
            }),
            processes: vec![
                ProcessRow {
                    name: "field-sim".into(),
                    rate_per_s: Some(999.96),
                    counted: "physics steps",
                    overruns: Some(0),
                    overruns_total: Some(3),
                },
                ProcessRow {
                    name: "vision".into(),
                    rate_per_s: None,
                    counted: "frames",
                    overruns: None,
                    overruns_total: None,
                },
            ],
            hops: vec![
                HopRow {
                    name: "camera".into(),
                    p50_ns: Some(812_345),
                    p99_ns: Some(1_203_100),
                    count: 60,
                    stale: false,
                },
                HopRow {
                    name: "link".into(),
                    p50_ns: None,
                    p99_ns: None,
                    count: 0,
                    stale: true,
                },
            ],
            robots: (0..5)
                .map(|id| RobotRow {
                    id,
                    link: Some(if id == 2 {
                        LinkState::Backoff
                    } else {
                        LinkState::Connected
                    }),
                    frames_per_s: Some(66.67),
                    accepted: Some(3997),
                    rejected: Some(0),
                    watchdog_stops: (id != 4).then_some(1),
                })
                .collect(),
        }
    }

    fn row<'a>(text: &'a str, first: &str) -> Vec<&'a str> {
        text.lines()
            .find(|l| l.split_whitespace().next() == Some(first))
            .unwrap_or_else(|| panic!("no row {first:?} in\n{text}"))
            .split_whitespace()
            .collect()
    }

    #[test]
    fn the_header_names_the_stack_clock_phase_and_score() {
        let text = render(&view());
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("soccer top  stack \"soccer\"  report /tmp/out/run")
        );
        assert_eq!(
            lines.next(),
            Some(
                "match 1:23.4  phase play  score: us 3 - 1 them  control strategy \
                 (5 in play, 4 links up)"
            )
        );
    }

    #[test]
    fn each_table_has_its_rows_and_unknowns_show_as_a_dash() {
        let text = render(&view());
        assert_eq!(
            row(&text, "field-sim"),
            ["field-sim", "1000.0", "physics", "steps", "0", "3"]
        );
        assert_eq!(row(&text, "vision"), ["vision", "-", "frames", "-", "-"]);
        assert_eq!(row(&text, "camera"), ["camera", "812.3", "1203.1", "60"]);
        assert_eq!(row(&text, "link"), ["link", "-", "-", "0", "(stale)"]);
        assert_eq!(row(&text, "2"), ["2", "backoff", "66.7", "3997", "0", "1"]);
        assert_eq!(
            row(&text, "4"),
            ["4", "connected", "66.7", "3997", "0", "-"]
        );
        let robot_rows = text
            .lines()
            .skip_while(|l| !l.starts_with("robot"))
            .skip(1)
            .count();
        assert_eq!(robot_rows, 5);
    }

    #[test]
    fn every_line_but_the_folder_fits_100_columns() {
        let text = render(&view());
        for line in text.lines().skip(1) {
            assert!(line.chars().count() <= 100, "{line:?}");
        }
    }

    #[test]
    fn without_state_or_logs_the_frame_says_so() {
        let mut v = view();
        v.game = None;
        v.control = None;
        v.hops.clear();
        let text = render(&v);
        assert!(text.contains("score: -"), "{text}");
        assert!(text.contains("(no latency intervals logged yet)"), "{text}");
    }

    #[test]
    fn only_keys_with_an_action_do_something() {
        assert_eq!(action_for(b'q'), Some(Action::Quit));
        assert_eq!(action_for(0x03), Some(Action::Quit));
        assert_eq!(action_for(b'x'), None);
    }

    #[test]
    fn rates_need_time_between_samples() {
        assert_eq!(rate(100, 160, 0, 1_000_000_000), Some(60.0));
        assert_eq!(rate(100, 160, 5, 5), None);
        assert_eq!(rate(160, 100, 0, 1_000_000_000), Some(0.0));
    }

    #[test]
    fn a_log_read_in_pieces_keeps_the_newest_interval_of_each_tag() {
        let dir = tempfile::tempdir().unwrap();
        let log = runtime::latency::LatencyLog::create(dir.path(), "p").unwrap();
        let path = log.path().to_path_buf();
        static HOPS: [&str; 2] = ["a", "loop.physics"];
        let mut rec = log.recorder(&HOPS).unwrap();
        let t0 = monotonic_ns();
        rec.tick(t0);
        rec.record(0, 1_000);
        rec.tick(t0 + 1_100_000_000);
        rec.finish(t0 + 1_200_000_000);
        let _ = log.close();
        let mut tail = LogTail::new(path.clone());
        tail.refresh().unwrap();
        let first = tail.last.get("a").map(|i| i.end_monotonic_ns());
        assert!(first.is_some_and(|e| e.is_some()), "{:?}", tail.last.keys());
        // Appending a second writer's segment: only the new lines are read, and their
        // intervals get the new segment's monotonic base.
        let log = runtime::latency::LatencyLog::create(dir.path(), "p").unwrap();
        let mut rec = log.recorder(&HOPS).unwrap();
        let t1 = monotonic_ns();
        rec.tick(t1);
        rec.record(0, 2_000);
        rec.record(0, 2_000);
        rec.finish(t1 + 100_000_000);
        let _ = log.close();
        let before = tail.offset;
        tail.refresh().unwrap();
        assert!(tail.offset > before);
        let a = &tail.last["a"];
        assert_eq!(a.histogram.len(), 2);
        assert!(a.end_monotonic_ns().is_some());
        assert_eq!(tail.offset, fs::metadata(&path).unwrap().len());
    }

    #[test]
    fn overruns_count_lateness_of_a_whole_period_or_more() {
        let mut h = runtime::latency::new_histogram::<u64>();
        h.record(10_000).unwrap();
        h.record(999_000).unwrap();
        h.record_n(1_000_000, 2).unwrap();
        h.record(3_500_000).unwrap();
        assert_eq!(count_at_least(&h, 1_000_000), 3);
    }
}
