//! Helpers for the system tests: find the built service binaries and run `soccer` in a
//! temporary folder with a stack prefix of its own.

use std::path::PathBuf;

/// The folder holding the workspace's binaries of the profile the tests were built with
/// (`target/release` for `cargo test --release`).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> → target/<profile>
    exe.parent()
        .and_then(|deps| deps.parent())
        .map(PathBuf::from)
        .expect("target/<profile>")
}

/// The `soccer` binary; panics with the command to build it when it is missing.
pub fn soccer_bin() -> PathBuf {
    let dir = bin_dir();
    for name in [
        "soccer",
        "soccer-trainer",
        "field-sim",
        "vision",
        "strategy",
        "control",
        "srp-tx",
        "recorder",
    ] {
        assert!(
            dir.join(name).exists(),
            "{} is missing: build the binaries first (cargo build --release --workspace --bins)",
            dir.join(name).display()
        );
    }
    dir.join("soccer")
}

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(PathBuf::from)
        .expect("workspace root")
}

/// A stack prefix unique to this test process and `tag`.
pub fn unique_prefix(tag: &str) -> String {
    format!("t{}{tag}", std::process::id())
}

/// Removes whatever a test's stack may have left under `prefix`: its iceoryx2 files and the
/// prefix's home (lock, emergency-stop latch, run-dir).
pub fn remove_prefix(prefix: &str) {
    runtime::ipc::remove_stack_resources(prefix);
    let _ = std::fs::remove_dir_all(runtime::prefix::home(prefix));
}

/// Removes what a test's stack left under its prefix ([`remove_prefix`]) when dropped,
/// whatever failed.
pub struct Cleanup(pub String);

impl Drop for Cleanup {
    fn drop(&mut self) {
        remove_prefix(&self.0);
    }
}

/// One stack at a time within a test binary (each binary has its own lock): two stacks at
/// once on two cores would make each other's timings meaningless.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// Writes `dir/stack.toml`: the shipped config with stack prefix `prefix` and its runtime
/// folder in `dir`, for a service started alone; returns its path.
pub fn isolated_config(prefix: &str, dir: &std::path::Path) -> PathBuf {
    let config = std::fs::read_to_string(workspace_root().join("config/stack.toml"))
        .expect("config/stack.toml")
        .replace("prefix = \"soccer\"", &format!("prefix = \"{prefix}\""))
        .replace(
            "run_dir = \"/tmp/soccer-stack\"",
            &format!("run_dir = \"{}\"", dir.display()),
        );
    let path = dir.join("stack.toml");
    std::fs::write(&path, config).expect("write the test's config");
    path
}

/// Pids of live processes (zombies excluded) whose command line mentions `needle`.
pub fn processes_mentioning(needle: &str) -> Vec<i32> {
    let mut pids = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return pids;
    };
    for e in entries.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
        let zombie = stat
            .rsplit(')')
            .next()
            .is_some_and(|r| r.trim_start().starts_with('Z'));
        if !zombie && String::from_utf8_lossy(&cmd).contains(needle) {
            pids.push(pid);
        }
    }
    pids
}

/// The pid of the live service process whose binary is `binary` (`vision`, `srp-tx`) and
/// whose command line mentions `needle` (the run's folder) and `extra` (`--robot 2`), if any.
pub fn service_pid(needle: &str, binary: &str, extra: &str) -> Option<i32> {
    processes_mentioning(needle).into_iter().find(|pid| {
        let Ok(cmd) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
            return false;
        };
        let args: Vec<String> = cmd
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        args.first()
            .is_some_and(|a| a.ends_with(&format!("/{binary}")))
            && args.join(" ").contains(extra)
    })
}

pub mod bench;
