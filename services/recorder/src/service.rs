//! The recorder process: subscribes to every recorded service before any of them starts
//! (the launcher waits for its ready line), polls them every 5 ms without a
//! listener, and copies each sample into a preallocated bounded queue of fixed-size slots
//! (camera frames into a small pool of preallocated buffers); a writer thread, the only one
//! that allocates (exempt from the count, like the latency writer), writes the MCAP file.
//!
//! The receive loop never blocks and never allocates after start: when the queue (or the
//! frame pool) is full it drops the message and counts it. On SIGTERM it takes what is left
//! in its subscribers' buffers, waits for the writer to write everything, finishes the file
//! and reports.

use std::fmt::Debug;
use std::io::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, TrySendError};
use runtime::ipc::{Ipc, QuietFrameSubscriber, QuietSubscriber, ZeroCopySend};
use runtime::looping::Periodic;
use runtime::service::{Context, WarmUp};
use shared_types::reports::RecorderReport;
use shared_types::time::monotonic_ns;
use shared_types::{
    ControlStatus, Detections, EStop, FrameHeader, GameState, GroundTruth, LinkStatus,
    RobotCommand, SimTelemetry, StageInputs, TeamCommand,
};

use crate::channels::{self, Kind, Stamped};
use crate::file::{self, Recording};
use crate::msgs::{encode_into, encoded_len, Message};

/// The receive loop's period: each subscriber buffers [`RECEIVE_BUFFER`] samples, 64 times
/// this at the fastest service, and a camera frame comes every 16.7 ms (the frame service
/// buffers 2). Every wake-up costs the two cores the control path runs on: at 1 ms the
/// recorder took 4.6 % of a core.
pub const POLL_NS: u64 = 5_000_000;
/// The recorder's nice value: it yields the CPU to the stack it records (its buffers absorb
/// the wait), and what does not fit is dropped and counted.
pub const NICE: i32 = 10;
/// The writer hands its buffer to the file at least this often.
pub const FLUSH_NS: u64 = 100_000_000;
/// Messages the queue holds (about 5 s of a 5-robot stack without frames).
pub const QUEUE_SLOTS: usize = 8192;
/// Camera frame buffers.
pub const FRAME_BUFFERS: usize = 4;
/// Samples each subscriber buffers: at the stack's fastest service (control's status,
/// 200 Hz) that is 320 ms of the receive loop not running; a service allows that buffer
/// because the recorder creates it (it subscribes before anyone else).
pub const RECEIVE_BUFFER: usize = 64;
/// Bytes of one queue slot: the largest recorded message (header and struct).
pub const SLOT_BYTES: usize = 384;
/// The writer thread's name (exempt from the allocation count).
pub const WRITER_THREAD: &str = "recorder-writer";
/// What the recorder prints on stdout, one line, once every subscriber exists and the file
/// has its header: the launcher starts the stack after it.
pub const READY_LINE: &str = "recorder ready";

/// The recorder's own arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP file to write.
    #[arg(long)]
    pub file: PathBuf,
    /// Record every N-th camera frame (by frame number); 0: no frames.
    #[arg(long, default_value_t = 0)]
    pub frames_every: u32,
}

/// One message in the queue.
struct Slot {
    channel: u16,
    sequence: u32,
    log_time: u64,
    len: u16,
    data: [u8; SLOT_BYTES],
}

/// One camera frame in the queue; its buffer goes back to the pool once written.
struct FrameSlot {
    channel: u16,
    sequence: u32,
    header: FrameHeader,
    pixels: Box<[u8]>,
    len: usize,
}

// A message is a fixed slot in place, on purpose: the queue's memory is allocated once at
// start, and boxing the slot would allocate per message.
#[allow(clippy::large_enum_variant)]
enum Item {
    Msg(Slot),
    Frame(FrameSlot),
}

/// The receive side of the queue and its counts.
struct Queue {
    tx: Sender<Item>,
    free_rx: Receiver<Box<[u8]>>,
    free_tx: Sender<Box<[u8]>>,
    /// At the stop: wait for room instead of dropping.
    blocking: bool,
    dropped: Vec<u64>,
    port_errors: u64,
    gaps: u64,
    frames_seen: u64,
    frames_unseen: u64,
}

impl Queue {
    fn send(&mut self, item: Item, channel: u16) {
        let ok = if self.blocking {
            self.tx.send(item).is_ok()
        } else {
            match self.tx.try_send(item) {
                Ok(()) => true,
                Err(
                    TrySendError::Full(Item::Frame(f)) | TrySendError::Disconnected(Item::Frame(f)),
                ) => {
                    let _ = self.free_tx.try_send(f.pixels);
                    false
                }
                Err(_) => false,
            }
        };
        if !ok {
            self.dropped[usize::from(channel)] += 1;
        }
    }

    fn push<T: Message + Stamped>(&mut self, channel: u16, sequence: u32, v: &T) {
        const {
            assert!(
                encoded_len::<T>() <= SLOT_BYTES,
                "a slot holds every message"
            )
        };
        let mut slot = Slot {
            channel,
            sequence,
            log_time: v.publish_ns(),
            len: 0,
            data: [0; SLOT_BYTES],
        };
        // Cannot fail: checked above.
        slot.len = encode_into(v, &mut slot.data).unwrap_or(0) as u16;
        self.send(Item::Msg(slot), channel);
    }

    fn frame_buffer(&mut self) -> Option<Box<[u8]>> {
        if self.blocking {
            self.free_rx.recv_timeout(Duration::from_secs(1)).ok()
        } else {
            self.free_rx.try_recv().ok()
        }
    }
}

/// A recorded service.
trait Source {
    /// Takes every buffered sample into the queue.
    fn poll(&mut self, q: &mut Queue);
}

struct Typed<T: Debug + Copy + ZeroCopySend + 'static> {
    sub: QuietSubscriber<T>,
    channel: u16,
    sequence: u32,
    last_run: Option<(u64, u64)>,
}

impl<T: Debug + Copy + ZeroCopySend + Message + Stamped> Source for Typed<T> {
    fn poll(&mut self, q: &mut Queue) {
        loop {
            match self.sub.next() {
                Ok(Some(v)) => {
                    self.sequence = self.sequence.wrapping_add(1);
                    if let Some((run, seq)) = v.run_and_seq() {
                        if let Some((last_run, last_seq)) = self.last_run {
                            if run == last_run && seq > last_seq + 1 {
                                q.gaps += seq - last_seq - 1;
                            }
                        }
                        self.last_run = Some((run, seq));
                    }
                    q.push(self.channel, self.sequence, &v);
                }
                Ok(None) => return,
                Err(_) => {
                    q.port_errors += 1;
                    return;
                }
            }
        }
    }
}

struct Frames {
    sub: QuietFrameSubscriber,
    channel: u16,
    every: u64,
    sequence: u32,
    last_frame_no: u64,
}

impl Source for Frames {
    fn poll(&mut self, q: &mut Queue) {
        loop {
            let sample = match self.sub.next() {
                Ok(Some(s)) => s,
                Ok(None) => return,
                Err(_) => {
                    q.port_errors += 1;
                    return;
                }
            };
            q.frames_seen += 1;
            let header = *sample.user_header();
            if self.last_frame_no > 0 && header.frame_no > self.last_frame_no + 1 {
                q.frames_unseen += header.frame_no - self.last_frame_no - 1;
            }
            self.last_frame_no = header.frame_no;
            if header.frame_no % self.every != 0 {
                continue;
            }
            self.sequence = self.sequence.wrapping_add(1);
            let pixels = sample.payload();
            let Some(mut buf) = q.frame_buffer() else {
                q.dropped[usize::from(self.channel)] += 1;
                continue;
            };
            if pixels.len() > buf.len() {
                let _ = q.free_tx.try_send(buf);
                q.dropped[usize::from(self.channel)] += 1;
                continue;
            }
            buf[..pixels.len()].copy_from_slice(pixels);
            let item = Item::Frame(FrameSlot {
                channel: self.channel,
                sequence: self.sequence,
                header,
                len: pixels.len(),
                pixels: buf,
            });
            drop(sample);
            q.send(item, self.channel);
        }
    }
}

fn typed<T: Debug + Copy + ZeroCopySend + Message + Stamped>(
    ipc: &Ipc,
    spec: &channels::Spec,
    channel: u16,
    ctx: &Context,
) -> Result<Box<dyn Source>, runtime::ipc::IpcError> {
    let (sub, buffer) =
        ipc.quiet_subscriber(&spec.topic, spec.kind.qos(&ctx.config), RECEIVE_BUFFER)?;
    if buffer < RECEIVE_BUFFER {
        log::warn!(
            "{}: a buffer of {buffer} samples only (the service existed before the recorder)",
            spec.topic
        );
    }
    Ok(Box::new(Typed::<T> {
        sub,
        channel,
        sequence: 0,
        last_run: None,
    }))
}

fn open(
    ipc: &Ipc,
    spec: &channels::Spec,
    channel: u16,
    ctx: &Context,
    frames_every: u32,
) -> Result<Box<dyn Source>, runtime::ipc::IpcError> {
    match spec.kind {
        Kind::Detections => typed::<Detections>(ipc, spec, channel, ctx),
        Kind::TeamCommand => typed::<TeamCommand>(ipc, spec, channel, ctx),
        Kind::RobotCommand => typed::<RobotCommand>(ipc, spec, channel, ctx),
        Kind::LinkStatus => typed::<LinkStatus>(ipc, spec, channel, ctx),
        Kind::ControlStatus => typed::<ControlStatus>(ipc, spec, channel, ctx),
        Kind::EStop => typed::<EStop>(ipc, spec, channel, ctx),
        Kind::GameState => typed::<GameState>(ipc, spec, channel, ctx),
        Kind::SimTelemetry => typed::<SimTelemetry>(ipc, spec, channel, ctx),
        Kind::GroundTruth => typed::<GroundTruth>(ipc, spec, channel, ctx),
        Kind::StageInputs => typed::<StageInputs>(ipc, spec, channel, ctx),
        Kind::Frame => Ok(Box::new(Frames {
            sub: ipc.quiet_frame_subscriber(&spec.topic)?,
            channel,
            every: u64::from(frames_every.max(1)),
            sequence: 0,
            last_frame_no: 0,
        })),
    }
}

/// The writer thread: writes what the queue brings, flushes at least every [`FLUSH_NS`],
/// and returns the recording once the queue is closed and empty.
fn write_all(rx: Receiver<Item>, free: Sender<Box<[u8]>>, mut rec: Recording) -> Recording {
    runtime::alloc::exempt_current_thread(WRITER_THREAD);
    runtime::rt::helper_thread(WRITER_THREAD);
    let mut next_flush = monotonic_ns() + FLUSH_NS;
    loop {
        let now = monotonic_ns();
        if now >= next_flush {
            rec.flush();
            next_flush = now + FLUSH_NS;
        }
        match rx.recv_timeout(Duration::from_nanos(next_flush.saturating_sub(now))) {
            Ok(Item::Msg(s)) => rec.write(
                usize::from(s.channel),
                s.sequence,
                s.log_time,
                &s.data[..usize::from(s.len)],
            ),
            Ok(Item::Frame(f)) => {
                rec.write_frame(
                    usize::from(f.channel),
                    f.sequence,
                    &f.header,
                    &f.pixels[..f.len],
                );
                let _ = free.try_send(f.pixels);
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return rec,
        }
    }
}

/// Runs the recorder until SIGTERM.
pub fn run(ctx: &Context, args: Args) -> Result<RecorderReport, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    let specs = channels::list(cfg, args.frames_every);
    let setup = file::Setup {
        path: &args.file,
        config: cfg,
        config_file: &ctx.config_file,
        frames_every: args.frames_every,
    };
    let recording = Recording::create(&setup, &specs)?;
    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    let mut sources = Vec::with_capacity(specs.len());
    for (i, spec) in specs.iter().enumerate() {
        sources.push(open(&ipc, spec, i as u16, ctx, args.frames_every)?);
    }
    // Before the writer thread exists, so it inherits it (Linux's nice is per thread).
    // SAFETY: setpriority on this thread, no pointers.
    if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, NICE) } != 0 {
        log::warn!("cannot lower the recorder's priority to nice {NICE}");
    }
    let (tx, rx) = crossbeam_channel::bounded::<Item>(QUEUE_SLOTS);
    let (free_tx, free_rx) = crossbeam_channel::bounded::<Box<[u8]>>(FRAME_BUFFERS);
    if args.frames_every > 0 {
        let bytes = (cfg.camera.width as usize * cfg.camera.height as usize * 3)
            .min(shared_types::MAX_FRAME_BYTES);
        for _ in 0..FRAME_BUFFERS {
            let _ = free_tx.try_send(vec![0u8; bytes].into_boxed_slice());
        }
    }
    let writer_free = free_tx.clone();
    let writer = std::thread::Builder::new()
        .name(WRITER_THREAD.into())
        .spawn(move || write_all(rx, writer_free, recording))?;
    let mut q = Queue {
        tx,
        free_rx,
        free_tx,
        blocking: false,
        dropped: vec![0; specs.len()],
        port_errors: 0,
        gaps: 0,
        frames_seen: 0,
        frames_unseen: 0,
    };
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = writeln!(stdout, "{READY_LINE}").and_then(|()| stdout.flush()) {
        log::warn!("cannot say it is ready on stdout: {e}");
    }
    drop(stdout);
    log::info!(
        "recording {} channels to {}{}",
        specs.len(),
        args.file.display(),
        match args.frames_every {
            0 => String::new(),
            n => format!(", every {n}. camera frame"),
        }
    );

    let mut warm = WarmUp::without_ready_file(ctx, monotonic_ns());
    let mut tick = Periodic::new(POLL_NS);
    while !runtime::signals::requested() {
        tick.wait();
        for s in &mut sources {
            s.poll(&mut q);
        }
        warm.tick(monotonic_ns());
    }
    runtime::alloc::end_steady();
    // Whatever the services published last is still in the buffers: take it all, waiting
    // for room in the queue now.
    q.blocking = true;
    for s in &mut sources {
        s.poll(&mut q);
    }
    let Queue {
        tx,
        dropped,
        port_errors,
        gaps,
        frames_seen,
        frames_unseen,
        ..
    } = q;
    drop(tx);
    let recording = writer
        .join()
        .map_err(|_| "the recorder's writer thread panicked")?;
    let outcome = recording.finish(&dropped);
    let messages = outcome.channels.iter().map(|c| c.messages).sum();
    let dropped_total = dropped.iter().sum();
    log::info!(
        "recorded {messages} messages ({dropped_total} dropped), {} bytes, {}",
        outcome.file_bytes,
        if outcome.finished {
            "finished"
        } else {
            "NOT finished"
        }
    );
    Ok(RecorderReport {
        file: args.file.display().to_string(),
        channels: outcome.channels,
        messages,
        dropped: dropped_total,
        file_bytes: outcome.file_bytes,
        finished: outcome.finished,
        write_error: outcome.write_error,
        frames_seen,
        frames_unseen,
        stage_input_gaps: gaps,
        loop_stats: tick.stats(),
        port_errors,
        cpu_ms: cpu_ms(),
    })
}

/// CPU time of this process so far (every thread), user and system, ms.
fn cpu_ms() -> f64 {
    // SAFETY: getrusage fills the zeroed struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: as above; RUSAGE_SELF always exists.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let ms = |t: libc::timeval| t.tv_sec as f64 * 1e3 + t.tv_usec as f64 * 1e-3;
    ms(u.ru_utime) + ms(u.ru_stime)
}
