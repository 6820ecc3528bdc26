//! Property tests of the codec: no input makes the decoder panic, a frame is found after any
//! garbage, every frame round-trips.

use proptest::prelude::*;
use srp::{decode, encode, DecodeError, Decoder, Frame, FRAME_LEN, MODE_NONE};

fn any_frame() -> impl Strategy<Value = Frame> {
    (
        any::<u8>(),
        any::<u16>(),
        any::<u32>(),
        any::<u32>(),
        any::<u32>(),
        any::<u16>(),
        any::<i16>(),
        any::<i16>(),
        0u8..4,
        prop_oneof![0u8..=4, Just(MODE_NONE)],
        any::<u16>(),
    )
        .prop_map(
            |(
                port,
                service,
                session,
                seq,
                frame_no,
                ttl_ms,
                left_mm_s,
                right_mm_s,
                flags,
                mode,
                sent_ms,
            )| Frame {
                port,
                service,
                session,
                seq,
                frame_no,
                ttl_ms,
                left_mm_s,
                right_mm_s,
                flags,
                mode,
                sent_ms,
            },
        )
}

/// Garbage rich in sync bytes, so that false frame starts are common.
fn garbage(max: usize) -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(
        prop_oneof![
            3 => any::<u8>(),
            1 => Just(0xA5u8),
            1 => Just(0x5Au8),
        ],
        0..max,
    )
}

proptest! {
    #[test]
    fn arbitrary_streams_never_panic_and_account_for_every_byte(bytes in garbage(600)) {
        let mut d = Decoder::new();
        let mut ok = 0u64;
        let mut err = 0u64;
        for r in d.feed(&bytes) {
            match r {
                Ok(_) => ok += 1,
                Err(_) => err += 1,
            }
        }
        prop_assert_eq!(
            bytes.len() as u64,
            32 * ok + 2 * err + d.skipped() + d.pending() as u64
        );
    }

    #[test]
    fn frame_after_garbage_is_found(prefix in garbage(200), frame in any_frame()) {
        let mut b = [0u8; FRAME_LEN];
        encode(&frame, &mut b);
        let mut stream = prefix;
        stream.extend_from_slice(&b);
        let mut d = Decoder::new();
        let got: Vec<_> = d.feed(&stream).collect();
        prop_assert_eq!(got.last(), Some(&Ok(frame)));
        prop_assert_eq!(d.pending(), 0);
    }

    #[test]
    fn any_invalid_mode_or_flags_is_rejected_for_it(
        frame in any_frame(),
        mode in any::<u8>(),
        flags in any::<u8>(),
    ) {
        let f = Frame { mode, flags, ..frame };
        let mut b = [0u8; FRAME_LEN];
        encode(&f, &mut b);
        let want = if flags & 0xFC != 0 {
            Err(DecodeError::BadFlags(flags))
        } else if mode > 4 && mode != MODE_NONE {
            Err(DecodeError::BadMode(mode))
        } else {
            Ok(f)
        };
        prop_assert_eq!(f.is_valid(), want.is_ok());
        prop_assert_eq!(decode(&b), want);
    }

    #[test]
    fn any_frame_round_trips(frame in any_frame()) {
        let mut b = [0u8; FRAME_LEN];
        encode(&frame, &mut b);
        prop_assert_eq!(decode(&b), Ok(frame));
        let mut d = Decoder::new();
        let got: Vec<_> = d.feed(&b).collect();
        prop_assert_eq!(got, vec![Ok(frame)]);
    }
}
