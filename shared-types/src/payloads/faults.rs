//! The fault service's payloads (`soccer/sim/faults`, request-response): what field-sim can
//! inject into the world, the request and the answer.

use iceoryx2::prelude::ZeroCopySend;

/// Faults field-sim can inject into the world (links, camera, robots).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum FaultKind {
    /// Ends every fault in force (of `robot`, or all with [`NONE_U8`](super::NONE_U8)).
    Clear = 0,
    /// The robot's link is down for `duration_ms`: the connection is closed and new ones
    /// are refused.
    LinkDrop = 1,
    /// The link goes down and up every `param` ms for `duration_ms`.
    LinkFlap = 2,
    /// `param` per mille of the link's bytes are corrupted (one bit flipped) for
    /// `duration_ms`.
    LinkCorrupt = 3,
    /// Every byte on the link is delayed by `param` ms more for `duration_ms`.
    LinkLatency = 4,
    /// `param` per mille of camera frames are not rendered for `duration_ms`.
    CameraDrop = 5,
    /// The robot's firmware restarts (power cycle): link session, sequence and wheels
    /// reset.
    PowerCycle = 6,
}

/// What a [`FaultKind`] is applied to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultTarget {
    /// One of our robots (its link or firmware).
    Robot,
    /// The camera.
    Camera,
    /// One robot, or every robot and the camera ([`NONE_U8`](super::NONE_U8)).
    RobotOrAll,
}

/// Largest link latency a [`FaultKind::LinkLatency`] request may add, ms.
pub const MAX_FAULT_LATENCY_MS: u32 = 10_000;

impl FaultKind {
    /// How many kinds there are: an exhaustive match, so a new kind does not compile until
    /// it is counted here, and then not until it is listed in [`FaultKind::ALL`].
    pub const COUNT: usize = match FaultKind::Clear {
        FaultKind::Clear
        | FaultKind::LinkDrop
        | FaultKind::LinkFlap
        | FaultKind::LinkCorrupt
        | FaultKind::LinkLatency
        | FaultKind::CameraDrop
        | FaultKind::PowerCycle => 7,
    };

    /// Every kind, in wire order (each at its wire value). A kind is added here and in each
    /// exhaustive `match` the compiler then names: [`FaultKind::name`] and its rules below,
    /// field-sim's `Faults::apply` (a new effect on a link is a field of its `LinkFaults`,
    /// which the firmware destructures) and the fault grader's `detection` and
    /// `firmware_detects`. Scenario files, their parser and the runner need nothing more.
    /// The list's length is [`FaultKind::COUNT`], an exhaustive match, so a kind left out of
    /// it does not compile either.
    pub const ALL: [FaultKind; FaultKind::COUNT] = [
        FaultKind::Clear,
        FaultKind::LinkDrop,
        FaultKind::LinkFlap,
        FaultKind::LinkCorrupt,
        FaultKind::LinkLatency,
        FaultKind::CameraDrop,
        FaultKind::PowerCycle,
    ];

    /// From the wire value.
    pub fn from_u8(v: u8) -> Option<FaultKind> {
        Self::ALL.get(usize::from(v)).copied()
    }

    /// The spelling in fault scenarios and reports (`link-drop`).
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Clear => "clear",
            FaultKind::LinkDrop => "link-drop",
            FaultKind::LinkFlap => "link-flap",
            FaultKind::LinkCorrupt => "link-corrupt",
            FaultKind::LinkLatency => "link-latency",
            FaultKind::CameraDrop => "camera-drop",
            FaultKind::PowerCycle => "power-cycle",
        }
    }

    /// The kind spelled `name`.
    pub fn from_name(name: &str) -> Option<FaultKind> {
        Self::ALL.iter().copied().find(|k| k.name() == name)
    }

    /// What it applies to.
    pub fn target(self) -> FaultTarget {
        match self {
            FaultKind::Clear => FaultTarget::RobotOrAll,
            FaultKind::CameraDrop => FaultTarget::Camera,
            FaultKind::LinkDrop
            | FaultKind::LinkFlap
            | FaultKind::LinkCorrupt
            | FaultKind::LinkLatency
            | FaultKind::PowerCycle => FaultTarget::Robot,
        }
    }

    /// Whether it lasts (`duration_ms` > 0) rather than happening once.
    pub fn lasts(self) -> bool {
        match self {
            FaultKind::Clear | FaultKind::PowerCycle => false,
            FaultKind::LinkDrop
            | FaultKind::LinkFlap
            | FaultKind::LinkCorrupt
            | FaultKind::LinkLatency
            | FaultKind::CameraDrop => true,
        }
    }

    /// The values its `param` may take (`None`: it has no parameter).
    pub fn param_range(self) -> Option<core::ops::RangeInclusive<u32>> {
        match self {
            FaultKind::Clear | FaultKind::LinkDrop | FaultKind::PowerCycle => None,
            FaultKind::LinkFlap => Some(1..=u32::MAX),
            FaultKind::LinkCorrupt | FaultKind::CameraDrop => Some(1..=1000),
            FaultKind::LinkLatency => Some(1..=MAX_FAULT_LATENCY_MS),
        }
    }

    /// Whether `duration_ms` and `param` fit the kind.
    pub fn fits(self, duration_ms: u32, param: u32) -> bool {
        (!self.lasts() || duration_ms > 0) && self.param_range().is_none_or(|r| r.contains(&param))
    }
}

const _: () = {
    let mut i = 0;
    while i < FaultKind::ALL.len() {
        assert!(
            FaultKind::ALL[i] as usize == i,
            "FaultKind::ALL is in wire order"
        );
        i += 1;
    }
};

/// A request to field-sim's fault service (`soccer/sim/faults`, request-response).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::FaultRequest")]
#[repr(C)]
pub struct FaultRequest {
    /// The injector's number for this request, echoed in the response.
    pub id: u64,
    /// How long the fault lasts (0 for instantaneous faults).
    pub duration_ms: u32,
    /// The fault's parameter (see [`FaultKind`]).
    pub param: u32,
    /// [`FaultKind`] as u8.
    pub kind: u8,
    /// Robot id, or [`NONE_U8`](super::NONE_U8) for faults that are not a robot's.
    pub robot: u8,
    /// Always 0.
    pub _reserved: [u8; 6],
}

/// field-sim's answer to a [`FaultRequest`].
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("soccer::FaultResponse")]
#[repr(C)]
pub struct FaultResponse {
    /// The request's id.
    pub id: u64,
    /// When the fault took effect (`CLOCK_MONOTONIC`); 0 if refused.
    pub applied_ns: u64,
    /// 0: applied; 1: unknown kind; 2: no such robot; 3: bad parameter.
    pub status: u8,
    /// Always 0.
    pub _reserved: [u8; 7],
}

const _: () = {
    assert!(core::mem::size_of::<FaultRequest>() == 24);
    assert!(core::mem::size_of::<FaultResponse>() == 24);
};
