//! The embedded firmware of each of our robots: the paper's `sr_listening` (Fig. 15).
//!
//! One listener thread per robot owns a Unix stream socket, the robot's "radio". It holds one
//! connection at a time, from one transmitter: while it holds one, its listening socket is
//! closed (the socket file stays), so a second transmitter's connect is refused
//! (`ECONNREFUSED`) and cannot take the robot over; when the held connection ends (EOF, an
//! error, a power cycle or a link fault) the socket is bound again and the next transmitter
//! is accepted, with a new link session. The thread feeds the received bytes through an
//! [`srp::Decoder`], judges every frame
//! with an [`srp::Acceptor`] configured with the robot's own port and service number (reset
//! per connection), and gives every accepted frame to the robot's [`srp::Drive`], the drive
//! rule a real robot would run too (kept for the whole power-on: its transit baseline is
//! reset only at start and by a power cycle, never by a new connection).
//!
//! **Radio model.** Bytes become available to the decoder at the configured baud rate, 10
//! bits per byte (8N1): a byte read from the socket at `t` is delivered at
//! `max(t + latency, previous delivery) + ceil(10 s / baud)`, where `latency` is 0 unless a
//! latency fault is in force. A frame is judged when its last byte is delivered, so the
//! airtime shows in the latency. Decoded frames wait for their delivery in a fixed queue of
//! [`IN_FLIGHT`] frames; the thread reads the socket only while the radio has caught up
//! (delivery of the bytes read so far due within `latency`) and the queue has room, so a
//! transmitter that writes faster than the baud rate fills the socket buffer and stalls.
//!
//! **Faults** (set by the physics loop with [`FirmwareHandle::set_link_faults`], read by
//! the thread from atomics; an eventfd wakes it at once):
//! * link down: the connection is closed and the listening socket too (its file stays), so
//!   the transmitter sees write errors and then refused connections; frames in the air are
//!   lost. When the link comes back the socket is bound again and a connection is accepted.
//! * corruption: each byte read is, with the given probability, flipped in one bit before
//!   the decoder, drawn from the robot's seeded [`Rng`] (deterministic for a byte stream).
//! * latency: added to every byte's delivery, as above.
//!
//! **Wheels.** The physics loop reads [`FirmwareHandle::wheel_ref`] each step; it only takes
//! a short lock and never waits for I/O. [`srp::Drive`] decides them on the robot's clock
//! in whole ms: zero when no frame was accepted yet, when the command in force ran out by
//! its time-to-live (what transit left of it: TTL stop) or by the watchdog (watchdog stop),
//! or when it is an explicit stop (stop or closing flag, or TTL 0). A new accepted frame
//! replaces the command in force; a frame that spent its whole TTL in transit is refused
//! (`rejected_stale`). A dropped connection does not stop the robot by itself: the TTL and
//! the watchdog do.
//!
//! All times are `CLOCK_MONOTONIC` nanoseconds ([`shared_types::time::monotonic_ns`]).

use std::io::{self, Read};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;

use shared_types::time::monotonic_ns;
use shared_types::{ControlMode, FirmwareCounters};
use srp::{Acceptor, DecodeError, Decoder, Drive, Ends, Frame, Offer, Verdict, MODE_NONE};

use crate::faults::{hit, LinkFaults};
use crate::rng::Rng;

/// How long the listener thread waits in `poll` at most before it looks at its flags again
/// (they also wake it at once through its eventfd).
const CONTROL_PERIOD_MS: u64 = 10;
/// Bytes read from the socket at once.
const READ_CHUNK: usize = 64;
/// Decoded frames that wait for the delivery of their last byte, at most.
pub const IN_FLIGHT: usize = 1024;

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
    /// Seed of the robot's fault draws (which bytes a corruption fault flips).
    pub seed: u64,
}

/// What the faults did to one robot's link so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultEffects {
    /// Bytes flipped in one bit by a corruption fault.
    pub bytes_corrupted: u64,
    /// Connections closed because the link went down.
    pub connections_dropped: u64,
    /// Times the link went down.
    pub link_downs: u64,
}

/// The wheel reference the firmware drives at one instant, and the command in force as it
/// was received. All zero (`Default`) when no command is in force.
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
    /// A command is in force (an explicit stop too); false when none is: no frame accepted
    /// yet (since start or a power cycle), or it ran out by TTL or watchdog.
    pub in_force: bool,
    /// The command in force is a stop (stop or closing flag, or TTL 0).
    pub stop: bool,
    /// The control mode it was issued in, from the frame's mode byte; `None` when the
    /// transmitter had no command from control ([`srp::MODE_NONE`]) or none is in force.
    pub mode: Option<ControlMode>,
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
    /// The eventfd that wakes the listener thread could not be created.
    #[error("robot {robot_id}: cannot create the firmware's eventfd: {source}")]
    Wake {
        /// Robot id.
        robot_id: u8,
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

/// What the physics loop and the listener thread share, behind one short lock.
#[derive(Debug)]
struct State {
    /// Bumped by every power cycle; a frame judged under an older generation is dropped.
    generation: u64,
    /// The drive rule, for the power-on: the command in force and the transit baseline.
    drive: Drive,
    /// When the command in force was accepted, ns (its latency trace).
    accepted_ns: u64,
    counters: FirmwareCounters,
}

impl State {
    fn new(watchdog_ms: u32) -> State {
        State {
            generation: 0,
            drive: Drive::new(watchdog_ms),
            accepted_ns: 0,
            counters: FirmwareCounters::default(),
        }
    }

    /// The wheels at `now_ns`, counting a TTL or watchdog stop once when it happens.
    fn evaluate(&mut self, now_ns: u64) -> WheelRef {
        let poll = self.drive.poll(now_ns / 1_000_000);
        match poll.ended {
            Some(Ends::Ttl) => self.counters.ttl_stops += 1,
            Some(Ends::Watchdog) => self.counters.watchdog_stops += 1,
            None => {}
        }
        let Some(c) = poll.command else {
            return WheelRef::default();
        };
        let [left_mm_s, right_mm_s] = c.wheels();
        WheelRef {
            left_mm_s,
            right_mm_s,
            frame_no: c.frame_no,
            accepted_ns: self.accepted_ns,
            in_force: true,
            stop: c.stop,
            mode: (c.mode != MODE_NONE).then(|| ControlMode::from_u8(c.mode)),
        }
    }
}

#[derive(Debug)]
struct Shared {
    state: Mutex<State>,
    /// Mirror of `State::generation`, so the thread can notice a power cycle without the lock.
    generation: AtomicU64,
    stop: AtomicBool,
    /// Link faults in force ([`LinkFaults`]).
    link_down: AtomicBool,
    corrupt_per_mille: AtomicU32,
    latency_ns: AtomicU64,
    /// [`FaultEffects`].
    bytes_corrupted: AtomicU64,
    connections_dropped: AtomicU64,
    link_downs: AtomicU64,
    /// Written to wake the listener thread (non-blocking eventfd).
    wake: OwnedFd,
    /// Counts the listener thread's wake-ups for the process's liveness report.
    progress: std::sync::OnceLock<runtime::progress::LoopCounter>,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // The state is plain data and stays consistent even if a holder panicked.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Wakes the listener thread from its poll. Never blocks.
    fn wake(&self) {
        let one = 1u64;
        // SAFETY: writes 8 bytes from a live u64 to our own non-blocking eventfd. A full
        // counter (EAGAIN) means a wake-up is pending anyway.
        let _ = unsafe {
            libc::write(
                self.wake.as_raw_fd(),
                (&one as *const u64).cast::<libc::c_void>(),
                8,
            )
        };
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
        // SAFETY: eventfd has no memory arguments; a negative return is an error.
        let wake = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
        if wake < 0 {
            return Err(FirmwareError::Wake {
                robot_id,
                source: io::Error::last_os_error(),
            });
        }
        // SAFETY: `wake` is a fresh descriptor that nothing else owns.
        let wake = unsafe { OwnedFd::from_raw_fd(wake) };
        let listener = bind(robot_id, &config.socket_path)?;
        let shared = Arc::new(Shared {
            state: Mutex::new(State::new(config.watchdog_ms)),
            generation: AtomicU64::new(0),
            stop: AtomicBool::new(false),
            link_down: AtomicBool::new(false),
            corrupt_per_mille: AtomicU32::new(0),
            latency_ns: AtomicU64::new(0),
            bytes_corrupted: AtomicU64::new(0),
            connections_dropped: AtomicU64::new(0),
            link_downs: AtomicU64::new(0),
            wake,
            progress: std::sync::OnceLock::new(),
        });
        let listen = Listen {
            shared: Arc::clone(&shared),
            listener: Some(listener),
            socket_path: config.socket_path.clone(),
            robot_id,
            conn: None,
            conn_epoch: 0,
            judged_epoch: 0,
            decoder: Decoder::new(),
            acceptor: Acceptor::new(config.port, config.service),
            generation: 0,
            byte_ns: 10_000_000_000u64.div_ceil(u64::from(config.baud)),
            radio_free_ns: 0,
            in_flight: InFlightQueue::new(),
            link_down: false,
            rng: Rng::new(config.seed),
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
        self.shared.lock().evaluate(now_ns)
    }

    /// A snapshot of the counters, with stops evaluated at the current time.
    pub fn counters(&self) -> FirmwareCounters {
        let mut st = self.shared.lock();
        st.evaluate(monotonic_ns());
        st.counters
    }

    /// Restarts the firmware: the command in force and the transit baseline are gone at once
    /// (wheels zero), and within about 10 ms the thread drops the connection, any partial
    /// frame and the session. The socket stays bound, so a transmitter can reconnect; the
    /// counters are kept. Never blocks on I/O.
    pub fn power_cycle(&self) {
        {
            let mut st = self.shared.lock();
            st.generation += 1;
            st.drive.power_up();
            st.accepted_ns = 0;
            self.shared
                .generation
                .store(st.generation, Ordering::Release);
        }
        self.shared.wake();
    }

    /// From now on the listener thread counts each of its wake-ups on `counter` (the
    /// process's liveness report: a stuck listener stops it).
    pub fn report_progress(&self, counter: runtime::progress::LoopCounter) {
        let _ = self.shared.progress.set(counter);
    }

    /// Puts `faults` in force on the link (until the next call). The listener thread applies
    /// them at once (it is woken); never blocks, never allocates.
    pub fn set_link_faults(&self, faults: LinkFaults) {
        let sh = &self.shared;
        sh.corrupt_per_mille
            .store(faults.corrupt_per_mille, Ordering::Relaxed);
        sh.latency_ns.store(faults.latency_ns, Ordering::Relaxed);
        sh.link_down.store(faults.down, Ordering::Release);
        sh.wake();
    }

    /// What the faults did to the link so far.
    pub fn fault_effects(&self) -> FaultEffects {
        let sh = &self.shared;
        FaultEffects {
            bytes_corrupted: sh.bytes_corrupted.load(Ordering::Relaxed),
            connections_dropped: sh.connections_dropped.load(Ordering::Relaxed),
            link_downs: sh.link_downs.load(Ordering::Relaxed),
        }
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
        self.shared.wake();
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

/// A decoded frame (or rejected candidate) on its way through the air.
#[derive(Debug, Clone, Copy)]
struct InFlight {
    result: Result<Frame, DecodeError>,
    /// When its last byte is delivered.
    deliver_ns: u64,
    /// When its last byte was read from the socket.
    t_read: u64,
    /// The connection it came from.
    conn_epoch: u64,
}

/// A fixed ring of [`IN_FLIGHT`] frames in delivery order (delivery times never decrease).
struct InFlightQueue {
    slots: Box<[InFlight]>,
    head: usize,
    len: usize,
}

impl InFlightQueue {
    fn new() -> InFlightQueue {
        let empty = InFlight {
            result: Err(DecodeError::BadSync),
            deliver_ns: 0,
            t_read: 0,
            conn_epoch: 0,
        };
        InFlightQueue {
            slots: vec![empty; IN_FLIGHT].into_boxed_slice(),
            head: 0,
            len: 0,
        }
    }

    fn room(&self) -> usize {
        IN_FLIGHT - self.len
    }

    /// Adds `f` at the back; false (and `f` dropped) when full.
    fn push(&mut self, f: InFlight) -> bool {
        if self.len == IN_FLIGHT {
            return false;
        }
        let i = (self.head + self.len) % IN_FLIGHT;
        if let Some(slot) = self.slots.get_mut(i) {
            *slot = f;
        }
        self.len += 1;
        true
    }

    fn front(&self) -> Option<&InFlight> {
        if self.len == 0 {
            None
        } else {
            self.slots.get(self.head)
        }
    }

    fn pop(&mut self) -> Option<InFlight> {
        let f = *self.front()?;
        self.head = (self.head + 1) % IN_FLIGHT;
        self.len -= 1;
        Some(f)
    }

    fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
    }
}

/// The listener thread's own state. Nothing here allocates after `spawn`.
struct Listen {
    shared: Arc<Shared>,
    /// The listening socket; `None` while the link is down or a connection is held
    /// (connections are refused).
    listener: Option<UnixListener>,
    socket_path: PathBuf,
    robot_id: u8,
    conn: Option<UnixStream>,
    /// Bumped by every new connection and power cycle (the reading side).
    conn_epoch: u64,
    /// Connection of the last frame judged: the session starts anew with the first frame of
    /// a newer one.
    judged_epoch: u64,
    decoder: Decoder,
    /// The acceptance rules; the session starts anew with each connection.
    acceptor: Acceptor,
    /// Power-cycle generation this thread has handled.
    generation: u64,
    /// Airtime of one byte (10 bits), rounded up.
    byte_ns: u64,
    /// Delivery time of the last byte on the radio.
    radio_free_ns: u64,
    in_flight: InFlightQueue,
    /// Whether the thread has taken the link down.
    link_down: bool,
    /// The corruption fault's draws.
    rng: Rng,
    /// Link-time recorder (hop 0), if the process traces latency.
    trace: Option<runtime::latency::Recorder>,
}

impl Listen {
    fn run(mut self) {
        let mut buf = [0u8; READ_CHUNK];
        while !self.shared.stop.load(Ordering::Acquire) {
            if let Some(c) = self.shared.progress.get() {
                c.beat();
            }
            if let Some(t) = self.trace.as_mut() {
                t.tick(monotonic_ns());
            }
            self.check_power_cycle();
            self.apply_link_state();
            let latency_ns = self.shared.latency_ns.load(Ordering::Relaxed);
            self.land(monotonic_ns());
            let (listener_ready, conn_ready) = self.poll(monotonic_ns(), latency_ns);
            if listener_ready {
                self.accept_connections();
            }
            if conn_ready {
                self.read_connection(&mut buf, latency_ns);
            }
        }
    }

    fn check_power_cycle(&mut self) {
        let g = self.shared.generation.load(Ordering::Acquire);
        if g != self.generation {
            self.generation = g;
            self.conn = None;
            self.conn_epoch += 1;
            // The drive rule (with its transit baseline) was reset by the power cycle itself.
            self.decoder.reset();
            self.acceptor.reset_session();
            self.in_flight.clear();
            self.radio_free_ns = 0;
            self.publish_garbage();
        }
    }

    /// Takes the link down (closes the connection and the listening socket, loses the
    /// frames in the air) or brings it back, as the physics loop asks. While the link is up
    /// and no connection is held, the socket is bound (again; retried every round until it
    /// works).
    fn apply_link_state(&mut self) {
        let down = self.shared.link_down.load(Ordering::Acquire);
        if down && !self.link_down {
            self.link_down = true;
            self.shared.link_downs.fetch_add(1, Ordering::Relaxed);
            if self.conn.take().is_some() {
                self.shared
                    .connections_dropped
                    .fetch_add(1, Ordering::Relaxed);
            }
            self.listener = None;
            self.conn_epoch += 1;
            self.decoder.reset();
            self.in_flight.clear();
            self.radio_free_ns = 0;
            self.publish_garbage();
        } else if !down {
            self.link_down = false;
            if self.listener.is_none() && self.conn.is_none() {
                // Allocation-free on success (paths are converted on the stack); a failure
                // is retried next round.
                self.listener = bind(self.robot_id, &self.socket_path).ok();
            }
        }
    }

    /// Judges, in order, every frame whose last byte is delivered by `now`.
    fn land(&mut self, now: u64) {
        while self.in_flight.front().is_some_and(|f| f.deliver_ns <= now) {
            let Some(f) = self.in_flight.pop() else {
                return;
            };
            if f.conn_epoch != self.judged_epoch {
                // The first frame of a newer connection: a new link session. The transit
                // baseline stays: a connection made while the link is slow must not take
                // the slow link for its fastest.
                self.judged_epoch = f.conn_epoch;
                self.acceptor.reset_session();
            }
            self.judge(f.result, f.t_read);
        }
    }

    /// Whether to read the connection now: the radio has delivered (or is about to within
    /// the latency) what was read, and the queue has room for a whole chunk's frames.
    fn may_read(&self, now: u64, latency_ns: u64) -> bool {
        self.conn.is_some()
            && self.in_flight.room() >= READ_CHUNK
            && self.radio_free_ns <= now.saturating_add(latency_ns)
    }

    /// Waits for a new connection, bytes (or a hang-up) if it may read, a wake-up, the next
    /// delivery, or at most [`CONTROL_PERIOD_MS`].
    fn poll(&self, now: u64, latency_ns: u64) -> (bool, bool) {
        let read = self.may_read(now, latency_ns);
        let mut deadline = now + CONTROL_PERIOD_MS * 1_000_000;
        if let Some(f) = self.in_flight.front() {
            deadline = deadline.min(f.deliver_ns);
        }
        if self.conn.is_some() && !read && self.in_flight.room() >= READ_CHUNK {
            // The radio catches up then.
            deadline = deadline.min(self.radio_free_ns.saturating_sub(latency_ns));
        }
        let wait_ns = deadline.saturating_sub(now);
        let mut fds = [
            libc::pollfd {
                fd: self.listener.as_ref().map_or(-1, |l| l.as_raw_fd()),
                events: libc::POLLIN,
                revents: 0,
            },
            libc::pollfd {
                fd: match &self.conn {
                    Some(c) if read => c.as_raw_fd(),
                    _ => -1,
                },
                events: libc::POLLIN,
                revents: 0,
            },
            libc::pollfd {
                fd: self.shared.wake.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            },
        ];
        let ts = libc::timespec {
            tv_sec: (wait_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (wait_ns % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: `fds` is a valid array of three pollfd (a negative fd is ignored), `ts` a
        // valid timespec, no signal mask change.
        let n = unsafe { libc::ppoll(fds.as_mut_ptr(), 3, &ts, std::ptr::null()) };
        if n <= 0 {
            // Timeout, EINTR or a transient error: the loop looks at its flags and retries.
            return (false, false);
        }
        if fds[2].revents & libc::POLLIN != 0 {
            let mut count = 0u64;
            // SAFETY: reads 8 bytes into a live u64 from our own non-blocking eventfd.
            let _ = unsafe {
                libc::read(
                    self.shared.wake.as_raw_fd(),
                    (&mut count as *mut u64).cast::<libc::c_void>(),
                    8,
                )
            };
        }
        let any = libc::POLLIN | libc::POLLHUP | libc::POLLERR;
        (fds[0].revents & any != 0, fds[1].revents & any != 0)
    }

    /// Takes one connection and closes the listening socket behind it: one transmitter at a
    /// time. (Connections that were already queued are reset with it.)
    fn accept_connections(&mut self) {
        let Some(listener) = self.listener.as_ref() else {
            return;
        };
        loop {
            match listener.accept() {
                Ok((stream, _)) => {
                    if stream.set_nonblocking(true).is_err() {
                        continue;
                    }
                    // A new link session (from its first frame on; frames of an earlier
                    // connection still in the air land first).
                    self.conn = Some(stream);
                    self.listener = None;
                    self.conn_epoch += 1;
                    self.decoder.reset();
                    self.publish_garbage();
                    return;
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

    fn read_connection(&mut self, buf: &mut [u8; READ_CHUNK], latency_ns: u64) {
        let Some(conn) = self.conn.as_mut() else {
            return;
        };
        match conn.read(buf) {
            Ok(0) => self.drop_connection(),
            Ok(n) => {
                let t_read = monotonic_ns();
                let per_mille = self.shared.corrupt_per_mille.load(Ordering::Relaxed);
                let mut corrupted = 0u64;
                for &b in buf.get(..n).unwrap_or(&[]) {
                    let mut byte = b;
                    if per_mille > 0 {
                        let r = self.rng.next_u64();
                        if hit(per_mille, r) {
                            byte ^= 1 << (r & 7);
                            corrupted += 1;
                        }
                    }
                    self.radio_free_ns = self.radio_free_ns.max(t_read + latency_ns) + self.byte_ns;
                    if let Some(result) = self.decoder.push(byte) {
                        // Room for a whole chunk was checked before reading.
                        self.in_flight.push(InFlight {
                            result,
                            deliver_ns: self.radio_free_ns,
                            t_read,
                            conn_epoch: self.conn_epoch,
                        });
                    }
                }
                if corrupted > 0 {
                    self.shared
                        .bytes_corrupted
                        .fetch_add(corrupted, Ordering::Relaxed);
                }
                self.publish_garbage();
            }
            Err(e)
                if e.kind() == io::ErrorKind::WouldBlock
                    || e.kind() == io::ErrorKind::Interrupted => {}
            Err(_) => self.drop_connection(),
        }
    }

    /// The transmitter closed the connection (or it failed): what is in the air still lands,
    /// and the socket is bound again in the next round.
    fn drop_connection(&mut self) {
        self.conn = None;
        self.decoder.reset();
        self.publish_garbage();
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
                let accepted_ns = monotonic_ns();
                // The drive rule takes what the frame spent in transit beyond the fastest
                // since power-up off its time-to-live, and refuses it if nothing is left.
                if first_of_connection {
                    // The session started, whether or not its first frame is fresh enough.
                    st.counters.sessions += 1;
                }
                if st.drive.offer(accepted_ns / 1_000_000, &frame) == Offer::Stale {
                    st.counters.rejected_stale += 1;
                    return;
                }
                st.accepted_ns = accepted_ns;
                st.counters.accepted += 1;
                st.counters.last_frame_no = frame.frame_no;
                if let Some(t) = self.trace.as_mut() {
                    t.record(0, accepted_ns.saturating_sub(t_read));
                }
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

    const MS: u64 = 1_000_000;
    const T0: u64 = 1_000 * MS;

    fn frame(ttl_ms: u16, flags: u8, mode: u8) -> Frame {
        Frame {
            frame_no: 9,
            ttl_ms,
            left_mm_s: 300,
            right_mm_s: -200,
            flags,
            mode,
            // Sent at the robot's T0 on a fast link: no lateness.
            sent_ms: (T0 / MS) as u16,
            ..Frame::default()
        }
    }

    fn state_with(f: Frame) -> State {
        let mut st = State::new(100);
        assert_eq!(st.drive.offer(T0 / MS, &f), Offer::Taken);
        st.accepted_ns = T0;
        st
    }

    #[test]
    fn no_command_means_zero_wheels_and_nothing_in_force() {
        let mut st = State::new(100);
        assert_eq!(st.evaluate(5), WheelRef::default());
    }

    #[test]
    fn the_command_in_force_carries_its_frame_mode_and_acceptance() {
        let mut st = state_with(frame(50, 0, ControlMode::Strategy as u8));
        let w = st.evaluate(T0 + 10 * MS);
        assert_eq!(
            w,
            WheelRef {
                left_mm_s: 300,
                right_mm_s: -200,
                frame_no: 9,
                accepted_ns: T0,
                in_force: true,
                stop: false,
                mode: Some(ControlMode::Strategy),
            }
        );
    }

    #[test]
    fn ttl_shorter_than_watchdog_counts_a_ttl_stop_once() {
        let mut st = state_with(frame(50, 0, 1));
        assert_eq!(st.evaluate(T0 + 50 * MS - 1).left_mm_s, 300);
        assert_eq!(st.evaluate(T0 + 50 * MS), WheelRef::default());
        assert_eq!(st.evaluate(T0 + 60 * MS), WheelRef::default());
        // An earlier instant after the stop does not bring the command back.
        assert_eq!(st.evaluate(T0), WheelRef::default());
        assert_eq!((st.counters.ttl_stops, st.counters.watchdog_stops), (1, 0));
    }

    #[test]
    fn watchdog_shorter_than_ttl_counts_a_watchdog_stop_once() {
        let mut st = state_with(frame(5_000, 0, 1));
        assert_eq!(st.evaluate(T0 + 100 * MS - 1).right_mm_s, -200);
        assert_eq!(st.evaluate(T0 + 100 * MS), WheelRef::default());
        assert_eq!(st.evaluate(T0 + 200 * MS), WheelRef::default());
        assert_eq!((st.counters.ttl_stops, st.counters.watchdog_stops), (0, 1));
    }

    #[test]
    fn explicit_stop_is_a_command_in_force_with_zero_wheels_and_no_stop_count() {
        let mut st = state_with(frame(0, srp::FLAG_STOP, MODE_NONE));
        for t in [T0, T0 + 9_000 * MS] {
            let w = st.evaluate(t);
            assert_eq!((w.left_mm_s, w.right_mm_s, w.frame_no), (0, 0, 9));
            assert!(w.in_force && w.stop);
            assert_eq!(w.mode, None, "the transmitter had no command from control");
        }
        assert_eq!((st.counters.ttl_stops, st.counters.watchdog_stops), (0, 0));
    }

    #[test]
    fn every_mode_byte_maps_to_its_control_mode() {
        for (byte, mode) in [
            (0, ControlMode::Connecting),
            (1, ControlMode::Strategy),
            (2, ControlMode::Safe),
            (3, ControlMode::Stopped),
            (4, ControlMode::EStop),
        ] {
            let mut st = state_with(frame(50, srp::FLAG_STOP, byte));
            assert_eq!(st.evaluate(T0).mode, Some(mode));
        }
    }
}
