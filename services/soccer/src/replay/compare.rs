//! Replayed messages against recorded ones, byte for byte; the first difference named by its
//! message and field.

use super::log::Message;

/// One output topic compared.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TopicResult {
    /// The topic.
    pub topic: String,
    /// Messages in the recording.
    pub recorded: usize,
    /// Messages the replay sent.
    pub replayed: usize,
    /// Pairs compared (the first `compared` of each).
    pub compared: usize,
    /// Of those, identical bit for bit.
    pub identical: usize,
    /// Pairs that differ, and (on a whole replay) a count that does.
    pub different: usize,
    /// The first difference.
    pub first: Option<Difference>,
}

/// A message that differs.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Difference {
    /// Its topic.
    pub topic: String,
    /// Its number in the topic, from 0.
    pub index: usize,
    /// Its recorded log (publish) time; for a message the recording lacks, the last one's.
    pub log_time_ns: u64,
    /// The field that differs first (`robots[2].left_mm_s`), or `message` when one side has
    /// no such message.
    pub field: String,
    /// The recorded value.
    pub recorded: String,
    /// The replayed value.
    pub replayed: String,
}

impl core::fmt::Display for Difference {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} message {} (log time {:.6} s): {}: recorded {}, replayed {}",
            self.topic,
            self.index,
            self.log_time_ns as f64 * 1e-9,
            self.field,
            self.recorded,
            self.replayed
        )
    }
}

/// Compares `replayed` with the `recorded` messages of `topic`, pair by pair; with `whole`,
/// a different count is a difference too (otherwise the replay or the file ended early and
/// only the pairs are compared).
pub fn topic(
    topic: &str,
    layout: Option<&recorder::Layout>,
    recorded: &[Message<'_>],
    replayed: &[Vec<u8>],
    whole: bool,
) -> TopicResult {
    let compared = recorded.len().min(replayed.len());
    let mut r = TopicResult {
        topic: topic.to_string(),
        recorded: recorded.len(),
        replayed: replayed.len(),
        compared,
        identical: 0,
        different: 0,
        first: None,
    };
    for (i, (rec, rep)) in recorded.iter().zip(replayed).enumerate() {
        if rec.data == rep.as_slice() {
            r.identical += 1;
            continue;
        }
        r.different += 1;
        if r.first.is_none() {
            let d = layout.and_then(|l| recorder::first_difference(l, rec.data, rep));
            let (field, recorded, replayed) = match d {
                Some(d) => (d.path, d.left, d.right),
                None => (
                    "bytes".into(),
                    format!("{:02x?}", rec.data),
                    format!("{rep:02x?}"),
                ),
            };
            r.first = Some(Difference {
                topic: topic.to_string(),
                index: i,
                log_time_ns: rec.log_time,
                field,
                recorded,
                replayed,
            });
        }
    }
    if whole && recorded.len() != replayed.len() {
        r.different += 1;
        if r.first.is_none() {
            let present = |n: usize| if n > compared { "present" } else { "absent" };
            r.first = Some(Difference {
                topic: topic.to_string(),
                index: compared,
                log_time_ns: recorded.last().map_or(0, |m| m.log_time),
                field: "message".into(),
                recorded: present(recorded.len()).into(),
                replayed: present(replayed.len()).into(),
            });
        }
    }
    r
}
