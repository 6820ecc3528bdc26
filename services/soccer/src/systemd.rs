//! `soccer run` as a systemd service (`deploy/systemd/soccer@.service`, `Type=notify`).
//!
//! The launcher speaks systemd's notify protocol through the `sd-notify` crate:
//! * `READY=1` once the stack is assembled (every service has its ports);
//! * `STATUS=` when the phase, the score, the control mode or the services' liveness change;
//! * `WATCHDOG=1` every quarter of `WATCHDOG_USEC`, but only while every service is alive by
//!   the supervisor's liveness check ([`crate::supervisor::Stack::all_alive`]): a hung
//!   service stops the pings until it has been replaced, and a hung launcher stops them too,
//!   so systemd kills and restarts the unit;
//! * `STOPPING=1` when the ordered stop begins, after which nothing pings.
//!
//! With `NOTIFY_SOCKET` unset every call here does nothing. The launcher's children never see
//! `NOTIFY_SOCKET`, `WATCHDOG_USEC` or `WATCHDOG_PID` ([`NOTIFY_ENV`]): only the launcher
//! talks to systemd.
//!
//! Under systemd, reports go to `$STATE_DIRECTORY/run-<unix seconds>` unless `--out` is
//! given, and only the newest [`KEEP_RUNS`] of them are kept.

use std::path::{Path, PathBuf};

use sd_notify::NotifyState;

/// The variables of the notify protocol, removed from every service's environment.
pub const NOTIFY_ENV: [&str; 3] = ["NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID"];

/// Runs kept in `$STATE_DIRECTORY` (the newest, by name): older ones are removed when a run
/// ends.
pub const KEEP_RUNS: usize = 10;

/// What the status line says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Status {
    /// The referee's phase name, if it was heard.
    pub phase: Option<&'static str>,
    /// Our goals and theirs.
    pub score: (u32, u32),
    /// Control's mode name, if it was heard.
    pub mode: Option<&'static str>,
    /// Robots whose link is up (control's `link_up_mask`), and robots.
    pub links: (u32, usize),
    /// Every service is alive by the liveness check.
    pub alive: bool,
}

impl Status {
    /// The `STATUS=` text.
    pub fn line(&self) -> String {
        format!(
            "phase {}, score {}:{}, control {}, links {}/{}, {}",
            self.phase.unwrap_or("unknown"),
            self.score.0,
            self.score.1,
            self.mode.unwrap_or("unknown"),
            self.links.0,
            self.links.1,
            if self.alive {
                "every service alive"
            } else {
                "a service is down"
            }
        )
    }
}

/// The launcher's notifier. Pure bookkeeping plus one datagram per message; the messages it
/// sent are also returned, for tests and the log.
#[derive(Debug)]
pub struct Notifier {
    enabled: bool,
    /// The ping period: a quarter of the watchdog's timeout.
    ping_ns: Option<u64>,
    last_ping_ns: Option<u64>,
    ready: bool,
    stopping: bool,
    /// The status last sent (its line is formatted only when it changes).
    status: Option<Status>,
}

impl Notifier {
    /// From the environment: enabled when `NOTIFY_SOCKET` is set, pinging when
    /// `WATCHDOG_USEC` is (and `WATCHDOG_PID`, if set, is this process).
    pub fn from_env() -> Notifier {
        let enabled = std::env::var_os("NOTIFY_SOCKET").is_some();
        let watchdog = sd_notify::watchdog_enabled().map(|d| d.as_nanos() as u64);
        Notifier::new(enabled, watchdog)
    }

    /// A notifier for a watchdog timeout of `watchdog_ns`, if any.
    pub fn new(enabled: bool, watchdog_ns: Option<u64>) -> Notifier {
        Notifier {
            enabled,
            ping_ns: watchdog_ns.filter(|&w| w > 0).map(|w| (w / 4).max(1)),
            last_ping_ns: None,
            ready: false,
            stopping: false,
            status: None,
        }
    }

    /// Whether the service manager listens.
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// One call per supervision round at `now_ns`, once the stack has been assembled or not:
    /// sends `READY=1` the first time `assembled`, `STATUS=` when `status` changed, and
    /// `WATCHDOG=1` when a ping is due and `status.alive`. Returns what it sent.
    pub fn tick(&mut self, now_ns: u64, assembled: bool, status: &Status) -> Vec<String> {
        let mut sent = Vec::new();
        if !self.enabled || self.stopping || !assembled {
            return sent;
        }
        if self.status.as_ref() != Some(status) {
            self.status = Some(*status);
            let line = status.line();
            if self.ready {
                self.send(&[NotifyState::Status(&line)], &mut sent);
            } else {
                self.ready = true;
                self.send(&[NotifyState::Ready, NotifyState::Status(&line)], &mut sent);
            }
        }
        if let Some(period) = self.ping_ns {
            let due = self
                .last_ping_ns
                .is_none_or(|t| now_ns.saturating_sub(t) >= period);
            if due && status.alive {
                self.last_ping_ns = Some(now_ns);
                self.send(&[NotifyState::Watchdog], &mut sent);
            }
        }
        sent
    }

    /// The ordered stop begins: `STOPPING=1`, and no ping after it.
    pub fn stopping(&mut self) -> Vec<String> {
        let mut sent = Vec::new();
        if self.enabled && !self.stopping {
            self.stopping = true;
            self.send(
                &[
                    NotifyState::Stopping,
                    NotifyState::Status("stopping: stop frames to every robot"),
                ],
                &mut sent,
            );
        }
        sent
    }

    fn send(&mut self, states: &[NotifyState<'_>], sent: &mut Vec<String>) {
        let text: Vec<String> = states.iter().map(|s| s.to_string()).collect();
        if let Err(e) = sd_notify::notify(states) {
            // systemd gone: the stack runs on; its watchdog, if any, will act.
            log::warn!("cannot notify systemd ({}): {e}", text.join(" "));
        }
        sent.extend(text);
    }
}

/// The folder systemd gave the unit for its state (`StateDirectory=`): the first of
/// `$STATE_DIRECTORY`'s colon-separated paths.
pub fn state_directory() -> Option<PathBuf> {
    let v = std::env::var_os("STATE_DIRECTORY")?;
    let first = v.to_string_lossy().split(':').next()?.to_string();
    (!first.is_empty()).then(|| PathBuf::from(first))
}

/// Removes all but the newest `keep` `run-*` folders of `dir` (by name: `run-<unix seconds>`
/// sorts by time); returns the folders removed.
pub fn prune_runs(dir: &Path, keep: usize) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut runs: Vec<PathBuf> = entries
        .flatten()
        .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
        .filter(|e| e.file_name().to_string_lossy().starts_with("run-"))
        .map(|e| e.path())
        .collect();
    runs.sort_by_key(|p| run_key(p));
    let excess = runs.len().saturating_sub(keep);
    runs.truncate(excess);
    runs.retain(|p| std::fs::remove_dir_all(p).is_ok());
    runs
}

/// Sort key of `run-<secs>` (numeric, so run-999 is older than run-1000), then the name.
fn run_key(p: &Path) -> (u64, String) {
    let name = p
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let secs = name
        .strip_prefix("run-")
        .and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    (secs, name)
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    fn status(alive: bool) -> Status {
        Status {
            phase: Some("play"),
            score: (1, 0),
            mode: Some("strategy"),
            links: (5, 5),
            alive,
        }
    }

    #[test]
    fn ready_comes_once_assembled_then_pings_only_while_alive_and_never_after_stopping() {
        let mut n = Notifier::new(true, Some(2 * S));
        assert!(n.tick(0, false, &status(true)).is_empty(), "not assembled");
        assert_eq!(
            n.tick(S, true, &status(true)),
            vec![
                "READY=1".to_string(),
                "STATUS=phase play, score 1:0, control strategy, links 5/5, every service alive"
                    .into(),
                "WATCHDOG=1".into()
            ]
        );
        assert!(n.tick(S + S / 4, true, &status(true)).is_empty(), "not due");
        assert_eq!(n.tick(S + S / 2, true, &status(true)), vec!["WATCHDOG=1"]);
        let down = n.tick(2 * S, true, &status(false));
        assert_eq!(
            down,
            vec!["STATUS=phase play, score 1:0, control strategy, links 5/5, a service is down"]
        );
        assert!(
            n.tick(3 * S, true, &status(false)).is_empty(),
            "no ping while down"
        );
        assert_eq!(
            n.tick(4 * S, true, &status(true)).last().unwrap(),
            "WATCHDOG=1"
        );
        assert_eq!(n.stopping()[0], "STOPPING=1");
        assert!(n.stopping().is_empty(), "once");
        assert!(
            n.tick(9 * S, true, &status(true)).is_empty(),
            "nothing after stopping"
        );
    }

    #[test]
    fn without_a_socket_nothing_is_sent_and_without_a_watchdog_nothing_pings() {
        let mut off = Notifier::new(false, Some(S));
        assert!(off.tick(S, true, &status(true)).is_empty());
        assert!(off.stopping().is_empty());
        let mut no_dog = Notifier::new(true, None);
        let sent = no_dog.tick(S, true, &status(true));
        assert_eq!(sent[0], "READY=1");
        assert!(!sent.iter().any(|m| m == "WATCHDOG=1"));
    }

    #[test]
    fn only_the_newest_runs_are_kept() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["run-999", "run-1000", "run-1001", "run-1002", "other"] {
            std::fs::create_dir(dir.path().join(name)).unwrap();
        }
        let removed = prune_runs(dir.path(), 2);
        let names: Vec<_> = removed
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().to_string())
            .collect();
        assert_eq!(names, ["run-999", "run-1000"]);
        assert!(dir.path().join("run-1002").exists() && dir.path().join("other").exists());
    }
}
