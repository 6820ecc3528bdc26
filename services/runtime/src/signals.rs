//! Shutdown on SIGINT/SIGTERM: the handler only sets a flag that every loop polls, and notes
//! when the first request came ([`requested_at_ns`]).
//! SIGUSR1 means "the stack is stopping": other processes are about to leave, which makes
//! iceoryx2 rebuild listener lists, so the steady state ends here ([`STACK_STOPPING`]).
//!
//! A service started by the launcher must not outlive it, stopped or not. The launcher sets
//! its children's parent-death signal to SIGCONT and names itself in [`LAUNCHER_PID_ENV`]:
//! when it dies, the kernel sends each child SIGCONT, which resumes a SIGSTOPped child; the
//! SIGCONT handler sees that its parent is no longer the launcher, asks the loops to stop (as
//! on Ctrl-C, so transmitters still send their stop frames) and arms an alarm that ends the
//! process [`ORPHAN_GRACE_S`] later if it has not stopped by then. A SIGCONT while the
//! launcher lives (the end of a stall) changes nothing.

use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64, Ordering};

static SHUTDOWN: AtomicBool = AtomicBool::new(false);
static LAST_SIGNAL: AtomicI32 = AtomicI32::new(0);
static REQUESTED_AT_NS: AtomicU64 = AtomicU64::new(0);
static LAUNCHER: AtomicI32 = AtomicI32::new(0);

/// The signal the launcher sends every service when the stack's stop begins.
pub const STACK_STOPPING: libc::c_int = libc::SIGUSR1;
/// The environment variable through which the launcher gives a service its pid.
pub const LAUNCHER_PID_ENV: &str = "SOCCER_LAUNCHER_PID";
/// The signal a service gets when its launcher dies (its parent-death signal).
pub const LAUNCHER_DIED: libc::c_int = libc::SIGCONT;
/// How long an orphaned service gets to stop by itself before SIGALRM ends it, s.
pub const ORPHAN_GRACE_S: libc::c_uint = 3;

fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime is async-signal-safe; `ts` is a valid timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn note_request() {
    let _ = REQUESTED_AT_NS.compare_exchange(0, now_ns(), Ordering::SeqCst, Ordering::SeqCst);
    SHUTDOWN.store(true, Ordering::SeqCst);
}

extern "C" fn on_stack_stopping(_sig: libc::c_int) {
    crate::alloc::end_steady();
}

extern "C" fn on_signal(sig: libc::c_int) {
    LAST_SIGNAL.store(sig, Ordering::SeqCst);
    note_request();
}

/// True if this process was started by a launcher that is no longer its parent.
fn orphaned() -> bool {
    let launcher = LAUNCHER.load(Ordering::SeqCst);
    // SAFETY: getppid is async-signal-safe and cannot fail.
    launcher > 0 && unsafe { libc::getppid() } != launcher
}

extern "C" fn on_continue(_sig: libc::c_int) {
    if orphaned() {
        LAST_SIGNAL.store(LAUNCHER_DIED, Ordering::SeqCst);
        note_request();
        // SAFETY: alarm is async-signal-safe; SIGALRM's default action ends the process.
        unsafe { libc::alarm(ORPHAN_GRACE_S) };
    }
}

/// Installs the handlers for SIGINT, SIGTERM, [`STACK_STOPPING`] and [`LAUNCHER_DIED`], and
/// ignores SIGPIPE (a broken link is an error value from `write`, not a signal). If the
/// launcher named in [`LAUNCHER_PID_ENV`] already died, shutdown is requested at once.
pub fn install() {
    if let Some(pid) = std::env::var(LAUNCHER_PID_ENV)
        .ok()
        .and_then(|v| v.parse::<i32>().ok())
    {
        LAUNCHER.store(pid, Ordering::SeqCst);
    }
    // SAFETY: the handlers are async-signal-safe (atomics, clock_gettime, getppid, alarm).
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_signal as *const () as usize;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGINT, &action, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &action, std::ptr::null_mut());
        action.sa_sigaction = on_stack_stopping as *const () as usize;
        libc::sigaction(STACK_STOPPING, &action, std::ptr::null_mut());
        action.sa_sigaction = on_continue as *const () as usize;
        action.sa_flags = libc::SA_RESTART;
        libc::sigaction(LAUNCHER_DIED, &action, std::ptr::null_mut());
        libc::signal(libc::SIGPIPE, libc::SIG_IGN);
    }
    // The launcher may have died between our start and the handler's installation.
    if orphaned() {
        note_request();
        // SAFETY: as in the handler.
        unsafe { libc::alarm(ORPHAN_GRACE_S) };
    }
}

/// True once a shutdown signal arrived (or [`request`] was called).
pub fn requested() -> bool {
    SHUTDOWN.load(Ordering::Relaxed)
}

/// Asks every loop of this process to stop.
pub fn request() {
    note_request();
}

/// When the first shutdown request arrived (`CLOCK_MONOTONIC`), 0 if none did.
pub fn requested_at_ns() -> u64 {
    REQUESTED_AT_NS.load(Ordering::SeqCst)
}

/// The last signal received, 0 if none.
pub fn last_signal() -> i32 {
    LAST_SIGNAL.load(Ordering::Relaxed)
}
