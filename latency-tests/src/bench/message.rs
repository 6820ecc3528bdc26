//! The benchmark message, the same bytes for every transport.
//!
//! | bytes    | field                                                         |
//! |----------|---------------------------------------------------------------|
//! | 0..8     | `seq`, little-endian, from 1; [`STOP`] ends a consumer         |
//! | 8..16    | `t0_ns`: `CLOCK_MONOTONIC` when the message was ready          |
//! | 16..24   | checksum: `seq` plus the wrapping sum of the body's words      |
//! | 24..     | body: word `j` is a function of `seq` and `j`                 |
//!
//! The producer writes every byte of every message ([`prepare`]), then stamps `t0_ns` last
//! ([`stamp`]). The consumer reads every byte ([`verify`]): a transport that copies pays for
//! its copies, one that does not still pays for moving the bytes to the consumer's core.

use iceoryx2::prelude::ZeroCopySend;

/// The 64-byte message as a fixed-size iceoryx2 payload (the stack has no payload of
/// exactly this size).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("latency_bench::Message64")]
#[repr(C)]
pub struct Message64 {
    /// The message bytes, laid out as this module describes.
    pub bytes: [u8; 64],
}

impl Default for Message64 {
    fn default() -> Self {
        Message64 { bytes: [0; 64] }
    }
}

/// Offset of `t0_ns`.
const T0: usize = 8;
/// Offset of the checksum.
const SUM: usize = 16;
/// Offset of the body.
const BODY: usize = 24;

/// The sequence number that tells a consumer to finish.
pub const STOP: u64 = u64::MAX;

/// The smallest message: the header and one body word.
pub const MIN_LEN: usize = BODY + 8;

/// The body is bytes of this word pattern.
const MIX: u64 = 0x9E37_79B9_7F4A_7C15;

/// A message that does not check out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Corrupt {
    /// The message is shorter than [`MIN_LEN`] or not a whole number of words.
    #[error("message of {0} bytes: not a whole number of 8-byte words of at least {MIN_LEN}")]
    Length(usize),
    /// The checksum does not match the bytes.
    #[error("checksum mismatch in message {seq}")]
    Checksum {
        /// The message's sequence number.
        seq: u64,
    },
}

fn word(bytes: &[u8], at: usize) -> u64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(w)
}

fn put(bytes: &mut [u8], at: usize, value: u64) {
    bytes[at..at + 8].copy_from_slice(&value.to_le_bytes());
}

/// True if `len` is a valid message length.
pub fn valid_len(len: usize) -> bool {
    len >= MIN_LEN && len.is_multiple_of(8)
}

/// Writes the checksum and the body of message `seq` into `tail`, which is the message
/// from byte 8 on (so a caller can keep `seq` in an atomic word of its own).
pub fn prepare_tail(tail: &mut [u8], seq: u64) {
    let base = seq.wrapping_mul(MIX);
    let mut sum = seq;
    for (j, w) in tail[BODY - T0..].chunks_exact_mut(8).enumerate() {
        let v = base ^ j as u64;
        sum = sum.wrapping_add(v);
        w.copy_from_slice(&v.to_le_bytes());
    }
    put(tail, SUM - T0, sum);
}

/// Stamps `t0_ns` into `tail` (the message from byte 8 on): the message is ready.
pub fn stamp_tail(tail: &mut [u8]) {
    put(tail, 0, shared_types::time::monotonic_ns());
}

/// Writes every byte of message `seq` except `t0_ns`.
pub fn prepare(msg: &mut [u8], seq: u64) {
    put(msg, 0, seq);
    prepare_tail(&mut msg[T0..], seq);
}

/// Stamps `t0_ns`: the message is ready. Call it last, just before handing it over.
pub fn stamp(msg: &mut [u8]) {
    stamp_tail(&mut msg[T0..]);
}

/// Prepares and stamps message `seq`.
pub fn prepare_and_stamp(msg: &mut [u8], seq: u64) {
    prepare(msg, seq);
    stamp(msg);
}

/// What a consumer learns from a message that checks out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    /// Sequence number.
    pub seq: u64,
    /// When the producer had it ready.
    pub t0_ns: u64,
}

/// Reads every byte of `msg` and checks the checksum.
pub fn verify(msg: &[u8]) -> Result<Received, Corrupt> {
    if !valid_len(msg.len()) {
        return Err(Corrupt::Length(msg.len()));
    }
    let seq = word(msg, 0);
    let t0_ns = word(msg, T0);
    let expected = word(msg, SUM);
    let sum = msg[BODY..]
        .chunks_exact(8)
        .map(|w| u64::from_le_bytes(w.try_into().unwrap_or([0; 8])))
        .fold(seq, u64::wrapping_add);
    if sum != expected {
        return Err(Corrupt::Checksum { seq });
    }
    Ok(Received { seq, t0_ns })
}

/// The sequence number of a message (its first word), without checking it.
pub fn seq_of(msg: &[u8]) -> Option<u64> {
    (msg.len() >= 8).then(|| word(msg, 0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prepared_message_verifies_and_any_flipped_byte_does_not() {
        for len in [MIN_LEN, 64, 4096] {
            let mut msg = vec![0u8; len];
            prepare_and_stamp(&mut msg, 7);
            let r = verify(&msg).unwrap();
            assert_eq!(r.seq, 7);
            assert!(r.t0_ns > 0);
            for at in [0, SUM, BODY, len - 1] {
                let mut bad = msg.clone();
                bad[at] ^= 1;
                assert!(verify(&bad).is_err(), "flip at {at} of {len}");
            }
        }
    }

    #[test]
    fn a_body_of_another_message_does_not_verify() {
        let mut a = vec![0u8; 64];
        let mut b = vec![0u8; 64];
        prepare(&mut a, 1);
        prepare(&mut b, 2);
        a[BODY..].copy_from_slice(&b[BODY..]);
        assert!(verify(&a).is_err());
    }

    #[test]
    fn bad_lengths_are_rejected() {
        assert_eq!(verify(&[0; 16]), Err(Corrupt::Length(16)));
        assert_eq!(verify(&[0; 33]), Err(Corrupt::Length(33)));
    }
}
