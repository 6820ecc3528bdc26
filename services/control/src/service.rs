//! control's process: the IPC around [`crate::Control`], on the stage driver
//! ([`runtime::stage`]): team commands wake it, and so does its supervision tick, at which it
//! publishes its status and looks at the emergency-stop latch.

use runtime::ipc::{Ipc, Qos};
use runtime::rt::RtLoop;
use runtime::service::Context;
use runtime::stage::{self, Cx, DriverCounts, Sink, Source, Spec, Stage, Wake};
use shared_types::hops;
use shared_types::reports::{ControlReport, TicksByMode};
use shared_types::services as names;
use shared_types::{
    ControlMode, ControlStatus, EStop, GameState, LinkStatus, RobotCommand, TeamCommand,
    MAX_TEAM_SIZE,
};

use crate::{Control, ControlConfig, Inputs, Outputs};

/// What control records; the indices below name them.
static HOPS: [&str; 3] = [hops::STRATEGY_TO_CONTROL, hops::CONTROL, hops::LOOP_CONTROL];
const H_STRATEGY_TO_CONTROL: usize = 0;
const H_CONTROL: usize = 1;
const H_LOOP: usize = 2;

/// Control's side inputs, in its stamps ([`shared_types::StageInputs::side`]): game state,
pub const INPUT_GAME: usize = 0;
/// the emergency stops,
pub const INPUT_ESTOP: usize = 1;
/// and robot `id`'s link status at `INPUT_LINK0 + id`.
pub const INPUT_LINK0: usize = 2;

fn ms_ns(ms: f64) -> u64 {
    (ms * 1e6) as u64
}

/// How control's loop wakes, from `[control]`: on team commands (or polling) and on its tick.
pub fn spec(cfg: &runtime::config::StackConfig) -> Spec {
    let c = &cfg.control;
    Spec {
        hops: &HOPS,
        loop_hop: Some(H_LOOP),
        trigger: stage::Trigger {
            wake: Wake::from_config(c.trigger, c.poll_period_ms, f64::INFINITY),
            tick: Some(RtLoop::Control.tick(cfg)),
        },
        latched_by_estop: true,
        // Replayed from a recording: `soccer replay`.
        stamps: true,
    }
}

/// Control's inputs and outputs besides team commands.
pub struct Ports {
    /// Game state.
    pub game: Box<dyn Source<GameState>>,
    /// Each robot's link status, by id.
    pub links: Vec<Box<dyn Source<LinkStatus>>>,
    /// Emergency stops.
    pub estop: Box<dyn Source<EStop>>,
    /// Each robot's command, by id.
    pub commands: Vec<Box<dyn Sink<RobotCommand>>>,
    /// Control's status.
    pub status: Box<dyn Sink<ControlStatus>>,
}

/// The control stage.
pub struct ControlStage {
    control: Control,
    control_cfg: ControlConfig,
    ports: Ports,
    inputs: Inputs,
    /// This wake-up's step, if one was taken.
    stepped: Option<Outputs>,
    /// The latch file exists for the stop in force (a write can fail; then the stop holds
    /// in memory and the write is retried, and only a file that existed and is gone
    /// releases it).
    latch_on_disk: bool,
    commands_in: u64,
    commands_out: u64,
    estops: u64,
    releases: u64,
    latch_errors: u64,
    modes: [u64; ControlMode::COUNT],
}

impl ControlStage {
    /// Control with `cfg`'s limits on `ports`, starting when its driver starts
    /// ([`Stage::on_start`]).
    pub fn new(cfg: &runtime::config::StackConfig, ports: Ports) -> ControlStage {
        let c = &cfg.control;
        let control_cfg = ControlConfig {
            team_size: cfg.game.team_size,
            max_command_age_ns: ms_ns(c.max_command_age_ms),
            stale_after_ns: ms_ns(c.stale_after_ms),
            handback_commands: c.handback_commands,
            link_wait_timeout_ns: ms_ns(c.link_wait_timeout_ms),
            max_speed_mm_s: c.max_speed_mm_s,
            max_accel_mm_s2: c.max_accel_mm_s2,
        };
        ControlStage {
            control: Control::new(control_cfg, 0),
            control_cfg,
            ports,
            inputs: Inputs::default(),
            stepped: None,
            latch_on_disk: false,
            commands_in: 0,
            commands_out: 0,
            estops: 0,
            releases: 0,
            latch_errors: 0,
            modes: [0; ControlMode::COUNT],
        }
    }

    /// One step of the state machine, its robot commands published.
    fn step(&mut self, cx: &mut Cx) {
        let out = self.control.step(cx.now_ns(), &self.inputs);
        let publish_ns = cx.clock_ns();
        if self.inputs.team.is_some() {
            cx.record(H_CONTROL, publish_ns - cx.now_ns());
        }
        for (cmd, sink) in out.commands.iter().zip(self.ports.commands.iter_mut()) {
            if let Some(mut cmd) = *cmd {
                cmd.stamp.publish_ns = publish_ns;
                if cx.send(&mut **sink, cmd).is_some() {
                    self.commands_out += 1;
                }
            }
        }
        if self.control.latched() && !self.latch_on_disk {
            // After the robots got their stops: the stop holds across restarts from here.
            match cx.set_latch() {
                Ok(()) => self.latch_on_disk = true,
                Err(_) => self.latch_errors += 1,
            }
        }
        self.stepped = Some(out);
    }
}

impl Stage for ControlStage {
    type In = TeamCommand;
    type Report = ControlReport;

    fn on_start(&mut self, now_ns: u64) {
        self.control = Control::new(self.control_cfg, now_ns);
    }

    fn on_wake(&mut self, cx: &mut Cx) {
        self.stepped = None;
        self.inputs.team = None;
        if let Some(g) = cx.latest(INPUT_GAME, &mut *self.ports.game) {
            self.inputs.game = Some(g);
        }
        for (id, (slot, src)) in self
            .inputs
            .links
            .iter_mut()
            .zip(self.ports.links.iter_mut())
            .enumerate()
        {
            if let Some(l) = cx.latest(INPUT_LINK0 + id, &mut **src) {
                *slot = Some(l);
            }
        }
        while let Some(e) = cx.next(INPUT_ESTOP, &mut *self.ports.estop) {
            if self.estops == 0 {
                log::warn!("emergency stop requested by pid {}", e.pid);
            }
            self.estops += 1;
            self.control.estop();
            // The stop does not wait for the tick.
            cx.tick_now();
        }
        // The latch is the truth, whoever wrote or removed it: checked before the first
        // command and on every tick.
        if cx.latched() {
            self.latch_on_disk = true;
            if !self.control.latched() {
                log::warn!(
                    "the emergency stop is latched; every robot stays stopped until `soccer estop --release`"
                );
                self.control.estop();
                cx.tick_now();
            }
        } else if cx.tick().is_some() && self.control.latched() && self.latch_on_disk {
            self.control.release();
            self.latch_on_disk = false;
            self.releases += 1;
            log::warn!("the emergency stop was released");
        }
    }

    fn on_input(&mut self, cx: &mut Cx, team: TeamCommand, _skipped: u32) {
        self.commands_in += 1;
        cx.record(
            H_STRATEGY_TO_CONTROL,
            cx.now_ns().saturating_sub(team.stamp.publish_ns),
        );
        self.inputs.team = Some(team);
        self.step(cx);
    }

    fn on_tick(&mut self, cx: &mut Cx) {
        if self.stepped.is_none() {
            self.step(cx);
        }
        // The status goes out on the supervision tick.
        if cx.tick().is_some() {
            if let Some(out) = self.stepped {
                self.modes[ControlMode::from_u8(out.status.mode) as usize] += 1;
                let _ = cx.send(&mut *self.ports.status, out.status);
            }
        }
    }

    fn report(&mut self, counts: &DriverCounts) -> ControlReport {
        ControlReport {
            counts: counts.stage,
            commands_in: self.commands_in,
            commands_out: self.commands_out,
            estop_requests: self.estops,
            estop_releases: self.releases,
            estop_latch_write_errors: self.latch_errors,
            ticks_by_mode: TicksByMode(self.modes),
        }
    }
}

/// Runs control until shutdown.
pub fn run(ctx: &Context) -> Result<ControlReport, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    let c = &cfg.control;
    runtime::rt::apply(
        &ctx.name,
        runtime::rt::RtRequest::rt_loop(cfg, c.cpu, RtLoop::Control),
    );
    let team_size = cfg.game.team_size.min(MAX_TEAM_SIZE);
    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    let team = ipc.subscriber::<TeamCommand>(names::TEAM_COMMAND, Qos::STREAM)?;
    let mut links: Vec<Box<dyn Source<LinkStatus>>> = Vec::with_capacity(team_size);
    let mut commands: Vec<Box<dyn Sink<RobotCommand>>> = Vec::with_capacity(team_size);
    for id in 0..team_size as u8 {
        links.push(Box::new(
            ipc.subscriber::<LinkStatus>(&names::link_status(id), Qos::STATE)?,
        ));
        commands.push(Box::new(
            ipc.publisher::<RobotCommand>(&names::robot_command(id), Qos::STATE)?,
        ));
    }
    let ports = Ports {
        game: Box::new(ipc.subscriber::<GameState>(names::GAME_STATE, Qos::STATE)?),
        links,
        estop: Box::new(ipc.subscriber::<EStop>(names::ESTOP, Qos::many_senders(c.estop_senders))?),
        commands,
        status: Box::new(ipc.publisher::<ControlStatus>(names::CONTROL_STATUS, Qos::STATE)?),
    };
    let stage = ControlStage::new(cfg, ports);
    stage::run(ctx, &ipc, spec(cfg), team, stage)
}
