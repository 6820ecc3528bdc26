//! The stamps of what a wake-up used ([`StageInputs`]): kept by the driver as the stage reads
//! its inputs through [`Cx`](super::Cx), published after each wake-up that handled an input
//! or a tick, and fed back by [`replay_wake`] in a replay of a recording.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

use shared_types::{Identified, InputUse, StageInputs, MAX_CLOCK_READINGS, MAX_STAGE_INPUTS};

use super::{wake, Clock, Cx, Source, Stage};
use crate::ipc::PortError;

/// The driver's record of one stage instance's input use.
#[derive(Debug, Clone, Copy)]
pub(super) struct Used {
    /// The record being built for this wake-up; `side[..].id` persists across wake-ups.
    pub(super) rec: StageInputs,
}

impl Used {
    pub(super) fn new(started_ns: u64) -> Used {
        Used {
            rec: StageInputs {
                started_ns,
                ..StageInputs::default()
            },
        }
    }

    /// A new wake-up at `now_ns`: this wake-up's counts cleared, the values in force kept.
    pub(super) fn begin(&mut self, now_ns: u64, tick: Option<(u64, u64)>, latched: bool) {
        let r = &mut self.rec;
        r.wake_ns = now_ns;
        r.clock_ns = [0; MAX_CLOCK_READINGS];
        r.clock_readings = 0;
        (r.tick_ns, r.tick_late_ns) = tick.unwrap_or((0, 0));
        r.main = InputUse::default();
        r.flags = if tick.is_some() { StageInputs::TICK } else { 0 }
            | if latched { StageInputs::LATCHED } else { 0 };
        for s in &mut r.side {
            s.taken = 0;
            s.skipped = 0;
        }
    }

    pub(super) fn main(&mut self, id: u64, skipped: u32) {
        self.rec.main = InputUse {
            id,
            taken: 1,
            skipped,
        };
    }

    pub(super) fn side(&mut self, slot: usize, id: u64) {
        if let Some(s) = self.rec.side.get_mut(slot) {
            s.id = id;
            s.taken += 1;
            self.rec.inputs = self.rec.inputs.max(slot as u8 + 1);
        }
    }

    pub(super) fn clock(&mut self, t_ns: u64) {
        let r = &mut self.rec;
        if let Some(slot) = r.clock_ns.get_mut(usize::from(r.clock_readings)) {
            *slot = t_ns;
        }
        r.clock_readings = r.clock_readings.saturating_add(1);
    }

    /// This wake-up took a side input: its stamps are published even if it handled neither
    /// an input nor a tick, so that a replay feeds that input when the process took it.
    pub(super) fn took_side_input(&self) -> bool {
        self.rec.side.iter().any(|s| s.taken > 0)
    }

    /// The record of a wake-up that handled an input or a tick or took a side input,
    /// numbered.
    pub(super) fn finish(&mut self, tick_now: bool) -> StageInputs {
        self.rec.seq += 1;
        if tick_now {
            self.rec.flags |= StageInputs::TICK_NOW;
        }
        self.rec
    }
}

/// A side input a replay fills before each wake-up ([`Feed::push`]); clones share the queue.
#[derive(Debug)]
pub struct Feed<T>(Rc<RefCell<VecDeque<T>>>);

impl<T> Clone for Feed<T> {
    fn clone(&self) -> Feed<T> {
        Feed(Rc::clone(&self.0))
    }
}

impl<T> Default for Feed<T> {
    fn default() -> Feed<T> {
        Feed(Rc::default())
    }
}

impl<T> Feed<T> {
    /// Makes `value` the next message the stage can take.
    pub fn push(&self, value: T) {
        self.0.borrow_mut().push_back(value);
    }
}

impl<T> Source<T> for Feed<T> {
    fn latest(&mut self, _now_ns: u64) -> Result<Option<T>, PortError> {
        let mut q = self.0.borrow_mut();
        let newest = q.pop_back();
        q.clear();
        Ok(newest)
    }
    fn next(&mut self, _now_ns: u64) -> Result<Option<T>, PortError> {
        Ok(self.0.borrow_mut().pop_front())
    }
}

/// One wake-up of `stage` as recorded in `rec`: its clock (the wake-up's time and the
/// readings it took), its tick, the latch as it was told and the result of setting it, and
/// `input` as its main input (the side inputs are the caller's [`Feed`]s, filled before).
/// Returns the record of what the replayed wake-up used, numbered like `rec`, to compare with
/// it: a replay that reads another input, another number of clock readings, or does not tick
/// where the process did, has diverged.
pub fn replay_wake<S: Stage>(
    stage: &mut S,
    rec: &StageInputs,
    input: Option<(S::In, u32)>,
) -> StageInputs
where
    S::In: Identified,
{
    let mut used = Used { rec: *rec };
    let tick = (rec.flags & StageInputs::TICK != 0).then_some((rec.tick_ns, rec.tick_late_ns));
    let latched = rec.flags & StageInputs::LATCHED != 0;
    // What is in force (side ids, inputs in use) carries over as recorded; this wake-up's
    // counts start afresh.
    used.begin(rec.wake_ns, tick, latched);
    used.rec.seq = rec.seq.saturating_sub(1);
    if let Some((item, skipped)) = &input {
        used.main(item.id(), *skipped);
    }
    let mut port_errors = 0;
    let mut cx = Cx {
        now_ns: rec.wake_ns,
        loop_stats: Default::default(),
        clock: Clock::Recorded(rec),
        tick,
        tick_now: false,
        rec: None,
        port_errors: &mut port_errors,
        latched,
        latch: None,
        used: Some(&mut used),
        sent: 0,
        readings: 0,
    };
    wake(stage, &mut cx, Ok(input));
    let (tick_now, sent) = (cx.tick_now, cx.sent);
    let mut out = used.finish(tick_now);
    out.sent = sent;
    out
}

/// The replay's clock and latch, from a record.
pub(super) fn recorded_clock(rec: &StageInputs, reading: u8) -> u64 {
    let n = usize::from(rec.clock_readings).min(MAX_CLOCK_READINGS);
    match n {
        0 => rec.wake_ns,
        _ => rec.clock_ns[usize::from(reading).min(n - 1)],
    }
}

/// What setting the latch gave in the process, for its replay.
pub(super) fn recorded_latch_set(rec: &StageInputs) -> Result<(), i32> {
    if rec.flags & StageInputs::LATCH_SET_FAILED != 0 {
        Err(libc::EIO)
    } else {
        Ok(())
    }
}

const _: () = assert!(MAX_STAGE_INPUTS <= u8::MAX as usize);
