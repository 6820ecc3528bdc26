//! `srp` owns the SRP radio protocol: the frame codec, the CRC, a streaming decoder that
//! resynchronises after garbage, the robot's acceptance rules (port and service filter,
//! session, sequence), and the rule that decides what the robot drives and until when: its
//! transit-time baseline ([`Transit`]), the drive rule ([`Drive`]) and the transmitter's half
//! of it, the stamp and time-to-live of a frame ([`Stamp`]). It is `#![no_std]`, has no
//! dependencies and never allocates or panics on input, so the same code can run in a
//! robot's firmware.
//!
//! SRP is one-way: the transmitter sends each robot's command in turn and repeatedly (the
//! paper's Fig. 12), and the robot drops every frame that is not meant for it or not newer
//! than the last one it accepted.
//!
//! # Frame layout
//!
//! [`FRAME_LEN`] = 32 bytes, all integers little-endian:
//!
//! | offset | size | field | meaning |
//! |---:|---:|---|---|
//! | 0 | 2 | sync | `0xA5 0x5A` |
//! | 2 | 1 | version | [`VERSION`] = 3 |
//! | 3 | 1 | port | the robot's port number |
//! | 4 | 2 | service | u16, the robot's service number |
//! | 6 | 4 | session | u32, link session id, chosen at random by the transmitter per connection |
//! | 10 | 4 | seq | u32, incremented per frame sent within a session; newer iff `(a.wrapping_sub(b) as i32) > 0` |
//! | 14 | 4 | frame_no | u32, low 32 bits of the camera frame the command was computed from |
//! | 18 | 2 | ttl_ms | u16, the robot stops this command this long after accepting it; 0 = stop now |
//! | 20 | 2 | left_mm_s | i16, left wheel surface speed |
//! | 22 | 2 | right_mm_s | i16, right wheel surface speed |
//! | 24 | 1 | flags | bit 0 [`FLAG_STOP`]: explicit stop; bit 1 [`FLAG_CLOSING`]: transmitter closes the link; bits 2–7 reserved, 0 ([`FLAGS_RESERVED`]) |
//! | 25 | 1 | mode | the control mode the command was issued in (0 Connecting, 1 Strategy, 2 Safe, 3 Stopped, 4 EStop), or [`MODE_NONE`] = `0xFF`: the transmitter had no command from control |
//! | 26 | 2 | sent_ms | u16, the transmitter's clock when it wrote the frame, ms, wrapping |
//! | 28 | 4 | crc32 | u32, CRC-32/ISO-HDLC (zlib) over bytes 2..28 |
//!
//! A frame is rejected ([`DecodeError`]) when its CRC does not match, or, with a matching
//! CRC, when its version is not 3, a reserved flag bit is set, or its mode byte is neither
//! `0..=4` nor `0xFF`: the reserved content of a v3 frame is flag bits 2–7.
//!
//! The robot measures each frame's transit time against the fastest since power-up
//! ([`Transit`]) and takes the extra delay off the frame's time-to-live: a frame that spent
//! its life in transit is dropped, so a slow link cannot make the robot drive on an old
//! command. [`drive`] states the guarantee (never on a command older than
//! `max_command_age + watchdog`) and its assumptions, which `tests/drive.rs` checks.
//!
//! # Use
//!
//! Transmitter: stamp the frame with [`Stamp::new`] (a stop frame when its `ttl_ms` is 0),
//! fill a [`Frame`], [`encode`] it into a `[u8; FRAME_LEN]`, write the bytes.
//! Robot: push received bytes into a [`Decoder`]; give every decoded frame to an
//! [`Acceptor`] configured with the robot's port and service, and call
//! [`Acceptor::reset_session`] on each new connection; give every accepted frame to the
//! robot's one [`Drive`] ([`Drive::offer`]), poll it for the wheels ([`Drive::poll`]), and
//! call [`Drive::power_up`] at power-up only.
//!
//! The `std` feature adds nothing at present: [`DecodeError`] implements
//! `core::error::Error` either way.

#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

mod acceptor;
mod crc;
mod decoder;
pub mod drive;
mod frame;
mod stamp;
pub mod transit;

pub use acceptor::{Acceptor, Verdict};
pub use crc::crc32;
pub use decoder::{Decoder, Feed};
pub use drive::{Command, Drive, Ends, Offer, Poll, HEALTHY_LATENESS_MS};
pub use frame::{
    decode, encode, mode_is_valid, offset, seq_newer, DecodeError, Frame, FLAGS_RESERVED,
    FLAG_CLOSING, FLAG_STOP, FRAME_LEN, MODE_MAX, MODE_NONE, SYNC, VERSION,
};
pub use stamp::Stamp;
pub use transit::Transit;
