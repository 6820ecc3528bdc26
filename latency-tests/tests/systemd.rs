//! `soccer run` under systemd's notify protocol, with the test as the service manager: a
//! datagram socket named by `NOTIFY_SOCKET`, and `WATCHDOG_USEC` set. The unit file itself
//! is checked against the config it must fit.

use std::os::unix::net::UnixDatagram;
use std::path::Path;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use latency_tests::{serial, service_pid, soccer_bin, unique_prefix, workspace_root, Cleanup};
use shared_types::time::monotonic_ns;

/// The watchdog timeout the test announces: the launcher pings every quarter of it.
const WATCHDOG_US: u64 = 1_000_000;

/// The test's end of the notify socket: every line of every datagram, with when it came.
struct Manager {
    path: std::path::PathBuf,
    lines: Arc<Mutex<Vec<(u64, String)>>>,
    done: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Manager {
    fn bind(dir: &Path) -> Manager {
        let path = dir.join("notify.sock");
        let sock = UnixDatagram::bind(&path).unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let lines = Arc::new(Mutex::new(Vec::new()));
        let done = Arc::new(AtomicBool::new(false));
        let (l, d) = (lines.clone(), done.clone());
        let thread = std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while !d.load(Ordering::Relaxed) {
                if let Ok(n) = sock.recv(&mut buf) {
                    let t = monotonic_ns();
                    let text = String::from_utf8_lossy(&buf[..n]).into_owned();
                    let mut l = l.lock().unwrap();
                    l.extend(text.lines().map(|line| (t, line.to_string())));
                }
            }
        });
        Manager {
            path,
            lines,
            done,
            thread: Some(thread),
        }
    }

    fn lines(&self) -> Vec<(u64, String)> {
        self.lines.lock().unwrap().clone()
    }

    fn finish(mut self) -> Vec<(u64, String)> {
        // The last datagrams are in the socket's buffer before the launcher exits.
        std::thread::sleep(Duration::from_millis(200));
        self.done.store(true, Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap();
        self.lines()
    }
}

fn soccer_run(config: &Path, prefix: &str, out: &Path, secs: u32, notify: &Path) -> Command {
    let mut cmd = Command::new(soccer_bin());
    cmd.arg("run")
        .arg("--config")
        .arg(config)
        .args(["--prefix", prefix, "--duration", &secs.to_string()])
        .arg("--out")
        .arg(out)
        .env("NOTIFY_SOCKET", notify)
        .env("WATCHDOG_USEC", WATCHDOG_US.to_string())
        .env_remove("WATCHDOG_PID")
        .env_remove("STATE_DIRECTORY");
    cmd
}

fn times_of(lines: &[(u64, String)], what: &str) -> Vec<u64> {
    lines
        .iter()
        .filter(|(_, l)| l == what)
        .map(|(t, _)| *t)
        .collect()
}

/// The variables of `pid`'s environment.
fn environ(pid: i32) -> Vec<String> {
    let raw = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
    raw.split(|b| *b == 0)
        .map(|v| String::from_utf8_lossy(v).into_owned())
        .collect()
}

#[test]
fn the_launcher_says_ready_pings_while_alive_and_says_stopping_last() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let prefix = unique_prefix("sdn");
    let _cleanup = Cleanup(prefix.clone());
    let manager = Manager::bind(dir.path());
    let out = dir.path().join("out");
    let config = workspace_root().join("config/stack.toml");
    let mut child = soccer_run(&config, &prefix, &out, 8, &manager.path)
        .spawn()
        .unwrap();
    // While it runs: no service inherited the notify socket; only the launcher speaks.
    let deadline = monotonic_ns() + 20_000_000_000;
    while times_of(&manager.lines(), "READY=1").is_empty() && monotonic_ns() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let needle = out.display().to_string();
    let control = service_pid(&needle, "control", "").expect("control runs");
    assert!(environ(child.id() as i32)
        .iter()
        .any(|v| v.starts_with("NOTIFY_SOCKET=")));
    let env = environ(control);
    assert!(!env.is_empty(), "control's environment is readable");
    assert!(
        !env.iter()
            .any(|v| v.starts_with("NOTIFY_SOCKET=") || v.starts_with("WATCHDOG_USEC=")),
        "{env:?}"
    );
    assert!(child.wait().unwrap().success());
    let lines = manager.finish();
    let text: Vec<&str> = lines.iter().map(|(_, l)| l.as_str()).collect();

    assert_eq!(text.first(), Some(&"READY=1"), "{text:?}");
    assert_eq!(times_of(&lines, "READY=1").len(), 1, "{text:?}");
    assert_eq!(times_of(&lines, "STOPPING=1").len(), 1, "{text:?}");
    let stopping = text.iter().position(|l| *l == "STOPPING=1").unwrap();
    let pings: Vec<usize> = (0..text.len())
        .filter(|&i| text[i] == "WATCHDOG=1")
        .collect();
    // 8 s at a ping every 250 ms, less the start: well over 10.
    assert!(pings.len() >= 10, "{} pings: {text:?}", pings.len());
    assert!(
        pings.iter().all(|&i| i < stopping),
        "no ping after STOPPING=1: {text:?}"
    );
    // Pings at a quarter of the timeout, never late by half of it.
    let ping_t = times_of(&lines, "WATCHDOG=1");
    let widest = ping_t.windows(2).map(|w| w[1] - w[0]).max().unwrap();
    assert!(widest < WATCHDOG_US * 1000 / 2 + 250_000_000, "{widest} ns");
    let statuses: Vec<&&str> = text.iter().filter(|l| l.starts_with("STATUS=")).collect();
    assert!(
        statuses.iter().any(|s| s.contains("control strategy")
            && s.contains("every service alive")
            && s.contains("score ")),
        "{statuses:?}"
    );
    assert!(
        statuses.iter().any(|s| s.contains("phase play")),
        "{statuses:?}"
    );
}

#[test]
fn a_stalled_service_stops_the_pings_until_it_is_replaced() {
    let _one = serial();
    let dir = tempfile::tempdir().unwrap();
    let prefix = unique_prefix("sdh");
    let _cleanup = Cleanup(prefix.clone());
    // A long first back-off: the replacement starts 1.5 s after the hang was found, time
    // for six pings if the launcher pinged regardless.
    let config = dir.path().join("stack.toml");
    let shipped = std::fs::read_to_string(workspace_root().join("config/stack.toml")).unwrap();
    let slow = shipped.replace("backoff_initial_ms = 50.0", "backoff_initial_ms = 1500.0");
    assert_ne!(slow, shipped);
    std::fs::write(
        &config,
        slow.replace("backoff_max_ms = 1000.0", "backoff_max_ms = 3000.0"),
    )
    .unwrap();
    let manager = Manager::bind(dir.path());
    let out = dir.path().join("out");
    let mut child = soccer_run(&config, &prefix, &out, 14, &manager.path)
        .spawn()
        .unwrap();
    let deadline = monotonic_ns() + 20_000_000_000;
    while times_of(&manager.lines(), "WATCHDOG=1").len() < 8 && monotonic_ns() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let needle = out.display().to_string();
    let vision = service_pid(&needle, "vision", "").expect("vision runs");
    // SAFETY: signalling a process of this test's own stack.
    unsafe { libc::kill(vision, libc::SIGSTOP) };
    let stopped_at = monotonic_ns();
    assert!(child.wait().unwrap().success());
    let lines = manager.finish();

    let events: Vec<serde_json::Value> = std::fs::read_to_string(out.join("supervisor.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let at = |event: &str| {
        events
            .iter()
            .find(|e| {
                e["service"] == "vision"
                    && e["event"] == event
                    && e["t_ns"].as_u64() > Some(stopped_at)
            })
            .and_then(|e| e["t_ns"].as_u64())
            .unwrap_or_else(|| panic!("no {event} of vision after the stop: {events:?}"))
    };
    let (hung, restarted) = (at("hung"), at("started"));
    assert!(restarted > hung + 1_000_000_000, "{hung} {restarted}");
    let pings = times_of(&lines, "WATCHDOG=1");
    let during: Vec<_> = pings
        .iter()
        .filter(|&&t| t > hung && t < restarted)
        .collect();
    assert!(during.is_empty(), "pings while vision was down: {during:?}");
    assert!(
        pings.iter().any(|&t| t > restarted),
        "the pings resume once vision is replaced"
    );
    let text: Vec<&str> = lines.iter().map(|(_, l)| l.as_str()).collect();
    assert!(
        text.iter()
            .any(|l| l.starts_with("STATUS=") && l.contains("a service is down")),
        "{text:?}"
    );
}

/// `key=value` lines of the unit's `[Service]` section.
fn unit_value<'a>(unit: &'a str, key: &str) -> Option<&'a str> {
    unit.lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#'))
        .find_map(|l| l.strip_prefix(key)?.strip_prefix('='))
}

fn seconds(v: &str) -> f64 {
    let v = v.trim();
    if let Some(ms) = v.strip_suffix("ms") {
        ms.parse::<f64>().unwrap() / 1e3
    } else if let Some(min) = v.strip_suffix("min") {
        min.parse::<f64>().unwrap() * 60.0
    } else {
        v.trim_end_matches('s').parse().unwrap()
    }
}

#[test]
fn the_unit_notifies_stops_in_order_keeps_ipc_and_outlasts_a_service_restart() {
    let unit =
        std::fs::read_to_string(workspace_root().join("deploy/systemd/soccer@.service")).unwrap();
    let config: toml::Value = toml::from_str(
        &std::fs::read_to_string(workspace_root().join("config/stack.toml")).unwrap(),
    )
    .unwrap();
    assert_eq!(unit_value(&unit, "Type"), Some("notify"));
    assert_eq!(unit_value(&unit, "NotifyAccess"), Some("main"));
    // SIGTERM to the launcher alone: it stops the stack in order.
    assert_eq!(unit_value(&unit, "KillMode"), Some("mixed"));
    assert_eq!(unit_value(&unit, "RemoveIPC"), Some("no"));
    assert_eq!(unit_value(&unit, "Restart"), Some("on-failure"));
    let rtprio: u32 = unit_value(&unit, "LimitRTPRIO").unwrap().parse().unwrap();
    assert!(rtprio >= 49, "stack.rt_priority goes up to 49");
    assert_eq!(unit_value(&unit, "LimitMEMLOCK"), Some("infinity"));
    let sup = &config["supervision"];
    let ms = |k: &str| sup[k].as_float().unwrap() / 1e3;
    let watchdog = seconds(unit_value(&unit, "WatchdogSec").unwrap());
    assert!(
        watchdog > ms("hang_timeout_ms") + ms("backoff_max_ms"),
        "WatchdogSec={watchdog} must outlast finding a hang and the longest back-off"
    );
    // The ordered stop (1.8 s) and the reports fit in the stop timeout.
    assert!(seconds(unit_value(&unit, "TimeoutStopSec").unwrap()) > 5.0);
    assert!(unit_value(&unit, "ExecStart")
        .unwrap()
        .contains("soccer run --prefix %i"));
}
