//! `latency-bench` end to end with a handful of samples: every transport at both payload
//! sizes is in the report, measured with exactly the samples asked for (or, for Zenoh
//! without the feature, skipped with a reason), and no iceoryx2 resource is left behind.
//! No timing is asserted.

use std::process::{Command, Stdio};

use serde_json::Value;

const BENCH: &str = env!("CARGO_BIN_EXE_latency-bench");

const TRANSPORTS: [&str; 8] = [
    "cache-line-floor",
    "iceoryx2-poll",
    "iceoryx2-event",
    "own-hop",
    "uds-stream",
    "uds-stream-4mib",
    "udp-loopback",
    "zenoh-shm",
];

#[test]
fn a_tiny_run_reports_every_transport_at_both_sizes() {
    let out = tempfile::tempdir().unwrap();
    let samples = 50u64;
    let child = Command::new(BENCH)
        .args([
            "--samples",
            &samples.to_string(),
            "--warmup",
            "10",
            "--gap-us",
            "200",
        ])
        .arg("--out")
        .arg(out.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("latency-bench starts");
    let prefix = format!("bench-{}", child.id());
    let result = child.wait_with_output().expect("latency-bench runs");
    let leftovers = runtime::ipc::stack_resources(&prefix);
    runtime::ipc::remove_stack_resources(&prefix);
    assert!(
        result.status.success(),
        "latency-bench exited with {}",
        result.status
    );
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");

    let bytes = std::fs::read(out.path().join("ipc-compare.json")).expect("ipc-compare.json");
    let report: Value = serde_json::from_slice(&bytes).expect("ipc-compare.json is JSON");
    assert!(report["method"].as_str().is_some_and(|m| !m.is_empty()));
    assert!(report["machine"]["cores"].as_u64().is_some());
    assert!(report["machine"]["kernel"].as_str().is_some());
    let entries = report["entries"].as_array().expect("entries");
    for payload in [64u64, 640 * 480 * 3] {
        for transport in TRANSPORTS {
            let found: Vec<&Value> = entries
                .iter()
                .filter(|e| e["transport"] == transport && e["payload_bytes"] == payload)
                .collect();
            assert_eq!(found.len(), 1, "{transport} at {payload} B: {found:?}");
            let e = found[0];
            assert!(
                e.get("failed").is_none(),
                "{transport} at {payload} B failed: {e}"
            );
            match e.get("skipped") {
                Some(reason) => {
                    assert_eq!(transport, "zenoh-shm", "only zenoh may be skipped: {e}");
                    assert!(reason.as_str().is_some_and(|r| r.contains("zenoh")), "{e}");
                }
                None => {
                    assert_eq!(e["count"], samples, "{transport} at {payload} B: {e}");
                    for key in ["p50_ns", "p99_ns", "p999_ns", "max_ns"] {
                        assert!(e[key].as_u64().is_some(), "{transport} {payload} B {key}");
                    }
                }
            }
        }
    }
    for key in [
        "own_hop_vs_iceoryx2_event_p50",
        "uds_vs_iceoryx2_frame_p50",
        "uds_vs_iceoryx2_frame_p99",
    ] {
        assert!(report["ratios"][key].as_f64().is_some(), "ratio {key}");
    }
}

#[test]
fn a_wrong_flag_is_an_error_that_names_it() {
    let out = Command::new(BENCH)
        .args(["--out", "/nonexistent-never-written", "--sampels", "5"])
        .output()
        .expect("latency-bench runs");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--sampels"), "{stderr}");
}

#[test]
fn help_describes_the_flags() {
    let out = Command::new(BENCH)
        .arg("--help")
        .output()
        .expect("latency-bench runs");
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    for flag in ["--out", "--samples", "--warmup", "--gap-us", "--transports"] {
        assert!(stdout.contains(flag), "{flag} missing from --help");
    }
    assert!(!stdout.contains("--role"), "internal flags are hidden");
}
