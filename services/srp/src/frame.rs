//! The SRP frame: its fields, its byte layout and the codec of one whole frame.

use core::fmt;

use crate::crc::crc32;

/// Length of one encoded frame in bytes.
pub const FRAME_LEN: usize = 32;
/// The two sync bytes that open every frame.
pub const SYNC: [u8; 2] = [0xA5, 0x5A];
/// The protocol version this crate encodes and accepts.
pub const VERSION: u8 = 3;
/// [`Frame::flags`] bit: an explicit stop frame; the robot stops at once.
pub const FLAG_STOP: u8 = 1 << 0;
/// [`Frame::flags`] bit: the transmitter is closing the link; the robot stops at once.
pub const FLAG_CLOSING: u8 = 1 << 1;
/// [`Frame::flags`] bits 2..=7: reserved, must be 0 ([`decode`] rejects a frame with any of
/// them set, [`DecodeError::BadFlags`]).
pub const FLAGS_RESERVED: u8 = !(FLAG_STOP | FLAG_CLOSING);
/// [`Frame::mode`] value: the transmitter had no command from control (it sends stop).
pub const MODE_NONE: u8 = 0xFF;
/// The largest control mode value a frame can carry (`EStop`); [`Frame::mode`] is
/// `0..=MODE_MAX` or [`MODE_NONE`].
pub const MODE_MAX: u8 = 4;

/// True if `mode` may travel in a frame: a control mode `0..=`[`MODE_MAX`] or [`MODE_NONE`].
pub const fn mode_is_valid(mode: u8) -> bool {
    mode <= MODE_MAX || mode == MODE_NONE
}

/// Byte offsets of the fields in an encoded frame.
pub mod offset {
    /// Sync, 2 bytes.
    pub const SYNC: usize = 0;
    /// Version, u8.
    pub const VERSION: usize = 2;
    /// Port, u8.
    pub const PORT: usize = 3;
    /// Service, u16.
    pub const SERVICE: usize = 4;
    /// Session, u32.
    pub const SESSION: usize = 6;
    /// Sequence number, u32.
    pub const SEQ: usize = 10;
    /// Camera frame number, u32.
    pub const FRAME_NO: usize = 14;
    /// Time-to-live, u16.
    pub const TTL_MS: usize = 18;
    /// Left wheel, i16.
    pub const LEFT_MM_S: usize = 20;
    /// Right wheel, i16.
    pub const RIGHT_MM_S: usize = 22;
    /// Flags, u8.
    pub const FLAGS: usize = 24;
    /// Control mode the command was issued in, u8 ([`super::Frame::mode`]).
    pub const MODE: usize = 25;
    /// The transmitter's clock, ms, u16 (wrapping).
    pub const SENT_MS: usize = 26;
    /// CRC-32, u32 over bytes `VERSION..CRC`.
    pub const CRC: usize = 28;
}

/// One wheel command for one robot, as carried by an SRP frame. The sync bytes, version and
/// CRC are not fields: [`encode`] writes them and [`decode`] checks them.
///
/// [`encode`] writes `flags` and `mode` as they are; a frame with reserved flag bits set or
/// a mode outside `0..=`[`MODE_MAX`]/[`MODE_NONE`] ([`Frame::is_valid`] false) encodes to
/// bytes that [`decode`] rejects, so `decode(encode(f)) == Ok(f)` iff `f.is_valid()`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct Frame {
    /// Port number of the robot this frame is meant for.
    pub port: u8,
    /// Service number of the robot this frame is meant for.
    pub service: u16,
    /// Link session id, chosen at random by the transmitter for each connection.
    pub session: u32,
    /// Sequence number, incremented per frame within a session (wraps; see [`seq_newer`]).
    pub seq: u32,
    /// Low 32 bits of the camera frame number the command was computed from.
    pub frame_no: u32,
    /// Time-to-live: the robot stops this command this long after accepting it (0: at once).
    pub ttl_ms: u16,
    /// Left wheel surface speed, positive forward.
    pub left_mm_s: i16,
    /// Right wheel surface speed, positive forward.
    pub right_mm_s: i16,
    /// [`FLAG_STOP`], [`FLAG_CLOSING`]; bits 2..=7 ([`FLAGS_RESERVED`]) are 0.
    pub flags: u8,
    /// The control mode the command was issued in, as control's `ControlMode` wire value
    /// (`shared_types::ControlMode`: 0 Connecting, 1 Strategy, 2 Safe, 3 Stopped, 4 EStop),
    /// or [`MODE_NONE`] (0xFF) when the transmitter had no command from control (then it
    /// sends stop; its own goodbye frames at shutdown carry it too). The robot does not
    /// drive by it — the wheels, the stop and closing flags and the TTL decide that — it
    /// reports it (field-sim's ground truth: was the robot playing on a Strategy command?).
    pub mode: u8,
    /// The transmitter's clock when it wrote the frame, ms, wrapping. The clocks of the two
    /// ends are not synchronised: the robot only compares transit times with each other
    /// ([`crate::Transit`]), to catch frames that spent their time-to-live in transit.
    pub sent_ms: u16,
}

impl Frame {
    /// True if [`FLAG_STOP`] is set.
    pub fn is_stop(&self) -> bool {
        self.flags & FLAG_STOP != 0
    }

    /// True if [`FLAG_CLOSING`] is set.
    pub fn is_closing(&self) -> bool {
        self.flags & FLAG_CLOSING != 0
    }

    /// True if this frame orders the robot to stand still at once: the stop or closing flag,
    /// or a time-to-live of zero. Its wheel speeds are then ignored.
    pub fn stops_now(&self) -> bool {
        self.flags & (FLAG_STOP | FLAG_CLOSING) != 0 || self.ttl_ms == 0
    }

    /// True if [`decode`] accepts this frame's encoding: no reserved flag bit set, and a
    /// mode [`mode_is_valid`].
    pub fn is_valid(&self) -> bool {
        self.flags & FLAGS_RESERVED == 0 && mode_is_valid(self.mode)
    }
}

/// Serial-number comparison: true iff `a` is newer than `b`, i.e. `a - b`, taken modulo
/// 2³² as a signed number, is positive. `seq_newer(0, u32::MAX)` is true.
pub fn seq_newer(a: u32, b: u32) -> bool {
    (a.wrapping_sub(b) as i32) > 0
}

/// Why a 32-byte candidate frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DecodeError {
    /// The first two bytes are not [`SYNC`]. The streaming [`crate::Decoder`] never reports
    /// this; only [`decode`] of a whole buffer can.
    BadSync,
    /// The CRC-32 over bytes 2..28 does not match the one carried in bytes 28..32.
    BadCrc {
        /// CRC carried by the frame.
        carried: u32,
        /// CRC computed over the bytes received.
        computed: u32,
    },
    /// The CRC matched but the version byte is not [`VERSION`].
    BadVersion(u8),
    /// The CRC matched but the mode byte is neither a control mode (`0..=`[`MODE_MAX`]) nor
    /// [`MODE_NONE`].
    BadMode(u8),
    /// The CRC matched but a reserved flag bit ([`FLAGS_RESERVED`]) is set; carries the
    /// whole flags byte.
    BadFlags(u8),
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::BadSync => write!(f, "frame does not start with the sync bytes"),
            DecodeError::BadCrc { carried, computed } => write!(
                f,
                "CRC mismatch: frame carries {carried:#010x}, bytes give {computed:#010x}"
            ),
            DecodeError::BadVersion(v) => {
                write!(f, "unsupported SRP version {v} (expected {VERSION})")
            }
            DecodeError::BadMode(v) => write!(
                f,
                "mode byte is {v:#04x}, neither a control mode (0..={MODE_MAX}) nor {MODE_NONE:#04x}"
            ),
            DecodeError::BadFlags(v) => {
                write!(f, "flags {v:#04x} set reserved bits {:#04x}", v & FLAGS_RESERVED)
            }
        }
    }
}

impl core::error::Error for DecodeError {}

/// Writes `frame` into `out`: sync, version, fields little-endian, CRC.
pub fn encode(frame: &Frame, out: &mut [u8; FRAME_LEN]) {
    out[offset::SYNC..offset::SYNC + 2].copy_from_slice(&SYNC);
    out[offset::VERSION] = VERSION;
    out[offset::PORT] = frame.port;
    out[offset::SERVICE..offset::SERVICE + 2].copy_from_slice(&frame.service.to_le_bytes());
    out[offset::SESSION..offset::SESSION + 4].copy_from_slice(&frame.session.to_le_bytes());
    out[offset::SEQ..offset::SEQ + 4].copy_from_slice(&frame.seq.to_le_bytes());
    out[offset::FRAME_NO..offset::FRAME_NO + 4].copy_from_slice(&frame.frame_no.to_le_bytes());
    out[offset::TTL_MS..offset::TTL_MS + 2].copy_from_slice(&frame.ttl_ms.to_le_bytes());
    out[offset::LEFT_MM_S..offset::LEFT_MM_S + 2].copy_from_slice(&frame.left_mm_s.to_le_bytes());
    out[offset::RIGHT_MM_S..offset::RIGHT_MM_S + 2]
        .copy_from_slice(&frame.right_mm_s.to_le_bytes());
    out[offset::FLAGS] = frame.flags;
    out[offset::MODE] = frame.mode;
    out[offset::SENT_MS..offset::SENT_MS + 2].copy_from_slice(&frame.sent_ms.to_le_bytes());
    let crc = crc32(&out[offset::VERSION..offset::CRC]);
    out[offset::CRC..FRAME_LEN].copy_from_slice(&crc.to_le_bytes());
}

fn u16_at(b: &[u8; FRAME_LEN], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn u32_at(b: &[u8; FRAME_LEN], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Checks and decodes one whole frame: sync, then CRC, then version, flags and mode.
pub fn decode(bytes: &[u8; FRAME_LEN]) -> Result<Frame, DecodeError> {
    if bytes[offset::SYNC..offset::SYNC + 2] != SYNC {
        return Err(DecodeError::BadSync);
    }
    let carried = u32_at(bytes, offset::CRC);
    let computed = crc32(&bytes[offset::VERSION..offset::CRC]);
    if carried != computed {
        return Err(DecodeError::BadCrc { carried, computed });
    }
    if bytes[offset::VERSION] != VERSION {
        return Err(DecodeError::BadVersion(bytes[offset::VERSION]));
    }
    let flags = bytes[offset::FLAGS];
    if flags & FLAGS_RESERVED != 0 {
        return Err(DecodeError::BadFlags(flags));
    }
    let mode = bytes[offset::MODE];
    if !mode_is_valid(mode) {
        return Err(DecodeError::BadMode(mode));
    }
    Ok(Frame {
        port: bytes[offset::PORT],
        service: u16_at(bytes, offset::SERVICE),
        session: u32_at(bytes, offset::SESSION),
        seq: u32_at(bytes, offset::SEQ),
        frame_no: u32_at(bytes, offset::FRAME_NO),
        ttl_ms: u16_at(bytes, offset::TTL_MS),
        left_mm_s: u16_at(bytes, offset::LEFT_MM_S) as i16,
        right_mm_s: u16_at(bytes, offset::RIGHT_MM_S) as i16,
        flags,
        mode,
        sent_ms: u16_at(bytes, offset::SENT_MS),
    })
}
