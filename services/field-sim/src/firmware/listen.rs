//! The listener thread: the radio model (bytes delivered at the baud rate, frames waiting
//! for their last byte in a fixed queue), the one connection it holds, link faults, and the
//! judging of every frame by the acceptance rules and the drive rule.

use std::io::{self, Read};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use shared_types::time::monotonic_ns;
use srp::{Acceptor, DecodeError, Decoder, Frame, Offer, Verdict};

use super::{bind, Shared, CONTROL_PERIOD_MS, IN_FLIGHT, READ_CHUNK};
use crate::faults::hit;
use crate::rng::Rng;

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
pub(super) struct InFlightQueue {
    slots: Box<[InFlight]>,
    head: usize,
    len: usize,
}

impl InFlightQueue {
    pub(super) fn new() -> InFlightQueue {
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
pub(super) struct Listen {
    pub(super) shared: Arc<Shared>,
    /// The listening socket; `None` while the link is down or a connection is held
    /// (connections are refused).
    pub(super) listener: Option<UnixListener>,
    pub(super) socket_path: PathBuf,
    pub(super) robot_id: u8,
    pub(super) conn: Option<UnixStream>,
    /// Bumped by every new connection and power cycle (the reading side).
    pub(super) conn_epoch: u64,
    /// Connection of the last frame judged: the session starts anew with the first frame of
    /// a newer one.
    pub(super) judged_epoch: u64,
    pub(super) decoder: Decoder,
    /// The acceptance rules; the session starts anew with each connection.
    pub(super) acceptor: Acceptor,
    /// Power-cycle generation this thread has handled.
    pub(super) generation: u64,
    /// Airtime of one byte (10 bits), rounded up.
    pub(super) byte_ns: u64,
    /// Delivery time of the last byte on the radio.
    pub(super) radio_free_ns: u64,
    pub(super) in_flight: InFlightQueue,
    /// Whether the thread has taken the link down.
    pub(super) link_down: bool,
    /// The corruption fault's draws.
    pub(super) rng: Rng,
    /// Link-time recorder (hop 0), if the process traces latency.
    pub(super) trace: Option<runtime::latency::Recorder>,
}

impl Listen {
    pub(super) fn run(mut self) {
        runtime::rt::helper_thread("firmware");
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
                st.last_closing = frame.is_closing();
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
