//! The emergency stop: `soccer estop` (and the `e` key of `soccer top`) asks control to stop
//! every robot; control stays in `EStop` until the stack is restarted.

use std::path::PathBuf;
use std::time::Duration;

use runtime::config::{StackConfig, EXIT_BAD_CONFIG};
use runtime::ipc::{Ipc, IpcError, Publisher, Qos, Subscriber};
use shared_types::services as names;
use shared_types::time::monotonic_ns;
use shared_types::{ControlMode, ControlStatus, EStop};

/// How long `soccer estop` waits for control to confirm.
const CONFIRM_TIMEOUT: Duration = Duration::from_secs(2);

/// Sends emergency stops and watches control's mode.
pub struct EStopSender {
    publisher: Publisher<EStop>,
    status: Subscriber<ControlStatus>,
}

impl EStopSender {
    /// Ports on `ipc`.
    pub fn new(ipc: &Ipc) -> Result<EStopSender, IpcError> {
        Ok(EStopSender {
            publisher: ipc.publisher::<EStop>(names::ESTOP, Qos::STREAM)?,
            status: ipc.subscriber::<ControlStatus>(names::CONTROL_STATUS, Qos::STATE)?,
        })
    }

    /// Publishes one request; returns how many subscribers (controls) it reached.
    pub fn send(&self) -> usize {
        let e = EStop {
            t_ns: monotonic_ns(),
            pid: std::process::id(),
            _reserved: [0; 4],
        };
        self.publisher.publish(e).unwrap_or(0)
    }

    /// Whether control's newest status says `EStop`.
    pub fn confirmed(&self) -> bool {
        let mut confirmed = false;
        while let Ok(Some(s)) = self.status.next() {
            confirmed = ControlMode::from_u8(s.mode) == ControlMode::EStop;
        }
        confirmed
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
                if self.confirmed() {
                    return Some(Duration::from_nanos(monotonic_ns() - start));
                }
                std::thread::sleep(Duration::from_micros(500));
            }
        }
        None
    }
}

/// Runs `soccer estop`; returns the exit code (0: control confirmed the stop, 1: it did
/// not, or no stack runs, 2: bad config).
pub fn estop_command(config: PathBuf, prefix: Option<String>) -> i32 {
    let mut cfg = match StackConfig::load(&config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_CONFIG;
        }
    };
    if let Some(p) = prefix {
        cfg.stack.prefix = p;
    }
    // Opening a node creates iceoryx2 files under the prefix: only do it for a stack whose
    // launcher is alive (it removes them when it stops).
    if crate::top::launcher_pid(&cfg.stack_dir()).is_none() {
        eprintln!(
            "error: no stack {:?} is running (no live launcher holds {})",
            cfg.stack.prefix,
            cfg.stack_dir().join("lock").display()
        );
        return 1;
    }
    let result = Ipc::new(&cfg.stack.prefix, &format!("estop-{}", std::process::id()))
        .and_then(|ipc| EStopSender::new(&ipc).map(|s| (ipc, s)));
    let (_ipc, sender) = match result {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return 1;
        }
    };
    match sender.stop_and_confirm(CONFIRM_TIMEOUT) {
        Some(d) => {
            println!(
                "emergency stop: control of stack {:?} stopped every robot ({:.1} ms to confirm); restart the stack to resume",
                cfg.stack.prefix,
                d.as_secs_f64() * 1e3
            );
            0
        }
        None => {
            eprintln!(
                "error: no control of stack {:?} confirmed the emergency stop within {:?} (is the stack running?)",
                cfg.stack.prefix, CONFIRM_TIMEOUT
            );
            1
        }
    }
}
