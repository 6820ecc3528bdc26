//! The codec and the streaming decoder, on constructed byte streams.

use srp::{
    crc32, decode, encode, offset, DecodeError, Decoder, Frame, FLAG_CLOSING, FLAG_STOP, FRAME_LEN,
    MODE_NONE, VERSION,
};

fn sample() -> Frame {
    Frame {
        port: 3,
        service: 0x1234,
        session: 0xDEAD_BEEF,
        seq: 42,
        frame_no: 7_000_001,
        ttl_ms: 150,
        left_mm_s: -800,
        right_mm_s: 1200,
        flags: 0,
        mode: 1,
        sent_ms: 0xBEEF,
    }
}

fn bytes_of(frame: &Frame) -> [u8; FRAME_LEN] {
    let mut b = [0u8; FRAME_LEN];
    encode(frame, &mut b);
    b
}

fn decode_stream(d: &mut Decoder, bytes: &[u8]) -> Vec<Result<Frame, DecodeError>> {
    d.feed(bytes).collect()
}

#[test]
fn layout_is_as_documented() {
    let b = bytes_of(&sample());
    assert_eq!(&b[0..2], &[0xA5, 0x5A]);
    assert_eq!(b[2], VERSION);
    assert_eq!(VERSION, 3);
    assert_eq!(b[3], 3);
    assert_eq!(&b[4..6], &0x1234u16.to_le_bytes());
    assert_eq!(&b[6..10], &0xDEAD_BEEFu32.to_le_bytes());
    assert_eq!(&b[10..14], &42u32.to_le_bytes());
    assert_eq!(&b[14..18], &7_000_001u32.to_le_bytes());
    assert_eq!(&b[18..20], &150u16.to_le_bytes());
    assert_eq!(&b[20..22], &(-800i16).to_le_bytes());
    assert_eq!(&b[22..24], &1200i16.to_le_bytes());
    assert_eq!(b[24], 0);
    assert_eq!(b[25], 1, "the mode byte");
    assert_eq!(&b[26..28], &0xBEEFu16.to_le_bytes());
    assert_eq!(&b[28..32], &crc32(&b[2..28]).to_le_bytes());
}

#[test]
fn round_trip_whole_frame_and_stream() {
    let f = sample();
    let b = bytes_of(&f);
    assert_eq!(decode(&b), Ok(f));
    let mut d = Decoder::new();
    assert_eq!(decode_stream(&mut d, &b), vec![Ok(f)]);
    assert_eq!(d.skipped(), 0);
    assert_eq!(d.pending(), 0);
}

#[test]
fn flags_round_trip() {
    let f = Frame {
        flags: FLAG_STOP | FLAG_CLOSING,
        ..sample()
    };
    let got = decode(&bytes_of(&f));
    assert_eq!(got, Ok(f));
    let got = got.unwrap_or_default();
    assert!(got.is_stop() && got.is_closing() && got.stops_now());
    assert!(!sample().stops_now());
    assert!(Frame {
        ttl_ms: 0,
        ..sample()
    }
    .stops_now());
}

#[test]
fn back_to_back_frames_all_decode() {
    let mut stream = Vec::new();
    let frames: Vec<Frame> = (0..5).map(|i| Frame { seq: i, ..sample() }).collect();
    for f in &frames {
        stream.extend_from_slice(&bytes_of(f));
    }
    let mut d = Decoder::new();
    let got: Vec<_> = decode_stream(&mut d, &stream);
    assert_eq!(got, frames.into_iter().map(Ok).collect::<Vec<_>>());
}

#[test]
fn corrupting_any_byte_in_any_way_rejects_the_frame() {
    let good = bytes_of(&sample());
    for pos in 0..FRAME_LEN {
        for x in 1..=255u8 {
            let mut b = good;
            b[pos] ^= x;
            assert!(decode(&b).is_err(), "pos {pos} xor {x:#x} accepted");
            let mut d = Decoder::new();
            let got = decode_stream(&mut d, &b);
            assert!(
                got.iter().all(|r| r.is_err()),
                "pos {pos} xor {x:#x} accepted by the decoder"
            );
            if pos >= 2 {
                // The sync survived: the frame is seen and rejected for its CRC.
                assert!(
                    matches!(got.first(), Some(Err(DecodeError::BadCrc { .. }))),
                    "pos {pos} xor {x:#x}: {got:?}"
                );
            }
        }
    }
}

#[test]
fn corrupt_frame_then_good_frame_finds_the_good_one() {
    let mut bad = bytes_of(&sample());
    bad[12] ^= 0x40;
    let good = Frame {
        seq: 43,
        ..sample()
    };
    let mut stream = bad.to_vec();
    stream.extend_from_slice(&bytes_of(&good));
    let mut d = Decoder::new();
    let got = decode_stream(&mut d, &stream);
    assert!(matches!(got[0], Err(DecodeError::BadCrc { .. })));
    assert_eq!(got.last(), Some(&Ok(good)));
}

fn with_crc(mut b: [u8; FRAME_LEN]) -> [u8; FRAME_LEN] {
    let crc = crc32(&b[offset::VERSION..offset::CRC]);
    b[offset::CRC..].copy_from_slice(&crc.to_le_bytes());
    b
}

#[test]
fn bad_version_with_good_crc_is_rejected() {
    // Version 1 (the 30-byte frame without a send time) is no longer accepted.
    let mut b = bytes_of(&sample());
    b[offset::VERSION] = 1;
    let b = with_crc(b);
    assert_eq!(decode(&b), Err(DecodeError::BadVersion(1)));
    let mut d = Decoder::new();
    assert_eq!(
        decode_stream(&mut d, &b),
        vec![Err(DecodeError::BadVersion(1))]
    );
}

#[test]
fn version_2_with_good_crc_is_rejected() {
    // A v2 frame (reserved byte 0 where v3 has the mode) is not read as v3.
    let mut b = bytes_of(&sample());
    b[offset::VERSION] = 2;
    assert_eq!(decode(&with_crc(b)), Err(DecodeError::BadVersion(2)));
}

#[test]
fn every_mode_byte_but_0_to_4_and_ff_is_rejected() {
    for m in 0..=255u8 {
        let mut b = bytes_of(&sample());
        b[offset::MODE] = m;
        let got = decode(&with_crc(b));
        if m <= 4 || m == MODE_NONE {
            assert_eq!(
                got,
                Ok(Frame {
                    mode: m,
                    ..sample()
                }),
                "mode {m}"
            );
        } else {
            assert_eq!(got, Err(DecodeError::BadMode(m)), "mode {m}");
        }
    }
}

#[test]
fn every_reserved_flag_bit_is_rejected() {
    for flags in 0..=255u8 {
        let mut b = bytes_of(&sample());
        b[offset::FLAGS] = flags;
        let got = decode(&with_crc(b));
        if flags & 0xFC == 0 {
            assert_eq!(got, Ok(Frame { flags, ..sample() }), "flags {flags:#04x}");
        } else {
            assert_eq!(got, Err(DecodeError::BadFlags(flags)), "flags {flags:#04x}");
        }
    }
}

#[test]
fn an_invalid_frame_encodes_to_bytes_that_decode_rejects() {
    let bad_mode = Frame {
        mode: 9,
        ..sample()
    };
    assert!(!bad_mode.is_valid());
    assert_eq!(decode(&bytes_of(&bad_mode)), Err(DecodeError::BadMode(9)));
    let bad_flags = Frame {
        flags: 0x80,
        ..sample()
    };
    assert!(!bad_flags.is_valid());
    assert_eq!(
        decode(&bytes_of(&bad_flags)),
        Err(DecodeError::BadFlags(0x80))
    );
    assert!(sample().is_valid());
}

#[test]
fn whole_buffer_without_sync_is_bad_sync() {
    let mut b = bytes_of(&sample());
    b[0] = 0;
    assert_eq!(decode(&b), Err(DecodeError::BadSync));
}

#[test]
fn resync_after_garbage_prefix_counts_skipped_bytes() {
    let f = sample();
    let garbage = [0x00, 0xA5, 0x11, 0x5A, 0xA5, 0xA5, 0xFF, 0x5A, 0x01];
    let mut stream = garbage.to_vec();
    stream.extend_from_slice(&bytes_of(&f));
    let mut d = Decoder::new();
    assert_eq!(decode_stream(&mut d, &stream), vec![Ok(f)]);
    assert_eq!(d.skipped(), garbage.len() as u64);
}

#[test]
fn false_sync_in_garbage_does_not_hide_the_frame() {
    // The garbage ends in a sync pair, so the decoder starts a false frame that swallows
    // the start of the real one; the rescan after the CRC failure must find it.
    let f = sample();
    let mut stream = vec![0x33, 0xA5, 0x5A, 0x01, 0x02];
    stream.extend_from_slice(&bytes_of(&f));
    let mut d = Decoder::new();
    let got = decode_stream(&mut d, &stream);
    assert!(matches!(got[0], Err(DecodeError::BadCrc { .. })));
    assert_eq!(got.last(), Some(&Ok(f)));
}

#[test]
fn byte_accounting_holds() {
    let mut stream = vec![1, 2, 3];
    let mut bad = bytes_of(&sample());
    bad[20] ^= 1;
    stream.extend_from_slice(&bad);
    stream.extend_from_slice(&bytes_of(&sample()));
    stream.extend_from_slice(&[0xA5, 0x5A, 9]);
    let mut d = Decoder::new();
    let got = decode_stream(&mut d, &stream);
    let ok = got.iter().filter(|r| r.is_ok()).count() as u64;
    let err = got.len() as u64 - ok;
    assert_eq!((ok, err), (1, 1));
    assert_eq!(
        stream.len() as u64,
        32 * ok + 2 * err + d.skipped() + d.pending() as u64
    );
    d.reset();
    assert_eq!(d.pending(), 0);
    assert_eq!(stream.len() as u64, 32 * ok + 2 * err + d.skipped());
}
