//! The control path (vision, strategy, control, srp-tx) never opens the ground-truth service.
//!
//! A service can only be opened by name through `runtime::ipc`, and the name exists only as
//! `shared_types::services::GROUND_TRUTH`. So the proof is static: no source file of a
//! control-path crate names the constant, the service string or the truth payload types, and
//! none of them depends on field-sim (where the truth comes from) outside its tests.

use std::path::Path;

use latency_tests::workspace_root;

const CONTROL_PATH: &[&str] = &["vision", "strategy", "control", "srp-tx"];

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_control_path_source_names_the_ground_truth() {
    let forbidden = [
        "GROUND_TRUTH",
        shared_types::services::GROUND_TRUTH,
        "GroundTruth",
        "TruthRobot",
        "TruthBall",
    ];
    let mut checked = 0;
    for krate in CONTROL_PATH {
        let mut files = Vec::new();
        rust_files(
            &workspace_root().join("services").join(krate).join("src"),
            &mut files,
        );
        assert!(!files.is_empty(), "{krate} has sources");
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            for word in forbidden {
                assert!(!text.contains(word), "{} names {word}", f.display());
            }
            checked += 1;
        }
    }
    assert!(checked >= 8);
}

#[test]
fn no_control_path_crate_depends_on_the_simulator() {
    for krate in CONTROL_PATH {
        let manifest = std::fs::read_to_string(
            workspace_root()
                .join("services")
                .join(krate)
                .join("Cargo.toml"),
        )
        .unwrap();
        let deps = manifest
            .split("[dependencies]")
            .nth(1)
            .unwrap_or("")
            .split("\n[")
            .next()
            .unwrap_or("");
        assert!(!deps.contains("field-sim"), "{krate} depends on field-sim");
    }
}
