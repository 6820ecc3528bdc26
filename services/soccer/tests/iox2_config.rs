//! iceoryx2's own tools see the stack through the config file `soccer iox2-config` writes.
//!
//! * The shipped `config/iceoryx2.toml` (where `iox2` and any iceoryx2 program started from
//!   the repository root look first) is `soccer iox2-config --prefix soccer`, byte for byte.
//! * For another prefix, iceoryx2's own loader (`Config::from_file`) reads the file back into
//!   the very config the stack's nodes are made with, and a plain iceoryx2 program
//!   (`ipc::Service`, as `iox2` and the Python package use) given it lists that stack's
//!   services and nodes; with iceoryx2's defaults it sees none of them.

use std::path::{Path, PathBuf};
use std::process::Command;

use iceoryx2::node::NodeView as _;
use iceoryx2::prelude::*;
use runtime::ipc::{Ipc, Qos};
use shared_types::GameState;

fn soccer_iox2_config(prefix: &str) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_soccer"))
        .args(["iox2-config", "--prefix", prefix])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "soccer iox2-config --prefix {prefix}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn the_shipped_iceoryx2_toml_is_what_soccer_iox2_config_writes_for_the_default_prefix() {
    let shipped_path = repo_root().join("config/iceoryx2.toml");
    let shipped = std::fs::read_to_string(&shipped_path).unwrap();
    let generated = soccer_iox2_config("soccer");
    assert!(
        shipped == generated,
        "{} is not `soccer iox2-config --prefix soccer`; write it again with\n  \
         target/release/soccer iox2-config --prefix soccer > config/iceoryx2.toml\n\
         --- shipped\n{shipped}\n--- generated\n{generated}",
        shipped_path.display()
    );
    // The default prefix is the stack config's.
    let config =
        runtime::config::StackConfig::load(&repo_root().join("config/stack.toml")).unwrap();
    assert_eq!(config.stack.prefix, "soccer");
}

#[test]
fn a_bad_prefix_is_one_line_and_exit_code_2() {
    let out = Command::new(env!("CARGO_BIN_EXE_soccer"))
        .args(["iox2-config", "--prefix", "a_b"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("invalid stack prefix \"a_b\""), "{err}");
}

fn services_under(config: &Config) -> Vec<(String, String)> {
    let mut found = Vec::new();
    ipc::Service::list(config, |s| {
        found.push((
            s.static_details.name().to_string(),
            format!("{:?}", s.static_details.messaging_pattern()),
        ));
        CallbackProgression::Continue
    })
    .unwrap();
    found
}

fn nodes_under(config: &Config) -> Vec<String> {
    let mut found = Vec::new();
    Node::<ipc::Service>::list(config, |n| {
        if let NodeState::Alive(view) = n {
            if let Some(d) = view.details() {
                found.push(d.name().to_string());
            }
        }
        CallbackProgression::Continue
    })
    .unwrap();
    found
}

/// Removes a test prefix's iceoryx2 files when dropped, a failed assertion included.
struct Cleanup(String);

impl Drop for Cleanup {
    fn drop(&mut self) {
        runtime::ipc::remove_stack_resources(&self.0);
    }
}

#[test]
fn iceoryx2s_own_loader_and_listing_see_a_stack_through_its_prefixs_file() {
    let prefix = format!("iox2cfg{}", std::process::id());
    runtime::ipc::remove_stack_resources(&prefix);
    let _cleanup = Cleanup(prefix.clone());
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("iceoryx2.toml");
    std::fs::write(&file, soccer_iox2_config(&prefix)).unwrap();

    let path = FilePath::new(file.to_str().unwrap().as_bytes()).unwrap();
    let loaded = Config::from_file(&path).unwrap();
    assert!(
        loaded == runtime::ipc::stack_config(&prefix).unwrap(),
        "the file does not load back into the stack's config"
    );
    assert_eq!(
        loaded.global.prefix.to_string(),
        runtime::ipc::resource_prefix(&prefix)
    );

    let node_name = "iox2cfg-probe";
    let service = "soccer/referee/game_state";
    {
        let ipc = Ipc::new(&prefix, node_name).unwrap();
        let publisher = ipc.publisher::<GameState>(service, Qos::STATE).unwrap();
        publisher.publish(GameState::default()).unwrap();

        let services = services_under(&loaded);
        for pattern in ["PublishSubscribe", "Event"] {
            assert!(
                services
                    .iter()
                    .any(|(n, p)| n == service && p.starts_with(pattern)),
                "{service} ({pattern}) not listed under the file of prefix {prefix}: {services:?}"
            );
        }
        let nodes = nodes_under(&loaded);
        assert!(
            nodes.iter().any(|n| n == node_name),
            "node {node_name} not listed under the file of prefix {prefix}: {nodes:?}"
        );

        // iceoryx2's defaults (no file) are another prefix: this stack's node is not there.
        let defaults = Config::default();
        let nodes = nodes_under(&defaults);
        assert!(
            !nodes.iter().any(|n| n == node_name),
            "node {node_name} listed under iceoryx2's default prefix: {nodes:?}"
        );
    }
}
