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
        "field-sim",
        "vision",
        "strategy",
        "control",
        "srp-tx",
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

pub mod bench;
