//! What belongs to a stack prefix on this machine, whatever a config's `run_dir` says: the
//! prefix's home `PREFIX_ROOT/<prefix>/`, holding
//!
//! * `lock`: one stack per prefix. The launcher holds an exclusive `flock` on it while it runs
//!   and writes its pid and run folder into it; a second launcher of the same prefix is
//!   refused, whatever its `run_dir`, before it creates or removes anything.
//! * `estop`: the emergency-stop latch ([`Latch`]). Present = latched. It is written by
//!   whoever sends or receives an emergency stop, and removed only by
//!   `soccer estop --release`. Control and every transmitter check it before their first
//!   command and on every tick, so neither a restart of a service, a restart of the whole
//!   stack nor a new `soccer run` under another `run_dir` loses it.
//! * `run-dir`: the report folder of the prefix's current (or last) run, for the tools that
//!   attach by prefix (`soccer top`, `soccer estop`).
//!
//! iceoryx2 keeps a stack's resources under the same prefix machine-wide (`iox2_<prefix>_`
//! in /dev/shm), which is why the lock follows the prefix and not the run folder.
//!
//! `PREFIX_ROOT` is shared by every user, like /tmp: it is created sticky and world-writable
//! (1777); each prefix's home is its owner's alone (0700, checked like the run folder).

use std::ffi::CString;
use std::fs;
use std::io::{self, Write as _};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

use crate::security::{check_ancestors, check_private_dir, InsecureDir};

/// The parent of every prefix's home.
pub const PREFIX_ROOT: &str = "/tmp/soccer-stack-prefixes";
/// The lock file in a prefix's home.
pub const LOCK_FILE: &str = "lock";
/// The emergency-stop latch in a prefix's home.
pub const LATCH_FILE: &str = "estop";
/// The file in a prefix's home naming the report folder of its current run.
pub const RUN_DIR_FILE: &str = "run-dir";

/// The home of stack prefix `prefix`.
pub fn home(prefix: &str) -> PathBuf {
    Path::new(PREFIX_ROOT).join(prefix)
}

/// Why a prefix's home cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum PrefixError {
    /// The home or one of its parents is not safe.
    #[error(transparent)]
    Insecure(#[from] InsecureDir),
    /// It could not be created.
    #[error("cannot create {}: {source}", path.display())]
    Create {
        /// The folder.
        path: PathBuf,
        /// The OS error.
        source: io::Error,
    },
    /// Another launcher holds the prefix.
    #[error("a stack with prefix {prefix:?} is already running (pid {pid}, run_dir {run_dir}); stop it or pass --prefix OTHER")]
    Held {
        /// The prefix.
        prefix: String,
        /// The launcher's pid, as it wrote it.
        pid: String,
        /// The run folder it uses.
        run_dir: String,
    },
    /// The lock file could not be opened or written.
    #[error("{}: {source}", path.display())]
    Lock {
        /// The lock file.
        path: PathBuf,
        /// The OS error.
        source: io::Error,
    },
}

/// Creates (if needed) and checks the home of `prefix`: the shared root 1777, the home 0700
/// and owned by this user, no parent writable by others without the sticky bit.
pub fn prepare_home(prefix: &str) -> Result<PathBuf, PrefixError> {
    let root = Path::new(PREFIX_ROOT);
    check_ancestors(root)?;
    if fs::symlink_metadata(root).is_err() {
        match fs::create_dir(root) {
            Ok(()) => {
                // Shared by every user, like /tmp: each prefix's home is its owner's alone.
                fs::set_permissions(root, fs::Permissions::from_mode(0o1777)).map_err(
                    |source| PrefixError::Create {
                        path: root.to_path_buf(),
                        source,
                    },
                )?;
            }
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
            Err(source) => {
                return Err(PrefixError::Create {
                    path: root.to_path_buf(),
                    source,
                })
            }
        }
    }
    check_ancestors(&home(prefix))?;
    let dir = home(prefix);
    check_private_dir(&dir)?;
    crate::report::create_private_dir(&dir).map_err(|source| PrefixError::Create {
        path: dir.clone(),
        source,
    })?;
    check_private_dir(&dir)?;
    Ok(dir)
}

/// The held lock of a prefix. Dropping it releases the prefix.
#[derive(Debug)]
pub struct PrefixLock {
    _file: fs::File,
    home: PathBuf,
}

impl PrefixLock {
    /// The prefix's home.
    pub fn home(&self) -> &Path {
        &self.home
    }
}

/// Takes the lock of `prefix` for a launcher that runs under `run_dir`: refused with
/// [`PrefixError::Held`] while another launcher holds it.
pub fn lock(prefix: &str, run_dir: &Path) -> Result<PrefixLock, PrefixError> {
    let home = prepare_home(prefix)?;
    let path = home.join(LOCK_FILE);
    let lock_err = |source| PrefixError::Lock {
        path: path.clone(),
        source,
    };
    let mut file = fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .read(true)
        .write(true)
        .open(&path)
        .map_err(lock_err)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(fs::TryLockError::WouldBlock) => {
            let text = fs::read_to_string(&path).unwrap_or_default();
            let mut lines = text.lines();
            return Err(PrefixError::Held {
                prefix: prefix.to_string(),
                pid: lines.next().unwrap_or("?").to_string(),
                run_dir: lines.next().unwrap_or("?").to_string(),
            });
        }
        Err(fs::TryLockError::Error(e)) => return Err(lock_err(e)),
    }
    file.set_len(0).map_err(lock_err)?;
    writeln!(file, "{}\n{}", std::process::id(), run_dir.display()).map_err(lock_err)?;
    Ok(PrefixLock { _file: file, home })
}

/// The pid written in the lock of `prefix`, if that process is alive (a launcher runs).
pub fn launcher_pid(prefix: &str) -> Option<u32> {
    let text = fs::read_to_string(home(prefix).join(LOCK_FILE)).ok()?;
    let pid: i32 = text.lines().next()?.trim().parse().ok()?;
    if pid <= 0 {
        return None;
    }
    // SAFETY: signal 0 only checks that the process exists.
    let rc = unsafe { libc::kill(pid, 0) };
    let alive = rc == 0 || io::Error::last_os_error().raw_os_error() == Some(libc::EPERM);
    alive.then_some(pid as u32)
}

/// The report folder the prefix's current (or last) run named.
pub fn run_dir_of(prefix: &str) -> Option<PathBuf> {
    let text = fs::read_to_string(home(prefix).join(RUN_DIR_FILE)).ok()?;
    Some(PathBuf::from(text.trim_end_matches('\n')))
}

/// The emergency-stop latch of one prefix: a file in the prefix's home. The checks and the
/// write allocate nothing (the paths are converted once, in [`Latch::new`]), so a loop can
/// call them in its steady state.
#[derive(Debug)]
pub struct Latch {
    path: PathBuf,
    c_path: CString,
    c_tmp: CString,
    c_dir: CString,
    /// What [`Latch::set`] writes: who latched it.
    note: Vec<u8>,
}

fn c_string(p: &Path) -> CString {
    // Paths built from a validated prefix and fixed names hold no NUL byte.
    CString::new(p.as_os_str().as_bytes()).unwrap_or_default()
}

impl Latch {
    /// The latch of `prefix`, as process `who` sets it.
    pub fn new(prefix: &str, who: &str) -> Latch {
        let dir = home(prefix);
        let path = dir.join(LATCH_FILE);
        let tmp = dir.join(format!(".{LATCH_FILE}.tmp.{}", std::process::id()));
        Latch {
            c_path: c_string(&path),
            c_tmp: c_string(&tmp),
            c_dir: c_string(&dir),
            path,
            note: format!("latched by {who} (pid {})\n", std::process::id()).into_bytes(),
        }
    }

    /// The latch file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the latch is set. Fails safe: anything but "the file does not exist" (a
    /// permission problem, an I/O error) counts as set.
    pub fn is_set(&self) -> bool {
        // SAFETY: a valid NUL-terminated path.
        if unsafe { libc::access(self.c_path.as_ptr(), libc::F_OK) } == 0 {
            return true;
        }
        io::Error::last_os_error().raw_os_error() != Some(libc::ENOENT)
    }

    /// Sets the latch: writes the file atomically (temporary file, fsync, rename, fsync of
    /// the folder) and durably. Allocation-free; `Err` with the errno of the step that failed.
    pub fn set(&self) -> Result<(), i32> {
        let errno = || {
            io::Error::last_os_error()
                .raw_os_error()
                .unwrap_or(libc::EIO)
        };
        // SAFETY: valid NUL-terminated paths; the buffer is valid for its length; every
        // descriptor opened here is closed here.
        unsafe {
            let fd = libc::open(
                self.c_tmp.as_ptr(),
                libc::O_WRONLY | libc::O_CREAT | libc::O_TRUNC | libc::O_CLOEXEC,
                0o600,
            );
            if fd < 0 {
                return Err(errno());
            }
            let n = libc::write(fd, self.note.as_ptr().cast(), self.note.len());
            let synced = libc::fsync(fd);
            let e = errno();
            libc::close(fd);
            if n != self.note.len() as isize || synced != 0 {
                libc::unlink(self.c_tmp.as_ptr());
                return Err(e);
            }
            if libc::rename(self.c_tmp.as_ptr(), self.c_path.as_ptr()) != 0 {
                let e = errno();
                libc::unlink(self.c_tmp.as_ptr());
                return Err(e);
            }
            let dir = libc::open(
                self.c_dir.as_ptr(),
                libc::O_RDONLY | libc::O_DIRECTORY | libc::O_CLOEXEC,
            );
            if dir >= 0 {
                libc::fsync(dir);
                libc::close(dir);
            }
        }
        Ok(())
    }

    /// Releases the latch; true if it was set.
    pub fn clear(&self) -> io::Result<bool> {
        match fs::remove_file(&self.path) {
            Ok(()) => {
                if let Ok(d) = fs::File::open(self.path.parent().unwrap_or(Path::new("."))) {
                    let _ = d.sync_all();
                }
                Ok(true)
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(false),
            Err(e) => Err(e),
        }
    }

    /// What the latch file says (who latched it), if it is set and readable.
    pub fn describe(&self) -> Option<String> {
        fs::read_to_string(&self.path)
            .ok()
            .map(|s| s.trim_end().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prefix(tag: &str) -> String {
        format!("t{}{tag}", std::process::id())
    }

    #[test]
    fn the_latch_is_set_read_and_cleared() {
        let p = prefix("latch");
        prepare_home(&p).unwrap();
        let l = Latch::new(&p, "test");
        assert!(!l.is_set());
        l.set().unwrap();
        assert!(l.is_set());
        assert!(l.describe().unwrap().contains("latched by test"));
        // Setting twice is fine; clearing says whether it was set.
        l.set().unwrap();
        assert!(l.clear().unwrap());
        assert!(!l.is_set());
        assert!(!l.clear().unwrap());
        let _ = fs::remove_dir_all(home(&p));
    }

    #[test]
    fn one_launcher_per_prefix_whatever_its_run_dir() {
        let p = prefix("lock");
        let first = lock(&p, Path::new("/tmp/a")).unwrap();
        let e = lock(&p, Path::new("/tmp/b")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("already running")
                && msg.contains(&std::process::id().to_string())
                && msg.contains("/tmp/a"),
            "{msg}"
        );
        assert_eq!(launcher_pid(&p), Some(std::process::id()));
        drop(first);
        let again = lock(&p, Path::new("/tmp/b")).unwrap();
        drop(again);
        let _ = fs::remove_dir_all(home(&p));
    }

    #[test]
    fn the_root_is_shared_and_sticky_and_each_home_is_private() {
        let p = prefix("home");
        let dir = prepare_home(&p).unwrap();
        let root = fs::metadata(PREFIX_ROOT).unwrap().permissions().mode() & 0o7777;
        assert_eq!(root & 0o1000, 0o1000, "sticky: {root:o}");
        let mode = fs::metadata(&dir).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700);
        let _ = fs::remove_dir_all(dir);
    }
}
