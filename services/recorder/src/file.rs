//! The MCAP file: created with every schema, channel, attachment and the `soccer` metadata
//! before any message, then one Message record per message, unchunked, so that a file cut
//! off by a killed recorder still holds every whole record written; finished (summary with
//! statistics and the channel, schema, attachment and metadata indexes, footer) on a clean
//! stop. Only the writer thread uses it: it allocates.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use runtime::config::StackConfig;
use shared_types::reports::RecordedChannel;
use shared_types::FrameHeader;

use crate::channels::Spec;

/// The MCAP profile of a recording (ROS 2's: CDR messages, ros2msg schemas).
pub const PROFILE: &str = "ros2";

/// The metadata record's name.
pub const METADATA: &str = "soccer";

/// The effective config's attachment.
pub const CONFIG_ATTACHMENT: &str = "stack.toml";

/// The name of the attachment that holds the policy file of `role` (`helpers`, `defender`):
/// the base `policy` in a folder, so a replay can write them out and name that folder.
pub fn policy_attachment(role: &str) -> String {
    format!("policy.{role}.json")
}

/// The file buffer: the writer flushes it at least every [`crate::service::FLUSH_NS`].
const BUFFER_BYTES: usize = 1 << 20;

/// What a recording starts with besides its channels.
pub struct Setup<'a> {
    /// The file to write.
    pub path: &'a Path,
    /// The stack's config.
    pub config: &'a StackConfig,
    /// The file the config was read from (attached as it is).
    pub config_file: &'a Path,
    /// Every N-th camera frame is recorded (0: none).
    pub frames_every: u32,
}

/// `CLOCK_REALTIME − CLOCK_MONOTONIC`, ns, read between two monotonic readings (the
/// tightest of a few pairs), and the monotonic time it was measured at.
pub fn realtime_offset_ns() -> (i64, u64) {
    let read = |clock| {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: a valid, writable timespec; both clocks exist on Linux.
        unsafe { libc::clock_gettime(clock, &mut ts) };
        ts.tv_sec * 1_000_000_000 + ts.tv_nsec
    };
    let mut best = (i64::MAX, 0i64, 0i64);
    for _ in 0..5 {
        let a = read(libc::CLOCK_MONOTONIC);
        let r = read(libc::CLOCK_REALTIME);
        let b = read(libc::CLOCK_MONOTONIC);
        if b - a < best.0 {
            best = (b - a, r - (a + (b - a) / 2), a + (b - a) / 2);
        }
    }
    (best.1, best.2 as u64)
}

/// Every key of `config` named `seed` or ending in `_seed`, by its path (`match.seed`).
pub fn seeds(config: &StackConfig) -> BTreeMap<String, String> {
    fn walk(v: &toml::Value, path: &str, out: &mut BTreeMap<String, String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    if (k == "seed" || k.ends_with("_seed")) && v.is_integer() {
                        out.insert(p, v.to_string());
                    } else {
                        walk(v, &p, out);
                    }
                }
            }
            toml::Value::Array(a) => {
                for (i, v) in a.iter().enumerate() {
                    walk(v, &format!("{path}[{i}]"), out);
                }
            }
            _ => {}
        }
    }
    let mut out = BTreeMap::new();
    if let Ok(v) = toml::Value::try_from(config) {
        walk(&v, "", &mut out);
    }
    out
}

/// The `soccer` metadata record of a recording of `setup`.
pub fn metadata(setup: &Setup<'_>) -> BTreeMap<String, String> {
    let c = setup.config;
    let (offset, at) = realtime_offset_ns();
    let mut m = seeds(c);
    m.insert("prefix".into(), c.stack.prefix.clone());
    m.insert("team_size".into(), c.game.team_size.to_string());
    m.insert("opponent".into(), c.game.opponent.name().to_string());
    m.insert("version".into(), env!("CARGO_PKG_VERSION").to_string());
    m.insert("realtime_offset_ns".into(), offset.to_string());
    m.insert("realtime_offset_measured_at_ns".into(), at.to_string());
    m.insert("frames_every".into(), setup.frames_every.to_string());
    m.insert(
        "strategy.policy".into(),
        c.strategy.policy.display().to_string(),
    );
    m
}

/// The files attached to a recording: the config, and the policy files it names (each
/// `(attachment name, path)`).
pub fn attachments(setup: &Setup<'_>) -> Vec<(String, PathBuf)> {
    let mut v = vec![(
        CONFIG_ATTACHMENT.to_string(),
        setup.config_file.to_path_buf(),
    )];
    let policy = &setup.config.strategy.policy;
    if !policy.as_os_str().is_empty() {
        let paths = strategy::learned::policy_paths(policy);
        for (role, path) in strategy::learned::LearnerRole::ALL.iter().zip(paths) {
            v.push((policy_attachment(role.name()), path));
        }
    }
    v
}

/// Counts of one channel, as written.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counts {
    /// Messages written.
    pub messages: u64,
    /// Their data's bytes.
    pub bytes: u64,
}

/// How a recording ended.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// Per channel.
    pub channels: Vec<RecordedChannel>,
    /// The summary and footer were written.
    pub finished: bool,
    /// Why writing stopped early.
    pub write_error: Option<String>,
    /// The file's size.
    pub file_bytes: u64,
}

/// An open recording.
pub struct Recording {
    path: PathBuf,
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    ids: Vec<u16>,
    topics: Vec<String>,
    counts: Vec<Counts>,
    image: Vec<u8>,
    error: Option<String>,
}

fn err(path: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: {e}", path.display())
}

impl Recording {
    /// Creates the file and writes everything but the messages: header, schemas, channels,
    /// attachments, metadata; flushed.
    pub fn create(setup: &Setup<'_>, channels: &[Spec]) -> Result<Recording, String> {
        let path = setup.path;
        let attach: Vec<(String, Vec<u8>, u64)> = attachments(setup)
            .into_iter()
            .map(|(name, p)| {
                let bytes = std::fs::read(&p).map_err(|e| err(&p, e))?;
                let mtime = std::fs::metadata(&p)
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                    .map_or(0, |d| d.as_nanos() as u64);
                Ok((name, bytes, mtime))
            })
            .collect::<Result<_, String>>()?;
        let file = File::create(path).map_err(|e| err(path, e))?;
        let options = mcap::WriteOptions::new()
            .use_chunks(false)
            .compression(None)
            .profile(PROFILE)
            .library(format!("soccer-recorder {}", env!("CARGO_PKG_VERSION")));
        let mut w = options
            .create(BufWriter::with_capacity(BUFFER_BYTES, file))
            .map_err(|e| err(path, e))?;
        let now = shared_types::time::monotonic_ns();
        let mut ids = Vec::with_capacity(channels.len());
        for c in channels {
            let schema = w
                .add_schema(
                    &c.kind.schema_name(),
                    "ros2msg",
                    c.kind.schema_text().as_bytes(),
                )
                .map_err(|e| err(path, e))?;
            let id = w
                .add_channel(schema, &c.topic, "cdr", &BTreeMap::new())
                .map_err(|e| err(path, e))?;
            ids.push(id);
        }
        for (name, data, create_time) in attach {
            let media_type = if name.ends_with(".toml") {
                "application/toml"
            } else {
                "application/json"
            };
            w.attach(&mcap::Attachment {
                log_time: now,
                create_time,
                name,
                media_type: media_type.into(),
                data: data.into(),
            })
            .map_err(|e| err(path, e))?;
        }
        w.write_metadata(&mcap::records::Metadata {
            name: METADATA.into(),
            metadata: metadata(setup),
        })
        .map_err(|e| err(path, e))?;
        w.flush().map_err(|e| err(path, e))?;
        Ok(Recording {
            path: path.to_path_buf(),
            mcap: Some(w),
            ids,
            topics: channels.iter().map(|c| c.topic.clone()).collect(),
            counts: vec![Counts::default(); channels.len()],
            image: Vec::new(),
            error: None,
        })
    }

    fn failed(&mut self, e: impl std::fmt::Display) {
        let why = err(&self.path, e);
        log::error!("the recording stops here: {why}");
        self.error = Some(why);
        // Dropped without its summary: the file ends at its last whole record.
        if let Some(w) = self.mcap.take() {
            drop(w.into_inner());
        }
    }

    /// Writes one message of channel `channel` (its index in the setup's list).
    pub fn write(&mut self, channel: usize, sequence: u32, log_time: u64, data: &[u8]) {
        let (Some(w), Some(&id)) = (self.mcap.as_mut(), self.ids.get(channel)) else {
            return;
        };
        let header = MessageHeader {
            channel_id: id,
            sequence,
            log_time,
            publish_time: log_time,
        };
        match w.write_to_known_channel(&header, data) {
            Ok(()) => {
                let c = &mut self.counts[channel];
                c.messages += 1;
                c.bytes += data.len() as u64;
            }
            Err(e) => self.failed(e),
        }
    }

    /// Writes one camera frame of channel `channel` as an Image.
    pub fn write_frame(
        &mut self,
        channel: usize,
        sequence: u32,
        header: &FrameHeader,
        pixels: &[u8],
    ) {
        let frame = crate::image::Frame {
            stamp_ns: header.capture_ns,
            width: header.width,
            height: header.height,
            step: header.stride_bytes,
            pixels,
        };
        let mut image = std::mem::take(&mut self.image);
        crate::image::encode_into(&frame, &mut image);
        self.write(channel, sequence, header.publish_ns, &image);
        self.image = image;
    }

    /// Hands what is buffered to the file.
    pub fn flush(&mut self) {
        if let Some(w) = self.mcap.as_mut() {
            if let Err(e) = w.flush() {
                self.failed(e);
            }
        }
    }

    /// Finishes the file (if nothing failed) and says how it ended; `dropped` per channel
    /// comes from the receiver.
    pub fn finish(mut self, dropped: &[u64]) -> Outcome {
        let mut finished = false;
        if let Some(mut w) = self.mcap.take() {
            match w.finish() {
                Ok(_) => match w.into_inner().into_inner() {
                    Ok(f) => {
                        finished = true;
                        if let Err(e) = f.sync_all() {
                            log::warn!("{}", err(&self.path, e));
                        }
                    }
                    Err(e) => self.error = Some(err(&self.path, e.error())),
                },
                Err(e) => self.failed(e),
            }
        }
        let file_bytes = std::fs::metadata(&self.path).map_or(0, |m| m.len());
        let channels = self
            .topics
            .iter()
            .zip(&self.counts)
            .enumerate()
            .map(|(i, (topic, c))| RecordedChannel {
                topic: topic.clone(),
                messages: c.messages,
                bytes: c.bytes,
                dropped: dropped.get(i).copied().unwrap_or(0),
            })
            .collect();
        Outcome {
            channels,
            finished: finished && self.error.is_none(),
            write_error: self.error,
            file_bytes,
        }
    }
}
