//! Liveness: every steady-state loop of a service counts its own wake-ups, whether it woke on
//! input or on its deadline, and the process's main loop publishes the counts
//! ([`shared_types::Progress`] on `soccer/proc/<name>/progress`) on its first wake-up and then
//! at most every [`PROGRESS_PERIOD_NS`]. The supervisor replaces a process whose counts stop
//! moving (`supervision.hang_timeout_ms`): a SIGSTOPped or deadlocked loop is caught by its
//! own silence, never by whether the process exists.
//!
//! A loop other than the main one (field-sim's camera and firmware threads) gets a
//! [`LoopCounter`] and bumps it on every wake-up; a stage whose input went silent still wakes
//! on its deadline, so it still makes progress. Nothing here allocates after setup.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use shared_types::services as names;
use shared_types::{Progress, MAX_LOOPS, PROGRESS_PERIOD_NS};

use crate::ipc::{Ipc, IpcError, Publisher, Qos};

/// The wake-up counter of one loop that is not the main loop. Cheap to bump from any thread.
#[derive(Debug, Clone)]
pub struct LoopCounter(Arc<AtomicU64>);

impl LoopCounter {
    /// Counts one wake-up.
    pub fn beat(&self) {
        self.0.fetch_add(1, Ordering::Relaxed);
    }
}

/// A process's liveness reports, published from its main loop.
pub struct Reporter {
    publisher: Publisher<Progress>,
    others: Vec<Arc<AtomicU64>>,
    report: Progress,
    next_ns: u64,
}

impl Reporter {
    /// The reporter of process `name` on `ipc`, with the main loop as loop 0.
    pub fn new(ipc: &Ipc, name: &str) -> Result<Reporter, IpcError> {
        Ok(Reporter {
            publisher: ipc.publisher::<Progress>(&names::progress(name), Qos::STATE)?,
            others: Vec::with_capacity(MAX_LOOPS - 1),
            report: Progress {
                pid: std::process::id(),
                loops: 1,
                ..Progress::default()
            },
            next_ns: 0,
        })
    }

    /// A counter for one more loop of this process (loop 1, 2, …); `None` past
    /// [`MAX_LOOPS`].
    pub fn counter(&mut self) -> Option<LoopCounter> {
        if self.others.len() + 1 >= MAX_LOOPS {
            return None;
        }
        let c = Arc::new(AtomicU64::new(0));
        self.others.push(Arc::clone(&c));
        self.report.loops = 1 + self.others.len() as u8;
        Some(LoopCounter(c))
    }

    /// Counts one wake-up of the main loop at `now_ns` and publishes the counts if
    /// [`PROGRESS_PERIOD_NS`] passed since the last report (or none was sent yet).
    pub fn beat(&mut self, now_ns: u64) {
        self.report.wakeups[0] += 1;
        if now_ns < self.next_ns {
            return;
        }
        for (slot, c) in self.report.wakeups[1..].iter_mut().zip(&self.others) {
            *slot = c.load(Ordering::Relaxed);
        }
        self.report.t_ns = now_ns;
        // A failed publish is retried on the next wake-up.
        if self.publisher.publish(self.report).is_ok() {
            self.next_ns = now_ns + PROGRESS_PERIOD_NS;
        }
    }
}
