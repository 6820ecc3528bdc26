//! vision's process: camera frames in (zero-copy, processed in place in shared memory),
//! detections out.

use std::time::Duration;

use runtime::config::Trigger;
use runtime::ipc::{Ipc, Qos};
use runtime::latency::LatencyLog;
use runtime::looping::{LoopStats, Periodic};
use runtime::progress::Reporter;
use runtime::service::{Context, WarmUp};
use shared_types::hops;
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::Detections;

use crate::{Vision, VisionConfig};

/// What vision records; the indices below name them.
static HOPS: [&str; 3] = [hops::CAMERA_TO_VISION, hops::VISION, hops::LOOP_VISION_POLL];
const H_IN: usize = 0;
const H_PROCESS: usize = 1;
const H_POLL: usize = 2;

/// Runs vision until shutdown.
pub fn run(ctx: &Context) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    let v = &cfg.vision;
    runtime::rt::apply(&ctx.name, runtime::rt::RtRequest::from_config(cfg, v.cpu));
    let mut vision = Vision::new(VisionConfig::new(
        cfg.camera.width,
        cfg.camera.height,
        cfg.geometry(),
        cfg.game.team_size,
    ))?;
    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    let frames = ipc.frame_subscriber(names::CAMERA_FRAME)?;
    let det_pub = ipc.publisher::<Detections>(names::DETECTIONS, Qos::STREAM)?;
    let deadline = Duration::from_nanos((v.deadline_ms * 1e6) as u64);
    let poll_ns = (v.poll_period_ms * 1e6) as u64;
    let mut progress = Reporter::new(&ipc, &ctx.name)?;
    let latency = LatencyLog::create(&ctx.out, &ctx.name)?;
    let mut rec = latency.recorder(&HOPS)?;
    let mut poll = Periodic::new(poll_ns);
    let started = monotonic_ns();
    let mut warm_up = WarmUp::new(ctx, started);
    let mut stats = LoopStats::default();
    let (mut processed, mut skipped, mut deadline_misses, mut port_errors) =
        (0u64, 0u64, 0u64, 0u64);
    let mut calibrated_at_frame = 0u64;

    while !runtime::signals::requested() {
        match v.trigger {
            Trigger::Event => {
                if !frames.wait(deadline) {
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
        let (sample, dropped) = match frames.latest() {
            Ok(Some(s)) => s,
            Ok(None) => continue,
            Err(_) => {
                port_errors += 1;
                continue;
            }
        };
        skipped += dropped as u64;
        rec.record(
            H_IN,
            recv_ns.saturating_sub(sample.user_header().publish_ns),
        );
        let mut det = vision.process(sample.user_header(), sample.payload());
        drop(sample);
        det.stamp.recv_ns = recv_ns;
        det.stamp.publish_ns = monotonic_ns();
        rec.record(H_PROCESS, det.stamp.publish_ns - recv_ns);
        match det_pub.publish(det) {
            Ok(_) => processed += 1,
            Err(_) => port_errors += 1,
        }
        if calibrated_at_frame == 0 && det.calibrated == 1 {
            calibrated_at_frame = det.stamp.frame_no;
        }
    }
    runtime::alloc::end_steady();
    rec.finish(monotonic_ns());
    let latency = latency.close()?;
    let s = vision.stats();
    Ok(serde_json::json!({
        "loop": stats,
        "latency": latency,
        "frames_processed": processed,
        "frames_skipped": skipped,
        "deadline_misses": deadline_misses,
        "port_errors": port_errors,
        "calibrated": vision.is_calibrated(),
        "calibrated_at_frame": calibrated_at_frame,
        "rejected_frames": s.rejected_frames,
        "cluttered_frames": s.cluttered_frames,
        "calibration_frames": s.calibration_frames,
    }))
}
