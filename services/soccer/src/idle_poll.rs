//! Cores kept from idling (`stack.idle_poll_cpus`). On a virtual machine a halted vCPU's
//! timer interrupt waits until the host runs that vCPU again: measured here with
//! `cyclictest -p 30 -a 1 -i 1000`, an idle core wakes a SCHED_FIFO thread p99 105 µs late,
//! a busy one 28 µs. The kernel's remedy is `idle=poll` (or the haltpoll cpuidle driver),
//! a boot-time choice for every core; this is the same for the real-time core only: one
//! thread per core spinning at SCHED_IDLE, which any other thread preempts at once.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use crate::reap::CpuUse;

/// Their row in the summary's CPU table.
pub const NAME: &str = "idle-poll";

/// The running spinners.
pub struct IdlePoll {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<CpuUse>>,
}

impl IdlePoll {
    /// One spinner on each of `cpus`; a core that does not exist or refuses gives a
    /// warning and no spinner.
    pub fn start(cpus: &[usize]) -> IdlePoll {
        let stop = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        for &cpu in cpus {
            let stop = stop.clone();
            let spawned = std::thread::Builder::new()
                .name(format!("idle-poll-{cpu}"))
                .spawn(move || spin(cpu, &stop));
            match spawned {
                Ok(t) => threads.push(t),
                Err(e) => log::warn!("idle poll on core {cpu}: cannot start a thread ({e})"),
            }
        }
        IdlePoll { stop, threads }
    }

    /// Stops the spinners; what they used.
    pub fn stop(self) -> Option<CpuUse> {
        if self.threads.is_empty() {
            return None;
        }
        self.stop.store(true, Ordering::Relaxed);
        let mut used = CpuUse::default();
        for t in self.threads {
            if let Ok(u) = t.join() {
                used.add(u);
            }
        }
        Some(used)
    }
}

fn spin(cpu: usize, stop: &AtomicBool) -> CpuUse {
    if let Err(e) = runtime::rt::idle_spin(cpu, stop) {
        log::warn!("idle poll: {e}; not polling core {cpu}");
    }
    CpuUse::of_thread()
}
