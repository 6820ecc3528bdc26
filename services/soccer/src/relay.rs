//! The observers' relay: the launcher republishes the state an observer reads, so that
//! observers (`soccer top`, the Python examples) never connect to a service process.
//!
//! A subscriber that joins a service mid-run makes that service's publisher set up a
//! connection to it, and the service's notifier rebuild its listener list, both of which
//! allocate inside the service process in its steady state (`soccer top` used to cost
//! field-sim a few hundred allocations). So the relay subscribes to each source once, before
//! any service starts (a service that starts or restarts later connects to it during its
//! own warm-up), and republishes on `soccer/observe/<name without "soccer/">`
//! ([`services::observe`]) with the same payload type and the state services' QoS
//! ([`Qos::STATE`]: history 1, so a late joiner gets the newest sample at once):
//!
//! | source | relay service |
//! |---|---|
//! | `soccer/referee/game_state` (`GameState`) | `soccer/observe/referee/game_state` |
//! | `soccer/vision/detections` (`Detections`) | `soccer/observe/vision/detections` |
//! | `soccer/control/status` (`ControlStatus`) | `soccer/observe/control/status` |
//! | `soccer/sim/telemetry` (`SimTelemetry`) | `soccer/observe/sim/telemetry` |
//! | `soccer/robot/<id>/link` (`LinkStatus`) | `soccer/observe/robot/<id>/link` |
//!
//! Every [`PERIOD_NS`] (20 Hz) the relay thread takes the newest sample of each source and
//! republishes it if it is new since the last tick: a relay service runs at its source's
//! rate up to 20 Hz (game state, telemetry and link status 10 Hz; control status and
//! detections 20 Hz) and falls silent with its source (its history keeps the last sample).
//! The tick allocates nothing once its connections exist; an observer joining or leaving a
//! relay service costs the launcher (not a service) the connection it sets up.

use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;

use anyhow::Context as _;
use runtime::config::StackConfig;
use runtime::ipc::{Ipc, IpcError, Publisher, Qos, Subscriber, ZeroCopySend};
use runtime::looping::Periodic;
use shared_types::services;
use shared_types::{ControlStatus, Detections, GameState, LinkStatus, SimTelemetry};

/// The relay's tick: 20 Hz.
pub const PERIOD_NS: u64 = 50_000_000;
/// The relay's iceoryx2 node (a second node of the launcher's process).
pub const NODE: &str = "soccer-relay";

/// One source and its relay service.
struct Pipe<T: Debug + Copy + ZeroCopySend + 'static> {
    from: Subscriber<T>,
    to: Publisher<T>,
}

impl<T: Debug + Copy + ZeroCopySend + 'static> Pipe<T> {
    /// Subscribes to `name` (with the QoS its publisher creates it with) and publishes its
    /// relay service.
    fn open(ipc: &Ipc, name: &str, source: Qos) -> Result<Pipe<T>, IpcError> {
        Ok(Pipe {
            from: ipc.subscriber(name, source)?,
            to: ipc.publisher(&services::observe(name), Qos::STATE)?,
        })
    }

    /// Republishes the source's newest sample if one arrived since the last pump; true if
    /// it did. A failed receive or publish is skipped: the next tick tries again.
    fn pump(&self) -> bool {
        match self.from.latest() {
            Ok(Some((v, _))) => self.to.publish(v).is_ok(),
            _ => false,
        }
    }
}

/// Every pipe of the relay, for the robots of a config.
pub struct Pipes {
    game: Pipe<GameState>,
    detections: Pipe<Detections>,
    control: Pipe<ControlStatus>,
    telemetry: Pipe<SimTelemetry>,
    links: Vec<Pipe<LinkStatus>>,
}

impl Pipes {
    /// Subscribes to every source and creates every relay service, on `ipc`.
    pub fn open(ipc: &Ipc, robots: &[u8]) -> Result<Pipes, IpcError> {
        let links = robots
            .iter()
            .map(|&id| Pipe::open(ipc, &services::link_status(id), Qos::STATE))
            .collect::<Result<_, _>>()?;
        Ok(Pipes {
            game: Pipe::open(ipc, services::GAME_STATE, Qos::STATE)?,
            detections: Pipe::open(ipc, services::DETECTIONS, Qos::STREAM)?,
            control: Pipe::open(ipc, services::CONTROL_STATUS, Qos::STATE)?,
            telemetry: Pipe::open(ipc, services::SIM_TELEMETRY, Qos::STATE)?,
            links,
        })
    }

    /// One tick: republishes each source's newest sample where a new one arrived; returns
    /// how many were republished. Allocates nothing once the connections exist.
    pub fn pump(&self) -> usize {
        let mut n = usize::from(self.game.pump())
            + usize::from(self.detections.pump())
            + usize::from(self.control.pump())
            + usize::from(self.telemetry.pump());
        for l in &self.links {
            n += usize::from(l.pump());
        }
        n
    }
}

/// The relay thread of a launcher; stopped (and its ports closed) when dropped.
pub struct Relay {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<u64>>,
}

impl Relay {
    /// Starts the relay for `config`'s stack and returns once its subscriptions exist. Call
    /// it before any service starts, and drop it only after they have stopped: the relay
    /// joining or leaving a service while that service is in its steady state would cost
    /// it allocations, which is what the relay is for avoiding.
    pub fn start(config: &StackConfig) -> anyhow::Result<Relay> {
        let prefix = config.stack.prefix.clone();
        let robots: Vec<u8> = config.robots.iter().map(|r| r.id).collect();
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::sync_channel::<Result<(), String>>(1);
        let stopping = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("relay".into())
            .spawn(move || {
                let opened = Ipc::new(&prefix, NODE)
                    .and_then(|ipc| Pipes::open(&ipc, &robots).map(|p| (ipc, p)));
                let (_ipc, pipes) = match opened {
                    Ok(x) => {
                        let _ = ready_tx.send(Ok(()));
                        x
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e.to_string()));
                        return 0;
                    }
                };
                let mut relayed = 0u64;
                let mut tick = Periodic::new(PERIOD_NS);
                while !stopping.load(Ordering::Relaxed) {
                    tick.wait();
                    relayed += pipes.pump() as u64;
                }
                relayed
            })
            .context("cannot start the observers' relay thread")?;
        let relay = Relay {
            stop,
            thread: Some(thread),
        };
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(relay),
            Ok(Err(e)) => Err(anyhow::anyhow!("the observers' relay: {e}")),
            Err(_) => Err(anyhow::anyhow!(
                "the observers' relay thread ended at start"
            )),
        }
    }

    /// Stops the relay and returns how many samples it republished.
    pub fn stop(mut self) -> u64 {
        self.halt()
    }

    fn halt(&mut self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().and_then(|t| t.join().ok()).unwrap_or(0)
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.halt();
    }
}
