//! `latency-bench` end to end with a handful of samples: every transport at both payload
//! sizes is in the report once, measured in every repetition with exactly the samples asked
//! for (or, for Zenoh without the feature, skipped with a reason); the repetitions were
//! interleaved (the report's `order`) and each entry reports their medians; no iceoryx2
//! resource is left behind. No timing is asserted.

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

/// The median as the report takes it (the middle one of an odd count).
fn median(mut v: Vec<u64>) -> u64 {
    v.sort_unstable();
    v[v.len() / 2]
}

// Guards the aggregation end to end: with `summarise` taking the first repetition instead of
// the median, the p50/p99 checks below fail (some entry's first repetition is not its
// median); with `schedule` measuring all repetitions of a transport in a row (the rep loop
// inside the transport loop), the order check fails.
#[test]
fn a_tiny_run_reports_every_transport_at_both_sizes() {
    let out = tempfile::tempdir().unwrap();
    let samples = 50u64;
    let reps = 3u64;
    let child = Command::new(BENCH)
        .args([
            "--samples",
            &samples.to_string(),
            "--warmup",
            "10",
            "--gap-us",
            "200",
            "--reps",
            &reps.to_string(),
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
    assert_eq!(report["settings"]["reps"], reps);
    let entries = report["entries"].as_array().expect("entries");
    let order = report["order"].as_array().expect("order");
    let mut measured = Vec::new();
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
                    measured.push((transport, payload));
                    assert_eq!(
                        e["count"],
                        samples * reps,
                        "{transport} at {payload} B: {e}"
                    );
                    for key in ["p50_ns", "p99_ns", "p999_ns", "max_ns"] {
                        assert!(e[key].as_u64().is_some(), "{transport} {payload} B {key}");
                    }
                    let each = e["reps"].as_array().expect("reps");
                    assert_eq!(each.len() as u64, reps, "{transport} at {payload} B: {e}");
                    for (i, r) in each.iter().enumerate() {
                        assert_eq!(r["rep"], i as u64, "{e}");
                        assert_eq!(r["count"], samples, "{e}");
                        // Each repetition names its place in the run's order.
                        let at = &order[r["position"].as_u64().expect("position") as usize];
                        assert_eq!(at["transport"], transport, "{e}");
                        assert_eq!(at["payload_bytes"], payload, "{e}");
                        assert_eq!(at["rep"], i as u64, "{e}");
                    }
                    for key in ["p50_ns", "p99_ns", "p999_ns"] {
                        let of_reps = each.iter().map(|r| r[key].as_u64().unwrap()).collect();
                        assert_eq!(
                            e[key],
                            median(of_reps),
                            "{key} of {transport} {payload} B: {e}"
                        );
                    }
                    let p50s: Vec<u64> =
                        each.iter().map(|r| r["p50_ns"].as_u64().unwrap()).collect();
                    assert_eq!(e["p50_ns_min_rep"], *p50s.iter().min().unwrap(), "{e}");
                    assert_eq!(e["p50_ns_max_rep"], *p50s.iter().max().unwrap(), "{e}");
                }
            }
        }
    }
    // Interleaved: every measurement of the run, in order, is repetition after repetition,
    // and within one each size has every measured transport once, in the report's order in
    // even repetitions and reversed in odd ones.
    assert_eq!(order.len(), measured.len() * reps as usize, "{order:?}");
    let taken: Vec<(u64, &str, u64)> = order
        .iter()
        .map(|s| {
            let rep = s["rep"].as_u64().unwrap();
            let t = s["transport"].as_str().unwrap();
            (rep, t, s["payload_bytes"].as_u64().unwrap())
        })
        .collect();
    let mut sizes: Vec<u64> = measured.iter().map(|&(_, p)| p).collect();
    sizes.dedup();
    let expected: Vec<(u64, &str, u64)> = (0..reps)
        .flat_map(|rep| {
            let measured = &measured;
            sizes.iter().flat_map(move |&size| {
                let mut at: Vec<&str> = measured
                    .iter()
                    .filter(|&&(_, p)| p == size)
                    .map(|&(t, _)| t)
                    .collect();
                if rep % 2 == 1 {
                    at.reverse();
                }
                at.into_iter().map(move |t| (rep, t, size))
            })
        })
        .collect();
    assert_eq!(taken, expected);
    for key in [
        "own_hop_vs_iceoryx2_event_p50",
        "own_hop_vs_iceoryx2_event_frame_p50",
        "uds_vs_iceoryx2_frame_p50",
        "uds_vs_iceoryx2_frame_p99",
    ] {
        assert!(report["ratios"][key].as_f64().is_some(), "ratio {key}");
        let within = &report["ratio_reps"][key];
        assert_eq!(
            within["reps"].as_array().map(Vec::len),
            Some(reps as usize),
            "{key}: {within}"
        );
        for k in ["median", "min", "max"] {
            assert!(within[k].as_f64().is_some(), "{key} {k}: {within}");
        }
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
    for flag in [
        "--out",
        "--samples",
        "--frame-samples",
        "--warmup",
        "--gap-us",
        "--rt-priority",
        "--transports",
        "--reps",
    ] {
        assert!(stdout.contains(flag), "{flag} missing from --help");
    }
    assert!(!stdout.contains("--role"), "internal flags are hidden");
}
