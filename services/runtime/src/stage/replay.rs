//! A stage driven from an input sequence with a mock clock, as [`super::run`] would have on
//! those inputs: for tests of a stage without IPC.

use shared_types::reports::LatencyStats;
use shared_types::{Identified, StageInputs};

use super::used::Used;
use super::{wake, Clock, Cx, Driver, Spec, Stage, Wake};

/// Drives `stage` from a recorded input sequence with a mock clock, as [`super::run`] would have on
/// those inputs: from `start_ns`, it wakes at each input's time and at each tick (and, with
/// an event trigger, at each deadline without input), until `end_ns`. The latch is not set;
/// no latency is recorded. Returns its report.
pub fn replay<S: Stage>(
    spec: Spec,
    stage: &mut S,
    inputs: Vec<(u64, S::In)>,
    start_ns: u64,
    end_ns: u64,
) -> S::Report {
    replay_inner(spec, stage, inputs, (start_ns, end_ns), None).0
}

/// [`replay`], with the stamps of every wake-up that handled an input or a tick or took a side input, as the
/// process would have published them (its clock readings are the wake-up's time).
pub fn replay_stamped<S: Stage>(
    spec: Spec,
    stage: &mut S,
    inputs: Vec<(u64, S::In)>,
    start_ns: u64,
    end_ns: u64,
) -> (S::Report, Vec<StageInputs>)
where
    S::In: Identified,
{
    replay_inner(spec, stage, inputs, (start_ns, end_ns), Some(|v| v.id()))
}

/// [`replay`], stamped if the input's ids are given.
fn replay_inner<S: Stage>(
    spec: Spec,
    stage: &mut S,
    inputs: Vec<(u64, S::In)>,
    (start_ns, end_ns): (u64, u64),
    id: Option<fn(&S::In) -> u64>,
) -> (S::Report, Vec<StageInputs>) {
    let mut driver = Driver::new(spec.trigger, start_ns);
    let mut used = Used::new(start_ns);
    let mut stamps = Vec::new();
    stage.on_start(start_ns);
    let mut inputs = inputs.into_iter().peekable();
    let mut now = start_ns;
    loop {
        let deadline = driver.next_deadline(now);
        let next_input = inputs.peek().map_or(u64::MAX, |(t, _)| *t);
        // A poller looks at its input only on its schedule.
        let woken_by_input =
            matches!(spec.trigger.wake, Wake::Event { .. }) && next_input < deadline;
        now = if woken_by_input { next_input } else { deadline };
        if now >= end_ns {
            break;
        }
        driver.stats.iterations += 1;
        let (tick, poll) = driver.due(now);
        if !woken_by_input && tick.is_none() && matches!(spec.trigger.wake, Wake::Event { .. }) {
            driver.deadline_misses += 1;
        }
        let tick = if driver.ticks.is_some() { tick } else { poll };
        // The newest input published by now; older ones are dropped, as a port would.
        let mut taken = None;
        let mut skipped = 0;
        while inputs.peek().is_some_and(|(t, _)| *t <= now) {
            if taken.is_some() {
                skipped += 1;
            }
            taken = inputs.next().map(|(_, v)| v);
        }
        let loop_stats = driver.loop_stats();
        used.begin(now, tick, false);
        if let (Some(v), Some(id)) = (&taken, id) {
            used.main(id(v), skipped);
        }
        let mut cx = Cx {
            now_ns: now,
            loop_stats,
            clock: Clock::Mock,
            tick,
            tick_now: false,
            rec: None,
            port_errors: &mut driver.port_errors,
            latched: false,
            latch: None,
            used: id.is_some().then_some(&mut used),
            sent: 0,
            readings: 0,
        };
        let handled = wake(stage, &mut cx, Ok(taken.map(|v| (v, skipped))));
        let (tick_now, sent) = (cx.tick_now, cx.sent);
        if (handled || used.took_side_input()) && id.is_some() {
            let mut r = used.finish(tick_now);
            r.sent = sent;
            stamps.push(r);
        }
    }
    // A replay has nothing to fail at its end that a test would not see otherwise.
    let _ = stage.on_stop(end_ns);
    (
        stage.report(&driver.counts(LatencyStats::default())),
        stamps,
    )
}
