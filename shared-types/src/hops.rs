//! Names of the latency histograms: the hops a camera frame's data takes to the robot, in
//! pipeline order, and the loops whose wake-up lateness is recorded. Every process records
//! under these names (they are the tags of its `DIR/latency/<process>.hlog`), and the report
//! orders its table by [`PIPELINE`].
//!
//! A hop is measured on the data: each message carries its frame's capture time and each
//! process stamps when it received and published it (`CLOCK_MONOTONIC`).

/// field-sim: capture → frame published (rendering into shared memory).
pub const CAMERA: &str = "camera";
/// Frame published → vision has it (transport and wake-up, or poll wait).
pub const CAMERA_TO_VISION: &str = "camera_to_vision";
/// vision's processing: frame received → detections published.
pub const VISION: &str = "vision";
/// Detections published → strategy has them.
pub const VISION_TO_STRATEGY: &str = "vision_to_strategy";
/// strategy's processing: detections received → team command published.
pub const STRATEGY: &str = "strategy";
/// Team command published → control has it.
pub const STRATEGY_TO_CONTROL: &str = "strategy_to_control";
/// control's processing: team command received → robot commands published.
pub const CONTROL: &str = "control";
/// Robot command published → srp-tx has it.
pub const CONTROL_TO_TX: &str = "control_to_tx";
/// srp-tx holds the command until its send time (its slot, or at once in immediate mode).
pub const TX_SLOT_WAIT: &str = "tx_slot_wait";
/// The `write` of one SRP frame to the link.
pub const TX_WRITE: &str = "tx_write";
/// Bytes read from the link by the robot → frame accepted (airtime at the baud rate).
pub const LINK: &str = "link";
/// Capture → the first SRP frame of a command computed from that frame written to the link;
/// one sample per frame and robot.
pub const END_TO_END: &str = "end_to_end";
/// Capture → the first SRP frame of a command computed from that frame accepted by the
/// robot; one sample per frame and robot.
pub const CAPTURE_TO_ROBOT: &str = "capture_to_robot";

/// Every hop, in pipeline order (the two whole-path hops last).
pub const PIPELINE: [&str; 13] = [
    CAMERA,
    CAMERA_TO_VISION,
    VISION,
    VISION_TO_STRATEGY,
    STRATEGY,
    STRATEGY_TO_CONTROL,
    CONTROL,
    CONTROL_TO_TX,
    TX_SLOT_WAIT,
    TX_WRITE,
    LINK,
    END_TO_END,
    CAPTURE_TO_ROBOT,
];

/// Prefix of a loop's wake-up lateness histogram (`loop.physics`, `loop.srp-tx`, …).
pub const LOOP_PREFIX: &str = "loop.";
/// field-sim's physics loop.
pub const LOOP_PHYSICS: &str = "loop.physics";
/// control's supervision tick.
pub const LOOP_CONTROL: &str = "loop.control";
/// srp-tx's slot loop.
pub const LOOP_SRP_TX: &str = "loop.srp-tx";
/// A polling service's poll period (vision or strategy in `poll` mode).
pub const LOOP_VISION_POLL: &str = "loop.vision-poll";
/// strategy's poll period in `poll` mode.
pub const LOOP_STRATEGY_POLL: &str = "loop.strategy-poll";
