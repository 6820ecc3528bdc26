use super::*;
use std::os::fd::AsRawFd;

fn line(journal: bool, t_ns: u64, level: Level, message: std::fmt::Arguments) -> String {
    let mut buf = [0u8; LINE_MAX];
    let n = format_line(&mut buf, journal, t_ns, level, "control", message);
    String::from_utf8(buf[..n].to_vec()).expect("UTF-8")
}

/// Every line: monotonic seconds with microseconds, the level, the process, the message,
/// one newline. (Broken on purpose: dropping the time from `format_line` fails this.)
#[test]
fn a_line_has_the_monotonic_time_the_level_and_the_process() {
    let l = line(
        false,
        4_711_123_456_789,
        Level::Info,
        format_args!("robot {} stopped", 3),
    );
    assert_eq!(l, " 4711.123456 INFO  control: robot 3 stopped\n");
    let l = line(false, 5_000, Level::Warn, format_args!("x"));
    assert_eq!(l, "    0.000005 WARN  control: x\n");
    for (level, name) in [
        (Level::Error, "ERROR"),
        (Level::Debug, "DEBUG"),
        (Level::Trace, "TRACE"),
    ] {
        assert!(line(false, 1, level, format_args!("m")).contains(&format!(".000000 {name} ")));
    }
}

/// Under the journal each line starts with sd-daemon's priority: error 3, warning 4, info 6,
/// debug and trace 7.
#[test]
fn the_journal_prefix_is_the_priority_of_the_level() {
    for (level, prefix) in [
        (Level::Error, "<3>"),
        (Level::Warn, "<4>"),
        (Level::Info, "<6>"),
        (Level::Debug, "<7>"),
        (Level::Trace, "<7>"),
    ] {
        let l = line(true, 2_000_000_000, level, format_args!("m"));
        assert!(l.starts_with(&format!("{prefix}    2.000000 ")), "{l}");
        assert!(!line(false, 0, level, format_args!("m")).starts_with('<'));
    }
}

#[test]
fn a_newline_inside_a_message_does_not_start_a_line_without_level() {
    let l = line(false, 0, Level::Error, format_args!("a\nb\r\nc{}", "\nd"));
    assert_eq!(l, "    0.000000 ERROR control: a\\nb\\r\\nc\\nd\n");
    assert_eq!(l.lines().count(), 1);
}

#[test]
fn a_long_line_is_cut_on_a_character_boundary_and_marked() {
    let long = "é".repeat(LINE_MAX);
    let l = line(false, 0, Level::Info, format_args!("{long}"));
    assert!(l.len() <= LINE_MAX, "{}", l.len());
    assert!(l.ends_with(&format!("é{TRUNCATED}\n")), "{l}");
    let short = line(false, 0, Level::Info, format_args!("{}", "x".repeat(100)));
    assert!(!short.contains(TRUNCATED));
    // Exactly full: no mark.
    let head = line(false, 0, Level::Info, format_args!("")).len() - 1;
    let fits = "y".repeat(LINE_MAX - RESERVED - head);
    let l = line(false, 0, Level::Info, format_args!("{fits}"));
    assert!(!l.contains(TRUNCATED), "{}", l.len());
    let l = line(false, 0, Level::Info, format_args!("{fits}z"));
    assert!(l.ends_with(&format!("y{TRUNCATED}\n")));
}

#[test]
fn levels_are_parsed_strictly_and_name_their_variable() {
    assert_eq!(
        levels_from(None, None),
        Ok(Levels {
            soccer: LevelFilter::Info,
            iceoryx2: IoxLevel::Warn
        })
    );
    let l = levels_from(Some("debug"), Some("Trace")).unwrap();
    assert_eq!(l.soccer, LevelFilter::Debug);
    assert_eq!(l.iceoryx2, IoxLevel::Trace);
    for name in LEVEL_NAMES {
        assert_eq!(level_name(parse_level(name).unwrap()), name);
    }
    for name in IOX2_LEVEL_NAMES {
        assert_eq!(iox2_level_name(parse_iox2_level(name).unwrap()), name);
    }
    let e = levels_from(Some("verbose"), None).unwrap_err();
    assert_eq!(
        e.to_string(),
        "SOCCER_LOG=\"verbose\": expected one of error, warn, info, debug, trace"
    );
    let e = levels_from(Some("warn"), Some("loud")).unwrap_err();
    assert!(e.to_string().starts_with("IOX2_LOG_LEVEL=\"loud\""), "{e}");
    assert!(parse_level_arg("off").is_err());
}

/// `JOURNAL_STREAM` counts only when it names the very file open as stderr.
#[test]
fn the_journal_stream_must_be_the_file_on_the_descriptor() {
    let f = tempfile::tempfile().unwrap();
    let st = fstat(f.as_raw_fd()).unwrap();
    assert!(journal_stream_is(
        f.as_raw_fd(),
        &format!("{}:{}", st.st_dev, st.st_ino)
    ));
    assert!(!journal_stream_is(
        f.as_raw_fd(),
        &format!("{}:{}", st.st_dev, st.st_ino + 1)
    ));
    assert!(!journal_stream_is(f.as_raw_fd(), ""));
    assert!(!journal_stream_is(f.as_raw_fd(), "8:x"));
    assert!(!journal_stream_is(
        -1,
        &format!("{}:{}", st.st_dev, st.st_ino)
    ));
}

/// A full disk, a closed pipe and a bad descriptor are errors, never a panic or a signal.
#[test]
fn a_failed_write_is_an_error_not_a_panic() {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    assert_eq!(write_fd(full.as_raw_fd(), b"x\n", false), Err(libc::ENOSPC));
    let mut fds = [0; 2];
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
    unsafe { libc::close(fds[0]) };
    assert_eq!(write_fd(fds[1], b"x\n", false), Err(libc::EPIPE));
    unsafe { libc::close(fds[1]) };
    assert_eq!(write_fd(-1, b"x\n", false), Err(libc::EBADF));
}

/// A socket nobody reads (journald stalled) costs the line, never a blocked loop.
#[test]
fn a_full_socket_drops_the_line_instead_of_blocking() {
    let (a, b) = std::os::unix::net::UnixStream::pair().unwrap();
    let chunk = [b'x'; 4096];
    while write_fd(a.as_raw_fd(), &chunk, true).is_ok() {}
    assert_eq!(write_fd(a.as_raw_fd(), b"x\n", true), Err(libc::EAGAIN));
    // The peer gone: EPIPE, and no SIGPIPE.
    drop(b);
    assert_eq!(write_fd(a.as_raw_fd(), b"x\n", true), Err(libc::EPIPE));
    // Not a socket: written as a file.
    let f = tempfile::tempfile().unwrap();
    assert_eq!(write_fd(f.as_raw_fd(), b"x\n", true), Ok(()));
}
