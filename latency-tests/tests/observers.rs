//! Observers do not disturb the stack: `soccer top` attached to a running stack for most of
//! its run, two `soccer top --once` that join and leave meanwhile, and a subscriber of every
//! relay service in this process (as the Python examples are) cost every service process 0
//! steady-state allocations. They read the launcher's relay (`soccer/observe/...`), which
//! carries the services' own payloads. Behaviour and counts only, never a timing.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use latency_tests::{soccer_bin, unique_prefix, workspace_root};
use runtime::ipc::{Ipc, Qos, Subscriber, ZeroCopySend};
use serde_json::Value;
use shared_types::services::{self, observe};
use shared_types::{ControlStatus, Detections, GameState, LinkStatus, SimTelemetry};

/// Stops what is still running if the test fails early, then removes the stack's files.
struct Cleanup {
    prefix: String,
    children: Vec<Child>,
}

impl Drop for Cleanup {
    fn drop(&mut self) {
        for child in &mut self.children {
            // SAFETY: signalling our own child by its pid.
            unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
            let _ = child.wait();
        }
        latency_tests::remove_prefix(&self.prefix);
    }
}

fn read_json(path: &Path) -> Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).expect("JSON")
}

fn soccer(args: &[&str]) -> Command {
    let mut c = Command::new(soccer_bin());
    c.current_dir(workspace_root()).args(args);
    c
}

/// Every sample the subscribers receive within `d`, polled every 10 ms.
fn collect_all(subs: &mut Relayed, d: Duration) {
    let end = Instant::now() + d;
    while Instant::now() < end {
        subs.poll();
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn drain<T: std::fmt::Debug + Copy + ZeroCopySend + 'static>(s: &Subscriber<T>, into: &mut Vec<T>) {
    while let Ok(Some(v)) = s.next() {
        into.push(v);
    }
}

/// A subscriber of every relay service, as a Python observer opens them.
struct Relayed {
    game: (Subscriber<GameState>, Vec<GameState>),
    detections: (Subscriber<Detections>, Vec<Detections>),
    control: (Subscriber<ControlStatus>, Vec<ControlStatus>),
    telemetry: (Subscriber<SimTelemetry>, Vec<SimTelemetry>),
    links: Vec<(Subscriber<LinkStatus>, Vec<LinkStatus>)>,
    _ipc: Ipc,
}

impl Relayed {
    fn open(prefix: &str) -> Relayed {
        let ipc = Ipc::new(prefix, "test-observer").expect("node");
        let links = (0..5u8)
            .map(|id| {
                let s = ipc
                    .subscriber(&observe(&services::link_status(id)), Qos::STATE)
                    .expect("link relay");
                (s, Vec::new())
            })
            .collect();
        Relayed {
            game: (
                ipc.subscriber(&observe(services::GAME_STATE), Qos::STATE)
                    .expect("game relay"),
                Vec::new(),
            ),
            detections: (
                ipc.subscriber(&observe(services::DETECTIONS), Qos::STATE)
                    .expect("detections relay"),
                Vec::new(),
            ),
            control: (
                ipc.subscriber(&observe(services::CONTROL_STATUS), Qos::STATE)
                    .expect("control relay"),
                Vec::new(),
            ),
            telemetry: (
                ipc.subscriber(&observe(services::SIM_TELEMETRY), Qos::STATE)
                    .expect("telemetry relay"),
                Vec::new(),
            ),
            links,
            _ipc: ipc,
        }
    }

    fn poll(&mut self) {
        drain(&self.game.0, &mut self.game.1);
        drain(&self.detections.0, &mut self.detections.1);
        drain(&self.control.0, &mut self.control.1);
        drain(&self.telemetry.0, &mut self.telemetry.1);
        for (s, v) in &mut self.links {
            drain(s, v);
        }
    }
}

/// Samples per second of `ts` (timestamps, ns) over the span they cover.
fn rate_hz(ts: &[u64]) -> f64 {
    match (ts.first(), ts.last()) {
        (Some(a), Some(b)) if b > a => (ts.len() - 1) as f64 * 1e9 / (b - a) as f64,
        _ => 0.0,
    }
}

#[test]
fn soccer_top_and_a_relay_subscriber_cost_every_service_no_steady_state_allocation() {
    let out = tempfile::tempdir().unwrap();
    let prefix = unique_prefix("observe");
    let mut cleanup = Cleanup {
        prefix: prefix.clone(),
        children: Vec::new(),
    };
    let run = soccer(&["run", "--duration", "30", "--opponent", "still"])
        .args(["--prefix", &prefix])
        .arg("--out")
        .arg(out.path())
        .stdout(Stdio::null())
        .spawn()
        .expect("soccer run starts");
    cleanup.children.push(run);

    // Wait for the stack to be assembled, then past the start of its steady state (1 s
    // after stack.ready). A generous bound: this waits for a state, it measures nothing.
    let ready = out.path().join("proc").join("stack.ready");
    let deadline = Instant::now() + Duration::from_secs(60);
    while !ready.exists() {
        assert!(Instant::now() < deadline, "the stack never became ready");
        assert!(
            cleanup.children[0].try_wait().unwrap().is_none(),
            "soccer run ended before it was ready"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_secs(2));

    // `soccer top` without a terminal redraws its frame each second until interrupted.
    let top_out = out.path().join("top.txt");
    let top = soccer(&["top", "--prefix", &prefix])
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&top_out).unwrap())
        .stderr(Stdio::piped())
        .spawn()
        .expect("soccer top starts");
    cleanup.children.push(top);

    // A Python-like observer: every relay service, read for 4 s; it leaves after two more
    // observers joined and left.
    let mut relayed = Relayed::open(&prefix);
    collect_all(&mut relayed, Duration::from_secs(4));
    let Relayed {
        game,
        detections,
        control,
        telemetry,
        links,
        _ipc,
    } = relayed;
    for _ in 0..2 {
        let once = soccer(&["top", "--once", "--prefix", &prefix])
            .stdin(Stdio::null())
            .output()
            .expect("soccer top --once runs");
        assert!(
            once.status.success(),
            "soccer top --once: {}",
            String::from_utf8_lossy(&once.stderr)
        );
        assert!(String::from_utf8_lossy(&once.stdout).contains("score: us "));
    }
    let links: Vec<Vec<LinkStatus>> = links.into_iter().map(|(_, v)| v).collect();
    drop((game.0, detections.0, control.0, telemetry.0, _ipc));

    // The relay carries the services' own payloads at 10 Hz or more.
    let game_t: Vec<u64> = game.1.iter().map(|g| g.t_ns).collect();
    let det_t: Vec<u64> = detections.1.iter().map(|d| d.stamp.publish_ns).collect();
    let control_t: Vec<u64> = control.1.iter().map(|c| c.t_ns).collect();
    let tele_t: Vec<u64> = telemetry.1.iter().map(|s| s.t_ns).collect();
    for (name, ts) in [
        ("game state", &game_t),
        ("detections", &det_t),
        ("control status", &control_t),
        ("telemetry", &tele_t),
    ] {
        assert!(ts.len() >= 20, "{name}: {} samples in 4 s", ts.len());
        assert!(
            ts.windows(2).all(|w| w[0] < w[1]),
            "{name}: each sample new"
        );
        assert!(rate_hz(ts) >= 9.0, "{name}: {:.1} Hz", rate_hz(ts));
    }
    assert!(
        detections
            .1
            .windows(2)
            .all(|w| w[0].stamp.frame_no < w[1].stamp.frame_no),
        "detections in frame order"
    );
    assert!(
        detections.1.iter().any(|d| d.ball.valid == 1),
        "the ball is seen"
    );
    let steps: Vec<u64> = telemetry.1.iter().map(|s| s.physics_steps).collect();
    assert!(steps.windows(2).all(|w| w[0] < w[1]), "physics steps count");
    let ticks: Vec<u64> = control.1.iter().map(|c| c.ticks).collect();
    assert!(
        ticks.windows(2).all(|w| w[0] < w[1]),
        "control's ticks count"
    );
    for (id, v) in links.iter().enumerate() {
        let ts: Vec<u64> = v.iter().map(|l| l.t_ns).collect();
        assert!(
            v.iter().all(|l| usize::from(l.robot_id) == id),
            "robot {id}"
        );
        assert!(
            rate_hz(&ts) >= 9.0,
            "robot {id}'s link: {:.1} Hz",
            rate_hz(&ts)
        );
    }

    // top stays attached for most of the run, then quits on Ctrl-C.
    std::thread::sleep(Duration::from_secs(12));
    let mut top = cleanup.children.pop().unwrap();
    // SAFETY: signalling our own child by its pid.
    unsafe { libc::kill(top.id() as i32, libc::SIGINT) };
    let status = top.wait().unwrap();
    let mut err = String::new();
    if let Some(mut e) = top.stderr.take() {
        use std::io::Read as _;
        let _ = e.read_to_string(&mut err);
    }
    assert!(status.success(), "soccer top exited with {status}: {err}");
    let frames = std::fs::read_to_string(&top_out).unwrap();
    assert!(
        frames.matches("score: us ").count() >= 10,
        "top drew a frame each second:\n{frames}"
    );

    let status = cleanup.children.pop().unwrap().wait().unwrap();
    assert!(status.success(), "soccer run exited with {status}");
    let s = read_json(&out.path().join("summary.json"));
    let processes = s["processes"].as_array().unwrap();
    assert_eq!(processes.len(), 1 + 5 + 3);
    let allocs: Vec<String> = processes
        .iter()
        .map(|p| format!("{} {}", p["name"], p["steady_allocs"]))
        .collect();
    for p in processes {
        assert_eq!(p["exit_code"], 0, "{p}");
        // Measured (a process never marked steady reports null) and zero.
        assert_eq!(p["steady_allocs"], 0, "watched by observers: {allocs:?}");
    }
    assert_eq!(s["iceoryx2"]["files_left"], 0);
    assert!(runtime::ipc::stack_resources(&prefix).is_empty());
}
