//! `soccer train` and `soccer experiment` through the launcher: `soccer` runs the trainer's
//! own binary (`soccer-trainer`) with every argument, and its help, errors and exit codes
//! are the trainer's. Needs the whole workspace built (`cargo build --release --workspace
//! --bins`).

use std::path::PathBuf;
use std::process::{Command, Output};

use latency_tests::{bin_dir, soccer_bin};

fn soccer(args: &[&str]) -> Output {
    Command::new(soccer_bin()).args(args).output().unwrap()
}

fn trainer(args: &[&str]) -> Output {
    let bin: PathBuf = bin_dir().join("soccer-trainer");
    Command::new(bin).args(args).output().unwrap()
}

#[test]
fn help_and_errors_are_the_trainers() {
    for args in [
        &["train", "--help"][..],
        &["experiment", "--help"],
        &[
            "train",
            "--algo",
            "sarsa",
            "--opponent",
            "basic",
            "--rounds",
            "1",
            "--out",
            "x",
        ],
        &[
            "train",
            "--algo",
            "zsq",
            "--opponent",
            "basic",
            "--rounds",
            "0",
            "--out",
            "x",
        ],
        &["experiment", "--rounds", "0", "--out", "x"],
        &["train"],
    ] {
        let (a, b) = (soccer(args), trainer(args));
        assert_eq!(a.status.code(), b.status.code(), "{args:?}");
        assert_eq!(a.stdout, b.stdout, "{args:?}");
        assert_eq!(a.stderr, b.stderr, "{args:?}");
    }
    let help = soccer(&["train", "--help"]);
    assert!(help.status.success());
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(
        text.contains("Usage: soccer train") && text.contains("--round-minutes"),
        "{text}"
    );
    assert_eq!(soccer(&["help", "train"]).stdout, help.stdout);
    let bad = soccer(&[
        "train",
        "--algo",
        "sarsa",
        "--opponent",
        "basic",
        "--rounds",
        "1",
        "--out",
        "x",
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("minimaxq"));
}

#[test]
fn the_launchers_help_lists_the_trainers_commands() {
    let o = soccer(&["--help"]);
    assert!(o.status.success());
    let help = String::from_utf8_lossy(&o.stdout);
    // Clap pads the names to the longest subcommand's (`iox2-config`), so compare words.
    let rows: Vec<String> = help
        .lines()
        .map(|l| l.split_whitespace().collect::<Vec<_>>().join(" "))
        .collect();
    for line in [
        "train Train the formation learners headless",
        "experiment Does learning make the team better?",
    ] {
        assert!(rows.iter().any(|r| r.starts_with(line)), "{help}");
    }
}

#[test]
fn a_training_run_through_soccer_writes_what_the_trainer_writes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t");
    let o = Command::new(soccer_bin())
        .args([
            "train",
            "--algo",
            "qlambda",
            "--opponent",
            "still",
            "--rounds",
            "1",
        ])
        .args(["--round-minutes", "0.2", "--seed", "5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.starts_with("trained qlambda (table, min over observed) vs still: 1 rounds"),
        "{stdout}"
    );
    for f in [
        "scores.csv",
        "curve.svg",
        "summary.json",
        "policy.helpers.json",
        "policy.defender.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
}
