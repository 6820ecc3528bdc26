//! The fault campaign's fast subset, against the real processes: a kill, a stall replaced by
//! the supervisor, a link drop, a corrupt link and a second transmitter through `soccer
//! faults`; the grader failing a control that never hands back; the restart intensity; bad
//! scenario files. One test at a time, each stack under its own prefix. Behaviour only, never a
//! timing (the limits a scenario is judged by are the stack's own contract, in faults.json).

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use latency_tests::{serial, soccer_bin, unique_prefix, workspace_root, Cleanup};
use serde_json::Value;

fn read_json(path: &Path) -> Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).expect("JSON")
}

#[test]
fn the_fast_fault_subset_passes_and_reports_every_figure() {
    let _one = serial();
    let out = tempfile::tempdir().unwrap();
    let prefix = unique_prefix("flt");
    let _cleanup = Cleanup(prefix.clone());
    let scenarios = [
        "kill-vision",
        "stall-vision",
        "link-drop",
        "link-corrupt",
        "second-transmitter",
    ];
    let o = Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args([
            "faults",
            "--scenario",
            &scenarios.join(","),
            "--prefix",
            &prefix,
        ])
        .arg("--out")
        .arg(out.path())
        .output()
        .expect("soccer runs");
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    let report = read_json(&out.path().join("faults.json"));
    assert!(
        o.status.success(),
        "soccer faults exited with {}\n{stdout}\n{stderr}\n{report:#}",
        o.status
    );
    assert_eq!(report["passed"], true, "{report:#}");
    assert_eq!(report["data_lost"], false);
    // Progress names each scenario as `scenario i/N` when it starts and with its verdict.
    for (i, name) in scenarios.iter().enumerate() {
        let at = format!("faults: scenario {}/{}: {name}", i + 1, scenarios.len());
        assert!(stderr.contains(&format!("{at}\n")), "{at}: {stderr}");
        assert!(stderr.contains(&format!("{at}: passed")), "{at}: {stderr}");
    }
    let list = report["scenarios"].as_array().unwrap();
    assert_eq!(list.len(), scenarios.len());
    for (sc, name) in list.iter().zip(scenarios) {
        assert_eq!(sc["name"], name);
        for key in [
            "fault",
            "target",
            "injected",
            "detected",
            "recovered",
            "commands_lost",
            "stale_drive_ms_max",
            "safety_violations",
            "data_lost",
            "passed",
        ] {
            assert!(!sc[key].is_null(), "{name}: {key} missing: {sc:#}");
        }
        assert_eq!(sc["injected"], sc["detected"], "{sc:#}");
        assert_eq!(sc["injected"], sc["recovered"], "{sc:#}");
        assert!(sc["detect_ms"]["p50"].is_number() && sc["recover_ms"]["max"].is_number());
        assert_eq!(sc["safety_violations"], 0);
    }
    // A corrupt link is seen by the robot: its frames are rejected, not obeyed.
    assert!(
        list[3]["commands_lost"].as_u64().unwrap() > 0,
        "{:#}",
        list[3]
    );
    // The SIGSTOPped vision was killed as hung and replaced, within the limit.
    let replaced = list[1]["replace_ms"]["max"].as_f64().expect("replaced");
    assert!(
        replaced <= report["limits"]["replace_ms"].as_f64().unwrap(),
        "{:#}",
        list[1]
    );
    let events = std::fs::read_to_string(out.path().join("supervisor.jsonl")).unwrap();
    assert!(
        events
            .lines()
            .any(|l| l.contains("\"hung\"") && l.contains("\"vision\"")),
        "{events}"
    );
    // The killed vision was restarted by the supervisor, and the run's own figures exist.
    let summary = read_json(&out.path().join("summary.json"));
    let vision = summary["processes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "vision")
        .unwrap();
    assert!(vision["restarts"].as_u64().unwrap() >= 2, "{vision:#}");
    assert!(out.path().join("faults.md").is_file());
    assert!(stdout.contains("kill-vision") && stdout.contains("passed"));
    assert!(runtime::ipc::stack_resources(&prefix).is_empty());
}

/// The grader is not fooled by a control that never hands back after a takeover
/// (`control.handback_commands = 1000000`): the scenario in which control takes over fails
/// with "no hand-back", the one in which it does not passes, and a fresh stack is started
/// in between so the second is judged on its own.
#[test]
fn a_control_that_never_hands_back_fails_exactly_the_scenarios_where_it_took_over() {
    let _one = serial();
    let out = tempfile::tempdir().unwrap();
    let prefix = unique_prefix("hb");
    let _cleanup = Cleanup(prefix.clone());
    let cfg = out.path().join("stack.toml");
    let text = std::fs::read_to_string(workspace_root().join("config/stack.toml")).unwrap();
    let broken = text.replace("handback_commands = 3 ", "handback_commands = 1000000 ");
    assert_ne!(text, broken);
    std::fs::write(&cfg, broken).unwrap();
    let o = Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args([
            "faults",
            "--scenario",
            "stall-strategy,link-drop",
            "--prefix",
            &prefix,
        ])
        .arg("--config")
        .arg(&cfg)
        .arg("--faults-dir")
        .arg(workspace_root().join("config/faults"))
        .arg("--out")
        .arg(out.path().join("run"))
        .output()
        .expect("soccer runs");
    let report = read_json(&out.path().join("run/faults.json"));
    assert_eq!(o.status.code(), Some(1), "{report:#}");
    let list = report["scenarios"].as_array().unwrap();
    assert_eq!(list[0]["name"], "stall-strategy");
    assert_eq!(list[0]["passed"], false, "{:#}", list[0]);
    assert!(
        list[0]["why_failed"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("no hand-back")),
        "{:#}",
        list[0]
    );
    assert_eq!(list[1]["name"], "link-drop");
    assert_eq!(list[1]["passed"], true, "{:#}", list[1]);
    assert!(report["fresh_stacks"].as_u64().unwrap() >= 1, "{report:#}");
}

#[test]
fn exceeding_the_restart_intensity_stops_the_stack_and_says_why() {
    let _one = serial();
    let out = tempfile::tempdir().unwrap();
    let prefix = unique_prefix("int");
    let _cleanup = Cleanup(prefix.clone());
    let cfg = out.path().join("stack.toml");
    let text = std::fs::read_to_string(workspace_root().join("config/stack.toml")).unwrap();
    let text = text.replace("max_restarts = 5 ", "max_restarts = 1 ");
    assert!(text.contains("max_restarts = 1 "));
    std::fs::write(&cfg, text).unwrap();
    let run_dir = out.path().join("run");
    let mut child = Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args([
            "run",
            "--duration",
            "60",
            "--opponent",
            "still",
            "--prefix",
            &prefix,
        ])
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(&run_dir)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Kill vision whenever it is up: the first death is restarted, the second is one too many.
    let deadline = Instant::now() + Duration::from_secs(45);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < deadline, "the stack did not give up");
        let _ = Command::new("pkill")
            .args(["-KILL", "-f"])
            .arg(format!(
                "vision --config {}",
                run_dir.join("stack.toml").display()
            ))
            .status();
        std::thread::sleep(Duration::from_millis(700));
    };
    let mut stderr = String::new();
    use std::io::Read as _;
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert!(!status.success(), "{stderr}");
    assert!(stderr.contains("restart intensity exceeded"), "{stderr}");
    let s = read_json(&run_dir.join("summary.json"));
    let failure = s["failure"].as_str().unwrap_or_default();
    assert!(
        failure.contains("vision") && failure.contains("max_restarts"),
        "{failure}"
    );
    // Every process was stopped and reaped, and the stack's files are gone.
    for p in s["processes"].as_array().unwrap() {
        assert!(p["exit_code"].is_number(), "{p:#}");
    }
    assert!(runtime::ipc::stack_resources(&prefix).is_empty());
    let events = std::fs::read_to_string(run_dir.join("supervisor.jsonl")).unwrap();
    assert!(events.contains("\"gave-up\""), "{events}");
}

#[test]
fn a_bad_scenario_file_is_one_line_naming_file_and_key_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("oops.toml"),
        "[[fault]]\nkind = \"kill\"\ntarget = \"visoin\"\n",
    )
    .unwrap();
    let o = Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args(["faults", "--prefix", "unused", "--faults-dir"])
        .arg(dir.path())
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("oops.toml") && err.contains("fault[0].target"),
        "{err}"
    );
    assert!(!dir.path().join("out").exists(), "nothing started");
    let o = Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args(["faults", "--scenario", "no-such", "--out"])
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("kill-vision"));
}

#[test]
fn an_emergency_stop_without_a_running_stack_says_so_and_leaves_nothing() {
    let prefix = unique_prefix("nostack");
    let _cleanup = Cleanup(prefix.clone());
    let o = Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args(["estop", "--prefix", &prefix])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no stack") && err.contains(&prefix), "{err}");
    assert!(
        runtime::ipc::stack_resources(&prefix).is_empty(),
        "iceoryx2 files left under a prefix nobody runs"
    );
}
