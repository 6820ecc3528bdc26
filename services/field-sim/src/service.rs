//! field-sim's process: the physics loop (main thread), one firmware thread per robot, and
//! the camera thread, which renders each captured world state straight into a loaned
//! shared-memory frame. The physics loop also serves the fault service
//! (`soccer/sim/faults`, [`crate::faults`]) and keeps the safety accounting
//! ([`crate::safety`]).

use std::time::Duration;

use crossbeam::channel;
use runtime::config::{LinkKind, OpponentKind as ConfigOpponent, StackConfig};
use runtime::ipc::{Ipc, Qos};
use runtime::latency::{LatencyLog, Recorder};
use runtime::looping::Periodic;
use runtime::progress::{LoopCounter, Reporter};
use runtime::service::{Context, WarmUp};
use shared_types::hops;
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{
    ControlStatus, FaultKind, FaultRequest, FaultResponse, GameState, GroundTruth, SimTelemetry,
    TruthCommand, MAX_TEAM_SIZE,
};

use crate::camera::{Camera, CameraConfig};
use crate::faults::{hit, status, Faults, LinkFaults};
use crate::firmware::{FirmwareConfig, FirmwareHandle};
use crate::opponents::OpponentKind;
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
    let opponent = match cfg.game.opponent {
        ConfigOpponent::Still => OpponentKind::Still,
        ConfigOpponent::Basic => OpponentKind::Basic,
        ConfigOpponent::RuleBased => OpponentKind::RuleBased,
    };
    let mut w = WorldConfig::new(cfg.game.team_size, opponent, cfg.game.seed);
    w.referee.pregame_timeout_s = cfg.game.pre_game_timeout_s as f32;
    w.referee.half_length_s = (cfg.game.half_minutes * 60.0) as f32;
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

/// Runs the world until shutdown.
pub fn run(ctx: &Context) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    runtime::rt::apply(
        &ctx.name,
        runtime::rt::RtRequest::from_config(cfg, cfg.physics.cpu),
    );
    runtime::report::create_private_dir(&cfg.stack_dir())?;
    let mut world = World::new(world_config(cfg))?;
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
    let latency = LatencyLog::create(&ctx.out, &ctx.name)?;
    let mut fault_rng = Rng::new(cfg.game.seed ^ FAULT_SEED);
    let mut firmware = spawn_firmware(cfg, &latency, &mut fault_rng)?;
    let mut camera_drop_rng = fault_rng.fork();
    let mut rec = latency.recorder(&LOOP_HOPS)?;
    let camera_rec = latency.recorder(&CAMERA_HOPS)?;

    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    let game_pub = ipc.publisher::<GameState>(names::GAME_STATE, Qos::STATE)?;
    let telemetry_pub = ipc.publisher::<SimTelemetry>(names::SIM_TELEMETRY, Qos::STATE)?;
    let control_sub = ipc.subscriber::<ControlStatus>(names::CONTROL_STATUS, Qos::STATE)?;
    let fault_server = ipc.server::<FaultRequest, FaultResponse>(names::SIM_FAULTS)?;
    // Liveness: the physics loop reports; the camera thread and every firmware thread count
    // their own wake-ups in the same report.
    let mut progress = Reporter::new(&ipc, &ctx.name)?;
    let camera_progress = progress.counter().ok_or("too many loops to report")?;
    for fw in firmware.iter().flatten() {
        fw.report_progress(progress.counter().ok_or("too many loops to report")?);
    }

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

    let team_size = cfg.game.team_size;
    let step_ns = 1_000_000_000 / cfg.physics.rate_hz as u64;
    let dt_s = step_ns as f32 * 1e-9;
    let frame_period_ns = 1_000_000_000 / cfg.camera.rate_hz as u64;
    let stale_age_ns = (cfg.control.max_command_age_ms * 1e6) as u64;
    let violation_age_ns =
        ((cfg.control.max_command_age_ms + cfg.srp.watchdog_ms as f64) * 1e6) as u64;

    let mut safety = SafetyMonitor::new(stale_age_ns, violation_age_ns, step_ns);
    let mut simulated = [false; MAX_TEAM_SIZE];
    for (id, fw) in firmware.iter().enumerate().take(MAX_TEAM_SIZE) {
        simulated[id] = fw.is_some();
    }
    let mut faults = Faults::new(simulated);
    let mut link_faults = [LinkFaults::default(); MAX_TEAM_SIZE];
    let mut fault_log = FaultLog::default();
    let mut periodic = Periodic::new(step_ns);
    let started = monotonic_ns();
    let mut warm_up = WarmUp::new(ctx, started);
    let mut sim_elapsed_ns = 0u64;
    let mut next_capture_sim_ns = frame_period_ns;
    let mut frame_no = 0u64;
    let mut frames_dropped = 0u64;
    let mut frames_dropped_fault = 0u64;
    let mut last_telemetry = 0u64;
    let mut last_phase = u8::MAX;
    let mut refs = [[0.0f32; 2]; MAX_TEAM_SIZE];
    let mut command_frames = [0u32; MAX_TEAM_SIZE];
    // Each robot's command in force as its firmware received it (`GroundTruth::command`).
    let mut commands = [0u8; MAX_TEAM_SIZE];
    let mut telemetry = SimTelemetry::default();
    let mut team_ready = false;

    while !runtime::signals::requested() {
        let (_, lateness) = periodic.wait();
        rec.record_corrected(H_LOOP, lateness, step_ns);
        let now = monotonic_ns();
        warm_up.tick(now);
        progress.beat(now);
        rec.tick(now);
        // Fault requests take effect now, before this wake-up's steps.
        for _ in 0..MAX_FAULT_REQUESTS_PER_WAKE {
            let Ok(Some(active)) = fault_server.next_request() else {
                break;
            };
            let req = active.request();
            let t = monotonic_ns();
            let st = faults.apply(&req, t);
            fault_log.note(&req, st);
            let _ = active.respond(FaultResponse {
                id: req.id,
                applied_ns: if st == status::APPLIED { t } else { 0 },
                status: st,
                _reserved: [0; 7],
            });
        }
        for (id, fw) in firmware.iter().enumerate().take(team_size) {
            let Some(fw) = fw else { continue };
            if faults.take_power_cycle(id) {
                fw.power_cycle();
            }
            let lf = faults.link(id, now);
            if lf != link_faults[id] {
                link_faults[id] = lf;
                fw.set_link_faults(lf);
            }
        }
        if !team_ready {
            if let Ok(Some((s, _))) = control_sub.latest() {
                if s.ready == 1 {
                    team_ready = true;
                    world.set_team_ready(true);
                }
            }
        }
        // Keep simulated time with wall time, a bounded number of steps per wake-up.
        let wall_elapsed = now - started;
        let mut steps = 0;
        while sim_elapsed_ns + step_ns <= wall_elapsed && steps < MAX_CATCH_UP_STEPS {
            steps += 1;
            sim_elapsed_ns += step_ns;
            for (id, fw) in firmware.iter().enumerate().take(team_size) {
                let Some(fw) = fw else { continue };
                let w = fw.wheel_ref(now);
                refs[id] = [f32::from(w.left_mm_s), f32::from(w.right_mm_s)];
                if w.frame_no != 0 && w.frame_no != command_frames[id] {
                    // The first acceptance of a command computed from this frame.
                    if let Some(captured) = safety.capture_ns(w.frame_no) {
                        rec.record(H_CAPTURE_TO_ROBOT, w.accepted_ns.saturating_sub(captured));
                    }
                }
                command_frames[id] = w.frame_no;
                commands[id] = TruthCommand {
                    in_force: w.in_force,
                    stop: w.stop,
                    mode: w.mode,
                }
                .to_u8();
                safety.observe(id, &w, now);
            }
            safety.end_step();
            world.step(dt_s, &refs);
            if sim_elapsed_ns >= next_capture_sim_ns {
                next_capture_sim_ns += frame_period_ns;
                frame_no += 1;
                let mut truth = world.truth();
                truth.frame_no = frame_no;
                truth.capture_ns = now;
                for (robot, frame) in truth.ours.iter_mut().zip(command_frames).take(team_size) {
                    robot.command_frame_no = frame;
                }
                for (byte, command) in truth.command.iter_mut().zip(commands).take(team_size) {
                    *byte = command;
                }
                safety.record_capture(frame_no as u32, now);
                let drop_per_mille = faults.camera_drop_per_mille(now);
                let dropped = drop_per_mille > 0 && hit(drop_per_mille, camera_drop_rng.next_u64());
                if dropped {
                    // Not rendered either way; the camera thread still publishes the truth.
                    frames_dropped_fault += 1;
                    let _ = capture_tx.try_send((truth, true));
                } else if capture_tx.try_send((truth, false)).is_err() {
                    frames_dropped += 1;
                }
            }
        }
        if sim_elapsed_ns + 10 * step_ns < wall_elapsed {
            // Too far behind to catch up: let simulated time slip rather than burst.
            sim_elapsed_ns = wall_elapsed - step_ns;
        }
        let game = world.game_state();
        if game.phase != last_phase || now - last_telemetry >= TELEMETRY_PERIOD_NS {
            last_phase = game.phase;
            let _ = game_pub.publish(GameState { t_ns: now, ..game });
        }
        if now - last_telemetry >= TELEMETRY_PERIOD_NS {
            last_telemetry = now;
            let stats = periodic.stats();
            telemetry.t_ns = now;
            telemetry.physics_steps = sim_elapsed_ns / step_ns;
            telemetry.physics_overruns = stats.overruns;
            telemetry.frames_rendered = frame_no - frames_dropped - frames_dropped_fault;
            telemetry.safety_violations = safety.safety_violations();
            telemetry.stale_drive_max_us = safety.take_stale_drive_max_us();
            telemetry.frames_dropped = frames_dropped_fault;
            for (id, fw) in firmware.iter().enumerate().take(team_size) {
                if let Some(fw) = fw {
                    telemetry.firmware[id] = fw.counters();
                }
            }
            let _ = telemetry_pub.publish(telemetry);
        }
    }

    runtime::alloc::end_steady();
    rec.finish(monotonic_ns());
    drop(capture_tx);
    let rendered = camera_thread
        .join()
        .map_err(|_| "camera thread panicked")?
        .map_err(|e| e.to_string())?;
    let game = world.game_state();
    let mut robots = Vec::new();
    for (id, fw) in firmware.iter_mut().enumerate() {
        if let Some(fw) = fw {
            let c = fw.counters();
            let f = fw.fault_effects();
            robots.push(serde_json::json!({
                "id": id,
                "accepted": c.accepted,
                "rejected_corrupt": c.rejected_corrupt,
                "rejected_foreign": c.rejected_foreign,
                "rejected_stale": c.rejected_stale,
                "garbage_bytes": c.garbage_bytes,
                "watchdog_stops": c.watchdog_stops,
                "ttl_stops": c.ttl_stops,
                "sessions": c.sessions,
                "last_frame_no": c.last_frame_no,
                "fault_bytes_corrupted": f.bytes_corrupted,
                "fault_connections_dropped": f.connections_dropped,
                "fault_link_downs": f.link_downs,
            }));
            let _ = fw.shutdown();
        }
    }
    drop(firmware);
    let latency = latency.close()?;
    Ok(serde_json::json!({
        "loop": periodic.stats(),
        "latency": latency,
        "physics_steps": sim_elapsed_ns / step_ns,
        "frames_captured": frame_no,
        "frames_rendered": rendered,
        "frames_dropped_busy_camera": frames_dropped,
        "frames_dropped_fault": frames_dropped_fault,
        "safety_violations": safety.safety_violations(),
        "faults": fault_log.json(),
        "score": { "us": game.score_us, "them": game.score_them },
        "game": {
            "match_clock_ms": game.match_clock_ms,
            "free_balls": game.free_balls,
            "phase": game.phase,
            "team_ready": team_ready,
        },
        "robots": robots,
    }))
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

    fn json(&self) -> serde_json::Value {
        let kinds = [
            FaultKind::Clear,
            FaultKind::LinkDrop,
            FaultKind::LinkFlap,
            FaultKind::LinkCorrupt,
            FaultKind::LinkLatency,
            FaultKind::CameraDrop,
            FaultKind::PowerCycle,
        ];
        let applied: serde_json::Map<String, serde_json::Value> = kinds
            .iter()
            .map(|k| (format!("{k:?}"), self.applied[*k as usize].into()))
            .collect();
        serde_json::json!({
            "applied": applied,
            "refused_unknown_kind": self.refused[1],
            "refused_no_such_robot": self.refused[2],
            "refused_bad_parameter": self.refused[3],
        })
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
