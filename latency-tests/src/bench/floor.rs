//! The floor: what moving a message from one core to the other costs with nothing in
//! between. Two threads of this process, pinned to the producer's and the consumer's core,
//! share one cache-line-aligned buffer whose first word is the sequence number, an atomic.
//! The producer writes the rest of the message and stamps it, then stores the sequence
//! number (release); the consumer spins on it (acquire), reads the whole message and
//! checks it. For 64 bytes that is one cache line moving between the cores.

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{anyhow, bail, Result};

use super::{message, new_histogram, pin, Context, Measured, Outcome, Plan};

/// One cache line.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Line([u8; 64]);

/// The shared buffer. Word 0 is only ever accessed through [`Shared::flag`] while both
/// threads run; the rest is written by the producer only between the consumer's
/// acknowledgement of the previous message and the release store of the next sequence
/// number, and read by the consumer only between its acquire load of that number and its
/// acknowledgement, so no byte is accessed by both threads at once.
struct Shared {
    lines: UnsafeCell<Box<[Line]>>,
    len: usize,
    /// The sequence number the consumer has finished with.
    ack: Padded,
    /// Why the consumer stopped early, if it did (0: it did not).
    failed: Padded,
}

#[repr(C, align(128))]
struct Padded(AtomicU64);

// SAFETY: access to `lines` follows the protocol described on `Shared`.
unsafe impl Sync for Shared {}

impl Shared {
    fn base(&self) -> *mut u8 {
        // SAFETY: the box is never replaced; only its contents are accessed through this.
        unsafe { (*self.lines.get()).as_mut_ptr() as *mut u8 }
    }

    fn flag(&self) -> &AtomicU64 {
        // SAFETY: the buffer is 64-byte aligned and at least 8 bytes long, and lives as
        // long as `self`.
        unsafe { &*(self.base() as *const AtomicU64) }
    }

    /// The message from byte 8 on, for the producer.
    ///
    /// # Safety
    /// Only between the acknowledgement of the previous message and the release store of
    /// the next sequence number.
    #[allow(clippy::mut_from_ref)]
    unsafe fn tail_mut(&self) -> &mut [u8] {
        std::slice::from_raw_parts_mut(self.base().add(8), self.len - 8)
    }

    /// The whole message, for the consumer.
    ///
    /// # Safety
    /// Only between the acquire load of a sequence number and its acknowledgement.
    unsafe fn message(&self) -> &[u8] {
        std::slice::from_raw_parts(self.base(), self.len)
    }
}

/// `Shared::failed`: the consumer found a bad checksum.
const CHECKSUM_FAILED: u64 = 1;
/// `Shared::failed`: the producer gave up.
const PRODUCER_STOPPED: u64 = 2;

/// Measures the floor at `payload` bytes.
pub fn measure(ctx: &Context, payload: usize, plan: &Plan) -> Result<Outcome> {
    if !message::valid_len(payload) || !payload.is_multiple_of(64) {
        bail!("the floor needs a whole number of cache lines, not {payload} bytes");
    }
    let shared = Arc::new(Shared {
        lines: UnsafeCell::new(vec![Line([0; 64]); payload / 64].into_boxed_slice()),
        len: payload,
        ack: Padded(AtomicU64::new(0)),
        failed: Padded(AtomicU64::new(0)),
    });
    let total = (plan.warmup + plan.samples) as u64;

    let consumer = {
        let shared = Arc::clone(&shared);
        let core = ctx.consumer_core;
        std::thread::Builder::new()
            .name("floor-consumer".into())
            .spawn(move || {
                if let Some(c) = core {
                    pin(c);
                }
                let mut latencies = Vec::with_capacity(total as usize);
                for seq in 1..=total {
                    while shared.flag().load(Ordering::Acquire) != seq {
                        if shared.failed.0.load(Ordering::Relaxed) != 0 {
                            return latencies;
                        }
                        std::hint::spin_loop();
                    }
                    // SAFETY: after the acquire load of `seq`, before acknowledging it.
                    let checked = message::verify(unsafe { shared.message() });
                    let t1 = shared_types::time::monotonic_ns();
                    match checked {
                        Ok(r) => latencies.push(t1.saturating_sub(r.t0_ns)),
                        Err(_) => {
                            shared.failed.0.store(CHECKSUM_FAILED, Ordering::Relaxed);
                            return latencies;
                        }
                    }
                    shared.ack.0.store(seq, Ordering::Release);
                }
                latencies
            })?
    };

    let producer = {
        let shared = Arc::clone(&shared);
        let core = ctx.producer_core;
        let gap = plan.gap;
        let timeout = plan.ack_timeout;
        std::thread::Builder::new()
            .name("floor-producer".into())
            .spawn(move || -> Result<()> {
                if let Some(c) = core {
                    pin(c);
                }
                for seq in 1..=total {
                    std::thread::sleep(gap);
                    let deadline = Instant::now() + timeout;
                    while shared.ack.0.load(Ordering::Acquire) != seq - 1 {
                        if shared.failed.0.load(Ordering::Relaxed) != 0 {
                            bail!("the floor's consumer found a bad checksum");
                        }
                        if runtime::signals::requested() {
                            shared.failed.0.store(PRODUCER_STOPPED, Ordering::Relaxed);
                            bail!("interrupted");
                        }
                        if Instant::now() > deadline {
                            shared.failed.0.store(PRODUCER_STOPPED, Ordering::Relaxed);
                            bail!(
                                "the floor's consumer did not acknowledge message {}",
                                seq - 1
                            );
                        }
                        std::hint::spin_loop();
                    }
                    // SAFETY: the consumer acknowledged `seq - 1` and `seq` is not yet stored.
                    let tail = unsafe { shared.tail_mut() };
                    message::prepare_tail(tail, seq);
                    message::stamp_tail(tail);
                    shared.flag().store(seq, Ordering::Release);
                }
                Ok(())
            })?
    };

    let produced = producer
        .join()
        .map_err(|_| anyhow!("the floor's producer panicked"))?;
    if produced.is_err() {
        shared.failed.0.store(PRODUCER_STOPPED, Ordering::Relaxed);
    }
    let latencies = consumer
        .join()
        .map_err(|_| anyhow!("the floor's consumer panicked"))?;
    produced?;
    if shared.failed.0.load(Ordering::Relaxed) != 0 || latencies.len() as u64 != total {
        bail!("the floor's consumer stopped early");
    }
    let mut histogram = new_histogram();
    for &l in &latencies[plan.warmup..] {
        histogram.saturating_record(l.max(1));
    }
    Ok(Outcome::Measured(
        Measured { histogram, lost: 0 },
        Vec::new(),
    ))
}
