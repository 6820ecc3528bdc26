//! Real-time setup, done once at start: CPU pinning and timer slack. Anything the kernel
//! refuses gives one clear warning and the process goes on.

/// What a process asks for.
#[derive(Debug, Clone, Copy, Default)]
pub struct RtRequest {
    /// Pin the process's threads created after this call to this core.
    pub cpu: Option<usize>,
    /// Timer slack of the calling thread, ns (the kernel default is 50 000).
    pub timer_slack_ns: Option<u64>,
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
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    warnings
}
