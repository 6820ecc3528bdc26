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
//!
//! This file holds the handle and what it shares with the thread; `listen.rs` the listener
//! thread and its radio.

use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::os::unix::net::UnixListener;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;

use shared_types::time::monotonic_ns;
use shared_types::{ControlMode, FirmwareCounters};
use srp::{Acceptor, Decoder, Drive, Ends, MODE_NONE};

use crate::faults::LinkFaults;
use crate::rng::Rng;

mod listen;

use listen::{InFlightQueue, Listen};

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
    /// The last frame that passed the acceptance rules carried the closing flag: the
    /// transmitter said goodbye (the ordered stop's evidence, robot-side).
    last_closing: bool,
}

impl State {
    fn new(watchdog_ms: u32) -> State {
        State {
            generation: 0,
            drive: Drive::new(watchdog_ms),
            accepted_ns: 0,
            counters: FirmwareCounters::default(),
            last_closing: false,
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

    /// Whether the last frame that passed the acceptance rules carried the closing flag.
    pub fn last_frame_closing(&self) -> bool {
        self.shared.lock().last_closing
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
        // Destructured, so that a new kind of link fault is a compile error here.
        let LinkFaults {
            down,
            corrupt_per_mille,
            latency_ns,
        } = faults;
        let sh = &self.shared;
        sh.corrupt_per_mille
            .store(corrupt_per_mille, Ordering::Relaxed);
        sh.latency_ns.store(latency_ns, Ordering::Relaxed);
        sh.link_down.store(down, Ordering::Release);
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

#[cfg(test)]
mod tests;
