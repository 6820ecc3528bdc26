//! The embedded firmware of each of our robots: the paper's `sr_listening` (Fig. 15).
//!
//! One listener thread per robot owns a Unix stream socket, the robot's "radio". It accepts
//! one connection at a time (a new connection replaces the old one and starts a new link
//! session), feeds the received bytes through an [`srp::Decoder`] and judges every frame
//! with an [`srp::Acceptor`] configured with the robot's own port and service number.
//!
//! **Radio model.** Bytes become available to the decoder at the configured baud rate, 10
//! bits per byte (8N1): a byte read from the socket at `t` is delivered at
//! `max(t, previous delivery) + ceil(10 s / baud)`. The thread sleeps until the last byte of
//! a frame is delivered before it judges the frame, so the airtime shows in the latency, and
//! a transmitter that writes faster than the baud rate fills the socket buffer and stalls.
//!
//! **Wheels.** The physics loop reads [`FirmwareHandle::wheel_ref`] each step; it only takes
//! a short lock and never waits for I/O. The wheels are zero when no frame was accepted
//! yet, when the last accepted frame is older than `watchdog_ms` (watchdog stop), when its
//! time-to-live ran out (TTL stop), or when it is an explicit stop (stop or closing flag,
//! or TTL 0). A new accepted frame replaces the command in force. A dropped connection does
//! not stop the robot by itself: the TTL and the watchdog do.
//!
//! All times are `CLOCK_MONOTONIC` nanoseconds ([`shared_types::time::monotonic_ns`]).

use std::io::{self, Read};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;

use shared_types::time::monotonic_ns;
use shared_types::FirmwareCounters;
use srp::{Acceptor, DecodeError, Decoder, Frame, Verdict};

/// How long the listener thread waits in `poll` (and sleeps at most in one go) before it
/// looks at the shutdown and power-cycle requests again.
const CONTROL_PERIOD_MS: u64 = 10;
/// Bytes read from the socket at once.
const READ_CHUNK: usize = 64;

/// Settings of one robot's firmware.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FirmwareConfig {
    /// Robot id (for the thread name and error messages).
    pub robot_id: u8,
    /// SRP port number of this robot.
    pub port: u8,
    /// SRP service number of this robot.
    pub service: u16,
    /// Path of the Unix stream socket the transmitter connects to.
    pub socket_path: PathBuf,
    /// Radio rate, bits per second, 8N1 (10 bits per byte). Must be positive.
    pub baud: u32,
    /// The wheels stop when no frame was accepted for this long. Must be positive.
    pub watchdog_ms: u32,
}

/// The wheel reference the firmware drives at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WheelRef {
    /// Left wheel surface speed reference.
    pub left_mm_s: i16,
    /// Right wheel surface speed reference.
    pub right_mm_s: i16,
    /// Camera frame (low 32 bits) of the command in force; 0 when none is (no frame yet,
    /// watchdog or TTL ran out). An explicit stop is a command in force, with zero wheels.
    pub frame_no: u32,
    /// When the command in force was accepted; 0 when none is.
    pub accepted_ns: u64,
}

/// Why the firmware could not start or stop.
#[derive(Debug, thiserror::Error)]
pub enum FirmwareError {
    /// A config value is out of range.
    #[error("robot {robot_id}: invalid firmware config: {reason}")]
    InvalidConfig {
        /// Robot id.
        robot_id: u8,
        /// What is wrong.
        reason: &'static str,
    },
    /// Something other than a socket is in the way at the socket path.
    #[error("robot {robot_id}: {} exists and is not a socket", path.display())]
    PathInUse {
        /// Robot id.
        robot_id: u8,
        /// The socket path.
        path: PathBuf,
    },
    /// Removing a stale socket, binding, or setting the socket's mode failed.
    #[error("robot {robot_id}: {op} {}: {source}", path.display())]
    Socket {
        /// Robot id.
        robot_id: u8,
        /// What was being done.
        op: &'static str,
        /// The socket path.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: io::Error,
    },
    /// The listener thread could not be started.
    #[error("robot {robot_id}: cannot start the listener thread: {source}")]
    Spawn {
        /// Robot id.
        robot_id: u8,
        /// The OS error.
        #[source]
        source: io::Error,
    },
    /// The listener thread panicked.
    #[error("robot {robot_id}: the listener thread panicked")]
    ThreadPanicked {
        /// Robot id.
        robot_id: u8,
    },
}

/// The command in force.
#[derive(Debug, Clone, Copy)]
struct Command {
    left_mm_s: i16,
    right_mm_s: i16,
    frame_no: u32,
    accepted_ns: u64,
    ttl_ns: u64,
    stops_now: bool,
}

/// What the physics loop and the listener thread share, behind one short lock.
#[derive(Debug, Default)]
struct State {
    /// Bumped by every power cycle; a frame judged under an older generation is dropped.
    generation: u64,
    command: Option<Command>,
    /// The command in force ran out (TTL or watchdog) and the stop was counted.
    expired: bool,
    counters: FirmwareCounters,
}

impl State {
    /// The wheels at `now_ns`, counting a TTL or watchdog stop once when it happens.
    fn evaluate(&mut self, now_ns: u64, watchdog_ns: u64) -> WheelRef {
        let Some(c) = self.command else {
            return WheelRef::default();
        };
        if self.expired {
            return WheelRef::default();
        }
        if c.stops_now {
            return WheelRef {
                left_mm_s: 0,
                right_mm_s: 0,
                frame_no: c.frame_no,
                accepted_ns: c.accepted_ns,
            };
        }
        let age_ns = now_ns.saturating_sub(c.accepted_ns);
        if age_ns < c.ttl_ns.min(watchdog_ns) {
            return WheelRef {
                left_mm_s: c.left_mm_s,
                right_mm_s: c.right_mm_s,
                frame_no: c.frame_no,
                accepted_ns: c.accepted_ns,
            };
        }
        self.expired = true;
        if c.ttl_ns <= watchdog_ns {
            self.counters.ttl_stops += 1;
        } else {
            self.counters.watchdog_stops += 1;
        }
        WheelRef::default()
    }
}

#[derive(Debug)]
struct Shared {
    state: Mutex<State>,
    /// Mirror of `State::generation`, so the thread can notice a power cycle without the lock.
    generation: AtomicU64,
    stop: AtomicBool,
    watchdog_ns: u64,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // The state is plain data and stays consistent even if a holder panicked.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// One running robot firmware. Dropping the handle shuts the firmware down.
#[derive(Debug)]
pub struct FirmwareHandle {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    socket_path: PathBuf,
    robot_id: u8,
}

impl FirmwareHandle {
    /// Binds the robot's socket (removing a stale socket file first, mode 0600) and starts
    /// its listener thread.
    pub fn spawn(config: FirmwareConfig) -> Result<FirmwareHandle, FirmwareError> {
        Self::spawn_traced(config, None)
    }

    /// [`FirmwareHandle::spawn`], recording each accepted frame's link time (bytes read →
    /// accepted) as hop 0 of `trace`.
    pub fn spawn_traced(
        config: FirmwareConfig,
        trace: Option<runtime::latency::Recorder>,
    ) -> Result<FirmwareHandle, FirmwareError> {
        let robot_id = config.robot_id;
        if config.baud == 0 {
            return Err(FirmwareError::InvalidConfig {
                robot_id,
                reason: "baud must be positive",
            });
        }
        if config.watchdog_ms == 0 {
            return Err(FirmwareError::InvalidConfig {
                robot_id,
                reason: "watchdog_ms must be positive",
            });
        }
        let listener = bind(robot_id, &config.socket_path)?;
        let shared = Arc::new(Shared {
            state: Mutex::new(State::default()),
            generation: AtomicU64::new(0),
            stop: AtomicBool::new(false),
            watchdog_ns: u64::from(config.watchdog_ms) * 1_000_000,
        });
        let listen = Listen {
            shared: Arc::clone(&shared),
            listener,
            conn: None,
            decoder: Decoder::new(),
            acceptor: Acceptor::new(config.port, config.service),
            generation: 0,
            byte_ns: 10_000_000_000u64.div_ceil(u64::from(config.baud)),
            radio_free_ns: 0,
            trace,
        };
        let thread = std::thread::Builder::new()
            .name(format!("firmware-{robot_id}"))
            .spawn(move || listen.run());
        let thread = match thread {
            Ok(t) => t,
            Err(source) => {
                let _ = std::fs::remove_file(&config.socket_path);
                return Err(FirmwareError::Spawn { robot_id, source });
            }
        };
        Ok(FirmwareHandle {
            shared,
            thread: Some(thread),
            socket_path: config.socket_path,
            robot_id,
        })
    }

    /// The wheel reference at `now_ns` (`CLOCK_MONOTONIC`). Call once per physics step; it
    /// takes a short lock and never blocks on I/O. Counts a watchdog or TTL stop the first
    /// time it sees the command run out.
    pub fn wheel_ref(&self, now_ns: u64) -> WheelRef {
        self.shared.lock().evaluate(now_ns, self.shared.watchdog_ns)
    }

    /// A snapshot of the counters, with stops evaluated at the current time.
    pub fn counters(&self) -> FirmwareCounters {
        let mut st = self.shared.lock();
        st.evaluate(monotonic_ns(), self.shared.watchdog_ns);
        st.counters
    }

    /// Restarts the firmware: the command in force is gone at once (wheels zero), and within
    /// about 10 ms the thread drops the connection, any partial frame and the session. The
    /// socket stays bound, so a transmitter can reconnect; the counters are kept. Never
    /// blocks on I/O.
    pub fn power_cycle(&self) {
        let mut st = self.shared.lock();
        st.generation += 1;
        st.command = None;
        st.expired = false;
        self.shared
            .generation
            .store(st.generation, Ordering::Release);
    }

    /// The socket path the transmitter connects to.
    pub fn socket_path(&self) -> &Path {
        &self.socket_path
    }

    /// Stops and joins the listener thread (it notices within about 10 ms), closes the
    /// connection and removes the socket file. Safe to call more than once.
    pub fn shutdown(&mut self) -> Result<(), FirmwareError> {
        let Some(thread) = self.thread.take() else {
            return Ok(());
        };
        self.shared.stop.store(true, Ordering::Release);
        let joined = thread.join();
        remove_socket_file(&self.socket_path);
        joined.map_err(|_| FirmwareError::ThreadPanicked {
            robot_id: self.robot_id,
        })
    }
}

impl Drop for FirmwareHandle {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}

/// Removes `path` if it is a socket; anything else is left alone.
fn remove_socket_file(path: &Path) {
    if let Ok(meta) = std::fs::symlink_metadata(path) {
        if meta.file_type().is_socket() {
            let _ = std::fs::remove_file(path);
        }
    }
}

fn bind(robot_id: u8, path: &Path) -> Result<UnixListener, FirmwareError> {
    let sock_err = |op: &'static str, source: io::Error| FirmwareError::Socket {
        robot_id,
        op,
        path: path.to_path_buf(),
        source,
    };
    match std::fs::symlink_metadata(path) {
        Ok(meta) if meta.file_type().is_socket() => {
            std::fs::remove_file(path).map_err(|e| sock_err("remove stale socket", e))?;
        }
        Ok(_) => {
            return Err(FirmwareError::PathInUse {
                robot_id,
                path: path.to_path_buf(),
            })
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return Err(sock_err("inspect", e)),
    }
    let listener = UnixListener::bind(path).map_err(|e| sock_err("bind", e))?;
    let setup = std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
        .map_err(|e| sock_err("chmod 0600", e))
        .and_then(|()| {
            listener
                .set_nonblocking(true)
                .map_err(|e| sock_err("set non-blocking", e))
        });
    if let Err(e) = setup {
        drop(listener);
        remove_socket_file(path);
        return Err(e);
    }
    Ok(listener)
}

/// Why a wait for a byte's delivery ended early.
enum Interrupted {
    Stop,
    PowerCycle,
}

/// The listener thread's own state. Nothing here allocates after `spawn`.
struct Listen {
    shared: Arc<Shared>,
    listener: UnixListener,
    conn: Option<UnixStream>,
    decoder: Decoder,
    acceptor: Acceptor,
    /// Power-cycle generation this thread has handled.
    generation: u64,
    /// Airtime of one byte (10 bits), rounded up.
    byte_ns: u64,
    /// Delivery time of the last byte on the radio.
    radio_free_ns: u64,
    /// Link-time recorder (hop 0), if the process traces latency.
    trace: Option<runtime::latency::Recorder>,
}

impl Listen {
    fn run(mut self) {
        let mut buf = [0u8; READ_CHUNK];
        while !self.shared.stop.load(Ordering::Acquire) {
            if let Some(t) = self.trace.as_mut() {
                t.tick(monotonic_ns());
            }
            self.check_power_cycle();
            let (listener_ready, conn_ready) = self.poll();
            if listener_ready {
                self.accept_connections();
            }
            if conn_ready {
                self.read_connection(&mut buf);
            }
        }
    }

    fn check_power_cycle(&mut self) {
        let g = self.shared.generation.load(Ordering::Acquire);
        if g != self.generation {
            self.generation = g;
            self.conn = None;
            self.decoder.reset();
            self.acceptor.reset_session();
            self.radio_free_ns = 0;
            self.publish_garbage();
        }
    }

    /// Waits up to [`CONTROL_PERIOD_MS`] for a new connection or bytes (or a hang-up).
    fn poll(&self) -> (bool, bool) {
        let mut fds = [
            libc::pollfd {
                fd: self.listener.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            },
            libc::pollfd {
                fd: self.conn.as_ref().map_or(-1, |c| c.as_raw_fd()),
                events: libc::POLLIN,
                revents: 0,
            },
        ];
        // SAFETY: `fds` is a valid array of two pollfd; a negative fd is ignored by poll.
        let n = unsafe { libc::poll(fds.as_mut_ptr(), 2, CONTROL_PERIOD_MS as libc::c_int) };
        if n <= 0 {
            // Timeout, EINTR or a transient error: the loop looks at its flags and retries.
            return (false, false);
        }
        let any = libc::POLLIN | libc::POLLHUP | libc::POLLERR;
        (fds[0].revents & any != 0, fds[1].revents & any != 0)
    }

    fn accept_connections(&mut self) {
        loop {
            match self.listener.accept() {
                Ok((stream, _)) => {
                    if stream.set_nonblocking(true).is_err() {
                        continue;
                    }
                    // The new connection replaces the old one: a new link session.
                    self.conn = Some(stream);
                    self.decoder.reset();
                    self.acceptor.reset_session();
                    self.publish_garbage();
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return,
                Err(_) => {
                    // Out of descriptors or similar: back off instead of spinning.
                    std::thread::sleep(std::time::Duration::from_millis(CONTROL_PERIOD_MS));
                    return;
                }
            }
        }
    }

    fn read_connection(&mut self, buf: &mut [u8; READ_CHUNK]) {
        let Some(conn) = self.conn.as_mut() else {
            return;
        };
        match conn.read(buf) {
            Ok(0) => self.drop_connection(),
            Ok(n) => {
                let t_read = monotonic_ns();
                let bytes = buf.get(..n).unwrap_or(&[]);
                if let Err(why) = self.deliver(bytes, t_read) {
                    match why {
                        Interrupted::Stop => {}
                        Interrupted::PowerCycle => self.check_power_cycle(),
                    }
                }
            }
            Err(e)
                if e.kind() == io::ErrorKind::WouldBlock
                    || e.kind() == io::ErrorKind::Interrupted => {}
            Err(_) => self.drop_connection(),
        }
    }

    fn drop_connection(&mut self) {
        self.conn = None;
        self.decoder.reset();
        self.publish_garbage();
    }

    /// Puts `bytes`, read at `t_read`, on the radio and judges every frame they complete at
    /// the delivery time of its last byte.
    fn deliver(&mut self, bytes: &[u8], t_read: u64) -> Result<(), Interrupted> {
        for &b in bytes {
            self.radio_free_ns = self.radio_free_ns.max(t_read) + self.byte_ns;
            if let Some(result) = self.decoder.push(b) {
                self.wait_until(self.radio_free_ns)?;
                self.judge(result, t_read);
            }
        }
        self.publish_garbage();
        Ok(())
    }

    /// Sleeps until `t_ns`, in slices short enough to notice shutdown and power cycles.
    fn wait_until(&self, t_ns: u64) -> Result<(), Interrupted> {
        loop {
            if self.shared.stop.load(Ordering::Acquire) {
                return Err(Interrupted::Stop);
            }
            if self.shared.generation.load(Ordering::Acquire) != self.generation {
                return Err(Interrupted::PowerCycle);
            }
            let now = monotonic_ns();
            if now >= t_ns {
                return Ok(());
            }
            runtime::looping::sleep_until(t_ns.min(now + CONTROL_PERIOD_MS * 1_000_000));
        }
    }

    fn judge(&mut self, result: Result<Frame, DecodeError>, t_read: u64) {
        let mut st = self.shared.lock();
        if st.generation != self.generation {
            // Powered off while the frame was in the air.
            return;
        }
        st.counters.garbage_bytes = self.decoder.skipped();
        let frame = match result {
            Ok(frame) => frame,
            Err(_) => {
                st.counters.rejected_corrupt += 1;
                return;
            }
        };
        let first_of_connection = self.acceptor.session().is_none();
        match self.acceptor.accept(&frame) {
            Verdict::Accepted => {
                st.counters.accepted += 1;
                if first_of_connection {
                    st.counters.sessions += 1;
                }
                st.counters.last_frame_no = frame.frame_no;
                let accepted_ns = monotonic_ns();
                if let Some(t) = self.trace.as_mut() {
                    t.record(0, accepted_ns.saturating_sub(t_read));
                }
                st.command = Some(Command {
                    left_mm_s: frame.left_mm_s,
                    right_mm_s: frame.right_mm_s,
                    frame_no: frame.frame_no,
                    accepted_ns,
                    ttl_ns: u64::from(frame.ttl_ms) * 1_000_000,
                    stops_now: frame.stops_now(),
                });
                st.expired = false;
            }
            Verdict::Foreign => st.counters.rejected_foreign += 1,
            Verdict::Stale | Verdict::OldSession => st.counters.rejected_stale += 1,
        }
    }

    fn publish_garbage(&self) {
        self.shared.lock().counters.garbage_bytes = self.decoder.skipped();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn command(ttl_ms: u64, stops_now: bool) -> Command {
        Command {
            left_mm_s: 300,
            right_mm_s: -200,
            frame_no: 9,
            accepted_ns: 1_000_000_000,
            ttl_ns: ttl_ms * 1_000_000,
            stops_now,
        }
    }

    const WATCHDOG_NS: u64 = 100_000_000;

    #[test]
    fn no_command_means_zero_wheels() {
        let mut st = State::default();
        assert_eq!(st.evaluate(5, WATCHDOG_NS), WheelRef::default());
    }

    #[test]
    fn ttl_shorter_than_watchdog_counts_a_ttl_stop_once() {
        let mut st = State {
            command: Some(command(50, false)),
            ..State::default()
        };
        let t0 = 1_000_000_000;
        assert_eq!(st.evaluate(t0 + 49_999_999, WATCHDOG_NS).left_mm_s, 300);
        assert_eq!(
            st.evaluate(t0 + 50_000_000, WATCHDOG_NS),
            WheelRef::default()
        );
        assert_eq!(
            st.evaluate(t0 + 60_000_000, WATCHDOG_NS),
            WheelRef::default()
        );
        // An earlier instant after the stop does not bring the command back.
        assert_eq!(st.evaluate(t0, WATCHDOG_NS), WheelRef::default());
        assert_eq!((st.counters.ttl_stops, st.counters.watchdog_stops), (1, 0));
    }

    #[test]
    fn watchdog_shorter_than_ttl_counts_a_watchdog_stop_once() {
        let mut st = State {
            command: Some(command(5_000, false)),
            ..State::default()
        };
        let t0 = 1_000_000_000;
        assert_eq!(
            st.evaluate(t0 + WATCHDOG_NS - 1, WATCHDOG_NS).right_mm_s,
            -200
        );
        assert_eq!(
            st.evaluate(t0 + WATCHDOG_NS, WATCHDOG_NS),
            WheelRef::default()
        );
        assert_eq!(
            st.evaluate(t0 + 2 * WATCHDOG_NS, WATCHDOG_NS),
            WheelRef::default()
        );
        assert_eq!((st.counters.ttl_stops, st.counters.watchdog_stops), (0, 1));
    }

    #[test]
    fn explicit_stop_is_a_command_with_zero_wheels_and_no_stop_count() {
        let mut st = State {
            command: Some(command(0, true)),
            ..State::default()
        };
        let w = st.evaluate(1_000_000_000, WATCHDOG_NS);
        assert_eq!((w.left_mm_s, w.right_mm_s, w.frame_no), (0, 0, 9));
        let w = st.evaluate(9_000_000_000, WATCHDOG_NS);
        assert_eq!((w.left_mm_s, w.right_mm_s), (0, 0));
        assert_eq!((st.counters.ttl_stops, st.counters.watchdog_stops), (0, 0));
    }
}
