//! `soccer top` against a real stack: attached to a running `soccer run`, one frame
//! (`--once`) shows the score, every hop that has logged data, and every robot; without a
//! stack it says so and exits 1. The stack runs under a prefix of its own and is cleaned up
//! whatever happens. Behaviour only, never a timing.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use latency_tests::{soccer_bin, unique_prefix, workspace_root};
use shared_types::hops::PIPELINE;

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// Stops the run if the test fails early, then removes whatever is left of its stack.
struct Cleanup {
    prefix: String,
    run: Option<Child>,
}

impl Drop for Cleanup {
    fn drop(&mut self) {
        if let Some(mut child) = self.run.take() {
            // SAFETY: signalling our own child by its pid.
            unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
            let _ = child.wait();
        }
        latency_tests::remove_prefix(&self.prefix);
    }
}

fn top(prefix: &str) -> Output {
    Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args(["top", "--once", "--prefix", prefix])
        .stdin(Stdio::null())
        .output()
        .expect("soccer top runs")
}

/// The pipeline hops whose logs hold at least one sample so far.
fn hops_with_data(dir: &Path) -> Vec<&'static str> {
    let mut logs = Vec::new();
    if let Ok(entries) = std::fs::read_dir(dir.join("latency")) {
        for e in entries.flatten() {
            if e.path().extension().is_some_and(|x| x == "hlog") {
                logs.push(runtime::latency::read_log(&e.path()).expect("log readable"));
            }
        }
    }
    PIPELINE
        .iter()
        .copied()
        .filter(|hop| {
            logs.iter().any(|l| {
                l.tags
                    .get(*hop)
                    .is_some_and(|ivs| ivs.iter().any(|i| !i.histogram.is_empty()))
            })
        })
        .collect()
}

#[test]
fn top_once_shows_score_hops_and_robots_of_a_running_stack() {
    let _one = serial();
    let out = tempfile::tempdir().unwrap();
    let prefix = unique_prefix("top");
    let mut cleanup = Cleanup {
        prefix: prefix.clone(),
        run: None,
    };
    let child = Command::new(soccer_bin())
        .current_dir(workspace_root())
        .args(["run", "--duration", "12", "--prefix", &prefix])
        .arg("--out")
        .arg(out.path())
        .stdout(Stdio::null())
        .spawn()
        .expect("soccer run starts");
    cleanup.run = Some(child);

    // Wait until the stack is assembled and has logged a few seconds (a generous bound:
    // the machine may be loaded; this waits for a state, it measures nothing).
    let ready = out.path().join("proc").join("stack.ready");
    let deadline = Instant::now() + Duration::from_secs(60);
    while !ready.exists() {
        assert!(Instant::now() < deadline, "the stack never became ready");
        let run = cleanup.run.as_mut().unwrap();
        assert!(
            run.try_wait().unwrap().is_none(),
            "soccer run ended before it was ready"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_secs(4));

    let hops = hops_with_data(out.path());
    let shown = top(&prefix);
    let text = String::from_utf8_lossy(&shown.stdout);
    assert!(
        shown.status.success(),
        "soccer top exited with {}: {}\n{text}",
        shown.status,
        String::from_utf8_lossy(&shown.stderr)
    );

    assert!(text.contains(&format!("stack {prefix:?}")), "{text}");
    let score = text
        .lines()
        .find(|l| l.contains("score: us "))
        .unwrap_or_else(|| panic!("no score line:\n{text}"));
    assert!(score.contains(" them"), "{score}");

    assert!(
        !hops.is_empty(),
        "the logs hold data after 4 s of a ready stack"
    );
    for hop in &hops {
        assert!(
            text.lines()
                .any(|l| l.split_whitespace().next() == Some(hop)),
            "hop {hop} has data but no row:\n{text}"
        );
    }

    let robots: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("robot "))
        .skip(1)
        .filter(|l| l.starts_with(|c: char| c.is_ascii_digit()))
        .collect();
    assert_eq!(robots.len(), 5, "{text}");
    for (id, row) in robots.iter().enumerate() {
        let cols: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(cols[0], id.to_string(), "{row}");
        assert_ne!(cols[1], "-", "robot {id} has a link state: {row}");
    }
    let physics = text
        .lines()
        .find(|l| l.contains("physics steps"))
        .unwrap_or_else(|| panic!("no physics row:\n{text}"));
    assert_ne!(
        physics.split_whitespace().nth(1),
        Some("-"),
        "field-sim's rate is known: {physics}"
    );

    // The run ends by itself and is unharmed by the observer.
    let status = cleanup.run.take().unwrap().wait().unwrap();
    assert!(status.success(), "soccer run exited with {status}");
    assert!(runtime::ipc::stack_resources(&prefix).is_empty());
}

#[test]
fn top_without_a_running_stack_says_so_and_exits_1() {
    let prefix = unique_prefix("topnone");
    let _cleanup = Cleanup {
        prefix: prefix.clone(),
        run: None,
    };
    let shown = top(&prefix);
    let err = String::from_utf8_lossy(&shown.stderr);
    assert_eq!(shown.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("no stack {prefix:?} is running")),
        "{err}"
    );
    assert!(shown.stdout.is_empty());
}
