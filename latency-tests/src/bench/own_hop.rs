//! This project's hop: `runtime::ipc` exactly as the services use it. The 64-byte message
//! goes through [`Publisher::publish`] (a value, copied into a loaned sample, sent, the
//! subscribers' listeners notified) and [`Subscriber::wait`] / [`Subscriber::next`]; the
//! frame through [`FramePublisher::publish_with`] (written in place into the loaned slice)
//! and [`FrameSubscriber::wait`] / [`FrameSubscriber::latest`], read in place.

use std::time::Duration;

use anyhow::{anyhow, Result};
use runtime::ipc::{FramePublisher, Ipc, Publisher, Qos};
use shared_types::{CAMERA_HEIGHT_PX, CAMERA_WIDTH_PX, PIXEL_FORMAT_RGB8};

use super::control::Reporter;
use super::message::{self, Message64};
use super::{
    drive, handle, ConsumerArgs, Context, Outcome, Plan, Producer, Transport, SETUP_TIMEOUT,
    SMALL_BYTES,
};

struct SmallProducer {
    port: Publisher<Message64>,
    msg: Message64,
}

impl Producer for SmallProducer {
    fn send(&mut self, seq: u64) -> Result<()> {
        message::prepare_and_stamp(&mut self.msg.bytes, seq);
        self.port
            .publish(self.msg)
            .map_err(|e| anyhow!("own hop: publish: {e}"))?;
        Ok(())
    }
}

struct FrameProducer {
    port: FramePublisher,
    len: usize,
}

impl Producer for FrameProducer {
    fn send(&mut self, seq: u64) -> Result<()> {
        self.port
            .publish_with(self.len, |header, pixels| {
                message::prepare(pixels, seq);
                header.frame_no = seq;
                header.width = CAMERA_WIDTH_PX;
                header.height = CAMERA_HEIGHT_PX;
                header.stride_bytes = CAMERA_WIDTH_PX * 3;
                header.format = PIXEL_FORMAT_RGB8;
                // The frame is ready: the runtime stamps `publish_ns` right after this.
                message::stamp(pixels);
                header.capture_ns = shared_types::time::monotonic_ns();
            })
            .map_err(|e| anyhow!("own hop: publish_with: {e}"))?;
        Ok(())
    }
}

/// Measures the own hop at `payload` bytes.
pub fn measure(ctx: &Context, payload: usize, plan: &Plan) -> Result<Outcome> {
    let name = Context::service_name(Transport::OwnHop, payload);
    let ipc = Ipc::new(&ctx.prefix, "bench-producer")?;
    let mut producer: Box<dyn Producer> = if payload == SMALL_BYTES {
        Box::new(SmallProducer {
            port: ipc.publisher::<Message64>(&name, Qos::STREAM)?,
            msg: Message64::default(),
        })
    } else {
        Box::new(FrameProducer {
            port: ipc.frame_publisher(&name, payload)?,
            len: payload,
        })
    };
    let mut consumer = ctx.spawn_consumer(Transport::OwnHop, payload, "")?;
    consumer.ready(SETUP_TIMEOUT)?;
    let measured = drive(producer.as_mut(), &mut consumer, plan)?;
    consumer.finish(SETUP_TIMEOUT)?;
    let note = if payload == SMALL_BYTES {
        "64 B: Publisher<Message64>::publish (Qos::STREAM), Subscriber::wait then next"
    } else {
        "frame: FramePublisher::publish_with (written in place, FrameHeader filled), \
         FrameSubscriber::wait then latest, read in place"
    };
    Ok(Outcome::Measured(measured, vec![note.to_string()]))
}

/// How long a subscriber sleeps before it looks again.
const WAIT: Duration = Duration::from_secs(1);

/// Runs the consumer of the own hop.
pub fn consume(args: &ConsumerArgs, reporter: &Reporter) -> Result<()> {
    let name = Context::service_name(Transport::OwnHop, args.payload);
    let ipc = Ipc::new(&args.prefix, "bench-consumer")?;
    if args.payload == SMALL_BYTES {
        let sub = ipc.subscriber::<Message64>(&name, Qos::STREAM)?;
        reporter.ready("")?;
        loop {
            match sub.next().map_err(|e| anyhow!("own hop: next: {e}"))? {
                Some(msg) => {
                    if !handle(reporter, &msg.bytes)? {
                        break;
                    }
                }
                None => {
                    sub.wait(WAIT);
                }
            }
        }
    } else {
        let sub = ipc.frame_subscriber(&name)?;
        reporter.ready("")?;
        loop {
            match sub.latest().map_err(|e| anyhow!("own hop: latest: {e}"))? {
                Some((frame, _skipped)) => {
                    let seq_in_header = frame.user_header().frame_no;
                    if message::seq_of(frame.payload()) != Some(seq_in_header) {
                        anyhow::bail!(
                            "own hop: frame header says {seq_in_header}, payload differs"
                        );
                    }
                    if !handle(reporter, frame.payload())? {
                        break;
                    }
                }
                None => {
                    sub.wait(WAIT);
                }
            }
        }
    }
    reporter.done("")
}
