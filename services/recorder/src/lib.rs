//! `recorder` writes a running stack's messages to an MCAP file (`soccer run --record
//! FILE.mcap`) and reads such files back.
//!
//! * [`msgs`]: every recorded payload as a ROS 2 message — `ros2msg` schema
//!   `soccer_msgs/msg/<Type>`, CDR data that is the struct's own bytes after the header —
//!   with [`msgs::encode`], [`msgs::encode_into`] and [`msgs::decode`].
//! * [`schema`]: a small `ros2msg` parser, the CDR layout of a schema, and
//!   [`schema::first_difference`], which names the first field in which two messages differ.
//! * [`image`]: camera frames as `sensor_msgs/msg/Image` (rgb8).
//! * [`channels`]: what a recording holds: topic (the iceoryx2 service), schema, log time.
//! * [`file`]: the MCAP file — unchunked, attachments (the config, its policy files) and
//!   the `soccer` metadata first, a summary on a clean stop.
//! * [`service`]: the process: a receive loop that never allocates nor blocks, a writer
//!   thread that does the writing.
//! * [`read`]: a recording read back, whole or cut off.

pub mod channels;
pub mod file;
pub mod image;
pub mod msgs;
pub mod read;
pub mod schema;
pub mod service;

pub use msgs::{decode, encode, encode_into, DecodeError, Message};
pub use read::{read, read_filtered, End, ReadError, Recording};
pub use schema::{first_difference, FieldDiff, Layout};
