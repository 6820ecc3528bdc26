//! Write → read round trips of the latency log, driven by a manual clock.

use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use hdrhistogram::Histogram;

use super::*;

/// `CLOCK_MONOTONIC` ns the test logs pretend to start at.
const BASE_NS: u64 = 5_000 * INTERVAL_NS;
const MS: u64 = 1_000_000;

static HOPS: [&str; 2] = ["vision", "strategy"];

fn realtime() -> SystemTime {
    UNIX_EPOCH + Duration::from_secs(1_700_000_000)
}

fn manual(start_ns: u64, spares_per_hop: usize) -> RecorderOptions {
    RecorderOptions {
        spares_per_hop,
        clock: Clock::Manual { start_ns },
    }
}

/// Drives `rec` from `from_ns` to `to_ns` with a 1 ms loop, recording into both hops and
/// into the reference histograms. Returns the samples recorded.
fn drive(rec: &mut Recorder, refs: &mut [Histogram<u64>; 2], from_ns: u64, to_ns: u64) -> u64 {
    let mut n = 0;
    let mut t = from_ns;
    while t < to_ns {
        let a = 100_000 + (n % 997) * 1_000; // 100 µs .. ~1.1 ms
        let b = 2_000 + (n % 13) * 10; // ~2 µs
        rec.record(0, a);
        rec.record(1, b);
        refs[0].record(a).unwrap();
        refs[1].record(b).unwrap();
        n += 1;
        t += MS;
        rec.tick(t);
    }
    n
}

fn refs() -> [Histogram<u64>; 2] {
    [new_histogram(), new_histogram()]
}

fn assert_same(h: &Histogram<u64>, r: &Histogram<u64>) {
    assert_eq!(h.len(), r.len());
    for q in [0.0, 0.5, 0.9, 0.99, 0.999, 1.0] {
        assert_eq!(
            h.value_at_quantile(q),
            r.value_at_quantile(q),
            "quantile {q}"
        );
    }
    assert_eq!(h.max(), r.max());
    assert_eq!(h.min(), r.min());
}

fn write_log(dir: &Path, process: &str) -> ([Histogram<u64>; 2], u64) {
    let log = LatencyLog::create_at(dir, process, BASE_NS, realtime()).unwrap();
    let mut rec = log
        .recorder_with(&HOPS, manual(BASE_NS + 500 * MS, 4))
        .unwrap();
    let mut r = refs();
    let n = drive(&mut rec, &mut r, BASE_NS + 500 * MS, BASE_NS + 3_500 * MS);
    rec.finish(BASE_NS + 3_750 * MS);
    log.close().unwrap();
    (r, n)
}

#[test]
fn bounds_are_valid() {
    let h = new_histogram::<u32>();
    assert_eq!(h.low(), LOWEST_NS);
    assert!(h.high() >= HIGHEST_NS);
    assert_eq!(h.sigfig(), SIGNIFICANT_DIGITS);
    assert!(!h.is_auto_resize());
}

#[test]
fn sub_bucket_count_matches_reference() {
    assert_eq!(sub_bucket_count(3), 2048);
    assert_eq!(sub_bucket_count(2), 256);
    assert_eq!(sub_bucket_count(1), 32);
}

#[test]
fn round_trip_keeps_tags_counts_percentiles_and_times() {
    let dir = tempfile::tempdir().unwrap();
    let (r, n) = write_log(dir.path(), "vision");
    let path = dir.path().join("latency/vision.hlog");
    let log = read_log(&path).unwrap();

    assert!(log.skipped.is_empty(), "{:?}", log.skipped);
    assert_eq!(log.process.as_deref(), Some("vision"));
    assert_eq!(log.start_time, Some(Duration::from_secs(1_700_000_000)));
    assert_eq!(
        log.tags.keys().map(String::as_str).collect::<Vec<_>>(),
        vec!["strategy", "vision"]
    );
    for (i, hop) in HOPS.iter().enumerate() {
        let intervals = &log.tags[*hop];
        // 0.5 s → 1 s, 1 → 2, 2 → 3, then the partial 3 → 3.5 s (finished at 3.75 s).
        let starts: Vec<u64> = intervals
            .iter()
            .map(|iv| iv.start_monotonic_ns().unwrap())
            .collect();
        assert_eq!(
            starts,
            vec![
                BASE_NS + 500 * MS,
                BASE_NS + 1_000 * MS,
                BASE_NS + 2_000 * MS,
                BASE_NS + 3_000 * MS,
            ]
        );
        assert_eq!(intervals[0].length, Duration::from_millis(500));
        assert_eq!(intervals[3].length, Duration::from_millis(750));
        assert_eq!(
            intervals[1].start_since_epoch(),
            Some(Duration::from_secs(1_700_000_001))
        );
        assert_eq!(intervals[1].histogram.len(), 1_000);
        let merged = log.merged(hop).unwrap();
        assert_eq!(merged.len(), n);
        assert_same(&merged, &r[i]);
    }
    assert!(log.corrected_tags.is_empty());
    let stats = log.stats.unwrap();
    assert_eq!(stats.intervals_written, 8);
    assert_eq!(stats.intervals_merged, 0);
    assert_eq!(stats.values_saturated, 0);
}

#[test]
fn log_file_is_owner_only_in_private_folder() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    write_log(dir.path(), "p");
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&dir.path().join("latency")), 0o700);
    assert_eq!(mode(&dir.path().join("latency/p.hlog")), 0o600);
}

#[test]
fn header_has_the_standard_lines() {
    let dir = tempfile::tempdir().unwrap();
    write_log(dir.path(), "p");
    let text = std::fs::read_to_string(dir.path().join("latency/p.hlog")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.contains(&"#[StartTime: 1700000000.000 (seconds since epoch)]"));
    assert!(lines.contains(&"#[BaseTime: 1700000000.000 (seconds since epoch)]"));
    assert!(lines.contains(
        &"\"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\"Interval_Compressed_Histogram\""
    ));
    assert!(lines
        .iter()
        .any(|l| l.starts_with(&format!("#[MonotonicBaseNs: {BASE_NS} "))));
    let first = lines.iter().find(|l| l.starts_with("Tag=")).unwrap();
    assert!(first.starts_with("Tag=vision,0.500,0.500,"), "{first}");
    assert!(first.split(',').nth(4).unwrap().starts_with("HISTF"));
    assert!(lines
        .last()
        .unwrap()
        .starts_with("#[LatencyStats: intervals_written=8 "));
}

#[test]
fn truncated_last_line_is_skipped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let (r, n) = write_log(dir.path(), "p");
    let path = dir.path().join("latency/p.hlog");
    let text = std::fs::read_to_string(&path).unwrap();
    let line = text.lines().find(|l| l.starts_with("Tag=vision")).unwrap();
    // As a kill -9 in the middle of a line leaves it: every cut of one line.
    for cut in [1, 5, 20, line.len() / 2, line.len() - 3, line.len() - 1] {
        let mut bytes = text.clone().into_bytes();
        bytes.extend_from_slice(&line.as_bytes()[..cut]);
        let log = LogContents::parse(&path, &bytes);
        assert_eq!(log.skipped.len(), 1, "cut at {cut}");
        assert_eq!(log.skipped[0].reason, SkipReason::Truncated);
        assert_eq!(log.skipped[0].line, text.lines().count() + 1);
        assert_eq!(log.merged("vision").unwrap().len(), n);
        assert_same(&log.merged("vision").unwrap(), &r[0]);
    }
    // A complete last line that only lacks its line end is kept.
    let mut bytes = text.clone().into_bytes();
    bytes.extend_from_slice(line.as_bytes());
    let log = LogContents::parse(&path, &bytes);
    assert!(log.skipped.is_empty());
    assert_eq!(log.merged("vision").unwrap().len(), n + 500);
}

#[test]
fn corrupt_lines_are_skipped_and_the_rest_read() {
    let dir = tempfile::tempdir().unwrap();
    let (_, n) = write_log(dir.path(), "p");
    let path = dir.path().join("latency/p.hlog");
    let text = std::fs::read_to_string(&path).unwrap();
    let line = text.lines().find(|l| l.starts_with("Tag=vision")).unwrap();
    let (head, payload) = line.rsplit_once(',').unwrap();
    let mut flipped = payload.as_bytes().to_vec();
    let mid = flipped.len() / 2;
    flipped[mid] = if flipped[mid] == b'A' { b'B' } else { b'A' };
    let corrupt = [
        "garbage\n".to_owned(),
        "Tag=vision,1.0,1.0,1.0,!!!!\n".to_owned(),
        format!("{head},{}\n", &payload[..payload.len() - 8]),
        format!("{head},{}\n", String::from_utf8(flipped).unwrap()),
        "\u{0}\u{1}\u{2}\n".to_owned(),
        "Tag=vision,x,y,z,HISTF\n".to_owned(),
    ];
    let mut bytes = Vec::new();
    for c in &corrupt {
        bytes.extend_from_slice(c.as_bytes());
    }
    bytes.extend_from_slice(text.as_bytes());
    bytes.extend_from_slice(&[0xff, 0xfe, b'\n']);
    let log = LogContents::parse(&path, &bytes);
    // Every corrupt line is skipped (a flipped payload byte may still decode: zlib notices
    // only some flips, so that line is allowed either way).
    assert!(log.skipped.len() >= corrupt.len(), "{:?}", log.skipped);
    assert!(log.skipped.len() <= corrupt.len() + 1, "{:?}", log.skipped);
    assert!(log.merged("vision").unwrap().len() >= n);
    assert_eq!(log.merged("strategy").unwrap().len(), n);
    assert_eq!(
        log.skipped[0],
        SkippedLine {
            line: 1,
            reason: SkipReason::Unparseable
        }
    );
    assert_eq!(log.skipped[1].reason, SkipReason::BadBase64);
    assert_eq!(log.skipped[2].reason, SkipReason::BadHistogram);
}

#[test]
fn missing_file_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    assert!(matches!(
        read_log(&dir.path().join("nope.hlog")),
        Err(ReadLogError::Io { .. })
    ));
}

#[test]
fn merges_across_files() {
    static TX: [&str; 1] = ["tx_write"];
    let dir = tempfile::tempdir().unwrap();
    let mut total = new_histogram::<u64>();
    for robot in 0..5u64 {
        let log =
            LatencyLog::create_at(dir.path(), &format!("srp-tx-{robot}"), BASE_NS, realtime())
                .unwrap();
        let mut rec = log.recorder_with(&TX, manual(BASE_NS, 2)).unwrap();
        for i in 0..100 {
            let v = 10_000 * (robot + 1) + i;
            rec.record(0, v);
            total.record(v).unwrap();
        }
        rec.finish(BASE_NS + 100 * MS);
        log.close().unwrap();
    }
    let mut logs = Vec::new();
    for robot in 0..5 {
        let path = dir.path().join(format!("latency/srp-tx-{robot}.hlog"));
        logs.push(read_log(&path).unwrap());
    }
    let merged = merge_tag(&logs, "tx_write").unwrap();
    assert_same(&merged, &total);
    assert!(merge_tag(&logs, "nope").is_none());
    let all = merge_all(&logs);
    assert_eq!(all.keys().collect::<Vec<_>>(), vec!["tx_write"]);
    assert_eq!(all["tx_write"].len(), 500);
}

#[test]
fn corrected_hops_are_marked_and_get_the_hidden_samples() {
    static H: [&str; 2] = ["loop.physics", "plain"];
    let dir = tempfile::tempdir().unwrap();
    let log = LatencyLog::create_at(dir.path(), "p", BASE_NS, realtime()).unwrap();
    let mut rec = log.recorder_with(&H, manual(BASE_NS, 2)).unwrap();
    // A 10 ms stall of a 1 ms loop hides 9 samples: 9, 8, ..., 1 ms.
    rec.record_corrected(0, 10 * MS, MS);
    rec.record_corrected(0, 200_000, MS);
    rec.record_corrected(0, 5 * MS, 0);
    rec.record(1, 5);
    rec.finish(BASE_NS + 10 * MS);
    log.close().unwrap();
    let read = read_log(&dir.path().join("latency/p.hlog")).unwrap();
    assert_eq!(
        read.corrected_tags.iter().collect::<Vec<_>>(),
        vec!["loop.physics"]
    );
    let h = read.merged("loop.physics").unwrap();
    assert_eq!(h.len(), 12);
    assert_eq!(h.count_between(MS, MS), 1);
    assert_eq!(h.count_between(9 * MS, 9 * MS), 1);
}

#[test]
fn out_of_range_values_saturate_and_bad_hops_are_counted() {
    static H: [&str; 1] = ["x"];
    let dir = tempfile::tempdir().unwrap();
    let log = LatencyLog::create_at(dir.path(), "p", BASE_NS, realtime()).unwrap();
    let mut rec = log.recorder_with(&H, manual(BASE_NS, 1)).unwrap();
    rec.record(0, 0);
    rec.record(0, 100 * INTERVAL_NS);
    rec.record(0, u64::MAX);
    rec.record_corrected(0, u64::MAX, 0);
    rec.record(7, 1);
    rec.record_corrected(7, 1, 1);
    rec.finish(BASE_NS + MS);
    let stats = log.close().unwrap();
    assert_eq!(stats.values_saturated, 3);
    assert_eq!(stats.bad_hop, 2);
    let read = read_log(&dir.path().join("latency/p.hlog")).unwrap();
    let h = read.merged("x").unwrap();
    assert_eq!(h.len(), 4);
    assert!(h.equivalent(h.max(), HIGHEST_NS));
    assert_eq!(h.min(), 0);
    assert_eq!(read.stats, Some(stats));
}

#[test]
fn no_sample_is_lost_with_a_single_spare() {
    // With one spare the writer may not have returned it at every boundary; then the hop
    // keeps accumulating. Whatever the timing, every sample is in the log once and the
    // intervals tile the time without gaps.
    let dir = tempfile::tempdir().unwrap();
    let log = LatencyLog::create_at(dir.path(), "p", BASE_NS, realtime()).unwrap();
    let mut rec = log.recorder_with(&HOPS, manual(BASE_NS, 1)).unwrap();
    let mut r = refs();
    let end = BASE_NS + 40 * INTERVAL_NS;
    let n = drive(&mut rec, &mut r, BASE_NS, end);
    rec.finish(end);
    let stats = log.close().unwrap();
    let read = read_log(&dir.path().join("latency/p.hlog")).unwrap();
    for (i, hop) in HOPS.iter().enumerate() {
        let intervals = &read.tags[*hop];
        assert!(!intervals.is_empty());
        let mut t = BASE_NS;
        for iv in intervals {
            assert_eq!(iv.start_monotonic_ns().unwrap(), t);
            t = iv.end_monotonic_ns().unwrap();
        }
        assert_eq!(t, end);
        let merged = read.merged(hop).unwrap();
        assert_eq!(merged.len(), n);
        assert_same(&merged, &r[i]);
    }
    assert_eq!(stats.intervals_written, read.interval_count() as u64);
}

#[test]
fn empty_intervals_are_logged_and_finish_skips_empty_hops() {
    let dir = tempfile::tempdir().unwrap();
    let log = LatencyLog::create_at(dir.path(), "p", BASE_NS, realtime()).unwrap();
    let mut rec = log.recorder_with(&HOPS, manual(BASE_NS, 2)).unwrap();
    rec.record(0, 1_000);
    rec.tick(BASE_NS + INTERVAL_NS);
    rec.tick(BASE_NS + 2 * INTERVAL_NS);
    rec.finish(BASE_NS + 2 * INTERVAL_NS + 5 * MS);
    log.close().unwrap();
    let read = read_log(&dir.path().join("latency/p.hlog")).unwrap();
    let counts =
        |hop: &str| -> Vec<u64> { read.tags[hop].iter().map(|iv| iv.histogram.len()).collect() };
    assert_eq!(counts("vision"), vec![1, 0]);
    assert_eq!(counts("strategy"), vec![0, 0]);
}

#[test]
fn dropping_a_recorder_writes_its_last_interval() {
    let dir = tempfile::tempdir().unwrap();
    let log = LatencyLog::create_at(dir.path(), "p", BASE_NS, realtime()).unwrap();
    let mut rec = log.recorder_with(&HOPS, manual(BASE_NS, 2)).unwrap();
    rec.tick(BASE_NS + 300 * MS);
    rec.record(1, 42);
    drop(rec);
    log.close().unwrap();
    let read = read_log(&dir.path().join("latency/p.hlog")).unwrap();
    assert_eq!(read.merged("strategy").unwrap().len(), 1);
    assert!(!read.tags.contains_key("vision"));
}

#[test]
fn recorders_on_several_threads_share_one_log() {
    static LINK: [&str; 1] = ["link"];
    let dir = tempfile::tempdir().unwrap();
    let log = LatencyLog::create_at(dir.path(), "field-sim", BASE_NS, realtime()).unwrap();
    std::thread::scope(|s| {
        for robot in 0..5u64 {
            let mut rec = log.recorder_with(&LINK, manual(BASE_NS, 2)).unwrap();
            s.spawn(move || {
                for i in 0..3_000u64 {
                    rec.record(0, 1_000 + robot);
                    rec.tick(BASE_NS + i * MS);
                }
                rec.finish(BASE_NS + 3_000 * MS);
            });
        }
    });
    log.close().unwrap();
    let read = read_log(&dir.path().join("latency/field-sim.hlog")).unwrap();
    assert_eq!(read.merged("link").unwrap().len(), 15_000);
}

#[test]
fn a_restarted_process_appends_a_second_segment() {
    let dir = tempfile::tempdir().unwrap();
    let (_, n) = write_log(dir.path(), "p");
    let path = dir.path().join("latency/p.hlog");
    // The first writer was killed mid-line.
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .unwrap();
    std::io::Write::write_all(&mut f, b"Tag=vision,9.000,1.000,0.1,HISTFAA").unwrap();
    drop(f);
    let later = BASE_NS + 100 * INTERVAL_NS;
    let log = LatencyLog::create_at(dir.path(), "p", later, realtime()).unwrap();
    let mut rec = log.recorder_with(&HOPS, manual(later, 2)).unwrap();
    rec.record(0, 7_000);
    rec.finish(later + 10 * MS);
    log.close().unwrap();
    let read = read_log(&path).unwrap();
    assert_eq!(read.skipped.len(), 1);
    assert_eq!(read.skipped[0].reason, SkipReason::BadHistogram);
    let vision = &read.tags["vision"];
    assert_eq!(vision.last().unwrap().start_monotonic_ns(), Some(later));
    assert_eq!(read.merged("vision").unwrap().len(), n + 1);
    assert_eq!(read.stats.unwrap().intervals_written, 8 + 1);
}
