//! The observers' relay in one process, on real iceoryx2 ports: it republishes each source's
//! newest sample once, under `soccer/observe/...`, with the same payload; its tick allocates
//! nothing once its connections exist; and an observer joining the relay costs the sources'
//! publishers nothing (what `latency-tests/tests/observers.rs` shows on the real stack).

use runtime::ipc::{Ipc, Publisher, Qos, Subscriber};
use shared_types::services::{self, observe};
use shared_types::{ControlStatus, Detections, GameState, LinkStatus, SimTelemetry};
use soccer::relay::Pipes;
use test_support::heap_ops;

#[global_allocator]
static ALLOC: test_support::ThreadCounting = test_support::ThreadCounting;

const ROBOTS: [u8; 2] = [0, 3];

/// The services' side: one publisher per source, as the service processes create them.
struct Sources {
    game: Publisher<GameState>,
    detections: Publisher<Detections>,
    control: Publisher<ControlStatus>,
    telemetry: Publisher<SimTelemetry>,
    links: Vec<Publisher<LinkStatus>>,
    _ipc: Ipc,
}

impl Sources {
    fn new(prefix: &str) -> Sources {
        let ipc = Ipc::new(prefix, "sources").unwrap();
        Sources {
            game: ipc.publisher(services::GAME_STATE, Qos::STATE).unwrap(),
            detections: ipc.publisher(services::DETECTIONS, Qos::STREAM).unwrap(),
            control: ipc.publisher(services::CONTROL_STATUS, Qos::STATE).unwrap(),
            telemetry: ipc.publisher(services::SIM_TELEMETRY, Qos::STATE).unwrap(),
            links: ROBOTS
                .iter()
                .map(|&id| {
                    ipc.publisher(&services::link_status(id), Qos::STATE)
                        .unwrap()
                })
                .collect(),
            _ipc: ipc,
        }
    }

    /// One sample of each, stamped `t`.
    fn publish(&self, t: u64) {
        self.game
            .publish(GameState {
                t_ns: t,
                ..GameState::default()
            })
            .unwrap();
        let mut d = Detections::default();
        d.stamp.frame_no = t;
        self.detections.publish(d).unwrap();
        self.control
            .publish(ControlStatus {
                t_ns: t,
                ..ControlStatus::default()
            })
            .unwrap();
        self.telemetry
            .publish(SimTelemetry {
                t_ns: t,
                ..SimTelemetry::default()
            })
            .unwrap();
        for (p, &id) in self.links.iter().zip(&ROBOTS) {
            p.publish(LinkStatus {
                t_ns: t,
                robot_id: id,
                ..LinkStatus::default()
            })
            .unwrap();
        }
    }
}

/// An observer of every relay service.
struct Observer {
    game: Subscriber<GameState>,
    detections: Subscriber<Detections>,
    control: Subscriber<ControlStatus>,
    telemetry: Subscriber<SimTelemetry>,
    links: Vec<Subscriber<LinkStatus>>,
    _ipc: Ipc,
}

impl Observer {
    fn new(prefix: &str, name: &str) -> Observer {
        let ipc = Ipc::new(prefix, name).unwrap();
        Observer {
            game: ipc
                .subscriber(&observe(services::GAME_STATE), Qos::STATE)
                .unwrap(),
            detections: ipc
                .subscriber(&observe(services::DETECTIONS), Qos::STATE)
                .unwrap(),
            control: ipc
                .subscriber(&observe(services::CONTROL_STATUS), Qos::STATE)
                .unwrap(),
            telemetry: ipc
                .subscriber(&observe(services::SIM_TELEMETRY), Qos::STATE)
                .unwrap(),
            links: ROBOTS
                .iter()
                .map(|&id| {
                    ipc.subscriber(&observe(&services::link_status(id)), Qos::STATE)
                        .unwrap()
                })
                .collect(),
            _ipc: ipc,
        }
    }

    /// Every sample's stamp of each relay service since the last call, in the order game,
    /// detections, control, telemetry, then the links.
    fn stamps(&self) -> Vec<Vec<u64>> {
        fn all<T: std::fmt::Debug + Copy + runtime::ipc::ZeroCopySend>(
            s: &Subscriber<T>,
            stamp: impl Fn(&T) -> u64,
        ) -> Vec<u64> {
            let mut v = Vec::new();
            while let Some(x) = s.next().unwrap() {
                v.push(stamp(&x));
            }
            v
        }
        let mut out = vec![
            all(&self.game, |g| g.t_ns),
            all(&self.detections, |d| d.stamp.frame_no),
            all(&self.control, |c| c.t_ns),
            all(&self.telemetry, |t| t.t_ns),
        ];
        for (s, &id) in self.links.iter().zip(&ROBOTS) {
            out.push(all(s, |l| {
                assert_eq!(l.robot_id, id, "robot {id}'s link carries its own status");
                l.t_ns
            }));
        }
        out
    }
}

#[test]
fn the_relay_republishes_the_newest_sample_once_and_its_tick_allocates_nothing() {
    let prefix = format!("relayunit{}", std::process::id());
    // The relay subscribes before the services publish, as `soccer run` starts it.
    let relay_ipc = Ipc::new(&prefix, "soccer-relay").unwrap();
    let pipes = Pipes::open(&relay_ipc, &ROBOTS).unwrap();
    let sources = Sources::new(&prefix);
    let observer = Observer::new(&prefix, "observer");
    let n = 4 + ROBOTS.len();

    // Nothing published yet: nothing relayed.
    assert_eq!(pipes.pump(), 0);
    // Three samples of each source between two ticks: the newest is relayed, once.
    for t in 1..=3 {
        sources.publish(t);
    }
    assert_eq!(pipes.pump(), n);
    assert_eq!(observer.stamps(), vec![vec![3]; n]);
    assert_eq!(pipes.pump(), 0, "nothing new, nothing relayed");
    assert_eq!(observer.stamps(), vec![Vec::<u64>::new(); n]);

    // Warm-up, then the tick is measured.
    for t in 4..20 {
        sources.publish(t);
        pipes.pump();
        observer.stamps();
    }
    let mut relayed = 0;
    let mut ops = test_support::HeapOps::default();
    for t in 20..120 {
        sources.publish(t);
        let (r, o) = heap_ops(|| pipes.pump());
        relayed += r;
        ops.allocs += o.allocs;
        ops.frees += o.frees;
    }
    assert_eq!(relayed, 100 * n);
    assert_eq!(ops.total(), 0, "the relay's tick: {ops:?}");
    let seen = observer.stamps();
    assert!(
        seen.iter().all(|s| s.last() == Some(&119) && s.len() <= 4),
        "the newest, and at most a buffer of 4: {seen:?}"
    );

    // A late observer: it gets the newest sample (history 1) once the relay next
    // publishes, and the sources' publishers do not notice it.
    let late = Observer::new(&prefix, "late-observer");
    let ((), ops) = heap_ops(|| {
        for t in 120..220 {
            sources.publish(t);
        }
    });
    assert_eq!(
        ops.total(),
        0,
        "the sources, with an observer joined: {ops:?}"
    );
    // The relay (the launcher) pays for the connection instead.
    let (relayed, ops) = heap_ops(|| pipes.pump());
    assert_eq!(relayed, n);
    assert!(
        ops.allocs > 0,
        "the relay connects the late observer: {ops:?}"
    );
    let seen = late.stamps();
    assert!(seen.iter().all(|s| s.last() == Some(&219)), "{seen:?}");
    // The observer leaving costs the sources nothing either.
    drop(late);
    let ((), ops) = heap_ops(|| sources.publish(220));
    assert_eq!(
        ops.total(),
        0,
        "the sources, after an observer left: {ops:?}"
    );
    // The relay's first tick after it tidies up; then its tick allocates nothing again.
    pipes.pump();
    let mut ops = test_support::HeapOps::default();
    for t in 221..321 {
        sources.publish(t);
        let (_, o) = heap_ops(|| pipes.pump());
        ops.allocs += o.allocs;
        ops.frees += o.frees;
    }
    assert_eq!(
        ops.total(),
        0,
        "the relay's tick after an observer left: {ops:?}"
    );

    drop((observer, sources, pipes, relay_ipc));
    runtime::ipc::remove_stack_resources(&prefix);
}
