//! Reaping children with what they cost: `wait4` returns a dead child's exit status and its
//! resource use (CPU seconds, context switches) in one call, including a child that was
//! killed and wrote no report of its own.

use serde::{Deserialize, Serialize};
use std::process::Child;

/// CPU time and context switches of one or more processes (every thread, summed).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CpuUse {
    /// User-mode CPU time, s.
    pub user_s: f64,
    /// Kernel-mode CPU time, s.
    pub system_s: f64,
    /// Voluntary context switches (the process waited: a sleep, an event, I/O).
    pub voluntary_switches: u64,
    /// Involuntary context switches (the process was preempted).
    pub involuntary_switches: u64,
}

impl CpuUse {
    fn from_rusage(r: &libc::rusage) -> CpuUse {
        let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        CpuUse {
            user_s: secs(r.ru_utime),
            system_s: secs(r.ru_stime),
            voluntary_switches: r.ru_nvcsw.max(0) as u64,
            involuntary_switches: r.ru_nivcsw.max(0) as u64,
        }
    }

    /// The calling process so far (every thread).
    pub fn of_self() -> CpuUse {
        // SAFETY: rusage is plain data; getrusage fills it.
        let mut r: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: `r` is a valid rusage.
        unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut r) };
        CpuUse::from_rusage(&r)
    }

    /// The calling thread so far.
    pub fn of_thread() -> CpuUse {
        // SAFETY: rusage is plain data; getrusage fills it.
        let mut r: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: `r` is a valid rusage.
        unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut r) };
        CpuUse::from_rusage(&r)
    }

    /// Subtracts a part of this use (a thread's, reported on its own).
    pub fn sub(&mut self, part: CpuUse) {
        self.user_s = (self.user_s - part.user_s).max(0.0);
        self.system_s = (self.system_s - part.system_s).max(0.0);
        self.voluntary_switches = self
            .voluntary_switches
            .saturating_sub(part.voluntary_switches);
        self.involuntary_switches = self
            .involuntary_switches
            .saturating_sub(part.involuntary_switches);
    }

    /// Adds another process's (or incarnation's) use.
    pub fn add(&mut self, other: CpuUse) {
        self.user_s += other.user_s;
        self.system_s += other.system_s;
        self.voluntary_switches += other.voluntary_switches;
        self.involuntary_switches += other.involuntary_switches;
    }

    /// User plus system time, s.
    pub fn cpu_s(&self) -> f64 {
        self.user_s + self.system_s
    }

    /// Both kinds of context switch.
    pub fn switches(&self) -> u64 {
        self.voluntary_switches + self.involuntary_switches
    }
}

/// Reaps `child` if it has exited (never blocks; with `block`, waits for it): its exit code
/// (a signal death is 128 + the signal) and its CPU use. `child` becomes `None` once reaped.
fn reap(child: &mut Option<Child>, block: bool) -> Option<(i32, CpuUse)> {
    let pid = child.as_ref()?.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: rusage is plain data; wait4 fills it.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let flags = if block { 0 } else { libc::WNOHANG };
    // SAFETY: `pid` is our own child, not yet reaped (so not reused); the pointers are valid.
    let rc = unsafe { libc::wait4(pid, &mut status, flags, &mut usage) };
    if rc == 0 || (rc < 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::EINTR)) {
        return None;
    }
    *child = None;
    if rc < 0 {
        // ECHILD: reaped elsewhere; what it cost is lost, its death is not.
        return Some((-1, CpuUse::default()));
    }
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        128 + libc::WTERMSIG(status)
    };
    Some((code, CpuUse::from_rusage(&usage)))
}

/// Reaps `child` if it has exited, without blocking.
pub fn try_reap(child: &mut Option<Child>) -> Option<(i32, CpuUse)> {
    reap(child, false)
}

/// Waits for `child` to exit and reaps it (for a child just sent SIGKILL).
pub fn reap_blocking(child: &mut Option<Child>) -> Option<(i32, CpuUse)> {
    loop {
        if child.is_none() {
            return None;
        }
        if let Some(r) = reap(child, true) {
            return Some(r);
        }
    }
}
