//! control's process: the IPC around [`crate::Control`].

use std::time::Duration;

use runtime::config::Trigger;
use runtime::ipc::{Ipc, Qos};
use runtime::latency::LatencyLog;
use runtime::looping::{sleep_until, LoopStats};
use runtime::prefix::Latch;
use runtime::progress::Reporter;
use runtime::service::{Context, WarmUp};
use shared_types::hops;
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{
    ControlStatus, EStop, GameState, LinkStatus, RobotCommand, TeamCommand, MAX_TEAM_SIZE,
};

use crate::{Control, ControlConfig, Inputs};

/// What control records; the indices below name them.
static HOPS: [&str; 3] = [hops::STRATEGY_TO_CONTROL, hops::CONTROL, hops::LOOP_CONTROL];
const H_STRATEGY_TO_CONTROL: usize = 0;
const H_CONTROL: usize = 1;
const H_LOOP: usize = 2;

fn ms_ns(ms: f64) -> u64 {
    (ms * 1e6) as u64
}

/// Runs control until shutdown.
pub fn run(ctx: &Context) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    let c = &cfg.control;
    runtime::rt::apply(&ctx.name, runtime::rt::RtRequest::from_config(cfg, c.cpu));
    let team_size = cfg.game.team_size;
    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    let team_sub = ipc.subscriber::<TeamCommand>(names::TEAM_COMMAND, Qos::STREAM)?;
    let game_sub = ipc.subscriber::<GameState>(names::GAME_STATE, Qos::STATE)?;
    let mut link_subs = Vec::with_capacity(team_size);
    let mut cmd_pubs = Vec::with_capacity(team_size);
    for id in 0..team_size as u8 {
        link_subs.push(ipc.subscriber::<LinkStatus>(&names::link_status(id), Qos::STATE)?);
        cmd_pubs.push(ipc.publisher::<RobotCommand>(&names::robot_command(id), Qos::STATE)?);
    }
    let status_pub = ipc.publisher::<ControlStatus>(names::CONTROL_STATUS, Qos::STATE)?;
    let estop_sub = ipc.subscriber::<EStop>(names::ESTOP, Qos::many_senders(c.estop_senders))?;
    let mut estops = 0u64;
    let mut progress = Reporter::new(&ipc, &ctx.name)?;

    let latency = LatencyLog::create(&ctx.out, &ctx.name)?;
    let mut rec = latency.recorder(&HOPS)?;
    let started = monotonic_ns();
    let mut warm_up = WarmUp::new(ctx, started);
    let mut control = Control::new(
        ControlConfig {
            team_size,
            max_command_age_ns: ms_ns(c.max_command_age_ms),
            stale_after_ns: ms_ns(c.stale_after_ms),
            handback_commands: c.handback_commands,
            link_wait_timeout_ns: ms_ns(c.link_wait_timeout_ms),
            max_speed_mm_s: c.max_speed_mm_s,
            max_accel_mm_s2: c.max_accel_mm_s2,
        },
        started,
    );
    // The latch is checked before the first command: a stop latched before this process
    // started (or before the stack did) holds.
    let latch = Latch::new(&cfg.stack.prefix, &ctx.name);
    // Whether the latch file exists for the stop in force (a write can fail; then the stop
    // holds in memory and the write is retried, and only a file that existed and is gone
    // releases it).
    let mut latch_on_disk = latch.is_set();
    let (mut latch_errors, mut releases) = (0u64, 0u64);
    if latch_on_disk {
        control.estop();
        eprintln!(
            "control: the emergency stop is latched ({}); every robot stays stopped until `soccer estop --release`",
            latch.path().display()
        );
    }
    let tick_ns = ms_ns(c.tick_ms);
    let poll_ns = ms_ns(c.poll_period_ms);
    let mut next_tick = started + tick_ns;
    let mut inputs = Inputs::default();
    let mut stats = LoopStats::default();
    let (mut commands_in, mut commands_out, mut port_errors) = (0u64, 0u64, 0u64);
    let mut modes = [0u64; 5];

    while !runtime::signals::requested() {
        match c.trigger {
            Trigger::Event => {
                let wait = next_tick.saturating_sub(monotonic_ns());
                if wait > 0 {
                    team_sub.wait(Duration::from_nanos(wait));
                }
            }
            Trigger::Poll => sleep_until(monotonic_ns() + poll_ns),
        }
        let now = monotonic_ns();
        warm_up.tick(now);
        progress.beat(now);
        rec.tick(now);
        stats.iterations += 1;
        inputs.team = match team_sub.latest() {
            Ok(Some((t, _))) => {
                commands_in += 1;
                rec.record(
                    H_STRATEGY_TO_CONTROL,
                    now.saturating_sub(t.stamp.publish_ns),
                );
                Some(t)
            }
            Ok(None) => None,
            Err(_) => {
                port_errors += 1;
                None
            }
        };
        if let Ok(Some((g, _))) = game_sub.latest() {
            inputs.game = Some(g);
        }
        for (id, sub) in link_subs.iter().enumerate() {
            if let Ok(Some((l, _))) = sub.latest() {
                inputs.links[id] = Some(l);
            }
        }
        let mut estop_now = false;
        while let Ok(Some(e)) = estop_sub.next() {
            if estops == 0 {
                eprintln!("control: emergency stop requested by pid {}", e.pid);
            }
            estops += 1;
            estop_now = true;
            control.estop();
        }
        let tick_due = now >= next_tick;
        if tick_due {
            // The latch is the truth, whoever wrote or removed it.
            if latch.is_set() {
                latch_on_disk = true;
                if !control.latched() {
                    control.estop();
                    estop_now = true;
                }
            } else if control.latched() && latch_on_disk {
                control.release();
                latch_on_disk = false;
                releases += 1;
                eprintln!("control: the emergency stop was released");
            }
        }
        if inputs.team.is_none() && !tick_due && !estop_now {
            continue;
        }
        let out = control.step(now, &inputs);
        let publish_ns = monotonic_ns();
        if inputs.team.is_some() {
            rec.record(H_CONTROL, publish_ns - now);
        }
        for (id, cmd) in out
            .commands
            .iter()
            .enumerate()
            .take(MAX_TEAM_SIZE.min(team_size))
        {
            if let Some(mut cmd) = *cmd {
                cmd.stamp.publish_ns = publish_ns;
                match cmd_pubs[id].publish(cmd) {
                    Ok(_) => commands_out += 1,
                    Err(_) => port_errors += 1,
                }
            }
        }
        if control.latched() && !latch_on_disk {
            // After the robots got their stops: the stop holds across restarts from here.
            match latch.set() {
                Ok(()) => latch_on_disk = true,
                Err(_) => latch_errors += 1,
            }
        }
        if tick_due {
            let late = now - next_tick;
            rec.record_corrected(H_LOOP, late, tick_ns);
            stats.max_lateness_ns = stats.max_lateness_ns.max(late);
            if late >= tick_ns {
                stats.overruns += 1;
                stats.skipped_ticks += late / tick_ns;
            }
            next_tick += (late / tick_ns + 1) * tick_ns;
            modes[(out.status.mode as usize).min(4)] += 1;
            if status_pub.publish(out.status).is_err() {
                port_errors += 1;
            }
        }
    }
    runtime::alloc::end_steady();
    rec.finish(monotonic_ns());
    let latency = latency.close()?;
    Ok(serde_json::json!({
        "loop": stats,
        "latency": latency,
        "commands_in": commands_in,
        "commands_out": commands_out,
        "port_errors": port_errors,
        "estop_requests": estops,
        "estop_releases": releases,
        "estop_latch_write_errors": latch_errors,
        "ticks_by_mode": {
            "connecting": modes[0], "strategy": modes[1], "safe": modes[2],
            "stopped": modes[3], "estop": modes[4],
        },
    }))
}
