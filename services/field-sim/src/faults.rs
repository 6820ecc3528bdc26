//! The faults in force in the world, as injected over `soccer/sim/faults`
//! ([`shared_types::FaultRequest`]).
//!
//! A pure timeline: [`Faults::apply`] takes a request at an instant and answers with a
//! status; the physics loop asks each step what is in force ([`Faults::link`],
//! [`Faults::camera_drop_per_mille`], [`Faults::take_power_cycle`]) and hands the link
//! faults to each robot's firmware ([`crate::firmware::FirmwareHandle::set_link_faults`]).
//! Nothing here allocates, reads a clock or does I/O.
//!
//! | kind | robot | `duration_ms` | `param` | effect |
//! |---|---|---|---|---|
//! | `Clear` | id or 255 | — | — | ends every fault of that robot (255: of all, and the camera's) |
//! | `LinkDrop` | id | > 0 | — | link down: the firmware closes the connection and refuses new ones |
//! | `LinkFlap` | id | > 0 | half period, ms, > 0 | down for `param`, up for `param`, … from the request on |
//! | `LinkCorrupt` | id | > 0 | 1..=1000 ‰ | that share of the bytes read get one bit flipped |
//! | `LinkLatency` | id | > 0 | 1..=[`MAX_LATENCY_MS`] ms | every byte is delivered that much later |
//! | `CameraDrop` | ignored | > 0 | 1..=1000 ‰ | that share of camera frames is not rendered |
//! | `PowerCycle` | id | — | — | the firmware restarts once (session, sequence, wheels reset) |
//!
//! A new fault of one kind on one robot replaces the one of that kind in force; faults of
//! different kinds add up (a drop and a flap both take the link down). A fault ends by
//! itself `duration_ms` after it was applied. `robot` must be a robot of the team whose
//! firmware this process simulates (a robot on a serial link is a real one).

use shared_types::{FaultKind, FaultRequest, FaultTarget, MAX_TEAM_SIZE, NONE_U8};

/// Status of a [`shared_types::FaultResponse`].
pub mod status {
    /// The fault is in force.
    pub const APPLIED: u8 = 0;
    /// `kind` is not a [`shared_types::FaultKind`].
    pub const UNKNOWN_KIND: u8 = 1;
    /// `robot` is not one of the simulated robots.
    pub const NO_SUCH_ROBOT: u8 = 2;
    /// `duration_ms` or `param` is out of range for the kind.
    pub const BAD_PARAMETER: u8 = 3;
}

/// Largest link latency a request may add, ms.
pub const MAX_LATENCY_MS: u32 = shared_types::MAX_FAULT_LATENCY_MS;

const MS: u64 = 1_000_000;

/// What one robot's link suffers at one instant (what the firmware applies).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkFaults {
    /// The link is down: no connection, new ones refused.
    pub down: bool,
    /// Share of bytes read that get one bit flipped, per mille (0: none).
    pub corrupt_per_mille: u32,
    /// Extra delay of every byte, ns (0: none).
    pub latency_ns: u64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Flap {
    start_ns: u64,
    half_ns: u64,
    until_ns: u64,
}

/// A value in force until `until_ns` (excluded).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Until<T> {
    value: T,
    until_ns: u64,
}

impl<T: Copy + Default> Until<T> {
    fn at(&self, now_ns: u64) -> T {
        if now_ns < self.until_ns {
            self.value
        } else {
            T::default()
        }
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct RobotFaults {
    drop_until_ns: u64,
    flap: Flap,
    corrupt: Until<u32>,
    latency: Until<u64>,
    power_cycle: bool,
}

/// Every fault in force (see the module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Faults {
    simulated: [bool; MAX_TEAM_SIZE],
    robots: [RobotFaults; MAX_TEAM_SIZE],
    camera_drop: Until<u32>,
}

impl Faults {
    /// No fault in force; `simulated[id]` says whether robot `id`'s firmware runs here.
    pub fn new(simulated: [bool; MAX_TEAM_SIZE]) -> Faults {
        Faults {
            simulated,
            robots: [RobotFaults::default(); MAX_TEAM_SIZE],
            camera_drop: Until::default(),
        }
    }

    /// Applies `req` at `now_ns`; returns its [`status`]. A refused request changes nothing.
    pub fn apply(&mut self, req: &FaultRequest, now_ns: u64) -> u8 {
        let Some(kind) = FaultKind::from_u8(req.kind) else {
            return status::UNKNOWN_KIND;
        };
        let until_ns = now_ns.saturating_add(u64::from(req.duration_ms) * MS);
        let robot = usize::from(req.robot);
        let robot_ok = robot < MAX_TEAM_SIZE && self.simulated[robot];
        let target_ok = match kind.target() {
            FaultTarget::Robot => robot_ok,
            FaultTarget::RobotOrAll => robot_ok || req.robot == NONE_U8,
            FaultTarget::Camera => true,
        };
        if !target_ok {
            return status::NO_SUCH_ROBOT;
        }
        if !kind.fits(req.duration_ms, req.param) {
            return status::BAD_PARAMETER;
        }
        let value = |param: u32| Until {
            value: param,
            until_ns,
        };
        match kind {
            FaultKind::Clear if req.robot == NONE_U8 => {
                self.robots = [RobotFaults::default(); MAX_TEAM_SIZE];
                self.camera_drop = Until::default();
            }
            FaultKind::Clear => self.robots[robot] = RobotFaults::default(),
            FaultKind::CameraDrop => self.camera_drop = value(req.param),
            FaultKind::PowerCycle => self.robots[robot].power_cycle = true,
            FaultKind::LinkDrop => self.robots[robot].drop_until_ns = until_ns,
            FaultKind::LinkFlap => {
                self.robots[robot].flap = Flap {
                    start_ns: now_ns,
                    half_ns: u64::from(req.param) * MS,
                    until_ns,
                };
            }
            FaultKind::LinkCorrupt => self.robots[robot].corrupt = value(req.param),
            FaultKind::LinkLatency => {
                self.robots[robot].latency = Until {
                    value: u64::from(req.param) * MS,
                    until_ns,
                };
            }
        }
        status::APPLIED
    }

    /// The link faults of robot `id` at `now_ns` (none for an id out of range).
    pub fn link(&self, id: usize, now_ns: u64) -> LinkFaults {
        let Some(r) = self.robots.get(id) else {
            return LinkFaults::default();
        };
        let f = r.flap;
        let flap_down = now_ns >= f.start_ns
            && now_ns < f.until_ns
            && f.half_ns > 0
            && ((now_ns - f.start_ns) / f.half_ns).is_multiple_of(2);
        LinkFaults {
            down: now_ns < r.drop_until_ns || flap_down,
            corrupt_per_mille: r.corrupt.at(now_ns),
            latency_ns: r.latency.at(now_ns),
        }
    }

    /// Share of camera frames to drop at `now_ns`, per mille.
    pub fn camera_drop_per_mille(&self, now_ns: u64) -> u32 {
        self.camera_drop.at(now_ns)
    }

    /// Whether robot `id` is to be power-cycled; true once per applied request.
    pub fn take_power_cycle(&mut self, id: usize) -> bool {
        self.robots
            .get_mut(id)
            .is_some_and(|r| core::mem::take(&mut r.power_cycle))
    }
}

/// Whether a draw decides "hit" with probability `per_mille / 1000`, from 64 random bits
/// (unbiased to within 2⁻³²).
pub fn hit(per_mille: u32, random: u64) -> bool {
    ((random >> 32) * 1000) >> 32 < u64::from(per_mille)
}

#[cfg(test)]
mod tests {
    use super::*;

    const T0: u64 = 5_000 * MS;

    fn req(kind: FaultKind, robot: u8, duration_ms: u32, param: u32) -> FaultRequest {
        FaultRequest {
            id: 1,
            duration_ms,
            param,
            kind: kind as u8,
            robot,
            _reserved: [0; 6],
        }
    }

    fn faults() -> Faults {
        // Robots 0..=3 simulated; robot 4 is a real one on a serial link.
        Faults::new([true, true, true, true, false])
    }

    #[test]
    fn link_drop_lasts_its_duration() {
        let mut f = faults();
        assert_eq!(
            f.apply(&req(FaultKind::LinkDrop, 2, 3000, 0), T0),
            status::APPLIED
        );
        assert!(f.link(2, T0).down);
        assert!(f.link(2, T0 + 3000 * MS - 1).down);
        assert!(!f.link(2, T0 + 3000 * MS).down);
        assert!(!f.link(1, T0).down, "only the robot named");
        assert_eq!(f.link(2, T0).corrupt_per_mille, 0);
    }

    #[test]
    fn flap_alternates_down_and_up_from_the_request_on() {
        let mut f = faults();
        f.apply(&req(FaultKind::LinkFlap, 0, 1100, 100), T0);
        let down = |t_ms: u64| f.link(0, T0 + t_ms * MS).down;
        assert!(down(0) && down(99));
        assert!(!down(100) && !down(199));
        assert!(down(200) && down(299));
        assert!(!down(300));
        assert!(down(800) && down(899));
        assert!(!down(900) && !down(999));
        assert!(down(1000) && down(1099));
        assert!(!down(1100), "up at the end");
    }

    #[test]
    fn drop_and_flap_add_up_and_clear_ends_both() {
        let mut f = faults();
        f.apply(&req(FaultKind::LinkFlap, 1, 10_000, 50), T0);
        f.apply(&req(FaultKind::LinkDrop, 1, 1000, 0), T0);
        assert!(
            f.link(1, T0 + 75 * MS).down,
            "the drop covers the flap's up phase"
        );
        assert!(!f.link(1, T0 + 1075 * MS).down, "the flap is up there");
        assert_eq!(
            f.apply(&req(FaultKind::Clear, 1, 0, 0), T0 + MS),
            status::APPLIED
        );
        assert_eq!(f.link(1, T0 + 2 * MS), LinkFaults::default());
    }

    #[test]
    fn corrupt_and_latency_carry_their_parameter_until_the_end() {
        let mut f = faults();
        f.apply(&req(FaultKind::LinkCorrupt, 3, 500, 50), T0);
        f.apply(&req(FaultKind::LinkLatency, 3, 200, 40), T0);
        assert_eq!(
            f.link(3, T0 + MS),
            LinkFaults {
                down: false,
                corrupt_per_mille: 50,
                latency_ns: 40 * MS
            }
        );
        assert_eq!(f.link(3, T0 + 200 * MS).latency_ns, 0);
        assert_eq!(f.link(3, T0 + 200 * MS).corrupt_per_mille, 50);
        assert_eq!(f.link(3, T0 + 500 * MS), LinkFaults::default());
    }

    #[test]
    fn a_new_fault_of_the_same_kind_replaces_the_old_one() {
        let mut f = faults();
        f.apply(&req(FaultKind::LinkCorrupt, 0, 10_000, 50), T0);
        f.apply(&req(FaultKind::LinkCorrupt, 0, 100, 500), T0 + MS);
        assert_eq!(f.link(0, T0 + 2 * MS).corrupt_per_mille, 500);
        assert_eq!(f.link(0, T0 + 200 * MS).corrupt_per_mille, 0);
    }

    #[test]
    fn camera_drop_and_clear_all() {
        let mut f = faults();
        assert_eq!(
            f.apply(&req(FaultKind::CameraDrop, NONE_U8, 2000, 200), T0),
            status::APPLIED
        );
        f.apply(&req(FaultKind::LinkDrop, 0, 2000, 0), T0);
        assert_eq!(f.camera_drop_per_mille(T0 + 1999 * MS), 200);
        assert_eq!(f.camera_drop_per_mille(T0 + 2000 * MS), 0);
        f.apply(&req(FaultKind::Clear, NONE_U8, 0, 0), T0 + MS);
        assert_eq!(f.camera_drop_per_mille(T0 + 2 * MS), 0);
        assert!(!f.link(0, T0 + 2 * MS).down);
    }

    #[test]
    fn clearing_one_robot_leaves_the_others_and_the_camera() {
        let mut f = faults();
        f.apply(&req(FaultKind::CameraDrop, NONE_U8, 2000, 200), T0);
        f.apply(&req(FaultKind::LinkDrop, 0, 2000, 0), T0);
        f.apply(&req(FaultKind::LinkDrop, 1, 2000, 0), T0);
        f.apply(&req(FaultKind::Clear, 0, 0, 0), T0);
        assert!(!f.link(0, T0).down);
        assert!(f.link(1, T0).down);
        assert_eq!(f.camera_drop_per_mille(T0), 200);
    }

    #[test]
    fn power_cycle_is_taken_once() {
        let mut f = faults();
        assert_eq!(
            f.apply(&req(FaultKind::PowerCycle, 2, 0, 0), T0),
            status::APPLIED
        );
        assert!(!f.take_power_cycle(1));
        assert!(f.take_power_cycle(2));
        assert!(!f.take_power_cycle(2));
        assert!(!f.take_power_cycle(99));
    }

    #[test]
    fn bad_requests_are_refused_and_change_nothing() {
        let mut f = faults();
        let before = f.clone();
        let unknown = FaultRequest {
            kind: 7,
            ..req(FaultKind::Clear, 0, 0, 0)
        };
        assert_eq!(f.apply(&unknown, T0), status::UNKNOWN_KIND);
        for (r, want) in [
            (req(FaultKind::LinkDrop, 4, 1000, 0), status::NO_SUCH_ROBOT),
            (req(FaultKind::LinkDrop, 5, 1000, 0), status::NO_SUCH_ROBOT),
            (
                req(FaultKind::LinkDrop, NONE_U8, 1000, 0),
                status::NO_SUCH_ROBOT,
            ),
            (req(FaultKind::PowerCycle, 4, 0, 0), status::NO_SUCH_ROBOT),
            (req(FaultKind::Clear, 9, 0, 0), status::NO_SUCH_ROBOT),
            (req(FaultKind::LinkDrop, 0, 0, 0), status::BAD_PARAMETER),
            (req(FaultKind::LinkFlap, 0, 1000, 0), status::BAD_PARAMETER),
            (
                req(FaultKind::LinkCorrupt, 0, 1000, 0),
                status::BAD_PARAMETER,
            ),
            (
                req(FaultKind::LinkCorrupt, 0, 1000, 1001),
                status::BAD_PARAMETER,
            ),
            (
                req(FaultKind::LinkLatency, 0, 1000, 0),
                status::BAD_PARAMETER,
            ),
            (
                req(FaultKind::LinkLatency, 0, 1000, MAX_LATENCY_MS + 1),
                status::BAD_PARAMETER,
            ),
            (
                req(FaultKind::CameraDrop, NONE_U8, 0, 100),
                status::BAD_PARAMETER,
            ),
            (
                req(FaultKind::CameraDrop, NONE_U8, 100, 0),
                status::BAD_PARAMETER,
            ),
        ] {
            assert_eq!(f.apply(&r, T0), want, "{r:?}");
        }
        assert_eq!(f, before);
    }

    #[test]
    fn a_huge_duration_saturates_instead_of_wrapping() {
        let mut f = faults();
        f.apply(&req(FaultKind::LinkDrop, 0, u32::MAX, 0), u64::MAX - 5);
        assert!(f.link(0, u64::MAX - 1).down);
    }

    #[test]
    fn hit_has_the_asked_share() {
        let mut rng = crate::rng::Rng::new(7);
        for per_mille in [0u32, 1, 50, 200, 999, 1000] {
            let n = 200_000;
            let hits = (0..n).filter(|_| hit(per_mille, rng.next_u64())).count();
            let share = hits as f64 / n as f64 * 1000.0;
            assert!(
                (share - f64::from(per_mille)).abs() < 3.0,
                "{per_mille} ‰ gave {share} ‰"
            );
        }
        assert!(!hit(0, u64::MAX));
        assert!(hit(1000, u64::MAX));
    }
}
