//! vision's process: camera frames in (zero-copy, processed in place in shared memory),
//! detections out, on the stage driver ([`runtime::stage`]).

use runtime::ipc::{FrameSample, Ipc, Qos};
use runtime::service::Context;
use runtime::stage::{self, Cx, DriverCounts, Sink, Spec, Stage, Wake};
use shared_types::hops;
use shared_types::reports::VisionReport;
use shared_types::services as names;
use shared_types::Detections;

use crate::{Vision, VisionConfig};

/// What vision records; the indices below name them.
static HOPS: [&str; 3] = [hops::CAMERA_TO_VISION, hops::VISION, hops::LOOP_VISION_POLL];
const H_IN: usize = 0;
const H_PROCESS: usize = 1;
const H_POLL: usize = 2;

/// The vision stage: one detection message per processed camera frame.
struct VisionStage {
    vision: Vision,
    out: Box<dyn Sink<Detections>>,
    processed: u64,
    skipped: u64,
    calibrated_at_frame: u64,
}

impl Stage for VisionStage {
    type In = FrameSample;
    type Report = VisionReport;

    fn on_input(&mut self, cx: &mut Cx, sample: FrameSample, skipped: u32) {
        let recv_ns = cx.now_ns();
        self.skipped += u64::from(skipped);
        cx.record(
            H_IN,
            recv_ns.saturating_sub(sample.user_header().publish_ns),
        );
        let mut det = self.vision.process(sample.user_header(), sample.payload());
        drop(sample);
        det.stamp.recv_ns = recv_ns;
        det.stamp.publish_ns = cx.clock_ns();
        cx.record(H_PROCESS, det.stamp.publish_ns - recv_ns);
        if cx.count(self.out.send(det)).is_some() {
            self.processed += 1;
        }
        if self.calibrated_at_frame == 0 && det.calibrated == 1 {
            self.calibrated_at_frame = det.stamp.frame_no;
        }
    }

    fn report(&mut self, counts: &DriverCounts) -> VisionReport {
        let s = self.vision.stats();
        VisionReport {
            counts: counts.stage,
            frames_processed: self.processed,
            frames_skipped: self.skipped,
            deadline_misses: counts.deadline_misses,
            calibrated: self.vision.is_calibrated(),
            calibrated_at_frame: self.calibrated_at_frame,
            rejected_frames: s.rejected_frames,
            cluttered_frames: s.cluttered_frames,
            calibration_frames: s.calibration_frames,
            full_searches: Some(s.full_searches),
            roi_frames: Some(s.roi_frames),
            roi_misses: Some(s.roi_misses),
            coarse_searches: Some(s.coarse_searches),
            scan_hits: Some(s.scan_hits),
        }
    }
}

/// Runs vision until shutdown.
pub fn run(ctx: &Context) -> Result<VisionReport, Box<dyn std::error::Error>> {
    let cfg = &ctx.config;
    let v = &cfg.vision;
    runtime::rt::apply(&ctx.name, runtime::rt::RtRequest::normal_loop(cfg, v.cpu));
    let vision = Vision::new(VisionConfig::new(
        cfg.camera.width,
        cfg.camera.height,
        cfg.geometry(),
        cfg.game.team_size,
    ))?;
    let ipc = Ipc::new(&cfg.stack.prefix, &ctx.name)?;
    let frames = ipc.frame_subscriber(names::CAMERA_FRAME)?;
    let stage = VisionStage {
        vision,
        out: Box::new(ipc.publisher::<Detections>(names::DETECTIONS, Qos::STREAM)?),
        processed: 0,
        skipped: 0,
        calibrated_at_frame: 0,
    };
    let spec = Spec {
        hops: &HOPS,
        loop_hop: Some(H_POLL),
        trigger: stage::Trigger {
            wake: Wake::from_config(v.trigger, v.poll_period_ms, v.deadline_ms),
            tick: None,
        },
        latched_by_estop: false,
        stamps: false,
    };
    stage::run(ctx, &ipc, spec, frames, stage)
}
