//! Fuzzing the robot's side of SRP with proptest: arbitrary bytes in arbitrary chunks, valid
//! frames mixed with garbage, and the acceptance rules against every kind of foreign, old or
//! replayed frame. The decoder property runs [`DECODER_CASES`] cases (at least 100 000, the
//! issue's bar); the others fewer, as each case is a longer sequence.
//!
//! What is checked:
//! * the decoder never panics, accounts for every byte, and gives the same results however
//!   the stream is cut into reads;
//! * every valid frame embedded in garbage is still found, in order (see [`Expected`] for
//!   the one case no decoder can resolve: a cut-off frame completed by chance);
//! * the acceptor takes only frames for its own port and service, of the session of its
//!   connection, each with a sequence number newer than the last one accepted; a replay of
//!   any frame accepted within the last 2³¹ sequence numbers is refused;
//! * a frame with a valid CRC but a bad version, a bad mode byte or a reserved flag bit set
//!   is rejected for exactly that (never decoded, so never accepted), and the valid frame
//!   right after it is still decoded and accepted.

use proptest::prelude::*;
use srp::{
    crc32, encode, offset, seq_newer, Acceptor, DecodeError, Decoder, Frame, Verdict,
    FLAGS_RESERVED, FRAME_LEN, MODE_NONE, VERSION,
};

/// Cases of the decoder property.
const DECODER_CASES: u32 = 100_000;
/// Cases of each acceptor property.
const ACCEPTOR_CASES: u32 = 20_000;
/// Cases of the property of frames that are invalid under a valid CRC.
const INVALID_CASES: u32 = 20_000;

const OWN_PORT: u8 = 12;
const OWN_SERVICE: u16 = 4098;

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

/// What makes a frame with a valid CRC invalid.
#[derive(Debug, Clone, Copy)]
enum Defect {
    /// A version byte other than [`VERSION`].
    Version(u8),
    /// A mode byte other than 0..=4 and [`MODE_NONE`].
    Mode(u8),
    /// These reserved flag bits set (non-zero, within [`FLAGS_RESERVED`]).
    Flags(u8),
}

fn defect() -> impl Strategy<Value = Defect> {
    prop_oneof![
        any::<u8>()
            .prop_filter("not the version", |v| *v != VERSION)
            .prop_map(Defect::Version),
        (5u8..MODE_NONE).prop_map(Defect::Mode),
        (1u8..64).prop_map(|r| Defect::Flags(r << 2)),
    ]
}

/// `f` encoded with `defect`, the CRC computed over the bytes as they are: only the defect
/// is wrong. Returns the bytes and the error [`srp::decode`] must give.
fn invalid_bytes(f: &Frame, defect: Defect) -> ([u8; FRAME_LEN], DecodeError) {
    let mut b = bytes_of(f);
    let err = match defect {
        Defect::Version(v) => {
            b[offset::VERSION] = v;
            DecodeError::BadVersion(v)
        }
        Defect::Mode(m) => {
            b[offset::MODE] = m;
            DecodeError::BadMode(m)
        }
        Defect::Flags(r) => {
            b[offset::FLAGS] |= r & FLAGS_RESERVED;
            DecodeError::BadFlags(b[offset::FLAGS])
        }
    };
    let crc = crc32(&b[offset::VERSION..offset::CRC]);
    b[offset::CRC..].copy_from_slice(&crc.to_le_bytes());
    (b, err)
}

/// A piece of a stream on the link.
#[derive(Debug, Clone)]
enum Piece {
    /// Bytes that are not a frame: uniform, or rich in sync bytes so that false frame
    /// starts are common.
    Garbage(Vec<u8>),
    /// A valid frame.
    Frame(Frame),
    /// A valid frame cut short (a link that broke mid-frame).
    Truncated(Frame, usize),
    /// A frame with a valid CRC that is invalid for one [`Defect`].
    Invalid(Frame, Defect),
}

fn garbage(max: usize) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        prop::collection::vec(any::<u8>(), 0..max),
        prop::collection::vec(
            prop_oneof![
                2 => any::<u8>(),
                1 => Just(0xA5u8),
                1 => Just(0x5Au8),
            ],
            0..max,
        ),
    ]
}

fn piece() -> impl Strategy<Value = Piece> {
    prop_oneof![
        3 => garbage(80).prop_map(Piece::Garbage),
        3 => any_frame().prop_map(Piece::Frame),
        1 => (any_frame(), 1..FRAME_LEN).prop_map(|(f, n)| Piece::Truncated(f, n)),
        1 => (any_frame(), defect()).prop_map(|(f, d)| Piece::Invalid(f, d)),
    ]
}

fn bytes_of(f: &Frame) -> [u8; FRAME_LEN] {
    let mut b = [0u8; FRAME_LEN];
    encode(f, &mut b);
    b
}

/// What the decoder must find for one embedded frame: the frame itself or, if a truncated
/// frame starts less than 32 bytes before it, possibly that truncated frame instead.
///
/// A frame cut short is valid but for its missing tail. If the bytes that follow it happen
/// to equal that tail (1 in 256 when one byte is missing), the decoder completes the cut
/// frame — a frame that really was sent, accepted whole — and the following frame loses its
/// first bytes. No decoder can tell the two apart; the property allows exactly that.
#[derive(Debug)]
struct Expected {
    frame: Frame,
    or_truncated: Option<Frame>,
}

/// The stream and what must be found in it, in order.
fn assemble(pieces: &[Piece]) -> (Vec<u8>, Vec<Expected>) {
    let mut stream = Vec::new();
    let mut expected = Vec::new();
    // The last truncated frame and where it starts.
    let mut truncated: Option<(Frame, usize)> = None;
    for p in pieces {
        match p {
            Piece::Garbage(g) => stream.extend_from_slice(g),
            Piece::Frame(f) => {
                let or_truncated = truncated
                    .filter(|(_, at)| stream.len() - at < FRAME_LEN)
                    .map(|(t, _)| t);
                stream.extend_from_slice(&bytes_of(f));
                expected.push(Expected {
                    frame: *f,
                    or_truncated,
                });
            }
            Piece::Truncated(f, n) => {
                truncated = Some((*f, stream.len()));
                stream.extend_from_slice(&bytes_of(f)[..*n]);
            }
            Piece::Invalid(f, d) => stream.extend_from_slice(&invalid_bytes(f, *d).0),
        }
    }
    (stream, expected)
}

/// Whether the decoded frames `hay` contain every expectation, in order (earliest match
/// first, which finds a match whenever one exists).
fn all_found(expected: &[Expected], hay: &[Frame]) -> bool {
    let mut it = hay.iter();
    expected
        .iter()
        .all(|e| it.any(|h| *h == e.frame || Some(*h) == e.or_truncated))
}

/// One case of the decoder property (see the module docs).
fn check_decoder(pieces: &[Piece], cuts: &[usize]) -> Result<(), TestCaseError> {
    let (stream, embedded) = assemble(pieces);

    // Byte by byte.
    let mut one = Decoder::new();
    let by_byte: Vec<_> = stream.iter().filter_map(|&b| one.push(b)).collect();

    // In reads of the sizes in `cuts`, cycling, as the firmware gets them from a socket.
    let mut chunked = Decoder::new();
    let mut by_chunk = Vec::new();
    let mut rest = &stream[..];
    let mut i = 0;
    while !rest.is_empty() {
        let n = cuts[i % cuts.len()].min(rest.len());
        let (chunk, tail) = rest.split_at(n);
        by_chunk.extend(chunked.feed(chunk));
        rest = tail;
        i += 1;
    }
    prop_assert_eq!(&by_byte, &by_chunk, "results depend on the chunking");
    prop_assert_eq!(one.skipped(), chunked.skipped());
    prop_assert_eq!(one.pending(), chunked.pending());

    let ok: Vec<Frame> = by_byte.iter().filter_map(|r| r.ok()).collect();
    let err = by_byte.len() - ok.len();
    prop_assert_eq!(
        stream.len() as u64,
        32 * ok.len() as u64 + 2 * err as u64 + one.skipped() + one.pending() as u64,
        "every byte accounted for"
    );
    prop_assert!(one.pending() < FRAME_LEN);
    prop_assert!(
        ok.iter().all(Frame::is_valid),
        "an invalid frame was decoded: {:?}",
        ok
    );
    prop_assert!(
        all_found(&embedded, &ok),
        "embedded frames {:?} not all found in {:?}",
        embedded,
        ok
    );
    Ok(())
}

#[test]
fn decoder_finds_every_embedded_frame_in_any_chunking_and_never_panics() {
    use std::sync::atomic::{AtomicU64, Ordering};
    let cases = AtomicU64::new(0);
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases: DECODER_CASES,
        failure_persistence: None,
        ..ProptestConfig::default()
    });
    let strategy = (
        prop::collection::vec(piece(), 0..8),
        prop::collection::vec(1usize..97, 1..12),
    );
    let result = runner.run(&strategy, |(pieces, cuts)| {
        cases.fetch_add(1, Ordering::Relaxed);
        check_decoder(&pieces, &cuts)
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let ran = cases.load(Ordering::Relaxed);
    eprintln!("decoder property: {ran} cases");
    assert!(ran >= u64::from(DECODER_CASES), "only {ran} cases ran");
}

/// A frame as the acceptor sees it, drawn so that foreign frames, other sessions, replays
/// and sequence wrap-around all come up often.
fn link_frame() -> impl Strategy<Value = Frame> {
    (
        prop_oneof![6 => Just(OWN_PORT), 1 => any::<u8>()],
        prop_oneof![6 => Just(OWN_SERVICE), 1 => any::<u16>()],
        prop_oneof![6 => Just(7u32), 1 => Just(8u32), 1 => any::<u32>()],
        prop_oneof![
            4 => 0u32..40,
            2 => (u32::MAX - 20)..=u32::MAX,
            1 => any::<u32>(),
        ],
    )
        .prop_map(|(port, service, session, seq)| Frame {
            port,
            service,
            session,
            seq,
            frame_no: seq,
            ..Frame::default()
        })
}

#[derive(Debug, Clone)]
enum Event {
    Frame(Frame),
    /// A new connection (or power-up): the session starts anew.
    Reconnect,
}

fn event() -> impl Strategy<Value = Event> {
    prop_oneof![
        20 => link_frame().prop_map(Event::Frame),
        1 => Just(Event::Reconnect),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: ACCEPTOR_CASES,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn acceptor_takes_only_own_frames_of_its_session_newer_than_the_last(
        events in prop::collection::vec(event(), 1..60),
    ) {
        let mut a = Acceptor::new(OWN_PORT, OWN_SERVICE);
        // Frames accepted since the last reconnect, in order.
        let mut accepted: Vec<Frame> = Vec::new();
        for e in &events {
            let f = match e {
                Event::Reconnect => {
                    a.reset_session();
                    accepted.clear();
                    continue;
                }
                Event::Frame(f) => *f,
            };
            let v = a.accept(&f);
            let own = f.port == OWN_PORT && f.service == OWN_SERVICE;
            if !own {
                prop_assert_eq!(v, Verdict::Foreign, "{:?}", f);
                continue;
            }
            match accepted.last() {
                None => prop_assert_eq!(v, Verdict::Accepted, "first own frame: {:?}", f),
                Some(_) if accepted[0].session != f.session => {
                    prop_assert_eq!(v, Verdict::OldSession, "{:?}", f)
                }
                Some(last) => {
                    let want = if seq_newer(f.seq, last.seq) {
                        Verdict::Accepted
                    } else {
                        Verdict::Stale
                    };
                    prop_assert_eq!(v, want, "after seq {}: {:?}", last.seq, f);
                }
            }
            if v == Verdict::Accepted {
                accepted.push(f);
            }
            prop_assert_eq!(a.session(), accepted.first().map(|f| f.session));
            prop_assert_eq!(a.last_seq(), accepted.last().map(|f| f.seq));
        }
        // No replay: every frame accepted on this connection within the last 2³¹ sequence
        // numbers (serial-number arithmetic cannot see further back; a transmitter at
        // 130 frames/s needs half a year to get there) is refused a second time.
        let mut behind = 0u64;
        for w in accepted.windows(2).rev() {
            behind += u64::from(w[1].seq.wrapping_sub(w[0].seq));
            if behind >= 1 << 31 {
                break;
            }
            prop_assert_eq!(a.accept(&w[0]), Verdict::Stale, "replay of {:?}", w[0]);
        }
        if let Some(last) = accepted.last() {
            prop_assert_eq!(a.accept(last), Verdict::Stale, "replay of the last frame");
        }
        // Accepted sequence numbers only ever move forward.
        for w in accepted.windows(2) {
            prop_assert!(seq_newer(w[1].seq, w[0].seq), "{:?}", w);
        }
    }

    #[test]
    fn decoder_and_acceptor_pass_only_fresh_own_frames_from_a_noisy_link(
        frames in prop::collection::vec(link_frame(), 1..30),
        noise in prop::collection::vec(garbage(40), 30),
        replays in prop::collection::vec(any::<prop::sample::Index>(), 0..10),
    ) {
        // Frames with garbage between, then replays of frames already sent.
        let mut stream = Vec::new();
        for (f, g) in frames.iter().zip(noise.iter().cycle()) {
            stream.extend_from_slice(g);
            stream.extend_from_slice(&bytes_of(f));
        }
        for r in &replays {
            stream.extend_from_slice(&bytes_of(r.get(&frames)));
        }
        let mut d = Decoder::new();
        let mut a = Acceptor::new(OWN_PORT, OWN_SERVICE);
        let mut passed = Vec::new();
        for f in d.feed(&stream).flatten() {
            if a.accept(&f) == Verdict::Accepted {
                passed.push(f);
            }
        }
        for f in &passed {
            prop_assert!(f.port == OWN_PORT && f.service == OWN_SERVICE, "{:?}", f);
            prop_assert_eq!(f.session, passed[0].session, "one session per connection");
        }
        for w in passed.windows(2) {
            prop_assert!(seq_newer(w[1].seq, w[0].seq), "sequence went back: {:?}", w);
        }
        // The first own frame sent is always taken (garbage cannot hide it).
        if let Some(first) = frames
            .iter()
            .find(|f| f.port == OWN_PORT && f.service == OWN_SERVICE)
        {
            prop_assert_eq!(passed.first(), Some(first));
        }
    }
}

/// One invalid frame (valid CRC) and the valid frame right after it, after some garbage.
#[derive(Debug, Clone)]
struct InvalidThenValid {
    garbage: Vec<u8>,
    invalid: Frame,
    defect: Defect,
    valid: Frame,
}

fn invalid_then_valid() -> impl Strategy<Value = Vec<InvalidThenValid>> {
    prop::collection::vec((garbage(60), any_frame(), defect(), any_frame()), 1..6).prop_map(
        |pairs| {
            // Both frames of each pair are otherwise acceptable: own port, service and session,
            // each newer than the last, so the acceptor would take the invalid one if the
            // decoder let it through.
            let mut seq = 100u32;
            pairs
                .into_iter()
                .map(|(garbage, invalid, defect, valid)| {
                    let own = |f: Frame, seq: u32| Frame {
                        port: OWN_PORT,
                        service: OWN_SERVICE,
                        session: 7,
                        seq,
                        ..f
                    };
                    seq += 2;
                    InvalidThenValid {
                        garbage,
                        invalid: own(invalid, seq - 1),
                        defect,
                        valid: own(valid, seq),
                    }
                })
                .collect()
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: INVALID_CASES,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn frames_invalid_under_a_valid_crc_are_rejected_and_the_next_frame_is_still_taken(
        pairs in invalid_then_valid(),
        cuts in prop::collection::vec(1usize..97, 1..12),
    ) {
        let mut stream = Vec::new();
        let mut want_errors = Vec::new();
        for p in &pairs {
            stream.extend_from_slice(&p.garbage);
            let (b, err) = invalid_bytes(&p.invalid, p.defect);
            stream.extend_from_slice(&b);
            want_errors.push(err);
            stream.extend_from_slice(&bytes_of(&p.valid));
        }
        // Fed in reads of arbitrary sizes, as the firmware gets them.
        let mut d = Decoder::new();
        let mut a = Acceptor::new(OWN_PORT, OWN_SERVICE);
        let (mut accepted, mut rejected, mut errors) = (Vec::new(), 0u64, Vec::new());
        let mut rest = &stream[..];
        let mut i = 0;
        while !rest.is_empty() {
            let n = cuts[i % cuts.len()].min(rest.len());
            let (chunk, tail) = rest.split_at(n);
            for r in d.feed(chunk) {
                match r {
                    Ok(f) => {
                        prop_assert_eq!(a.accept(&f), Verdict::Accepted, "{:?}", f);
                        accepted.push(f);
                    }
                    Err(e) => {
                        rejected += 1;
                        if !matches!(e, DecodeError::BadCrc { .. }) {
                            errors.push(e);
                        }
                    }
                }
            }
            rest = tail;
            i += 1;
        }
        // Garbage can only make candidates that fail their CRC; each invalid frame is
        // rejected for its own defect, in order.
        prop_assert_eq!(&errors, &want_errors);
        prop_assert!(rejected >= pairs.len() as u64);
        let valid: Vec<Frame> = pairs.iter().map(|p| p.valid).collect();
        prop_assert_eq!(accepted, valid, "only the valid frames are decoded and accepted");
    }
}
