//! Every exit report the stack wrote before the reports were typed (`tests/data/reports/`)
//! reads back into its struct and writes out unchanged: the JSON shapes stay what they were.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;
use shared_types::reports::{
    ControlReport, ExitReport, FieldSimReport, SrpTxReport, StrategyReport, VisionReport,
};

fn fixture(name: &str) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/reports")
        .join(name);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).unwrap()
}

fn round_trip<T: Serialize + DeserializeOwned>(name: &str) -> ExitReport<T> {
    let before = fixture(name);
    let report: ExitReport<T> =
        serde_json::from_value(before.clone()).unwrap_or_else(|e| panic!("{name}: {e}"));
    let after = serde_json::to_value(&report).unwrap();
    assert_eq!(after, before, "{name} changed when written again");
    report
}

#[test]
fn every_exit_report_reads_back_and_writes_out_unchanged() {
    let sim = round_trip::<FieldSimReport>("field-sim.json");
    assert_eq!(sim.body.as_ref().map(|b| b.robots.len()), Some(5));
    round_trip::<VisionReport>("vision.json");
    let s = round_trip::<StrategyReport>("strategy.json");
    assert_eq!(s.body.unwrap().policy.source, None);
    let s = round_trip::<StrategyReport>("strategy-policy.json");
    assert_eq!(s.body.unwrap().policy.algorithm.as_deref(), Some("zsq"));
    round_trip::<ControlReport>("control.json");
    let tx = round_trip::<SrpTxReport>("srp-tx-0.json");
    assert_eq!(tx.steady_allocs, Some(0));
    assert_eq!(tx.exempt_threads, ["latency-writer"]);
}

/// A field-sim report from before the robots' `last_frame_closing` existed reads as false,
/// and is written out with it.
#[test]
fn a_report_without_last_frame_closing_reads_as_not_closed() {
    let mut before = fixture("field-sim.json");
    for r in before["robots"].as_array_mut().unwrap() {
        assert!(r
            .as_object_mut()
            .unwrap()
            .remove("last_frame_closing")
            .is_some());
    }
    let report: ExitReport<FieldSimReport> = serde_json::from_value(before).unwrap();
    let robots = report.body.unwrap().robots;
    assert!(robots.iter().all(|r| !r.last_frame_closing), "{robots:?}");
}

#[test]
fn a_failed_service_reports_its_error_and_no_body() {
    let r = round_trip::<SrpTxReport>("srp-tx-error.json");
    assert_eq!(r.body, None);
    assert_eq!(r.error.as_deref(), Some("robot 9 is not in the config"));
    assert_eq!((r.exit_code, r.steady_allocs), (1, None));
}

/// `ticks_by_mode` is keyed by `ControlMode::name`; a name it does not know, or a missing
/// one, is refused rather than dropped or zeroed.
#[test]
fn ticks_by_mode_is_keyed_by_the_mode_names() {
    use shared_types::reports::TicksByMode;
    use shared_types::ControlMode;
    let t = TicksByMode([1, 2, 3, 4, 5]);
    let text = serde_json::to_string(&t).unwrap();
    assert_eq!(
        text,
        r#"{"connecting":1,"strategy":2,"safe":3,"stopped":4,"estop":5}"#
    );
    assert_eq!(serde_json::from_str::<TicksByMode>(&text).unwrap(), t);
    for m in ControlMode::ALL {
        assert_eq!(m.name().parse::<ControlMode>(), Ok(m));
        assert_eq!(m.to_string(), m.name());
    }
    let unknown = r#"{"connecting":1,"strategy":2,"safe":3,"stopped":4,"halt":5}"#;
    let e = serde_json::from_str::<TicksByMode>(unknown).unwrap_err();
    assert!(e.to_string().contains("unknown control mode `halt`"), "{e}");
    let missing = r#"{"connecting":1,"strategy":2,"safe":3,"stopped":4}"#;
    let e = serde_json::from_str::<TicksByMode>(missing).unwrap_err();
    assert!(e.to_string().contains("missing field `estop`"), "{e}");
}
