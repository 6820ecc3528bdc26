//! Request-response ports (`Ipc::server` / `Ipc::client`): a round trip across two nodes, no
//! server, no answer, mismatched payload types. Every test runs in its own stack prefix.
//! (The server's allocations are measured alone in `request_response_alloc.rs`.)

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use runtime::ipc::{Ipc, RequestError};
use shared_types::services as names;
use shared_types::{FaultKind, FaultRequest, FaultResponse, RobotCommand};

/// A stack prefix of this test alone; its files are removed when it drops.
struct Prefix(String);

impl Prefix {
    fn new(test: &str) -> Prefix {
        let p = Prefix(format!("rr{test}{}", std::process::id()));
        runtime::ipc::remove_stack_resources(&p.0);
        p
    }
}

impl Drop for Prefix {
    fn drop(&mut self) {
        runtime::ipc::remove_stack_resources(&self.0);
    }
}

fn request(id: u64) -> FaultRequest {
    FaultRequest {
        id,
        duration_ms: 3000,
        param: 7,
        kind: FaultKind::LinkDrop as u8,
        robot: 2,
        _reserved: [0; 6],
    }
}

/// Runs a server on its own thread and node, answering every request with its id and
/// `param` as the status, until `stop`. Returns once the server exists.
fn spawn_server(prefix: &str, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<u64> {
    let prefix = prefix.to_string();
    let (ready_tx, ready_rx) = mpsc::channel();
    let t = std::thread::spawn(move || {
        let ipc = Ipc::new(&prefix, "server").unwrap();
        let server = ipc
            .server::<FaultRequest, FaultResponse>(names::SIM_FAULTS)
            .unwrap();
        ready_tx.send(()).unwrap();
        let mut served = 0;
        while !stop.load(Ordering::Acquire) {
            while let Some(active) = server.next_request().unwrap() {
                let req = active.request();
                active
                    .respond(FaultResponse {
                        id: req.id,
                        applied_ns: 1000 + req.id,
                        status: req.param as u8,
                        _reserved: [0; 7],
                    })
                    .unwrap();
                served += 1;
            }
            std::thread::sleep(Duration::from_micros(100));
        }
        served
    });
    ready_rx.recv().unwrap();
    t
}

#[test]
fn request_gets_the_servers_response() {
    let prefix = Prefix::new("trip");
    let stop = Arc::new(AtomicBool::new(false));
    let server = spawn_server(&prefix.0, stop.clone());
    let ipc = Ipc::new(&prefix.0, "client").unwrap();
    let client = ipc
        .client::<FaultRequest, FaultResponse>(names::SIM_FAULTS)
        .unwrap();
    for id in 1..=20u64 {
        let resp = client.request(request(id), Duration::from_secs(5)).unwrap();
        assert_eq!((resp.id, resp.applied_ns, resp.status), (id, 1000 + id, 7));
    }
    stop.store(true, Ordering::Release);
    assert_eq!(server.join().unwrap(), 20);
}

#[test]
fn no_server_is_reported_at_once() {
    let prefix = Prefix::new("noserver");
    let ipc = Ipc::new(&prefix.0, "client").unwrap();
    let client = ipc
        .client::<FaultRequest, FaultResponse>(names::SIM_FAULTS)
        .unwrap();
    let t0 = Instant::now();
    assert_eq!(
        client.request(request(1), Duration::from_secs(5)),
        Err(RequestError::NoServer)
    );
    assert!(t0.elapsed() < Duration::from_secs(1));
}

#[test]
fn unanswered_request_times_out() {
    let prefix = Prefix::new("timeout");
    let ipc = Ipc::new(&prefix.0, "both").unwrap();
    // A server that never looks at its requests.
    let _server = ipc
        .server::<FaultRequest, FaultResponse>(names::SIM_FAULTS)
        .unwrap();
    let client = ipc
        .client::<FaultRequest, FaultResponse>(names::SIM_FAULTS)
        .unwrap();
    let t0 = Instant::now();
    assert_eq!(
        client.request(request(1), Duration::from_millis(50)),
        Err(RequestError::Timeout { timeout_ms: 50 })
    );
    assert!(t0.elapsed() >= Duration::from_millis(50));
}

#[test]
fn mismatched_payload_types_are_a_clear_error_naming_the_service() {
    let prefix = Prefix::new("mismatch");
    let ipc = Ipc::new(&prefix.0, "good").unwrap();
    let _server = ipc
        .server::<FaultRequest, FaultResponse>(names::SIM_FAULTS)
        .unwrap();
    let other = Ipc::new(&prefix.0, "bad").unwrap();

    let wrong_request = other
        .client::<RobotCommand, FaultResponse>(names::SIM_FAULTS)
        .err()
        .expect("a client with the wrong request type must be refused");
    let wrong_response = other
        .client::<FaultRequest, RobotCommand>(names::SIM_FAULTS)
        .err()
        .expect("a client with the wrong response type must be refused");
    let wrong_server = other
        .server::<FaultResponse, FaultRequest>(names::SIM_FAULTS)
        .err()
        .expect("a server with swapped types must be refused");
    for e in [wrong_request, wrong_response, wrong_server] {
        let msg = e.to_string();
        eprintln!("{msg}");
        assert!(msg.contains(names::SIM_FAULTS), "{msg}");
        assert!(msg.contains("Incompatible"), "{msg}");
    }
    // The service is still usable with the right types.
    assert!(other
        .client::<FaultRequest, FaultResponse>(names::SIM_FAULTS)
        .is_ok());
}

#[test]
fn a_publish_subscribe_service_opened_with_another_payload_is_a_clear_error() {
    let prefix = Prefix::new("pubsub");
    let ipc = Ipc::new(&prefix.0, "p").unwrap();
    let _p = ipc
        .publisher::<FaultRequest>(names::SIM_TELEMETRY, runtime::ipc::Qos::STATE)
        .unwrap();
    let e = ipc
        .subscriber::<RobotCommand>(names::SIM_TELEMETRY, runtime::ipc::Qos::STATE)
        .err()
        .expect("a subscriber with the wrong payload type must be refused");
    let msg = e.to_string();
    assert!(msg.contains(names::SIM_TELEMETRY), "{msg}");
}
