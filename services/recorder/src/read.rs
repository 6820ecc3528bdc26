//! Reading a recording back, whole or cut off: [`read`] goes through the file with the mcap
//! crate's linear (sans-io) reader, record by record, and returns every whole message up to
//! where the file ends, with [`End`] saying whether the file was finished and, if not,
//! where and in what it was cut off. A recorder that was killed leaves such a file.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::{op, Record};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader};

/// One channel of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    /// Its id in the file.
    pub id: u16,
    /// The topic (the iceoryx2 service recorded).
    pub topic: String,
    /// The schema's name (`soccer_msgs/msg/Detections`; empty without a schema).
    pub schema_name: String,
    /// The schema's encoding (`ros2msg`).
    pub schema_encoding: String,
    /// The schema's text.
    pub schema: Vec<u8>,
    /// The messages' encoding (`cdr`).
    pub message_encoding: String,
}

/// One message, in file order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    /// Its channel's topic.
    pub topic: Arc<str>,
    /// Its channel's id.
    pub channel_id: u16,
    /// Log time (the payload's publish time, `CLOCK_MONOTONIC` ns).
    pub log_time: u64,
    /// Publish time (the same).
    pub publish_time: u64,
    /// The message's number within its channel, from 1.
    pub sequence: u32,
    /// The message data (CDR: header and payload).
    pub data: Vec<u8>,
}

/// Where and how the file ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct End {
    /// The file was finished: footer and end magic read.
    pub finished: bool,
    /// Bytes read as whole records (and magic): the file's length when finished, else where
    /// the last whole record ends.
    pub offset: u64,
    /// Message records read (those of every topic, kept or not).
    pub messages: u64,
    /// Why the file is not whole (`cut off in a Message record at byte 123456 …`).
    pub reason: Option<String>,
}

/// A recording, read back.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recording {
    /// The file's profile (`ros2`).
    pub profile: String,
    /// Every channel, in file order.
    pub channels: Vec<Channel>,
    /// Every whole message kept, in file order.
    pub messages: Vec<Message>,
    /// Whole messages per topic, kept or not; every channel's topic is there (0: none).
    pub counts: BTreeMap<String, u64>,
    /// Attachments by name.
    pub attachments: BTreeMap<String, Vec<u8>>,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// How the file ended.
    pub end: End,
}

impl Recording {
    /// The channel of `topic`.
    pub fn channel(&self, topic: &str) -> Option<&Channel> {
        self.channels.iter().find(|c| c.topic == topic)
    }

    /// The messages of `topic`, in file order.
    pub fn messages_on<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a Message> + 'a {
        self.messages.iter().filter(move |m| &*m.topic == topic)
    }
}

/// A file that cannot be read at all.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// It cannot be opened or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// It is not an MCAP file.
    #[error("{}: not an MCAP file ({why})", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What the reader said.
        why: String,
    },
}

/// Reads the recording at `path`, every message kept.
pub fn read(path: &Path) -> Result<Recording, ReadError> {
    read_filtered(path, |_| true)
}

fn record_name(opcode: u8) -> String {
    match opcode {
        op::HEADER => "Header".into(),
        op::FOOTER => "Footer".into(),
        op::SCHEMA => "Schema".into(),
        op::CHANNEL => "Channel".into(),
        op::MESSAGE => "Message".into(),
        op::CHUNK => "Chunk".into(),
        op::MESSAGE_INDEX => "MessageIndex".into(),
        op::CHUNK_INDEX => "ChunkIndex".into(),
        op::ATTACHMENT => "Attachment".into(),
        op::ATTACHMENT_INDEX => "AttachmentIndex".into(),
        op::STATISTICS => "Statistics".into(),
        op::METADATA => "Metadata".into(),
        op::METADATA_INDEX => "MetadataIndex".into(),
        op::SUMMARY_OFFSET => "SummaryOffset".into(),
        op::DATA_END => "DataEnd".into(),
        other => format!("unknown (opcode 0x{other:02x})"),
    }
}

/// What the bytes at `offset` of `path` (of length `len`) are: why reading stopped there.
fn describe_cut(path: &Path, offset: u64, len: u64, footer_seen: bool) -> String {
    if footer_seen {
        return format!("cut off in the end magic at byte {offset}");
    }
    if offset < mcap::MAGIC.len() as u64 {
        return format!("cut off in the start magic ({len} bytes)");
    }
    if offset >= len {
        return format!(
            "ends after a whole record at byte {offset}, without summary or footer (the recorder did not finish it)"
        );
    }
    let mut head = [0u8; 9];
    let have = (len - offset) as usize;
    let got = File::open(path)
        .and_then(|mut f| {
            f.seek(SeekFrom::Start(offset))?;
            f.read(&mut head[..have.min(9)])
        })
        .unwrap_or(0);
    if got < 9 {
        return format!(
            "cut off in a record's opcode and length at byte {offset} ({got} of 9 bytes)"
        );
    }
    let body = u64::from_le_bytes(head[1..9].try_into().unwrap_or_default());
    format!(
        "cut off in a {} record at byte {offset}: {have} of its {} bytes are there",
        record_name(head[0]),
        body.saturating_add(9)
    )
}

/// Reads the recording at `path`, keeping the messages of the topics `keep` accepts (the
/// others are counted in [`End::messages`] only: a reader of the small channels need not
/// hold every camera frame).
pub fn read_filtered(path: &Path, keep: impl Fn(&str) -> bool) -> Result<Recording, ReadError> {
    let io = |source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    let mut input = BufReader::with_capacity(1 << 20, file);
    let mut reader = LinearReader::new();
    let mut out = Recording {
        profile: String::new(),
        channels: Vec::new(),
        messages: Vec::new(),
        counts: BTreeMap::new(),
        attachments: BTreeMap::new(),
        metadata: BTreeMap::new(),
        end: End {
            finished: false,
            offset: 0,
            messages: 0,
            reason: None,
        },
    };
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    let mut topics: BTreeMap<u16, (Arc<str>, bool)> = BTreeMap::new();
    let mut footer_seen = false;
    let mut failure: Option<mcap::McapError> = None;
    let mut stopped: Option<String> = None;
    while let Some(event) = reader.next_event() {
        let (opcode, data) = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let buf = reader.insert(need.max(64 * 1024));
                let got = input.read(buf).map_err(io)?;
                reader.notify_read(got);
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => (opcode, data),
            Err(e) => {
                failure = Some(e);
                break;
            }
        };
        let at = out.end.offset.max(mcap::MAGIC.len() as u64);
        let record_len = 9 + data.len() as u64;
        let record = match mcap::parse_record(opcode, data) {
            Ok(r) => r,
            Err(e) => {
                stopped = Some(format!(
                    "bad {} record at byte {at}: {e}",
                    record_name(opcode)
                ));
                break;
            }
        };
        match record {
            Record::Header(h) => out.profile = h.profile,
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            // The summary section repeats the channels (and schemas) of the data section.
            Record::Channel(c) if topics.contains_key(&c.id) => {}
            Record::Channel(c) => {
                let (schema_name, schema_encoding, schema) =
                    schemas.get(&c.schema_id).cloned().unwrap_or_default();
                topics.insert(c.id, (Arc::from(c.topic.as_str()), keep(&c.topic)));
                out.counts.entry(c.topic.clone()).or_insert(0);
                out.channels.push(Channel {
                    id: c.id,
                    topic: c.topic,
                    schema_name,
                    schema_encoding,
                    schema,
                    message_encoding: c.message_encoding,
                });
            }
            Record::Message { header, data } => {
                out.end.messages += 1;
                let (topic, kept) = topics.get(&header.channel_id).cloned().unwrap_or_else(|| {
                    (Arc::from(format!("<channel {}>", header.channel_id)), true)
                });
                *out.counts.entry(topic.to_string()).or_insert(0) += 1;
                if kept {
                    out.messages.push(Message {
                        topic,
                        channel_id: header.channel_id,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        sequence: header.sequence,
                        data: data.into_owned(),
                    });
                }
            }
            Record::Attachment { header, data, .. } => {
                out.attachments.insert(header.name, data.into_owned());
            }
            Record::Metadata(m) => {
                out.metadata.insert(m.name, m.metadata);
            }
            Record::Chunk { .. } => {
                stopped = Some(format!(
                    "a Chunk record at byte {at}: chunked files are not read (the recorder writes none)"
                ));
                break;
            }
            Record::Footer(_) => footer_seen = true,
            _ => {}
        }
        out.end.offset = at + record_len;
    }
    match (failure, stopped) {
        (_, Some(why)) => out.end.reason = Some(why),
        (Some(mcap::McapError::UnexpectedEof), None) => {
            out.end.reason = Some(describe_cut(path, out.end.offset, len, footer_seen));
        }
        (Some(mcap::McapError::BadMagic), None) if out.end.offset == 0 => {
            return Err(ReadError::NotMcap {
                path: path.to_path_buf(),
                why: "bad magic".into(),
            });
        }
        (Some(e), None) => {
            out.end.reason = Some(format!("unreadable at byte {}: {e}", out.end.offset));
        }
        (None, None) => {
            out.end.finished = footer_seen;
            out.end.offset = len;
            if !footer_seen {
                out.end.reason = Some("ends without a footer".into());
            }
        }
    }
    Ok(out)
}
