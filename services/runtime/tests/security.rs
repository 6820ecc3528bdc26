//! The stack's own folders: which they are, and that an insecure one is refused with one
//! line naming it. (The umask's effect on iceoryx2's files is in `umask.rs`.)

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

use runtime::config::StackConfig;
use runtime::security::{check_stack_dirs, stack_dirs, InsecureDir};

fn config(run_dir: &Path, robot0_endpoint: &str) -> StackConfig {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/stack.toml");
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace(
            "run_dir = \"/tmp/soccer-stack\"",
            &format!("run_dir = \"{}\"", run_dir.display()),
        )
        .replace(
            "endpoint = \"robot0.sock\"",
            &format!("endpoint = \"{robot0_endpoint}\""),
        );
    StackConfig::parse(&file, &text).unwrap()
}

fn chmod(p: &Path, mode: u32) {
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).unwrap();
}

#[test]
fn the_stack_folders_are_the_runtime_folder_and_every_socket_folder() {
    let t = tempfile::tempdir().unwrap();
    let c = config(t.path(), "robot0.sock");
    assert_eq!(stack_dirs(&c), vec![t.path().join("soccer")]);
    let sockets = t.path().join("sockets");
    let c = config(t.path(), &format!("{}/robot0.sock", sockets.display()));
    assert_eq!(stack_dirs(&c), vec![t.path().join("soccer"), sockets]);
}

#[test]
fn a_fresh_run_folder_passes_and_an_open_one_is_refused() {
    let t = tempfile::tempdir().unwrap();
    let c = config(t.path(), "robot0.sock");
    // Not there yet: the stack creates it owner-only.
    assert_eq!(check_stack_dirs(&c), Ok(()));
    let stack: PathBuf = t.path().join("soccer");
    runtime::report::create_private_dir(&stack).unwrap();
    assert_eq!(check_stack_dirs(&c), Ok(()));
    chmod(&stack, 0o770);
    let e = check_stack_dirs(&c).unwrap_err();
    assert_eq!(
        e,
        InsecureDir::Writable {
            path: stack.clone(),
            mode: 0o770
        }
    );
    assert_eq!(
        e.to_string(),
        format!(
            "{}: writable by group or others (mode 0770); refusing to start (chmod 700 it)",
            stack.display()
        )
    );
}

#[test]
fn a_world_writable_socket_folder_is_refused_even_if_sticky() {
    let t = tempfile::tempdir().unwrap();
    let sockets = t.path().join("shared");
    std::fs::create_dir(&sockets).unwrap();
    chmod(&sockets, 0o1777);
    let c = config(t.path(), &format!("{}/robot0.sock", sockets.display()));
    let e = check_stack_dirs(&c).unwrap_err();
    assert!(
        matches!(&e, InsecureDir::Writable { path, .. } if *path == sockets),
        "{e}"
    );
    chmod(&sockets, 0o700);
    assert_eq!(check_stack_dirs(&c), Ok(()));
}

#[test]
fn a_shared_sticky_parent_of_the_run_folder_is_fine() {
    let t = tempfile::tempdir().unwrap();
    let parent = t.path().join("tmp-like");
    std::fs::create_dir(&parent).unwrap();
    chmod(&parent, 0o1777);
    let c = config(&parent, "robot0.sock");
    runtime::report::create_private_dir(&c.stack_dir()).unwrap();
    assert_eq!(check_stack_dirs(&c), Ok(()));
}
