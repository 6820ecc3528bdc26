//! `summary.json` and `faults.json` written before they became typed structs read back into
//! [`Summary`] and [`Report`] and write out unchanged: the JSON shapes stay what they were.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;
use soccer::faults::Report;
use soccer::summary::Summary;

fn round_trip<T: Serialize + DeserializeOwned>(name: &str) -> T {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared-types/tests/data/reports")
        .join(name);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let before: Value = serde_json::from_slice(&bytes).unwrap();
    let typed: T = serde_json::from_value(before.clone()).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(
        serde_json::to_value(&typed).unwrap(),
        before,
        "{name} changed"
    );
    typed
}

#[test]
fn summaries_read_back_and_write_out_unchanged() {
    let s: Summary = round_trip("summary.json");
    assert_eq!(s.processes.len(), 9);
    assert!(s.latency_us.is_some() && s.loops.is_some());
    let s: Summary = round_trip("summary-policy.json");
    assert_eq!(s.strategy.unwrap().algorithm.as_deref(), Some("zsq"));
    let s: Summary = round_trip("summary-faults.json");
    assert_eq!(s.vision_error.frames_matched, 0);
}

#[test]
fn fault_reports_read_back_and_write_out_unchanged() {
    let r: Report = round_trip("faults.json");
    assert!(r.passed);
    assert_eq!(r.scenarios.len(), 18);
    let r: Report = round_trip("faults-failed.json");
    assert!(!r.passed);
    assert_eq!(r.scenarios.iter().filter(|v| !v.passed).count(), 5);
}
