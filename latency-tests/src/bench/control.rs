//! The producer (the bench process) and a consumer (a child process of the same binary)
//! talk over the child's stdout, a pipe that is never part of a timed region:
//!
//! * `ready [info]` once the consumer's end of the transport exists;
//! * `ack <seq> <latency_ns>` after each message, once the consumer has read and checked it
//!   and taken its timestamp — the producer sends the next message only after the ack (and
//!   a gap), so messages never queue;
//! * `lost` when a message did not arrive whole (UDP only);
//! * `done [info]` after the stop message, before the consumer exits.

use std::io::{BufRead, BufReader, Write};
use std::os::fd::AsRawFd;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};

/// One acknowledgement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ack {
    /// Message `seq` arrived; one-way latency in ns.
    Received {
        /// Sequence number.
        seq: u64,
        /// `t1 - t0`, ns.
        latency_ns: u64,
    },
    /// The message did not arrive whole (a datagram was dropped).
    Lost,
}

/// A running consumer process. Dropping it kills the process if it is still running and
/// reaps it.
pub struct ConsumerProcess {
    what: String,
    child: Child,
    out: BufReader<ChildStdout>,
    line: String,
}

impl ConsumerProcess {
    /// Starts this binary as a consumer with `args` (after `--role consumer`).
    pub fn spawn(what: &str, args: &[String]) -> Result<ConsumerProcess> {
        let exe = std::env::current_exe().context("path of this executable")?;
        let mut child = Command::new(exe)
            .arg("--role")
            .arg("consumer")
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("cannot start the consumer of {what}"))?;
        let out = child
            .stdout
            .take()
            .ok_or_else(|| anyhow!("consumer of {what} has no stdout"))?;
        Ok(ConsumerProcess {
            what: what.to_string(),
            child,
            out: BufReader::new(out),
            line: String::new(),
        })
    }

    /// The child's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    fn read_line(&mut self, timeout: Duration) -> Result<&str> {
        self.line.clear();
        if self.out.buffer().is_empty() && !readable(self.out.get_ref().as_raw_fd(), timeout)? {
            bail!(
                "consumer of {} said nothing within {:.1} s",
                self.what,
                timeout.as_secs_f64()
            );
        }
        let n = self
            .out
            .read_line(&mut self.line)
            .with_context(|| format!("reading from the consumer of {}", self.what))?;
        if n == 0 {
            let status = self.child.wait().ok();
            bail!(
                "consumer of {} exited early ({})",
                self.what,
                status.map_or("status unknown".to_string(), |s| s.to_string())
            );
        }
        Ok(self.line.trim_end())
    }

    fn expect(&mut self, word: &str, timeout: Duration) -> Result<String> {
        let what = self.what.clone();
        let line = self.read_line(timeout)?;
        match line.strip_prefix(word) {
            Some(rest) => Ok(rest.trim().to_string()),
            None => bail!("consumer of {what}: expected `{word}`, got `{line}`"),
        }
    }

    /// Waits for `ready`; returns what follows it on the line.
    pub fn ready(&mut self, timeout: Duration) -> Result<String> {
        self.expect("ready", timeout)
    }

    /// Waits for the acknowledgement of one message.
    pub fn ack(&mut self, timeout: Duration) -> Result<Ack> {
        let what = self.what.clone();
        let line = self.read_line(timeout)?;
        if line == "lost" {
            return Ok(Ack::Lost);
        }
        let mut words = line.split(' ');
        let parsed = match (words.next(), words.next(), words.next(), words.next()) {
            (Some("ack"), Some(seq), Some(lat), None) => seq.parse().ok().zip(lat.parse().ok()),
            _ => None,
        };
        match parsed {
            Some((seq, latency_ns)) => Ok(Ack::Received { seq, latency_ns }),
            None => bail!("consumer of {what}: expected `ack <seq> <ns>`, got `{line}`"),
        }
    }

    /// Waits for `done` and for the process to exit successfully; returns what followed
    /// `done`.
    pub fn finish(mut self, timeout: Duration) -> Result<String> {
        let info = self.expect("done", timeout)?;
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait()? {
                if !status.success() {
                    bail!("consumer of {} exited with {status}", self.what);
                }
                return Ok(info);
            }
            if Instant::now() > deadline {
                bail!("consumer of {} did not exit after `done`", self.what);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

impl Drop for ConsumerProcess {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// True if `fd` becomes readable (or hung up) within `timeout`.
fn readable(fd: i32, timeout: Duration) -> Result<bool> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let mut pfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = left.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: `pfd` is one valid pollfd for the duration of the call.
        let rc = unsafe { libc::poll(&mut pfd, 1, ms) };
        if rc > 0 {
            return Ok(true);
        }
        if rc == 0 {
            return Ok(false);
        }
        let err = std::io::Error::last_os_error();
        if err.kind() != std::io::ErrorKind::Interrupted {
            return Err(err).context("poll on the consumer's pipe");
        }
        if runtime::signals::requested() {
            bail!("interrupted");
        }
    }
}

/// The consumer's end of the control pipe (its stdout).
pub struct Reporter {
    out: std::io::Stdout,
}

impl Default for Reporter {
    fn default() -> Self {
        Self::new()
    }
}

impl Reporter {
    /// The reporter on this process's stdout.
    pub fn new() -> Reporter {
        Reporter {
            out: std::io::stdout(),
        }
    }

    fn line(&self, args: std::fmt::Arguments<'_>) -> Result<()> {
        let mut out = self.out.lock();
        out.write_fmt(args)?;
        out.write_all(b"\n")?;
        out.flush().context("the producer has gone")
    }

    /// Says the consumer is ready.
    pub fn ready(&self, info: &str) -> Result<()> {
        self.line(format_args!("ready {info}"))
    }

    /// Acknowledges message `seq`, which took `latency_ns`.
    pub fn ack(&self, seq: u64, latency_ns: u64) -> Result<()> {
        self.line(format_args!("ack {seq} {latency_ns}"))
    }

    /// Says a message did not arrive whole.
    pub fn lost(&self) -> Result<()> {
        self.line(format_args!("lost"))
    }

    /// Says the consumer is finished.
    pub fn done(&self, info: &str) -> Result<()> {
        self.line(format_args!("done {info}"))
    }
}

/// Makes the calling process die with its parent (the bench), so that no consumer outlives
/// it, even when it is killed.
pub fn die_with_parent() {
    // SAFETY: prctl with integer arguments has no memory effects.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong);
    }
}
