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
//! * the stack's state over iceoryx2, as a node `top-<pid>` with subscribers only, on the
//!   launcher's relay ([`crate::relay`], `soccer/observe/...`), never on a service process's
//!   own ports (joining those mid-run made the services allocate): game state (score, phase,
//!   match clock), simulator telemetry (physics steps, frames, the firmware's counters),
//!   control's status and each robot's link status. Rates are the change of a counter
//!   between two samples divided by the change of their timestamps.
//!
//! [`render`] turns a [`View`] into the screen's text; it is pure, so a test can check the
//! rows. `--once` prints one frame (after sampling for about a second, to have rates) and
//! exits; otherwise the frame is redrawn each second until `q`, Ctrl-C or the stack stops.

use std::collections::BTreeMap;
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};
use std::time::Duration;

use runtime::config::StackConfig;
use runtime::ipc::{Ipc, Qos, Subscriber};
use runtime::latency::LOG_DIR;
use shared_types::hops::{self, LOOP_PREFIX, PIPELINE};
use shared_types::services::{self, observe};
use shared_types::time::monotonic_ns;
use shared_types::{
    ControlMode, ControlStatus, GamePhase, GameState, LinkState, LinkStatus, SimTelemetry,
    MAX_TEAM_SIZE,
};

use crate::estop::EStopSender;

mod logs;
mod terminal;
mod view;

use logs::{interval_rate, loop_overruns, Logs};
use terminal::{stdout_is_terminal, wait, Action, AltScreen, RawTerminal};
pub use view::{render, ControlView, GameView, HopRow, ProcessRow, RobotRow, View};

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
    let config = match crate::load_config(&args.config, args.prefix.as_deref()) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let stack = match locate(&config, args.dir.as_deref()) {
        Ok(s) => s,
        Err(msg) => {
            log::error!("{msg}");
            return 1;
        }
    };
    runtime::signals::install();
    match run(&stack, args.once) {
        Ok(code) => code,
        Err(e) => {
            log::error!("{e}");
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
    let screen = stdout_is_terminal().then(|| AltScreen::enter(io::stdout()));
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
            drop(screen);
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
    drop(screen);
    println!();
    Ok(0)
}

/// The stack's state, read-only from the launcher's relay.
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
                ipc.subscriber::<LinkStatus>(&observe(&services::link_status(r.id)), Qos::STATE)?,
            ));
        }
        Ok(Live {
            game_sub: ipc.subscriber(&observe(services::GAME_STATE), Qos::STATE)?,
            telemetry_sub: ipc.subscriber(&observe(services::SIM_TELEMETRY), Qos::STATE)?,
            control_sub: ipc.subscriber(&observe(services::CONTROL_STATUS), Qos::STATE)?,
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

#[cfg(test)]
mod tests;
