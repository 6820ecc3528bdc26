//! The streaming decoder: bytes in, frames (or rejections) out, with resynchronisation.

use crate::frame::{decode, DecodeError, Frame, FRAME_LEN, SYNC};

/// Streaming SRP decoder with a fixed 32-byte buffer; it never allocates and never panics.
///
/// It hunts for the sync bytes, collects [`FRAME_LEN`] bytes and checks them. Every byte
/// pushed ends up in exactly one of four places, so
/// `pushed == 32 · frames_ok + 2 · frames_rejected + skipped + pending`:
///
/// * in a frame returned as `Ok`;
/// * as one of the two sync bytes of a frame returned as `Err`;
/// * counted by [`Decoder::skipped`]: garbage before a sync, and bytes discarded by
///   [`Decoder::reset`];
/// * still pending in the buffer ([`Decoder::pending`]).
///
/// After a rejected frame the decoder does not discard the 28 bytes that followed its sync:
/// it searches them again, so a real frame that starts inside a truncated or false one is
/// still found.
#[derive(Debug, Clone)]
pub struct Decoder {
    buf: [u8; FRAME_LEN],
    len: usize,
    skipped: u64,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// An empty decoder.
    pub const fn new() -> Self {
        Decoder {
            buf: [0; FRAME_LEN],
            len: 0,
            skipped: 0,
        }
    }

    /// Bytes skipped so far while looking for the sync bytes (cumulative, never reset).
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Bytes of an incomplete frame held in the buffer.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Discards a partial frame (for example when the connection it came from closed). Its
    /// bytes are counted as skipped.
    pub fn reset(&mut self) {
        self.skipped += self.len as u64;
        self.len = 0;
    }

    /// Feeds one byte. Returns `Some` when the byte completed a 32-byte candidate frame:
    /// `Ok` with the frame, or `Err` with the reason it was rejected.
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame, DecodeError>> {
        self.hunt(byte);
        if self.len < FRAME_LEN {
            return None;
        }
        self.len = 0;
        match decode(&self.buf) {
            Ok(frame) => Some(Ok(frame)),
            Err(e) => {
                // Search the bytes after the rejected frame's sync again. 28 bytes cannot
                // complete a frame, so this cannot produce a second result.
                let rest = self.buf;
                for &b in &rest[SYNC.len()..] {
                    self.hunt(b);
                }
                Some(Err(e))
            }
        }
    }

    /// Feeds a slice; the iterator yields one item per completed candidate frame. Bytes the
    /// iterator has not reached when it is dropped are not fed.
    pub fn feed<'d, 'b>(&'d mut self, bytes: &'b [u8]) -> Feed<'d, 'b> {
        Feed {
            decoder: self,
            bytes,
        }
    }

    /// Adds `byte` to the buffer, keeping the invariant that the buffer is empty or starts
    /// with the sync bytes (or is the lone first sync byte).
    fn hunt(&mut self, byte: u8) {
        match self.len {
            0 => {
                if byte == SYNC[0] {
                    self.buf[0] = byte;
                    self.len = 1;
                } else {
                    self.skipped += 1;
                }
            }
            1 => {
                if byte == SYNC[1] {
                    self.buf[1] = byte;
                    self.len = 2;
                } else if byte == SYNC[0] {
                    // The earlier first-sync byte was garbage; this one may start a frame.
                    self.skipped += 1;
                } else {
                    self.skipped += 2;
                    self.len = 0;
                }
            }
            n => {
                // n < FRAME_LEN: push() empties a full buffer before the next byte.
                if let Some(slot) = self.buf.get_mut(n) {
                    *slot = byte;
                    self.len = n + 1;
                }
            }
        }
    }
}

/// Iterator returned by [`Decoder::feed`].
#[derive(Debug)]
pub struct Feed<'d, 'b> {
    decoder: &'d mut Decoder,
    bytes: &'b [u8],
}

impl Iterator for Feed<'_, '_> {
    type Item = Result<Frame, DecodeError>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some((&b, rest)) = self.bytes.split_first() {
            self.bytes = rest;
            if let Some(result) = self.decoder.push(b) {
                return Some(result);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::encode;

    #[test]
    fn double_first_sync_byte_is_resolved() {
        let mut bytes = [0u8; FRAME_LEN];
        encode(&Frame::default(), &mut bytes);
        let mut d = Decoder::new();
        assert_eq!(d.push(0xA5), None);
        let got: usize = d.feed(&bytes).filter(|r| r.is_ok()).count();
        assert_eq!(got, 1);
        assert_eq!(d.skipped(), 1);
    }

    #[test]
    fn reset_counts_partial_frame() {
        let mut d = Decoder::new();
        for b in [0xA5, 0x5A, 1, 2, 3] {
            assert_eq!(d.push(b), None);
        }
        assert_eq!(d.pending(), 5);
        d.reset();
        assert_eq!(d.pending(), 0);
        assert_eq!(d.skipped(), 5);
    }
}
