//! Real-time setup, done once at start: CPU pinning, timer slack, SCHED_FIFO and mlockall.
//! Anything the kernel refuses gives one clear warning and the process goes on.

/// What a process asks for.
#[derive(Debug, Clone, Copy, Default)]
pub struct RtRequest {
    /// Pin the process's threads created after this call to this core.
    pub cpu: Option<usize>,
    /// Timer slack of the calling thread, ns (the kernel default is 50 000).
    pub timer_slack_ns: Option<u64>,
    /// SCHED_FIFO priority of the calling thread (threads it creates inherit it); 0 keeps
    /// the normal scheduler. Capped at [`crate::config::MAX_RT_PRIORITY`].
    pub fifo_priority: u8,
    /// Lock the process's current and future memory.
    pub mlockall: bool,
}

impl RtRequest {
    /// What the config asks of every service, pinned to `cpu`.
    pub fn from_config(config: &crate::config::StackConfig, cpu: Option<usize>) -> RtRequest {
        RtRequest {
            cpu,
            timer_slack_ns: Some(config.stack.timer_slack_ns),
            fifo_priority: config.stack.rt_priority,
            mlockall: config.stack.mlockall,
        }
    }
}

/// Applies `req` to the calling thread; returns the warnings (also printed to stderr).
pub fn apply(process: &str, req: RtRequest) -> Vec<String> {
    let mut warnings = Vec::new();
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
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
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
