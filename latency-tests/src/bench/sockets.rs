//! The kernel's sockets: a Unix domain stream socket and UDP over loopback. The producer
//! writes the whole message from its own buffer, the consumer reads it into its own buffer
//! (both preallocated), so each message is copied into the kernel and out of it.

use std::io::{ErrorKind, Read, Write};
use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};

use super::control::Reporter;
use super::message;
use super::{
    drive, handle, ConsumerArgs, Context, Outcome, Plan, Producer, Transport, SETUP_TIMEOUT,
};

/// The largest UDP datagram the bench sends (a frame does not fit in one).
pub const UDP_CHUNK_BYTES: usize = 65_000;

/// The socket buffer size asked for UDP, so that a whole frame's datagrams fit.
const UDP_BUFFER_BYTES: usize = 4 << 20;

/// How long the UDP consumer waits for the rest of a message before it counts it lost.
const UDP_CHUNK_TIMEOUT: Duration = Duration::from_millis(100);

/// Removes a socket file when dropped.
struct SocketFile(PathBuf);

impl Drop for SocketFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

struct UdsProducer {
    stream: UnixStream,
    buf: Vec<u8>,
}

impl Producer for UdsProducer {
    fn send(&mut self, seq: u64) -> Result<()> {
        message::prepare_and_stamp(&mut self.buf, seq);
        self.stream.write_all(&self.buf).context("uds: write")
    }
}

fn accept_within(listener: &UnixListener, timeout: Duration) -> Result<UnixStream> {
    listener.set_nonblocking(true)?;
    let deadline = Instant::now() + timeout;
    loop {
        match listener.accept() {
            Ok((stream, _)) => {
                stream.set_nonblocking(false)?;
                return Ok(stream);
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                if Instant::now() > deadline || runtime::signals::requested() {
                    bail!("uds: the consumer did not connect");
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) => return Err(e).context("uds: accept"),
        }
    }
}

/// The socket buffer size asked for by [`Transport::UdsBig`].
const UDS_BIG_BUFFER_BYTES: usize = 4 << 20;

/// Measures the Unix stream socket `transport` ([`Transport::Uds`] with default buffers or
/// [`Transport::UdsBig`]) at `payload` bytes.
pub fn measure_uds(
    ctx: &Context,
    payload: usize,
    plan: &Plan,
    transport: Transport,
) -> Result<Outcome> {
    let path = ctx
        .socket_dir
        .join(format!("{}-{payload}.sock", transport.id()));
    let _ = std::fs::remove_file(&path);
    let listener = UnixListener::bind(&path).with_context(|| format!("uds: bind {path:?}"))?;
    let _file = SocketFile(path.clone());
    let mut consumer = ctx.spawn_consumer(transport, payload, &path.to_string_lossy())?;
    let stream = accept_within(&listener, SETUP_TIMEOUT)?;
    if transport == Transport::UdsBig {
        grow_buffer(stream.as_raw_fd(), libc::SO_SNDBUF, UDS_BIG_BUFFER_BYTES);
    }
    let rcvbuf = consumer.ready(SETUP_TIMEOUT)?;
    let mut producer = UdsProducer {
        stream,
        buf: vec![0; payload],
    };
    let measured = drive(&mut producer, &mut consumer, plan)?;
    consumer.finish(SETUP_TIMEOUT)?;
    let notes = vec![format!(
        "SOCK_STREAM; producer's send buffer {} B, consumer's receive buffer {rcvbuf} B, as the \
         kernel reports them",
        buffer_size(producer.stream.as_raw_fd(), libc::SO_SNDBUF),
    )];
    Ok(Outcome::Measured(measured, notes))
}

/// Runs the consumer of the Unix stream socket.
pub fn consume_uds(args: &ConsumerArgs, reporter: &Reporter) -> Result<()> {
    let mut stream = UnixStream::connect(Path::new(&args.endpoint))
        .with_context(|| format!("uds: connect {}", args.endpoint))?;
    let fd = stream.as_raw_fd();
    let rcvbuf = if args.transport == Transport::UdsBig {
        grow_buffer(fd, libc::SO_RCVBUF, UDS_BIG_BUFFER_BYTES)
    } else {
        buffer_size(fd, libc::SO_RCVBUF)
    };
    let mut buf = vec![0u8; args.payload];
    reporter.ready(&rcvbuf.to_string())?;
    loop {
        stream.read_exact(&mut buf).context("uds: read")?;
        if !handle(reporter, &buf)? {
            break;
        }
    }
    reporter.done("")
}

/// The socket's buffer size `option` (`SO_SNDBUF` / `SO_RCVBUF`), as the kernel reports it.
fn buffer_size(fd: i32, option: libc::c_int) -> usize {
    let mut value: libc::c_int = 0;
    let mut len = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: `value` and `len` are valid for writes of the sizes given.
    let rc = unsafe {
        libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            option,
            &mut value as *mut libc::c_int as *mut libc::c_void,
            &mut len,
        )
    };
    if rc == 0 {
        value.max(0) as usize
    } else {
        0
    }
}

/// Asks for a socket buffer of `bytes` (`SO_SNDBUF` / `SO_RCVBUF`), past the system's
/// maximum if this process may (`…FORCE`); returns the size the kernel then reports.
fn grow_buffer(fd: i32, option: libc::c_int, bytes: usize) -> usize {
    let forced = if option == libc::SO_RCVBUF {
        libc::SO_RCVBUFFORCE
    } else {
        libc::SO_SNDBUFFORCE
    };
    let value = bytes.min(i32::MAX as usize) as libc::c_int;
    for opt in [forced, option] {
        // SAFETY: `value` is a valid c_int for the duration of the call.
        let rc = unsafe {
            libc::setsockopt(
                fd,
                libc::SOL_SOCKET,
                opt,
                &value as *const libc::c_int as *const libc::c_void,
                std::mem::size_of::<libc::c_int>() as libc::socklen_t,
            )
        };
        if rc == 0 {
            break;
        }
    }
    buffer_size(fd, option)
}

struct UdpProducer {
    socket: UdpSocket,
    buf: Vec<u8>,
}

impl Producer for UdpProducer {
    fn send(&mut self, seq: u64) -> Result<()> {
        message::prepare_and_stamp(&mut self.buf, seq);
        for chunk in self.buf.chunks(UDP_CHUNK_BYTES) {
            let n = self.socket.send(chunk).context("udp: send")?;
            if n != chunk.len() {
                bail!("udp: sent {n} of {} bytes", chunk.len());
            }
        }
        Ok(())
    }
}

/// Measures UDP over loopback at `payload` bytes.
pub fn measure_udp(ctx: &Context, payload: usize, plan: &Plan) -> Result<Outcome> {
    let socket = UdpSocket::bind(SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0)).context("udp: bind")?;
    let sndbuf = grow_buffer(socket.as_raw_fd(), libc::SO_SNDBUF, UDP_BUFFER_BYTES);
    let mut consumer = ctx.spawn_consumer(Transport::Udp, payload, "")?;
    let info = consumer.ready(SETUP_TIMEOUT)?;
    let mut words = info.split(' ');
    let (Some(port), rcvbuf) = (
        words.next().and_then(|p| p.parse::<u16>().ok()),
        words.next(),
    ) else {
        bail!("udp: the consumer did not say its port (`{info}`)");
    };
    socket
        .connect(SocketAddrV4::new(Ipv4Addr::LOCALHOST, port))
        .context("udp: connect")?;
    let mut producer = UdpProducer {
        socket,
        buf: vec![0; payload],
    };
    let measured = drive(&mut producer, &mut consumer, plan)?;
    // The stop message may be lost like any other: do not insist on `done`.
    if let Err(e) = consumer.finish(Duration::from_secs(2)) {
        eprintln!("latency-bench: udp consumer: {e:#}");
    }
    let datagrams = payload.div_ceil(UDP_CHUNK_BYTES);
    let mut notes = vec![format!(
        "{datagrams} datagram(s) of at most {UDP_CHUNK_BYTES} B per message, timed until the last \
         is read and the whole message checksummed; send buffer {sndbuf} B, receive buffer {} B",
        rcvbuf.unwrap_or("?")
    )];
    if measured.lost > 0 {
        notes.push(format!(
            "{} message(s) lost (a datagram dropped) and not counted",
            measured.lost
        ));
    }
    Ok(Outcome::Measured(measured, notes))
}

/// Runs the consumer of UDP over loopback.
pub fn consume_udp(args: &ConsumerArgs, reporter: &Reporter) -> Result<()> {
    let socket = UdpSocket::bind(SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0)).context("udp: bind")?;
    let rcvbuf = grow_buffer(socket.as_raw_fd(), libc::SO_RCVBUF, UDP_BUFFER_BYTES);
    socket.set_read_timeout(Some(UDP_CHUNK_TIMEOUT))?;
    let port = socket.local_addr()?.port();
    let len = args.payload;
    let mut buf = vec![0u8; len];
    let mut at = 0usize;
    reporter.ready(&format!("{port} {rcvbuf}"))?;
    loop {
        let want = UDP_CHUNK_BYTES.min(len - at);
        match socket.recv(&mut buf[at..at + want]) {
            Ok(n) if n == want => {
                at += n;
                if at < len {
                    continue;
                }
                at = 0;
                match message::verify(&buf) {
                    Ok(r) => {
                        let t1 = shared_types::time::monotonic_ns();
                        if r.seq == message::STOP {
                            break;
                        }
                        reporter.ack(r.seq, t1.saturating_sub(r.t0_ns))?;
                    }
                    // Chunks of a message with a dropped datagram land in the wrong place.
                    Err(_) => reporter.lost()?,
                }
            }
            Ok(_) => {
                at = 0;
                reporter.lost()?;
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                if at > 0 {
                    at = 0;
                    reporter.lost()?;
                }
            }
            Err(e) => return Err(e).context("udp: recv"),
        }
    }
    reporter.done("")
}
