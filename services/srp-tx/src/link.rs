//! One interface over the two real byte streams a transmitter can drive: a Unix stream
//! socket (the simulated robot in field-sim) and a serial tty (a Bluetooth SPP
//! `/dev/rfcommN`, or any UART). The caller cannot tell them apart.
//!
//! Both are non-blocking after [`Link::open`]; [`Link::write_frame`] waits for room with
//! `poll(POLLOUT)` and gives up after the stall timeout. Writes never raise `SIGPIPE`.
//! Nothing here allocates after `open`.
//!
//! A serial link is opened exclusively, so that two transmitters never drive one robot: after
//! `open` the transmitter takes `flock(LOCK_EX | LOCK_NB)` on the tty (`File::try_lock`; a tty
//! another transmitter holds fails with [`LinkError::Busy`], before the line settings are
//! touched) and sets `TIOCEXCL`, which makes the kernel refuse any further `open` of the tty
//! (with `EBUSY`, also [`LinkError::Busy`]) except by root. Both end when the descriptor closes. A
//! Unix socket needs neither: the simulated robot accepts one connection at a time.

use std::fs::{OpenOptions, TryLockError};
use std::io;
use std::os::fd::{AsFd, AsRawFd, BorrowedFd, FromRawFd, OwnedFd, RawFd};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::machine::FailKind;

/// Where a robot's link goes.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum LinkSpec {
    /// A Unix stream socket at this path.
    Unix(PathBuf),
    /// A serial tty at this path, set to raw 8N1 at `baud`.
    Serial {
        /// The tty device.
        path: PathBuf,
        /// Line rate in bits per second; must be one of the standard termios rates.
        baud: u32,
    },
}

/// Why opening or writing a link failed.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// Nobody accepts connections at the socket path (a stale socket file), or its accept
    /// queue is full.
    #[error("connection refused")]
    Refused,
    /// The socket path or tty does not exist.
    #[error("link endpoint not found")]
    NotFound,
    /// The serial tty is in use by another transmitter: it holds the tty's `flock`, or set
    /// `TIOCEXCL` and we are not root (`EBUSY` from `open`). The state machine sees a
    /// refused connect ([`FailKind::Refused`]) and backs off.
    #[error("in use by another transmitter")]
    Busy,
    /// The peer closed or reset the link, or the device went away (EPIPE, ECONNRESET,
    /// EIO, ENXIO, ENODEV).
    #[error("link reset by peer")]
    Reset,
    /// The whole frame could not be written within the stall timeout.
    #[error("write stalled after {written} bytes")]
    Stalled {
        /// Bytes of the frame written before giving up (the receiver resynchronises).
        written: usize,
    },
    /// The socket path does not fit in `sockaddr_un` (107 bytes).
    #[error("socket path too long: {0} bytes")]
    PathTooLong(usize),
    /// The baud rate is not a termios rate.
    #[error("unsupported baud rate {0}")]
    UnsupportedBaud(u32),
    /// Any other OS error; `op` says during what.
    #[error("{op}: {source}")]
    Io {
        /// The operation that failed.
        op: &'static str,
        /// The OS error.
        #[source]
        source: io::Error,
    },
}

impl LinkError {
    /// The failure as the state machine sees it.
    pub fn fail_kind(&self) -> FailKind {
        match self {
            LinkError::Refused | LinkError::Busy => FailKind::Refused,
            LinkError::NotFound => FailKind::NotFound,
            LinkError::Reset => FailKind::Reset,
            LinkError::Stalled { .. } => FailKind::Stalled,
            LinkError::PathTooLong(_) | LinkError::UnsupportedBaud(_) | LinkError::Io { .. } => {
                FailKind::Other
            }
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Unix,
    Serial,
}

/// An open link. Dropping it closes the descriptor.
#[derive(Debug)]
pub struct Link {
    fd: OwnedFd,
    kind: Kind,
}

impl Link {
    /// Opens the link: a non-blocking Unix stream connect, or the tty opened
    /// `O_RDWR | O_NOCTTY | O_NONBLOCK`, locked (`flock`, [`LinkError::Busy`] if another
    /// transmitter holds it), made exclusive (`TIOCEXCL`), set to raw 8N1 at the baud rate and
    /// flushed.
    pub fn open(spec: &LinkSpec) -> Result<Link, LinkError> {
        match spec {
            LinkSpec::Unix(path) => Ok(Link {
                fd: connect_unix(path)?,
                kind: Kind::Unix,
            }),
            LinkSpec::Serial { path, baud } => Ok(Link {
                fd: open_serial(path, *baud)?,
                kind: Kind::Serial,
            }),
        }
    }

    /// True for a serial tty, false for a Unix socket.
    pub fn is_serial(&self) -> bool {
        self.kind == Kind::Serial
    }

    /// Writes all of `bytes`. When the stream is full it waits with `poll(POLLOUT)`; if the
    /// whole frame is not out within `stall_timeout` of the call it returns
    /// [`LinkError::Stalled`] (part of the frame may have been written).
    pub fn write_frame(&mut self, bytes: &[u8], stall_timeout: Duration) -> Result<(), LinkError> {
        let deadline = Instant::now() + stall_timeout;
        let mut written = 0;
        let mut hung_up = false;
        while let Some(rest) = bytes.get(written..).filter(|r| !r.is_empty()) {
            match self.write_some(rest) {
                Ok(0) => {}
                Ok(n) => {
                    written += n;
                    hung_up = false;
                    continue;
                }
                Err(e) => match e.raw_os_error() {
                    Some(libc::EINTR) => continue,
                    Some(libc::EAGAIN) => {}
                    Some(
                        libc::EPIPE
                        | libc::ECONNRESET
                        | libc::ENOTCONN
                        | libc::EIO
                        | libc::ENXIO
                        | libc::ENODEV,
                    ) => return Err(LinkError::Reset),
                    _ => {
                        return Err(LinkError::Io {
                            op: "write",
                            source: e,
                        })
                    }
                },
            }
            // No room: a hang-up that still gives no room is a dead link.
            if hung_up {
                return Err(LinkError::Reset);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(LinkError::Stalled { written });
            }
            hung_up = self.wait_writable(deadline - now)?;
        }
        Ok(())
    }

    fn write_some(&self, buf: &[u8]) -> io::Result<usize> {
        let fd = self.fd.as_raw_fd();
        let n = match self.kind {
            // SAFETY: `buf` is valid for `buf.len()` bytes; MSG_NOSIGNAL keeps a closed
            // peer from raising SIGPIPE.
            Kind::Unix => unsafe {
                libc::send(
                    fd,
                    buf.as_ptr().cast(),
                    buf.len(),
                    libc::MSG_NOSIGNAL | libc::MSG_DONTWAIT,
                )
            },
            // SAFETY: as above; a tty does not raise SIGPIPE.
            Kind::Serial => unsafe { libc::write(fd, buf.as_ptr().cast(), buf.len()) },
        };
        if n < 0 {
            Err(io::Error::last_os_error())
        } else {
            Ok(n as usize)
        }
    }

    /// Waits up to `timeout` for room. Returns true if the peer hung up or errored.
    fn wait_writable(&self, timeout: Duration) -> Result<bool, LinkError> {
        let mut pfd = libc::pollfd {
            fd: self.fd.as_raw_fd(),
            events: libc::POLLOUT,
            revents: 0,
        };
        // Round up so a sub-millisecond remainder still waits.
        let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as libc::c_int;
        // SAFETY: one valid pollfd.
        let n = unsafe { libc::poll(&mut pfd, 1, ms) };
        if n < 0 {
            let e = io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::EINTR) {
                return Ok(false);
            }
            return Err(LinkError::Io {
                op: "poll",
                source: e,
            });
        }
        Ok(pfd.revents & (libc::POLLHUP | libc::POLLERR) != 0)
    }
}

impl AsFd for Link {
    fn as_fd(&self) -> BorrowedFd<'_> {
        self.fd.as_fd()
    }
}

impl AsRawFd for Link {
    fn as_raw_fd(&self) -> RawFd {
        self.fd.as_raw_fd()
    }
}

fn connect_unix(path: &Path) -> Result<OwnedFd, LinkError> {
    // SAFETY: sockaddr_un is plain old data; all-zero is a valid value.
    let mut addr: libc::sockaddr_un = unsafe { std::mem::zeroed() };
    let bytes = path.as_os_str().as_bytes();
    // Leave room for the terminating NUL.
    if bytes.len() >= addr.sun_path.len() {
        return Err(LinkError::PathTooLong(bytes.len()));
    }
    addr.sun_family = libc::AF_UNIX as libc::sa_family_t;
    for (dst, src) in addr.sun_path.iter_mut().zip(bytes) {
        *dst = *src as libc::c_char;
    }
    // SAFETY: plain socket(2) call.
    let raw = unsafe {
        libc::socket(
            libc::AF_UNIX,
            libc::SOCK_STREAM | libc::SOCK_NONBLOCK | libc::SOCK_CLOEXEC,
            0,
        )
    };
    if raw < 0 {
        return Err(LinkError::Io {
            op: "socket",
            source: io::Error::last_os_error(),
        });
    }
    // SAFETY: `raw` is a fresh descriptor that nothing else owns.
    let fd = unsafe { OwnedFd::from_raw_fd(raw) };
    // A non-blocking connect never hangs on a peer that does not accept (a stopped
    // simulator): Unix sockets either connect at once or fail with EAGAIN.
    // SAFETY: `addr` is a valid, NUL-terminated sockaddr_un of the size given.
    let r = unsafe {
        libc::connect(
            fd.as_raw_fd(),
            (&addr as *const libc::sockaddr_un).cast(),
            std::mem::size_of::<libc::sockaddr_un>() as libc::socklen_t,
        )
    };
    if r == 0 {
        return Ok(fd);
    }
    let e = io::Error::last_os_error();
    Err(match e.raw_os_error() {
        Some(libc::ECONNREFUSED | libc::EAGAIN) => LinkError::Refused,
        Some(libc::ENOENT) => LinkError::NotFound,
        _ => LinkError::Io {
            op: "connect",
            source: e,
        },
    })
}

/// The termios speed constant of a baud rate.
fn speed_of(baud: u32) -> Option<libc::speed_t> {
    Some(match baud {
        1200 => libc::B1200,
        2400 => libc::B2400,
        4800 => libc::B4800,
        9600 => libc::B9600,
        19_200 => libc::B19200,
        38_400 => libc::B38400,
        57_600 => libc::B57600,
        115_200 => libc::B115200,
        230_400 => libc::B230400,
        460_800 => libc::B460800,
        500_000 => libc::B500000,
        576_000 => libc::B576000,
        921_600 => libc::B921600,
        1_000_000 => libc::B1000000,
        1_152_000 => libc::B1152000,
        1_500_000 => libc::B1500000,
        2_000_000 => libc::B2000000,
        2_500_000 => libc::B2500000,
        3_000_000 => libc::B3000000,
        3_500_000 => libc::B3500000,
        4_000_000 => libc::B4000000,
        _ => return None,
    })
}

fn open_serial(path: &Path, baud: u32) -> Result<OwnedFd, LinkError> {
    let speed = speed_of(baud).ok_or(LinkError::UnsupportedBaud(baud))?;
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(libc::O_NOCTTY | libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| match (e.kind(), e.raw_os_error()) {
            (io::ErrorKind::NotFound, _) => LinkError::NotFound,
            // Another transmitter set TIOCEXCL (only root may open the tty then).
            (_, Some(libc::EBUSY)) => LinkError::Busy,
            _ => LinkError::Io {
                op: "open tty",
                source: e,
            },
        })?;
    // One transmitter per robot: the lock first, so that a transmitter that is refused
    // changes nothing on the line (neither its settings nor what is queued on it).
    // `File::try_lock` is `flock(LOCK_EX | LOCK_NB)` on Unix; the lock belongs to the open
    // file description, so it stays with the descriptor below and ends when that closes.
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => return Err(LinkError::Busy),
        Err(TryLockError::Error(e)) => {
            return Err(LinkError::Io {
                op: "flock tty",
                source: e,
            })
        }
    }
    let fd = OwnedFd::from(file);
    let os_err = |op: &'static str| LinkError::Io {
        op,
        source: io::Error::last_os_error(),
    };
    // No further open of the tty, except by root (who is refused by the lock above).
    // SAFETY: valid descriptor; TIOCEXCL takes no argument.
    if unsafe { libc::ioctl(fd.as_raw_fd(), libc::TIOCEXCL) } != 0 {
        return Err(os_err("ioctl TIOCEXCL"));
    }
    // SAFETY: termios is plain old data; tcgetattr fills it in before it is used.
    let mut t: libc::termios = unsafe { std::mem::zeroed() };
    // SAFETY: valid descriptor and termios pointer.
    if unsafe { libc::tcgetattr(fd.as_raw_fd(), &mut t) } != 0 {
        return Err(os_err("tcgetattr (not a tty?)"));
    }
    // Raw: no echo, no line editing, no signals, no CR/LF translation on input or output.
    // SAFETY: valid termios pointer.
    unsafe { libc::cfmakeraw(&mut t) };
    // 8N1, no hardware flow control, ignore modem lines, receiver on.
    t.c_cflag &= !(libc::CSIZE | libc::PARENB | libc::CSTOPB | libc::CRTSCTS);
    t.c_cflag |= libc::CS8 | libc::CLOCAL | libc::CREAD;
    t.c_cc[libc::VMIN] = 0;
    t.c_cc[libc::VTIME] = 0;
    // SAFETY: valid termios pointer and a speed constant.
    if unsafe { libc::cfsetspeed(&mut t, speed) } != 0 {
        return Err(os_err("cfsetspeed"));
    }
    // SAFETY: valid descriptor and termios pointer.
    if unsafe { libc::tcsetattr(fd.as_raw_fd(), libc::TCSANOW, &t) } != 0 {
        return Err(os_err("tcsetattr"));
    }
    // SAFETY: valid descriptor.
    if unsafe { libc::tcflush(fd.as_raw_fd(), libc::TCIOFLUSH) } != 0 {
        return Err(os_err("tcflush"));
    }
    Ok(fd)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;
    use std::os::unix::net::UnixListener;

    use srp::{encode, Decoder, Frame, FRAME_LEN};

    use crate::machine::Event;

    const STALL: Duration = Duration::from_millis(200);

    /// Frames whose bytes include LF, CR and other control characters, which a tty that is
    /// not raw would translate or swallow.
    fn frames() -> Vec<Frame> {
        (0..20u32)
            .map(|i| Frame {
                port: 0x0A,
                service: 0x0D0A,
                session: 0x1A0D_0A03,
                seq: i,
                frame_no: 0x0A00 + i,
                ttl_ms: 0x0A0A,
                left_mm_s: 0x0D0D,
                right_mm_s: -10,
                flags: 0x11 & 0x03,
                mode: 1,
                sent_ms: 0x0D0A,
            })
            .collect()
    }

    fn bytes(f: &Frame) -> [u8; FRAME_LEN] {
        let mut b = [0u8; FRAME_LEN];
        encode(f, &mut b);
        b
    }

    fn decode_all(bytes: &[u8]) -> (Vec<Frame>, u64) {
        let mut d = Decoder::new();
        let got = d.feed(bytes).map(|r| r.expect("valid frame")).collect();
        (got, d.skipped())
    }

    #[test]
    fn unix_frames_arrive_intact() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("robot.sock");
        let listener = UnixListener::bind(&path).expect("bind");
        let mut link = Link::open(&LinkSpec::Unix(path)).expect("open");
        assert!(!link.is_serial());
        let (mut peer, _) = listener.accept().expect("accept");
        let sent = frames();
        for f in &sent {
            link.write_frame(&bytes(f), STALL).expect("write");
        }
        drop(link);
        let mut got = Vec::new();
        peer.read_to_end(&mut got).expect("read");
        assert_eq!(decode_all(&got), (sent, 0));
    }

    #[test]
    fn unix_missing_path_is_not_found() {
        let dir = tempfile::tempdir().expect("tempdir");
        let r = Link::open(&LinkSpec::Unix(dir.path().join("nobody.sock")));
        assert!(matches!(r, Err(LinkError::NotFound)), "{r:?}");
        assert_eq!(LinkError::NotFound.fail_kind(), FailKind::NotFound);
    }

    #[test]
    fn unix_stale_socket_is_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("stale.sock");
        drop(UnixListener::bind(&path).expect("bind"));
        let r = Link::open(&LinkSpec::Unix(path));
        assert!(matches!(r, Err(LinkError::Refused)), "{r:?}");
    }

    #[test]
    fn unix_too_long_path_is_rejected() {
        let long = PathBuf::from(format!("/tmp/{}", "x".repeat(200)));
        let r = Link::open(&LinkSpec::Unix(long));
        assert!(matches!(r, Err(LinkError::PathTooLong(205))), "{r:?}");
    }

    #[test]
    fn unix_peer_closed_is_reset() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("robot.sock");
        let listener = UnixListener::bind(&path).expect("bind");
        let mut link = Link::open(&LinkSpec::Unix(path)).expect("open");
        let (peer, _) = listener.accept().expect("accept");
        link.write_frame(&bytes(&frames()[0]), STALL)
            .expect("first write");
        drop(peer);
        let r = link.write_frame(&bytes(&frames()[1]), STALL);
        assert!(matches!(r, Err(LinkError::Reset)), "{r:?}");
        assert_eq!(r.map_err(|e| e.fail_kind()), Err(FailKind::Reset));
    }

    #[test]
    fn unix_peer_that_never_reads_stalls() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("robot.sock");
        let listener = UnixListener::bind(&path).expect("bind");
        let mut link = Link::open(&LinkSpec::Unix(path)).expect("open");
        let (_peer, _) = listener.accept().expect("accept");
        let b = bytes(&frames()[0]);
        // The socket buffer is finite: sooner or later a write cannot finish.
        let mut outcome = Ok(());
        for _ in 0..1_000_000 {
            outcome = link.write_frame(&b, Duration::from_millis(5));
            if outcome.is_err() {
                break;
            }
        }
        assert!(
            matches!(outcome, Err(LinkError::Stalled { written }) if written < FRAME_LEN),
            "{outcome:?}"
        );
    }

    /// A pseudo-terminal pair: (master, slave, slave path).
    fn pty() -> (OwnedFd, OwnedFd, PathBuf) {
        let mut master: libc::c_int = -1;
        let mut slave: libc::c_int = -1;
        // SAFETY: valid out-pointers; name, termios and winsize may be null.
        let r = unsafe {
            libc::openpty(
                &mut master,
                &mut slave,
                std::ptr::null_mut(),
                std::ptr::null(),
                std::ptr::null(),
            )
        };
        assert_eq!(r, 0, "openpty: {}", io::Error::last_os_error());
        // SAFETY: openpty returned two fresh descriptors.
        let (master, slave) =
            unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
        let mut name = [0 as libc::c_char; 128];
        // SAFETY: `name` is writable for its length.
        let r = unsafe { libc::ttyname_r(slave.as_raw_fd(), name.as_mut_ptr(), name.len()) };
        assert_eq!(r, 0, "ttyname_r");
        // SAFETY: ttyname_r wrote a NUL-terminated string into `name`.
        let cstr = unsafe { std::ffi::CStr::from_ptr(name.as_ptr()) };
        let path = PathBuf::from(std::ffi::OsStr::from_bytes(cstr.to_bytes()));
        (master, slave, path)
    }

    /// Reads exactly `n` bytes from the pty master, waiting at most 10 s in all.
    fn read_master(master: &OwnedFd, n: usize) -> Vec<u8> {
        let mut out = Vec::new();
        let start = Instant::now();
        let mut buf = [0u8; 256];
        while out.len() < n {
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "got {} of {n}",
                out.len()
            );
            let mut pfd = libc::pollfd {
                fd: master.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            };
            // SAFETY: one valid pollfd.
            if unsafe { libc::poll(&mut pfd, 1, 100) } <= 0 {
                continue;
            }
            // SAFETY: `buf` is writable for its length.
            let k = unsafe { libc::read(master.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
            if k > 0 {
                out.extend_from_slice(&buf[..k as usize]);
            }
        }
        out
    }

    #[test]
    fn serial_frames_arrive_intact_through_a_pty() {
        let (master, _slave, path) = pty();
        let mut link = Link::open(&LinkSpec::Serial {
            path,
            baud: 115_200,
        })
        .expect("open pty slave");
        assert!(link.is_serial());
        let sent = frames();
        for f in &sent {
            link.write_frame(&bytes(f), STALL).expect("write");
        }
        let got = read_master(&master, sent.len() * FRAME_LEN);
        assert_eq!(decode_all(&got), (sent, 0));
    }

    /// Whether the tty of `fd` is in exclusive mode (`TIOCGEXCL`).
    fn exclusive(fd: RawFd) -> bool {
        let mut excl: libc::c_int = -1;
        // SAFETY: valid descriptor and a live c_int for the result.
        let r = unsafe { libc::ioctl(fd, libc::TIOCGEXCL, &mut excl) };
        assert_eq!(r, 0, "TIOCGEXCL: {}", io::Error::last_os_error());
        excl != 0
    }

    #[test]
    fn a_serial_link_is_opened_exclusively() {
        // Mutation: without the TIOCEXCL ioctl in `open_serial` this test fails.
        let (_master, slave, path) = pty();
        assert!(
            !exclusive(slave.as_raw_fd()),
            "a fresh pty is not exclusive"
        );
        let spec = LinkSpec::Serial {
            path,
            baud: 115_200,
        };
        let link = Link::open(&spec).expect("open pty slave");
        // Root may open an exclusive tty anyway (and CI runs as root), so read the flag back
        // rather than try a second open for EBUSY.
        assert!(exclusive(link.as_raw_fd()));
        assert!(exclusive(slave.as_raw_fd()), "the flag belongs to the tty");
    }

    #[test]
    fn a_second_transmitter_on_the_same_tty_is_busy_until_the_first_closes() {
        // Mutation: without the flock in `open_serial` the second open succeeds (as root) and
        // this test fails.
        let (_master, _slave, path) = pty();
        let spec = LinkSpec::Serial {
            path,
            baud: 115_200,
        };
        let first = Link::open(&spec).expect("first transmitter");
        let second = Link::open(&spec);
        assert!(matches!(second, Err(LinkError::Busy)), "{second:?}");
        let e = second.err().map(|e| (e.to_string(), e.fail_kind()));
        assert_eq!(
            e,
            Some((
                "in use by another transmitter".to_string(),
                FailKind::Refused
            ))
        );
        // The connection machine takes it as a failed connect and backs off.
        let (m, _) = crate::machine::step(crate::machine::Machine::new(1), Event::Start);
        let (m, action) =
            crate::machine::step(m, Event::ConnectFailed(LinkError::Busy.fail_kind()));
        assert_eq!(m.state(), shared_types::LinkState::Backoff);
        assert!(
            matches!(action, crate::machine::Action::Wait(_)),
            "{action:?}"
        );
        drop(first);
        let again = Link::open(&spec).expect("free once the first transmitter closed");
        assert!(again.is_serial());
    }

    #[test]
    fn serial_device_gone_is_reset() {
        let (master, slave, path) = pty();
        let mut link = Link::open(&LinkSpec::Serial {
            path,
            baud: 115_200,
        })
        .expect("open pty slave");
        drop(slave);
        drop(master);
        let r = link.write_frame(&bytes(&frames()[0]), STALL);
        assert!(matches!(r, Err(LinkError::Reset)), "{r:?}");
    }

    #[test]
    fn serial_errors_are_typed() {
        let dir = tempfile::tempdir().expect("tempdir");
        let r = Link::open(&LinkSpec::Serial {
            path: dir.path().join("ttyNothing"),
            baud: 115_200,
        });
        assert!(matches!(r, Err(LinkError::NotFound)), "{r:?}");

        let (_master, _slave, path) = pty();
        let r = Link::open(&LinkSpec::Serial { path, baud: 12_345 });
        assert!(
            matches!(r, Err(LinkError::UnsupportedBaud(12_345))),
            "{r:?}"
        );

        let file = dir.path().join("plain");
        std::fs::write(&file, b"x").expect("write");
        let r = Link::open(&LinkSpec::Serial {
            path: file,
            baud: 115_200,
        });
        assert!(matches!(r, Err(LinkError::Io { .. })), "{r:?}");
    }
}
