//! The stack's one logger: every process (each service through [`crate::service::main`], the
//! `soccer` launcher and `soccer-trainer`) installs it first thing with [`init_or_exit`], and
//! logs with the `log` crate's macros. iceoryx2's own log goes through it too.
//!
//! One line per record, written with one `write(2)` to fd 2:
//!
//! ```text
//! <6>   4711.123456 INFO  control: the emergency stop was released
//! ```
//!
//! * the seconds of `CLOCK_MONOTONIC` with microseconds (the clock of
//!   `shared_types::time::monotonic_ns`, and journald's monotonic time), so lines of
//!   different processes of one machine sort together;
//! * the level (`ERROR`, `WARN`, `INFO`, `DEBUG`, `TRACE`), then the process's name;
//! * `<3>`, `<4>`, `<6>` or `<7>` in front (sd-daemon(3)'s priority prefixes) only when
//!   stderr is the journal's stream: `JOURNAL_STREAM` names the device and inode of fd 2
//!   (systemd.exec(5)), so a child that merely inherited the variable does not add them;
//! * a newline or carriage return inside a message is written as `\n`/`\r`: one record is
//!   one line, so every line has its level and its time;
//! * a line longer than [`LINE_MAX`] bytes is cut (on a character boundary) and ends with
//!   [`TRUNCATED`].
//!
//! Levels: [`LEVEL_ENV`] (`SOCCER_LOG`: `error`, `warn`, `info`, `debug` or `trace`; default
//! `info`) for the stack's own log, [`IOX2_LEVEL_ENV`] (`IOX2_LOG_LEVEL`: iceoryx2's names,
//! `fatal` … `trace`; default `warn`) for iceoryx2's. A value that is not one of them is one
//! error line naming the variable and exit code 2, before anything starts. The launcher
//! passes both effective levels to every service it starts ([`child_env`]).
//!
//! Logging allocates nothing: the line is formatted into a buffer on the stack
//! (`core::fmt::Write`, no `String`), the name is read from a `OnceLock` set at start, and
//! there is no lock (`services/runtime/tests/logger.rs` counts heap operations).
//!
//! A failed write never stops or panics a process: the line is dropped and counted
//! ([`dropped`]). Where a write could stall a loop: when fd 2 is a socket (journald's stream
//! under systemd) lines are sent with `MSG_DONTWAIT | MSG_NOSIGNAL`, so a journal that does
//! not read costs dropped lines, never a blocked loop; the launcher gives every service a
//! regular file (`DIR/logs/<name>.log`), which never blocks on a reader. A pipe (a service
//! started by hand under `| less`) is written blocking: the file description is shared with
//! whoever started the process, so setting `O_NONBLOCK` on it would change theirs too.

use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::OnceLock;

use iceoryx2_log::LogLevel as IoxLevel;
use log::{Level, LevelFilter};

/// The environment variable that sets the stack's log level.
pub const LEVEL_ENV: &str = "SOCCER_LOG";
/// The environment variable that sets iceoryx2's log level (iceoryx2's own name for it).
pub const IOX2_LEVEL_ENV: &str = "IOX2_LOG_LEVEL";
/// systemd's variable naming the journal's stream (`<device>:<inode>`).
pub const JOURNAL_STREAM_ENV: &str = "JOURNAL_STREAM";
/// The stack's level without [`LEVEL_ENV`].
pub const DEFAULT_LEVEL: LevelFilter = LevelFilter::Info;
/// iceoryx2's level without [`IOX2_LEVEL_ENV`]: its warnings and errors only.
pub const IOX2_DEFAULT_LEVEL: IoxLevel = IoxLevel::Warn;
/// Longest line written, newline included; a longer one is cut and ends with [`TRUNCATED`].
/// Below `PIPE_BUF` (4096), so a line into a pipe is never interleaved with another.
pub const LINE_MAX: usize = 1024;
/// The end of a line that was cut.
pub const TRUNCATED: &str = " [truncated]";

/// The levels of [`LEVEL_ENV`], in its spelling, most severe first.
pub const LEVEL_NAMES: [&str; 5] = ["error", "warn", "info", "debug", "trace"];
/// The levels of [`IOX2_LEVEL_ENV`], in iceoryx2's spelling, most severe first.
pub const IOX2_LEVEL_NAMES: [&str; 6] = ["fatal", "error", "warn", "info", "debug", "trace"];

static NAME: OnceLock<Box<str>> = OnceLock::new();
static JOURNAL: AtomicBool = AtomicBool::new(false);
static SOCKET: AtomicBool = AtomicBool::new(false);
static DROPPED: AtomicU64 = AtomicU64::new(0);
static IOX2_LEVEL: AtomicU8 = AtomicU8::new(IOX2_DEFAULT_LEVEL as u8);

/// A level variable's value that is none of its levels.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{var}={value:?}: expected one of {expected}")]
pub struct BadLevel {
    /// The variable.
    pub var: &'static str,
    /// What it held.
    pub value: String,
    /// Its levels, separated by commas.
    pub expected: String,
}

/// The two levels of a process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Levels {
    /// The stack's own log ([`LEVEL_ENV`]).
    pub soccer: LevelFilter,
    /// iceoryx2's ([`IOX2_LEVEL_ENV`]).
    pub iceoryx2: IoxLevel,
}

/// A [`LEVEL_ENV`] value (`error` … `trace`, in any case).
pub fn parse_level(s: &str) -> Option<LevelFilter> {
    let i = LEVEL_NAMES
        .iter()
        .position(|n| n.eq_ignore_ascii_case(s.trim()))?;
    Some(
        [
            LevelFilter::Error,
            LevelFilter::Warn,
            LevelFilter::Info,
            LevelFilter::Debug,
            LevelFilter::Trace,
        ][i],
    )
}

/// `value_parser` of a `--log` flag: a [`LEVEL_ENV`] value, or the error naming the levels.
pub fn parse_level_arg(s: &str) -> Result<LevelFilter, String> {
    parse_level(s).ok_or_else(|| format!("expected one of {}", LEVEL_NAMES.join(", ")))
}

/// A [`IOX2_LEVEL_ENV`] value (`fatal` … `trace`, in any case, as iceoryx2 reads it).
pub fn parse_iox2_level(s: &str) -> Option<IoxLevel> {
    let i = IOX2_LEVEL_NAMES
        .iter()
        .position(|n| n.eq_ignore_ascii_case(s.trim()))?;
    Some(
        [
            IoxLevel::Fatal,
            IoxLevel::Error,
            IoxLevel::Warn,
            IoxLevel::Info,
            IoxLevel::Debug,
            IoxLevel::Trace,
        ][i],
    )
}

/// The name of `level` as [`LEVEL_ENV`] spells it (`off` is not one: it reads as `error`).
pub fn level_name(level: LevelFilter) -> &'static str {
    match level {
        LevelFilter::Off | LevelFilter::Error => "error",
        LevelFilter::Warn => "warn",
        LevelFilter::Info => "info",
        LevelFilter::Debug => "debug",
        LevelFilter::Trace => "trace",
    }
}

/// The name of `level` as [`IOX2_LEVEL_ENV`] spells it.
pub fn iox2_level_name(level: IoxLevel) -> &'static str {
    match level {
        IoxLevel::Fatal => "fatal",
        IoxLevel::Error => "error",
        IoxLevel::Warn => "warn",
        IoxLevel::Info => "info",
        IoxLevel::Debug => "debug",
        IoxLevel::Trace => "trace",
    }
}

/// The levels that `soccer_log` and `iox2_log` (the variables' values, if set) name.
pub fn levels_from(soccer_log: Option<&str>, iox2_log: Option<&str>) -> Result<Levels, BadLevel> {
    let soccer = match soccer_log {
        None => DEFAULT_LEVEL,
        Some(v) => parse_level(v).ok_or_else(|| BadLevel {
            var: LEVEL_ENV,
            value: v.to_string(),
            expected: LEVEL_NAMES.join(", "),
        })?,
    };
    let iceoryx2 = match iox2_log {
        None => IOX2_DEFAULT_LEVEL,
        Some(v) => parse_iox2_level(v).ok_or_else(|| BadLevel {
            var: IOX2_LEVEL_ENV,
            value: v.to_string(),
            expected: IOX2_LEVEL_NAMES.join(", "),
        })?,
    };
    Ok(Levels { soccer, iceoryx2 })
}

/// The levels of this process's environment.
pub fn levels_from_env() -> Result<Levels, BadLevel> {
    let var = |name| std::env::var_os(name).map(|v| v.to_string_lossy().into_owned());
    levels_from(var(LEVEL_ENV).as_deref(), var(IOX2_LEVEL_ENV).as_deref())
}

/// Installs the logger for the process `name` (at the default levels), then takes the
/// levels from the environment; a bad level is one error line and exit code 2. Call it
/// before anything else logs or touches iceoryx2.
pub fn init_or_exit(name: &str) {
    install(name);
    match levels_from_env() {
        Ok(levels) => set_levels(levels),
        Err(e) => {
            log::error!("{e}");
            std::process::exit(crate::config::EXIT_BAD_CONFIG);
        }
    }
}

/// Installs the logger for the process `name` at the default levels, without reading the
/// environment; a second call changes nothing. Also sends iceoryx2's log and panic messages
/// through it.
pub fn install(name: &str) {
    if NAME.set(name.into()).is_err() {
        return;
    }
    let (journal, socket) = stderr_kind();
    JOURNAL.store(journal, Ordering::Relaxed);
    SOCKET.store(socket, Ordering::Relaxed);
    let _ = log::set_logger(&LOGGER);
    let _ = iceoryx2_log::set_logger(&IOX2_LOGGER);
    set_levels(Levels {
        soccer: DEFAULT_LEVEL,
        iceoryx2: IOX2_DEFAULT_LEVEL,
    });
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let thread = std::thread::current();
        log::error!("thread '{}' {info}", thread.name().unwrap_or("<unnamed>"));
        // The backtrace, when asked for, comes from the standard hook (its own lines).
        if std::env::var_os("RUST_BACKTRACE").is_some_and(|v| v != "0") {
            default_hook(info);
        }
    }));
}

/// Sets both levels (a `--log` flag overrides [`LEVEL_ENV`] this way).
pub fn set_levels(levels: Levels) {
    log::set_max_level(levels.soccer);
    IOX2_LEVEL.store(levels.iceoryx2 as u8, Ordering::Relaxed);
    iceoryx2_log::set_log_level(levels.iceoryx2);
}

/// Sets the stack's level, leaving iceoryx2's.
pub fn set_level(level: LevelFilter) {
    log::set_max_level(level);
}

/// The levels in force.
pub fn levels() -> Levels {
    let iceoryx2 = match IOX2_LEVEL.load(Ordering::Relaxed) {
        0 => IoxLevel::Trace,
        1 => IoxLevel::Debug,
        2 => IoxLevel::Info,
        3 => IoxLevel::Warn,
        4 => IoxLevel::Error,
        _ => IoxLevel::Fatal,
    };
    Levels {
        soccer: log::max_level(),
        iceoryx2,
    }
}

/// What the launcher puts in every service's environment: this process's effective levels,
/// so that each service logs at the launcher's levels whatever it would have inherited.
pub fn child_env() -> [(&'static str, &'static str); 2] {
    let l = levels();
    [
        (LEVEL_ENV, level_name(l.soccer)),
        (IOX2_LEVEL_ENV, iox2_level_name(l.iceoryx2)),
    ]
}

/// Lines not written since the process started (the write failed or would have blocked).
pub fn dropped() -> u64 {
    DROPPED.load(Ordering::Relaxed)
}

/// Whether lines carry the journal's priority prefix.
pub fn journal() -> bool {
    JOURNAL.load(Ordering::Relaxed)
}

/// Whether `journal_stream` (`JOURNAL_STREAM`'s value, `<device>:<inode>` in decimal) names
/// the file open as `fd`.
pub fn journal_stream_is(fd: libc::c_int, journal_stream: &str) -> bool {
    let Some((dev, ino)) = journal_stream.trim().split_once(':') else {
        return false;
    };
    let (Ok(dev), Ok(ino)) = (dev.parse::<u64>(), ino.parse::<u64>()) else {
        return false;
    };
    fstat(fd).is_some_and(|st| st.st_dev == dev && st.st_ino == ino)
}

fn fstat(fd: libc::c_int) -> Option<libc::stat> {
    // SAFETY: a zeroed stat is a valid out-parameter; fstat writes it or fails.
    let mut st: libc::stat = unsafe { std::mem::zeroed() };
    (unsafe { libc::fstat(fd, &mut st) } == 0).then_some(st)
}

/// (stderr is the journal's stream, stderr is a socket).
fn stderr_kind() -> (bool, bool) {
    let journal = std::env::var(JOURNAL_STREAM_ENV)
        .ok()
        .is_some_and(|v| journal_stream_is(libc::STDERR_FILENO, &v));
    let socket =
        fstat(libc::STDERR_FILENO).is_some_and(|st| st.st_mode & libc::S_IFMT == libc::S_IFSOCK);
    (journal, socket)
}

/// sd-daemon(3)'s priority of `level`: error 3, warning 4, info 6, debug 7.
pub fn journal_priority(level: Level) -> u8 {
    match level {
        Level::Error => 3,
        Level::Warn => 4,
        Level::Info => 6,
        Level::Debug | Level::Trace => 7,
    }
}

/// A line being formatted into a fixed buffer: what does not fit is dropped (on a character
/// boundary) and marked, newlines are escaped. Never allocates, never fails.
struct Line<'a> {
    buf: &'a mut [u8; LINE_MAX],
    len: usize,
    truncated: bool,
}

/// Room kept for [`TRUNCATED`] and the newline.
const RESERVED: usize = TRUNCATED.len() + 1;

impl Line<'_> {
    fn push(&mut self, s: &str) {
        if self.truncated {
            return;
        }
        let room = LINE_MAX - RESERVED - self.len;
        let mut n = s.len().min(room);
        if n < s.len() {
            self.truncated = true;
            while !s.is_char_boundary(n) {
                n -= 1;
            }
        }
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
    }

    fn finish(mut self) -> usize {
        if self.truncated {
            let t = TRUNCATED.as_bytes();
            self.buf[self.len..self.len + t.len()].copy_from_slice(t);
            self.len += t.len();
        }
        self.buf[self.len] = b'\n';
        self.len + 1
    }
}

impl std::fmt::Write for Line<'_> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let mut rest = s;
        while let Some(i) = rest.find(['\n', '\r']) {
            self.push(&rest[..i]);
            self.push(if rest.as_bytes()[i] == b'\n' {
                "\\n"
            } else {
                "\\r"
            });
            rest = &rest[i + 1..];
        }
        self.push(rest);
        // Never an error: a formatting error would end the line early for nothing.
        Ok(())
    }
}

/// Formats one line into `buf` and returns its length: the journal's prefix if `journal`,
/// the monotonic time `t_ns` in seconds with microseconds, `level`, `name` and `message`,
/// and a newline.
pub fn format_line(
    buf: &mut [u8; LINE_MAX],
    journal: bool,
    t_ns: u64,
    level: Level,
    name: &str,
    message: std::fmt::Arguments,
) -> usize {
    let mut line = Line {
        buf,
        len: 0,
        truncated: false,
    };
    if journal {
        let _ = write!(line, "<{}>", journal_priority(level));
    }
    let _ = write!(
        line,
        "{:>5}.{:06} {:<5} {name}: ",
        t_ns / 1_000_000_000,
        t_ns % 1_000_000_000 / 1_000,
        level.as_str(),
    );
    let _ = line.write_fmt(message);
    line.finish()
}

/// Writes `bytes` to `fd` (one `write(2)`, more only if the kernel took part of it), with
/// `send(MSG_DONTWAIT | MSG_NOSIGNAL)` if `socket`. A failure is the errno; nothing panics.
pub fn write_fd(fd: libc::c_int, mut bytes: &[u8], socket: bool) -> Result<(), i32> {
    let mut socket = socket;
    let mut tries = 0;
    while !bytes.is_empty() {
        tries += 1;
        // SAFETY: `bytes` is a valid readable slice for its length.
        let n = unsafe {
            if socket {
                libc::send(
                    fd,
                    bytes.as_ptr().cast(),
                    bytes.len(),
                    libc::MSG_DONTWAIT | libc::MSG_NOSIGNAL,
                )
            } else {
                libc::write(fd, bytes.as_ptr().cast(), bytes.len())
            }
        };
        if n > 0 {
            bytes = &bytes[(n as usize).min(bytes.len())..];
            continue;
        }
        let errno = if n == 0 {
            libc::EIO
        } else {
            std::io::Error::last_os_error()
                .raw_os_error()
                .unwrap_or(libc::EIO)
        };
        match errno {
            libc::EINTR if tries < 8 => {}
            // fd 2 is no longer a socket (someone put another file there): write to it.
            libc::ENOTSOCK if socket => socket = false,
            _ => return Err(errno),
        }
    }
    Ok(())
}

/// Formats and writes one line to fd 2; a failed write is counted in [`dropped`].
fn emit(level: Level, message: std::fmt::Arguments) {
    let mut buf = [0u8; LINE_MAX];
    let name = NAME.get().map_or("?", |n| n);
    let n = format_line(
        &mut buf,
        JOURNAL.load(Ordering::Relaxed),
        shared_types::time::monotonic_ns(),
        level,
        name,
        message,
    );
    if write_fd(
        libc::STDERR_FILENO,
        &buf[..n],
        SOCKET.load(Ordering::Relaxed),
    )
    .is_err()
    {
        DROPPED.fetch_add(1, Ordering::Relaxed);
    }
}

struct Logger;
static LOGGER: Logger = Logger;

impl log::Log for Logger {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.level() <= log::max_level()
    }

    fn log(&self, record: &log::Record) {
        if self.enabled(record.metadata()) {
            emit(record.level(), *record.args());
        }
    }

    fn flush(&self) {}
}

/// iceoryx2's log, at its own level ([`IOX2_LEVEL_ENV`]; iceoryx2 filters before calling):
/// `iceoryx2: <origin>: <message>` at the matching level (fatal as error).
struct Iox2Logger;
static IOX2_LOGGER: Iox2Logger = Iox2Logger;

impl iceoryx2_log::Log for Iox2Logger {
    fn log(&self, level: IoxLevel, origin: std::fmt::Arguments, message: std::fmt::Arguments) {
        let level = match level {
            IoxLevel::Trace => Level::Trace,
            IoxLevel::Debug => Level::Debug,
            IoxLevel::Info => Level::Info,
            IoxLevel::Warn => Level::Warn,
            IoxLevel::Error | IoxLevel::Fatal => Level::Error,
        };
        if origin.as_str() == Some("") {
            emit(level, format_args!("iceoryx2: {message}"));
        } else {
            emit(level, format_args!("iceoryx2: {origin}: {message}"));
        }
    }
}

/// iceoryx2's logger of the stack (for tests that measure it).
pub fn iceoryx2_logger() -> &'static dyn iceoryx2_log::Log {
    &IOX2_LOGGER
}

#[cfg(test)]
mod tests;
