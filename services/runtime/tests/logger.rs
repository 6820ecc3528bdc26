//! The logger in a process: lines with formatting arguments, the stack's and iceoryx2's,
//! cost no heap operation after the first, each is one line with its time and level, and a
//! stderr that fails (a full disk) costs dropped lines, never a panic or an allocation.
//!
//! One test: it points fd 2 at files of its own and the logger is the process's.
//!
//! Broken on purpose to see it fail: formatting the message into a `String` in
//! `logger::emit` (`let m = message.to_string();`) made it 3900 allocations and 2000 frees
//! for the 2000 lines, not 0.

use std::os::fd::AsRawFd;

use iceoryx2_log::LogLevel;
use test_support::{heap_ops, HeapOps};

#[global_allocator]
static ALLOC: test_support::ThreadCounting = test_support::ThreadCounting;

/// Runs `f` with fd 2 pointing at `file`, then puts stderr back.
fn with_stderr<R>(file: &std::fs::File, f: impl FnOnce() -> R) -> R {
    let saved = unsafe { libc::dup(2) };
    assert!(saved >= 0);
    assert_eq!(unsafe { libc::dup2(file.as_raw_fd(), 2) }, 2);
    let r = f();
    assert_eq!(unsafe { libc::dup2(saved, 2) }, 2);
    unsafe { libc::close(saved) };
    r
}

const LINES: u64 = 1000;

fn log_lines(n: u64) {
    for i in 0..n {
        let speed = i as f64 * 0.25;
        log::info!("robot {} at {speed:.2} m/s, {:?}", i % 5, "fine");
        runtime::logger::iceoryx2_logger().log(
            LogLevel::Warn,
            format_args!("Node {{ id: {} }}", i),
            format_args!("listener list rebuilt"),
        );
    }
}

#[test]
fn logging_allocates_nothing_writes_whole_lines_and_survives_a_full_disk() {
    runtime::logger::install("logtest");
    runtime::logger::set_level(log::LevelFilter::Debug);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("stderr");
    let file = std::fs::File::create(&path).unwrap();
    let ((), ops) = with_stderr(&file, || {
        // The first line may set up what the standard library initialises once.
        log::debug!("first");
        heap_ops(|| log_lines(LINES))
    });
    assert_eq!(ops, HeapOps::default(), "{LINES} lines of each kind");
    assert_eq!(runtime::logger::dropped(), 0);

    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len() as u64, 1 + 2 * LINES, "one line per record");
    let mut last = 0.0;
    for l in &lines {
        let mut fields = l.split_whitespace();
        let t: f64 = fields.next().unwrap().parse().unwrap();
        assert!(t >= last, "monotonic: {l}");
        last = t;
        let level = fields.next().unwrap();
        assert!(["DEBUG", "INFO", "WARN"].contains(&level), "{l}");
        assert_eq!(fields.next(), Some("logtest:"), "{l}");
    }
    assert!(
        lines[2].ends_with("WARN  logtest: iceoryx2: Node { id: 0 }: listener list rebuilt"),
        "{}",
        lines[2]
    );
    assert!(lines[3].ends_with("INFO  logtest: robot 1 at 0.25 m/s, \"fine\""));

    // A full disk: every line dropped and counted, nothing allocated, nothing panics.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let ((), ops) = with_stderr(&full, || heap_ops(|| log_lines(LINES)));
    assert_eq!(ops, HeapOps::default());
    assert_eq!(runtime::logger::dropped(), 2 * LINES);
}
