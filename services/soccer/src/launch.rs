//! `soccer run`: launch, supervise, stop, summarise.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context as _;
use runtime::config::{OpponentKind, StackConfig, EXIT_BAD_CONFIG};
use runtime::ipc::{Ipc, Qos};
use runtime::prefix::PrefixLock;
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{ControlMode, ControlStatus, Detections, GamePhase, GameState, GroundTruth};

use crate::evaluate::Evaluator;
use crate::summary;
pub use crate::supervisor::Service;
use crate::supervisor::Stack;
use crate::systemd::{self, Notifier};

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
    /// `--record FILE.mcap` (checked by [`crate::record::check_args`]).
    pub record: Option<crate::record::RecordArgs>,
}

/// Runs `soccer run`; returns the exit code.
pub fn run_command(args: RunArgs) -> i32 {
    let mut config = match crate::load_config(&args.config, args.prefix.as_deref()) {
        Ok(c) => c,
        Err(code) => return code,
    };
    if let Some(o) = &args.opponent {
        match parse_opponent(o) {
            Ok(k) => config.game.opponent = k,
            Err(e) => {
                log::error!("{e}");
                return EXIT_BAD_CONFIG;
            }
        }
    }
    if let Err(e) = config.validate(&args.config) {
        log::error!("{e}");
        return EXIT_BAD_CONFIG;
    }
    if let Err(e) = strategy::deploy::check(&config) {
        log::error!("{}: {e}", args.config.display());
        return EXIT_BAD_CONFIG;
    }
    if let Some(d) = args.duration_s {
        if !(d.is_finite() && d > 0.0) {
            log::error!("--duration {d}: must be a positive number of seconds");
            return EXIT_BAD_CONFIG;
        }
    }
    runtime::signals::install();
    match run(&config, &args) {
        Ok(code) => code,
        Err(e) => {
            log::error!("{e:#}");
            1
        }
    }
}

/// `--opponent` of `soccer run` and `soccer faults`: an [`OpponentKind`] by its name, or the
/// one-line error that names the kinds (`--opponent "x": expected still, basic or
/// rule-based`).
pub fn parse_opponent(o: &str) -> Result<OpponentKind, String> {
    o.parse::<OpponentKind>().map_err(|_| {
        let names = OpponentKind::ALL.map(OpponentKind::name);
        let (last, rest) = names.split_last().unwrap_or((&"", &[]));
        format!("--opponent {o:?}: expected {} or {last}", rest.join(", "))
    })
}

fn bin_dir() -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the soccer executable")?;
    Ok(exe
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".")))
}

/// `out/run-<unix seconds>`, or under systemd `$STATE_DIRECTORY/run-<unix seconds>`.
fn default_out() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    systemd::state_directory()
        .unwrap_or_else(|| PathBuf::from("out"))
        .join(format!("run-{secs}"))
}

/// A stack ready to start: its prefix's lock held, stale resources of its prefix removed,
/// its config and run-dir files written. Dropping it releases the lock.
pub struct Prepared {
    /// The stack's prefix.
    pub prefix: String,
    /// The report folder.
    pub out: PathBuf,
    /// The config file the services read (`DIR/stack.toml`).
    pub config_file: PathBuf,
    /// What the emergency-stop latch said when the stack was prepared (`None`: not latched).
    pub latched: Option<String>,
    /// Room held for `summary.json`, should the disk fill during the run.
    pub reserve: Option<runtime::report::Reserve>,
    _lock: PrefixLock,
}

/// Room held for `summary.json` (a summary is about 10 KB).
const SUMMARY_RESERVE: u64 = 256 * 1024;

/// Takes the prefix's lock (one stack per prefix on the machine, whatever its `run_dir`;
/// refused before anything is created or removed), removes what a killed earlier stack of
/// the same prefix left, and writes `DIR/stack.toml` and the prefix's `run-dir`.
pub fn prepare(config: &StackConfig, out: &Path) -> anyhow::Result<Prepared> {
    let prefix = config.stack.prefix.clone();
    let lock = runtime::prefix::lock(&prefix, &config.stack.run_dir)?;
    runtime::report::create_private_dir(out)
        .with_context(|| format!("cannot create {}", out.display()))?;
    let stack_dir = config.stack_dir();
    runtime::report::create_private_dir(&stack_dir)
        .with_context(|| format!("cannot create {}", stack_dir.display()))?;
    // We hold the lock, so nothing of this stack is alive: whatever is left is stale (a run
    // killed with kill -9).
    let stale = runtime::ipc::remove_stack_resources(&prefix);
    if stale > 0 {
        log::info!("removed {stale} stale iceoryx2 files of stack {prefix:?}");
    }
    // Where this stack reports, for `soccer top` and other tools that attach by prefix.
    runtime::report::write_atomic(
        &lock.home().join(runtime::prefix::RUN_DIR_FILE),
        out.canonicalize()
            .unwrap_or(out.to_path_buf())
            .as_os_str()
            .as_encoded_bytes(),
    )?;
    let latch = runtime::prefix::Latch::new(&prefix, "soccer run");
    let latched = latch
        .is_set()
        .then(|| latch.describe().unwrap_or_else(|| "latched".into()));
    if let Some(why) = &latched {
        log::warn!(
            "EMERGENCY STOP LATCHED for prefix {prefix:?} ({why}): the stack starts, but every robot stays stopped until `soccer estop --release --prefix {prefix}`"
        );
    }
    let config_file = out.join("stack.toml");
    runtime::report::write_atomic(&config_file, toml::to_string(config)?.as_bytes())?;
    let reserve = runtime::report::Reserve::new(out.join(".summary.reserve"), SUMMARY_RESERVE)
        .map_err(|e| log::warn!("no room held for summary.json in {}: {e}", out.display()))
        .ok();
    Ok(Prepared {
        prefix,
        out: out.to_path_buf(),
        config_file,
        latched,
        reserve,
        _lock: lock,
    })
}

/// The stack's supervisor for `prepared`.
pub fn new_stack(config: &StackConfig, prepared: &Prepared) -> anyhow::Result<Stack> {
    Stack::new(
        config,
        bin_dir()?,
        prepared.config_file.clone(),
        prepared.out.clone(),
    )
}

/// After the stack stopped: removes its iceoryx2 resources; returns (removed, left).
pub fn remove_resources(prefix: &str) -> (usize, usize) {
    let removed = runtime::ipc::remove_stack_resources(prefix);
    (removed, runtime::ipc::stack_resources(prefix).len())
}

/// Writes summary.json with the latency sections and prints the summary and the table. What
/// could not be written (a full disk) is listed in both (`summary.unwritten`), summary.json
/// itself given `reserve`'s room if it needs it; the caller exits non-zero if anything is.
pub fn write_summary(
    inputs: summary::Inputs<'_>,
    reserve: Option<&mut runtime::report::Reserve>,
) -> anyhow::Result<summary::Summary> {
    let out = inputs.out.to_path_buf();
    let mut s = summary::build(inputs);
    let latency = match crate::latency_report::run_report(&out) {
        Ok(r) => Some(r),
        Err(e) => {
            log::warn!("latency report: {e}");
            None
        }
    };
    if let Some(r) = &latency {
        let (latency_us, loops) = r.summary();
        s.latency_us = Some(latency_us);
        s.loops = Some(loops);
        s.unwritten.extend(r.unwritten.iter().cloned());
    }
    let path = out.join("summary.json");
    if let Err(e) = runtime::report::write_json_atomic_reserved(&path, &s, reserve) {
        s.unwritten.push(format!("summary.json: {e}"));
    }
    summary::print(&s, &out);
    if let Some(r) = &latency {
        print!("{}", r.table());
    }
    Ok(s)
}

fn run(config: &StackConfig, args: &RunArgs) -> anyhow::Result<i32> {
    let out = args.out.clone().unwrap_or_else(default_out);
    let prepared = prepare(config, &out)?;
    // Before any service starts, so the real-time cores never idle while the stack runs.
    let idle_poll = crate::idle_poll::IdlePoll::start(&config.stack.idle_poll_cpus);
    let mut stack = new_stack(config, &prepared)?;
    // The recorder first: spawned and ready before anyone opens the services it records
    // (it creates them, with its longer buffers), and stopped after every service.
    let mut recorder = match &args.record {
        None => None,
        Some(r) => {
            match crate::record::Recorder::start(&bin_dir()?, &prepared.config_file, &out, r) {
                Ok(rec) => Some(rec),
                Err(e) => {
                    remove_resources(&prepared.prefix);
                    return Err(e);
                }
            }
        }
    };
    // Subscribed before any service starts, and closed after they stop (crate::relay).
    let relay = crate::relay::Relay::start(config)?;
    let started = monotonic_ns();
    let result = supervise(config, args, &out, &mut stack, recorder.as_mut());
    // The stop began when Ctrl-C (or SIGTERM) arrived, or now at the end of the duration.
    let since = match runtime::signals::requested_at_ns() {
        0 => monotonic_ns(),
        t => t,
    };
    let stop = stack.stop_all(since);
    let idle_poll_cpu = idle_poll.stop();
    let recording = recorder.as_mut().map(|r| r.stop(&out));
    drop(relay);
    let wall_s = (monotonic_ns() - started) as f64 * 1e-9;
    let (removed, leftover) = remove_resources(&prepared.prefix);
    if let (None, Some(state)) = (&args.out, systemd::state_directory()) {
        // This run is the newest, so it is kept.
        systemd::prune_runs(&state, systemd::KEEP_RUNS);
    }

    let (mut outcome, evaluation, last_game) = result?;
    outcome.stop_ms = Some(stop.as_secs_f64() * 1e3);
    outcome.estop_latched_at_start = prepared.latched.is_some();
    let mut prepared = prepared;
    let s = write_summary(
        summary::Inputs {
            config,
            out: &out,
            wall_s,
            services: &stack.services,
            vision_error: evaluation,
            last_game,
            outcome: &outcome,
            iceoryx2_files_removed: removed,
            iceoryx2_files_left: leftover,
            events_log_error: stack.events_log_error.clone(),
            recording,
            recorder_cpu: recorder.as_ref().map(|r| r.cpu()),
            idle_poll_cpu,
        },
        prepared.reserve.as_mut(),
    )?;
    Ok(if outcome.failed.is_some() || !s.unwritten.is_empty() {
        1
    } else {
        0
    })
}

/// How supervision ended.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Why the run was stopped early: the restart intensity exceeded.
    pub failed: Option<String>,
    /// Stopped by a signal (Ctrl-C).
    pub interrupted: bool,
    /// From the stop request (Ctrl-C, or the end of the duration) to the last service
    /// reaped, ms.
    pub stop_ms: Option<f64>,
    /// The prefix's emergency stop was latched when the stack started.
    pub estop_latched_at_start: bool,
}

type SuperviseResult = (Outcome, crate::evaluate::VisionError, Option<GameState>);

fn supervise(
    config: &StackConfig,
    args: &RunArgs,
    out: &Path,
    stack: &mut Stack,
    mut recorder: Option<&mut crate::record::Recorder>,
) -> anyhow::Result<SuperviseResult> {
    let ipc = Ipc::new(&config.stack.prefix, "soccer")?;
    // The evaluator's inputs: created before the services so no frame is missed.
    let truth_sub = ipc.subscriber::<GroundTruth>(names::GROUND_TRUTH, Qos::STREAM)?;
    let det_sub = ipc.subscriber::<Detections>(names::DETECTIONS, Qos::STREAM)?;
    let game_sub = ipc.subscriber::<GameState>(names::GAME_STATE, Qos::STATE)?;
    // For systemd's status line.
    let control_sub = ipc.subscriber::<ControlStatus>(names::CONTROL_STATUS, Qos::STATE)?;
    let mut notifier = Notifier::from_env();
    let mut last_control: Option<ControlStatus> = None;
    let mut evaluator = Evaluator::new();
    let mut last_game = None;

    stack.start_all()?;
    let start = monotonic_ns();
    let end = args
        .duration_s
        .map(|d| start.saturating_add((d * 1e9) as u64))
        .unwrap_or(u64::MAX);
    let mut outcome = Outcome::default();
    log::info!(
        "stack {:?} running: {} processes, opponent {}, report in {}{}",
        config.stack.prefix,
        stack.services.len(),
        config.game.opponent.name(),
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
        if let Err(why) = stack.poll() {
            log::error!("{why}");
            outcome.failed = Some(why);
            break;
        }
        if let Some(r) = recorder.as_deref_mut() {
            r.check();
        }
        if notifier.enabled() {
            if let Ok(Some((c, _))) = control_sub.latest() {
                last_control = Some(c);
            }
            let now = monotonic_ns();
            let status = systemd::Status {
                phase: last_game.map(|g: GameState| GamePhase::from_u8(g.phase).name()),
                score: last_game.map_or((0, 0), |g| (g.score_us, g.score_them)),
                mode: last_control.map(|c| ControlMode::from_u8(c.mode).name()),
                links: (
                    last_control.map_or(0, |c| c.link_up_mask.count_ones()),
                    config.robots.len(),
                ),
                alive: stack.all_alive(now),
            };
            notifier.tick(now, stack.assembled, &status);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // From here on the stack is stopping: systemd hears it first, and no ping follows.
    notifier.stopping();
    // The steady state of every service ends before anyone leaves (while this process
    // still holds its ports, too).
    stack.signal_all(runtime::signals::STACK_STOPPING);
    if let Some(r) = recorder {
        r.signal(runtime::signals::STACK_STOPPING);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_opponent_is_refused_with_the_kinds_named() {
        assert_eq!(parse_opponent("rule-based"), Ok(OpponentKind::RuleBased));
        assert_eq!(
            parse_opponent("lingo"),
            Err(
                "--opponent \"lingo\": expected still, basic, rule-based, wing, mirror, wall or swarm"
                    .to_string()
            )
        );
    }
}
