//! `soccer run` refuses to start where the stack's own folder is open to others: one line
//! naming the folder, exit code 2, nothing started or created.

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::Command;

#[test]
fn soccer_run_refuses_a_stack_folder_others_can_write() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("sec{}", std::process::id());
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/stack.toml"),
    )
    .unwrap()
    .replace(
        "run_dir = \"/tmp/soccer-stack\"",
        &format!("run_dir = \"{}\"", dir.path().display()),
    );
    let config = dir.path().join("stack.toml");
    std::fs::write(&config, text).unwrap();
    let stack_dir = dir.path().join(&prefix);
    std::fs::create_dir(&stack_dir).unwrap();
    std::fs::set_permissions(&stack_dir, std::fs::Permissions::from_mode(0o757)).unwrap();
    let out_dir = dir.path().join("out");
    let out = Command::new(env!("CARGO_BIN_EXE_soccer"))
        .args(["run", "--duration", "1", "--prefix", &prefix])
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains(" ERROR soccer: "), "{err}");
    assert!(err.contains(&stack_dir.display().to_string()), "{err}");
    assert!(err.contains("mode 0757"), "{err}");
    assert!(!out_dir.exists(), "nothing started");
    assert!(
        !runtime::prefix::home(&prefix).join("lock").exists(),
        "the prefix's lock was not taken"
    );
}

#[test]
fn soccer_run_refuses_a_run_dir_whose_parent_others_can_write_without_the_sticky_bit() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("secp{}", std::process::id());
    let shared = dir.path().join("shared");
    let run_dir = shared.join("run");
    std::fs::create_dir_all(&run_dir).unwrap();
    std::fs::set_permissions(&run_dir, std::fs::Permissions::from_mode(0o700)).unwrap();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/stack.toml"),
    )
    .unwrap()
    .replace(
        "run_dir = \"/tmp/soccer-stack\"",
        &format!("run_dir = \"{}\"", run_dir.display()),
    );
    let config = dir.path().join("stack.toml");
    std::fs::write(&config, text).unwrap();
    let run = |mode: u32| {
        std::fs::set_permissions(&shared, std::fs::Permissions::from_mode(mode)).unwrap();
        Command::new(env!("CARGO_BIN_EXE_soccer"))
            .args(["run", "--duration", "1", "--prefix", &prefix])
            .arg("--config")
            .arg(&config)
            .arg("--out")
            .arg(dir.path().join("out"))
            .output()
            .unwrap()
    };
    // Anyone could rename `run` away and put a folder of their own in its place.
    let out = run(0o777);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains(&shared.display().to_string()), "{err}");
    assert!(err.contains("without the sticky bit"), "{err}");
    assert!(!dir.path().join("out").exists(), "nothing started");
    assert!(!run_dir.join(&prefix).exists(), "nothing created");
    std::fs::set_permissions(&shared, std::fs::Permissions::from_mode(0o700)).unwrap();
}
