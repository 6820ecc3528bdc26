//! The terminal: its alternate screen, non-canonical mode for the keys, and a wait that
//! notices a key or Ctrl-C.

use std::io::Write;
use std::time::Duration;

use shared_types::time::monotonic_ns;

/// What a key does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Action {
    /// Leave top.
    Quit,
    /// Emergency stop of every robot (`e`).
    EStop,
}

/// The action of a key byte, if any.
pub(super) fn action_for(byte: u8) -> Option<Action> {
    match byte {
        b'q' | b'Q' | 0x03 => Some(Action::Quit),
        b'e' | b'E' => Some(Action::EStop),
        _ => None,
    }
}

/// Sleeps `d`, in steps short enough to notice Ctrl-C; with `keys`, reads key bytes from
/// that descriptor meanwhile and returns the first key's action.
pub(super) fn wait(d: Duration, keys: Option<libc::c_int>) -> Option<Action> {
    let end = monotonic_ns() + d.as_nanos() as u64;
    loop {
        let now = monotonic_ns();
        if now >= end || runtime::signals::requested() {
            return None;
        }
        let step_ms = ((end - now) / 1_000_000).clamp(1, 100) as libc::c_int;
        match keys {
            Some(fd) => {
                let mut pfd = libc::pollfd {
                    fd,
                    events: libc::POLLIN,
                    revents: 0,
                };
                // SAFETY: one valid pollfd.
                let n = unsafe { libc::poll(&mut pfd, 1, step_ms) };
                if n > 0 && pfd.revents & libc::POLLIN != 0 {
                    let mut buf = [0u8; 16];
                    // SAFETY: reading into a buffer we own, within its length.
                    let got = unsafe { libc::read(fd, buf.as_mut_ptr().cast(), buf.len()) };
                    if got > 0 {
                        if let Some(a) = buf[..got as usize].iter().find_map(|&b| action_for(b)) {
                            return Some(a);
                        }
                    }
                }
            }
            None => std::thread::sleep(Duration::from_millis(step_ms as u64)),
        }
    }
}

/// The terminal in non-canonical mode without echo (Ctrl-C still raises SIGINT), restored
/// when dropped.
pub(super) struct RawTerminal {
    saved: libc::termios,
}

impl RawTerminal {
    /// Switches stdin's terminal, or returns `None` if stdin is not a terminal.
    pub(super) fn enter() -> Option<RawTerminal> {
        let fd = libc::STDIN_FILENO;
        // SAFETY: isatty/tcgetattr/tcsetattr on stdin with a termios we own.
        unsafe {
            if libc::isatty(fd) != 1 {
                return None;
            }
            let mut saved: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(fd, &mut saved) != 0 {
                return None;
            }
            let mut raw = saved;
            raw.c_lflag &= !(libc::ICANON | libc::ECHO);
            raw.c_cc[libc::VMIN] = 0;
            raw.c_cc[libc::VTIME] = 0;
            if libc::tcsetattr(fd, libc::TCSANOW, &raw) != 0 {
                return None;
            }
            Some(RawTerminal { saved })
        }
    }
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        // SAFETY: restores the attributes read in `enter`.
        unsafe {
            libc::tcsetattr(libc::STDIN_FILENO, libc::TCSANOW, &self.saved);
        }
    }
}

/// Switches a terminal to its alternate screen.
pub(super) const ENTER_ALT_SCREEN: &[u8] = b"\x1b[?1049h";
/// Switches back to the normal screen, as it was before.
pub(super) const LEAVE_ALT_SCREEN: &[u8] = b"\x1b[?1049l";

/// The terminal's alternate screen while this lives: top's frames do not fill the
/// scrollback, and the screen the user had comes back when top ends, however it ends.
pub(super) struct AltScreen<W: Write> {
    out: W,
}

impl<W: Write> AltScreen<W> {
    /// Switches `out` to the alternate screen.
    pub(super) fn enter(mut out: W) -> AltScreen<W> {
        let _ = out.write_all(ENTER_ALT_SCREEN);
        let _ = out.flush();
        AltScreen { out }
    }
}

impl<W: Write> Drop for AltScreen<W> {
    fn drop(&mut self) {
        let _ = self.out.write_all(LEAVE_ALT_SCREEN);
        let _ = self.out.flush();
    }
}

/// Whether standard output is a terminal.
pub(super) fn stdout_is_terminal() -> bool {
    // SAFETY: isatty on a descriptor number; no memory is passed.
    unsafe { libc::isatty(libc::STDOUT_FILENO) == 1 }
}
