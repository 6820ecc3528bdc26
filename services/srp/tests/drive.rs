//! The robot's drive rule ([`srp::Drive`]): one test per rule on constructed frames, then the
//! guarantee as a property on simulated links.
//!
//! # The simulation
//!
//! Real time is the transmitter's clock (`CLOCK_MONOTONIC` of the PC, where camera frames
//! are captured too), started at an arbitrary value; the robot's clock is a whole-ms counter
//! started at an arbitrary `u64` value (it may wrap) that drifts from real time by up to
//! ±250 ppm. The transmitter sends a frame every 1..=50 ms for a command captured 0..=2·max_age
//! ago, stamped by [`Stamp`] exactly as srp-tx's `outgoing` does (a stop frame when nothing is
//! left, and stop frames of its own now and then). Each frame's transit is the link's floor
//! `F` plus an extra delay of 0..=5000 ms, in stretches of many shapes; arrivals never
//! reorder (a frame waits for the one before it). Connections break and restart at arbitrary
//! points (the frames in the air delivered or lost, a new session, the acceptor reset at the
//! first frame of the new connection, the drive rule kept, as the firmware does), the robot
//! is power cycled now and then, and frames are lost.
//!
//! The assumptions of [`srp::drive`] are made true by losing frames that would break them:
//! after power-up, frames are lost until one arrives at the floor (A1), and a delayed frame
//! that would arrive more than `(W − F) / (2 · 250 ppm)` after the last frame at the floor is
//! lost (A2). The clocks drift within ±250 ppm (A3) and every frame is stamped by [`Stamp`]
//! (A4).
//!
//! The robot is polled at the first instant each command in force becomes older than
//! `max_age + W`, at a random instant between events, and at each acceptance; whenever its
//! wheels are not zero, the command it says it drives on must be at most `max_age + W` old.
//!
//! The healthy-link property: no extra delay, the clocks drifting apart by at most 200 ppm,
//! reconnections within 0.5 s (srp-tx's back-off); every non-stop frame with a TTL above
//! [`HEALTHY_LATENESS_MS`] must be taken.
//!
//! Mutations tried, each once, and what failed (counts from 3000 cases of each kind):
//! * `WINDOW_MS = 2000` in `transit.rs` (the baseline rises at 500 ppm): stale drives on 1443
//!   worst-case links (and 5 general ones); `WINDOW_MS = 3800` (263 ppm): on 14 worst-case
//!   links — `the_robot_never_drives_on_a_command_older_than_max_age_plus_watchdog` fails;
//! * `Stamp::new` rounding the send time down (`now_ns / NS_PER_MS`): stale drives on 4
//!   worst-case links, and 204 healthy links refuse a frame with TTL left;
//! * `Drive::offer` not taking the lateness off the TTL: stale drives on 2044 general and 2949
//!   worst-case links (and the rule tests above fail);
//! * `HEALTHY_LATENESS_MS = 1`: 327 healthy links refuse a frame with a TTL of 2 ms —
//!   `on_a_healthy_link_every_non_stop_frame_with_a_ttl_left_is_accepted` fails.

use proptest::prelude::*;
use srp::{
    Acceptor, Drive, Ends, Frame, Offer, Stamp, Verdict, FLAG_CLOSING, FLAG_STOP,
    HEALTHY_LATENESS_MS, MODE_NONE,
};

const MS: u64 = 1_000_000;
/// The largest relative drift of the two clocks, ppb (250 ppm).
const RHO_PPB: i64 = 250_000;
/// The drift the baseline follows without falling behind when frames are up to 50 ms apart
/// (its windows end only at a frame), ppb.
const HEALTHY_DRIFT_PPB: i64 = 200_000;
const PORT: u8 = 3;
const SERVICE: u16 = 0x0103;

// ---------------------------------------------------------------------------------------
// The rules, on constructed frames.

fn frame(seq: u32, ttl_ms: u16, sent_ms: u16) -> Frame {
    Frame {
        port: PORT,
        service: SERVICE,
        session: 1,
        seq,
        frame_no: 100 + seq,
        ttl_ms,
        left_mm_s: 300,
        right_mm_s: -200,
        flags: 0,
        mode: 1,
        sent_ms,
    }
}

#[test]
fn a_frame_drives_for_its_ttl_when_that_is_shorter_than_the_watchdog() {
    let mut d = Drive::new(200);
    assert_eq!(d.offer(5_000, &frame(1, 50, 0)), Offer::Taken);
    let p = d.poll(5_049);
    assert_eq!(p.wheels(), [300, -200]);
    assert_eq!(p.command.map(|c| (c.frame_no, c.mode)), Some((101, 1)));
    assert_eq!(d.poll(5_050).ended, Some(Ends::Ttl));
    assert_eq!(
        d.poll(5_051),
        srp::Poll {
            command: None,
            ended: None
        }
    );
    // An earlier instant after the end does not bring the command back.
    assert_eq!(d.poll(5_000).command, None);
}

#[test]
fn the_watchdog_caps_a_long_ttl() {
    let mut d = Drive::new(200);
    assert_eq!(d.offer(5_000, &frame(1, 5_000, 0)), Offer::Taken);
    assert_eq!(d.poll(5_199).wheels(), [300, -200]);
    assert_eq!(d.poll(5_200).ended, Some(Ends::Watchdog));
    assert_eq!(d.poll(5_300).wheels(), [0, 0]);
}

#[test]
fn lateness_over_the_baseline_comes_off_the_ttl() {
    let mut d = Drive::new(1_000);
    // Baseline: arrival − sent = 5_000.
    assert_eq!(d.offer(5_000, &frame(1, 100, 0)), Offer::Taken);
    // 30 ms later than the baseline: 70 ms of its 100 are left.
    assert_eq!(d.offer(5_130, &frame(2, 100, 100)), Offer::Taken);
    assert_eq!(d.poll(5_199).wheels(), [300, -200]);
    assert_eq!(d.poll(5_200).ended, Some(Ends::Ttl));
}

#[test]
fn a_frame_that_spent_its_ttl_in_transit_is_stale_and_the_command_in_force_stays() {
    let mut d = Drive::new(1_000);
    assert_eq!(d.offer(5_000, &frame(1, 500, 0)), Offer::Taken);
    // 100 ms late with a TTL of 100: nothing left.
    assert_eq!(d.offer(5_110, &frame(2, 100, 10)), Offer::Stale);
    let p = d.poll(5_120);
    assert_eq!(
        p.command.map(|c| c.frame_no),
        Some(101),
        "the first still drives"
    );
    assert_eq!(d.poll(5_500).ended, Some(Ends::Ttl));
}

#[test]
fn a_stop_frame_stops_at_once_and_holds_until_replaced() {
    for (flags, ttl) in [(FLAG_STOP, 100), (FLAG_CLOSING, 100), (0, 0)] {
        let mut d = Drive::new(200);
        assert_eq!(d.offer(5_000, &frame(1, 5_000, 0)), Offer::Taken);
        let stop = Frame {
            flags,
            ttl_ms: ttl,
            mode: MODE_NONE,
            ..frame(2, ttl, 10)
        };
        // Even a late stop is taken.
        assert_eq!(d.offer(6_010, &stop), Offer::Taken);
        let p = d.poll(6_010);
        assert_eq!(p.wheels(), [0, 0]);
        let c = p.command.expect("a stop is a command in force");
        assert!(c.stop && c.mode == MODE_NONE && c.frame_no == 102);
        assert_eq!(d.poll(100_000).command, Some(c), "a stop does not run out");
        // 100 000 ms is 34 464 modulo 2¹⁶: at the baseline.
        assert_eq!(d.offer(100_000, &frame(3, 50, 29_464)), Offer::Taken);
        assert_eq!(
            d.poll(100_000).wheels(),
            [300, -200],
            "replaced by the next frame"
        );
    }
}

#[test]
fn the_next_accepted_frame_replaces_the_command() {
    let mut d = Drive::new(200);
    assert_eq!(d.offer(5_000, &frame(1, 50, 0)), Offer::Taken);
    let next = Frame {
        left_mm_s: 10,
        right_mm_s: 0,
        ..frame(2, 150, 40)
    };
    assert_eq!(d.offer(5_040, &next), Offer::Taken);
    assert_eq!(d.poll(5_100).wheels(), [10, 0]);
    assert_eq!(d.poll(5_190).ended, Some(Ends::Ttl));
}

#[test]
fn power_up_forgets_the_command_and_the_baseline() {
    let mut d = Drive::new(1_000);
    assert_eq!(d.offer(5_000, &frame(1, 100, 0)), Offer::Taken);
    d.power_up();
    assert_eq!(d.poll(5_001).command, None);
    assert_eq!(d.transit().baseline(), None);
    // Without a power-up this frame would be 300 ms late and stale.
    assert_eq!(d.offer(5_400, &frame(2, 100, 100)), Offer::Taken);
    assert_eq!(d.poll(5_499).wheels(), [300, -200]);
}

#[test]
fn the_robot_clock_may_wrap() {
    let mut d = Drive::new(200);
    let t = u64::MAX - 20;
    assert_eq!(d.offer(t, &frame(1, 100, 0)), Offer::Taken);
    assert_eq!(d.poll(t.wrapping_add(99)).wheels(), [300, -200]);
    assert_eq!(d.poll(t.wrapping_add(100)).ended, Some(Ends::Ttl));
}

#[test]
fn an_instant_before_the_acceptance_does_not_end_the_command() {
    let mut d = Drive::new(200);
    assert_eq!(d.offer(5_000, &frame(1, 100, 0)), Offer::Taken);
    assert_eq!(d.poll(0).wheels(), [300, -200]);
    assert_eq!(d.poll(5_000).wheels(), [300, -200]);
}

// ---------------------------------------------------------------------------------------
// The simulation.

/// The per-frame draws of one case, from the case's seed (the workspace's SplitMix64).
struct Rng(prng::SplitMix64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in `lo..=hi`.
    fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next() % (hi - lo + 1)
    }

    fn per_mille(&mut self, p: u64) -> bool {
        self.next() % 1000 < p
    }
}

/// What kind of link a case simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Everything at random: stretches of every shape, breaks, power cycles, losses.
    General,
    /// The drift allowance's worst case: the floor falling at 250 ppm, one long stretch of
    /// frames delayed by about their TTL, up to A2's limit.
    Worst,
    /// No extra delay at all (connections still break and the robot still power cycles).
    Healthy,
}

#[derive(Debug, Clone)]
struct Case {
    kind: Kind,
    max_age_ms: u64,
    watchdog_ms: u32,
    floor_ms: u64,
    drift_ppb: i64,
    robot_start_ms: u64,
    robot_phase_ns: u64,
    tx_start_ns: u64,
    seed: u64,
}

/// The longest run a case may simulate, ns of real time (it bounds the transmitter's start
/// value so that its ns clock does not overflow, as `CLOCK_MONOTONIC` does not).
const HORIZON_NS: u64 = 10_000 * 1_000 * MS;

impl Case {
    fn robot_ms(&self, t: u64) -> u64 {
        let elapsed = i128::from(t) * (1_000_000_000 + i128::from(self.drift_ppb)) / 1_000_000_000;
        let ms = (i128::from(self.robot_phase_ns) + elapsed) / i128::from(MS);
        self.robot_start_ms.wrapping_add(ms as u64)
    }

    fn tx_ns(&self, t: u64) -> u64 {
        self.tx_start_ns + t
    }

    /// A2's limit: `(W − F) / (2 · 250 ppm)`, ns.
    fn stretch_limit_ns(&self) -> u64 {
        let w_minus_f_ns = (u64::from(self.watchdog_ms) - self.floor_ms) * MS;
        w_minus_f_ns * 1_000_000_000 / (2 * RHO_PPB as u64)
    }
}

fn case(kind: Kind) -> impl Strategy<Value = Case> {
    let (max_age, watchdog) = match kind {
        // Short watchdogs keep A2's limit, and so the stretch, a few thousand frames long.
        Kind::Worst => (20u64..=1000, 20u32..=60),
        _ => (20u64..=1000, 20u32..=500),
    };
    (
        max_age,
        watchdog,
        0u64..=10,
        prop_oneof![
            2 => -RHO_PPB..=RHO_PPB,
            1 => Just(-RHO_PPB),
            1 => Just(RHO_PPB),
        ],
        any::<u64>(),
        0u64..MS,
        prop_oneof![3 => 0u64..=u64::MAX - HORIZON_NS, 1 => Just(u64::MAX - HORIZON_NS)],
        any::<u64>(),
    )
        .prop_map(
            move |(
                max_age_ms,
                watchdog_ms,
                floor,
                drift_ppb,
                robot_start_ms,
                robot_phase_ns,
                tx_start_ns,
                seed,
            )| Case {
                kind,
                max_age_ms,
                watchdog_ms,
                // F < W.
                floor_ms: floor.min(u64::from(watchdog_ms) - 1),
                drift_ppb: match kind {
                    // The worst case needs the floor to fall: the robot's clock slow.
                    Kind::Worst => -RHO_PPB,
                    Kind::Healthy => drift_ppb.clamp(-HEALTHY_DRIFT_PPB, HEALTHY_DRIFT_PPB),
                    Kind::General => drift_ppb,
                },
                robot_start_ms,
                robot_phase_ns,
                tx_start_ns,
                seed,
            },
        )
}

/// A frame the transmitter sent.
#[derive(Debug, Clone, Copy)]
struct Sent {
    frame: Frame,
    /// Real time it was made (and stamped), ns.
    t_send: u64,
    /// Capture time of its command, the transmitter's clock, ns.
    capture_ns: u64,
    /// When it would arrive on its own (floor plus extra delay), before waiting for the frame
    /// before it.
    t_alone: u64,
    /// Its connection.
    conn: u32,
}

/// How a connection ended.
#[derive(Debug, Clone, Copy)]
struct Break {
    /// Real time.
    t: u64,
    /// The frames still in the air are lost (a link drop), rather than delivered.
    drop_in_air: bool,
    /// The robot was power cycled (which also loses the frames in the air).
    power_cycle: bool,
}

/// The extra delay of the link, ns, as a function of send time, in stretches.
struct Delay {
    until: u64,
    shape: Shape,
}

#[derive(Debug, Clone, Copy)]
enum Shape {
    None,
    Constant(u64),
    Uniform(u64),
    /// From `.0` to `.1` over the stretch starting at `.2`, lasting `.3`.
    Ramp(u64, u64, u64, u64),
    /// Mostly none, now and then `.0`.
    Spikes(u64),
}

impl Delay {
    fn extra(&mut self, rng: &mut Rng, c: &Case, t: u64) -> u64 {
        if t >= self.until {
            self.next_stretch(rng, c, t);
        }
        match self.shape {
            Shape::None => 0,
            Shape::Constant(e) => e,
            Shape::Uniform(e) => rng.range(0, e),
            Shape::Ramp(a, b, start, len) => {
                let f = (t - start).min(len);
                (a as i128 + (b as i128 - a as i128) * f as i128 / len.max(1) as i128) as u64
            }
            Shape::Spikes(e) => {
                if rng.per_mille(20) {
                    e
                } else {
                    0
                }
            }
        }
    }

    fn next_stretch(&mut self, rng: &mut Rng, c: &Case, t: u64) {
        let healthy_next = !matches!(self.shape, Shape::None) || c.kind == Kind::Healthy;
        let big = 5_000 * MS;
        let e = match rng.next() % 4 {
            0 => rng.range(1, 20) * MS,
            1 => rng.range(1, c.max_age_ms + 50) * MS,
            2 => rng.range(1, big),
            _ => big,
        };
        if healthy_next && (c.kind == Kind::Healthy || rng.per_mille(700)) {
            self.shape = Shape::None;
            self.until = t + rng.range(0, 5_000) * MS;
            return;
        }
        // Stretches up to a bit past A2's limit (the frames beyond it are lost).
        let len = rng.range(1, c.stretch_limit_ns() / MS * 11 / 10 + 1) * MS;
        let len = if rng.per_mille(700) {
            len.min(20_000 * MS)
        } else {
            len
        };
        self.shape = match rng.next() % 5 {
            0 => Shape::Constant(e),
            1 => Shape::Uniform(e),
            2 => Shape::Ramp(rng.range(0, e), rng.range(0, e), t, len),
            3 => Shape::Ramp(0, e, t, len),
            _ => Shape::Spikes(e),
        };
        self.until = t + len;
    }
}

/// What the transmitter sends: frames in send order and the breaks between connections.
fn transmit(c: &Case, rng: &mut Rng) -> (Vec<Sent>, Vec<Break>) {
    let mut sent = Vec::new();
    let mut breaks = Vec::new();
    let n = match c.kind {
        Kind::General | Kind::Healthy => rng.range(50, 3_000),
        // Long enough to run past A2's limit.
        Kind::Worst => c.stretch_limit_ns() / (20 * MS) + 200,
    };
    let mut delay = Delay {
        until: rng.range(1, 2_000) * MS,
        shape: Shape::None,
    };
    // The worst case: one stretch, delayed by about the TTL the frames carry, so that some
    // are taken with what the baseline's rise left of it.
    let worst_lead = rng.range(1, 20);
    let worst_extra = {
        let w_f = u64::from(c.watchdog_ms) - c.floor_ms;
        rng.range(
            c.max_age_ms.saturating_sub(c.floor_ms + 2),
            c.max_age_ms + 3 * w_f,
        ) * MS
    };
    let (mut session, mut seq) = (rng.next() as u32, rng.next() as u32);
    let mut conn = 0u32;
    let mut t = rng.range(0, 50 * MS);
    for i in 0..n {
        let interval = match c.kind {
            Kind::Worst => rng.range(20 * MS, 50 * MS),
            _ => rng.range(MS, 50 * MS),
        };
        t += interval;
        if i > 0 && c.kind != Kind::Worst && rng.per_mille(3) {
            let power_cycle = rng.per_mille(200);
            breaks.push(Break {
                t,
                drop_in_air: power_cycle || rng.per_mille(500),
                power_cycle,
            });
            // Reconnections after up to 2 s (srp-tx's back-off is at most 0.5 s); on links
            // that are not healthy, now and then an outage of up to 30 s.
            t += if c.kind == Kind::Healthy {
                rng.range(0, 500 * MS)
            } else if rng.per_mille(950) {
                rng.range(0, 2_000 * MS)
            } else {
                rng.range(0, 30_000 * MS)
            };
            conn += 1;
            session = rng.next() as u32;
            seq = rng.next() as u32;
        }
        seq = seq.wrapping_add(1);
        let now_ns = c.tx_ns(t);
        let lag = match c.kind {
            Kind::Worst => rng.range(0, 2 * MS),
            _ => match rng.next() % 8 {
                0 => 0,
                _ => rng.range(0, 2 * c.max_age_ms * MS),
            },
        };
        let capture_ns = now_ns.saturating_sub(lag);
        let own_stop = c.kind != Kind::Worst && rng.per_mille(80);
        let stamp = if own_stop {
            Stamp::stop(now_ns)
        } else {
            Stamp::new(now_ns, capture_ns, c.max_age_ms * MS)
        };
        let mut flags = 0;
        if own_stop || stamp.ttl_ms == 0 {
            flags |= FLAG_STOP;
        }
        if c.kind != Kind::Worst && rng.per_mille(5) {
            flags |= FLAG_CLOSING;
        }
        let stop = flags != 0;
        let wheel = |rng: &mut Rng| {
            if stop || rng.per_mille(100) {
                0
            } else {
                (rng.range(1, 2_000) as i16) * if rng.per_mille(500) { 1 } else { -1 }
            }
        };
        let frame = Frame {
            port: PORT,
            service: SERVICE,
            session,
            seq,
            frame_no: i as u32,
            ttl_ms: stamp.ttl_ms,
            left_mm_s: wheel(rng),
            right_mm_s: wheel(rng),
            flags,
            mode: if own_stop {
                [0, 2, 3, 4, MODE_NONE][(rng.next() % 5) as usize]
            } else {
                1
            },
            sent_ms: stamp.sent_ms,
        };
        let extra = match c.kind {
            Kind::Healthy => 0,
            Kind::General => delay.extra(rng, c, t),
            Kind::Worst if i < worst_lead => 0,
            Kind::Worst => worst_extra,
        };
        sent.push(Sent {
            frame,
            t_send: t,
            capture_ns,
            t_alone: t + c.floor_ms * MS + extra,
            conn,
        });
    }
    (sent, breaks)
}

/// A robot event, in real-time order.
#[derive(Debug, Clone, Copy)]
enum Event {
    /// Frame `.0` (index in `sent`) arrives at `.1`.
    Arrive(usize, u64),
    /// Power-up at `.0`.
    PowerUp(u64),
}

/// Which frames arrive and when: FIFO, lost in the air at a drop or power cycle, lost where
/// they would break A1 or A2, and lost at random.
fn deliver(c: &Case, rng: &mut Rng, sent: &[Sent], breaks: &[Break]) -> Vec<Event> {
    let mut events = Vec::new();
    let mut prev_arrival = 0u64;
    let mut last_floor: Option<u64> = None;
    let limit = c.stretch_limit_ns();
    let mut next_break = 0;
    for (i, s) in sent.iter().enumerate() {
        // The break that ended this frame's connection, if any.
        let end = breaks.get(s.conn as usize);
        while next_break < breaks.len() && breaks[next_break].t <= s.t_send {
            if breaks[next_break].power_cycle {
                events.push(Event::PowerUp(breaks[next_break].t));
                last_floor = None;
            }
            next_break += 1;
        }
        let arrival = prev_arrival.max(s.t_alone);
        if end.is_some_and(|b| b.drop_in_air && arrival > b.t) {
            continue;
        }
        if c.kind == Kind::General && rng.per_mille(5) {
            continue;
        }
        let at_floor = arrival == s.t_send + c.floor_ms * MS;
        if at_floor {
            last_floor = Some(arrival);
        } else {
            match last_floor {
                // A1: after power-up, nothing arrives before a frame at the floor.
                None => continue,
                // A2: no delayed frame more than the limit after the last one at the floor.
                Some(f) if arrival - f > limit => continue,
                Some(_) => {}
            }
        }
        prev_arrival = arrival;
        events.push(Event::Arrive(i, arrival));
    }
    events
}

/// What a run found.
#[derive(Debug, Default)]
struct Outcome {
    /// `(frame_no, instant, age ms)` of a drive on a command older than `max_age + W`.
    stale_drive: Option<(u32, u64, f64)>,
    /// A non-stop frame with a TTL above [`HEALTHY_LATENESS_MS`] that was refused on a
    /// healthy link.
    refused_healthy: Option<(u32, u16)>,
    accepted: u64,
    stale: u64,
    delivered: u64,
}

fn run(c: &Case) -> Outcome {
    let mut rng = Rng(prng::SplitMix64::new(c.seed));
    let (sent, breaks) = transmit(c, &mut rng);
    let events = deliver(c, &mut rng, &sent, &breaks);
    let bound_ns = (c.max_age_ms + u64::from(c.watchdog_ms)) * MS;
    let mut out = Outcome::default();
    let mut drive = Drive::new(c.watchdog_ms);
    let mut acceptor = Acceptor::new(PORT, SERVICE);
    let mut judged_conn: Option<u32> = None;
    // The frame last taken, to find the instant its command becomes too old.
    let mut taken: Option<usize> = None;
    let mut last_t = 0u64;
    let check = |drive: &mut Drive, t: u64, out: &mut Outcome| {
        let p = drive.poll(c.robot_ms(t));
        if p.wheels() == [0, 0] || out.stale_drive.is_some() {
            return;
        }
        if let Some(cmd) = p.command {
            let s = &sent[cmd.frame_no as usize];
            let age = c.tx_ns(t) - s.capture_ns;
            if age > bound_ns {
                out.stale_drive = Some((cmd.frame_no, t, age as f64 / 1e6));
            }
        }
    };
    for ev in events.iter().copied().chain([Event::PowerUp(u64::MAX)]) {
        let t_ev = match ev {
            Event::Arrive(_, t) | Event::PowerUp(t) => t,
        };
        // Between events: the first instant the command in force is too old, and one
        // instant at random.
        let mut instants = [u64::MAX; 2];
        if let Some(i) = taken {
            let too_old = (sent[i].capture_ns + bound_ns + 1).saturating_sub(c.tx_start_ns);
            if too_old > last_t && too_old < t_ev {
                instants[0] = too_old;
            }
        }
        if t_ev != u64::MAX && t_ev > last_t + 1 {
            instants[1] = rng.range(last_t + 1, t_ev - 1);
        }
        instants.sort_unstable();
        for t in instants.into_iter().filter(|t| *t != u64::MAX) {
            check(&mut drive, t, &mut out);
        }
        match ev {
            Event::PowerUp(u64::MAX) => break,
            Event::PowerUp(_) => {
                drive.power_up();
                acceptor.reset_session();
                judged_conn = None;
                taken = None;
            }
            Event::Arrive(i, t) => {
                out.delivered += 1;
                let s = &sent[i];
                if judged_conn != Some(s.conn) {
                    // The first frame of a newer connection: a new session, same baseline.
                    judged_conn = Some(s.conn);
                    acceptor.reset_session();
                }
                if acceptor.accept(&s.frame) == Verdict::Accepted {
                    match drive.offer(c.robot_ms(t), &s.frame) {
                        Offer::Taken => {
                            out.accepted += 1;
                            taken = Some(i);
                        }
                        Offer::Stale => {
                            out.stale += 1;
                            if c.kind == Kind::Healthy
                                && !s.frame.stops_now()
                                && s.frame.ttl_ms > HEALTHY_LATENESS_MS
                                && out.refused_healthy.is_none()
                            {
                                out.refused_healthy = Some((s.frame.frame_no, s.frame.ttl_ms));
                            }
                        }
                    }
                }
                check(&mut drive, t, &mut out);
            }
        }
        last_t = t_ev;
    }
    out
}

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config(8_000))]

    /// The guarantee of `srp::drive`, under its assumptions A1–A4 (see the module docs).
    #[test]
    fn the_robot_never_drives_on_a_command_older_than_max_age_plus_watchdog(
        c in prop_oneof![3 => case(Kind::General), 1 => case(Kind::Worst)],
    ) {
        let out = run(&c);
        prop_assert!(out.stale_drive.is_none(), "{:?} in {:?}", out, c);
    }

    /// On a healthy link (no extra delay, drift within ±200 ppm, breaks and power cycles
    /// allowed) every non-stop frame with more than [`HEALTHY_LATENESS_MS`] of TTL is taken.
    #[test]
    fn on_a_healthy_link_every_non_stop_frame_with_a_ttl_left_is_accepted(
        c in case(Kind::Healthy),
    ) {
        let out = run(&c);
        prop_assert!(out.refused_healthy.is_none(), "{:?} in {:?}", out, c);
        prop_assert!(out.stale_drive.is_none(), "{:?} in {:?}", out, c);
        prop_assert!(out.accepted > 0);
    }
}
