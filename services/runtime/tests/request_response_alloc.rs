//! A server polled from a loop allocates nothing while no request waits, and one block per
//! request it hands out (iceoryx2 0.10's loan counter); responding allocates nothing. Alone
//! in its test binary, so that no other test's allocations are counted.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use runtime::ipc::Ipc;
use shared_types::services as names;
use shared_types::{FaultKind, FaultRequest, FaultResponse};

#[global_allocator]
static ALLOC: runtime::alloc::CountingAlloc = runtime::alloc::CountingAlloc;

fn request(id: u64) -> FaultRequest {
    FaultRequest {
        id,
        duration_ms: 100,
        param: 0,
        kind: FaultKind::LinkDrop as u8,
        robot: 0,
        _reserved: [0; 6],
    }
}

#[test]
fn polling_a_server_with_nothing_waiting_does_not_allocate() {
    const SERVED: u64 = 50;
    let prefix = format!("rralloc{}", std::process::id());
    runtime::ipc::remove_stack_resources(&prefix);
    let ipc = Ipc::new(&prefix, "server").unwrap();
    let server = ipc
        .server::<FaultRequest, FaultResponse>(names::SIM_FAULTS)
        .unwrap();
    // A client on another thread (its allocations are not counted) sends a first request, so
    // that the server sets up its connection to it, then SERVED more, then stays connected
    // while the idle server is measured.
    let stop = Arc::new(AtomicBool::new(false));
    let client_prefix = prefix.clone();
    let client_stop = stop.clone();
    let client = std::thread::spawn(move || {
        runtime::alloc::exempt_current_thread("test client");
        let ipc = Ipc::new(&client_prefix, "client").unwrap();
        let client = ipc
            .client::<FaultRequest, FaultResponse>(names::SIM_FAULTS)
            .unwrap();
        for id in 0..=SERVED {
            let r = client
                .request(request(id), Duration::from_secs(10))
                .unwrap();
            assert_eq!(r.id, id);
        }
        while !client_stop.load(Ordering::Acquire) {
            std::thread::sleep(Duration::from_millis(1));
        }
    });
    // Allocations in (empty polls, polls that returned a request, responses).
    let serve = |n: u64| {
        let deadline = Instant::now() + Duration::from_secs(10);
        let mut served = 0;
        let mut allocs = [0u64; 3];
        while served < n {
            assert!(Instant::now() < deadline, "requests did not arrive");
            let t0 = runtime::alloc::total_allocs();
            let got = server.next_request().unwrap();
            let t1 = runtime::alloc::total_allocs();
            if let Some(a) = got {
                allocs[1] += t1 - t0;
                let id = a.request().id;
                a.respond(FaultResponse {
                    id,
                    ..FaultResponse::default()
                })
                .unwrap();
                allocs[2] += runtime::alloc::total_allocs() - t1;
                served += 1;
            } else {
                allocs[0] += t1 - t0;
            }
        }
        allocs
    };
    serve(1);
    let [empty, received, responded] = serve(SERVED);
    eprintln!("during {SERVED} requests: {empty} allocations in empty polls, {received} in receiving, {responded} in responding");
    let per_request = (received + responded) as f64 / SERVED as f64;
    for _ in 0..100 {
        assert!(server.next_request().unwrap().is_none());
    }
    let before = runtime::alloc::total_allocs();
    for _ in 0..1000 {
        assert!(server.next_request().unwrap().is_none());
    }
    let idle = runtime::alloc::total_allocs() - before;
    stop.store(true, Ordering::Release);
    client.join().unwrap();
    drop(server);
    drop(ipc);
    runtime::ipc::remove_stack_resources(&prefix);
    eprintln!("server allocations: {per_request} per request served, {idle} in 1000 idle polls");
    assert_eq!(idle, 0, "allocations while polling an idle server");
    assert_eq!(empty, 0, "allocations in empty polls between requests");
    assert_eq!(responded, 0, "allocations in responding");
    // iceoryx2 0.10 allocates a loan counter per request handed out; nothing else may.
    assert!(per_request <= 1.0, "{per_request} allocations per request");
}
