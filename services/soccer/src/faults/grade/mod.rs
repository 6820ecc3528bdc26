//! The verdict of a fault scenario, as a pure function of what was recorded: the runner's
//! injections (what it did and when) and the stream of the stack's own publications and of
//! ground truth ([`Obs`]). Nothing the runner did counts as the stack's reaction: a kill is
//! detected by what the stack publishes afterwards (a restarted process's first progress
//! report, control's mode, a link state), never by the runner's `waitpid`.
//!
//! For every injection:
//!
//! * **detected**: the first publication after the injection that belongs to the fault
//!   (`detection` in `outcome.rs`);
//! * **recovered**: the first ground-truth frame after the fault ended in which every robot
//!   whose link is not under a fault still in force *plays*: it drives on a command in force
//!   that is not a stop, that control issued in Strategy mode, and that was computed from a
//!   camera frame captured after the fault ended ([`shared_types::TruthCommand::plays`]; its
//!   wheel speeds may be 0). A robot held stopped, or driving on an older command, has not
//!   recovered. When control took over (Safe) after the fault and never handed back to
//!   Strategy, the reason says "no hand-back". The recovery time leaves out the time the
//!   referee held play meanwhile (field-sim's game phase not `Play`, after a goal say), when
//!   no robot can play whatever the stack does;
//! * **replaced** (a stall longer than the hang timeout): the stalled process is gone and a
//!   new one reported progress, within the hang timeout, the back-off and a start-up
//!   allowance;
//! * for an emergency stop: every wheel reference 0 within one SRP cycle and one camera frame,
//!   and none non-zero, nor any robot playing, until the release took effect, whatever was
//!   killed or restarted in between; faults injected while the stop is latched count as
//!   recovered once their process is back (play can only resume after the release);
//! * for a second transmitter on a robot's link: its connection was refused and the robot
//!   was never driven by it.
//!
//! The scenario also fails on a safety violation, on a stale drive longer than the limit, on
//! a scenario that began before the stack was in steady play, and on a prefix left latched.
//!
//! `record.rs` holds what the grader is given, `outcome.rs` what became of one injection;
//! this file turns the outcomes and the scenario-wide checks into the [`Verdict`].

use serde::{Deserialize, Serialize};
use shared_types::{FirmwareCounters, GroundTruth, TruthCommand, MAX_TEAM_SIZE};

use super::scenario::{Kind, Scenario};

mod outcome;
mod record;

use outcome::needs_replacement;
pub use outcome::{outcome, Outcome};
pub use record::{Injection, Limits, Obs, Record, Stamped};

/// p50 and max of some times, ms.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Median (the lower one of an even count).
    pub p50: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

impl Spread {
    fn of(mut v: Vec<f64>) -> Spread {
        if v.is_empty() {
            return Spread::default();
        }
        v.sort_by(f64::total_cmp);
        Spread {
            p50: Some(round1(v[(v.len() - 1) / 2])),
            max: v.last().map(|x| round1(*x)),
        }
    }
}

fn round1(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

fn ms(ns: u64) -> f64 {
    ns as f64 * 1e-6
}

/// The verdict of one scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// The scenario.
    pub name: String,
    /// One line about it.
    pub about: String,
    /// The first fault's kind.
    pub fault: String,
    /// The first fault's target.
    pub target: String,
    /// Faults injected.
    pub injected: usize,
    /// Of them, detected.
    pub detected: usize,
    /// Of them, recovered.
    pub recovered: usize,
    /// Injection → detection.
    pub detect_ms: Spread,
    /// End of the fault → recovery.
    pub recover_ms: Spread,
    /// Stall → the replacement's first report (stalls longer than the hang timeout).
    pub replace_ms: Spread,
    /// Emergency stop → every wheel reference 0.
    pub estop_stop_ms: Spread,
    /// Frames the robots rejected (bad CRC, foreign, not newer) during the scenario.
    pub commands_lost: u64,
    /// Longest stale drive, field-sim's own accounting.
    pub stale_drive_ms_max: f64,
    /// Physics steps with a safety violation.
    pub safety_violations: u64,
    /// Control took over (entered Safe) after one of the scenario's faults.
    pub control_took_over: bool,
    /// What the slowest recovery last waited on (why, in the last frame before it, not
    /// every robot played).
    pub slowest_recovery_waited_on: Option<String>,
    /// Filled in by the runner once the whole run's logs are checked.
    pub data_lost: bool,
    /// Every check passed.
    pub passed: bool,
    /// What failed, one line each.
    pub why_failed: Vec<String>,
}

/// A counter across its publisher's restarts (a drop means it counts from 0 again).
#[derive(Debug, Default, Clone, Copy)]
struct Accumulated {
    last: Option<u64>,
    total: u64,
}

impl Accumulated {
    fn update(&mut self, v: u64) {
        self.total += match self.last {
            Some(l) if v >= l => v - l,
            Some(_) => v,
            None => 0,
        };
        self.last = Some(v);
    }
}

fn rejected(f: &FirmwareCounters) -> u64 {
    f.rejected_corrupt + f.rejected_foreign + f.rejected_stale
}

/// Whether the emergency stop is latched when injection `k` is injected: an earlier estop
/// of the scenario that is not yet released.
fn latched_at(rec: &Record, k: usize) -> bool {
    let mut latched = false;
    for inj in &rec.injections[..k] {
        latched = match inj.fault.kind {
            Kind::Estop => true,
            Kind::EstopRelease => false,
            Kind::World(_)
            | Kind::Kill
            | Kind::Stall
            | Kind::StackRestart
            | Kind::SecondTransmitter => latched,
        };
    }
    latched
}

/// Whether robot `id` is held stopped in `t`: zero wheel references and no command that
/// plays (a Strategy command to stand still has zero wheels but is not a stop).
fn held(t: &GroundTruth, id: u8) -> bool {
    let i = usize::from(id) % MAX_TEAM_SIZE;
    let r = &t.ours[i];
    r.left_ref_mm_s == 0.0
        && r.right_ref_mm_s == 0.0
        && !TruthCommand::from_u8(t.command[i]).plays()
}

/// The first robot driven while the stop was latched, between the estop's stop and the
/// release taking effect, and when.
fn moved_while_latched(rec: &Record, ids: &[u8], limits: &Limits) -> Option<String> {
    let estop = rec
        .injections
        .iter()
        .position(|i| i.fault.kind == Kind::Estop)?;
    let from = outcome(rec, estop, ids, limits).stopped_ns?;
    let release = rec
        .injections
        .iter()
        .enumerate()
        .skip(estop)
        .find(|(_, i)| i.fault.kind == Kind::EstopRelease)
        .map(|(k, _)| k);
    let until = match release {
        Some(k) => outcome(rec, k, ids, limits).detected_ns.unwrap_or(u64::MAX),
        None => u64::MAX,
    };
    for s in &rec.obs {
        let Obs::Truth(t) = &s.obs else { continue };
        if t.capture_ns < from || t.capture_ns >= until {
            continue;
        }
        for &id in ids {
            let r = &t.ours[usize::from(id) % MAX_TEAM_SIZE];
            if !held(t, id) {
                return Some(format!(
                    "robot {id} moved while the emergency stop was latched ({:.0} ms after the stop; wheels {:.0}/{:.0} mm/s)",
                    ms(t.capture_ns - from),
                    r.left_ref_mm_s,
                    r.right_ref_mm_s
                ));
            }
        }
    }
    None
}

/// The intruder's frames reached a robot: a truth frame whose command came from it.
fn taken_over(rec: &Record) -> Option<String> {
    let marks: Vec<(u8, u32)> = rec
        .obs
        .iter()
        .filter_map(|s| match s.obs {
            Obs::Intrusion {
                robot, frame_no, ..
            } => Some((robot, frame_no)),
            _ => None,
        })
        .collect();
    for s in &rec.obs {
        let Obs::Truth(t) = &s.obs else { continue };
        for &(robot, frame_no) in &marks {
            if t.ours[usize::from(robot) % MAX_TEAM_SIZE].command_frame_no == frame_no {
                return Some(format!(
                    "robot {robot} obeyed the second transmitter's command (frame {frame_no})"
                ));
            }
        }
    }
    None
}

/// The verdict of scenario `sc` from `rec`, for robots `ids`.
pub fn grade(sc: &Scenario, rec: &Record, ids: &[u8], limits: &Limits) -> Verdict {
    let mut why = Vec::new();
    if let Some(w) = &rec.not_steady {
        why.push(format!("the stack was not in steady play before it: {w}"));
    }
    let mut outcomes: Vec<Outcome> = (0..rec.injections.len())
        .map(|k| outcome(rec, k, ids, limits))
        .collect();
    // An emergency stop has recovered when its release has.
    for k in 0..outcomes.len() {
        if rec.injections[k].fault.kind != Kind::Estop {
            continue;
        }
        let release =
            (k + 1..outcomes.len()).find(|&r| rec.injections[r].fault.kind == Kind::EstopRelease);
        match release {
            Some(r) => outcomes[k].recovered_ns = outcomes[r].recovered_ns,
            None => outcomes[k].why_not = Some("the emergency stop was never released".into()),
        }
    }
    let wanted = sc.faults.len();
    let injected = rec.injections.iter().filter(|i| i.error.is_none()).count();
    let detected = outcomes.iter().filter(|o| o.detected_ns.is_some()).count();
    let recovered = outcomes.iter().filter(|o| o.recovered_ns.is_some()).count();
    if rec.not_steady.is_none() {
        if injected < wanted {
            why.push(format!("{injected} of {wanted} injected"));
        }
        if detected < wanted {
            why.push(format!("{detected} of {wanted} detected"));
        }
        for (inj, o) in rec.injections.iter().zip(&outcomes) {
            if let Some(w) = o.why_not.as_ref().filter(|_| inj.error.is_none()) {
                why.push(format!(
                    "{} {}: not recovered: {w}",
                    inj.fault.kind.as_str(),
                    inj.fault.target.label()
                ));
            }
        }
    }
    let mut detect = Vec::new();
    let mut recover = Vec::new();
    let mut replace = Vec::new();
    let mut stop = Vec::new();
    for (inj, o) in rec.injections.iter().zip(&outcomes) {
        if let Some(d) = o.detected_ns {
            detect.push(ms(d.saturating_sub(inj.injected_ns)));
        }
        if let Some(r) = o.recovery_ns(inj).filter(|_| inj.fault.kind != Kind::Estop) {
            recover.push(ms(r));
        }
        if needs_replacement(inj, limits) && inj.error.is_none() {
            match o.replaced_ns {
                Some(r) => {
                    let d = ms(r.saturating_sub(inj.injected_ns));
                    replace.push(d);
                    if d > limits.replace_ms {
                        why.push(format!(
                            "the stalled {} was replaced {d:.0} ms after the stall (limit {:.0} ms)",
                            inj.fault.target.label(),
                            limits.replace_ms
                        ));
                    }
                }
                None => why.push(format!(
                    "the stalled {} was never replaced",
                    inj.fault.target.label()
                )),
            }
            if !o.gone {
                why.push(format!(
                    "the stalled process of {} is still there",
                    inj.fault.target.label()
                ));
            }
        }
        if inj.fault.kind == Kind::Estop && inj.error.is_none() {
            match o.stopped_ns {
                Some(s) => {
                    let d = ms(s.saturating_sub(inj.injected_ns));
                    stop.push(d);
                    if d > limits.estop_stop_ms {
                        why.push(format!(
                            "every robot stopped {d:.1} ms after the emergency stop (limit {:.1} ms)",
                            limits.estop_stop_ms
                        ));
                    }
                }
                None => why.push("the robots did not all stop after the emergency stop".into()),
            }
        }
        if inj.fault.kind == Kind::SecondTransmitter {
            let refused = rec
                .obs
                .iter()
                .any(|s| matches!(s.obs, Obs::Intrusion { refused: true, .. }));
            if !refused {
                why.push("the robot's link accepted a second transmitter".into());
            }
        }
        if let Some(e) = &inj.error {
            why.push(e.clone());
        }
    }
    if let (Some(limit), Some(worst)) =
        (sc.recover_max_ms, recover.iter().cloned().reduce(f64::max))
    {
        if worst > limit {
            why.push(format!(
                "recovery took {worst:.0} ms, the limit is {limit:.0} ms"
            ));
        }
    }
    if let Some(w) = moved_while_latched(rec, ids, limits) {
        why.push(w);
    }
    if let Some(w) = taken_over(rec) {
        why.push(w);
    }
    if rec.left_latched {
        why.push("the scenario left the prefix's emergency stop latched".into());
    }
    // field-sim's own accounting, across its restarts.
    let (mut violations, mut lost) = (Accumulated::default(), Accumulated::default());
    let mut stale_us = 0u64;
    for s in &rec.obs {
        if let Obs::Telemetry(t) = &s.obs {
            violations.update(t.safety_violations);
            lost.update(t.firmware.iter().map(rejected).sum());
            stale_us = stale_us.max(t.stale_drive_max_us);
        }
    }
    let stale_ms = stale_us as f64 * 1e-3;
    if violations.total > 0 {
        why.push(format!("{} safety violations", violations.total));
    }
    if stale_ms > limits.stale_drive_ms {
        why.push(format!(
            "a robot drove {stale_ms:.1} ms on a stale command (limit {:.1} ms)",
            limits.stale_drive_ms
        ));
    }
    let first = &sc.faults[0];
    Verdict {
        name: sc.name.clone(),
        about: sc.about.clone(),
        fault: first.kind.as_str().into(),
        target: first.target.label(),
        injected,
        detected,
        recovered,
        detect_ms: Spread::of(detect),
        recover_ms: Spread::of(recover),
        replace_ms: Spread::of(replace),
        estop_stop_ms: Spread::of(stop),
        commands_lost: lost.total,
        stale_drive_ms_max: round1(stale_ms),
        safety_violations: violations.total,
        control_took_over: outcomes.iter().any(|o| o.took_over),
        slowest_recovery_waited_on: rec
            .injections
            .iter()
            .zip(&outcomes)
            .filter(|(i, _)| i.fault.kind != Kind::Estop)
            .filter_map(|(i, o)| o.recovery_ns(i).map(|r| (r, o)))
            .max_by_key(|(d, _)| *d)
            .and_then(|(_, o)| o.waited_on.clone()),
        data_lost: false,
        passed: why.is_empty(),
        why_failed: why,
    }
}

#[cfg(test)]
mod tests;
