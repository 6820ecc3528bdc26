//! `soccer run --record FILE.mcap [--record-frames N]`: the recorder process.
//!
//! The recorder (`services/recorder`) is spawned before any service and the launcher waits
//! for its ready line on stdout (every subscription made, the file's header written), so it
//! sees each service's first message and costs no service a connection in its steady
//! state; it gets the stack's stop signal with the services and its SIGTERM only after
//! they have all stopped, so it sees every last message. It is not supervised: if it dies
//! the recording ends there (the file keeps every whole record written), and the summary
//! says so.

use std::io::Read as _;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use shared_types::reports::{ExitReport, RecorderReport};

use crate::summary::RecordSummary;

/// The process's name (its log and exit report).
pub const NAME: &str = "recorder";

/// How long the recorder may take to say it is ready.
pub const READY_TIMEOUT: Duration = Duration::from_secs(20);

/// How long it may take to finish its file after SIGTERM before it is killed (within the
/// systemd unit's stop timeout, 20 s, with the services' 1.8 s).
pub const STOP_TIMEOUT: Duration = Duration::from_secs(10);

/// What to record.
#[derive(Debug, Clone)]
pub struct RecordArgs {
    /// The MCAP file.
    pub file: PathBuf,
    /// Every N-th camera frame (0: none).
    pub frames_every: u32,
}

/// Checks `--record` and `--record-frames` as given: the one-line error (exit 2) if they
/// cannot be used.
pub fn check_args(file: Option<&Path>, frames: Option<u32>) -> Result<Option<RecordArgs>, String> {
    let Some(file) = file else {
        return match frames {
            Some(_) => Err("--record-frames needs --record FILE.mcap".into()),
            None => Ok(None),
        };
    };
    if frames == Some(0) {
        return Err("--record-frames 0: must be at least 1 (every N-th camera frame)".into());
    }
    if file.is_dir() {
        return Err(format!("--record {}: is a folder", file.display()));
    }
    let dir = match file.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(format!(
            "--record {}: folder {} does not exist",
            file.display(),
            dir.display()
        ));
    }
    let file = std::path::absolute(file).unwrap_or_else(|_| file.to_path_buf());
    Ok(Some(RecordArgs {
        file,
        frames_every: frames.unwrap_or(0),
    }))
}

/// The running recorder.
pub struct Recorder {
    child: Option<Child>,
    pid: u32,
    file: PathBuf,
    exit_code: Option<i32>,
    /// What it cost, once reaped.
    cpu: crate::reap::CpuUse,
    /// It exited before it was asked to stop.
    died_early: bool,
}

fn last_log_line(out: &Path) -> String {
    std::fs::read_to_string(out.join("logs").join(format!("{NAME}.log")))
        .ok()
        .and_then(|t| t.lines().last().map(str::to_string))
        .unwrap_or_default()
}

/// Reads `stdout` until the ready line, at most until `timeout` passes.
fn wait_ready(stdout: &mut ChildStdout, timeout: Duration) -> Result<(), String> {
    let deadline = Instant::now() + timeout;
    let mut line = Vec::new();
    loop {
        if let Some(end) = line.iter().position(|&b| b == b'\n') {
            let got = String::from_utf8_lossy(&line[..end]).to_string();
            return if got == recorder::service::READY_LINE {
                Ok(())
            } else {
                Err(format!(
                    "it said {got:?} instead of {:?}",
                    recorder::service::READY_LINE
                ))
            };
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(format!(
                "it did not say it was ready within {} s",
                timeout.as_secs()
            ));
        }
        let mut pfd = libc::pollfd {
            fd: stdout.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd on the child's open stdout pipe.
        let n = unsafe { libc::poll(&mut pfd, 1, left.as_millis().min(1000) as libc::c_int) };
        if n <= 0 {
            continue;
        }
        let mut buf = [0u8; 256];
        match stdout.read(&mut buf) {
            Ok(0) => return Err("it exited before it was ready".into()),
            Ok(k) => line.extend_from_slice(&buf[..k]),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(format!("cannot read its stdout: {e}")),
        }
    }
}

impl Recorder {
    /// Starts the recorder of the stack whose services read `config_file`, reporting in
    /// `out`, and returns once it is ready (or the error, after killing it).
    pub fn start(
        bins: &Path,
        config_file: &Path,
        out: &Path,
        args: &RecordArgs,
    ) -> anyhow::Result<Recorder> {
        let mut cmd = crate::supervisor::child_command(&bins.join(NAME), config_file, out, NAME)?;
        cmd.arg("--file")
            .arg(&args.file)
            .arg("--frames-every")
            .arg(args.frames_every.to_string())
            .stdout(Stdio::piped());
        let mut child = cmd.spawn().context("cannot start the recorder")?;
        let pid = child.id();
        let ready = match child.stdout.take() {
            Some(mut stdout) => wait_ready(&mut stdout, READY_TIMEOUT),
            None => Err("no stdout".into()),
        };
        if let Err(why) = ready {
            let _ = child.kill();
            let code = child.wait().ok().and_then(|s| s.code());
            anyhow::bail!(
                "the recorder (pid {pid}) did not start: {why}{}; its log {}/logs/{NAME}.log ends: {}",
                code.map_or(String::new(), |c| format!(" (exit code {c})")),
                out.display(),
                last_log_line(out)
            );
        }
        log::info!(
            "recording to {}{}",
            args.file.display(),
            match args.frames_every {
                0 => String::new(),
                n => format!(" (every {n}. camera frame)"),
            }
        );
        Ok(Recorder {
            child: Some(child),
            pid,
            file: args.file.clone(),
            exit_code: None,
            cpu: Default::default(),
            died_early: false,
        })
    }

    fn reap(&mut self) -> bool {
        let reaped = crate::reap::try_reap(&mut self.child);
        self.reaped(reaped)
    }

    fn reaped(&mut self, reaped: Option<(i32, crate::reap::CpuUse)>) -> bool {
        let Some((code, cpu)) = reaped else {
            return false;
        };
        self.exit_code = Some(code);
        self.cpu = cpu;
        true
    }

    /// Its CPU use (zero until it is reaped).
    pub fn cpu(&self) -> crate::reap::CpuUse {
        self.cpu
    }

    /// During the run: notices (once) that the recorder died; it is not restarted.
    pub fn check(&mut self) {
        if self.reap() {
            self.died_early = true;
            log::warn!(
                "the recorder (pid {}) exited with code {}: the recording ends here and is not restarted ({})",
                self.pid,
                self.exit_code.unwrap_or(-1),
                self.file.display()
            );
        }
    }

    /// Sends `sig` to the recorder's process group, if it runs.
    pub fn signal(&mut self, sig: libc::c_int) {
        if self.child.is_some() {
            // SAFETY: our own child, not reaped yet, so its pid is not reused.
            unsafe { libc::kill(-(self.pid as i32), sig) };
        }
    }

    /// Stops it (SIGTERM; SIGKILL after [`STOP_TIMEOUT`]), waits for it, and summarises the
    /// recording from its exit report, or from the file itself if there is none.
    pub fn stop(&mut self, out: &Path) -> RecordSummary {
        if self.child.is_some() {
            self.signal(libc::SIGCONT);
            self.signal(libc::SIGTERM);
            let deadline = Instant::now() + STOP_TIMEOUT;
            while !self.reap() {
                if Instant::now() >= deadline {
                    log::warn!("the recorder did not finish its file in time; killing it");
                    self.signal(libc::SIGKILL);
                    let reaped = crate::reap::reap_blocking(&mut self.child);
                    self.reaped(reaped);
                    break;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        summarize(out, &self.file, self.exit_code, self.died_early)
    }
}

/// The summary's `recording` section: from the recorder's exit report, else (it was killed)
/// from reading the file.
pub fn summarize(
    out: &Path,
    file: &Path,
    exit_code: Option<i32>,
    died_early: bool,
) -> RecordSummary {
    let report: Option<RecorderReport> =
        std::fs::read(runtime::report::process_report_path(out, NAME))
            .ok()
            .and_then(|b| serde_json::from_slice::<ExitReport<RecorderReport>>(&b).ok())
            .and_then(|r| r.body);
    let mut s = RecordSummary {
        file: file.display().to_string(),
        exit_code,
        ..RecordSummary::default()
    };
    if died_early {
        s.ended = Some(format!(
            "the recorder died during the run (exit code {})",
            exit_code.unwrap_or(-1)
        ));
    }
    match report {
        Some(r) => {
            s.channels = r
                .channels
                .iter()
                .map(|c| (c.topic.clone(), c.messages))
                .collect();
            s.messages = r.messages;
            s.dropped = r.dropped;
            s.finished = r.finished;
            s.file_bytes = r.file_bytes;
            if let Some(e) = r.write_error {
                s.ended = Some(e);
            }
        }
        None => match recorder::read_filtered(file, |_| false) {
            Ok(rec) => {
                s.channels = rec.counts.clone();
                s.messages = rec.end.messages;
                s.finished = rec.end.finished;
                s.file_bytes = std::fs::metadata(file).map_or(0, |m| m.len());
                if s.ended.is_none() {
                    s.ended = rec.end.reason.clone().or(Some("no exit report".into()));
                }
            }
            Err(e) => s.ended = Some(e.to_string()),
        },
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_frames_needs_record_and_at_least_one() {
        assert!(check_args(None, None).unwrap().is_none());
        assert_eq!(
            check_args(None, Some(3)).unwrap_err(),
            "--record-frames needs --record FILE.mcap"
        );
        let e = check_args(Some(Path::new("f.mcap")), Some(0)).unwrap_err();
        assert!(
            e.starts_with("--record-frames 0: must be at least 1"),
            "{e}"
        );
        let e = check_args(Some(Path::new("/no/such/folder/f.mcap")), None).unwrap_err();
        assert_eq!(
            e,
            "--record /no/such/folder/f.mcap: folder /no/such/folder does not exist"
        );
        let dir = tempfile::tempdir().unwrap();
        assert!(check_args(Some(dir.path()), None)
            .unwrap_err()
            .ends_with("is a folder"));
        let r = check_args(Some(&dir.path().join("f.mcap")), Some(6))
            .unwrap()
            .unwrap();
        assert_eq!(r.frames_every, 6);
        assert!(r.file.is_absolute());
        let r = check_args(Some(Path::new("f.mcap")), None)
            .unwrap()
            .unwrap();
        assert_eq!((r.frames_every, r.file.is_absolute()), (0, true));
    }
}
