//! `soccer replay FILE.mcap`: strategy and control replayed on exactly the inputs each of
//! their recorded wake-ups used (the stamps the stage driver published beside their output,
//! `soccer/<stage>/inputs`), with the recorded clock and no IPC, and every team command,
//! robot command and control status they send compared bit for bit with the recording.
//!
//! Each stage replays on its own recorded inputs (control on the team commands strategy sent
//! in the match, not on the replayed ones), so under a changed config (`--config`) the
//! differences are each stage's own, message by message.

mod compare;
mod log;
mod stages;

use std::path::{Path, PathBuf};

use runtime::config::{StackConfig, EXIT_BAD_CONFIG};
use shared_types::services as names;

pub use compare::{Difference, TopicResult};
use log::Log;

/// Arguments of `soccer replay`.
#[derive(Debug)]
pub struct ReplayArgs {
    /// The recording.
    pub file: PathBuf,
    /// Replay under this config instead of the recorded one.
    pub config: Option<PathBuf>,
    /// Write the report as JSON here too.
    pub report: Option<PathBuf>,
}

/// Exit code: the replay sent something else than the recording holds.
pub const EXIT_DIFFERENT: i32 = 1;
/// Exit code: the recording was cut off (or lacks what a wake-up used), so only part of it
/// was replayed.
pub const EXIT_INCOMPLETE: i32 = 3;

/// What `soccer replay` found.
#[derive(Debug, serde::Serialize)]
pub struct Report {
    /// The recording.
    pub file: PathBuf,
    /// The config replayed under: `recorded`, or the file given.
    pub config: String,
    /// The recording ended cleanly (its summary written).
    pub finished: bool,
    /// Where and why the recording ended, if it was cut off.
    pub ended: Option<String>,
    /// Messages read of the topics the replay uses (camera frames, ground truth and
    /// telemetry are not read).
    pub messages: u64,
    /// Per stage: wake-ups replayed, instances, divergences, why it stopped early.
    pub stages: Vec<StageResult>,
    /// Per output topic.
    pub topics: Vec<TopicResult>,
    /// The earliest difference of any topic.
    pub first_difference: Option<Difference>,
}

/// One stage's replay, in the report.
#[derive(Debug, serde::Serialize)]
pub struct StageResult {
    /// The stage.
    pub stage: &'static str,
    /// Recorded wake-ups replayed.
    pub wakeups: usize,
    /// Stage instances (a restarted process starts a new one).
    pub instances: usize,
    /// Wake-ups that used other inputs, clock readings or ticks in the replay than in the
    /// match.
    pub diverged: usize,
    /// The first of them.
    pub first_divergence: Option<String>,
    /// Why the replay of this stage stopped before its last recorded wake-up.
    pub stopped: Option<String>,
}

impl Report {
    /// Every replayed message identical to the recorded one, and as many of them.
    pub fn identical(&self) -> bool {
        self.first_difference.is_none() && self.stages.iter().all(|s| s.diverged == 0)
    }

    /// Replayed to the end of a finished recording.
    pub fn complete(&self) -> bool {
        self.finished && self.stages.iter().all(|s| s.stopped.is_none())
    }
}

/// Runs `soccer replay`; returns the exit code.
pub fn replay_command(args: ReplayArgs) -> i32 {
    // Camera frames, ground truth and telemetry are not inputs of strategy or control.
    let needed = |topic: &str| {
        topic.starts_with("soccer/robot/")
            || [
                names::DETECTIONS,
                names::TEAM_COMMAND,
                names::GAME_STATE,
                names::CONTROL_STATUS,
                names::ESTOP,
            ]
            .contains(&topic)
            || topic.ends_with("/inputs")
    };
    let recording = match recorder::read_filtered(&args.file, needed) {
        Ok(r) => r,
        Err(e) => {
            ::log::error!("{}: {e}", args.file.display());
            return EXIT_BAD_CONFIG;
        }
    };
    let scratch = match tempfile_dir() {
        Ok(d) => d,
        Err(e) => {
            ::log::error!("cannot make a scratch folder for the recorded policy: {e}");
            return 1;
        }
    };
    let cfg = match config(&args, &recording, &scratch) {
        Ok(c) => c,
        Err(e) => {
            ::log::error!("{e}");
            return EXIT_BAD_CONFIG;
        }
    };
    let report = replay(&args, &recording, &cfg);
    let _ = std::fs::remove_dir_all(&scratch);
    print(&report);
    if let Some(path) = &args.report {
        if let Err(e) = runtime::report::write_json_atomic(path, &report) {
            ::log::error!("{}: {e}", path.display());
            return 1;
        }
    }
    if !report.complete() {
        EXIT_INCOMPLETE
    } else if !report.identical() && args.config.is_none() {
        EXIT_DIFFERENT
    } else {
        0
    }
}

/// Replays `recording` under `cfg`.
pub fn replay(args: &ReplayArgs, recording: &recorder::Recording, cfg: &StackConfig) -> Report {
    let mut log = Log::default();
    for m in &recording.messages {
        log.push(&m.topic, m.log_time, &m.data);
    }
    let layout = |topic: &str| {
        let c = recording.channel(topic)?;
        recorder::Layout::new(&c.schema_name, &String::from_utf8_lossy(&c.schema)).ok()
    };
    let replayed = [stages::strategy(cfg, &log), stages::control(cfg, &log)];
    let end = &recording.end;
    let finished = end.finished;
    let mut topics = Vec::new();
    for r in &replayed {
        for o in &r.outputs {
            // Outputs past a stop, or past the end of a cut-off file, are not compared.
            let whole = finished && r.result.stopped.is_none();
            topics.push(compare::topic(
                &o.topic,
                layout(&o.topic).as_ref(),
                log.raw(&o.topic),
                &o.replayed,
                whole,
            ));
        }
    }
    let first_difference = topics
        .iter()
        .filter_map(|t| t.first.clone())
        .min_by_key(|d| d.log_time_ns);
    Report {
        file: args.file.clone(),
        config: args
            .config
            .as_ref()
            .map_or("recorded".into(), |p| p.display().to_string()),
        finished,
        ended: (!finished).then(|| {
            let why = end.reason.clone().unwrap_or_else(|| {
                format!(
                    "no summary after byte {}: the recorder did not finish",
                    end.offset
                )
            });
            format!("after {} whole messages: {why}", end.messages)
        }),
        messages: recording.messages.len() as u64,
        stages: replayed.into_iter().map(|r| r.result).collect(),
        topics,
        first_difference,
    }
}

/// The recorded config (its policy files written to `scratch` and named by it), or the one
/// given with `--config`.
fn config(
    args: &ReplayArgs,
    recording: &recorder::Recording,
    scratch: &Path,
) -> Result<StackConfig, String> {
    let mut cfg = match &args.config {
        Some(file) => {
            let cfg = StackConfig::load(file).map_err(|e| e.to_string())?;
            cfg.validate(file).map_err(|e| e.to_string())?;
            cfg
        }
        None => {
            let text = recording
                .attachments
                .get(recorder::file::CONFIG_ATTACHMENT)
                .ok_or_else(|| format!("{}: holds no config", args.file.display()))?;
            let name = args.file.join(recorder::file::CONFIG_ATTACHMENT);
            let text = String::from_utf8_lossy(text);
            let cfg = StackConfig::parse(&name, &text).map_err(|e| e.to_string())?;
            cfg.validate(&name).map_err(|e| e.to_string())?;
            cfg
        }
    };
    // The policy the match played by is the recorded one, whatever the config says now.
    if !cfg.strategy.policy.as_os_str().is_empty() {
        let mut held = 0;
        for role in ["helpers", "defender"] {
            let name = recorder::file::policy_attachment(role);
            if let Some(bytes) = recording.attachments.get(&name) {
                let file = scratch.join(&name);
                std::fs::write(&file, bytes).map_err(|e| format!("{}: {e}", file.display()))?;
                held += 1;
            }
        }
        if held == 0 {
            return Err(format!(
                "{}: its config names a policy, but it holds none",
                args.file.display()
            ));
        }
        // `DIR/policy.helpers.json` and `DIR/policy.defender.json`: the folder names them.
        cfg.strategy.policy = scratch.to_path_buf();
    }
    // A replay never writes a policy.
    cfg.strategy.save_policy = PathBuf::new();
    Ok(cfg)
}

fn tempfile_dir() -> std::io::Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("soccer-replay-{}", std::process::id()));
    runtime::report::create_private_dir(&dir)?;
    Ok(dir)
}

/// Prints the report: per stage and topic one line, then the verdict.
pub fn print(r: &Report) {
    println!(
        "replay of {} ({} messages of strategy's and control's topics, {}) under the {} config",
        r.file.display(),
        r.messages,
        if r.finished { "finished" } else { "cut off" },
        r.config
    );
    if let Some(e) = &r.ended {
        println!("  the recording ends early: {e}");
    }
    for s in &r.stages {
        println!(
            "  {}: {} wake-ups replayed ({} instance{}), {} diverged",
            s.stage,
            s.wakeups,
            s.instances,
            if s.instances == 1 { "" } else { "s" },
            s.diverged
        );
        if let Some(d) = &s.first_divergence {
            println!("    first divergence: {d}");
        }
        if let Some(why) = &s.stopped {
            println!("    stopped: {why}");
        }
    }
    for t in &r.topics {
        println!(
            "  {}: {} recorded, {} replayed, {} compared, {} identical, {} different",
            t.topic, t.recorded, t.replayed, t.compared, t.identical, t.different
        );
    }
    let changed = r.config != "recorded";
    match &r.first_difference {
        None if r.identical() => {
            println!("identical: every message compared is the recorded one, bit for bit")
        }
        None => println!("different: a stage used other inputs than in the match"),
        Some(d) if changed => {
            let n: usize = r.topics.iter().map(|t| t.different).sum();
            println!("under the changed config {n} messages differ; the first: {d}")
        }
        Some(d) => println!("first difference: {d}"),
    }
}
