//! What the tests that start the real field-sim binary share: its config, the process
//! (stopped and its stack's files removed on drop), robot 0's socket and frames.

#![allow(dead_code)]

use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use srp::Frame;

pub const PATIENCE: Duration = Duration::from_secs(15);

pub fn workspace_config() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/stack.toml");
    std::fs::read_to_string(p).expect("config/stack.toml")
}

/// A config file for `prefix` with its run folder inside `dir`.
pub fn write_config(dir: &Path, prefix: &str) -> PathBuf {
    let config = workspace_config()
        .replace("prefix = \"soccer\"", &format!("prefix = \"{prefix}\""))
        .replace(
            "run_dir = \"/tmp/soccer-stack\"",
            &format!("run_dir = \"{}\"", dir.display()),
        );
    let file = dir.join("stack.toml");
    std::fs::write(&file, config).unwrap();
    file
}

/// The field-sim process; stopped (SIGTERM, then SIGKILL) and its stack's files removed on
/// drop.
pub struct FieldSim {
    child: Option<Child>,
    prefix: String,
}

impl FieldSim {
    pub fn start(config: &Path, out: &Path, prefix: &str) -> FieldSim {
        let child = Command::new(env!("CARGO_BIN_EXE_field-sim"))
            .arg("--config")
            .arg(config)
            .arg("--out")
            .arg(out)
            .stdin(Stdio::null())
            .spawn()
            .expect("field-sim starts");
        FieldSim {
            child: Some(child),
            prefix: prefix.to_string(),
        }
    }

    /// SIGTERM and wait; the exit code.
    pub fn stop(&mut self) -> Option<i32> {
        let mut child = self.child.take()?;
        // SAFETY: signalling our own child, not yet reaped.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            if let Ok(Some(status)) = child.try_wait() {
                return status.code();
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for FieldSim {
    fn drop(&mut self) {
        self.stop();
        runtime::ipc::remove_stack_resources(&self.prefix);
    }
}

/// Connects to a robot's socket, waiting for it to be bound.
pub fn connect(path: &Path) -> UnixStream {
    let start = Instant::now();
    loop {
        match UnixStream::connect(path) {
            Ok(s) => return s,
            Err(e) => {
                assert!(start.elapsed() < PATIENCE, "cannot connect: {e}");
                std::thread::sleep(Duration::from_millis(5));
            }
        }
    }
}

/// A frame for robot 0 of `config/stack.toml` (port 10, service 4096): a Strategy command
/// of 200 mm/s on both wheels with a TTL of 1 s, stamped now as a transmitter does.
pub fn robot0(session: u32, seq: u32, frame_no: u32) -> Frame {
    Frame {
        port: 10,
        service: 4096,
        session,
        seq,
        frame_no,
        ttl_ms: 1000,
        left_mm_s: 200,
        right_mm_s: 200,
        flags: 0,
        mode: 1,
        sent_ms: shared_types::time::monotonic_ns().div_ceil(1_000_000) as u16,
    }
}
