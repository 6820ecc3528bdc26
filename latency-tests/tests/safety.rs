//! Safety you can rely on, against the real processes: the emergency stop is latched for the
//! prefix (a restart of control, of a transmitter or of the whole stack does not lose it, a
//! new `soccer run` starts latched, only `soccer estop --release` ends it), and a launcher
//! killed while one of its services is SIGSTOPped leaves no process behind. Judged from
//! ground truth (every wheel reference) and from the processes the OS lists. One test at a
//! time, each stack under its own prefix. Behaviour only, never a timing.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use latency_tests::{processes_mentioning, service_pid, soccer_bin, unique_prefix, workspace_root};
use runtime::ipc::{Ipc, Qos, Subscriber};
use serde_json::Value;
use shared_types::{GroundTruth, TruthCommand};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// Ends whatever the test started and removes what is left of its prefix.
struct Cleanup {
    prefix: String,
    children: Vec<Child>,
}

impl Drop for Cleanup {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
        latency_tests::remove_prefix(&self.prefix);
    }
}

fn read_json(path: &Path) -> Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).expect("JSON")
}

fn soccer(args: &[&str]) -> Output {
    Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("soccer runs")
}

fn run_in_background(prefix: &str, out: &Path, extra: &[&str]) -> Child {
    Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args(["run", "--opponent", "still", "--prefix", prefix])
        .args(extra)
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("soccer runs")
}

/// Waits until `path` exists (the launcher wrote it), at most 30 s.
fn wait_for(path: &Path) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while !path.exists() {
        assert!(
            Instant::now() < deadline,
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The test's view of ground truth. Opened only once the launcher has prepared the prefix
/// (it removes every stale file of the prefix first), and dropped before the stack stops.
struct Truth {
    sub: Subscriber<GroundTruth>,
    _ipc: Ipc,
}

impl Truth {
    fn new(prefix: &str) -> Truth {
        let ipc = Ipc::new(prefix, &format!("test-{}", std::process::id())).unwrap();
        let sub = ipc
            .subscriber::<GroundTruth>(shared_types::services::GROUND_TRUTH, Qos::STREAM)
            .unwrap();
        Truth { sub, _ipc: ipc }
    }

    /// Every frame that arrives during `d`.
    fn frames_for(&self, d: Duration) -> Vec<GroundTruth> {
        let end = Instant::now() + d;
        let mut frames = Vec::new();
        while Instant::now() < end {
            while let Ok(Some(t)) = self.sub.next() {
                frames.push(t);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        frames
    }

    /// Waits up to `within` for a frame in which some robot plays and drives; the time it
    /// took.
    fn until_play(&self, within: Duration) -> Option<Duration> {
        let start = Instant::now();
        while start.elapsed() < within {
            while let Ok(Some(t)) = self.sub.next() {
                if moving(&t).is_some() {
                    return Some(start.elapsed());
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    }
}

/// The first of our robots in `t` with a non-zero wheel reference or a command that plays.
fn moving(t: &GroundTruth) -> Option<usize> {
    (0..usize::from(t.team_size)).find(|&i| {
        let r = &t.ours[i];
        r.left_ref_mm_s != 0.0
            || r.right_ref_mm_s != 0.0
            || TruthCommand::from_u8(t.command[i]).plays()
    })
}

/// Asserts that in every frame of `frames` (at least `min` of them) every wheel reference is
/// 0 and no robot plays.
fn assert_held(frames: &[GroundTruth], min: usize, what: &str) {
    assert!(
        frames.len() >= min,
        "{what}: only {} frames of ground truth",
        frames.len()
    );
    for t in frames {
        if let Some(i) = moving(t) {
            panic!(
                "{what}: robot {i} moved in frame {} while the stop was latched: {:?}, command byte {:#04x}",
                t.frame_no, t.ours[i], t.command[i]
            );
        }
    }
}

fn sigkill(pid: i32) {
    // SAFETY: plain kill(2) of a process this test started (through the launcher).
    unsafe { libc::kill(pid, libc::SIGKILL) };
}

#[test]
fn the_emergency_stop_holds_across_restarts_and_runs_until_it_is_released() {
    let _one = serial();
    let out = tempfile::tempdir().unwrap();
    let prefix = unique_prefix("latch");
    let mut cleanup = Cleanup {
        prefix: prefix.clone(),
        children: Vec::new(),
    };
    let first = out.path().join("first");
    let needle = first.display().to_string();
    cleanup
        .children
        .push(run_in_background(&prefix, &first, &[]));
    wait_for(&first.join("stack.toml"));
    let truth = Truth::new(&prefix);
    truth
        .until_play(Duration::from_secs(40))
        .expect("the robots play before the stop");
    // Three live views open: each only watches, so the stop still gets through.
    for _ in 0..3 {
        let top = Command::new(soccer_bin())
            .current_dir(workspace_root())
            .args(["top", "--prefix", &prefix])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        cleanup.children.push(top);
    }
    std::thread::sleep(Duration::from_secs(2));
    let o = soccer(&["estop", "--prefix", &prefix]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The stop reaches every robot within a frame or two; from then on nothing moves.
    let _ = truth.frames_for(Duration::from_millis(100));
    assert_held(
        &truth.frames_for(Duration::from_secs(1)),
        30,
        "after the stop",
    );
    // kill -9 of control: the supervisor restarts it, and it starts latched.
    let control = service_pid(&needle, "control", "").expect("control runs");
    sigkill(control);
    assert_held(
        &truth.frames_for(Duration::from_secs(4)),
        120,
        "control restarted",
    );
    assert!(service_pid(&needle, "control", "").is_some_and(|p| p != control));
    // kill -9 of a transmitter: its successor sends only stops.
    let tx = service_pid(&needle, "srp-tx", "--robot 0").expect("srp-tx-0 runs");
    sigkill(tx);
    assert_held(
        &truth.frames_for(Duration::from_secs(4)),
        120,
        "srp-tx-0 restarted",
    );
    // Stop the stack while latched: the latch outlives it.
    drop(truth);
    let mut run = cleanup.children.remove(0);
    // SAFETY: signalling our own child.
    unsafe { libc::kill(run.id() as i32, libc::SIGINT) };
    assert!(run.wait().unwrap().success());
    let s = read_json(&first.join("summary.json"));
    assert_eq!(s["estop"]["latched_at_end"], true, "{:#}", s["estop"]);
    // A new run starts, latched, and says so.
    let second = out.path().join("second");
    let mut run = run_in_background(&prefix, &second, &["--duration", "25"]);
    wait_for(&second.join("stack.toml"));
    let truth = Truth::new(&prefix);
    assert_held(
        &truth.frames_for(Duration::from_secs(12)),
        300,
        "a new run, latched",
    );
    let o = soccer(&["estop", "--release", "--yes", "--prefix", &prefix]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let back = truth.until_play(Duration::from_secs(5));
    eprintln!("play resumed {back:?} after the release");
    assert!(back.is_some(), "the robots play again after the release");
    drop(truth);
    let status = run.wait().unwrap();
    let mut err = String::new();
    use std::io::Read as _;
    run.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(status.success(), "{err}");
    assert!(err.contains("EMERGENCY STOP LATCHED"), "{err}");
    let s = read_json(&second.join("summary.json"));
    assert_eq!(s["estop"]["latched_at_start"], true, "{:#}", s["estop"]);
    assert_eq!(s["estop"]["latched_at_end"], false, "{:#}", s["estop"]);
    assert!(runtime::ipc::stack_resources(&prefix).is_empty());
}

#[test]
fn a_launcher_killed_while_a_service_is_stopped_leaves_no_process() {
    let _one = serial();
    let out = tempfile::tempdir().unwrap();
    let prefix = unique_prefix("orph");
    let mut cleanup = Cleanup {
        prefix: prefix.clone(),
        children: Vec::new(),
    };
    let dir = out.path().join("run");
    let needle = dir.display().to_string();
    // Become the services' reaper when the launcher dies, as a service manager or a
    // container's init is: then their process groups are not orphaned, and the kernel's
    // SIGHUP + SIGCONT to orphaned stopped groups does not come to the rescue.
    // SAFETY: prctl with plain integer arguments.
    unsafe { libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) };
    let mut run = run_in_background(&prefix, &dir, &[]);
    let deadline = Instant::now() + Duration::from_secs(30);
    while !dir.join("proc/stack.ready").exists() {
        assert!(Instant::now() < deadline, "the stack did not assemble");
        std::thread::sleep(Duration::from_millis(50));
    }
    let vision = service_pid(&needle, "vision", "").expect("vision runs");
    // SAFETY: signalling a process this test started (through the launcher).
    unsafe { libc::kill(vision, libc::SIGSTOP) };
    run.kill().unwrap();
    run.wait().unwrap();
    cleanup.children.clear();
    std::thread::sleep(Duration::from_secs(5));
    let left = processes_mentioning(&needle);
    // Reap what came to us (and kill what is left, so a failure leaves nothing behind).
    for &pid in &left {
        sigkill(pid);
    }
    // SAFETY: waitpid on our own (adopted) children, without blocking.
    while unsafe { libc::waitpid(-1, std::ptr::null_mut(), libc::WNOHANG) } > 0 {}
    assert!(
        left.is_empty(),
        "processes of the stack left 5 s after the launcher died: {left:?}"
    );
}
