//! Subscribers without a listener, for a process that polls and must cost the publishers
//! nothing: a publisher notifies every listener of its service's event on each sample (one
//! syscall per listener), so a poller that opened a listener would make every publication
//! of the service dearer. The recorder polls its services this way.

use core::fmt::Debug;

use iceoryx2::prelude::PortFactory as _;

use super::{port_error, FrameSample, Ipc, IpcError, PortError, Qos, StackService, ZeroCopySend};

/// Receives `T` by polling; opens no listener, so publishers never notify it.
pub struct QuietSubscriber<T: Debug + Copy + ZeroCopySend + 'static> {
    port: iceoryx2::port::subscriber::Subscriber<StackService, T, ()>,
}

impl<T: Debug + Copy + ZeroCopySend + 'static> QuietSubscriber<T> {
    /// The next buffered sample, oldest first.
    pub fn next(&self) -> Result<Option<T>, PortError> {
        match self.port.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(_) => Err(PortError::Receive),
        }
    }
}

/// Receives camera frames by polling; opens no listener.
pub struct QuietFrameSubscriber {
    port: iceoryx2::port::subscriber::Subscriber<StackService, [u8], shared_types::FrameHeader>,
}

impl QuietFrameSubscriber {
    /// The next buffered frame, oldest first, still in shared memory (dropping it returns it
    /// to the publisher).
    pub fn next(&self) -> Result<Option<FrameSample>, PortError> {
        self.port.receive().map_err(|_| PortError::Receive)
    }
}

impl Ipc {
    /// A subscriber of `T` on `name` without a listener, for a poller
    /// ([`QuietSubscriber`]), with a buffer of `buffer` samples if it can have one: `qos` is
    /// the one the service's publishers use (whoever opens a service first creates it), and a
    /// poller that may be descheduled for a while asks for a longer buffer than theirs. If
    /// it creates the service, the service then allows that buffer (every other port still
    /// asks for its own, which is compatible: iceoryx2 only refuses to open a service that
    /// allows less than a port asks for); if the service exists and allows less, it gets
    /// the whole buffer the service allows. Returns the subscriber and its buffer.
    pub fn quiet_subscriber<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        name: &str,
        qos: Qos,
        buffer: usize,
    ) -> Result<(QuietSubscriber<T>, usize), IpcError> {
        let longer = Qos {
            buffer: buffer.max(qos.buffer),
            ..qos
        };
        let factory = match self.pubsub::<T>(name, longer) {
            Ok(f) => f,
            Err(_) => self.pubsub::<T>(name, qos)?,
        };
        let size = factory.static_config().subscriber_max_buffer_size();
        let port = factory
            .subscriber_builder()
            .buffer_size(size)
            .create()
            .map_err(|e| port_error(name, e))?;
        Ok((QuietSubscriber { port }, size))
    }

    /// A camera-frame subscriber on `name` without a listener ([`QuietFrameSubscriber`]).
    pub fn quiet_frame_subscriber(&self, name: &str) -> Result<QuietFrameSubscriber, IpcError> {
        let port = self
            .frame_service(name)?
            .subscriber_builder()
            .buffer_size(FRAME_BUFFER)
            .create()
            .map_err(|e| port_error(name, e))?;
        Ok(QuietFrameSubscriber { port })
    }
}

/// Frames a frame subscriber buffers (the frame service's largest buffer).
pub(super) const FRAME_BUFFER: usize = 2;
