//! Zenoh's shared-memory transport (with the `zenoh` feature). Two peers, each its own
//! process, over TCP on 127.0.0.1 only: the producer listens on an ephemeral loopback port,
//! the consumer connects to it; multicast and gossip scouting are off, so nothing leaves
//! loopback. The producer allocates each message in Zenoh's POSIX shared memory, writes it
//! in place and puts it (express, blocking congestion control); the consumer's subscriber
//! callback reads it in place.
//!
//! Without the feature, [`measure`] reports the transport as skipped.

use anyhow::Result;

use super::control::Reporter;
use super::{ConsumerArgs, Context, Outcome, Plan};

/// Why Zenoh is missing from a build without the feature.
pub const SKIPPED: &str = "built without the `zenoh` feature";

/// Measures Zenoh at `payload` bytes (or says why not).
pub fn measure(ctx: &Context, payload: usize, plan: &Plan) -> Result<Outcome> {
    #[cfg(feature = "zenoh")]
    {
        imp::measure(ctx, payload, plan)
    }
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (ctx, payload, plan);
        Ok(Outcome::Skipped(SKIPPED.to_string()))
    }
}

/// Runs the consumer of Zenoh.
pub fn consume(args: &ConsumerArgs, reporter: &Reporter) -> Result<()> {
    #[cfg(feature = "zenoh")]
    {
        imp::consume(args, reporter)
    }
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (args, reporter);
        anyhow::bail!("{SKIPPED}")
    }
}

/// Removes the Zenoh shared-memory segments this process still maps (Zenoh keeps some in
/// process-wide statics and cannot unlink them while it holds them, so each run would leave
/// them in /dev/shm), then lets Zenoh remove the segments no process uses any more (those of
/// the consumers). Call it when every Zenoh session of the run is closed and every consumer
/// has exited: unlinking only removes the names, the mappings stay valid.
pub fn remove_segments() {
    #[cfg(feature = "zenoh")]
    {
        let maps = std::fs::read_to_string("/proc/self/maps").unwrap_or_default();
        let ours: std::collections::BTreeSet<&str> = maps
            .lines()
            .filter_map(|l| l.split_whitespace().nth(5))
            .filter(|p| p.starts_with("/dev/shm/") && p.ends_with(".zenoh"))
            .collect();
        for path in ours {
            let _ = std::fs::remove_file(path);
        }
        zenoh::shm::cleanup_orphaned_shm_segments();
    }
}

#[cfg(feature = "zenoh")]
mod imp {
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::{mpsc, Arc};
    use std::time::{Duration, Instant};

    use anyhow::{anyhow, bail, Result};
    use zenoh::pubsub::Publisher;
    use zenoh::qos::CongestionControl;
    use zenoh::shm::{
        BlockOn, GarbageCollect, PosixShmProviderBackend, ShmProvider, ShmProviderBuilder,
    };
    use zenoh::{Config, Wait};

    use super::super::control::Reporter;
    use super::super::message;
    use super::super::{
        drive, handle, ConsumerArgs, Context, Outcome, Plan, Producer, Transport, SETUP_TIMEOUT,
    };

    fn zerr(what: &str, e: impl std::fmt::Display) -> anyhow::Error {
        anyhow!("zenoh: {what}: {e}")
    }

    /// The key of `payload`-byte messages in the stack `prefix`.
    fn key(prefix: &str, payload: usize) -> String {
        format!("{prefix}/{}/{payload}", Transport::Zenoh.id())
    }

    /// A peer that listens on `listen` and connects to `connect`, loopback only.
    fn config(listen: &str, connect: Option<&str>) -> Result<Config> {
        let mut c = Config::default();
        let connect = connect.map_or("[]".to_string(), |e| format!("[\"{e}\"]"));
        for (k, v) in [
            ("mode", "\"peer\"".to_string()),
            ("scouting/multicast/enabled", "false".to_string()),
            ("scouting/gossip/enabled", "false".to_string()),
            ("listen/endpoints", format!("[\"{listen}\"]")),
            ("connect/endpoints", connect),
            ("transport/shared_memory/enabled", "true".to_string()),
            ("transport/shared_memory/mode", "\"init\"".to_string()),
        ] {
            c.insert_json5(k, &v).map_err(|e| zerr(k, e))?;
        }
        Ok(c)
    }

    struct ZenohProducer<'a> {
        publisher: Publisher<'static>,
        provider: &'a ShmProvider<PosixShmProviderBackend>,
        len: usize,
    }

    impl Producer for ZenohProducer<'_> {
        fn send(&mut self, seq: u64) -> Result<()> {
            // Zero-copy: the message is written straight into a shared-memory buffer.
            let mut buf = self
                .provider
                .alloc(self.len)
                .with_policy::<BlockOn<GarbageCollect>>()
                .wait()
                .map_err(|e| anyhow!("zenoh: alloc: {e:?}"))?;
            message::prepare_and_stamp(&mut buf[..], seq);
            self.publisher.put(buf).wait().map_err(|e| zerr("put", e))
        }
    }

    pub fn measure(ctx: &Context, payload: usize, plan: &Plan) -> Result<Outcome> {
        let session = zenoh::open(config("tcp/127.0.0.1:0", None)?)
            .wait()
            .map_err(|e| zerr("open", e))?;
        let locator = session
            .info()
            .locators()
            .wait()
            .into_iter()
            .map(|l| l.to_string())
            .find(|l| l.starts_with("tcp/127.0.0.1:"))
            .ok_or_else(|| anyhow!("zenoh: the producer listens on no tcp/127.0.0.1 locator"))?;
        let publisher = session
            .declare_publisher(key(&ctx.prefix, payload))
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(|e| zerr("publisher", e))?;
        let backend = PosixShmProviderBackend::builder((payload * 8).max(1 << 20))
            .wait()
            .map_err(|e| zerr("shm backend", e))?;
        let provider = ShmProviderBuilder::backend(backend).wait();

        let mut consumer = ctx.spawn_consumer(Transport::Zenoh, payload, &locator)?;
        consumer.ready(SETUP_TIMEOUT)?;
        let deadline = Instant::now() + SETUP_TIMEOUT;
        while !publisher
            .matching_status()
            .wait()
            .map_err(|e| zerr("matching", e))?
            .matching()
        {
            if Instant::now() > deadline {
                bail!("zenoh: the consumer's subscription never reached the producer");
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let mut producer = ZenohProducer {
            publisher,
            provider: &provider,
            len: payload,
        };
        let measured = drive(&mut producer, &mut consumer, plan)?;
        let info = consumer.finish(SETUP_TIMEOUT)?;
        drop(producer);
        let _ = session.close().wait();
        let mut notes = vec![format!(
            "peer to peer over {locator}, scouting off; consumer: {info}"
        )];
        if !info.contains("shm ") {
            notes.push("the consumer did not report how it received".to_string());
        }
        Ok(Outcome::Measured(measured, notes))
    }

    pub fn consume(args: &ConsumerArgs, reporter: &Reporter) -> Result<()> {
        let session = zenoh::open(config("tcp/127.0.0.1:0", Some(&args.endpoint))?)
            .wait()
            .map_err(|e| zerr("open", e))?;
        let (tx, rx) = mpsc::channel::<Result<()>>();
        let in_shm = Arc::new(AtomicU64::new(0));
        let total = Arc::new(AtomicU64::new(0));
        let subscriber = {
            let (in_shm, total) = (Arc::clone(&in_shm), Arc::clone(&total));
            let reporter = Reporter::new();
            session
                .declare_subscriber(key(&args.prefix, args.payload))
                .callback(move |sample| {
                    let payload = sample.payload();
                    total.fetch_add(1, Ordering::Relaxed);
                    if payload.as_shm().is_some() {
                        in_shm.fetch_add(1, Ordering::Relaxed);
                    }
                    let bytes = payload.to_bytes();
                    match handle(&reporter, &bytes) {
                        Ok(true) => {}
                        Ok(false) => {
                            let _ = tx.send(Ok(()));
                        }
                        Err(e) => {
                            let _ = tx.send(Err(e));
                        }
                    }
                })
                .wait()
                .map_err(|e| zerr("subscriber", e))?
        };
        reporter.ready("")?;
        let end = rx
            .recv()
            .map_err(|_| anyhow!("zenoh: the subscriber went away"))?;
        drop(subscriber);
        let _ = session.close().wait();
        end?;
        reporter.done(&format!(
            "shm {} of {} messages received in shared memory",
            in_shm.load(Ordering::Relaxed),
            total.load(Ordering::Relaxed)
        ))
    }
}
