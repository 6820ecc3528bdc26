//! A recording's messages by topic, decoded into the stack's payloads for the replay.

use std::collections::HashMap;

use shared_types::Identified;

/// One recorded message.
pub struct Message<'a> {
    /// Its log time (the publish time).
    pub log_time: u64,
    /// Its payload, as recorded.
    pub data: &'a [u8],
}

/// The recording's messages, by topic, in file order.
#[derive(Default)]
pub struct Log<'a> {
    topics: HashMap<&'a str, Vec<Message<'a>>>,
}

impl<'a> Log<'a> {
    /// Adds a message of `topic`.
    pub fn push(&mut self, topic: &'a str, log_time: u64, data: &'a [u8]) {
        self.topics
            .entry(topic)
            .or_default()
            .push(Message { log_time, data });
    }

    /// The messages of `topic`, as recorded.
    pub fn raw(&self, topic: &str) -> &[Message<'a>] {
        self.topics.get(topic).map_or(&[], Vec::as_slice)
    }

    /// The messages of `topic` as `T`, those that do not decode left out.
    pub fn messages<T: recorder::Message>(&self, topic: &str) -> Vec<T> {
        self.raw(topic)
            .iter()
            .filter_map(|m| recorder::decode::<T>(m.data).ok())
            .collect()
    }

    /// The messages of `topic` as `T`, with their ids.
    pub fn topic<T: recorder::Message + Identified>(&self, topic: &str) -> Topic<T> {
        let items = self.messages::<T>(topic);
        let by_id = items.iter().enumerate().map(|(i, v)| (v.id(), i)).collect();
        Topic {
            name: topic.to_string(),
            items,
            by_id,
        }
    }
}

/// One topic's messages, found by id.
pub struct Topic<T> {
    name: String,
    items: Vec<T>,
    by_id: HashMap<u64, usize>,
}

impl<T: Copy> Topic<T> {
    fn index(&self, id: u64) -> Result<usize, String> {
        self.by_id.get(&id).copied().ok_or_else(|| {
            format!(
                "the message {id} of {} it used is not in the recording",
                self.name
            )
        })
    }

    /// The message `id`.
    pub fn by_id(&self, id: u64) -> Result<T, String> {
        self.index(id).map(|i| self.items[i])
    }

    /// The `n` messages up to and including `id`, oldest first.
    pub fn ending_at(&self, id: u64, n: usize) -> Result<Vec<T>, String> {
        let end = self.index(id)? + 1;
        let start = end.checked_sub(n).ok_or_else(|| {
            format!(
                "{n} messages of {} up to {id} were used; the recording holds {end}",
                self.name
            )
        })?;
        Ok(self.items[start..end].to_vec())
    }
}

/// `v`'s bytes as a recording holds them.
pub fn raw<T: recorder::Message>(v: &T) -> Vec<u8> {
    recorder::encode(v)
}
