//! A recording written by the recorder's file writer reads back whole, and a file cut off at
//! any byte reads back as every whole message before the cut, with the cut named.

use std::path::{Path, PathBuf};

use recorder::channels::{self, Kind};
use recorder::file::{self, Recording, Setup};
use recorder::{decode, encode, read};
use runtime::config::StackConfig;
use shared_types::{FrameHeader, GameState, LinkStatus, RobotCommand};

fn config_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/stack.toml")
}

fn config() -> StackConfig {
    StackConfig::load(&config_file()).expect("the shipped config")
}

/// Writes a small recording to `path`: 40 messages on three channels and two frames;
/// `finish` or not (as if the recorder was killed after its last flush).
fn write(path: &Path, finish: bool) -> (Vec<channels::Spec>, Vec<(String, Vec<u8>)>) {
    let cfg = config();
    let cf = config_file();
    let setup = Setup {
        path,
        config: &cfg,
        config_file: &cf,
        frames_every: 3,
    };
    let specs = channels::list(&cfg, 3);
    let mut rec = Recording::create(&setup, &specs).expect("created");
    let idx = |topic: &str| specs.iter().position(|s| s.topic == topic).unwrap();
    let mut written = Vec::new();
    for i in 0..40u32 {
        let (topic, data) = match i % 3 {
            0 => {
                let mut c = RobotCommand {
                    robot_id: 2,
                    left_mm_s: i as f32 * 1.5,
                    ..Default::default()
                };
                c.stamp.publish_ns = 1_000 + u64::from(i);
                ("soccer/robot/2/command", encode(&c))
            }
            1 => {
                let g = GameState {
                    t_ns: 1_000 + u64::from(i),
                    score_us: i,
                    ..Default::default()
                };
                ("soccer/referee/game_state", encode(&g))
            }
            _ => {
                let l = LinkStatus {
                    t_ns: 1_000 + u64::from(i),
                    robot_id: 4,
                    ..Default::default()
                };
                ("soccer/robot/4/link", encode(&l))
            }
        };
        rec.write(idx(topic), i / 3 + 1, 1_000 + u64::from(i), &data);
        written.push((topic.to_string(), data));
        if i == 20 {
            let header = FrameHeader {
                frame_no: 3,
                capture_ns: 900,
                publish_ns: 1_020,
                width: 4,
                height: 2,
                stride_bytes: 12,
                format: 1,
            };
            let pixels: Vec<u8> = (0..24).collect();
            rec.write_frame(idx("soccer/camera/frame"), 1, &header, &pixels);
            written.push(("soccer/camera/frame".into(), Vec::new()));
        }
    }
    if finish {
        let out = rec.finish(&vec![0; specs.len()]);
        assert!(out.finished, "{:?}", out.write_error);
        assert_eq!(out.channels.iter().map(|c| c.messages).sum::<u64>(), 41);
    } else {
        rec.flush();
        // Neither finished nor dropped (its drop would finish it): as a killed process.
        std::mem::forget(rec);
    }
    (specs, written)
}

#[test]
fn a_finished_recording_reads_back_whole() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.mcap");
    let (specs, written) = write(&path, true);
    let r = read(&path).unwrap();
    assert!(r.end.finished, "{:?}", r.end);
    assert_eq!(r.end.reason, None);
    assert_eq!(r.end.offset, std::fs::metadata(&path).unwrap().len());
    assert_eq!(r.end.messages, 41);
    assert_eq!(r.profile, file::PROFILE);
    let topics: Vec<&str> = r.channels.iter().map(|c| c.topic.as_str()).collect();
    let expected: Vec<&str> = specs.iter().map(|s| s.topic.as_str()).collect();
    assert_eq!(topics, expected);
    for (c, s) in r.channels.iter().zip(&specs) {
        assert_eq!(c.schema_name, s.kind.schema_name());
        assert_eq!(c.schema_encoding, "ros2msg");
        assert_eq!(c.message_encoding, "cdr");
        assert_eq!(c.schema, s.kind.schema_text().into_bytes());
    }
    for (m, (topic, data)) in r.messages.iter().zip(&written) {
        assert_eq!(&*m.topic, topic);
        if !data.is_empty() {
            assert_eq!(&m.data, data);
        }
        assert_eq!(m.log_time, m.publish_time);
    }
    let frame = r.messages_on("soccer/camera/frame").next().unwrap();
    let img = recorder::image::decode(&frame.data).unwrap();
    assert_eq!(
        (img.width, img.height, img.step, img.stamp_ns),
        (4, 2, 12, 900)
    );
    assert_eq!(frame.log_time, 1_020);
    let games: Vec<GameState> = r
        .messages_on("soccer/referee/game_state")
        .map(|m| decode(&m.data).unwrap())
        .collect();
    assert_eq!(games.len(), 13);
    assert_eq!(games[2].score_us, 7);
    let seqs: Vec<u32> = r
        .messages_on("soccer/robot/4/link")
        .map(|m| m.sequence)
        .collect();
    assert_eq!(seqs, (1..=13).collect::<Vec<_>>());
    assert_eq!(
        r.attachments[file::CONFIG_ATTACHMENT],
        std::fs::read(config_file()).unwrap()
    );
    let meta = &r.metadata[file::METADATA];
    assert_eq!(meta["match.seed"], "1");
    assert_eq!(meta["prefix"], "soccer");
    assert_eq!(meta["team_size"], "5");
    assert_eq!(meta["frames_every"], "3");
    assert!(meta["realtime_offset_ns"].parse::<i64>().unwrap() > 0);
    assert!(specs.iter().any(|s| s.kind == Kind::StageInputs));
}

#[test]
fn a_file_cut_off_anywhere_reads_back_to_its_last_whole_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("whole.mcap");
    write(&path, true);
    let whole = read(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let cut_path = dir.path().join("cut.mcap");
    let mut seen_in_message = false;
    let mut last = 0;
    let mut cuts: Vec<usize> = (0..bytes.len()).step_by(37).collect();
    cuts.extend([
        0,
        3,
        8,
        9,
        20,
        bytes.len() - 9,
        bytes.len() - 4,
        bytes.len() - 1,
    ]);
    cuts.sort_unstable();
    for cut in cuts {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let r = read(&cut_path).unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
        assert!(!r.end.finished, "cut at {cut}");
        let why = r.end.reason.clone().unwrap();
        assert!(r.end.offset <= cut as u64, "cut at {cut}: {:?}", r.end);
        let n = r.messages.len();
        assert!(
            n >= last,
            "cut at {cut}: fewer messages than at an earlier cut"
        );
        last = n;
        assert_eq!(r.messages[..], whole.messages[..n], "cut at {cut}");
        assert_eq!(r.end.messages, n as u64);
        if why.contains("in a Message record") {
            seen_in_message = true;
            assert!(why.contains(&format!("at byte {}", r.end.offset)), "{why}");
        }
        // Cut where the whole records end, the file reads the same, the cut named as such.
        if r.end.offset >= 8 && r.end.offset < cut as u64 {
            std::fs::write(&cut_path, &bytes[..r.end.offset as usize]).unwrap();
            let again = read(&cut_path).unwrap();
            assert_eq!(again.messages.len(), n);
            let why = again.end.reason.as_deref().unwrap();
            assert!(
                why.contains("ends after a whole record") || why.contains("in the end magic"),
                "{:?}",
                again.end
            );
        }
    }
    assert!(seen_in_message, "some cut fell inside a Message record");
    assert_eq!(last, 41);
}

#[test]
fn a_recording_whose_writer_was_killed_holds_every_message_written_before_its_last_flush() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.mcap");
    write(&path, false);
    let r = read(&path).unwrap();
    assert!(!r.end.finished);
    assert_eq!(r.messages.len(), 41);
    assert!(r.end.reason.unwrap().contains("without summary or footer"));
    assert_eq!(r.metadata[file::METADATA]["prefix"], "soccer");
}

#[test]
fn a_file_that_is_not_mcap_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.mcap");
    std::fs::write(&path, b"not an mcap file at all").unwrap();
    assert!(matches!(
        read(&path),
        Err(recorder::ReadError::NotMcap { .. })
    ));
    assert!(matches!(
        read(&dir.path().join("missing.mcap")),
        Err(recorder::ReadError::Io { .. })
    ));
}
