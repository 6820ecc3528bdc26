//! strategy's process: detections in, team commands out. The helpers' formation and the
//! defender's position come from the policy of `[strategy]` ([`crate::deploy`]), consulted
//! after every frame as in the headless trainer.

use std::time::Duration;

use runtime::config::{Trigger, EXIT_BAD_CONFIG};
use runtime::ipc::{Ipc, Qos};
use runtime::latency::LatencyLog;
use runtime::looping::{LoopStats, Periodic};
use runtime::progress::Reporter;
use runtime::service::{Context, WarmUp};
use shared_types::hops;
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{ControlStatus, Detections, GameState, TeamCommand};

use crate::{Strategy, StrategyConfig};

/// What strategy records; the indices below name them.
static HOPS: [&str; 3] = [
    hops::VISION_TO_STRATEGY,
    hops::STRATEGY,
    hops::LOOP_STRATEGY_POLL,
];
const H_IN: usize = 0;
const H_PROCESS: usize = 1;
const H_POLL: usize = 2;

/// Runs strategy until shutdown.
pub fn run(ctx: &Context) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    let s = &cfg.strategy;
    runtime::rt::apply(&ctx.name, runtime::rt::RtRequest::from_config(cfg, s.cpu));
    let strategy_cfg = StrategyConfig {
        geometry: cfg.geometry(),
        team_size: cfg.game.team_size,
        max_speed_mm_s: cfg.control.max_speed_mm_s,
    };
    strategy_cfg.validate()?;
    // The policy is refused before any port exists, like a bad config.
    let mut policy = match crate::deploy::load(cfg) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {}: {e}", ctx.name);
            std::process::exit(EXIT_BAD_CONFIG);
        }
    };
    let mut strategy = Strategy::new(strategy_cfg);
    strategy.set_choice(policy.choice());
    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    let det_sub = ipc.subscriber::<Detections>(names::DETECTIONS, Qos::STREAM)?;
    let game_sub = ipc.subscriber::<GameState>(names::GAME_STATE, Qos::STATE)?;
    let control_sub = ipc.subscriber::<ControlStatus>(names::CONTROL_STATUS, Qos::STATE)?;
    let team_pub = ipc.publisher::<TeamCommand>(names::TEAM_COMMAND, Qos::STREAM)?;
    let deadline = Duration::from_nanos((s.deadline_ms * 1e6) as u64);
    let poll_ns = (s.poll_period_ms * 1e6) as u64;
    let mut progress = Reporter::new(&ipc, &ctx.name)?;
    let latency = LatencyLog::create(&ctx.out, &ctx.name)?;
    let mut rec = latency.recorder(&HOPS)?;
    let mut poll = Periodic::new(poll_ns);
    let started = monotonic_ns();
    let mut warm_up = WarmUp::new(ctx, started);
    let mut stats = LoopStats::default();
    let mut game = GameState::default();
    let mut in_play_mask = 0u8;
    let (mut decided, mut skipped, mut deadline_misses, mut port_errors) = (0u64, 0u64, 0u64, 0u64);
    let mut formation_frames = [0u64; 3];
    let mut defender_frames = [0u64; 3];
    let mut attacker_changes = 0u64;

    while !runtime::signals::requested() {
        match s.trigger {
            Trigger::Event => {
                if !det_sub.wait(deadline) {
                    deadline_misses += 1;
                }
            }
            Trigger::Poll => {
                let (_, late) = poll.wait();
                rec.record_corrected(H_POLL, late, poll_ns);
            }
        }
        stats.iterations += 1;
        let recv_ns = monotonic_ns();
        warm_up.tick(recv_ns);
        progress.beat(recv_ns);
        rec.tick(recv_ns);
        if let Ok(Some((g, _))) = game_sub.latest() {
            game = g;
        }
        if let Ok(Some((c, _))) = control_sub.latest() {
            in_play_mask = c.in_play_mask;
        }
        let (det, dropped) = match det_sub.latest() {
            Ok(Some(d)) => d,
            Ok(None) => continue,
            Err(_) => {
                port_errors += 1;
                continue;
            }
        };
        skipped += dropped as u64;
        rec.record(H_IN, recv_ns.saturating_sub(det.stamp.publish_ns));
        let mut cmd = strategy.decide(&det, &game, in_play_mask);
        if strategy.attacker_changed() {
            attacker_changes += 1;
        }
        // A new formation and defender position only when the attacker changed hands (the
        // policy's rule); they take effect from the next frame.
        let choice = policy.on_frame(&det, &game, strategy.last_assignment());
        strategy.set_choice(choice);
        formation_frames[(cmd.formation as usize).min(2)] += 1;
        defender_frames[(cmd.defender_position as usize).min(2)] += 1;
        cmd.stamp.recv_ns = recv_ns;
        cmd.stamp.publish_ns = monotonic_ns();
        rec.record(H_PROCESS, cmd.stamp.publish_ns - recv_ns);
        match team_pub.publish(cmd) {
            Ok(_) => decided += 1,
            Err(_) => port_errors += 1,
        }
    }
    runtime::alloc::end_steady();
    rec.finish(monotonic_ns());
    let latency = latency.close()?;
    let save = &s.save_policy;
    let saved = if save.as_os_str().is_empty() {
        Ok(Vec::new())
    } else {
        crate::deploy::save(&policy, save).map_err(|e| {
            eprintln!("error: {}: strategy.save_policy: {e}", ctx.name);
            e.to_string()
        })
    };
    Ok(serde_json::json!({
        "loop": stats,
        "latency": latency,
        "commands": decided,
        "detections_skipped": skipped,
        "deadline_misses": deadline_misses,
        "port_errors": port_errors,
        "attacker_changes": attacker_changes,
        "formation_frames": {
            "attack": formation_frames[0], "normal": formation_frames[1], "defense": formation_frames[2],
        },
        "defender_position_frames": {
            "left": defender_frames[0], "middle": defender_frames[1], "right": defender_frames[2],
        },
        "policy": crate::deploy::report(cfg, &policy, &saved),
    }))
}
