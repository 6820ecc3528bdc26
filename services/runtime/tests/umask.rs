//! With the stack's umask (077), everything a process creates is owner-only: plain files and
//! folders, and iceoryx2's files in /dev/shm and /tmp/iceoryx2 for a node with publishers,
//! subscribers, events and a request-response server and client. Alone in its test binary,
//! because the umask is the whole process's.

use std::os::unix::fs::PermissionsExt;

use runtime::ipc::{Ipc, Qos};
use shared_types::{FaultRequest, FaultResponse, RobotCommand};

fn mode(p: &std::path::Path) -> u32 {
    std::fs::symlink_metadata(p).unwrap().permissions().mode() & 0o7777
}

#[test]
fn everything_a_stack_process_creates_is_owner_only() {
    runtime::security::set_private_umask();
    let t = tempfile::tempdir().unwrap();
    let file = t.path().join("f");
    std::fs::write(&file, b"x").unwrap();
    assert_eq!(mode(&file), 0o600);
    let dir = t.path().join("d");
    std::fs::create_dir(&dir).unwrap();
    assert_eq!(mode(&dir), 0o700);

    let prefix = format!("umask{}", std::process::id());
    runtime::ipc::remove_stack_resources(&prefix);
    let ipc = Ipc::new(&prefix, "p").unwrap();
    let _p = ipc.publisher::<RobotCommand>("t/cmd", Qos::STATE).unwrap();
    let _s = ipc.subscriber::<RobotCommand>("t/cmd", Qos::STATE).unwrap();
    let _f = ipc.frame_publisher("t/frame", 4096).unwrap();
    let _server = ipc.server::<FaultRequest, FaultResponse>("t/rr").unwrap();
    let _client = ipc.client::<FaultRequest, FaultResponse>("t/rr").unwrap();
    let mut files = runtime::ipc::stack_resources(&prefix);
    // The node's own folders (named by node id) hold its monitoring files.
    files.extend(files.clone().iter().filter_map(|f| {
        let parent = f.parent()?;
        (parent.parent()? == std::path::Path::new("/tmp/iceoryx2/nodes"))
            .then(|| parent.to_path_buf())
    }));
    files.sort();
    files.dedup();
    assert!(
        files.iter().any(|f| f.is_dir()),
        "the node's folder was found: {files:?}"
    );
    let modes: Vec<(String, u32)> = files
        .iter()
        .map(|p| (p.display().to_string(), mode(p)))
        .collect();
    drop((_p, _s, _f, _server, _client, ipc));
    runtime::ipc::remove_stack_resources(&prefix);
    assert!(modes.len() > 10, "{modes:?}");
    let open: Vec<_> = modes.iter().filter(|(_, m)| m & 0o077 != 0).collect();
    assert!(open.is_empty(), "files open to group or others: {open:?}");
}
