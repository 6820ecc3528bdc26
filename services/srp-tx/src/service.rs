//! srp-tx's process: slot loop, connection maintenance, status publication.

use std::time::Duration;

use runtime::config::{LinkKind, SrpMode};
use runtime::ipc::{Ipc, Qos};
use runtime::latency::{LatencyLog, Recorder};
use runtime::looping::Periodic;
use runtime::prefix::Latch;
use runtime::progress::Reporter;
use runtime::service::{Context, WarmUp};
use shared_types::hops;
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{LinkState, LinkStatus, RobotCommand};

use crate::link::{Link, LinkError, LinkSpec};
use crate::machine::{Action, Event, Machine};
use crate::outgoing;

/// Publish the link status at least this often.
const STATUS_PERIOD_NS: u64 = 100_000_000;

/// What srp-tx records; the indices below name them.
static HOPS: [&str; 5] = [
    hops::CONTROL_TO_TX,
    hops::TX_SLOT_WAIT,
    hops::TX_WRITE,
    hops::END_TO_END,
    hops::LOOP_SRP_TX,
];
const H_CONTROL_TO_TX: usize = 0;
const H_SLOT_WAIT: usize = 1;
const H_WRITE: usize = 2;
const H_END_TO_END: usize = 3;
const H_LOOP: usize = 4;

fn random_u32() -> u32 {
    let mut b = [0u8; 4];
    // SAFETY: writing 4 bytes into a 4-byte buffer.
    let n = unsafe { libc::getrandom(b.as_mut_ptr().cast(), 4, 0) };
    if n == 4 {
        u32::from_le_bytes(b)
    } else {
        (monotonic_ns() as u32) ^ std::process::id().rotate_left(16)
    }
}

struct Tx {
    port: u8,
    service: u16,
    session: u32,
    seq: u32,
    buf: [u8; srp::FRAME_LEN],
}

/// The command in hand and what the latency trace needs to know about it.
#[derive(Default)]
struct Held {
    command: Option<RobotCommand>,
    /// When this process read it.
    recv_ns: u64,
    /// Frame of the last command whose first transmission was recorded.
    traced_frame: u32,
    /// The prefix's emergency stop is latched: only stop frames go out, whatever the command.
    latched: bool,
}

impl Held {
    /// Takes the newest command, if a new one arrived, stamping its arrival. True if it
    /// arrived and should go out at once: it comes from a frame not sent yet, or control's
    /// mode changed (a stop must not wait for the slot, even one that carries the frame
    /// number of the last command).
    fn take(
        &mut self,
        sub: &runtime::ipc::Subscriber<RobotCommand>,
        rec: &mut Recorder,
    ) -> Result<bool, ()> {
        match sub.latest() {
            Ok(Some((c, _))) => {
                let now = monotonic_ns();
                rec.record(H_CONTROL_TO_TX, now.saturating_sub(c.stamp.publish_ns));
                let mode_changed = self.command.is_some_and(|old| old.mode != c.mode);
                self.command = Some(c);
                self.recv_ns = now;
                Ok(mode_changed || self.untraced())
            }
            Ok(None) => Ok(false),
            Err(_) => Err(()),
        }
    }

    /// True while the command in hand was never transmitted.
    fn untraced(&self) -> bool {
        self.command
            .is_some_and(|c| c.stamp.frame_no as u32 != self.traced_frame)
    }
}

impl Tx {
    fn frame(&mut self, o: crate::Outgoing, closing: bool) -> &[u8; srp::FRAME_LEN] {
        self.seq = self.seq.wrapping_add(1);
        let mut flags = 0;
        if o.stop {
            flags |= srp::FLAG_STOP;
        }
        if closing {
            flags |= srp::FLAG_CLOSING;
        }
        let f = srp::Frame {
            port: self.port,
            service: self.service,
            session: self.session,
            seq: self.seq,
            frame_no: o.frame_no,
            ttl_ms: o.ttl_ms,
            left_mm_s: o.wheels[0],
            right_mm_s: o.wheels[1],
            flags,
            mode: o.mode,
            // The instant the TTL was computed at: the robot compares transit times against
            // the fastest frame since its power-up.
            sent_ms: o.sent_ms,
        };
        srp::encode(&f, &mut self.buf);
        &self.buf
    }
}

fn fail_event(e: &LinkError) -> Event {
    match e {
        LinkError::Stalled { .. } => Event::Stalled,
        other => Event::WriteFailed(other.fail_kind()),
    }
}

/// Runs one robot's transmitter until shutdown.
pub fn run(ctx: &Context) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    let id = ctx.robot.ok_or("srp-tx needs --robot ID")?;
    let robot = cfg
        .robot(id)
        .ok_or_else(|| format!("robot {id} is not in the config"))?;
    runtime::rt::apply(
        &ctx.name,
        runtime::rt::RtRequest::from_config(cfg, robot.cpu),
    );
    let endpoint = cfg.endpoint_path(robot);
    let spec = match robot.link {
        LinkKind::Unix => LinkSpec::Unix(endpoint),
        LinkKind::Serial => LinkSpec::Serial {
            path: endpoint,
            baud: cfg.srp.baud,
        },
    };
    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    let cmd_sub = ipc.subscriber::<RobotCommand>(&names::robot_command(id), Qos::STATE)?;
    let status_pub = ipc.publisher::<LinkStatus>(&names::link_status(id), Qos::STATE)?;
    let mut progress = Reporter::new(&ipc, &ctx.name)?;
    // Checked before the first frame, and on every slot: while the stop is latched this
    // transmitter sends only stops, whatever control says.
    let latch = Latch::new(&cfg.stack.prefix, &ctx.name);

    let cycle_ns = (cfg.srp.cycle_ms * 1e6) as u64;
    let slot_index = cfg.robots.iter().position(|r| r.id == id).unwrap_or(0) as u64;
    let slot_ns = cycle_ns / cfg.game.team_size as u64;
    let max_age_ns = (cfg.control.max_command_age_ms * 1e6) as u64;
    let stall = Duration::from_nanos((cfg.srp.stall_timeout_ms * 1e6) as u64);
    let mut periodic = Periodic::with_phase(cycle_ns, slot_index * slot_ns);
    let immediate = cfg.srp.mode == SrpMode::Immediate;
    let latency = LatencyLog::create(&ctx.out, &ctx.name)?;
    let mut rec = latency.recorder(&HOPS)?;

    let mut machine = Machine::new(random_u32() as u64 | 1);
    let mut link: Option<Link> = None;
    let mut action = machine.handle(Event::Start);
    let mut wait_until = 0u64;
    let mut tx = Tx {
        port: robot.port,
        service: robot.service,
        session: 0,
        seq: 0,
        buf: [0; srp::FRAME_LEN],
    };
    let mut held = Held {
        latched: latch.is_set(),
        ..Held::default()
    };
    if held.latched {
        eprintln!(
            "{}: the emergency stop is latched ({}); sending only stop frames until it is released",
            ctx.name,
            latch.path().display()
        );
    }
    let mut status = LinkStatus {
        robot_id: id,
        ..Default::default()
    };
    let mut last_status_ns = 0u64;
    let (mut stop_frames, mut port_errors) = (0u64, 0u64);
    let started = monotonic_ns();
    let mut warm_up = WarmUp::new(ctx, started);

    while !runtime::signals::requested() {
        // Until the slot: wake on every new command to stamp its arrival and, in immediate
        // mode, send it at once.
        loop {
            let now = monotonic_ns();
            let slot = periodic.next_deadline_ns();
            if now >= slot || runtime::signals::requested() {
                break;
            }
            let woken = cmd_sub.wait(Duration::from_nanos(slot - now));
            progress.beat(monotonic_ns());
            if !woken {
                continue;
            }
            match held.take(&cmd_sub, &mut rec) {
                Ok(true) if immediate => {
                    if let Some(l) = link
                        .as_mut()
                        .filter(|_| machine.state() == LinkState::Connected)
                    {
                        if let Err(e) = send(
                            &mut tx,
                            l,
                            &mut held,
                            &mut status,
                            &mut stop_frames,
                            &mut rec,
                            max_age_ns,
                            stall,
                        ) {
                            action = machine.handle(fail_event(&e));
                        }
                    }
                }
                Ok(_) => {}
                Err(()) => port_errors += 1,
            }
        }
        let (_, lateness) = periodic.wait();
        rec.record_corrected(H_LOOP, lateness, cycle_ns);
        let now = monotonic_ns();
        warm_up.tick(now);
        progress.beat(now);
        rec.tick(now);
        held.latched = latch.is_set();
        if held.take(&cmd_sub, &mut rec).is_err() {
            port_errors += 1;
        }
        // Carry out what the connection machine asked for, feeding back what happened.
        loop {
            let event = match action {
                Action::Connect => Some(match Link::open(&spec) {
                    Ok(l) => {
                        link = Some(l);
                        Event::Connected
                    }
                    Err(e) => Event::ConnectFailed(e.fail_kind()),
                }),
                Action::BeginSession => {
                    tx.session = random_u32();
                    tx.seq = random_u32();
                    status.connects += 1;
                    status.session_id = tx.session;
                    action = Action::None;
                    None
                }
                Action::CloseAndWait(d) | Action::Wait(d) => {
                    if wait_until == 0 {
                        link = None;
                        status.failures += 1;
                        wait_until = now + d.as_nanos() as u64;
                    }
                    if now >= wait_until {
                        wait_until = 0;
                        Some(Event::BackoffElapsed)
                    } else {
                        None
                    }
                }
                Action::None | Action::CloseGracefully | Action::Close => None,
            };
            match event {
                Some(ev) => action = machine.handle(ev),
                None => break,
            }
        }
        // Stream in our slot.
        if machine.state() == LinkState::Connected {
            if let Some(l) = link.as_mut() {
                if let Err(e) = send(
                    &mut tx,
                    l,
                    &mut held,
                    &mut status,
                    &mut stop_frames,
                    &mut rec,
                    max_age_ns,
                    stall,
                ) {
                    action = machine.handle(fail_event(&e));
                }
            }
        }
        let state = machine.state() as u8;
        if state != status.state || now - last_status_ns >= STATUS_PERIOD_NS {
            status.state = state;
            status.t_ns = now;
            last_status_ns = now;
            if status_pub.publish(status).is_err() {
                port_errors += 1;
            }
        }
    }

    runtime::alloc::end_steady();
    rec.finish(monotonic_ns());
    let latency = latency.close()?;
    // Shutdown: stop frames, then one closing frame, then close.
    let mut goodbye_frames = 0u32;
    if machine.handle(Event::Shutdown) == Action::CloseGracefully {
        if let Some(l) = link.as_mut() {
            let stop = crate::Outgoing::stop(status.last_frame_no, srp::MODE_NONE, monotonic_ns());
            for i in 0..3 {
                let bytes = tx.frame(stop, i == 2);
                if l.write_frame(bytes, stall).is_ok() {
                    goodbye_frames += 1;
                }
            }
        }
    }
    drop(link);
    status.state = machine.state() as u8;
    status.t_ns = monotonic_ns();
    let _ = status_pub.publish(status);
    Ok(serde_json::json!({
        "robot": id,
        "loop": periodic.stats(),
        "frames_sent": status.frames_sent,
        "stop_frames": stop_frames,
        "goodbye_frames": goodbye_frames,
        "connects": status.connects,
        "failures": status.failures,
        "port_errors": port_errors,
        "mode": cfg.srp.mode.as_str(),
        "latency": latency,
    }))
}

/// Writes the frame for the command in hand (or a stop) to the link, and traces it.
#[allow(clippy::too_many_arguments)]
fn send(
    tx: &mut Tx,
    link: &mut Link,
    held: &mut Held,
    status: &mut LinkStatus,
    stop_frames: &mut u64,
    rec: &mut Recorder,
    max_age_ns: u64,
    stall: Duration,
) -> Result<(), LinkError> {
    let start = monotonic_ns();
    let o = outgoing(held.command.as_ref(), start, max_age_ns, held.latched);
    let bytes = tx.frame(o, false);
    link.write_frame(bytes, stall)?;
    let done = monotonic_ns();
    rec.record(H_WRITE, done - start);
    status.frames_sent += 1;
    status.bytes_sent += srp::FRAME_LEN as u64;
    status.last_frame_no = o.frame_no;
    if o.stop {
        *stop_frames += 1;
    }
    if let Some(c) = held.command.filter(|_| held.untraced()) {
        // The first transmission of a command computed from this frame.
        held.traced_frame = c.stamp.frame_no as u32;
        rec.record(H_SLOT_WAIT, start.saturating_sub(held.recv_ns));
        if c.stamp.frame_no != 0 {
            rec.record(H_END_TO_END, done.saturating_sub(c.stamp.capture_ns));
        }
    }
    Ok(())
}
