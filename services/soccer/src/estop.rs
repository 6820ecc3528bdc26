//! The emergency stop: `soccer estop` (and the `e` key of `soccer top`) latches the stop for
//! the stack's prefix ([`runtime::prefix::Latch`]) and asks control to stop every robot; the
//! latch holds across restarts of any service and of the whole stack until a person releases
//! it with `soccer estop --release` (which asks for confirmation on a terminal).

use std::io::{BufRead as _, Write as _};
use std::path::PathBuf;
use std::time::Duration;

use runtime::config::{StackConfig, EXIT_BAD_CONFIG};
use runtime::ipc::{Ipc, IpcError, Publisher, Qos, Subscriber};
use runtime::prefix::Latch;
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{ControlMode, ControlStatus, EStop};

/// How long `soccer estop` waits for control to confirm.
const CONFIRM_TIMEOUT: Duration = Duration::from_secs(2);

/// Why no emergency-stop sender could be set up.
#[derive(Debug, thiserror::Error)]
pub enum SenderError {
    /// Every sender the stop service allows is in use.
    #[error("the emergency-stop service allows {limit} senders at once and all are in use (control.estop_senders); close a `soccer top` or raise the limit")]
    TooMany {
        /// The service's limit.
        limit: usize,
    },
    /// Any other IPC failure.
    #[error(transparent)]
    Ipc(IpcError),
}

/// Sends emergency stops (latching them first) and watches control's status.
pub struct EStopSender {
    publisher: Publisher<EStop>,
    status: Subscriber<ControlStatus>,
    latch: Latch,
}

impl EStopSender {
    /// Ports on `ipc`, for the stack that runs on `config`.
    pub fn new(ipc: &Ipc, config: &StackConfig) -> Result<EStopSender, SenderError> {
        let qos = Qos::many_senders(config.control.estop_senders);
        let publisher = ipc
            .publisher::<EStop>(names::ESTOP, qos)
            .map_err(|e| match e {
                IpcError::TooManyPublishers { limit, .. } => SenderError::TooMany { limit },
                other => SenderError::Ipc(other),
            })?;
        Ok(EStopSender {
            publisher,
            status: ipc
                .subscriber::<ControlStatus>(names::CONTROL_STATUS, Qos::STATE)
                .map_err(SenderError::Ipc)?,
            latch: Latch::new(&config.stack.prefix, "soccer estop"),
        })
    }

    /// Publishes one request, then latches the stop (control latches what it receives too,
    /// so the robots need not wait for this process's fsync); returns how many subscribers
    /// (controls) it reached.
    pub fn send(&self) -> usize {
        let e = EStop {
            t_ns: monotonic_ns(),
            pid: std::process::id(),
            _reserved: [0; 4],
        };
        let reached = self.publisher.publish(e).unwrap_or(0);
        if !self.latch.is_set() {
            if let Err(errno) = self.latch.set() {
                log::warn!(
                    "cannot write the latch {}: {}",
                    self.latch.path().display(),
                    std::io::Error::from_raw_os_error(errno)
                );
            }
        }
        reached
    }

    /// The newest status of control, if one came since the last call.
    fn newest(&self) -> Option<ControlStatus> {
        let mut newest = None;
        while let Ok(Some(s)) = self.status.next() {
            newest = Some(s);
        }
        newest
    }

    /// Sends until control confirms (re-sending every 5 ms), at most `timeout`; returns the
    /// time from the first request to the confirmation.
    pub fn stop_and_confirm(&self, timeout: Duration) -> Option<Duration> {
        let start = monotonic_ns();
        let end = start + timeout.as_nanos() as u64;
        while monotonic_ns() < end {
            self.send();
            let resend = monotonic_ns() + 5_000_000;
            while monotonic_ns() < resend {
                if self
                    .newest()
                    .is_some_and(|s| ControlMode::from_u8(s.mode) == ControlMode::EStop)
                {
                    return Some(Duration::from_nanos(monotonic_ns() - start));
                }
                std::thread::sleep(Duration::from_micros(500));
            }
        }
        None
    }

    /// Waits up to `timeout` for control to report the latch released and a mode other
    /// than `EStop`; returns that mode and the time it took.
    pub fn confirm_release(&self, timeout: Duration) -> Option<(ControlMode, Duration)> {
        let start = monotonic_ns();
        let end = start + timeout.as_nanos() as u64;
        while monotonic_ns() < end {
            if let Some(s) = self.newest() {
                let mode = ControlMode::from_u8(s.mode);
                if s.estop_latched == 0 && mode != ControlMode::EStop {
                    return Some((mode, Duration::from_nanos(monotonic_ns() - start)));
                }
            }
            std::thread::sleep(Duration::from_micros(500));
        }
        None
    }
}

/// Arguments of `soccer estop`.
#[derive(Debug, Clone)]
pub struct EStopArgs {
    /// The stack config (for the prefix, when no stack runs).
    pub config: PathBuf,
    /// Prefix override.
    pub prefix: Option<String>,
    /// Release the latched stop instead of stopping.
    pub release: bool,
    /// Do not ask for confirmation of a release.
    pub yes: bool,
}

/// Asks on the terminal whether to release; true if the answer is yes.
fn confirmed_on_terminal(prefix: &str) -> bool {
    eprint!("Release the emergency stop of stack {prefix:?}? Every robot may drive again. [y/N] ");
    let _ = std::io::stderr().flush();
    let mut line = String::new();
    if std::io::stdin().lock().read_line(&mut line).is_err() {
        return false;
    }
    matches!(line.trim(), "y" | "Y" | "yes" | "YES" | "Yes")
}

/// Runs `soccer estop`; returns the exit code (0: control confirmed, 1: nothing confirmed
/// within 2 s or no stack runs, 2: bad config).
pub fn estop_command(args: EStopArgs) -> i32 {
    let cfg = match crate::load_config(&args.config, args.prefix.as_deref()) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let prefix = cfg.stack.prefix.clone();
    if let Err(e) = runtime::prefix::prepare_home(&prefix) {
        log::error!("{e}");
        return EXIT_BAD_CONFIG;
    }
    let latch = Latch::new(&prefix, "soccer estop");
    if args.release && !args.yes {
        // SAFETY: isatty only inspects the descriptor.
        let terminal = unsafe { libc::isatty(libc::STDIN_FILENO) } == 1;
        if terminal && !confirmed_on_terminal(&prefix) {
            log::info!("not released: the emergency stop of stack {prefix:?} stays latched");
            return 1;
        }
    }
    // Opening a node creates iceoryx2 files under the prefix: only do it for a stack whose
    // launcher is alive (it removes them when it stops).
    let running = match crate::attach::locate(&cfg, None) {
        Ok(r) => r,
        Err(why) => {
            if args.release {
                match latch.clear() {
                    Ok(true) => log::info!("released the latch of prefix {prefix:?}; {why}"),
                    Ok(false) => log::info!("the latch of prefix {prefix:?} was not set; {why}"),
                    Err(e) => log::error!("{}: {e}", latch.path().display()),
                }
            } else {
                match latch.set() {
                    Ok(()) => log::info!(
                        "latched the emergency stop of prefix {prefix:?}: the next `soccer run` starts with every robot stopped; {why}"
                    ),
                    Err(errno) => log::error!(
                        "{}: {}",
                        latch.path().display(),
                        std::io::Error::from_raw_os_error(errno)
                    ),
                }
            }
            return 1;
        }
    };
    let result = Ipc::new(&prefix, &format!("estop-{}", std::process::id()))
        .map_err(SenderError::Ipc)
        .and_then(|ipc| EStopSender::new(&ipc, &running.config).map(|s| (ipc, s)));
    let (_ipc, sender) = match result {
        Ok(x) => x,
        Err(e) => {
            log::error!("{e}");
            return 1;
        }
    };
    if args.release {
        if let Err(e) = latch.clear() {
            log::error!("{}: {e}", latch.path().display());
            return 1;
        }
        return match sender.confirm_release(CONFIRM_TIMEOUT) {
            Some((mode, d)) => {
                println!(
                    "released: control of stack {prefix:?} left the emergency stop ({:.1} ms; mode {})",
                    d.as_secs_f64() * 1e3,
                    mode.name()
                );
                0
            }
            None => {
                log::error!(
                    "the latch is released, but no control of stack {prefix:?} confirmed within {CONFIRM_TIMEOUT:?}"
                );
                1
            }
        };
    }
    match sender.stop_and_confirm(CONFIRM_TIMEOUT) {
        Some(d) => {
            println!(
                "emergency stop: control of stack {prefix:?} stopped every robot ({:.1} ms to confirm); latched until `soccer estop --release --prefix {prefix}`",
                d.as_secs_f64() * 1e3
            );
            0
        }
        None => {
            log::error!(
                "the stop is latched, but no control of stack {prefix:?} confirmed it within {CONFIRM_TIMEOUT:?}"
            );
            1
        }
    }
}
