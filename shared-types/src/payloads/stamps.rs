//! What a stage decided on: [`StageInputs`], published by the stage driver beside a stage's
//! output, so that a recording holds every input a decision used and the clock it used, and
//! a replay can feed exactly those ([`Identified`] names a message of an input).

use iceoryx2::prelude::ZeroCopySend;

use super::*;

/// Most side inputs a stage declares (control: game state, emergency stop, five links).
pub const MAX_STAGE_INPUTS: usize = 8;

/// Most clock readings of one wake-up a [`StageInputs`] keeps.
pub const MAX_CLOCK_READINGS: usize = 2;

/// A message's identity among the messages of its service: the publisher's clock at its
/// publication (`t_ns`, `stamp.publish_ns`) or its frame number, never 0 for a message that
/// was published.
pub trait Identified {
    /// The id.
    fn id(&self) -> u64;
}

macro_rules! identified {
    ($($t:ty => |$v:ident| $e:expr;)*) => {$(
        impl Identified for $t {
            fn id(&self) -> u64 {
                let $v = self;
                $e
            }
        }
    )*};
}

identified! {
    Detections => |d| d.stamp.publish_ns;
    TeamCommand => |c| c.stamp.publish_ns;
    RobotCommand => |c| c.stamp.publish_ns;
    GameState => |g| g.t_ns;
    LinkStatus => |l| l.t_ns;
    ControlStatus => |c| c.t_ns;
    EStop => |e| e.t_ns;
    GroundTruth => |t| t.capture_ns;
    SimTelemetry => |t| t.t_ns;
    FrameHeader => |f| f.frame_no;
    () => |_u| 0;
}

/// One input of a wake-up in a [`StageInputs`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("soccer::InputUse")]
#[repr(C)]
pub struct InputUse {
    /// The newest message of this input the stage has taken ([`Identified::id`]; 0: none
    /// yet). For a side input it is the value in force, taken in this wake-up or before.
    pub id: u64,
    /// Messages of this input the stage took in this wake-up, the last of them `id`.
    pub taken: u32,
    /// Main input: older messages dropped in this wake-up unseen (the port's `latest`).
    pub skipped: u32,
}

/// What one wake-up of a stage used (`soccer/<stage>/inputs`): published by the stage driver
/// after every wake-up that handled an input or a tick or took a side input, so that the stage can be replayed on
/// exactly these inputs and this clock ([`crate::services::stage_inputs`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("soccer::StageInputs")]
#[repr(C)]
pub struct StageInputs {
    /// This record's number, from 1, per stage instance.
    pub seq: u64,
    /// When the stage instance started (its driver's first clock reading): a new value is a
    /// restarted process, replayed from a fresh stage.
    pub started_ns: u64,
    /// The clock the stage decided at: the wake-up's time.
    pub wake_ns: u64,
    /// The clock readings the stage took after its work (publish stamps), in order; unused
    /// slots 0.
    pub clock_ns: [u64; MAX_CLOCK_READINGS],
    /// The scheduled time of the tick handled (0: none).
    pub tick_ns: u64,
    /// That tick's lateness.
    pub tick_late_ns: u64,
    /// The main input taken in this wake-up (`taken` 0: none).
    pub main: InputUse,
    /// Outputs the stage sent in this wake-up.
    pub sent: u32,
    /// [`StageInputs::TICK`] | [`StageInputs::TICK_NOW`] | [`StageInputs::LATCHED`] |
    /// [`StageInputs::LATCH_SET`] | [`StageInputs::LATCH_SET_FAILED`].
    pub flags: u8,
    /// Side inputs in use: `side[..inputs]`.
    pub inputs: u8,
    /// Clock readings taken in this wake-up (can exceed [`MAX_CLOCK_READINGS`]).
    pub clock_readings: u8,
    /// Always 0.
    pub _reserved: u8,
    /// Each side input, in the stage's order.
    pub side: [InputUse; MAX_STAGE_INPUTS],
}

impl StageInputs {
    /// A tick was due.
    pub const TICK: u8 = 1;
    /// The stage asked for its tick handler in this wake-up.
    pub const TICK_NOW: u8 = 2;
    /// The emergency-stop latch was set, as the stage was told.
    pub const LATCHED: u8 = 4;
    /// The stage set the latch, and that worked.
    pub const LATCH_SET: u8 = 8;
    /// The stage set the latch, and that failed.
    pub const LATCH_SET_FAILED: u8 = 16;
}

const _: () = {
    assert!(core::mem::size_of::<InputUse>() == 16);
    assert!(core::mem::size_of::<StageInputs>() == 56 + 16 + 8 + MAX_STAGE_INPUTS * 16);
};
