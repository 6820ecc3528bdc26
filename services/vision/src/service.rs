//! vision's process: camera frames in (zero-copy, processed in place in shared memory),
//! detections out.

use std::time::Duration;

use runtime::config::Trigger;
use runtime::ipc::{Ipc, Qos};
use runtime::looping::{sleep_until, LoopStats};
use runtime::service::{Context, WarmUp};
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::Detections;

use crate::{Vision, VisionConfig};

/// Runs vision until shutdown.
pub fn run(ctx: &Context) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    let v = &cfg.vision;
    runtime::rt::apply(
        &ctx.name,
        runtime::rt::RtRequest {
            cpu: v.cpu,
            timer_slack_ns: Some(cfg.stack.timer_slack_ns),
        },
    );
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
            Trigger::Poll => sleep_until(monotonic_ns() + poll_ns),
        }
        stats.iterations += 1;
        let recv_ns = monotonic_ns();
        warm_up.tick(recv_ns);
        let (sample, dropped) = match frames.latest() {
            Ok(Some(s)) => s,
            Ok(None) => continue,
            Err(_) => {
                port_errors += 1;
                continue;
            }
        };
        skipped += dropped as u64;
        let mut det = vision.process(sample.user_header(), sample.payload());
        drop(sample);
        det.stamp.recv_ns = recv_ns;
        det.stamp.publish_ns = monotonic_ns();
        match det_pub.publish(det) {
            Ok(_) => processed += 1,
            Err(_) => port_errors += 1,
        }
        if calibrated_at_frame == 0 && det.calibrated == 1 {
            calibrated_at_frame = det.stamp.frame_no;
        }
    }
    runtime::alloc::end_steady();
    let s = vision.stats();
    Ok(serde_json::json!({
        "loop": stats,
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
