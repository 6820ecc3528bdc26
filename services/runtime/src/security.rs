//! Owner-only files and the check of the stack's own directories.
//!
//! * [`set_private_umask`]: every process of the stack starts with `umask 077`, so whatever
//!   it creates — iceoryx2's files in /dev/shm and /tmp/iceoryx2, sockets, reports, logs —
//!   is at most 0600 (files) and 0700 (directories), whatever mode the creating code asks for.
//! * [`check_stack_dirs`]: the stack refuses to start where its own runtime folder
//!   (`<run_dir>/<prefix>/`, which holds the lock and the robots' sockets) or the folder of a
//!   robot's Unix socket belongs to another user or is writable by group or others: someone
//!   else could then replace a socket and receive the robots' commands. Their parents may be
//!   shared, like `/tmp`, but only safely so ([`check_ancestors`]): every folder above them
//!   must belong to root or to this user, and one that others may write must have the sticky
//!   bit (like `/tmp`), or another user could rename the stack's folder away and put their
//!   own in its place. The same holds for the prefix's home ([`crate::prefix`]).

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use crate::config::{LinkKind, StackConfig};

/// Sets the process's file-mode creation mask to 077 and returns the previous mask.
pub fn set_private_umask() -> u32 {
    // SAFETY: umask only changes the calling process's mask; it cannot fail.
    unsafe { libc::umask(0o077) as u32 }
}

/// Why a folder of the stack is not safe to use.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InsecureDir {
    /// Owned by another user.
    #[error("{}: owned by uid {owner}, not by this user (uid {me}); refusing to start", path.display())]
    Owner {
        /// The folder.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// The effective uid of this process.
        me: u32,
    },
    /// Writable by group or others.
    #[error("{}: writable by group or others (mode {mode:04o}); refusing to start (chmod 700 it)", path.display())]
    Writable {
        /// The folder.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// A folder above the stack's own is writable by others without the sticky bit.
    #[error("{}: writable by others without the sticky bit (mode {mode:04o}), so another user could replace {}; refusing to start (chmod o-w or +t it)", path.display(), below.display())]
    OpenParent {
        /// The parent folder.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
        /// The stack's folder below it.
        below: PathBuf,
    },
    /// A folder above the stack's own belongs to another user (not root).
    #[error("{}: owned by uid {owner}, neither root nor this user (uid {me}), so that user could replace {}; refusing to start", path.display(), below.display())]
    ParentOwner {
        /// The parent folder.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// The effective uid of this process.
        me: u32,
        /// The stack's folder below it.
        below: PathBuf,
    },
    /// Something other than a folder (a symbolic link, a file) is in its place.
    #[error("{}: not a directory (a symbolic link or a file is in its place); refusing to start", path.display())]
    NotADirectory {
        /// The path.
        path: PathBuf,
    },
    /// It could not be inspected.
    #[error("{}: cannot inspect it: {reason}; refusing to start", path.display())]
    Inspect {
        /// The folder.
        path: PathBuf,
        /// The OS error.
        reason: String,
    },
}

/// Checks that `dir`, if it exists, is a real directory (not a symbolic link) owned by this
/// process's effective user and not writable by group or others. A missing folder is fine:
/// the stack creates it, owner-only.
pub fn check_private_dir(dir: &Path) -> Result<(), InsecureDir> {
    let meta = match std::fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => {
            return Err(InsecureDir::Inspect {
                path: dir.to_path_buf(),
                reason: e.to_string(),
            })
        }
    };
    if !meta.file_type().is_dir() {
        return Err(InsecureDir::NotADirectory {
            path: dir.to_path_buf(),
        });
    }
    // SAFETY: geteuid cannot fail.
    let me = unsafe { libc::geteuid() };
    if meta.uid() != me {
        return Err(InsecureDir::Owner {
            path: dir.to_path_buf(),
            owner: meta.uid(),
            me,
        });
    }
    let mode = meta.permissions().mode() & 0o7777;
    if mode & 0o022 != 0 {
        return Err(InsecureDir::Writable {
            path: dir.to_path_buf(),
            mode,
        });
    }
    Ok(())
}

/// Checks every existing folder above `dir` (not `dir` itself): each must belong to root or
/// to this user, and one that others may write must have the sticky bit. Symbolic links
/// among the parents are followed (`/var/run` → `/run`).
pub fn check_ancestors(dir: &Path) -> Result<(), InsecureDir> {
    // SAFETY: geteuid cannot fail.
    let me = unsafe { libc::geteuid() };
    for parent in dir.ancestors().skip(1) {
        if parent.as_os_str().is_empty() {
            continue;
        }
        let meta = match std::fs::metadata(parent) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => {
                return Err(InsecureDir::Inspect {
                    path: parent.to_path_buf(),
                    reason: e.to_string(),
                })
            }
        };
        if meta.uid() != 0 && meta.uid() != me {
            return Err(InsecureDir::ParentOwner {
                path: parent.to_path_buf(),
                owner: meta.uid(),
                me,
                below: dir.to_path_buf(),
            });
        }
        let mode = meta.permissions().mode() & 0o7777;
        if mode & 0o002 != 0 && mode & 0o1000 == 0 {
            return Err(InsecureDir::OpenParent {
                path: parent.to_path_buf(),
                mode,
                below: dir.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// The stack's own folders: its runtime folder (`<run_dir>/<prefix>/`) and the folder of
/// every robot's Unix socket (usually the same), without repeats.
pub fn stack_dirs(config: &StackConfig) -> Vec<PathBuf> {
    let mut dirs = vec![config.stack_dir()];
    for r in config.robots.iter().filter(|r| r.link == LinkKind::Unix) {
        if let Some(parent) = config.endpoint_path(r).parent() {
            if !dirs.iter().any(|d| d == parent) {
                dirs.push(parent.to_path_buf());
            }
        }
    }
    dirs
}

/// [`check_ancestors`] and [`check_private_dir`] on every folder of [`stack_dirs`] and on the
/// prefix's home; the first problem found.
pub fn check_stack_dirs(config: &StackConfig) -> Result<(), InsecureDir> {
    let mut dirs = stack_dirs(config);
    dirs.push(crate::prefix::home(&config.stack.prefix));
    dirs.iter().try_for_each(|d| {
        check_ancestors(d)?;
        check_private_dir(d)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn chmod(p: &Path, mode: u32) {
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).unwrap();
    }

    #[test]
    fn missing_and_owner_only_folders_pass() {
        let t = tempfile::tempdir().unwrap();
        assert_eq!(check_private_dir(&t.path().join("missing")), Ok(()));
        let d = t.path().join("own");
        std::fs::create_dir(&d).unwrap();
        chmod(&d, 0o700);
        assert_eq!(check_private_dir(&d), Ok(()));
        // Readable by others is not a way to take over the stack.
        chmod(&d, 0o755);
        assert_eq!(check_private_dir(&d), Ok(()));
    }

    #[test]
    fn group_or_world_writable_folders_are_refused() {
        let t = tempfile::tempdir().unwrap();
        let d = t.path().join("open");
        std::fs::create_dir(&d).unwrap();
        for mode in [0o770, 0o707, 0o777, 0o1777] {
            chmod(&d, mode);
            let e = check_private_dir(&d).unwrap_err();
            assert_eq!(
                e,
                InsecureDir::Writable {
                    path: d.clone(),
                    mode
                }
            );
            let msg = e.to_string();
            assert!(msg.contains(&d.display().to_string()), "{msg}");
            assert!(!msg.contains('\n'), "one line: {msg}");
        }
    }

    #[test]
    fn a_parent_writable_by_others_needs_the_sticky_bit() {
        let t = tempfile::tempdir().unwrap();
        let parent = t.path().join("shared");
        let run_dir = parent.join("run");
        let stack = run_dir.join("soccer");
        std::fs::create_dir_all(&stack).unwrap();
        chmod(&stack, 0o700);
        chmod(&run_dir, 0o700);
        assert_eq!(check_ancestors(&stack), Ok(()));
        // /tmp-like: writable by everyone, but sticky.
        chmod(&parent, 0o1777);
        assert_eq!(check_ancestors(&stack), Ok(()));
        chmod(&parent, 0o777);
        let e = check_ancestors(&stack).unwrap_err();
        assert_eq!(
            e,
            InsecureDir::OpenParent {
                path: parent.clone(),
                mode: 0o777,
                below: stack.clone(),
            }
        );
        let msg = e.to_string();
        assert!(msg.contains(&parent.display().to_string()), "{msg}");
        assert!(!msg.contains('\n'), "one line: {msg}");
        // Group-writable parents are a matter for the group; others-writable ones are not.
        chmod(&parent, 0o775);
        assert_eq!(check_ancestors(&stack), Ok(()));
        chmod(&parent, 0o700);
    }

    #[test]
    fn a_symbolic_link_in_place_of_the_folder_is_refused() {
        let t = tempfile::tempdir().unwrap();
        let real = t.path().join("real");
        std::fs::create_dir(&real).unwrap();
        let link = t.path().join("link");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        assert!(matches!(
            check_private_dir(&link),
            Err(InsecureDir::NotADirectory { .. })
        ));
    }

    #[test]
    fn a_folder_of_another_user_is_refused() {
        // SAFETY: geteuid cannot fail.
        if unsafe { libc::geteuid() } != 0 {
            eprintln!("skipped: only root can give a folder to another user");
            return;
        }
        let t = tempfile::tempdir().unwrap();
        let d = t.path().join("theirs");
        std::fs::create_dir(&d).unwrap();
        chmod(&d, 0o700);
        std::os::unix::fs::chown(&d, Some(4242), Some(4242)).unwrap();
        let e = check_private_dir(&d).unwrap_err();
        assert!(matches!(e, InsecureDir::Owner { owner: 4242, .. }), "{e:?}");
    }

    #[test]
    fn umask_is_owner_only() {
        // Tests in one binary share the process mask; only this test changes it, and it
        // only tightens it.
        set_private_umask();
        // SAFETY: reading the mask means setting it; it is set back at once.
        let now = unsafe { libc::umask(0o077) };
        assert_eq!(now, 0o077);
    }
}
