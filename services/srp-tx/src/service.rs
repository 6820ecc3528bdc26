//! srp-tx's process, on the stage driver ([`runtime::stage`]): every command from control
//! wakes it (in immediate mode a new one goes out at once), and its slot of the round-robin
//! cycle is its tick, in which it carries out the connection machine's actions, streams the
//! command in hand (or a stop) and publishes its link status.

use std::time::Duration;

use runtime::config::{LinkKind, SrpMode};
use runtime::ipc::{Ipc, Qos};
use runtime::rt::RtLoop;
use runtime::service::Context;
use runtime::stage::{self, Cx, DriverCounts, Sink, Spec, Stage, Tick, Wake};
use shared_types::hops;
use shared_types::reports::SrpTxReport;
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
    /// Takes a new command that arrived at `now_ns`. True if it should go out at once: it
    /// comes from a frame not sent yet, or control's mode changed (a stop must not wait for
    /// the slot, even one that carries the frame number of the last command).
    fn take(&mut self, c: RobotCommand, now_ns: u64) -> bool {
        let mode_changed = self.command.is_some_and(|old| old.mode != c.mode);
        self.command = Some(c);
        self.recv_ns = now_ns;
        mode_changed || self.untraced()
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

/// One robot's transmitter.
struct TxStage {
    robot: u8,
    spec: LinkSpec,
    tx: Tx,
    held: Held,
    machine: Machine,
    link: Option<Link>,
    action: Action,
    wait_until: u64,
    status: LinkStatus,
    status_out: Box<dyn Sink<LinkStatus>>,
    last_status_ns: u64,
    stop_frames: u64,
    goodbye_frames: u32,
    immediate: bool,
    max_age_ns: u64,
    stall: Duration,
    mode: &'static str,
}

impl TxStage {
    /// Writes the frame for the command in hand (or a stop) to the link, and traces it; a
    /// failure goes to the connection machine.
    fn send(&mut self, cx: &mut Cx) {
        if self.machine.state() != LinkState::Connected {
            return;
        }
        let Some(link) = self.link.as_mut() else {
            return;
        };
        let start = monotonic_ns();
        let held = &mut self.held;
        let o = outgoing(held.command.as_ref(), start, self.max_age_ns, held.latched);
        let bytes = self.tx.frame(o, false);
        if let Err(e) = link.write_frame(bytes, self.stall) {
            self.action = self.machine.handle(fail_event(&e));
            return;
        }
        let done = monotonic_ns();
        cx.record(H_WRITE, done - start);
        self.status.frames_sent += 1;
        self.status.bytes_sent += srp::FRAME_LEN as u64;
        self.status.last_frame_no = o.frame_no;
        if o.stop {
            self.stop_frames += 1;
        }
        if let Some(c) = held.command.filter(|_| held.untraced()) {
            // The first transmission of a command computed from this frame.
            held.traced_frame = c.stamp.frame_no as u32;
            cx.record(H_SLOT_WAIT, start.saturating_sub(held.recv_ns));
            if c.stamp.frame_no != 0 {
                cx.record(H_END_TO_END, done.saturating_sub(c.stamp.capture_ns));
            }
        }
    }

    /// Carries out what the connection machine asked for, feeding back what happened.
    fn maintain(&mut self, now: u64) {
        loop {
            let event = match self.action {
                Action::Connect => Some(match Link::open(&self.spec) {
                    Ok(l) => {
                        self.link = Some(l);
                        Event::Connected
                    }
                    Err(e) => Event::ConnectFailed(e.fail_kind()),
                }),
                Action::BeginSession => {
                    self.tx.session = random_u32();
                    self.tx.seq = random_u32();
                    self.status.connects += 1;
                    self.status.session_id = self.tx.session;
                    self.action = Action::None;
                    None
                }
                Action::CloseAndWait(d) | Action::Wait(d) => {
                    if self.wait_until == 0 {
                        self.link = None;
                        self.status.failures += 1;
                        self.wait_until = now + d.as_nanos() as u64;
                    }
                    if now >= self.wait_until {
                        self.wait_until = 0;
                        Some(Event::BackoffElapsed)
                    } else {
                        None
                    }
                }
                Action::None | Action::CloseGracefully | Action::Close => None,
            };
            match event {
                Some(ev) => self.action = self.machine.handle(ev),
                None => break,
            }
        }
    }
}

impl Stage for TxStage {
    type In = RobotCommand;
    type Report = SrpTxReport;

    fn on_wake(&mut self, cx: &mut Cx) {
        if cx.latched() && !self.held.latched {
            log::warn!(
                "the emergency stop is latched; sending only stop frames until it is released"
            );
        }
        self.held.latched = cx.latched();
    }

    fn on_input(&mut self, cx: &mut Cx, c: RobotCommand, _skipped: u32) {
        cx.record(
            H_CONTROL_TO_TX,
            cx.now_ns().saturating_sub(c.stamp.publish_ns),
        );
        let at_once = self.held.take(c, cx.now_ns());
        // In the slot it goes out anyway.
        if self.immediate && at_once && cx.tick().is_none() {
            self.send(cx);
        }
    }

    fn on_tick(&mut self, cx: &mut Cx) {
        let now = cx.now_ns();
        self.maintain(now);
        // Stream in our slot.
        self.send(cx);
        let state = self.machine.state() as u8;
        if state != self.status.state || now - self.last_status_ns >= STATUS_PERIOD_NS {
            self.status.state = state;
            self.status.t_ns = now;
            self.last_status_ns = now;
            let _ = cx.count(self.status_out.send(self.status));
        }
    }

    fn on_stop(&mut self, _now_ns: u64) -> Result<(), Box<dyn std::error::Error>> {
        // Shutdown: stop frames, then one closing frame, then close.
        if self.machine.handle(Event::Shutdown) == Action::CloseGracefully {
            if let Some(l) = self.link.as_mut() {
                let stop = crate::Outgoing::stop(
                    self.status.last_frame_no,
                    srp::MODE_NONE,
                    monotonic_ns(),
                );
                for i in 0..3 {
                    let bytes = self.tx.frame(stop, i == 2);
                    if l.write_frame(bytes, self.stall).is_ok() {
                        self.goodbye_frames += 1;
                    }
                }
            }
        }
        self.link = None;
        self.status.state = self.machine.state() as u8;
        self.status.t_ns = monotonic_ns();
        let _ = self.status_out.send(self.status);
        Ok(())
    }

    fn report(&mut self, counts: &DriverCounts) -> SrpTxReport {
        SrpTxReport {
            counts: counts.stage,
            robot: self.robot,
            frames_sent: self.status.frames_sent,
            stop_frames: self.stop_frames,
            goodbye_frames: self.goodbye_frames,
            connects: self.status.connects,
            failures: self.status.failures,
            mode: self.mode.to_string(),
        }
    }
}

/// Runs one robot's transmitter until shutdown.
pub fn run(ctx: &Context) -> Result<SrpTxReport, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    let id = ctx.robot.ok_or("srp-tx needs --robot ID")?;
    let robot = cfg
        .robot(id)
        .ok_or_else(|| format!("robot {id} is not in the config"))?;
    runtime::rt::apply(
        &ctx.name,
        runtime::rt::RtRequest::rt_loop(cfg, robot.cpu, RtLoop::Transmitter),
    );
    let endpoint = cfg.endpoint_path(robot);
    let link_spec = match robot.link {
        LinkKind::Unix => LinkSpec::Unix(endpoint),
        LinkKind::Serial => LinkSpec::Serial {
            path: endpoint,
            baud: cfg.srp.baud,
        },
    };
    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    let commands = ipc.subscriber::<RobotCommand>(&names::robot_command(id), Qos::STATE)?;
    let slot_index = cfg.robots.iter().position(|r| r.id == id).unwrap_or(0) as u64;
    let slot_ns = runtime::rt::transmitter_slot_ns(cfg);
    let mut machine = Machine::new(random_u32() as u64 | 1);
    let action = machine.handle(Event::Start);
    let stage = TxStage {
        robot: id,
        spec: link_spec,
        tx: Tx {
            port: robot.port,
            service: robot.service,
            session: 0,
            seq: 0,
            buf: [0; srp::FRAME_LEN],
        },
        held: Held::default(),
        machine,
        link: None,
        action,
        wait_until: 0,
        status: LinkStatus {
            robot_id: id,
            ..Default::default()
        },
        status_out: Box::new(ipc.publisher::<LinkStatus>(&names::link_status(id), Qos::STATE)?),
        last_status_ns: 0,
        stop_frames: 0,
        goodbye_frames: 0,
        immediate: cfg.srp.mode == SrpMode::Immediate,
        max_age_ns: (cfg.control.max_command_age_ms * 1e6) as u64,
        stall: Duration::from_nanos((cfg.srp.stall_timeout_ms * 1e6) as u64),
        mode: cfg.srp.mode.as_str(),
    };
    let spec = Spec {
        hops: &HOPS,
        loop_hop: Some(H_LOOP),
        trigger: stage::Trigger {
            // Every command wakes it; the slot is its tick.
            wake: Wake::Event {
                deadline_ns: u64::MAX,
            },
            tick: Some(Tick {
                phase_ns: slot_index * slot_ns,
                ..RtLoop::Transmitter.tick(cfg)
            }),
        },
        // Checked before the first frame and in every slot: while the stop is latched this
        // transmitter sends only stops, whatever control says.
        latched_by_estop: true,
        stamps: false,
    };
    stage::run(ctx, &ipc, spec, commands, stage)
}
