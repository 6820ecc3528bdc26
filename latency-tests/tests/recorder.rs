//! `soccer run --record FILE.mcap` against the release binaries: every channel is in the
//! file with as many messages as the summary says and as the services published, nothing is
//! dropped, every service (and the recorder's receive loop) reports 0 steady-state
//! allocations, and the file reads back finished; a recorder killed mid-run leaves a file
//! that reads back to its last whole record, and the summary says the recording ended.
//! The command line's mistakes are one line and exit code 2. Behaviour and counts only.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use latency_tests::{serial, service_pid, soccer_bin, unique_prefix, workspace_root, Cleanup};
use recorder::channels::{self, Kind, Stamped};
use recorder::{decode, Message};
use serde_json::Value;
use shared_types::{
    ControlStatus, Detections, EStop, GameState, GroundTruth, LinkStatus, RobotCommand,
    SimTelemetry, StageInputs, TeamCommand,
};

fn read_json(path: &Path) -> Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).expect("JSON")
}

fn soccer() -> Command {
    let mut c = Command::new(soccer_bin());
    c.current_dir(workspace_root());
    c
}

/// `soccer run` of 8 s against `still` on `prefix`, reporting in `out`, recorded to `file`.
fn recorded_run(prefix: &str, out: &Path, file: &Path) -> Command {
    let mut c = soccer();
    c.args([
        "run",
        "--duration",
        "8",
        "--opponent",
        "still",
        "--prefix",
        prefix,
    ])
    .arg("--out")
    .arg(out)
    .arg("--record")
    .arg(file)
    .stdout(Stdio::null());
    c
}

/// Decodes `data` as `T` and returns its publish time.
fn check<T: Message + Stamped>(data: &[u8]) -> u64 {
    decode::<T>(data)
        .unwrap_or_else(|e| panic!("{e}"))
        .publish_ns()
}

/// The robot id in a `soccer/robot/<id>/...` topic.
fn topic_robot(topic: &str) -> Option<u8> {
    topic
        .strip_prefix("soccer/robot/")?
        .split('/')
        .next()?
        .parse()
        .ok()
}

/// Channels the stack does not publish on in every run: the emergency stop (nobody pressed
/// it).
fn may_be_silent(kind: Kind) -> bool {
    matches!(kind, Kind::EStop)
}

#[test]
fn a_recorded_run_holds_every_message_of_every_channel_and_costs_the_services_nothing() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let file = dir.path().join("match.mcap");
    let prefix = unique_prefix("rec");
    let _clean = Cleanup(prefix.clone());
    let status = recorded_run(&prefix, &out, &file)
        .status()
        .expect("soccer run");
    assert!(status.success(), "soccer run: {status}");

    let summary = read_json(&out.join("summary.json"));
    let rec = &summary["recording"];
    assert_eq!(rec["finished"], true, "{rec}");
    assert_eq!(rec["dropped"], 0, "{rec}");
    assert_eq!(rec["exit_code"], 0, "{rec}");
    assert_eq!(rec["file"], file.display().to_string());

    // Every other process, and the recorder, allocated nothing in its steady state.
    let procs = summary["processes"].as_array().unwrap();
    assert_eq!(procs.len(), 9);
    for p in procs {
        assert_eq!(p["steady_allocs"], 0, "{p}");
    }
    let mut reports = 0;
    for e in std::fs::read_dir(out.join("proc")).unwrap().flatten() {
        if e.path().extension().is_some_and(|x| x == "json") {
            let r = read_json(&e.path());
            assert_eq!(r["steady_allocs"], 0, "{}: {r}", e.path().display());
            assert_eq!(r["exit_code"], 0, "{}", e.path().display());
            reports += 1;
        }
    }
    assert_eq!(reports, 10, "nine services and the recorder");
    let recorder_report = read_json(&out.join("proc/recorder.json"));
    assert_eq!(
        recorder_report["exempt_threads"],
        serde_json::json!(["recorder-writer"])
    );
    assert_eq!(recorder_report["port_errors"], 0);
    assert_eq!(recorder_report["stage_input_gaps"], 0);

    // The file: finished, every channel, the summary's counts.
    let r = recorder::read(&file).unwrap();
    assert!(r.end.finished, "{:?}", r.end);
    let mut config = runtime::config::StackConfig::load(&out.join("stack.toml")).unwrap();
    config.stack.prefix = prefix.clone();
    let specs = channels::list(&config, 0);
    let topics: Vec<&str> = r.channels.iter().map(|c| c.topic.as_str()).collect();
    assert_eq!(
        topics,
        specs.iter().map(|s| s.topic.as_str()).collect::<Vec<_>>()
    );
    let counted: BTreeMap<String, u64> = rec["channels"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
        .collect();
    assert_eq!(r.counts, counted, "the file's counts are the summary's");
    assert_eq!(r.messages.len() as u64, rec["messages"].as_u64().unwrap());
    for s in &specs {
        let n = r.counts[&s.topic];
        assert!(n > 0 || may_be_silent(s.kind), "{}: no message", s.topic);
        let c = r.channel(&s.topic).unwrap();
        assert_eq!(c.schema_name, s.kind.schema_name());
        // Numbered from 1 without a gap (nothing dropped), in publish order.
        let msgs: Vec<_> = r.messages_on(&s.topic).collect();
        assert!(
            msgs.iter()
                .enumerate()
                .all(|(i, m)| m.sequence as usize == i + 1),
            "{}",
            s.topic
        );
        assert!(
            msgs.windows(2).all(|w| w[0].log_time <= w[1].log_time),
            "{}",
            s.topic
        );
        for m in msgs {
            let t = match s.kind {
                Kind::Detections => check::<Detections>(&m.data),
                Kind::TeamCommand => check::<TeamCommand>(&m.data),
                Kind::RobotCommand => {
                    let c: RobotCommand = decode(&m.data).unwrap();
                    assert_eq!(Some(c.robot_id), topic_robot(&s.topic));
                    c.publish_ns()
                }
                Kind::LinkStatus => {
                    let l: LinkStatus = decode(&m.data).unwrap();
                    assert_eq!(Some(l.robot_id), topic_robot(&s.topic));
                    l.publish_ns()
                }
                Kind::ControlStatus => check::<ControlStatus>(&m.data),
                Kind::EStop => check::<EStop>(&m.data),
                Kind::GameState => check::<GameState>(&m.data),
                Kind::SimTelemetry => check::<SimTelemetry>(&m.data),
                Kind::GroundTruth => {
                    let g: GroundTruth = decode(&m.data).unwrap();
                    assert_eq!(usize::from(g.team_size), config.game.team_size);
                    g.publish_ns()
                }
                Kind::StageInputs => check::<StageInputs>(&m.data),
                Kind::Frame => unreachable!("no frames recorded"),
            };
            assert_eq!(m.log_time, t, "{}: log time is the publish time", s.topic);
        }
    }
    // As many as the services say they published.
    let vision = read_json(&out.join("proc/vision.json"));
    let strategy = read_json(&out.join("proc/strategy.json"));
    let control = read_json(&out.join("proc/control.json"));
    assert_eq!(
        r.counts["soccer/vision/detections"],
        vision["frames_processed"].as_u64().unwrap()
    );
    assert_eq!(
        r.counts["soccer/strategy/team_command"],
        strategy["commands"].as_u64().unwrap()
    );
    let commands: u64 = specs
        .iter()
        .filter(|s| s.kind == Kind::RobotCommand)
        .map(|s| r.counts[&s.topic])
        .sum();
    assert_eq!(commands, control["commands_out"].as_u64().unwrap());
    let statuses: u64 = control["ticks_by_mode"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(
        r.counts["soccer/control/status"], statuses,
        "a status per tick"
    );
    // The recorder made every service it records, with its longer buffers.
    let log = std::fs::read_to_string(out.join("logs/recorder.log")).unwrap();
    assert!(!log.contains("samples only"), "{log}");
    assert_eq!(
        r.attachments[recorder::file::CONFIG_ATTACHMENT],
        std::fs::read(out.join("stack.toml")).unwrap()
    );
    let meta = &r.metadata[recorder::file::METADATA];
    assert_eq!(meta["prefix"], prefix);
    assert_eq!(meta["match.seed"], config.game.seed.to_string());
}

#[test]
fn a_recorder_killed_mid_run_leaves_a_file_that_reads_to_its_last_whole_record() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let file = dir.path().join("cut.mcap");
    let prefix = unique_prefix("reckill");
    let _clean = Cleanup(prefix.clone());
    let mut run = recorded_run(&prefix, &out, &file)
        .spawn()
        .expect("soccer run");
    let ready = out.join("proc").join("stack.ready");
    let deadline = Instant::now() + Duration::from_secs(60);
    while !ready.exists() {
        assert!(Instant::now() < deadline, "the stack never became ready");
        assert!(run.try_wait().unwrap().is_none(), "soccer run ended early");
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_secs(2));
    let pid = service_pid(&out.display().to_string(), "recorder", "").expect("the recorder runs");
    // SAFETY: a process of this test's own stack.
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let status = run.wait().unwrap();
    assert_eq!(
        status.code(),
        Some(1),
        "an unfinished recording is a run that did not write everything"
    );

    let summary = read_json(&out.join("summary.json"));
    let rec = &summary["recording"];
    assert_eq!(rec["finished"], false, "{rec}");
    assert_eq!(rec["exit_code"], 128 + libc::SIGKILL, "{rec}");
    assert!(
        rec["ended"]
            .as_str()
            .unwrap()
            .contains("died during the run"),
        "{rec}"
    );
    let unwritten = summary["unwritten"].as_array().unwrap();
    assert!(unwritten
        .iter()
        .any(|u| u.as_str().unwrap().contains("cut.mcap: not finished")));
    // The services went on without it.
    for p in summary["processes"].as_array().unwrap() {
        assert_eq!(p["exit_code"], 0, "{p}");
        assert_eq!(p["restarts"], 0, "{p}");
    }

    let r = recorder::read(&file).unwrap();
    assert!(!r.end.finished);
    assert!(r.end.reason.is_some());
    assert!(
        r.messages.len() > 100,
        "{} messages before the kill",
        r.messages.len()
    );
    assert_eq!(r.end.messages, rec["messages"].as_u64().unwrap());
    assert!(r.metadata.contains_key(recorder::file::METADATA));
}

/// stderr's lines, without the logger's time and level.
fn one_line(err: &str) -> String {
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one line: {err}");
    lines[0]
        .split_once("ERROR soccer: ")
        .map_or(lines[0], |x| x.1)
        .to_string()
}

#[test]
fn record_frames_without_record_or_of_zero_is_one_line_and_exit_code_2() {
    soccer_bin();
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("x.mcap");
    let f = f.to_str().unwrap();
    for (args, says) in [
        (
            vec!["--record-frames", "6"],
            "--record-frames needs --record FILE.mcap".to_string(),
        ),
        (
            vec!["--record", f, "--record-frames", "0"],
            "--record-frames 0: must be at least 1 (every N-th camera frame)".to_string(),
        ),
        (
            vec!["--record", "/no/such/folder/x.mcap"],
            "--record /no/such/folder/x.mcap: folder /no/such/folder does not exist".to_string(),
        ),
    ] {
        let o = soccer()
            .args(["run", "--duration", "1", "--prefix", "recargs"])
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert_eq!(
            one_line(&String::from_utf8_lossy(&o.stderr)),
            says,
            "{args:?}"
        );
    }
    assert!(!Path::new(f).exists());
}
