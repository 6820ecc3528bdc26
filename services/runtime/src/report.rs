//! Reports written atomically: a temporary file in the same directory, fsync, rename. A
//! crash never leaves a half-written report. Files are created owner-only (0600).

use std::fs;
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically, mode 0600.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "report".into());
    let tmp: PathBuf = dir.join(format!(".{name}.tmp.{}", std::process::id()));
    let written = (|| {
        let mut f = fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(0o600)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if written.is_err() {
        // A full disk leaves no half-written temporary behind either.
        let _ = fs::remove_file(&tmp);
    }
    written
}

/// Room held on a report's filesystem for the reports written at the end of a run: a file
/// of real (allocated) blocks, given back when a report would not fit otherwise. A disk that
/// fills during the run then still takes the exit reports and `summary.json`. Removed when
/// dropped.
#[derive(Debug)]
pub struct Reserve {
    path: PathBuf,
    held: bool,
}

impl Reserve {
    /// Allocates `bytes` at `path` (owner-only). Fails, holding nothing, when they do not fit.
    pub fn new(path: PathBuf, bytes: u64) -> std::io::Result<Reserve> {
        use std::os::fd::AsRawFd;
        let f = fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(0o600)
            .open(&path)?;
        // SAFETY: a valid open descriptor; the length is a byte count.
        let rc = unsafe { libc::posix_fallocate(f.as_raw_fd(), 0, bytes as libc::off_t) };
        if rc != 0 {
            let _ = fs::remove_file(&path);
            return Err(std::io::Error::from_raw_os_error(rc));
        }
        Ok(Reserve { path, held: true })
    }

    /// Gives the room back; false if it was already given back.
    pub fn release(&mut self) -> bool {
        let was = self.held;
        if self.held {
            self.held = false;
            let _ = fs::remove_file(&self.path);
        }
        was
    }
}

impl Drop for Reserve {
    fn drop(&mut self) {
        self.release();
    }
}

/// [`write_atomic`], and if the filesystem is full, once more after releasing `reserve`.
pub fn write_atomic_reserved(
    path: &Path,
    bytes: &[u8],
    reserve: Option<&mut Reserve>,
) -> std::io::Result<()> {
    match write_atomic(path, bytes) {
        Err(e) if is_full(&e) => {
            if reserve.is_some_and(Reserve::release) {
                write_atomic(path, bytes)
            } else {
                Err(e)
            }
        }
        other => other,
    }
}

/// The error of a full filesystem (or quota).
pub fn is_full(e: &std::io::Error) -> bool {
    matches!(e.raw_os_error(), Some(libc::ENOSPC) | Some(libc::EDQUOT))
}

/// Serialises `value` as pretty JSON and writes it atomically.
pub fn write_json_atomic<T: serde::Serialize>(path: &Path, value: &T) -> std::io::Result<()> {
    write_json_atomic_reserved(path, value, None)
}

/// [`write_json_atomic`], with `reserve` given back if the disk is full.
pub fn write_json_atomic_reserved<T: serde::Serialize>(
    path: &Path,
    value: &T,
    reserve: Option<&mut Reserve>,
) -> std::io::Result<()> {
    let mut bytes = serde_json::to_vec_pretty(value).map_err(std::io::Error::other)?;
    bytes.push(b'\n');
    write_atomic_reserved(path, &bytes, reserve)
}

/// Creates `dir` (and parents) owner-only (0700).
pub fn create_private_dir(dir: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::DirBuilderExt;
    fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
}

/// Where a process writes its exit report inside a run's output folder.
pub fn process_report_path(out_dir: &Path, process: &str) -> PathBuf {
    out_dir.join("proc").join(format!("{process}.json"))
}

/// Writes a process's exit report (`DIR/proc/<process>.json`), with `reserve` given back
/// if the disk is full.
pub fn write_process_report<T: serde::Serialize>(
    out_dir: &Path,
    process: &str,
    value: &T,
    reserve: Option<&mut Reserve>,
) -> std::io::Result<()> {
    let path = process_report_path(out_dir, process);
    if let Some(dir) = path.parent() {
        create_private_dir(dir)?;
    }
    write_json_atomic_reserved(&path, value, reserve)
}

/// Where a process holds the room for its exit report ([`Reserve`]).
pub fn process_reserve_path(out_dir: &Path, process: &str) -> PathBuf {
    out_dir.join("proc").join(format!(".{process}.reserve"))
}

/// Room held for one exit report: far more than the largest one (field-sim's, about 6 KB).
pub const PROCESS_REPORT_RESERVE: u64 = 64 * 1024;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_whole_file_owner_only() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.json");
        write_json_atomic(&p, &serde_json::json!({"a": 1})).unwrap();
        write_json_atomic(&p, &serde_json::json!({"a": 2})).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&fs::read(&p).unwrap()).unwrap();
        assert_eq!(v["a"], 2);
        assert_eq!(
            fs::metadata(&p).unwrap().permissions().mode() & 0o777,
            0o600
        );
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
