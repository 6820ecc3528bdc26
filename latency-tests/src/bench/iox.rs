//! Raw iceoryx2 0.10 (`ipc::Service`), without this project's wrapper: publish-subscribe of
//! [`Message64`] for the small message and of a `[u8]` slice for the frame, the consumer
//! either spinning on `receive()` or sleeping on an event listener that the producer
//! notifies after each send.

use std::time::Duration;

use anyhow::{anyhow, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;

use super::control::Reporter;
use super::message::{self, Message64};
use super::{
    drive, handle, ConsumerArgs, Context, Outcome, Plan, Producer, Transport, SETUP_TIMEOUT,
    SMALL_BYTES,
};

/// How the consumer learns that a message is there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// It spins on `receive()`.
    Poll,
    /// It sleeps on an event listener.
    Event,
}

impl Wake {
    fn transport(self) -> Transport {
        match self {
            Wake::Poll => Transport::IoxPoll,
            Wake::Event => Transport::IoxEvent,
        }
    }
}

fn err(what: &str, e: impl std::fmt::Debug) -> anyhow::Error {
    anyhow!("iceoryx2: {what}: {e:?}")
}

/// A node of the bench's stack (its resources carry the stack prefix, so
/// `runtime::ipc::remove_stack_resources` removes them).
fn node(prefix: &str, name: &str) -> Result<Node<ipc::Service>> {
    let config = runtime::ipc::stack_config(prefix).map_err(|e| err("config", e))?;
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(|e| err("node name", e))?)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| err("node", e))
}

fn service_name(name: &str) -> Result<ServiceName> {
    ServiceName::new(name).map_err(|e| err("service name", e))
}

type SmallService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Message64, ()>;
type FrameService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>;

fn small_service(node: &Node<ipc::Service>, name: &str) -> Result<SmallService> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<Message64>()
        .max_publishers(1)
        .max_subscribers(1)
        .subscriber_max_buffer_size(8)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| err(name, e))
}

fn frame_service(node: &Node<ipc::Service>, name: &str) -> Result<FrameService> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<[u8]>()
        .max_publishers(1)
        .max_subscribers(1)
        .subscriber_max_buffer_size(2)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| err(name, e))
}

fn event_service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>> {
    node.service_builder(&service_name(name)?)
        .event()
        .open_or_create()
        .map_err(|e| err(name, e))
}

struct SmallProducer {
    port: Publisher<ipc::Service, Message64, ()>,
    notifier: Option<Notifier<ipc::Service>>,
    msg: Message64,
}

impl Producer for SmallProducer {
    fn send(&mut self, seq: u64) -> Result<()> {
        // The message is ready as a value, as it is for `runtime::ipc::Publisher::publish`:
        // the loan and the copy into shared memory are timed.
        message::prepare_and_stamp(&mut self.msg.bytes, seq);
        let sample = self.port.loan_uninit().map_err(|e| err("loan", e))?;
        sample
            .write_payload(self.msg)
            .send()
            .map_err(|e| err("send", e))?;
        if let Some(n) = &self.notifier {
            n.notify().map_err(|e| err("notify", e))?;
        }
        Ok(())
    }
}

struct FrameProducer {
    port: Publisher<ipc::Service, [u8], ()>,
    notifier: Option<Notifier<ipc::Service>>,
    len: usize,
}

impl Producer for FrameProducer {
    fn send(&mut self, seq: u64) -> Result<()> {
        // Zero-copy: the message is written straight into the loaned sample.
        let uninit = self
            .port
            .loan_slice_uninit(self.len)
            .map_err(|e| err("loan", e))?;
        // SAFETY: the data segment is shared memory that is zero-filled when it is created
        // and only ever holds bytes, so every byte is initialised; `prepare` overwrites all
        // of them before anything reads them.
        let mut sample = unsafe { uninit.assume_init() };
        message::prepare_and_stamp(sample.payload_mut(), seq);
        sample.send().map_err(|e| err("send", e))?;
        if let Some(n) = &self.notifier {
            n.notify().map_err(|e| err("notify", e))?;
        }
        Ok(())
    }
}

/// Measures raw iceoryx2 with `wake` at `payload` bytes.
pub fn measure(ctx: &Context, payload: usize, plan: &Plan, wake: Wake) -> Result<Outcome> {
    let transport = wake.transport();
    let name = Context::service_name(transport, payload);
    let node = node(&ctx.prefix, "bench-producer")?;
    let notifier = match wake {
        Wake::Poll => None,
        Wake::Event => Some(
            event_service(&node, &name)?
                .notifier_builder()
                .create()
                .map_err(|e| err("notifier", e))?,
        ),
    };
    let mut producer: Box<dyn Producer> = if payload == SMALL_BYTES {
        let port = small_service(&node, &name)?
            .publisher_builder()
            .max_loaned_samples(2)
            .create()
            .map_err(|e| err("publisher", e))?;
        Box::new(SmallProducer {
            port,
            notifier,
            msg: Message64::default(),
        })
    } else {
        let port = frame_service(&node, &name)?
            .publisher_builder()
            .initial_max_slice_len(payload)
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| err("publisher", e))?;
        Box::new(FrameProducer {
            port,
            notifier,
            len: payload,
        })
    };
    let mut consumer = ctx.spawn_consumer(transport, payload, "")?;
    consumer.ready(SETUP_TIMEOUT)?;
    let measured = drive(producer.as_mut(), &mut consumer, plan)?;
    consumer.finish(SETUP_TIMEOUT)?;
    let mut notes = Vec::new();
    if payload != SMALL_BYTES {
        notes.push(
            "frame: loan_slice_uninit, written in place; the loan is part of preparing the \
             message (untimed)"
                .to_string(),
        );
    } else {
        notes.push(
            "64 B: fixed-size type; loan_uninit + write_payload are timed, as in the own hop"
                .to_string(),
        );
    }
    Ok(Outcome::Measured(measured, notes))
}

/// How long a listener sleeps before it looks again (the producer's death ends the
/// consumer through `PR_SET_PDEATHSIG` anyway).
const WAIT: Duration = Duration::from_secs(1);

/// Runs the consumer of raw iceoryx2 with `wake`.
pub fn consume(args: &ConsumerArgs, reporter: &Reporter, wake: Wake) -> Result<()> {
    let name = Context::service_name(wake.transport(), args.payload);
    let node = node(&args.prefix, "bench-consumer")?;
    let listener: Option<Listener<ipc::Service>> = match wake {
        Wake::Poll => None,
        Wake::Event => Some(
            event_service(&node, &name)?
                .listener_builder()
                .create()
                .map_err(|e| err("listener", e))?,
        ),
    };
    let idle = || -> Result<()> {
        match &listener {
            None => std::hint::spin_loop(),
            Some(l) => {
                l.timed_wait(|_| {}, WAIT).map_err(|e| err("wait", e))?;
            }
        }
        Ok(())
    };
    if args.payload == SMALL_BYTES {
        let sub = small_service(&node, &name)?
            .subscriber_builder()
            .buffer_size(8)
            .create()
            .map_err(|e| err("subscriber", e))?;
        reporter.ready("")?;
        loop {
            match sub.receive().map_err(|e| err("receive", e))? {
                Some(sample) => {
                    if !handle(reporter, &sample.payload().bytes)? {
                        break;
                    }
                }
                None => idle()?,
            }
        }
    } else {
        let sub = frame_service(&node, &name)?
            .subscriber_builder()
            .buffer_size(2)
            .create()
            .map_err(|e| err("subscriber", e))?;
        reporter.ready("")?;
        loop {
            match sub.receive().map_err(|e| err("receive", e))? {
                Some(sample) => {
                    if !handle(reporter, sample.payload())? {
                        break;
                    }
                }
                None => idle()?,
            }
        }
    }
    reporter.done("")
}
