//! The command lines as a user meets them: each service binary's `--help` line and
//! `--version`, a wrong flag, and `SOCCER_CONFIG` naming the config of every command that
//! takes `--config`, with `--config` winning over it. No stack is started.

use std::path::Path;
use std::process::{Command, Output};

use latency_tests::{bin_dir, soccer_bin, workspace_root};

/// Each service binary and its crate's description, its `--help` line.
const SERVICES: [(&str, &str); 6] = [
    (
        "field-sim",
        "The world: physics, referee, opponents, camera, robot firmware.",
    ),
    (
        "vision",
        "Colour segmentation, detection, calibration and tracking of camera frames.",
    ),
    (
        "strategy",
        "Task assignment (paper 2.1), formations and basic behaviours.",
    ),
    (
        "control",
        "The gate between strategy and the robots: limits, referee, exception handling.",
    ),
    (
        "srp-tx",
        "One SRP transmitter per robot: links, connection state, slots.",
    ),
    (
        "recorder",
        "Records the stack's messages to an MCAP file (CDR, ros2msg schemas) and reads recordings back.",
    ),
];

fn run(cmd: &mut Command) -> (Option<i32>, String, String) {
    let Output {
        status,
        stdout,
        stderr,
    } = cmd.output().expect("the binary runs");
    (
        status.code(),
        String::from_utf8_lossy(&stdout).into_owned(),
        String::from_utf8_lossy(&stderr).into_owned(),
    )
}

#[test]
fn every_service_has_its_own_help_line_and_version_and_refuses_a_wrong_flag() {
    soccer_bin();
    for (name, about) in SERVICES {
        let bin = bin_dir().join(name);
        let (code, out, err) = run(Command::new(&bin).arg("--version"));
        assert_eq!(code, Some(0), "{name}: {err}");
        assert_eq!(out, format!("{name} {}\n", env!("CARGO_PKG_VERSION")));

        let (code, out, err) = run(Command::new(&bin).arg("--help"));
        assert_eq!(code, Some(0), "{name}: {err}");
        assert_eq!(out.lines().next(), Some(about), "{name}: {out}");
        assert!(out.contains(&format!("Usage: {name} [OPTIONS]")), "{out}");
        assert!(out.contains("[env: SOCCER_CONFIG="), "{name}: {out}");

        let (code, _, err) = run(Command::new(&bin).arg("--bogus"));
        assert_eq!(code, Some(2), "{name}: {err}");
        assert!(
            err.contains("unexpected argument '--bogus'"),
            "{name}: {err}"
        );
    }
}

/// A copy of the default config with a misspelt key, named in the error it must cause.
fn misspelt_config(dir: &Path) -> std::path::PathBuf {
    let good = std::fs::read_to_string(workspace_root().join("config/stack.toml")).unwrap();
    let bad = dir.join("misspelt.toml");
    std::fs::write(
        &bad,
        good.replace("max_command_age_ms", "max_comand_age_ms"),
    )
    .unwrap();
    bad
}

#[test]
fn soccer_config_names_the_config_and_config_wins_over_it() {
    soccer_bin();
    let dir = tempfile::tempdir().unwrap();
    let bad = misspelt_config(dir.path());
    let named =
        |err: &str| err.contains(&bad.display().to_string()) && err.contains("max_comand_age_ms");
    // Run from a folder without config/: only the variable can lead to a config.
    for (bin, args) in [
        (bin_dir().join("vision"), vec![]),
        (soccer_bin(), vec!["run", "--duration", "1"]),
        (soccer_bin(), vec!["top", "--once"]),
        (soccer_bin(), vec!["estop"]),
    ] {
        let (code, _, err) = run(Command::new(&bin)
            .args(&args)
            .current_dir(dir.path())
            .env("SOCCER_CONFIG", &bad));
        assert_eq!(code, Some(2), "{} {args:?}: {err}", bin.display());
        assert!(named(&err), "{} {args:?}: {err}", bin.display());
    }
    // `--config` wins: the good config loads, and top then finds no stack (exit 1).
    let (code, _, err) = run(Command::new(soccer_bin())
        .args(["top", "--once", "--prefix", "clinostack", "--config"])
        .arg(workspace_root().join("config/stack.toml"))
        .current_dir(dir.path())
        .env("SOCCER_CONFIG", &bad));
    assert_eq!(code, Some(1), "{err}");
    assert!(!named(&err), "{err}");
}
