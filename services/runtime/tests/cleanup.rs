//! Removing a dead stack's iceoryx2 resources leaves nothing behind: its files in /dev/shm
//! and /tmp/iceoryx2, and the folder of each of its nodes, which a killed process never
//! removes (they were found piling up, empty, under /tmp/iceoryx2/nodes after kill -9 tests).

use runtime::ipc::{Ipc, Qos};
use shared_types::RobotCommand;

#[test]
fn a_killed_nodes_files_and_folder_are_removed() {
    let prefix = format!("cleanup{}", std::process::id());
    runtime::ipc::remove_stack_resources(&prefix);
    let ipc = Ipc::new(&prefix, "killed").unwrap();
    let publisher = ipc.publisher::<RobotCommand>("t/cmd", Qos::STATE).unwrap();
    let nodes = std::path::Path::new(runtime::ipc::ICEORYX2_ROOT).join("nodes");
    let folders: Vec<_> = runtime::ipc::stack_resources(&prefix)
        .iter()
        .filter_map(|f| f.parent().filter(|d| d.parent() == Some(nodes.as_path())))
        .map(std::path::Path::to_path_buf)
        .collect();
    assert!(!folders.is_empty(), "the node's folder was found");
    // As kill -9 would: nothing of the node's own teardown runs.
    std::mem::forget((publisher, ipc));

    assert!(runtime::ipc::remove_stack_resources(&prefix) > 0);
    assert_eq!(
        runtime::ipc::stack_resources(&prefix),
        Vec::<std::path::PathBuf>::new()
    );
    let left: Vec<_> = folders.iter().filter(|d| d.exists()).collect();
    assert!(left.is_empty(), "node folders left: {left:?}");
}
