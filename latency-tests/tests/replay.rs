//! Record and replay: a live match recorded with `soccer run --record` replays bit for bit
//! (`soccer replay`: strategy and control on exactly the inputs their wake-ups used); a
//! changed strategy parameter is reported as a difference, named by message and field; a
//! recording whose recorder was killed replays up to its last whole message, says where it
//! ended, finds nothing different in what it could compare, and exits non-zero. Behaviour
//! and counts only, never a timing.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use latency_tests::{isolated_config, serial, service_pid, soccer_bin, unique_prefix, Cleanup};
use serde_json::Value;

fn read_json(path: &Path) -> Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).expect("JSON")
}

fn soccer(args: &[&str]) -> Command {
    let mut c = Command::new(soccer_bin());
    c.args(args);
    c
}

/// `soccer run` of `seconds` against `basic` under `config`, reporting in `out`, recorded to
/// `file`.
fn recorded_run(config: &Path, out: &Path, file: &Path, seconds: &str) -> Command {
    let mut c = soccer(&[
        "run",
        "--duration",
        seconds,
        "--opponent",
        "basic",
        "--config",
    ]);
    c.arg(config)
        .arg("--out")
        .arg(out)
        .arg("--record")
        .arg(file)
        .stdout(Stdio::null());
    c
}

/// `soccer replay FILE [extra]`: its exit code, its report and its printed lines.
fn replay(file: &Path, report: &Path, extra: &[&str]) -> (i32, Value, String) {
    let out = soccer(&["replay", &file.display().to_string(), "--report"])
        .arg(report)
        .args(extra)
        .output()
        .expect("soccer replay");
    let printed = String::from_utf8_lossy(&out.stdout).into_owned();
    let code = out.status.code().unwrap_or(-1);
    (code, read_json(report), printed)
}

fn topic<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["topics"]
        .as_array()
        .expect("topics")
        .iter()
        .find(|t| t["topic"] == name)
        .unwrap_or_else(|| panic!("no topic {name} in {report:#}"))
}

fn stage<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["stages"]
        .as_array()
        .expect("stages")
        .iter()
        .find(|s| s["stage"] == name)
        .unwrap_or_else(|| panic!("no stage {name} in {report:#}"))
}

#[test]
fn a_recorded_match_replays_bit_for_bit_and_a_changed_strategy_parameter_is_a_difference() {
    let _one = serial();
    let prefix = unique_prefix("rpl");
    let _cleanup = Cleanup(prefix.clone());
    let dir = tempfile::tempdir().unwrap();
    let config = isolated_config(&prefix, dir.path());
    let out = dir.path().join("run");
    let file = dir.path().join("match.mcap");
    let status = recorded_run(&config, &out, &file, "20")
        .status()
        .expect("soccer run");
    assert!(status.success(), "soccer run: {status}");

    let (code, r, printed) = replay(&file, &dir.path().join("same.json"), &[]);
    assert_eq!(code, 0, "{printed}");
    assert_eq!(r["finished"], true, "{r:#}");
    for s in ["strategy", "control"] {
        let s = stage(&r, s);
        assert_eq!(s["instances"], 1, "{s:#}");
        assert_eq!(s["diverged"], 0, "{s:#}");
        assert!(s["stopped"].is_null(), "{s:#}");
    }
    // 20 s at 60 frames/s: a team command per frame, and a robot command for each.
    let team = topic(&r, "soccer/strategy/team_command");
    assert!(team["compared"].as_u64().unwrap() > 900, "{team:#}");
    for t in r["topics"].as_array().unwrap() {
        assert_eq!(t["recorded"], t["replayed"], "{t:#}");
        assert_eq!(t["identical"], t["compared"], "{t:#}");
        assert!(t["compared"].as_u64().unwrap() > 0, "{t:#}");
    }
    let robot = topic(&r, "soccer/robot/0/command");
    assert!(
        robot["compared"].as_u64().unwrap() >= team["compared"].as_u64().unwrap(),
        "{robot:#}"
    );
    assert!(r["first_difference"].is_null(), "{r:#}");
    assert!(printed.contains("identical"), "{printed}");

    // The helpers in attack formation instead of normal: strategy's commands change, and
    // the replay says where first. Under --config that is a summary, not a failure.
    let changed = dir.path().join("attack.toml");
    let text = std::fs::read_to_string(&config).unwrap();
    assert!(text.contains("formation = \"normal\""));
    std::fs::write(
        &changed,
        text.replace("formation = \"normal\"", "formation = \"attack\""),
    )
    .unwrap();
    let changed_arg = changed.display().to_string();
    let (code, r, printed) = replay(
        &file,
        &dir.path().join("attack.json"),
        &["--config", &changed_arg],
    );
    assert_eq!(code, 0, "{printed}");
    let team = topic(&r, "soccer/strategy/team_command");
    assert!(team["different"].as_u64().unwrap() > 0, "{team:#}");
    let first = &r["first_difference"];
    assert_eq!(first["topic"], "soccer/strategy/team_command", "{r:#}");
    assert_ne!(first["recorded"], first["replayed"], "{first:#}");
    assert!(!first["field"].as_str().unwrap().is_empty(), "{first:#}");
    assert!(printed.contains("differ; the first:"), "{printed}");
    // Control replays on the recorded team commands: its own commands do not change.
    let robot = topic(&r, "soccer/robot/0/command");
    assert_eq!(robot["different"], 0, "{robot:#}");

    // A copy cut off mid-file: as far as it goes identical, and it says where it ended.
    let bytes = std::fs::read(&file).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5 + 7]).unwrap();
    let (code, r, printed) = replay(&cut, &dir.path().join("cut.json"), &[]);
    assert_eq!(code, 3, "{printed}");
    assert_eq!(r["finished"], false, "{r:#}");
    assert!(r["ended"].as_str().is_some_and(|e| !e.is_empty()), "{r:#}");
    assert!(r["first_difference"].is_null(), "{r:#}");
    let team = topic(&r, "soccer/strategy/team_command");
    assert!(team["compared"].as_u64().unwrap() > 300, "{team:#}");
}

#[test]
fn a_recording_whose_recorder_was_killed_replays_to_its_last_whole_message_and_fails() {
    let _one = serial();
    let prefix = unique_prefix("rpk");
    let _cleanup = Cleanup(prefix.clone());
    let dir = tempfile::tempdir().unwrap();
    let config = isolated_config(&prefix, dir.path());
    let out = dir.path().join("run");
    let file = dir.path().join("killed.mcap");
    let mut run = recorded_run(&config, &out, &file, "10")
        .spawn()
        .expect("soccer run");
    // Once the match is under way (the file has grown past its first messages), kill -9.
    let needle = out.display().to_string();
    let deadline = Instant::now() + Duration::from_secs(30);
    let pid = loop {
        let grown = std::fs::metadata(&file).is_ok_and(|m| m.len() > 400_000);
        if let (true, Some(pid)) = (grown, service_pid(&needle, "recorder", "")) {
            break pid;
        }
        assert!(Instant::now() < deadline, "the recorder never got going");
        std::thread::sleep(Duration::from_millis(50));
    };
    // SAFETY: signalling the recorder process found by its command line.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let status = run.wait().expect("soccer run");
    // The match goes on without its recorder; the summary says the recording ended early.
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["recording"]["finished"], false, "{summary:#}");
    let _ = status;

    let (code, r, printed) = replay(&file, &dir.path().join("killed.json"), &[]);
    assert_eq!(code, 3, "{printed}");
    assert_eq!(r["finished"], false, "{r:#}");
    let ended = r["ended"].as_str().unwrap_or_default();
    assert!(ended.contains("byte"), "{r:#}");
    assert!(printed.contains("ends early"), "{printed}");
    assert!(r["first_difference"].is_null(), "{r:#}");
    assert!(
        stage(&r, "strategy")["wakeups"].as_u64().unwrap() > 50,
        "{r:#}"
    );
    assert!(
        stage(&r, "control")["wakeups"].as_u64().unwrap() > 100,
        "{r:#}"
    );
}
