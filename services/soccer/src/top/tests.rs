//! The frame's text from constructed views, the keys, the rates, and the log tail.

use std::fs;

use super::logs::{count_at_least, LogTail};
use super::terminal::action_for;
use super::*;

fn view() -> View {
    View {
        prefix: "soccer".into(),
        dir: PathBuf::from("/tmp/out/run"),
        game: Some(GameView {
            clock_ms: 83_456,
            phase: GamePhase::Play,
            us: 3,
            them: 1,
        }),
        control: Some(ControlView {
            mode: ControlMode::Strategy,
            in_play_mask: 0b11111,
            link_up_mask: 0b11011,
        }),
        processes: vec![
            ProcessRow {
                name: "field-sim".into(),
                rate_per_s: Some(999.96),
                counted: "physics steps",
                overruns: Some(0),
                overruns_total: Some(3),
            },
            ProcessRow {
                name: "vision".into(),
                rate_per_s: None,
                counted: "frames",
                overruns: None,
                overruns_total: None,
            },
        ],
        hops: vec![
            HopRow {
                name: "camera".into(),
                p50_ns: Some(812_345),
                p99_ns: Some(1_203_100),
                count: 60,
                stale: false,
            },
            HopRow {
                name: "link".into(),
                p50_ns: None,
                p99_ns: None,
                count: 0,
                stale: true,
            },
        ],
        robots: (0..5)
            .map(|id| RobotRow {
                id,
                link: Some(if id == 2 {
                    LinkState::Backoff
                } else {
                    LinkState::Connected
                }),
                frames_per_s: Some(66.67),
                accepted: Some(3997),
                rejected: Some(0),
                watchdog_stops: (id != 4).then_some(1),
            })
            .collect(),
    }
}

fn row<'a>(text: &'a str, first: &str) -> Vec<&'a str> {
    text.lines()
        .find(|l| l.split_whitespace().next() == Some(first))
        .unwrap_or_else(|| panic!("no row {first:?} in\n{text}"))
        .split_whitespace()
        .collect()
}

#[test]
fn the_header_names_the_stack_clock_phase_and_score() {
    let text = render(&view());
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("soccer top  stack \"soccer\"  report /tmp/out/run")
    );
    assert_eq!(
        lines.next(),
        Some(
            "match 1:23.4  phase play  score: us 3 - 1 them  control strategy \
                 (5 in play, 4 links up)"
        )
    );
}

#[test]
fn each_table_has_its_rows_and_unknowns_show_as_a_dash() {
    let text = render(&view());
    assert_eq!(
        row(&text, "field-sim"),
        ["field-sim", "1000.0", "physics", "steps", "0", "3"]
    );
    assert_eq!(row(&text, "vision"), ["vision", "-", "frames", "-", "-"]);
    assert_eq!(row(&text, "camera"), ["camera", "812.3", "1203.1", "60"]);
    assert_eq!(row(&text, "link"), ["link", "-", "-", "0", "(stale)"]);
    assert_eq!(row(&text, "2"), ["2", "backoff", "66.7", "3997", "0", "1"]);
    assert_eq!(
        row(&text, "4"),
        ["4", "connected", "66.7", "3997", "0", "-"]
    );
    let robot_rows = text
        .lines()
        .skip_while(|l| !l.starts_with("robot"))
        .skip(1)
        .count();
    assert_eq!(robot_rows, 5);
}

#[test]
fn every_line_but_the_folder_fits_100_columns() {
    let text = render(&view());
    for line in text.lines().skip(1) {
        assert!(line.chars().count() <= 100, "{line:?}");
    }
}

#[test]
fn without_state_or_logs_the_frame_says_so() {
    let mut v = view();
    v.game = None;
    v.control = None;
    v.hops.clear();
    let text = render(&v);
    assert!(text.contains("score: -"), "{text}");
    assert!(text.contains("(no latency intervals logged yet)"), "{text}");
}

#[test]
fn only_keys_with_an_action_do_something() {
    assert_eq!(action_for(b'q'), Some(Action::Quit));
    assert_eq!(action_for(0x03), Some(Action::Quit));
    assert_eq!(action_for(b'x'), None);
}

#[test]
fn rates_need_time_between_samples() {
    assert_eq!(rate(100, 160, 0, 1_000_000_000), Some(60.0));
    assert_eq!(rate(100, 160, 5, 5), None);
    assert_eq!(rate(160, 100, 0, 1_000_000_000), Some(0.0));
}

#[test]
fn a_log_read_in_pieces_keeps_the_newest_interval_of_each_tag() {
    let dir = tempfile::tempdir().unwrap();
    let log = runtime::latency::LatencyLog::create(dir.path(), "p").unwrap();
    let path = log.path().to_path_buf();
    static HOPS: [&str; 2] = ["a", "loop.physics"];
    let mut rec = log.recorder(&HOPS).unwrap();
    let t0 = monotonic_ns();
    rec.tick(t0);
    rec.record(0, 1_000);
    rec.tick(t0 + 1_100_000_000);
    rec.finish(t0 + 1_200_000_000);
    let _ = log.close();
    let mut tail = LogTail::new(path.clone());
    tail.refresh().unwrap();
    let first = tail.last.get("a").map(|i| i.end_monotonic_ns());
    assert!(first.is_some_and(|e| e.is_some()), "{:?}", tail.last.keys());
    // Appending a second writer's segment: only the new lines are read, and their
    // intervals get the new segment's monotonic base.
    let log = runtime::latency::LatencyLog::create(dir.path(), "p").unwrap();
    let mut rec = log.recorder(&HOPS).unwrap();
    let t1 = monotonic_ns();
    rec.tick(t1);
    rec.record(0, 2_000);
    rec.record(0, 2_000);
    rec.finish(t1 + 100_000_000);
    let _ = log.close();
    let before = tail.offset;
    tail.refresh().unwrap();
    assert!(tail.offset > before);
    let a = &tail.last["a"];
    assert_eq!(a.histogram.len(), 2);
    assert!(a.end_monotonic_ns().is_some());
    assert_eq!(tail.offset, fs::metadata(&path).unwrap().len());
}

#[test]
fn overruns_count_lateness_of_a_whole_period_or_more() {
    let mut h = runtime::latency::new_histogram::<u64>();
    h.record(10_000).unwrap();
    h.record(999_000).unwrap();
    h.record_n(1_000_000, 2).unwrap();
    h.record(3_500_000).unwrap();
    assert_eq!(count_at_least(&h, 1_000_000), 3);
}

#[test]
fn the_alternate_screen_is_entered_and_always_left() {
    use super::terminal::{AltScreen, ENTER_ALT_SCREEN, LEAVE_ALT_SCREEN};
    let mut out = Vec::new();
    {
        let _screen = AltScreen::enter(&mut out);
    }
    assert_eq!(out, [ENTER_ALT_SCREEN, LEAVE_ALT_SCREEN].concat());
    // Left on an early return or a panic too: the guard's drop does it.
    let mut out = Vec::new();
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let _screen = AltScreen::enter(&mut out);
        panic!("top failed");
    }));
    assert!(r.is_err());
    assert!(out.ends_with(LEAVE_ALT_SCREEN), "{out:?}");
}
