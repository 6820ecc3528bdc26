//! field-sim's process: the physics loop (main thread, on the stage driver
//! [`runtime::stage`], ticking at the physics rate), one firmware thread per robot, and the
//! camera thread, which renders each captured world state straight into a loaned
//! shared-memory frame; all three record into the process's one latency log and report their
//! wake-ups in its one progress report. The physics loop also serves the fault service
//! (`soccer/sim/faults`, [`crate::faults`]) and keeps the safety accounting
//! ([`crate::safety`]).

use std::time::Duration;

use crossbeam_channel as channel;
use runtime::config::{LinkKind, StackConfig};
use runtime::ipc::{Ipc, Publisher, Qos, Server, Subscriber};
use runtime::latency::{LatencyLog, Recorder};
use runtime::progress::LoopCounter;
use runtime::rt::RtLoop;
use runtime::service::Context;
use runtime::stage::{self, Cx, DriverCounts, NoInput, Spec, Stage, Wake};
use shared_types::hops;
use shared_types::reports::{FaultsServed, FieldSimReport, MatchReport, RobotReport, Score};
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{
    ControlStatus, FaultKind, FaultRequest, FaultResponse, GameState, GroundTruth, SimTelemetry,
    TruthCommand, MAX_TEAM_SIZE,
};

use crate::camera::{Camera, CameraConfig};
use crate::faults::{hit, status, Faults, LinkFaults};
use crate::firmware::{FirmwareConfig, FirmwareHandle};
use crate::rng::Rng;
use crate::safety::SafetyMonitor;
use crate::world::{World, WorldConfig};

/// At most this many physics steps per wake-up when catching up after a late wake.
const MAX_CATCH_UP_STEPS: u32 = 10;
/// At most this many fault requests answered per wake-up.
const MAX_FAULT_REQUESTS_PER_WAKE: usize = 4;
/// Mixed into the match seed for the fault draws, so they do not repeat the world's.
const FAULT_SEED: u64 = 0xFA17_5EED_0000_0001;
/// Telemetry and game-state period.
const TELEMETRY_PERIOD_NS: u64 = 100_000_000;

/// What the physics loop records.
static LOOP_HOPS: [&str; 2] = [hops::CAPTURE_TO_ROBOT, hops::LOOP_PHYSICS];
const H_CAPTURE_TO_ROBOT: usize = 0;
const H_LOOP: usize = 1;
/// What the camera thread records.
static CAMERA_HOPS: [&str; 1] = [hops::CAMERA];
/// What each firmware thread records.
static LINK_HOPS: [&str; 1] = [hops::LINK];

fn world_config(cfg: &StackConfig) -> WorldConfig {
    let mut w = WorldConfig::new(cfg.game.team_size, cfg.game.opponent, cfg.game.seed);
    w.referee.pregame_timeout_s = cfg.game.pre_game_timeout_s as f32;
    w.referee.half_length_s = (cfg.game.half_minutes * 60.0) as f32;
    // The opponents see the field as often as our team does: once per camera frame.
    w.opponent_period_ns = 1_000_000_000 / u64::from(cfg.camera.rate_hz);
    w
}

fn spawn_firmware(
    cfg: &StackConfig,
    latency: &LatencyLog,
    fault_rng: &mut Rng,
) -> Result<Vec<Option<FirmwareHandle>>, Box<dyn std::error::Error>> {
    let mut handles = Vec::with_capacity(MAX_TEAM_SIZE);
    for id in 0..cfg.game.team_size as u8 {
        let robot = cfg.robot(id).ok_or_else(|| format!("robot {id} missing"))?;
        // A serial robot is a real one: its firmware runs on the robot, not here.
        if robot.link != LinkKind::Unix {
            handles.push(None);
            continue;
        }
        let h = FirmwareHandle::spawn_traced(
            FirmwareConfig {
                robot_id: id,
                port: robot.port,
                service: robot.service,
                socket_path: cfg.endpoint_path(robot),
                baud: cfg.srp.baud,
                watchdog_ms: cfg.srp.watchdog_ms,
                seed: fault_rng.next_u64(),
            },
            Some(latency.recorder(&LINK_HOPS)?),
        )?;
        handles.push(Some(h));
    }
    Ok(handles)
}

/// The physics loop: everything the world keeps between two wake-ups.
struct Physics {
    world: World,
    firmware: Vec<Option<FirmwareHandle>>,
    faults: Faults,
    link_faults: [LinkFaults; MAX_TEAM_SIZE],
    fault_log: FaultLog,
    fault_server: Server<FaultRequest, FaultResponse>,
    safety: SafetyMonitor,
    camera_drop_rng: Rng,
    capture_tx: Option<channel::Sender<(GroundTruth, bool)>>,
    camera_thread: Option<std::thread::JoinHandle<CameraResult>>,
    game_pub: Publisher<GameState>,
    telemetry_pub: Publisher<SimTelemetry>,
    control_sub: Subscriber<ControlStatus>,
    team_size: usize,
    step_ns: u64,
    dt_s: f32,
    frame_period_ns: u64,
    started_ns: u64,
    sim_elapsed_ns: u64,
    next_capture_sim_ns: u64,
    frame_no: u64,
    frames_dropped: u64,
    frames_dropped_fault: u64,
    frames_rendered: u64,
    last_telemetry: u64,
    last_phase: u8,
    refs: [[f32; 2]; MAX_TEAM_SIZE],
    command_frames: [u32; MAX_TEAM_SIZE],
    /// Each robot's command in force as its firmware received it (`GroundTruth::command`).
    commands: [u8; MAX_TEAM_SIZE],
    telemetry: SimTelemetry,
    team_ready: bool,
    robots: Vec<RobotReport>,
}

type CameraResult = Result<u64, Box<dyn std::error::Error + Send + Sync>>;

impl Physics {
    /// Fault requests take effect now, before this wake-up's steps.
    fn serve_faults(&mut self, now: u64) {
        for _ in 0..MAX_FAULT_REQUESTS_PER_WAKE {
            let Ok(Some(active)) = self.fault_server.next_request() else {
                break;
            };
            let req = active.request();
            let t = monotonic_ns();
            let st = self.faults.apply(&req, t);
            self.fault_log.note(&req, st);
            let _ = active.respond(FaultResponse {
                id: req.id,
                applied_ns: if st == status::APPLIED { t } else { 0 },
                status: st,
                _reserved: [0; 7],
            });
        }
        for (id, fw) in self.firmware.iter().enumerate().take(self.team_size) {
            let Some(fw) = fw else { continue };
            if self.faults.take_power_cycle(id) {
                fw.power_cycle();
            }
            let lf = self.faults.link(id, now);
            if lf != self.link_faults[id] {
                self.link_faults[id] = lf;
                fw.set_link_faults(lf);
            }
        }
    }

    /// One physics step at `now`: the robots' wheels, the world, and a camera capture when
    /// one is due.
    fn step(&mut self, cx: &mut Cx, now: u64) {
        self.sim_elapsed_ns += self.step_ns;
        for (id, fw) in self.firmware.iter().enumerate().take(self.team_size) {
            let Some(fw) = fw else { continue };
            let w = fw.wheel_ref(now);
            self.refs[id] = [f32::from(w.left_mm_s), f32::from(w.right_mm_s)];
            if w.frame_no != 0 && w.frame_no != self.command_frames[id] {
                // The first acceptance of a command computed from this frame.
                if let Some(captured) = self.safety.capture_ns(w.frame_no) {
                    cx.record(H_CAPTURE_TO_ROBOT, w.accepted_ns.saturating_sub(captured));
                }
            }
            self.command_frames[id] = w.frame_no;
            self.commands[id] = TruthCommand {
                in_force: w.in_force,
                stop: w.stop,
                mode: w.mode,
            }
            .to_u8();
            self.safety.observe(id, &w, now);
        }
        self.safety.end_step();
        self.world.step(self.dt_s, &self.refs);
        if self.sim_elapsed_ns >= self.next_capture_sim_ns {
            self.next_capture_sim_ns += self.frame_period_ns;
            self.capture(now);
        }
    }

    /// Hands the world's state to the camera thread (or drops the frame by a camera fault).
    fn capture(&mut self, now: u64) {
        self.frame_no += 1;
        let mut truth = self.world.truth();
        truth.frame_no = self.frame_no;
        truth.capture_ns = now;
        let n = self.team_size;
        for (robot, frame) in truth.ours.iter_mut().zip(self.command_frames).take(n) {
            robot.command_frame_no = frame;
        }
        for (byte, command) in truth.command.iter_mut().zip(self.commands).take(n) {
            *byte = command;
        }
        self.safety.record_capture(self.frame_no as u32, now);
        let drop_per_mille = self.faults.camera_drop_per_mille(now);
        let dropped = drop_per_mille > 0 && hit(drop_per_mille, self.camera_drop_rng.next_u64());
        let Some(tx) = self.capture_tx.as_ref() else {
            return;
        };
        if dropped {
            // Not rendered either way; the camera thread still publishes the truth.
            self.frames_dropped_fault += 1;
            let _ = tx.try_send((truth, true));
        } else if tx.try_send((truth, false)).is_err() {
            self.frames_dropped += 1;
        }
    }

    /// Game state on every change and each telemetry period; telemetry each period.
    fn publish(&mut self, cx: &Cx, now: u64) {
        let game = self.world.game_state();
        if game.phase != self.last_phase || now - self.last_telemetry >= TELEMETRY_PERIOD_NS {
            self.last_phase = game.phase;
            let _ = self.game_pub.publish(GameState { t_ns: now, ..game });
        }
        if now - self.last_telemetry < TELEMETRY_PERIOD_NS {
            return;
        }
        self.last_telemetry = now;
        let t = &mut self.telemetry;
        t.t_ns = now;
        t.physics_steps = self.sim_elapsed_ns / self.step_ns;
        t.physics_overruns = cx.loop_stats().overruns;
        t.frames_rendered = self.frame_no - self.frames_dropped - self.frames_dropped_fault;
        t.safety_violations = self.safety.safety_violations();
        t.stale_drive_max_us = self.safety.take_stale_drive_max_us();
        t.frames_dropped = self.frames_dropped_fault;
        for (id, fw) in self.firmware.iter().enumerate().take(self.team_size) {
            if let Some(fw) = fw {
                t.firmware[id] = fw.counters();
            }
        }
        let _ = self.telemetry_pub.publish(*t);
    }
}

impl Stage for Physics {
    type In = ();
    type Report = FieldSimReport;

    fn on_input(&mut self, _cx: &mut Cx, _input: (), _skipped: u32) {}

    fn on_tick(&mut self, cx: &mut Cx) {
        let now = cx.now_ns();
        self.serve_faults(now);
        if !self.team_ready {
            if let Ok(Some((s, _))) = self.control_sub.latest() {
                if s.ready == 1 {
                    self.team_ready = true;
                    self.world.set_team_ready(true);
                }
            }
        }
        // Keep simulated time with wall time, a bounded number of steps per wake-up.
        let wall_elapsed = now - self.started_ns;
        let mut steps = 0;
        while self.sim_elapsed_ns + self.step_ns <= wall_elapsed && steps < MAX_CATCH_UP_STEPS {
            steps += 1;
            self.step(cx, now);
        }
        if self.sim_elapsed_ns + 10 * self.step_ns < wall_elapsed {
            // Too far behind to catch up: let simulated time slip rather than burst.
            self.sim_elapsed_ns = wall_elapsed - self.step_ns;
        }
        self.publish(cx, now);
    }

    fn on_stop(&mut self, _now_ns: u64) -> Result<(), Box<dyn std::error::Error>> {
        // The camera thread ends when its channel closes.
        self.capture_tx = None;
        if let Some(t) = self.camera_thread.take() {
            self.frames_rendered = t
                .join()
                .map_err(|_| "camera thread panicked")?
                .map_err(|e| e.to_string())?;
        }
        for (id, fw) in self.firmware.iter_mut().enumerate() {
            if let Some(fw) = fw {
                let c = fw.counters();
                let f = fw.fault_effects();
                self.robots.push(RobotReport {
                    id: id as u8,
                    firmware: c,
                    fault_bytes_corrupted: f.bytes_corrupted,
                    fault_connections_dropped: f.connections_dropped,
                    fault_link_downs: f.link_downs,
                    last_frame_closing: fw.last_frame_closing(),
                });
                let _ = fw.shutdown();
            }
        }
        self.firmware.clear();
        Ok(())
    }

    fn report(&mut self, counts: &DriverCounts) -> FieldSimReport {
        let game = self.world.game_state();
        FieldSimReport {
            loop_stats: counts.stage.loop_stats,
            latency: counts.stage.latency,
            physics_steps: self.sim_elapsed_ns / self.step_ns,
            frames_captured: self.frame_no,
            frames_rendered: self.frames_rendered,
            frames_dropped_busy_camera: self.frames_dropped,
            frames_dropped_fault: self.frames_dropped_fault,
            safety_violations: self.safety.safety_violations(),
            faults: self.fault_log.report(),
            score: Score {
                us: game.score_us,
                them: game.score_them,
            },
            game: MatchReport {
                match_clock_ms: game.match_clock_ms,
                free_balls: game.free_balls,
                phase: game.phase,
                team_ready: self.team_ready,
            },
            robots: std::mem::take(&mut self.robots),
        }
    }
}

/// Runs the world until shutdown.
pub fn run(ctx: &Context) -> Result<FieldSimReport, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    runtime::rt::apply(
        &ctx.name,
        runtime::rt::RtRequest::rt_loop(cfg, cfg.physics.cpu, RtLoop::Physics),
    );
    runtime::report::create_private_dir(&cfg.stack_dir())?;
    let world = World::new(world_config(cfg))?;
    let camera = Camera::new(CameraConfig {
        width: cfg.camera.width,
        height: cfg.camera.height,
        noise_sigma: cfg.camera.noise_sigma,
        lighting_gradient: cfg.camera.lighting_gradient,
        distortion_k1: cfg.camera.distortion_k1,
        seed: cfg.game.seed,
        geometry: cfg.geometry(),
        ..CameraConfig::default()
    })?;
    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    // The physics loop reports; the camera thread and every firmware thread record into the
    // same latency log and count their own wake-ups in the same progress report.
    let mut runner = stage::Runner::new(ctx, &ipc)?;
    let mut fault_rng = Rng::new(cfg.game.seed ^ FAULT_SEED);
    let firmware = spawn_firmware(cfg, runner.latency(), &mut fault_rng)?;
    for fw in firmware.iter().flatten() {
        fw.report_progress(runner.loop_counter().ok_or("too many loops to report")?);
    }
    let camera_progress = runner.loop_counter().ok_or("too many loops to report")?;
    let camera_drop_rng = fault_rng.fork();
    let camera_rec = runner.latency().recorder(&CAMERA_HOPS)?;

    // The camera thread owns its own node and ports. A capture travels with whether a fault
    // drops its frame.
    let (capture_tx, capture_rx) = channel::bounded::<(GroundTruth, bool)>(1);
    let prefix = cfg.stack.prefix.clone();
    let camera_name = format!("{}-camera", ctx.name);
    let camera_thread = std::thread::Builder::new()
        .name("camera".into())
        .spawn(move || {
            camera_loop(
                &prefix,
                &camera_name,
                camera,
                capture_rx,
                camera_rec,
                camera_progress,
            )
        })?;

    let step_ns = RtLoop::Physics.period_ns(cfg);
    let stale_age_ns = (cfg.control.max_command_age_ms * 1e6) as u64;
    let violation_age_ns =
        ((cfg.control.max_command_age_ms + cfg.srp.watchdog_ms as f64) * 1e6) as u64;
    let mut simulated = [false; MAX_TEAM_SIZE];
    for (id, fw) in firmware.iter().enumerate().take(MAX_TEAM_SIZE) {
        simulated[id] = fw.is_some();
    }
    let frame_period_ns = 1_000_000_000 / cfg.camera.rate_hz as u64;
    let physics = Physics {
        world,
        firmware,
        faults: Faults::new(simulated),
        link_faults: [LinkFaults::default(); MAX_TEAM_SIZE],
        fault_log: FaultLog::default(),
        fault_server: ipc.server::<FaultRequest, FaultResponse>(names::SIM_FAULTS)?,
        safety: SafetyMonitor::new(stale_age_ns, violation_age_ns, step_ns),
        camera_drop_rng,
        capture_tx: Some(capture_tx),
        camera_thread: Some(camera_thread),
        game_pub: ipc.publisher::<GameState>(names::GAME_STATE, Qos::STATE)?,
        telemetry_pub: ipc.publisher::<SimTelemetry>(names::SIM_TELEMETRY, Qos::STATE)?,
        control_sub: ipc.subscriber::<ControlStatus>(names::CONTROL_STATUS, Qos::STATE)?,
        team_size: cfg.game.team_size,
        step_ns,
        dt_s: step_ns as f32 * 1e-9,
        frame_period_ns,
        started_ns: monotonic_ns(),
        sim_elapsed_ns: 0,
        next_capture_sim_ns: frame_period_ns,
        frame_no: 0,
        frames_dropped: 0,
        frames_dropped_fault: 0,
        frames_rendered: 0,
        last_telemetry: 0,
        last_phase: u8::MAX,
        refs: [[0.0; 2]; MAX_TEAM_SIZE],
        command_frames: [0; MAX_TEAM_SIZE],
        commands: [0; MAX_TEAM_SIZE],
        telemetry: SimTelemetry::default(),
        team_ready: false,
        robots: Vec::with_capacity(MAX_TEAM_SIZE),
    };
    let spec = Spec {
        hops: &LOOP_HOPS,
        loop_hop: Some(H_LOOP),
        // The step is its tick, on the grid that keeps it clear of control's ticks and the
        // transmitters' slots (`RtLoop::phase_ns`).
        trigger: stage::Trigger {
            wake: Wake::Event {
                deadline_ns: u64::MAX,
            },
            tick: Some(RtLoop::Physics.tick(cfg)),
        },
        latched_by_estop: false,
        stamps: false,
    };
    runner.run(spec, NoInput, physics)
}

/// Fault requests served, by kind and outcome, for the exit report (fixed size).
#[derive(Debug, Default)]
struct FaultLog {
    /// Applied requests per [`FaultKind`] value.
    applied: [u64; 7],
    /// Refused requests per status (1..=3).
    refused: [u64; 4],
}

impl FaultLog {
    fn note(&mut self, req: &FaultRequest, st: u8) {
        if st == status::APPLIED {
            if let Some(n) = self.applied.get_mut(usize::from(req.kind)) {
                *n += 1;
            }
        } else if let Some(n) = self.refused.get_mut(usize::from(st)) {
            *n += 1;
        }
    }

    fn report(&self) -> FaultsServed {
        FaultsServed {
            applied: FaultKind::ALL
                .iter()
                .map(|k| (format!("{k:?}"), self.applied[*k as usize]))
                .collect(),
            refused_unknown_kind: self.refused[1],
            refused_no_such_robot: self.refused[2],
            refused_bad_parameter: self.refused[3],
        }
    }
}

fn camera_loop(
    prefix: &str,
    node_name: &str,
    mut camera: Camera,
    captures: channel::Receiver<(GroundTruth, bool)>,
    mut rec: Recorder,
    progress: LoopCounter,
) -> Result<u64, Box<dyn std::error::Error + Send + Sync>> {
    runtime::rt::helper_thread("camera");
    let ipc = Ipc::new(prefix, node_name).map_err(|e| e.to_string())?;
    let frames = ipc
        .frame_publisher(names::CAMERA_FRAME, shared_types::MAX_FRAME_BYTES)
        .map_err(|e| e.to_string())?;
    let truth_pub = ipc
        .publisher::<GroundTruth>(names::GROUND_TRUTH, Qos::STREAM)
        .map_err(|e| e.to_string())?;
    let len = camera.frame_bytes();
    let mut rendered = 0u64;
    loop {
        rec.tick(monotonic_ns());
        progress.beat();
        let wait = Duration::from_millis(runtime::config::CAMERA_WAIT_MS as u64);
        let (t, dropped) = match captures.recv_timeout(wait) {
            Ok(t) => t,
            Err(channel::RecvTimeoutError::Timeout) => {
                if runtime::signals::requested() {
                    break;
                }
                continue;
            }
            Err(channel::RecvTimeoutError::Disconnected) => break,
        };
        // Truth first, so the evaluator holds it before vision's detection of this frame.
        let _ = truth_pub.publish(t);
        if dropped {
            // A camera fault: the frame is never rendered; vision sees its number missing.
            continue;
        }
        let sent = frames.publish_with(len, |header, pixels| {
            *header = camera.frame_header(t.frame_no, t.capture_ns);
            if camera.render(&t, pixels).is_err() {
                header.frame_no = 0;
            }
            // Capture → rendered; the frame's publish_ns is stamped right after.
            rec.record(0, monotonic_ns().saturating_sub(t.capture_ns));
        });
        if sent.is_ok() {
            rendered += 1;
        }
    }
    rec.finish(monotonic_ns());
    Ok(rendered)
}
