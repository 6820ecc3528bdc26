//! The iceoryx2 node and the typed ports the services use.
//!
//! * One [`Ipc`] per process: an iceoryx2 node whose resource prefix isolates one stack from
//!   another (two stacks with different prefixes never see each other's services).
//! * [`Publisher`] / [`Subscriber`]: publish-subscribe of a fixed-size payload, each paired
//!   with an event service of the same name, so a subscriber can sleep until data arrives
//!   ([`Subscriber::wait`]) instead of polling.
//! * [`FramePublisher`] / [`FrameSubscriber`]: camera frames as a loaned `[u8]` slice with a
//!   [`FrameHeader`] user header, zero-copy.
//! * [`QuietSubscriber`] / [`QuietFrameSubscriber`]: the same without a listener, for a poller
//!   that must cost the publishers nothing (the recorder).
//! * [`Server`] / [`Client`]: request-response of fixed-size payloads. The server polls
//!   ([`Server::next_request`], never blocks) from inside a loop and answers each
//!   [`ActiveRequest`]; the client sends one request and waits for its answer
//!   ([`Client::request`], blocking with a timeout), for tools outside the loops.
//!
//! Service quality of service is fixed here, per kind of service, so that whichever process
//! creates a service first creates it the same way.

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use shared_types::FrameHeader;

use crate::stack_service::Service as StackService;

mod quiet;
pub use quiet::{QuietFrameSubscriber, QuietSubscriber};

/// The bound of every payload type (iceoryx2's), for code generic over the ports' payload.
pub use iceoryx2::prelude::ZeroCopySend;

/// The iceoryx2 resource prefix of a stack named `stack_prefix`: every file the stack
/// creates in /dev/shm and /tmp/iceoryx2 starts with it. Stack prefixes cannot contain
/// `_`, so the prefix of stack `a` never matches the files of stack `a_b`.
pub fn resource_prefix(stack_prefix: &str) -> String {
    format!("iox2_{stack_prefix}_")
}

/// The iceoryx2 config every process of the stack `stack_prefix` creates its node with:
/// iceoryx2's defaults with the global prefix set to [`resource_prefix`]. The only place that
/// config is made; `soccer iox2-config` writes it out ([`stack_config_toml`]) for iceoryx2's
/// own tools, which read it from `config/iceoryx2.toml`.
pub fn stack_config(stack_prefix: &str) -> Result<Config, IpcError> {
    let prefix_err = || IpcError::Prefix {
        prefix: stack_prefix.to_string(),
    };
    if stack_prefix.is_empty()
        || !stack_prefix
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-')
    {
        return Err(prefix_err());
    }
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(resource_prefix(stack_prefix).as_bytes()).map_err(|_| prefix_err())?;
    Ok(config)
}

/// [`stack_config`] as an iceoryx2 config file: the whole config, serialised as iceoryx2
/// serialises its own (`iox2 config generate`: TOML, every key), after a comment that names
/// the prefix and the command that wrote it. `Config::from_file` of it gives back
/// [`stack_config`] exactly (`services/soccer/tests/iox2_config.rs`).
pub fn stack_config_toml(stack_prefix: &str) -> Result<String, IpcError> {
    let config = stack_config(stack_prefix)?;
    let body = toml::to_string_pretty(&config).map_err(|e| IpcError::Config {
        reason: e.to_string(),
    })?;
    Ok(format!(
        "# iceoryx2's config for the soccer stack with prefix {stack_prefix:?} (resource prefix\n\
         # {:?}): what every process of that stack creates its node with. Written by\n\
         # `soccer iox2-config --prefix {stack_prefix}`; do not edit: change\n\
         # runtime::ipc::stack_config and write it again.\n\n{body}",
        resource_prefix(stack_prefix)
    ))
}

/// Errors while setting up IPC. Each names the service or node concerned and carries
/// iceoryx2's reason.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The stack prefix is not a valid file-name prefix.
    #[error("invalid stack prefix {prefix:?}: only letters, digits and '-' are allowed")]
    Prefix {
        /// The prefix given.
        prefix: String,
    },
    /// The iceoryx2 config could not be serialised.
    #[error("cannot write the iceoryx2 config: {reason}")]
    Config {
        /// The serialiser's reason.
        reason: String,
    },
    /// The node could not be created.
    #[error("cannot create iceoryx2 node {name:?}: {reason}")]
    Node {
        /// Node name.
        name: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// A service could not be opened or created (for example: it exists with another
    /// payload type, or it is full).
    #[error("cannot open service {service:?}: {reason}")]
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Every publisher the service allows at once is in use.
    #[error("service {service:?} allows {limit} publishers at once and all are in use")]
    TooManyPublishers {
        /// Service name.
        service: String,
        /// The service's limit.
        limit: usize,
    },
    /// A port could not be created.
    #[error("cannot create a port on service {service:?}: {reason}")]
    Port {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
}

fn port_error(service: &str, e: impl Debug) -> IpcError {
    IpcError::Port {
        service: service.to_string(),
        reason: format!("{e:?}"),
    }
}

/// A failure of a port operation in a steady-state loop. `Copy` and allocation-free, so a
/// loop can count it and go on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PortError {
    /// No sample could be loaned (all loaned or out of memory).
    #[error("loan failed")]
    Loan,
    /// The sample could not be delivered.
    #[error("send failed")]
    Send,
    /// Receiving failed (the connection is corrupted).
    #[error("receive failed")]
    Receive,
    /// The frame does not fit the service's maximum slice length.
    #[error("frame too large")]
    TooLarge,
}

/// Why [`Client::request`] got no response. `Copy` and allocation-free.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// No request could be loaned (too many requests in flight).
    #[error("request loan failed")]
    Loan,
    /// The request could not be sent.
    #[error("request send failed")]
    Send,
    /// No server was connected to receive the request (is the serving process running?).
    #[error("no server is serving this service")]
    NoServer,
    /// Receiving the response failed (the connection is corrupted).
    #[error("receiving the response failed")]
    Receive,
    /// No response arrived within the timeout.
    #[error("no response within {timeout_ms} ms")]
    Timeout {
        /// The timeout, ms.
        timeout_ms: u64,
    },
}

/// Limits of every request-response service, fixed here so that server and client create
/// and open it alike.
mod rr_qos {
    /// Servers at once (a restarted server may overlap its dead predecessor briefly).
    pub const MAX_SERVERS: usize = 2;
    /// Clients at once.
    pub const MAX_CLIENTS: usize = 4;
    /// Requests a client may have in flight.
    pub const MAX_ACTIVE_REQUESTS_PER_CLIENT: usize = 4;
    /// Requests a client may hold loaned before sending.
    pub const MAX_LOANED_REQUESTS: usize = 2;
    /// Responses buffered per request.
    pub const MAX_RESPONSE_BUFFER: usize = 2;
    /// Nodes at once (server and client processes, with restarts).
    pub const MAX_NODES: usize = 8;
}

/// How long [`Client::request`] sleeps between looks at the response.
const RESPONSE_POLL: Duration = Duration::from_micros(200);

/// Quality of service of a publish-subscribe service.
#[derive(Debug, Clone, Copy)]
pub struct Qos {
    /// Samples a subscriber buffers before the oldest is overwritten.
    pub buffer: usize,
    /// Samples a late subscriber receives on connecting.
    pub history: usize,
    /// Publishers at once (a restarted process may overlap its dead predecessor briefly).
    pub max_publishers: usize,
    /// Subscribers at once.
    pub max_subscribers: usize,
    /// Processes (nodes) with the service open at once.
    pub max_nodes: usize,
}

impl Qos {
    /// State-like data (game state, link status): the newest value matters.
    pub const STATE: Qos = Qos {
        buffer: 4,
        history: 1,
        max_publishers: 2,
        max_subscribers: 8,
        max_nodes: 20,
    };
    /// Streamed data (detections, commands, truth): a small buffer for a briefly slow reader.
    pub const STREAM: Qos = Qos {
        buffer: 8,
        history: 0,
        max_publishers: 2,
        max_subscribers: 8,
        max_nodes: 20,
    };

    /// Requests from many senders to a few receivers (the emergency stop): up to `senders`
    /// publishers at once, each its own process.
    pub const fn many_senders(senders: usize) -> Qos {
        Qos {
            buffer: 8,
            history: 0,
            max_publishers: senders,
            max_subscribers: 16,
            max_nodes: senders + 16,
        }
    }
}

/// One process's iceoryx2 node.
pub struct Ipc {
    node: Node<StackService>,
}

impl Ipc {
    /// Creates the node `process_name` in the stack `stack_prefix`, and removes the
    /// resources of dead nodes of this stack (a crashed predecessor).
    pub fn new(stack_prefix: &str, process_name: &str) -> Result<Ipc, IpcError> {
        let config = stack_config(stack_prefix)?;
        let node_err = |reason: String| IpcError::Node {
            name: process_name.to_string(),
            reason,
        };
        let name = NodeName::new(process_name).map_err(|e| node_err(format!("{e:?}")))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<StackService>()
            .map_err(|e| node_err(format!("{e:?}")))?;
        node.try_cleanup_dead_nodes();
        restrict_global_segment(stack_prefix)
            .and_then(|()| restrict_node_dir(node.id().value()))
            .map_err(|reason| IpcError::Node {
                name: process_name.to_string(),
                reason,
            })?;
        Ok(Ipc { node })
    }

    fn service_name(name: &str) -> Result<ServiceName, IpcError> {
        ServiceName::new(name).map_err(|e| IpcError::Service {
            service: name.to_string(),
            reason: format!("{e:?}"),
        })
    }

    fn event(
        &self,
        name: &str,
        qos: Qos,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<StackService>, IpcError> {
        self.node
            .service_builder(&Self::service_name(name)?)
            .event()
            .max_notifiers(qos.max_publishers.max(4))
            .max_listeners(16)
            .max_nodes(qos.max_nodes + 16)
            .open_or_create()
            .map_err(|e| IpcError::Service {
                service: format!("{name} (event)"),
                reason: format!("{e:?}"),
            })
    }

    fn pubsub<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        name: &str,
        qos: Qos,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<StackService, T, ()>,
        IpcError,
    > {
        self.node
            .service_builder(&Self::service_name(name)?)
            .publish_subscribe::<T>()
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .max_nodes(qos.max_nodes)
            .subscriber_max_buffer_size(qos.buffer)
            .subscriber_max_borrowed_samples(2)
            .history_size(qos.history)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| IpcError::Service {
                service: name.to_string(),
                reason: format!("{e:?}"),
            })
    }

    fn notifier(&self, name: &str, qos: Qos) -> Result<Notifier<StackService>, IpcError> {
        self.event(name, qos)?
            .notifier_builder()
            .create()
            .map_err(|e| port_error(name, e))
    }

    fn listener(&self, name: &str, qos: Qos) -> Result<Listener<StackService>, IpcError> {
        self.event(name, qos)?
            .listener_builder()
            .create()
            .map_err(|e| port_error(name, e))
    }

    /// A publisher of `T` on `name`, with its notifier.
    pub fn publisher<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        name: &str,
        qos: Qos,
    ) -> Result<Publisher<T>, IpcError> {
        let factory = self.pubsub::<T>(name, qos)?;
        let port = factory
            .publisher_builder()
            .max_loaned_samples(2)
            .create()
            .map_err(|e| match e {
                iceoryx2::port::publisher::PublisherCreateError::ExceedsMaxSupportedPublishers => {
                    IpcError::TooManyPublishers {
                        service: name.to_string(),
                        limit: factory.static_config().max_publishers(),
                    }
                }
                other => port_error(name, other),
            })?;
        let notifier = self.notifier(name, qos)?;
        Ok(Publisher { port, notifier })
    }

    /// A subscriber of `T` on `name`, with its listener.
    pub fn subscriber<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        name: &str,
        qos: Qos,
    ) -> Result<Subscriber<T>, IpcError> {
        let port = self
            .pubsub::<T>(name, qos)?
            .subscriber_builder()
            .buffer_size(qos.buffer)
            .create()
            .map_err(|e| port_error(name, e))?;
        let listener = self.listener(name, qos)?;
        Ok(Subscriber { port, listener })
    }

    fn request_response<Req, Resp>(
        &self,
        name: &str,
    ) -> Result<
        iceoryx2::service::port_factory::request_response::PortFactory<
            StackService,
            Req,
            (),
            Resp,
            (),
        >,
        IpcError,
    >
    where
        Req: Debug + Copy + ZeroCopySend + 'static,
        Resp: Debug + Copy + ZeroCopySend + 'static,
    {
        self.node
            .service_builder(&Self::service_name(name)?)
            .request_response::<Req, Resp>()
            .max_servers(rr_qos::MAX_SERVERS)
            .max_clients(rr_qos::MAX_CLIENTS)
            .max_nodes(rr_qos::MAX_NODES)
            .max_active_requests_per_client(rr_qos::MAX_ACTIVE_REQUESTS_PER_CLIENT)
            .max_loaned_requests(rr_qos::MAX_LOANED_REQUESTS)
            .max_response_buffer_size(rr_qos::MAX_RESPONSE_BUFFER)
            .enable_safe_overflow_for_requests(true)
            .enable_safe_overflow_for_responses(true)
            .enable_fire_and_forget_requests(false)
            .open_or_create()
            .map_err(|e| IpcError::Service {
                service: name.to_string(),
                reason: format!("{e:?}"),
            })
    }

    /// The server of the request-response service `name`: receives `Req`, answers `Resp`.
    /// A service of that name that exists with other payload types is an
    /// [`IpcError::Service`] naming it.
    pub fn server<Req, Resp>(&self, name: &str) -> Result<Server<Req, Resp>, IpcError>
    where
        Req: Debug + Copy + ZeroCopySend + 'static,
        Resp: Debug + Copy + ZeroCopySend + 'static,
    {
        let port = self
            .request_response::<Req, Resp>(name)?
            .server_builder()
            .max_loaned_responses_per_request(1)
            .create()
            .map_err(|e| port_error(name, e))?;
        Ok(Server { port })
    }

    /// A client of the request-response service `name`: sends `Req`, receives `Resp`.
    /// A service of that name that exists with other payload types is an
    /// [`IpcError::Service`] naming it.
    pub fn client<Req, Resp>(&self, name: &str) -> Result<Client<Req, Resp>, IpcError>
    where
        Req: Debug + Copy + ZeroCopySend + 'static,
        Resp: Debug + Copy + ZeroCopySend + 'static,
    {
        let port = self
            .request_response::<Req, Resp>(name)?
            .client_builder()
            .max_active_requests(rr_qos::MAX_ACTIVE_REQUESTS_PER_CLIENT)
            .create()
            .map_err(|e| port_error(name, e))?;
        Ok(Client { port })
    }

    fn frame_service(
        &self,
        name: &str,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<
            StackService,
            [u8],
            FrameHeader,
        >,
        IpcError,
    > {
        self.node
            .service_builder(&Self::service_name(name)?)
            .publish_subscribe::<[u8]>()
            .user_header::<FrameHeader>()
            .max_publishers(2)
            .max_subscribers(4)
            .subscriber_max_buffer_size(quiet::FRAME_BUFFER)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| IpcError::Service {
                service: name.to_string(),
                reason: format!("{e:?}"),
            })
    }

    /// The camera-frame publisher on `name`, for frames of up to `max_bytes`.
    pub fn frame_publisher(
        &self,
        name: &str,
        max_bytes: usize,
    ) -> Result<FramePublisher, IpcError> {
        let port = self
            .frame_service(name)?
            .publisher_builder()
            .initial_max_slice_len(max_bytes)
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| port_error(name, e))?;
        let notifier = self.notifier(name, Qos::STREAM)?;
        Ok(FramePublisher {
            port,
            notifier,
            max_bytes,
        })
    }

    /// The camera-frame subscriber on `name`.
    pub fn frame_subscriber(&self, name: &str) -> Result<FrameSubscriber, IpcError> {
        let port = self
            .frame_service(name)?
            .subscriber_builder()
            .buffer_size(quiet::FRAME_BUFFER)
            .create()
            .map_err(|e| port_error(name, e))?;
        let listener = self.listener(name, Qos::STREAM)?;
        Ok(FrameSubscriber { port, listener })
    }
}

/// Publishes `T` and wakes the subscribers' listeners.
pub struct Publisher<T: Debug + Copy + ZeroCopySend + 'static> {
    port: iceoryx2::port::publisher::Publisher<StackService, T, ()>,
    notifier: Notifier<StackService>,
}

impl<T: Debug + Copy + ZeroCopySend + 'static> Publisher<T> {
    /// Writes `value` into a loaned sample, sends it and notifies. Returns the number of
    /// subscribers reached.
    pub fn publish(&self, value: T) -> Result<usize, PortError> {
        let sample = self.port.loan_uninit().map_err(|_| PortError::Loan)?;
        let reached = sample
            .write_payload(value)
            .send()
            .map_err(|_| PortError::Send)?;
        // A failed wake-up is not a lost sample: the subscriber's deadline still reads it.
        let _ = self.notifier.notify();
        Ok(reached)
    }
}

/// Receives `T`; can sleep until a publisher notifies.
pub struct Subscriber<T: Debug + Copy + ZeroCopySend + 'static> {
    port: iceoryx2::port::subscriber::Subscriber<StackService, T, ()>,
    listener: Listener<StackService>,
}

impl<T: Debug + Copy + ZeroCopySend + 'static> Subscriber<T> {
    /// The next buffered sample, oldest first.
    pub fn next(&self) -> Result<Option<T>, PortError> {
        match self.port.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(_) => Err(PortError::Receive),
        }
    }

    /// Drains the buffer and returns the newest sample and how many older ones were skipped.
    pub fn latest(&self) -> Result<Option<(T, u32)>, PortError> {
        let mut newest = None;
        let mut skipped = 0u32;
        while let Some(v) = self.next()? {
            if newest.is_some() {
                skipped += 1;
            }
            newest = Some(v);
        }
        Ok(newest.map(|v| (v, skipped)))
    }

    /// Sleeps until a publisher notifies or `timeout` passes (to the microsecond: see
    /// [`wait_for_event`]). True if woken by a notification.
    pub fn wait(&self, timeout: Duration) -> bool {
        wait_for_event(&self.listener, timeout)
    }
}

/// Serves a request-response service from inside a loop: [`Server::next_request`] never
/// blocks, and once the connections to the clients exist, polling with no request waiting
/// allocates nothing.
pub struct Server<Req, Resp>
where
    Req: Debug + Copy + ZeroCopySend + 'static,
    Resp: Debug + Copy + ZeroCopySend + 'static,
{
    port: iceoryx2::port::server::Server<StackService, Req, (), Resp, ()>,
}

impl<Req, Resp> Server<Req, Resp>
where
    Req: Debug + Copy + ZeroCopySend + 'static,
    Resp: Debug + Copy + ZeroCopySend + 'static,
{
    /// The oldest waiting request, if any; never blocks. Answer it with
    /// [`ActiveRequest::respond`]; dropping it unanswered leaves the client to time out.
    ///
    /// iceoryx2 0.10 allocates one small block (a shared loan counter) for every request it
    /// hands out, and a client joining makes the server set up its connection (allocations);
    /// polling when nothing is waiting allocates nothing.
    pub fn next_request(&self) -> Result<Option<ActiveRequest<Req, Resp>>, PortError> {
        match self.port.receive() {
            Ok(Some(inner)) => Ok(Some(ActiveRequest { inner })),
            Ok(None) => Ok(None),
            Err(_) => Err(PortError::Receive),
        }
    }
}

/// A request received by a [`Server`], waiting for its answer.
pub struct ActiveRequest<Req, Resp>
where
    Req: Debug + Copy + ZeroCopySend + 'static,
    Resp: Debug + Copy + ZeroCopySend + 'static,
{
    inner: iceoryx2::active_request::ActiveRequest<StackService, Req, (), Resp, ()>,
}

impl<Req, Resp> ActiveRequest<Req, Resp>
where
    Req: Debug + Copy + ZeroCopySend + 'static,
    Resp: Debug + Copy + ZeroCopySend + 'static,
{
    /// The request.
    pub fn request(&self) -> Req {
        *self.inner.payload()
    }

    /// Sends `response` to the client that sent the request and ends the request.
    pub fn respond(self, response: Resp) -> Result<(), PortError> {
        let loaned = self.inner.loan_uninit().map_err(|_| PortError::Loan)?;
        loaned
            .write_payload(response)
            .send()
            .map_err(|_| PortError::Send)
    }
}

/// Sends requests and waits for their responses; for tools, not for loops.
pub struct Client<Req, Resp>
where
    Req: Debug + Copy + ZeroCopySend + 'static,
    Resp: Debug + Copy + ZeroCopySend + 'static,
{
    port: iceoryx2::port::client::Client<StackService, Req, (), Resp, ()>,
}

impl<Req, Resp> Client<Req, Resp>
where
    Req: Debug + Copy + ZeroCopySend + 'static,
    Resp: Debug + Copy + ZeroCopySend + 'static,
{
    /// Sends `request` and waits up to `timeout` for the first response to it (polling every
    /// 200 µs). [`RequestError::NoServer`] at once if no server is connected.
    pub fn request(&self, request: Req, timeout: Duration) -> Result<Resp, RequestError> {
        let deadline = std::time::Instant::now() + timeout;
        let loaned = self.port.loan_uninit().map_err(|_| RequestError::Loan)?;
        let pending = loaned
            .write_payload(request)
            .send()
            .map_err(|_| RequestError::Send)?;
        if pending.number_of_server_connections() == 0 {
            return Err(RequestError::NoServer);
        }
        loop {
            match pending.receive() {
                Ok(Some(response)) => return Ok(*response.payload()),
                Ok(None) => {}
                Err(_) => return Err(RequestError::Receive),
            }
            let now = std::time::Instant::now();
            if now >= deadline {
                return Err(RequestError::Timeout {
                    timeout_ms: timeout.as_millis() as u64,
                });
            }
            std::thread::sleep(RESPONSE_POLL.min(deadline - now));
        }
    }
}

/// A received camera frame: the header and the pixels, still in shared memory.
pub type FrameSample = Sample<StackService, [u8], FrameHeader>;

/// Publishes camera frames, zero-copy.
pub struct FramePublisher {
    port: iceoryx2::port::publisher::Publisher<StackService, [u8], FrameHeader>,
    notifier: Notifier<StackService>,
    max_bytes: usize,
}

impl FramePublisher {
    /// Loans a frame of `len` bytes in shared memory, lets `fill` write the pixels and the
    /// header into it, stamps `publish_ns` and sends it.
    pub fn publish_with(
        &self,
        len: usize,
        fill: impl FnOnce(&mut FrameHeader, &mut [u8]),
    ) -> Result<usize, PortError> {
        if len > self.max_bytes {
            return Err(PortError::TooLarge);
        }
        let uninit = self
            .port
            .loan_slice_uninit(len)
            .map_err(|_| PortError::Loan)?;
        // Shared memory is zero-filled when the data segment is created and only ever holds
        // bytes, so it is initialised; writing the pixels below overwrites every byte.
        // SAFETY: every bit pattern is a valid u8.
        let mut sample = unsafe { uninit.assume_init() };
        let mut header = FrameHeader::default();
        fill(&mut header, sample.payload_mut());
        header.publish_ns = shared_types::time::monotonic_ns();
        *sample.user_header_mut() = header;
        let reached = sample.send().map_err(|_| PortError::Send)?;
        let _ = self.notifier.notify();
        Ok(reached)
    }
}

/// Receives camera frames.
pub struct FrameSubscriber {
    port: iceoryx2::port::subscriber::Subscriber<StackService, [u8], FrameHeader>,
    listener: Listener<StackService>,
}

impl FrameSubscriber {
    /// The newest frame, dropping older ones, and how many were dropped.
    pub fn latest(&self) -> Result<Option<(FrameSample, u32)>, PortError> {
        let mut newest = None;
        let mut skipped = 0;
        loop {
            match self.port.receive() {
                Ok(Some(s)) => {
                    if newest.is_some() {
                        skipped += 1;
                    }
                    newest = Some(s);
                }
                Ok(None) => return Ok(newest.map(|s| (s, skipped))),
                Err(_) => return Err(PortError::Receive),
            }
        }
    }

    /// Sleeps until a frame is announced or `timeout` passes (see [`wait_for_event`]).
    pub fn wait(&self, timeout: Duration) -> bool {
        wait_for_event(&self.listener, timeout)
    }
}

/// Sleeps until `listener` has an event or `timeout` passes, then drains its events; true if
/// there were any.
///
/// iceoryx2's own `timed_wait` puts the timeout on its Unix datagram socket
/// (`SO_RCVTIMEO`), which the kernel rounds up to whole scheduler ticks (4 ms at HZ=250): a
/// loop that waits for input until its next deadline would wake milliseconds late. Here the
/// wait is a `ppoll` on the listener's descriptor, whose timeout is a high-resolution timer
/// (within the thread's timer slack), and the events are drained without blocking.
pub fn wait_for_event(listener: &Listener<StackService>, timeout: Duration) -> bool {
    use iceoryx2_bb_posix::file_descriptor::FileDescriptorBased;
    // SAFETY: the descriptor belongs to the listener, which outlives this call.
    let fd = unsafe { listener.file_descriptor().native_handle() };
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
    let n = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
    if n <= 0 {
        return false;
    }
    matches!(listener.try_wait(|_| {}), Ok(n) if n > 0)
}

/// Name ending of iceoryx2's global management segment (one per prefix and version).
const GLOBAL_MGMT_SUFFIX: &str = ".global_mgmt";

/// iceoryx2 0.10 creates the global management segment of a prefix (a node counter) with
/// mode 0666 on purpose, so that processes of any user can share the prefix; every other
/// file follows the umask. The stack's prefix is its own: the segment is made 0600, and one
/// that belongs to another user is refused (another user's stack with this prefix).
fn restrict_global_segment(stack_prefix: &str) -> Result<(), String> {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    // SAFETY: geteuid cannot fail.
    let me = unsafe { libc::geteuid() };
    for path in stack_resources(stack_prefix) {
        if !path.to_string_lossy().ends_with(GLOBAL_MGMT_SUFFIX) {
            continue;
        }
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            continue;
        };
        if meta.uid() != me {
            return Err(format!(
                "{} belongs to uid {}: another user's stack uses this prefix",
                path.display(),
                meta.uid()
            ));
        }
        if meta.permissions().mode() & 0o077 != 0 {
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600))
                .map_err(|e| format!("cannot make {} owner-only: {e}", path.display()))?;
        }
    }
    Ok(())
}

/// iceoryx2 0.10 makes each node's folder (`/tmp/iceoryx2/nodes/<node id>`, holding the
/// node's monitoring files) 0750 whatever the umask; the node is this process's own, so its
/// folder is made 0700. The shared parents (`/tmp/iceoryx2`, `nodes`, `services`) are left
/// as they are, like `/tmp`.
fn restrict_node_dir(node_id: u128) -> Result<(), String> {
    use std::os::unix::fs::PermissionsExt;
    let dir = std::path::Path::new(ICEORYX2_ROOT)
        .join("nodes")
        .join(node_id.to_string());
    let Ok(meta) = std::fs::symlink_metadata(&dir) else {
        return Ok(());
    };
    if meta.is_dir() && meta.permissions().mode() & 0o077 != 0 {
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700))
            .map_err(|e| format!("cannot make {} owner-only: {e}", dir.display()))?;
    }
    Ok(())
}

/// Where iceoryx2 keeps its files besides /dev/shm.
pub const ICEORYX2_ROOT: &str = "/tmp/iceoryx2";

/// Paths of every iceoryx2 file of the stack `stack_prefix`, in /dev/shm and under
/// /tmp/iceoryx2.
pub fn stack_resources(stack_prefix: &str) -> Vec<std::path::PathBuf> {
    let prefix = resource_prefix(stack_prefix);
    let mut found = Vec::new();
    collect(std::path::Path::new("/dev/shm"), &prefix, false, &mut found);
    collect(
        std::path::Path::new(ICEORYX2_ROOT),
        &prefix,
        true,
        &mut found,
    );
    found
}

fn collect(dir: &std::path::Path, prefix: &str, recurse: bool, out: &mut Vec<std::path::PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        let is_dir = e.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if is_dir {
            if recurse {
                collect(&path, prefix, true, out);
            }
        } else if e.file_name().to_string_lossy().starts_with(prefix) {
            out.push(path);
        }
    }
}

/// Removes every iceoryx2 file of the stack `stack_prefix`, and the folders of its nodes
/// (`/tmp/iceoryx2/nodes/<node id>`) that this leaves empty: a node that was killed never
/// removes its own. Only call it when no process of that stack is alive (the launcher holds
/// the stack's lock). Returns how many files were removed.
pub fn remove_stack_resources(stack_prefix: &str) -> usize {
    let nodes = std::path::Path::new(ICEORYX2_ROOT).join("nodes");
    let mut removed = 0;
    for p in stack_resources(stack_prefix) {
        if std::fs::remove_file(&p).is_ok() {
            removed += 1;
            if let Some(dir) = p.parent().filter(|d| d.parent() == Some(nodes.as_path())) {
                // Fails, as it should, while the folder holds anything else.
                let _ = std::fs::remove_dir(dir);
            }
        }
    }
    removed
}
