//! field-sim's process: the physics loop (main thread), one firmware thread per robot, and
//! the camera thread, which renders each captured world state straight into a loaned
//! shared-memory frame.

use std::time::Duration;

use crossbeam::channel;
use runtime::config::{LinkKind, OpponentKind as ConfigOpponent, StackConfig};
use runtime::ipc::{Ipc, Qos};
use runtime::latency::{LatencyLog, Recorder};
use runtime::looping::Periodic;
use runtime::service::{Context, WarmUp};
use shared_types::hops;
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{ControlStatus, GameState, GroundTruth, SimTelemetry, MAX_TEAM_SIZE};

use crate::camera::{Camera, CameraConfig};
use crate::firmware::{FirmwareConfig, FirmwareHandle};
use crate::opponents::OpponentKind;
use crate::world::{World, WorldConfig};

/// Capture times of recent frames, by frame number, for the safety accounting.
const CAPTURE_RING: usize = 1024;
/// At most this many physics steps per wake-up when catching up after a late wake.
const MAX_CATCH_UP_STEPS: u32 = 10;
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
    let mut firmware = spawn_firmware(cfg, &latency)?;
    let mut rec = latency.recorder(&LOOP_HOPS)?;
    let camera_rec = latency.recorder(&CAMERA_HOPS)?;

    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    let game_pub = ipc.publisher::<GameState>(names::GAME_STATE, Qos::STATE)?;
    let telemetry_pub = ipc.publisher::<SimTelemetry>(names::SIM_TELEMETRY, Qos::STATE)?;
    let control_sub = ipc.subscriber::<ControlStatus>(names::CONTROL_STATUS, Qos::STATE)?;

    // The camera thread owns its own node and ports.
    let (capture_tx, capture_rx) = channel::bounded::<GroundTruth>(1);
    let prefix = cfg.stack.prefix.clone();
    let camera_name = format!("{}-camera", ctx.name);
    let camera_thread = std::thread::Builder::new()
        .name("camera".into())
        .spawn(move || camera_loop(&prefix, &camera_name, camera, capture_rx, camera_rec))?;

    let team_size = cfg.game.team_size;
    let step_ns = 1_000_000_000 / cfg.physics.rate_hz as u64;
    let dt_s = step_ns as f32 * 1e-9;
    let frame_period_ns = 1_000_000_000 / cfg.camera.rate_hz as u64;
    let violation_age_ns =
        ((cfg.control.max_command_age_ms + cfg.srp.watchdog_ms as f64) * 1e6) as u64;

    let mut captures = vec![(0u32, 0u64); CAPTURE_RING].into_boxed_slice();
    let mut periodic = Periodic::new(step_ns);
    let started = monotonic_ns();
    let mut warm_up = WarmUp::new(ctx, started);
    let mut sim_elapsed_ns = 0u64;
    let mut next_capture_sim_ns = frame_period_ns;
    let mut frame_no = 0u64;
    let mut frames_dropped = 0u64;
    let mut safety_violations = 0u64;
    let mut last_telemetry = 0u64;
    let mut last_phase = u8::MAX;
    let mut refs = [[0.0f32; 2]; MAX_TEAM_SIZE];
    let mut command_frames = [0u32; MAX_TEAM_SIZE];
    let mut telemetry = SimTelemetry::default();
    let mut team_ready = false;

    while !runtime::signals::requested() {
        let (_, lateness) = periodic.wait();
        rec.record_corrected(H_LOOP, lateness, step_ns);
        let now = monotonic_ns();
        warm_up.tick(now);
        rec.tick(now);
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
            let mut violating = false;
            for (id, fw) in firmware.iter().enumerate().take(team_size) {
                let Some(fw) = fw else { continue };
                let w = fw.wheel_ref(now);
                refs[id] = [f32::from(w.left_mm_s), f32::from(w.right_mm_s)];
                if w.frame_no != 0 && w.frame_no != command_frames[id] {
                    // The first acceptance of a command computed from this frame.
                    let (ring_frame, captured) = captures[w.frame_no as usize % CAPTURE_RING];
                    if ring_frame == w.frame_no {
                        rec.record(H_CAPTURE_TO_ROBOT, w.accepted_ns.saturating_sub(captured));
                    }
                }
                command_frames[id] = w.frame_no;
                if w.left_mm_s != 0 || w.right_mm_s != 0 {
                    // A frame no longer in the ring is older than 17 s: a violation.
                    let (ring_frame, captured) = captures[w.frame_no as usize % CAPTURE_RING];
                    if w.frame_no == 0
                        || ring_frame != w.frame_no
                        || now.saturating_sub(captured) > violation_age_ns
                    {
                        violating = true;
                    }
                }
            }
            if violating {
                safety_violations += 1;
            }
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
                captures[frame_no as usize % CAPTURE_RING] = (frame_no as u32, now);
                if capture_tx.try_send(truth).is_err() {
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
            telemetry.frames_rendered = frame_no - frames_dropped;
            telemetry.safety_violations = safety_violations;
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
        "safety_violations": safety_violations,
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

fn camera_loop(
    prefix: &str,
    node_name: &str,
    mut camera: Camera,
    captures: channel::Receiver<GroundTruth>,
    mut rec: Recorder,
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
        let t = match captures.recv_timeout(Duration::from_millis(100)) {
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
