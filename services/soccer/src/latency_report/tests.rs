//! The report from sample runs' logs: the `.hgrm` layout against the reference, the SVG,
//! `summary.json`'s keys, coordinated-omission statements, truncated logs, ordering.

use std::time::{Duration, UNIX_EPOCH};

use runtime::latency::{Clock, LatencyLog, RecorderOptions, INTERVAL_NS};
use serde_json::{json, Value};

use super::hgrm::next_tick;
use super::*;

const BASE_NS: u64 = 7_000 * INTERVAL_NS;
const MS: u64 = 1_000_000;

fn options(start_ns: u64) -> RecorderOptions {
    RecorderOptions {
        clock: Clock::Manual { start_ns },
        ..RecorderOptions::default()
    }
}

/// Writes a run folder: vision and strategy logs, five srp-tx logs and a field-sim log
/// with a corrected loop, over three seconds.
fn sample_run(dir: &Path) {
    static VISION: [&str; 3] = ["camera_to_vision", "vision", "loop.vision"];
    static STRATEGY: [&str; 3] = ["zz_custom", "strategy", "end_to_end"];
    static TX: [&str; 2] = ["tx_write", "tx_slot_wait"];
    static SIM: [&str; 1] = ["loop.physics"];
    let realtime = UNIX_EPOCH + Duration::from_secs(1_700_000_000);
    let run = |process: &str,
               hops: &'static [&'static str],
               f: &mut dyn FnMut(&mut runtime::latency::Recorder, u64)| {
        let log = LatencyLog::create_at(dir, process, BASE_NS, realtime).unwrap();
        let mut rec = log.recorder_with(hops, options(BASE_NS)).unwrap();
        let mut t = BASE_NS;
        for i in 0..3_000 {
            f(&mut rec, i);
            t += MS;
            rec.tick(t);
        }
        rec.finish(t);
        log.close().unwrap();
    };
    run("vision", &VISION, &mut |r, i| {
        r.record(0, 40_000 + i % 100 * 100);
        r.record(1, 2_000_000 + i % 500 * 2_000);
        r.record(2, 5_000 + i % 20 * 1_000);
    });
    run("strategy", &STRATEGY, &mut |r, i| {
        r.record(0, 1_000 + i);
        r.record(1, 300_000 + i % 300 * 1_000);
        r.record(2, 8_000_000 + i % 1000 * 4_000);
    });
    for robot in 0..5u64 {
        run(&format!("srp-tx-{robot}"), &TX, &mut |r, i| {
            r.record(0, 80_000 + robot * 1_000 + i % 10);
            r.record(1, 1_000_000 + i % 4_000 * 1_000);
        });
    }
    run("field-sim", &SIM, &mut |r, i| {
        // A 5 ms stall every second hides 4 iterations of the 1 ms loop.
        let late = if i % 1000 == 0 {
            5 * MS
        } else {
            3_000 + i % 50 * 100
        };
        r.record_corrected(0, late, MS);
    });
}

/// A minimal well-formedness check of XML: every tag closed in order, attributes
/// quoted, no stray `<` or `&`.
fn assert_well_formed(xml: &str) {
    let mut stack: Vec<String> = Vec::new();
    let mut rest = xml;
    let mut roots = 0;
    while let Some(i) = rest.find(['<', '&']) {
        let (text, tail) = rest.split_at(i);
        assert!(!text.contains('>'), "stray > in {text:?}");
        if tail.starts_with('&') {
            let end = tail.find(';').expect("unterminated entity");
            let entity = &tail[1..end];
            assert!(
                ["amp", "lt", "gt", "quot", "apos"].contains(&entity),
                "entity {entity}"
            );
            rest = &tail[end + 1..];
            continue;
        }
        let end = tail.find('>').expect("unterminated tag");
        let tag = &tail[1..end];
        rest = &tail[end + 1..];
        if tag.starts_with('?') {
            assert!(tag.ends_with('?'));
            continue;
        }
        assert_eq!(
            tag.matches('"').count() % 2,
            0,
            "unbalanced quotes in <{tag}>"
        );
        assert!(!tag.contains('<'), "< inside <{tag}>");
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "closing </{name}>"
            );
            continue;
        }
        let name = tag
            .split(|c: char| c.is_whitespace() || c == '/')
            .next()
            .unwrap()
            .to_owned();
        if stack.is_empty() {
            roots += 1;
        }
        if !tag.ends_with('/') {
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "unclosed {stack:?}");
    assert_eq!(roots, 1);
}

#[test]
fn hgrm_has_the_reference_layout_and_the_right_median() {
    let mut h = latency::new_histogram::<u64>();
    for i in 1..=1000u64 {
        h.record(i * 1_000).unwrap(); // 1 µs .. 1000 µs
    }
    let text = percentile_distribution(&h, US_SCALING);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "       Value     Percentile TotalCount 1/(1-Percentile)"
    );
    assert_eq!(lines[1], "");
    // The first row is the minimum at percentile 0.
    assert_eq!(
        lines[2],
        "       1.000 0.000000000000          1           1.00"
    );
    let median = lines
        .iter()
        .find(|l| l.split_whitespace().nth(1) == Some("0.500000000000"))
        .expect("a 50 % row");
    let cols: Vec<&str> = median.split_whitespace().collect();
    let expected = h.highest_equivalent(500_000) as f64 / US_SCALING;
    assert_eq!(cols[0], format!("{expected:.3}"));
    assert!((expected - 500.0).abs() / 500.0 < 0.001);
    assert_eq!(cols[2], "500");
    assert_eq!(cols[3], "2.00");
    assert_eq!(median.len(), 12 + 1 + 14 + 1 + 10 + 1 + 14);
    // The last row is 100 %, without 1/(1-p).
    let last = lines[lines.len() - 4];
    assert_eq!(last.split_whitespace().nth(1), Some("1.000000000000"));
    assert_eq!(last.split_whitespace().count(), 3);
    assert_eq!(last.split_whitespace().nth(2), Some("1000"));
    let n = lines.len();
    assert_eq!(
        lines[n - 3],
        format!(
            "#[Mean    = {:12.3}, StdDeviation   = {:12.3}]",
            h.mean() / 1000.0,
            h.stdev() / 1000.0
        )
    );
    assert_eq!(
        lines[n - 2],
        format!(
            "#[Max     = {:12.3}, Total count    = {:12}]",
            h.max() as f64 / 1000.0,
            1000
        )
    );
    assert_eq!(
        lines[n - 1],
        format!(
            "#[Buckets = {:12}, SubBuckets     = {:12}]",
            h.buckets(),
            2048
        )
    );
    // Ticks: 10 per decade of 1/(1-p) up to 50 %, then 5 per half distance.
    let percentiles: Vec<&str> = lines[2..n - 3]
        .iter()
        .map(|l| l.split_whitespace().nth(1).unwrap())
        .collect();
    assert_eq!(
        &percentiles[..8],
        &[
            "0.000000000000",
            "0.100000000000",
            "0.200000000000",
            "0.300000000000",
            "0.400000000000",
            "0.500000000000",
            "0.550000000000",
            "0.600000000000",
        ]
    );
}

#[test]
fn a_tick_reached_exactly_is_reported_in_that_bucket() {
    // 600 values, 180 of them (exactly 30 %) at or below 55 µs: the 30 % row is the
    // 55 µs bucket with 180 values (quantile steps of 0.1 would sum to 0.30000000000000004
    // and move it to the next bucket).
    let mut h = latency::new_histogram::<u64>();
    h.record_n(55_000, 180).unwrap();
    h.record_n(56_000, 420).unwrap();
    let rows = percentile_rows(&h, TICKS_PER_HALF_DISTANCE);
    let r30 = rows
        .iter()
        .find(|r| (r.percentile - 30.0).abs() < 1e-9)
        .unwrap();
    assert_eq!(r30.total_count, 180);
    assert_eq!(r30.value, h.highest_equivalent(55_000));
    let last = rows.last().unwrap();
    assert_eq!((last.percentile, last.total_count), (100.0, 600));
    // The last bucket: one row at the next tick (40 %), then 100 %.
    let before = rows[rows.len() - 2];
    assert_eq!(before.value, last.value);
    assert!((before.percentile - 40.0).abs() < 1e-9, "{rows:?}");
    assert_eq!(rows.len(), 4 + 2);
}

#[test]
fn ticks_halve_the_distance_five_at_a_time() {
    let mut to = 0.0;
    let mut ticks = vec![];
    for _ in 0..16 {
        ticks.push(to);
        to = next_tick(to, 5);
    }
    let want = [
        0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 77.5, 80.0, 82.5, 85.0,
        87.5,
    ];
    for (t, w) in ticks.iter().zip(want) {
        assert!((t - w).abs() < 1e-9, "{ticks:?}");
    }
}

#[test]
fn hgrm_of_an_empty_histogram_is_header_and_footer() {
    let h = latency::new_histogram::<u64>();
    let text = percentile_distribution(&h, US_SCALING);
    assert_eq!(text.lines().count(), 5);
    assert!(text.contains("Total count    =            0]"));
}

#[test]
fn report_writes_hgrm_svg_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    sample_run(dir.path());
    let r = report(dir.path(), &ReportOptions::default()).unwrap();
    assert_eq!(r.logs.len(), 8);
    assert_eq!(r.skipped_lines, 0);
    let names: Vec<&str> = r.hops.iter().map(|h| h.name.as_str()).collect();
    assert_eq!(
        names,
        vec![
            "camera_to_vision",
            "vision",
            "strategy",
            "tx_slot_wait",
            "tx_write",
            "end_to_end",
            "zz_custom",
        ]
    );
    let tx = r.hop("tx_write").unwrap();
    assert_eq!(tx.stats.count, 5 * 3_000);
    assert_eq!(tx.processes.len(), 5);
    let vision = r.hop("vision").unwrap();
    assert_eq!(vision.stats.count, 3_000);
    // 2 ms + (i % 500) * 2 µs: median near 2.5 ms.
    assert!(
        (vision.stats.p50 - 2_500.0).abs() < 5.0,
        "{:?}",
        vision.stats
    );
    assert!(vision.stats.max >= 2_998.0 && vision.stats.max <= 3_001.0);

    // The loops.
    let loops: Vec<&str> = r.loops.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(loops, vec!["physics", "vision"]);
    let physics = &r.loops[0];
    assert!(physics.co_corrected);
    assert!(!r.loops[1].co_corrected);
    assert!(r.co_corrected());
    assert_eq!(r.co_corrected_tags(), vec!["loop.physics"]);

    // One .hgrm per tag and the plot.
    for tag in names.iter().chain(["loop.physics", "loop.vision"].iter()) {
        let p = dir.path().join(format!("latency/{tag}.hgrm"));
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("       Value     Percentile TotalCount 1/(1-Percentile)\n\n"));
        assert!(text.contains("#[Buckets = "));
    }
    assert_eq!(r.written.len(), names.len() + 2 + 2);
    let waterfall = std::fs::read_to_string(dir.path().join("latency/waterfall.svg")).unwrap();
    assert_well_formed(&waterfall);
    // Every stacked hop has its row, with values or without.
    for hop in PIPELINE {
        assert!(waterfall.contains(&format!(">{hop}</text>")), "{hop}");
    }
    assert!(waterfall.contains("<title>vision p50 "));
    let svg = std::fs::read_to_string(dir.path().join("latency/latency.svg")).unwrap();
    assert_well_formed(&svg);
    assert_eq!(svg.matches("<polyline").count(), names.len());
    for name in &names {
        assert!(svg.contains(&format!("<title>{name}</title>")), "{name}");
    }
    assert!(svg.contains("99.999%"));
    assert!(svg.contains("Latency (µs, log scale)"));
    // Only a loop is corrected, and loops are not plotted.
    assert!(svg.contains("not corrected for coordinated omission"));

    // The table.
    let table = r.table();
    assert!(table.contains("p99.9"));
    assert!(table.lines().any(|l| l.starts_with("tx_write ")));
    assert!(table.lines().any(|l| l.starts_with("physics* ")));
    assert!(table.contains("coordinated-omission correction: applied to loop.physics"));
}

/// The report's two sections of `summary.json` as JSON, `loops` inside `latency_us` as the
/// checks below read them.
fn summary_json(r: &LatencyReport) -> Value {
    let (latency, loops) = r.summary();
    let mut v = serde_json::to_value(latency).unwrap();
    v["loops"] = serde_json::to_value(loops).unwrap();
    v
}

#[test]
fn summary_json_has_the_agreed_keys() {
    let dir = tempfile::tempdir().unwrap();
    sample_run(dir.path());
    let mut r = analyse(dir.path(), &ReportOptions::default()).unwrap();
    r.set_loop_timing("physics", 1_000.0, 3);
    r.set_loop_timing("camera", 16_666.7, 0);
    let v = summary_json(&r);
    let keys = |v: &Value| -> Vec<String> {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    };
    let stats_keys = vec!["count", "max", "p50", "p90", "p99", "p999"];
    assert_eq!(keys(&v["end_to_end"]), stats_keys);
    assert_eq!(v["unit"], "us");
    assert_eq!(v["end_to_end"]["count"], 3_000);
    for hop in [
        "camera_to_vision",
        "vision",
        "tx_write",
        "end_to_end",
        "zz_custom",
    ] {
        assert_eq!(keys(&v["hops"][hop]), stats_keys, "{hop}");
    }
    assert!(v["hops"].get("loop.physics").is_none());
    let loop_keys = vec!["count", "max", "overruns", "p50", "p99", "period"];
    assert_eq!(keys(&v["loops"]["physics"]), loop_keys);
    assert_eq!(v["loops"]["physics"]["period"], 1_000.0);
    assert_eq!(v["loops"]["physics"]["overruns"], 3);
    assert_eq!(v["loops"]["physics"]["count"], 3_000 + 3 * 4);
    assert_eq!(v["loops"]["vision"]["period"], Value::Null);
    assert_eq!(v["loops"]["camera"]["count"], 0);
    assert!(v["coordinated_omission"]["corrected"].as_bool().unwrap());
    assert_eq!(v["coordinated_omission"]["tags"], json!(["loop.physics"]));
    assert_eq!(v["recording"]["logs"], 8);
    let p99 = v["hops"]["vision"]["p99"].as_f64().unwrap();
    assert!((p99 - 2_990.0).abs() < 5.0, "{p99}");
}

#[test]
fn caller_declared_correction_covers_every_hop() {
    let dir = tempfile::tempdir().unwrap();
    sample_run(dir.path());
    let r = analyse(dir.path(), &ReportOptions { co_corrected: true }).unwrap();
    assert!(r.hops.iter().all(|h| h.co_corrected));
    assert!(r.co_statement().contains("applied to all values"));
    assert!(
        summary_json(&r)["coordinated_omission"]["declared_by_caller"]
            .as_bool()
            .unwrap()
    );
}

#[test]
fn without_correction_the_report_says_so() {
    static H: [&str; 1] = ["end_to_end"];
    let dir = tempfile::tempdir().unwrap();
    let log = LatencyLog::create_at(dir.path(), "p", BASE_NS, UNIX_EPOCH).unwrap();
    let mut rec = log.recorder_with(&H, options(BASE_NS)).unwrap();
    rec.record(0, 12_345);
    rec.finish(BASE_NS + MS);
    log.close().unwrap();
    let r = report(dir.path(), &ReportOptions::default()).unwrap();
    assert!(!r.co_corrected());
    assert!(r
        .table()
        .contains("coordinated-omission correction: not applied"));
    assert!(!summary_json(&r)["coordinated_omission"]["corrected"]
        .as_bool()
        .unwrap());
    assert_eq!(summary_json(&r)["end_to_end"]["count"], 1);
    let svg = std::fs::read_to_string(dir.path().join("latency/latency.svg")).unwrap();
    assert_well_formed(&svg);
    assert_eq!(svg.matches("<polyline").count(), 1);
}

#[test]
fn no_logs_is_an_empty_report_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let r = report(dir.path(), &ReportOptions::default()).unwrap();
    assert!(r.hops.is_empty() && r.loops.is_empty() && r.written.is_empty());
    assert!(r.table().starts_with("latency: no logs in"));
    assert_eq!(summary_json(&r)["end_to_end"], Value::Null);
    assert!(!dir.path().join("latency").exists());
}

#[test]
fn truncated_log_still_reports() {
    let dir = tempfile::tempdir().unwrap();
    sample_run(dir.path());
    let path = dir.path().join("latency/vision.hlog");
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .unwrap();
    std::io::Write::write_all(&mut f, b"Tag=vision,3.000,1.000,2.0,HISTFAAAA").unwrap();
    drop(f);
    let r = analyse(dir.path(), &ReportOptions::default()).unwrap();
    assert_eq!(r.skipped_lines, 1);
    assert_eq!(r.hop("vision").unwrap().stats.count, 3_000);
    assert!(r.table().contains("1 log lines skipped"));
}

#[test]
fn hops_are_ordered_by_pipeline_then_name() {
    let mut names = vec![
        "zeta",
        "link",
        "alpha",
        "camera_to_vision",
        "capture_to_robot",
    ];
    order_hops(&mut names);
    assert_eq!(
        names,
        vec![
            "camera_to_vision",
            "link",
            "capture_to_robot",
            "alpha",
            "zeta"
        ]
    );
}

#[test]
fn file_stems_are_safe() {
    assert_eq!(file_stem("loop.physics"), "loop.physics");
    assert_eq!(file_stem("a/b\\c"), "a_b_c");
    assert_eq!(file_stem(".."), "_..");
    assert_eq!(file_stem(""), "untagged");
}

#[test]
fn svg_escapes_names_and_handles_empty_input() {
    let mut h = latency::new_histogram::<u64>();
    h.record(1_000).unwrap();
    let svg = svg_plot(&[("a<b&c", &h)], "t & <u>", "s");
    assert_well_formed(&svg);
    assert!(svg.contains("a&lt;b&amp;c"));
    let empty = svg_plot(&[], "t", "s");
    assert_well_formed(&empty);
    assert!(empty.contains("no values"));
    assert_eq!(empty.matches("<polyline").count(), 0);
}
