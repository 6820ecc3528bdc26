//! Real-time setup, done once at start: CPU placement, timer slack, SCHED_FIFO and
//! mlockall. Anything the kernel refuses gives one clear warning and the process goes on.
//!
//! Scheduling and affinity are per thread on Linux, and a new thread inherits both from the
//! thread that creates it. So [`apply`] sets up the calling thread, the service's loop, and
//! notes where helper threads belong; every helper thread (latency writer, camera renderer,
//! firmware, recorder writer) calls [`helper_thread`] first, which puts it back on the
//! normal scheduler and on the helper cores. Pinning a loop never pins its helpers with it.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// What a service's loop thread asks for.
#[derive(Debug, Clone, Copy, Default)]
pub struct RtRequest {
    /// Pin the calling thread (the service's loop) to this core.
    pub cpu: Option<usize>,
    /// Timer slack of the calling thread, ns (the kernel default is 50 000).
    pub timer_slack_ns: Option<u64>,
    /// SCHED_FIFO priority of the calling thread; 0 keeps the normal scheduler. Capped at
    /// [`crate::config::MAX_RT_PRIORITY`].
    pub fifo_priority: u8,
    /// Lock the process's current and future memory.
    pub mlockall: bool,
    /// The cores of the process's helper threads (bit n: core n); 0: every core.
    pub helper_cpus: u64,
}

/// The stack's real-time loops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RtLoop {
    /// field-sim's physics step.
    Physics,
    /// control's supervision tick.
    Control,
    /// A transmitter's slot of the SRP cycle.
    Transmitter,
}

impl RtLoop {
    pub(crate) const ALL: [RtLoop; 3] = [RtLoop::Physics, RtLoop::Control, RtLoop::Transmitter];

    /// Its period under `config`: a physics step, control's tick, the SRP cycle.
    pub fn period_ns(self, config: &crate::config::StackConfig) -> u64 {
        let ms = |ms: f64| (ms * 1e6) as u64;
        match self {
            RtLoop::Physics => 1_000_000_000 / config.physics.rate_hz.max(1) as u64,
            RtLoop::Control => ms(config.control.tick_ms),
            RtLoop::Transmitter => ms(config.srp.cycle_ms),
        }
    }

    /// Where its deadlines sit on their grid: control's tick falls halfway between two
    /// transmitter slots, so a slot never waits for a tick that fell due with it (the
    /// transmitters' own slots are spread over the cycle by srp-tx, `slot · i` for the
    /// robot in place `i`); the physics step falls in the middle of the widest gap that the
    /// slots and control's ticks leave in a physics period ([`physics_phase_ns`]), so that
    /// on one core none of the three waits for another that fell due with it.
    pub fn phase_ns(self, config: &crate::config::StackConfig) -> u64 {
        match self {
            RtLoop::Control => transmitter_slot_ns(config) / 2,
            RtLoop::Physics => physics_phase_ns(config),
            RtLoop::Transmitter => 0,
        }
    }

    /// How often one of its deadlines falls due on the core: its period, except for the
    /// transmitters, whose slots share one grid (one every `cycle / team_size`).
    fn deadline_spacing_ns(self, config: &crate::config::StackConfig) -> u64 {
        match self {
            RtLoop::Transmitter => transmitter_slot_ns(config),
            RtLoop::Physics | RtLoop::Control => self.period_ns(config),
        }
    }

    /// Its tick: period, phase, and the spin before it (`stack.tick_spin_us`).
    pub fn tick(self, config: &crate::config::StackConfig) -> crate::stage::Tick {
        crate::stage::Tick {
            period_ns: self.period_ns(config),
            phase_ns: self.phase_ns(config),
            spin_ns: config.stack.tick_spin_us as u64 * 1_000,
        }
    }

    /// Its SCHED_FIFO priority, rate monotonic by how often its deadlines come on the core
    /// (a transmitter's every slot, since the slots share one priority): `stack.rt_priority`
    /// for the sparsest, one more for each real-time loop whose deadlines are sparser than
    /// its own, so the denser always preempts (capped at [`crate::config::MAX_RT_PRIORITY`]);
    /// 0 when `stack.rt_priority` is 0. Shipped: physics (1 ms) above the transmitters (a slot
    /// every 3 ms) above control (5 ms). Measured with control above the transmitters, a
    /// slot that fell due while control forwarded a team command waited for it: srp-tx
    /// lateness p99 43-258 us per robot, against 51-68 us this way round (60 s runs, two
    /// interleaved pairs).
    pub fn fifo_priority(self, config: &crate::config::StackConfig) -> u8 {
        let base = config.stack.rt_priority;
        if base == 0 {
            return 0;
        }
        let own = self.deadline_spacing_ns(config);
        let mut longer: Vec<u64> = RtLoop::ALL
            .iter()
            .map(|l| l.deadline_spacing_ns(config))
            .filter(|&p| p > own)
            .collect();
        longer.sort_unstable();
        longer.dedup();
        (base as usize + longer.len()).min(crate::config::MAX_RT_PRIORITY as usize) as u8
    }
}

/// One robot's slot of the SRP cycle.
pub fn transmitter_slot_ns(config: &crate::config::StackConfig) -> u64 {
    RtLoop::Transmitter.period_ns(config) / config.game.team_size.max(1) as u64
}

/// The physics step's phase: the middle of the widest gap between the transmitter slots and
/// control's ticks, taken modulo the physics period over their common period (at most 1 s).
/// With the shipped config (1 ms step, slots every 3 ms, ticks at 1.5 ms + 5 ms · k) the
/// others fall at 0 and 0.5 ms of each millisecond, and the step at 0.25 ms.
fn physics_phase_ns(config: &crate::config::StackConfig) -> u64 {
    let step = RtLoop::Physics.period_ns(config).max(1);
    let cycle = RtLoop::Transmitter.period_ns(config).max(1);
    let tick = RtLoop::Control.period_ns(config).max(1);
    let span = lcm(lcm(cycle, tick), step).min(1_000_000_000);
    let slot = transmitter_slot_ns(config).max(1);
    let control = RtLoop::Control.phase_ns(config);
    let mut at: Vec<u64> = (0..span / slot)
        .map(|k| k * slot % step)
        .chain((0..span / tick).map(|k| (control + k * tick) % step))
        .collect();
    at.sort_unstable();
    at.dedup();
    let Some(&first) = at.first() else {
        return 0;
    };
    // The gap after each deadline, the last one wrapping round to the first.
    let (start, gap) = at
        .iter()
        .zip(at.iter().skip(1).chain(std::iter::once(&(first + step))))
        .map(|(&a, &b)| (a, b - a))
        .max_by_key(|&(a, gap)| (gap, std::cmp::Reverse(a)))
        .unwrap_or((0, step));
    (start + gap / 2) % step
}

fn lcm(a: u64, b: u64) -> u64 {
    let gcd = |mut a: u64, mut b: u64| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    (a / gcd(a, b)).saturating_mul(b)
}

impl RtRequest {
    /// A real-time loop (physics, control, a transmitter): SCHED_FIFO at its rate-monotonic
    /// priority ([`RtLoop::fifo_priority`]), pinned to `cpu`.
    pub fn rt_loop(
        config: &crate::config::StackConfig,
        cpu: Option<usize>,
        which: RtLoop,
    ) -> RtRequest {
        RtRequest {
            fifo_priority: which.fifo_priority(config),
            ..RtRequest::normal_loop(config, cpu)
        }
    }

    /// A loop that does not need real-time scheduling (vision, strategy): the normal
    /// scheduler, pinned to `cpu`.
    pub fn normal_loop(config: &crate::config::StackConfig, cpu: Option<usize>) -> RtRequest {
        RtRequest {
            cpu,
            timer_slack_ns: Some(config.stack.timer_slack_ns),
            fifo_priority: 0,
            mlockall: config.stack.mlockall,
            helper_cpus: cpu_mask(&config.stack.helper_cpus),
        }
    }
}

/// The cores as a bit mask (cores above 63 are ignored: [`apply`] warns about them).
pub fn cpu_mask(cpus: &[usize]) -> u64 {
    cpus.iter()
        .filter(|&&c| c < 64)
        .fold(0, |m, &c| m | 1u64 << c)
}

/// Where helper threads go ([`RtRequest::helper_cpus`]); 0: every core.
static HELPER_CPUS: AtomicU64 = AtomicU64::new(0);

/// Sets the calling thread's affinity to the cores of `mask` (0: every core the process
/// may use). The error names the cores.
fn set_affinity(mask: u64) -> Result<(), String> {
    // SAFETY: cpu_set_t is plain data; zeroed is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    let online = online_cpus();
    for cpu in 0..online.min(64) {
        if mask == 0 || mask & (1 << cpu) != 0 {
            // SAFETY: cpu < CPU_SETSIZE; `set` is a valid cpu_set_t.
            unsafe { libc::CPU_SET(cpu, &mut set) };
        }
    }
    // SAFETY: pid 0 is the calling thread; `set` is a valid cpu_set_t of the given size.
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of_val(&set), &set) };
    if rc != 0 {
        return Err(format!(
            "cores {} ({})",
            mask_list(mask),
            std::io::Error::last_os_error()
        ));
    }
    Ok(())
}

fn online_cpus() -> usize {
    // SAFETY: sysconf has no memory effects.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    n.max(1) as usize
}

fn mask_list(mask: u64) -> String {
    if mask == 0 {
        return "all".into();
    }
    let cpus: Vec<String> = (0..64)
        .filter(|c| mask & (1 << c) != 0)
        .map(|c| c.to_string())
        .collect();
    cpus.join(",")
}

/// Run first in every helper thread: the normal scheduler, on the helper cores. A failure
/// gives one warning; the thread goes on as it is.
pub fn helper_thread(thread: &str) {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is the calling thread; `param` is a valid sched_param.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) } != 0 {
        log::warn!(
            "{thread}: cannot return to the normal scheduler ({})",
            std::io::Error::last_os_error()
        );
    }
    if let Err(e) = set_affinity(HELPER_CPUS.load(Ordering::Relaxed)) {
        log::warn!("{thread}: cannot place on {e}");
    }
}

/// Keeps core `cpu` from idling until `stop` is set: moves the calling thread there at
/// SCHED_IDLE (every other thread preempts it at once) and spins. An error names what was
/// refused, before any spinning.
pub fn idle_spin(cpu: usize, stop: &AtomicBool) -> Result<(), String> {
    if cpu >= online_cpus().min(64) {
        return Err(format!("core {cpu} does not exist here"));
    }
    set_affinity(1 << cpu)?;
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is the calling thread; `param` is a valid sched_param.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) } != 0 {
        return Err(format!(
            "SCHED_IDLE refused ({})",
            std::io::Error::last_os_error()
        ));
    }
    while !stop.load(Ordering::Relaxed) {
        // PAUSE: leaves the pipeline to a sibling hyperthread while spinning.
        for _ in 0..64 {
            std::hint::spin_loop();
        }
    }
    Ok(())
}

/// Applies `req` to the calling thread (the service's loop) and notes where its helper
/// threads go; returns the warnings (also logged).
pub fn apply(process: &str, req: RtRequest) -> Vec<String> {
    let mut warnings = Vec::new();
    HELPER_CPUS.store(req.helper_cpus, Ordering::Relaxed);
    let online = online_cpus();
    if req.helper_cpus >> online.min(63) != 0 {
        warnings.push(format!(
            "{process}: helper cores {} include cores this machine does not have ({online})",
            mask_list(req.helper_cpus)
        ));
    }
    if let Some(cpu) = req.cpu {
        let cores = core_affinity::get_core_ids().unwrap_or_default();
        match cores.into_iter().find(|c| c.id == cpu) {
            Some(core) => {
                if !core_affinity::set_for_current(core) {
                    warnings.push(format!(
                        "{process}: cannot pin to cpu {cpu}; running unpinned"
                    ));
                }
            }
            None => warnings.push(format!(
                "{process}: cpu {cpu} does not exist here; running unpinned"
            )),
        }
    }
    if let Some(slack) = req.timer_slack_ns {
        // SAFETY: prctl with an integer argument has no memory effects.
        let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, slack.max(1) as libc::c_ulong) };
        if rc != 0 {
            warnings.push(format!("{process}: cannot set timer slack to {slack} ns"));
        }
    }
    if req.fifo_priority > 0 {
        let prio = req.fifo_priority.min(crate::config::MAX_RT_PRIORITY);
        let param = libc::sched_param {
            sched_priority: prio as libc::c_int,
        };
        // SAFETY: pid 0 is the calling thread; `param` is a valid sched_param.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc != 0 {
            warnings.push(format!(
                "{process}: SCHED_FIFO priority {prio} refused ({}); running with the normal scheduler",
                std::io::Error::last_os_error()
            ));
        }
    }
    if req.mlockall {
        // SAFETY: mlockall has no memory-safety preconditions.
        let rc =
            unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE | libc::MCL_ONFAULT) };
        if rc != 0 {
            warnings.push(format!(
                "{process}: mlockall refused ({}); memory may page",
                std::io::Error::last_os_error()
            ));
        }
    }
    for w in &warnings {
        log::warn!("{w}");
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::StackConfig;

    fn config(edit: &dyn Fn(&mut StackConfig)) -> StackConfig {
        let file = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/stack.toml");
        let text = std::fs::read_to_string(file).unwrap();
        let mut c = StackConfig::parse(std::path::Path::new(file), &text).unwrap();
        edit(&mut c);
        c
    }

    #[test]
    fn a_shorter_loop_gets_the_higher_priority() {
        let c = config(&|c| c.stack.rt_priority = 30);
        // 1 ms physics step, a transmitter slot every 3 ms, 5 ms control tick.
        let prio: Vec<u8> = RtLoop::ALL.iter().map(|l| l.fifo_priority(&c)).collect();
        assert_eq!(prio, [32, 30, 31]);
        // Equal periods share a priority; the cap holds.
        let c = config(&|c| {
            c.stack.rt_priority = 48;
            c.control.tick_ms = c.srp.cycle_ms / c.game.team_size as f64;
        });
        let prio: Vec<u8> = RtLoop::ALL.iter().map(|l| l.fifo_priority(&c)).collect();
        assert_eq!(prio, [49, 48, 48]);
        // No real-time priority at all without stack.rt_priority.
        let c = config(&|_| {});
        assert!(RtLoop::ALL.iter().all(|l| l.fifo_priority(&c) == 0));
    }

    /// Every deadline of `which` in one second.
    fn deadlines(c: &StackConfig, which: RtLoop) -> Vec<u64> {
        let t = which.tick(c);
        let phases: Vec<u64> = match which {
            RtLoop::Transmitter => (0..c.game.team_size as u64)
                .map(|i| i * transmitter_slot_ns(c))
                .collect(),
            _ => vec![t.phase_ns],
        };
        phases
            .iter()
            .flat_map(|&p| (0..).map(move |k| p + k * t.period_ns))
            .take_while(|&d| d < 1_000_000_000)
            .collect()
    }

    /// The smallest distance between a physics step and another loop's deadline.
    fn clearance(c: &StackConfig) -> u64 {
        let steps = deadlines(c, RtLoop::Physics);
        let others = [RtLoop::Control, RtLoop::Transmitter].map(|l| deadlines(c, l));
        others
            .iter()
            .flatten()
            .map(|&d| {
                steps
                    .iter()
                    .map(|&s| s.abs_diff(d))
                    .min()
                    .unwrap_or(u64::MAX)
            })
            .min()
            .unwrap()
    }

    #[test]
    fn the_loops_deadlines_never_fall_together() {
        // Shipped: slots at 0 of each ms, control at 0.5, physics at 0.25.
        let c = config(&|_| {});
        assert_eq!(RtLoop::Physics.phase_ns(&c), 250_000);
        assert_eq!(RtLoop::Control.phase_ns(&c), 1_500_000);
        assert_eq!(clearance(&c), 250_000);
        // 3-a-side: slots every 5 ms, control at 2.5 ms; a 1 ms physics step.
        let c = config(&|c| c.game.team_size = 3);
        assert_eq!(clearance(&c), 250_000);
        let c = config(&|c| c.physics.rate_hz = 1000);
        assert!(clearance(&c) >= 250_000, "{}", clearance(&c));
        // Periods with no common grid: the widest gap is still found, and is never 0.
        let c = config(&|c| c.control.tick_ms = 4.7);
        assert!(clearance(&c) > 0);
        // The spin comes from the config.
        let c = config(&|c| c.stack.tick_spin_us = 40);
        assert!(RtLoop::ALL.iter().all(|l| l.tick(&c).spin_ns == 40_000));
    }
}
