//! `latency-bench`: one-way latency of the transports the stack could use between two
//! processes, side by side in one run, for a small message and a camera frame.
//!
//! # Method
//!
//! Producer and consumer are separate processes (the bench and a child of the same
//! binary), pinned to different cores; only the cache-line floor is two threads of one
//! process. For each message the producer writes every byte ([`message::prepare`]), stamps
//! `t0` (`CLOCK_MONOTONIC`, shared by all processes of the machine) into it and hands it to
//! the transport. The consumer, once it has the message, reads every byte and checks the
//! checksum ([`message::verify`]), then takes `t1`; `t1 - t0` is one sample. It acknowledges
//! each message over a pipe that is not part of any timed region ([`control`]), and the
//! producer waits for the acknowledgement and then a gap before the next message, so
//! messages never queue and a consumer that sleeps is asleep when the message comes.
//! The first `warmup` samples of each transport are discarded.
//!
//! A run repeats every measurement `reps` times, interleaved ([`reps`]): each repetition
//! measures every transport once at each size, each time with its own processes and
//! warm-up, and an entry reports the median of its repetitions' percentiles, so that two
//! transports compared in one run saw the same machine.

pub mod control;
pub mod floor;
pub mod iox;
pub mod message;
pub mod own_hop;
pub mod report;
pub mod reps;
pub mod sockets;
pub mod zenoh_shm;

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context as _, Result};
use hdrhistogram::Histogram;

use control::{Ack, ConsumerProcess};
use report::{Entry, Machine, Missing, Report, Settings, Stats};
use reps::{Rep, Step};

/// The small message: one cache line.
pub const SMALL_BYTES: usize = 64;
/// A camera frame: 640 × 480 × 3 bytes of RGB.
pub const FRAME_BYTES: usize = 640 * 480 * 3;

/// How long setting up or tearing down one transport may take.
pub const SETUP_TIMEOUT: Duration = Duration::from_secs(20);

/// How long the producer waits for one acknowledgement.
const ACK_TIMEOUT: Duration = Duration::from_secs(10);

/// The largest latency a histogram records (10 s); larger values are clamped to it.
const MAX_LATENCY_NS: u64 = 10_000_000_000;

/// A transport under test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// Two pinned threads, one shared buffer whose first word is the sequence flag.
    #[value(name = "cache-line-floor")]
    Floor,
    /// iceoryx2 0.10 publish-subscribe (`ipc::Service`), the consumer spinning on receive.
    #[value(name = "iceoryx2-poll")]
    IoxPoll,
    /// iceoryx2 0.10 publish-subscribe plus an event notifier/listener for the wake-up.
    #[value(name = "iceoryx2-event")]
    IoxEvent,
    /// This project's ports (`runtime::ipc`): `Publisher::publish` / `Subscriber::wait`,
    /// `FramePublisher::publish_with` / `FrameSubscriber::wait`.
    #[value(name = "own-hop")]
    OwnHop,
    /// A Unix domain stream socket, default buffer sizes.
    #[value(name = "uds-stream")]
    Uds,
    /// A Unix domain stream socket with 4 MiB send and receive buffers.
    #[value(name = "uds-stream-4mib")]
    UdsBig,
    /// UDP over 127.0.0.1.
    #[value(name = "udp-loopback")]
    Udp,
    /// Zenoh 1.x peer to peer, payload in Zenoh's shared memory.
    #[value(name = "zenoh-shm")]
    Zenoh,
}

impl Transport {
    /// Every transport, in the order of the report.
    pub const ALL: [Transport; 8] = [
        Transport::Floor,
        Transport::IoxPoll,
        Transport::IoxEvent,
        Transport::OwnHop,
        Transport::Uds,
        Transport::UdsBig,
        Transport::Udp,
        Transport::Zenoh,
    ];

    /// The name in the report and on the command line.
    pub fn id(self) -> &'static str {
        match self {
            Transport::Floor => "cache-line-floor",
            Transport::IoxPoll => "iceoryx2-poll",
            Transport::IoxEvent => "iceoryx2-event",
            Transport::OwnHop => "own-hop",
            Transport::Uds => "uds-stream",
            Transport::UdsBig => "uds-stream-4mib",
            Transport::Udp => "udp-loopback",
            Transport::Zenoh => "zenoh-shm",
        }
    }

    /// What exactly is measured.
    pub fn description(self) -> &'static str {
        match self {
            Transport::Floor => {
                "two threads of one process on two cores: the producer writes the message into \
                 a shared buffer and publishes its sequence number (the message's first word) \
                 with a release store; the consumer spins on that word, then reads the buffer"
            }
            Transport::IoxPoll => {
                "iceoryx2 0.10 ipc::Service publish-subscribe, zero-copy; the consumer process \
                 spins on receive()"
            }
            Transport::IoxEvent => {
                "iceoryx2 0.10 ipc::Service publish-subscribe, zero-copy, plus an event service \
                 of the same name: notify() after send(), the consumer sleeps in \
                 Listener::timed_wait"
            }
            Transport::OwnHop => {
                "this project's runtime::ipc ports as the services use them: \
                 Publisher::publish + Subscriber::wait/next (64 B), \
                 FramePublisher::publish_with + FrameSubscriber::wait/latest (frame)"
            }
            Transport::Uds => {
                "Unix domain stream socket, write_all from the producer's buffer, read_exact \
                 into the consumer's buffer (default socket buffer sizes)"
            }
            Transport::UdsBig => {
                "as uds-stream, with 4 MiB send and receive buffers asked for, so that a frame \
                 fits in the socket at once (as UDP gets)"
            }
            Transport::Udp => {
                "UDP over 127.0.0.1; a message larger than one datagram is sent as chunks of \
                 at most 65000 bytes, timed until the last chunk is read and the whole message \
                 checksummed"
            }
            Transport::Zenoh => {
                "Zenoh 1.x, two peers over tcp/127.0.0.1 (no scouting), the payload allocated \
                 in Zenoh's POSIX shared memory and put with express=true; the subscriber \
                 callback reads it in place"
            }
        }
    }
}

/// How many messages, and how they are paced.
#[derive(Debug, Clone, Copy)]
pub struct Plan {
    /// Samples recorded.
    pub samples: usize,
    /// Samples discarded first.
    pub warmup: usize,
    /// Pause between an acknowledgement and the next message.
    pub gap: Duration,
    /// How long the producer waits for one acknowledgement.
    pub ack_timeout: Duration,
}

/// What the bench needs to know to start consumers.
#[derive(Debug, Clone)]
pub struct Context {
    /// The iceoryx2 stack prefix of this run (`bench-<pid>`).
    pub prefix: String,
    /// Core of the producer (this process's main thread), if pinned.
    pub producer_core: Option<usize>,
    /// Core of the consumer, if pinned.
    pub consumer_core: Option<usize>,
    /// Folder for Unix socket files.
    pub socket_dir: PathBuf,
    /// SCHED_FIFO priority of the consumers, 0 for the normal scheduler.
    pub rt_priority: u8,
}

impl Context {
    /// Starts a consumer of `transport` for `payload` bytes; `endpoint` is where it finds
    /// the producer (a socket path, a port, a Zenoh locator), empty if not needed.
    pub fn spawn_consumer(
        &self,
        transport: Transport,
        payload: usize,
        endpoint: &str,
    ) -> Result<ConsumerProcess> {
        let mut args = vec![
            "--transport".to_string(),
            transport.id().to_string(),
            "--payload".to_string(),
            payload.to_string(),
            "--prefix".to_string(),
            self.prefix.clone(),
        ];
        if !endpoint.is_empty() {
            args.push("--endpoint".to_string());
            args.push(endpoint.to_string());
        }
        if let Some(core) = self.consumer_core {
            args.push("--core".to_string());
            args.push(core.to_string());
        }
        if self.rt_priority > 0 {
            args.push("--rt-priority".to_string());
            args.push(self.rt_priority.to_string());
        }
        ConsumerProcess::spawn(&format!("{} {payload} B", transport.id()), &args)
    }

    /// The iceoryx2 service name of `transport` at `payload` bytes.
    pub fn service_name(transport: Transport, payload: usize) -> String {
        format!("bench/{}/{payload}", transport.id())
    }
}

/// What a consumer process is told on its command line.
#[derive(Debug, Clone)]
pub struct ConsumerArgs {
    /// The transport.
    pub transport: Transport,
    /// Message size in bytes.
    pub payload: usize,
    /// The iceoryx2 stack prefix.
    pub prefix: String,
    /// Where the producer is (see [`Context::spawn_consumer`]).
    pub endpoint: String,
    /// The core to pin to.
    pub core: Option<usize>,
    /// SCHED_FIFO priority, 0 for the normal scheduler.
    pub rt_priority: u8,
}

/// The producer's end of one transport.
pub trait Producer {
    /// Writes every byte of message `seq`, stamps `t0` and hands it to the transport.
    fn send(&mut self, seq: u64) -> Result<()>;
}

/// The samples of one transport and payload.
pub struct Measured {
    /// One-way latencies, ns.
    pub histogram: Histogram<u64>,
    /// Messages that did not arrive whole (UDP), not in the histogram.
    pub lost: u64,
}

/// A histogram for latencies from 1 ns to 10 s, 3 significant digits.
pub fn new_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, MAX_LATENCY_NS, 3).expect("valid histogram bounds")
}

/// Sends messages `1, 2, …` until `plan.samples` acknowledged ones after the warm-up are
/// recorded, each after the previous one's acknowledgement and `plan.gap`; then the stop
/// message.
pub fn drive(
    producer: &mut dyn Producer,
    consumer: &mut ConsumerProcess,
    plan: &Plan,
) -> Result<Measured> {
    let mut histogram = new_histogram();
    let mut received = 0usize;
    let mut lost = 0u64;
    let mut seq = 0u64;
    let max_lost = (plan.samples + plan.warmup) as u64;
    while (histogram.len() as usize) < plan.samples {
        if runtime::signals::requested() {
            bail!("interrupted");
        }
        std::thread::sleep(plan.gap);
        seq += 1;
        producer.send(seq)?;
        match consumer.ack(plan.ack_timeout)? {
            Ack::Received {
                seq: got,
                latency_ns,
            } => {
                if got != seq {
                    bail!("sent message {seq}, the consumer acknowledged {got}");
                }
                received += 1;
                if received > plan.warmup {
                    histogram.saturating_record(latency_ns.max(1));
                }
            }
            Ack::Lost => {
                lost += 1;
                if lost > max_lost {
                    bail!("{lost} messages lost: the transport drops more than it delivers");
                }
            }
        }
    }
    producer.send(message::STOP)?;
    Ok(Measured { histogram, lost })
}

/// Pins the calling thread to `core`; false if the kernel refused.
pub fn pin(core: usize) -> bool {
    core_affinity::set_for_current(core_affinity::CoreId { id: core })
}

/// Puts the calling thread (and the threads it creates later) under SCHED_FIFO at
/// `priority`; 0 leaves the normal scheduler.
pub fn set_fifo(priority: u8) -> Result<()> {
    if priority == 0 {
        return Ok(());
    }
    let param = libc::sched_param {
        sched_priority: libc::c_int::from(priority),
    };
    // SAFETY: pid 0 is the calling thread; `param` is a valid sched_param.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        bail!(
            "SCHED_FIFO priority {priority} refused: {}",
            std::io::Error::last_os_error()
        );
    }
    Ok(())
}

/// Runs the consumer side described by `args` in this process (the hidden
/// `--role consumer`).
pub fn run_consumer(args: &ConsumerArgs) -> Result<()> {
    control::die_with_parent();
    if let Some(core) = args.core {
        if !pin(core) {
            eprintln!("latency-bench: consumer: cannot pin to core {core}; running unpinned");
        }
    }
    set_fifo(args.rt_priority)?;
    let reporter = control::Reporter::new();
    match args.transport {
        Transport::Floor => bail!("the cache-line floor has no consumer process"),
        Transport::IoxPoll => iox::consume(args, &reporter, iox::Wake::Poll),
        Transport::IoxEvent => iox::consume(args, &reporter, iox::Wake::Event),
        Transport::OwnHop => own_hop::consume(args, &reporter),
        Transport::Uds | Transport::UdsBig => sockets::consume_uds(args, &reporter),
        Transport::Udp => sockets::consume_udp(args, &reporter),
        Transport::Zenoh => zenoh_shm::consume(args, &reporter),
    }
}

/// The result of measuring one transport at one payload size.
pub enum Outcome {
    /// Measured.
    Measured(Measured, Vec<String>),
    /// Not measured, and why.
    Skipped(String),
}

/// Measures `transport` at `payload` bytes.
pub fn measure(
    ctx: &Context,
    transport: Transport,
    payload: usize,
    plan: &Plan,
) -> Result<Outcome> {
    match transport {
        Transport::Floor => floor::measure(ctx, payload, plan),
        Transport::IoxPoll => iox::measure(ctx, payload, plan, iox::Wake::Poll),
        Transport::IoxEvent => iox::measure(ctx, payload, plan, iox::Wake::Event),
        Transport::OwnHop => own_hop::measure(ctx, payload, plan),
        Transport::Uds => sockets::measure_uds(ctx, payload, plan, Transport::Uds),
        Transport::UdsBig => sockets::measure_uds(ctx, payload, plan, Transport::UdsBig),
        Transport::Udp => sockets::measure_udp(ctx, payload, plan),
        Transport::Zenoh => zenoh_shm::measure(ctx, payload, plan),
    }
}

/// A consumer's handling of one message: check every byte, take `t1`, acknowledge.
/// Returns false for the stop message.
pub fn handle(reporter: &control::Reporter, msg: &[u8]) -> Result<bool> {
    let r = message::verify(msg)?;
    let t1 = shared_types::time::monotonic_ns();
    if r.seq == message::STOP {
        return Ok(false);
    }
    reporter.ack(r.seq, t1.saturating_sub(r.t0_ns))?;
    Ok(true)
}

/// What to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Samples of the 64-byte message per transport and repetition.
    pub small_samples: usize,
    /// Samples of the frame per transport and repetition.
    pub frame_samples: usize,
    /// Samples discarded first, per transport and repetition.
    pub warmup: usize,
    /// Pause between an acknowledgement and the next message.
    pub gap: Duration,
    /// The transports, in order.
    pub transports: Vec<Transport>,
    /// SCHED_FIFO priority of producer and consumers, 0 for the normal scheduler.
    pub rt_priority: u8,
    /// Repetitions of every transport at every size, interleaved (at least 1).
    pub reps: usize,
}

/// What a run has of one transport at one size so far.
struct Slot {
    transport: Transport,
    payload: usize,
    reps: Vec<Rep>,
    notes: Vec<String>,
    /// Skipped or failed: not measured again.
    missing: Option<Missing>,
}

impl Slot {
    fn entry(self) -> Entry {
        match self.missing {
            Some(why) => Entry::missing(self.transport, self.payload, why),
            None => Entry::measured(self.transport, self.payload, self.reps, self.notes),
        }
    }
}

/// Removes the run's iceoryx2 resources and socket files, whatever happened.
struct Cleanup {
    prefix: String,
    socket_dir: PathBuf,
}

impl Drop for Cleanup {
    fn drop(&mut self) {
        runtime::ipc::remove_stack_resources(&self.prefix);
        zenoh_shm::remove_segments();
        let _ = std::fs::remove_dir_all(&self.socket_dir);
    }
}

/// The folder of a run's socket files is this and the bench's pid, in the temp folder.
const SOCKET_DIR_PREFIX: &str = "latency-bench-";

/// The stack prefix of the bench process `pid`.
fn prefix_of(pid: u32) -> String {
    format!("bench-{pid}")
}

/// Removes what benches that died without cleaning up (killed with SIGKILL) left behind:
/// iceoryx2 resources of prefix `bench-<pid>` and socket folders whose process no longer
/// exists.
fn remove_stale_resources() {
    let marker = runtime::ipc::resource_prefix("bench-");
    let marker = marker.trim_end_matches('_');
    let mut dead = std::collections::BTreeSet::new();
    for dir in ["/dev/shm", runtime::ipc::ICEORYX2_ROOT] {
        let mut stack = vec![PathBuf::from(dir)];
        while let Some(d) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&d) else {
                continue;
            };
            for e in entries.flatten() {
                if e.file_type().is_ok_and(|t| t.is_dir()) {
                    stack.push(e.path());
                    continue;
                }
                let name = e.file_name().to_string_lossy().into_owned();
                let pid = name
                    .strip_prefix(marker)
                    .and_then(|rest| rest.split('_').next())
                    .and_then(|pid| pid.parse::<u32>().ok());
                if let Some(pid) = pid {
                    if !std::path::Path::new(&format!("/proc/{pid}")).exists() {
                        dead.insert(pid);
                    }
                }
            }
        }
    }
    if let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let pid = name
                .strip_prefix(SOCKET_DIR_PREFIX)
                .and_then(|pid| pid.parse::<u32>().ok());
            if let Some(pid) = pid {
                if !std::path::Path::new(&format!("/proc/{pid}")).exists() {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
    }
    for pid in dead {
        let n = runtime::ipc::remove_stack_resources(&prefix_of(pid));
        eprintln!("latency-bench: removed {n} stale iceoryx2 file(s) of a dead bench ({pid})");
    }
}

/// Measures every transport of `opts` at both payload sizes, `opts.reps` times, interleaved
/// ([`reps::schedule`]). A transport that fails is reported as failed, is not measured again
/// at that size, and the run goes on; an interruption (SIGINT, SIGTERM) ends it.
pub fn run(opts: &RunOptions) -> Result<Report> {
    runtime::signals::install();
    let loadavg_at_start = report::Machine::loadavg();
    let ticks_at_start = report::cpu_ticks();
    remove_stale_resources();
    let pid = std::process::id();
    let prefix = prefix_of(pid);
    let socket_dir = std::env::temp_dir().join(format!("{SOCKET_DIR_PREFIX}{pid}"));
    let _cleanup = Cleanup {
        prefix: prefix.clone(),
        socket_dir: socket_dir.clone(),
    };
    std::fs::create_dir_all(&socket_dir)
        .with_context(|| format!("cannot create {}", socket_dir.display()))?;
    let cores = core_affinity::get_core_ids().unwrap_or_default();
    let (producer_core, consumer_core) = match cores.as_slice() {
        [a, b, ..] => (Some(a.id), Some(b.id)),
        _ => {
            eprintln!("latency-bench: fewer than two cores: producer and consumer run unpinned");
            (None, None)
        }
    };
    if let Some(core) = producer_core {
        if !pin(core) {
            bail!("cannot pin the producer to core {core}");
        }
    }
    set_fifo(opts.rt_priority)?;
    let ctx = Context {
        prefix,
        producer_core,
        consumer_core,
        socket_dir,
        rt_priority: opts.rt_priority,
    };
    let payloads = [SMALL_BYTES, FRAME_BYTES];
    let mut transports: Vec<Transport> = Vec::new();
    for &t in &opts.transports {
        if !transports.contains(&t) {
            transports.push(t);
        }
    }
    let mut slots: Vec<Slot> = payloads
        .iter()
        .flat_map(|&payload| {
            transports.iter().map(move |&transport| Slot {
                transport,
                payload,
                reps: Vec::new(),
                notes: Vec::new(),
                missing: None,
            })
        })
        .collect();
    let reps = opts.reps.max(1);
    let mut order: Vec<Step> = Vec::new();
    for step in reps::schedule(reps, &payloads, &transports) {
        let Some(slot) = slots
            .iter_mut()
            .find(|s| s.transport == step.transport && s.payload == step.payload)
        else {
            continue;
        };
        if slot.missing.is_some() {
            continue;
        }
        let (transport, payload) = (step.transport, step.payload);
        let plan = Plan {
            samples: if payload == SMALL_BYTES {
                opts.small_samples
            } else {
                opts.frame_samples
            },
            warmup: opts.warmup,
            gap: opts.gap,
            ack_timeout: ACK_TIMEOUT,
        };
        eprintln!(
            "latency-bench: {} at {payload} B, repetition {} of {reps}",
            transport.id(),
            step.rep + 1
        );
        match measure(&ctx, transport, payload, &plan) {
            Ok(Outcome::Measured(m, notes)) => {
                slot.reps.push(Rep {
                    rep: step.rep,
                    position: order.len(),
                    stats: Stats::of(&m),
                    lost: m.lost,
                });
                slot.notes = notes;
                order.push(step);
            }
            Ok(Outcome::Skipped(reason)) => slot.missing = Some(Missing::Skipped(reason)),
            Err(e) => {
                if runtime::signals::requested() {
                    bail!("interrupted");
                }
                eprintln!(
                    "latency-bench: {} at {payload} B failed in repetition {}: {e:#}",
                    transport.id(),
                    step.rep + 1
                );
                slot.missing = Some(Missing::Failed(format!(
                    "repetition {} of {reps}: {e:#}",
                    step.rep + 1
                )));
            }
        }
    }
    Ok(Report {
        machine: Machine::detect(
            producer_core,
            consumer_core,
            loadavg_at_start,
            ticks_at_start,
        ),
        settings: Settings {
            small_samples: opts.small_samples,
            frame_samples: opts.frame_samples,
            warmup: opts.warmup,
            gap_us: opts.gap.as_micros() as u64,
            rt_priority: opts.rt_priority,
            reps,
        },
        entries: slots.into_iter().map(Slot::entry).collect(),
        order,
    })
}
