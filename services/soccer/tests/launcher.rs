//! The launcher does not link the trainer or the simulator: `soccer train` and
//! `soccer experiment` run the trainer's own binary, which a bare `soccer` lacks.
//! (`latency-tests/tests/trainer_subcommands.rs` runs them through `soccer` in the built
//! workspace.)

use std::path::Path;
use std::process::Command;

/// The crates the launcher must never depend on (outside its tests).
const NOT_LINKED: [&str; 2] = ["field-sim", "trainer"];

/// Every dependency section of `manifest` that ends up in the `soccer` binary: all
/// `…dependencies` tables but `[dev-dependencies]`, `[target.….dependencies]` included.
fn linked_sections(manifest: &str) -> Vec<(String, String)> {
    let mut sections = Vec::new();
    let mut current: Option<(String, String)> = None;
    for line in manifest.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            sections.extend(current.take());
            let header = t.trim_matches(|c| c == '[' || c == ']').to_owned();
            let linked = header.ends_with("dependencies") && !header.ends_with("dev-dependencies");
            if linked {
                current = Some((header, String::new()));
            }
        } else if let Some((_, body)) = current.as_mut() {
            body.push_str(line);
            body.push('\n');
        }
    }
    sections.extend(current);
    sections
}

// Mutation tried: `field-sim = { workspace = true }` back under [dependencies] in
// services/soccer/Cargo.toml fails this test, naming the section and the crate.
#[test]
fn soccers_manifest_names_neither_the_simulator_nor_the_trainer() {
    let manifest =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml")).unwrap();
    let sections = linked_sections(&manifest);
    assert!(
        sections.iter().any(|(h, _)| h == "dependencies"),
        "no [dependencies] found"
    );
    for (header, body) in &sections {
        for krate in NOT_LINKED {
            assert!(
                !body.contains(krate),
                "services/soccer/Cargo.toml [{header}] names {krate}"
            );
        }
    }
}

#[test]
fn the_section_reader_sees_renamed_and_target_dependencies() {
    let m = "[package]\nname = \"x\"\n[dependencies]\na = 1\n[dev-dependencies]\nfield-sim = 1\n\
             [target.'cfg(unix)'.dependencies]\nsim = { package = \"field-sim\" }\n";
    let s = linked_sections(m);
    assert_eq!(s.len(), 2);
    assert!(s[1].1.contains("field-sim"));
    assert!(!s[0].1.contains("field-sim"));
}

#[test]
fn without_the_trainers_binary_train_says_to_build_the_workspace() {
    let dir = tempfile::tempdir().unwrap();
    let soccer = dir.path().join("soccer");
    std::fs::copy(env!("CARGO_BIN_EXE_soccer"), &soccer).unwrap();
    for args in [
        &["train", "--help"][..],
        &["experiment", "--rounds", "2", "--out", "x"],
        &["help", "train"],
    ] {
        let o = Command::new(&soccer).args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(o.stdout.is_empty());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains("soccer-trainer is missing") && err.contains("build the whole workspace"),
            "{err}"
        );
    }
    assert!(!dir.path().join("x").exists());
    // The launcher's own commands still list the trainer's.
    let o = Command::new(&soccer).arg("--help").output().unwrap();
    assert!(o.status.success());
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(
        help.contains("  train ") && help.contains("  experiment "),
        "{help}"
    );
}
