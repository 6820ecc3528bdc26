//! Shutdown on SIGINT/SIGTERM: the handler only sets a flag that every loop polls.
//! SIGUSR1 means "the stack is stopping": other processes are about to leave, which makes
//! iceoryx2 rebuild listener lists, so the steady state ends here ([`STACK_STOPPING`]).

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static SHUTDOWN: AtomicBool = AtomicBool::new(false);
static LAST_SIGNAL: AtomicI32 = AtomicI32::new(0);

/// The signal the launcher sends every service when the stack's stop begins.
pub const STACK_STOPPING: libc::c_int = libc::SIGUSR1;

extern "C" fn on_stack_stopping(_sig: libc::c_int) {
    crate::alloc::end_steady();
}

extern "C" fn on_signal(sig: libc::c_int) {
    LAST_SIGNAL.store(sig, Ordering::SeqCst);
    SHUTDOWN.store(true, Ordering::SeqCst);
}

/// Installs the handler for SIGINT and SIGTERM and for [`STACK_STOPPING`], and ignores
/// SIGPIPE (a broken link is an error value from `write`, not a signal).
pub fn install() {
    // SAFETY: the handler is async-signal-safe (it only stores atomics).
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_signal as *const () as usize;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGINT, &action, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &action, std::ptr::null_mut());
        action.sa_sigaction = on_stack_stopping as *const () as usize;
        libc::sigaction(STACK_STOPPING, &action, std::ptr::null_mut());
        libc::signal(libc::SIGPIPE, libc::SIG_IGN);
    }
}

/// True once a shutdown signal arrived (or [`request`] was called).
pub fn requested() -> bool {
    SHUTDOWN.load(Ordering::Relaxed)
}

/// Asks every loop of this process to stop.
pub fn request() {
    SHUTDOWN.store(true, Ordering::SeqCst);
}

/// The last signal received, 0 if none.
pub fn last_signal() -> i32 {
    LAST_SIGNAL.load(Ordering::Relaxed)
}
