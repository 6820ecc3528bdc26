//! `[stack]`: names, folders and the real-time keys.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// `[stack]`
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StackSection {
    /// Names this stack's iceoryx2 resources, sockets and lock; two stacks with different
    /// prefixes run side by side.
    pub prefix: String,
    /// Parent of the per-stack runtime folder (`<run_dir>/<prefix>/`: sockets, lock).
    pub run_dir: PathBuf,
    /// Timer slack for every service thread, ns.
    #[serde(default = "default_timer_slack")]
    pub timer_slack_ns: u64,
    /// SCHED_FIFO priority of the real-time loops (the physics loop, control's tick, each
    /// transmitter's slot), 1..=[`MAX_RT_PRIORITY`]; 0 keeps the normal scheduler. It is the
    /// priority of the loop whose deadlines come least often; the others rank above it rate
    /// monotonically, one step per sparser loop (`runtime::rt::RtLoop`). No other thread
    /// gets it. No loop of the stack busy-polls (the spin before a tick,
    /// [`StackSection::tick_spin_us`], is at most a quarter of its period), so FIFO cannot
    /// starve the machine.
    #[serde(default)]
    pub rt_priority: u8,
    /// The cores of every helper thread (camera renderer, firmware, log writers); empty:
    /// every core. A service's loop runs on its own `cpu`, or anywhere without one.
    #[serde(default)]
    pub helper_cpus: Vec<usize>,
    /// Lock every service's memory (mlockall) so no page fault stalls a loop.
    #[serde(default)]
    pub mlockall: bool,
    /// Cores `soccer run` keeps from idling with a spinner at SCHED_IDLE, which every other
    /// thread preempts at once. On a virtual machine an idle core's timer wake-up waits for
    /// the host to run the vCPU again; a core that never idles wakes its loops on time (the
    /// kernel's `idle=poll`, for one core). Costs that core's idle time; empty: none.
    #[serde(default)]
    pub idle_poll_cpus: Vec<usize>,
    /// The real-time loops (physics, control's tick, each transmitter's slot) stop sleeping
    /// this long before each deadline and spin the rest, so they start on time instead of a
    /// timer wake-up's latency late (tens of µs on a virtual machine). Costs up to this much
    /// CPU per deadline, on their core; at most [`MAX_TICK_SPIN_US`] and a quarter of the
    /// shortest loop's period. 0: they sleep to each deadline.
    #[serde(default)]
    pub tick_spin_us: u32,
}

/// The longest spin before a deadline ([`StackSection::tick_spin_us`]).
pub const MAX_TICK_SPIN_US: u32 = 200;

/// Highest SCHED_FIFO priority a service may ask for: below the kernel's own threaded
/// interrupt handlers (50), so the stack never outranks the machine's I/O.
pub const MAX_RT_PRIORITY: u8 = 49;

fn default_timer_slack() -> u64 {
    1_000
}
