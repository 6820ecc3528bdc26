//! The stack's logs as a user meets them: every line of the launcher and of every service has
//! the monotonic time and a level; `soccer run --log` (or `SOCCER_LOG`) reaches every
//! service; a bad level exits 2 naming the variable; under the journal lines carry its
//! priority; a stderr that fails stops nothing. Each stack under its own prefix.
//!
//! Broken on purpose to see them fail: without `.envs(runtime::logger::child_env())` in the
//! supervisor, `--log debug` reached no service (`field-sim.log has no DEBUG line`); with
//! the time dropped from `logger::format_line`, every line failed `is_log_line`.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use latency_tests::{
    bin_dir, isolated_config, serial, soccer_bin, unique_prefix, workspace_root, Cleanup,
};
use shared_types::time::monotonic_ns;

/// Every process of a stack: field-sim, five transmitters, control, strategy, vision.
const SERVICES: [&str; 9] = [
    "field-sim",
    "srp-tx-0",
    "srp-tx-1",
    "srp-tx-2",
    "srp-tx-3",
    "srp-tx-4",
    "control",
    "strategy",
    "vision",
];

const LEVELS: [&str; 5] = ["ERROR", "WARN ", "INFO ", "DEBUG", "TRACE"];

/// If `line` is a log line of process `name` (`  4711.123456 INFO  name: …`), its level
/// and its time in nanoseconds of `CLOCK_MONOTONIC` (to the microsecond).
fn parse_line<'a>(line: &'a str, name: &str) -> Option<(&'a str, u64)> {
    let rest = line.trim_start();
    let (secs, rest) = rest.split_once('.')?;
    let micros = rest.get(..6)?;
    let rest = rest.get(6..)?.strip_prefix(' ')?;
    let level = rest.get(..5)?;
    let rest = rest.get(5..)?.strip_prefix(' ')?;
    if !LEVELS.contains(&level) || !rest.starts_with(&format!("{name}: ")) {
        return None;
    }
    let secs: u64 = secs.parse().ok()?;
    let micros: u64 = micros.parse().ok()?;
    Some((level.trim_end(), secs * 1_000_000_000 + micros * 1_000))
}

/// Checks that every line of `text` is a log line of `name` stamped between `from_ns` and
/// `to_ns`; returns the levels seen.
fn check_lines(text: &str, name: &str, from_ns: u64, to_ns: u64) -> Vec<String> {
    let mut levels = Vec::new();
    for line in text.lines() {
        let Some((level, t)) = parse_line(line, name) else {
            panic!("{name}: not a log line with time and level: {line:?}");
        };
        // The clock is CLOCK_MONOTONIC, the machine's: it falls within the test's own.
        assert!(
            (from_ns / 1_000 * 1_000..=to_ns).contains(&t),
            "{name}: time {t} outside [{from_ns}, {to_ns}]: {line}"
        );
        levels.push(level.to_string());
    }
    levels
}

fn service_logs(out: &Path) -> Vec<(&'static str, String)> {
    SERVICES
        .iter()
        .map(|name| {
            let path = out.join("logs").join(format!("{name}.log"));
            let text = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            (*name, text)
        })
        .collect()
}

fn soccer_run(prefix: &str, out: &Path) -> Command {
    let mut cmd = Command::new(soccer_bin());
    cmd.current_dir(workspace_root())
        .args([
            "run",
            "--duration",
            "4",
            "--opponent",
            "still",
            "--prefix",
            prefix,
        ])
        .arg("--out")
        .arg(out)
        .env_remove("SOCCER_LOG")
        .env_remove("IOX2_LOG_LEVEL")
        .env_remove("JOURNAL_STREAM");
    cmd
}

/// `soccer run --log debug` with no `SOCCER_LOG` around: the launcher and all nine services
/// log at debug (each names its level in its first debug line), and every line of each has
/// its time and level. Then `SOCCER_LOG=warn` with the launcher's stderr on a full disk: the
/// run still succeeds, and no service wrote an info or debug line.
#[test]
fn every_line_of_every_process_has_time_and_level_and_the_level_reaches_every_service() {
    let _one = serial();
    let prefix = unique_prefix("logs");
    let _cleanup = Cleanup(prefix.clone());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("debug");
    let from = monotonic_ns();
    let run = soccer_run(&prefix, &out)
        .args(["--log", "debug"])
        .output()
        .expect("soccer runs");
    let to = monotonic_ns();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{}: {err}", run.status);
    let levels = check_lines(&err, "soccer", from, to);
    assert!(levels.iter().any(|l| l == "DEBUG"), "soccer: {err}");
    assert!(
        err.contains("every service gets SOCCER_LOG=debug IOX2_LOG_LEVEL=warn"),
        "{err}"
    );
    for (name, text) in service_logs(&out) {
        check_lines(&text, name, from, to);
        assert!(
            text.lines()
                .any(|l| l.contains(" DEBUG ") && l.contains("SOCCER_LOG=debug")),
            "{name}.log has no DEBUG line naming its level: {text}"
        );
    }

    let out = dir.path().join("warn");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let from = monotonic_ns();
    let status = soccer_run(&prefix, &out)
        .env("SOCCER_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(full)
        .status()
        .expect("soccer runs");
    let to = monotonic_ns();
    assert!(status.success(), "a launcher whose stderr fails: {status}");
    assert!(out.join("summary.json").exists());
    for (name, text) in service_logs(&out) {
        let levels = check_lines(&text, name, from, to);
        assert!(
            levels.iter().all(|l| l == "WARN" || l == "ERROR"),
            "{name} at SOCCER_LOG=warn: {text}"
        );
    }
}

/// A bad `SOCCER_LOG` or `IOX2_LOG_LEVEL` is one error line naming the variable and exit
/// code 2, in the launcher, a service and the trainer alike, before anything starts.
#[test]
fn a_bad_level_is_one_line_naming_the_variable_and_exit_code_2() {
    soccer_bin();
    let dir = tempfile::tempdir().unwrap();
    for (var, value) in [("SOCCER_LOG", "verbose"), ("IOX2_LOG_LEVEL", "loud")] {
        for (bin, args) in [
            (soccer_bin(), vec!["run", "--duration", "1"]),
            (bin_dir().join("vision"), vec![]),
            (bin_dir().join("soccer-trainer"), vec!["train"]),
        ] {
            let out = Command::new(&bin)
                .args(&args)
                .current_dir(dir.path())
                .env(var, value)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{} {var}: {err}", bin.display());
            assert_eq!(err.lines().count(), 1, "{err}");
            assert!(
                err.contains(" ERROR ") && err.contains(&format!("{var}=\"{value}\"")),
                "{err}"
            );
        }
    }
    // `--log` is checked too (clap's message, exit 2).
    let out = Command::new(soccer_bin())
        .args(["run", "--log", "loud"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// With stderr the journal's stream (`JOURNAL_STREAM` names its device and inode), each line
/// starts with the level's priority (`<3>` for an error); with a variable naming another
/// file, inherited from elsewhere, it does not.
#[test]
fn under_the_journal_lines_carry_its_priority_prefix() {
    use std::os::unix::fs::MetadataExt;
    soccer_bin();
    let dir = tempfile::tempdir().unwrap();
    let stream = dir.path().join("journal");
    let other = dir.path().join("other");
    std::fs::write(&other, "").unwrap();
    for (named, prefix) in [(&stream, "<3>"), (&other, "")] {
        let file = std::fs::File::create(&stream).unwrap();
        let meta = std::fs::metadata(named).unwrap();
        let status = Command::new(bin_dir().join("vision"))
            .arg("--config")
            .arg(dir.path().join("missing.toml"))
            .env("JOURNAL_STREAM", format!("{}:{}", meta.dev(), meta.ino()))
            .stderr(file)
            .status()
            .unwrap();
        assert_eq!(status.code(), Some(2));
        let text = std::fs::read_to_string(&stream).unwrap();
        let line = text
            .strip_prefix(prefix)
            .unwrap_or_else(|| panic!("{text}"));
        assert!(!line.starts_with('<'), "{text}");
        assert!(parse_line(line.trim_end(), "vision").is_some(), "{text}");
        assert!(line.contains("ERROR vision: ") && line.contains("missing.toml"));
    }
}

/// A service whose stderr is a full disk runs, logs at trace (iceoryx2's too) into it, stops
/// on SIGTERM with exit code 0 and writes its exit report.
#[test]
fn a_service_whose_stderr_fails_runs_and_exits_0() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let prefix = unique_prefix("logfull");
    let _cleanup = Cleanup(prefix.clone());
    let config_file = isolated_config(&prefix, dir.path());
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let mut control = Command::new(bin_dir().join("control"))
        .arg("--config")
        .arg(&config_file)
        .arg("--out")
        .arg(dir.path().join("out"))
        .env("SOCCER_LOG", "trace")
        .env("IOX2_LOG_LEVEL", "trace")
        .stderr(full)
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    assert!(control.try_wait().unwrap().is_none(), "control still runs");
    // SAFETY: signalling our own child.
    unsafe { libc::kill(control.id() as i32, libc::SIGTERM) };
    let status = control.wait().unwrap();
    assert!(status.success(), "{status}");
    let report = dir.path().join("out/proc/control.json");
    assert!(report.exists(), "{}", report.display());
}
