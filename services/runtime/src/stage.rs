//! One way to write a stage. A stage says what wakes it ([`Trigger`]), which latency hops it
//! records ([`Spec`]), and what it does with an input and on a tick ([`Stage::on_input`],
//! [`Stage::on_tick`]); [`run`] owns everything else, the same for every stage:
//!
//! * waiting: on the input's event (with a deadline), polling at a fixed period, and a fixed
//!   tick (a supervision tick, a transmitter's slot) beside either;
//! * the warm-up and the steady-state mark ([`crate::service::WarmUp`]);
//! * the latency log: the recorder's intervals, and the tick's (or poll's) lateness in the
//!   stage's loop hop, corrected for coordinated omission; overruns counted once, here
//!   ([`crate::looping::Periodic`]);
//! * port errors, the stop signal, and the driver's half of the exit report
//!   ([`shared_types::reports::StageCounts`]);
//! * the progress report liveness reads ([`crate::progress`]) and, for the stages that can
//!   command a robot, the emergency-stop latch ([`crate::prefix::Latch`]), checked before the
//!   first input and on every tick.
//!
//! A stage reads its side inputs through [`Source`] and writes through [`Sink`], so the same
//! stage runs on iceoryx2 ports in its process and on recorded inputs with a mock clock in a
//! test ([`replay`]).

use core::time::Duration;

use shared_types::reports::{LatencyStats, LoopStats, StageCounts};
use shared_types::time::monotonic_ns;
use shared_types::{Identified, StageInputs};

use crate::ipc::{FrameSample, FrameSubscriber, Ipc, PortError, Publisher, Subscriber};
use crate::latency::{LatencyLog, Recorder};
use crate::looping::{sleep_until, Periodic};
use crate::prefix::Latch;
use crate::progress::Reporter;
use crate::service::{Context, WarmUp};

mod replay;
mod used;
pub use replay::{replay, replay_stamped};
use used::Used;
pub use used::{replay_wake, Feed};

/// How a stage waits for its input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// Sleep on the input's notification, at the latest `deadline_ns` (or until the tick).
    Event {
        /// The longest sleep without input.
        deadline_ns: u64,
    },
    /// Look at the input every `period_ns`.
    Poll {
        /// The poll period.
        period_ns: u64,
    },
}

impl Wake {
    /// The wake-up of a `[vision]`/`[strategy]`/`[control]` section: `trigger`, with its poll
    /// period and its deadline (ms).
    pub fn from_config(
        trigger: crate::config::Trigger,
        poll_period_ms: f64,
        deadline_ms: f64,
    ) -> Wake {
        match trigger {
            crate::config::Trigger::Event => Wake::Event {
                deadline_ns: (deadline_ms * 1e6) as u64,
            },
            crate::config::Trigger::Poll => Wake::Poll {
                period_ns: (poll_period_ms * 1e6) as u64,
            },
        }
    }
}

/// What wakes a stage: its input ([`Wake`]) and, beside it, a fixed tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Trigger {
    /// How it waits for input.
    pub wake: Wake,
    /// A tick every `period` on the grid `phase + k · period` (`CLOCK_MONOTONIC`), whatever
    /// the input does: control's supervision tick, a transmitter's slot.
    pub tick: Option<Tick>,
}

/// A fixed tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// Its period.
    pub period_ns: u64,
    /// Its phase on the grid (0: none).
    pub phase_ns: u64,
    /// The driver stops sleeping this long before each tick and spins the rest, so the tick
    /// starts on time rather than a wake-up's latency late (`stack.tick_spin_us`; an input
    /// that arrives meanwhile is handled at once); 0: it sleeps to the tick.
    pub spin_ns: u64,
}

/// What a stage declares besides its logic.
#[derive(Debug, Clone, Copy)]
pub struct Spec {
    /// The latency hops it records (and its loop hop).
    pub hops: &'static [&'static str],
    /// The hop of `hops` the driver records each tick's lateness in (each poll's when there
    /// is no tick), corrected for coordinated omission; `None`: not recorded.
    pub loop_hop: Option<usize>,
    /// What wakes it.
    pub trigger: Trigger,
    /// It can command a robot: the driver keeps the emergency-stop latch's state for it.
    pub latched_by_estop: bool,
    /// The driver publishes what each wake-up used ([`StageInputs`], on
    /// `soccer/<name>/inputs`), for a recording to be replayed: the stage reads its side
    /// inputs through [`Cx::latest`]/[`Cx::next`] and sends through [`Cx::send`].
    pub stamps: bool,
}

/// A stage's main input: a port it can sleep on.
pub trait Input {
    /// What it yields.
    type Item;
    /// Sleeps until the input is announced or `timeout` passes; true if announced.
    fn wait(&mut self, timeout: Duration) -> bool;
    /// The newest item, dropping older ones, and how many were dropped.
    fn take(&mut self) -> Result<Option<(Self::Item, u32)>, PortError>;
    /// An item's id among its service's messages ([`Identified`]), for the stamps.
    fn id(item: &Self::Item) -> u64;
}

impl<T: core::fmt::Debug + Copy + iceoryx2::prelude::ZeroCopySend + Identified + 'static> Input
    for Subscriber<T>
{
    type Item = T;
    fn id(item: &T) -> u64 {
        item.id()
    }
    fn wait(&mut self, timeout: Duration) -> bool {
        Subscriber::wait(self, timeout)
    }
    fn take(&mut self) -> Result<Option<(T, u32)>, PortError> {
        Subscriber::latest(self)
    }
}

impl Input for FrameSubscriber {
    type Item = FrameSample;
    fn id(item: &FrameSample) -> u64 {
        item.user_header().frame_no
    }
    fn wait(&mut self, timeout: Duration) -> bool {
        FrameSubscriber::wait(self, timeout)
    }
    fn take(&mut self) -> Result<Option<(FrameSample, u32)>, PortError> {
        self.latest()
    }
}

/// No input: a stage woken only by its tick (field-sim's physics loop).
#[derive(Debug, Default)]
pub struct NoInput;

impl Input for NoInput {
    type Item = ();
    fn id(_: &()) -> u64 {
        0
    }
    fn wait(&mut self, timeout: Duration) -> bool {
        sleep_until(monotonic_ns() + timeout.as_nanos() as u64);
        false
    }
    fn take(&mut self) -> Result<Option<((), u32)>, PortError> {
        Ok(None)
    }
}

/// A side input a stage reads when it wakes.
pub trait Source<T> {
    /// The newest value published by `now_ns`, if one came since the last call.
    fn latest(&mut self, now_ns: u64) -> Result<Option<T>, PortError>;
    /// The oldest value published by `now_ns` not yet taken.
    fn next(&mut self, now_ns: u64) -> Result<Option<T>, PortError>;
}

impl<T: core::fmt::Debug + Copy + iceoryx2::prelude::ZeroCopySend + 'static> Source<T>
    for Subscriber<T>
{
    fn latest(&mut self, _now_ns: u64) -> Result<Option<T>, PortError> {
        Subscriber::latest(self).map(|o| o.map(|(v, _)| v))
    }
    fn next(&mut self, _now_ns: u64) -> Result<Option<T>, PortError> {
        Subscriber::next(self)
    }
}

/// Where a stage writes.
pub trait Sink<T> {
    /// Sends `value`; the number of receivers reached.
    fn send(&mut self, value: T) -> Result<usize, PortError>;
}

impl<T: core::fmt::Debug + Copy + iceoryx2::prelude::ZeroCopySend + 'static> Sink<T>
    for Publisher<T>
{
    fn send(&mut self, value: T) -> Result<usize, PortError> {
        self.publish(value)
    }
}

/// A recorded input: values at the times they were published, for [`replay`] (and for
/// side inputs of a stage under test).
#[derive(Debug, Clone)]
pub struct Recorded<T> {
    items: Vec<(u64, T)>,
    next: usize,
}

impl<T: Copy> Recorded<T> {
    /// Values and their publication times, in time order.
    pub fn new(items: Vec<(u64, T)>) -> Recorded<T> {
        Recorded { items, next: 0 }
    }
}

impl<T: Copy> Source<T> for Recorded<T> {
    fn latest(&mut self, now_ns: u64) -> Result<Option<T>, PortError> {
        let mut newest = None;
        while let Some(v) = self.next(now_ns)? {
            newest = Some(v);
        }
        Ok(newest)
    }
    fn next(&mut self, now_ns: u64) -> Result<Option<T>, PortError> {
        match self.items.get(self.next) {
            Some(&(t, v)) if t <= now_ns => {
                self.next += 1;
                Ok(Some(v))
            }
            _ => Ok(None),
        }
    }
}

/// A sink that keeps what was sent, with the time it was sent at, for tests. Clones share
/// the same record.
#[derive(Debug, Default, Clone)]
pub struct Captured<T>(std::rc::Rc<std::cell::RefCell<Vec<T>>>);

impl<T: Clone> Captured<T> {
    /// Everything sent so far.
    pub fn items(&self) -> Vec<T> {
        self.0.borrow().clone()
    }
}

impl<T> Sink<T> for Captured<T> {
    fn send(&mut self, value: T) -> Result<usize, PortError> {
        self.0.borrow_mut().push(value);
        Ok(1)
    }
}

/// Where [`Cx::clock_ns`] reads.
#[derive(Debug, Clone, Copy)]
enum Clock<'a> {
    /// `CLOCK_MONOTONIC`: a process.
    Live,
    /// The wake-up's time: [`replay`] of an input sequence.
    Mock,
    /// The readings the process took: [`replay_wake`] of a recording.
    Recorded(&'a StageInputs),
}

/// What the driver gives a stage at each wake-up.
pub struct Cx<'a> {
    now_ns: u64,
    loop_stats: LoopStats,
    clock: Clock<'a>,
    tick: Option<(u64, u64)>,
    tick_now: bool,
    rec: Option<&'a mut Recorder>,
    port_errors: &'a mut u64,
    latched: bool,
    latch: Option<&'a Latch>,
    /// What this wake-up used, when the stage's stamps are kept.
    used: Option<&'a mut Used>,
    /// Outputs sent through [`Cx::send`] in this wake-up.
    sent: u32,
    /// Clock readings taken in this wake-up.
    readings: u8,
}

impl Cx<'_> {
    /// The time of this wake-up (`CLOCK_MONOTONIC`, or the mock clock).
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// The time now, for a stamp taken after work (a publish time): `CLOCK_MONOTONIC` in a
    /// process (and kept in the wake-up's stamps); in a replay of an input sequence the
    /// wake-up's time, in a replay of a recording the reading the process took, so a replay
    /// is deterministic.
    pub fn clock_ns(&mut self) -> u64 {
        let t = match self.clock {
            Clock::Live => monotonic_ns(),
            Clock::Mock => self.now_ns,
            Clock::Recorded(rec) => used::recorded_clock(rec, self.readings),
        };
        self.readings = self.readings.saturating_add(1);
        if let Some(u) = self.used.as_deref_mut() {
            u.clock(t);
        }
        t
    }

    /// The newest message of side input `slot` (the stage's numbering) published by now, if
    /// one came since the last call; kept in the wake-up's stamps. A port error is counted.
    pub fn latest<T: Identified>(&mut self, slot: usize, src: &mut dyn Source<T>) -> Option<T> {
        let v = self.count(src.latest(self.now_ns)).flatten();
        self.note(slot, v.as_ref());
        v
    }

    /// The oldest message of side input `slot` not yet taken (a queue: each one matters);
    /// kept in the wake-up's stamps. A port error is counted.
    pub fn next<T: Identified>(&mut self, slot: usize, src: &mut dyn Source<T>) -> Option<T> {
        let v = self.count(src.next(self.now_ns)).flatten();
        self.note(slot, v.as_ref());
        v
    }

    fn note<T: Identified>(&mut self, slot: usize, v: Option<&T>) {
        if let (Some(u), Some(v)) = (self.used.as_deref_mut(), v) {
            u.side(slot, v.id());
        }
    }

    /// Sends `value` to `sink`, counted in the wake-up's stamps; the receivers reached, or
    /// `None` (counted) if the port failed.
    pub fn send<T>(&mut self, sink: &mut dyn Sink<T>, value: T) -> Option<usize> {
        let r = self.count(sink.send(value));
        if r.is_some() {
            self.sent += 1;
        }
        r
    }

    /// The loop's counters so far (overruns of the tick, or of the poll).
    pub fn loop_stats(&self) -> LoopStats {
        self.loop_stats
    }

    /// The scheduled time and the lateness of the tick that is due, if one is.
    pub fn tick(&self) -> Option<(u64, u64)> {
        self.tick
    }

    /// Asks for [`Stage::on_tick`] in this wake-up even if no tick is due (an emergency stop
    /// must not wait for the next tick).
    pub fn tick_now(&mut self) {
        self.tick_now = true;
    }

    /// Records `value_ns` in hop `hop` of the stage's [`Spec::hops`].
    pub fn record(&mut self, hop: usize, value_ns: u64) {
        if let Some(r) = self.rec.as_deref_mut() {
            r.record(hop, value_ns);
        }
    }

    /// Counts a failed port operation.
    pub fn port_error(&mut self) {
        *self.port_errors += 1;
    }

    /// Counts `result`'s failure, if it failed; the value otherwise.
    pub fn count<T>(&mut self, result: Result<T, PortError>) -> Option<T> {
        result.map_err(|_| self.port_error()).ok()
    }

    /// Whether the prefix's emergency-stop latch is set (as of the start and the last tick).
    pub fn latched(&self) -> bool {
        self.latched
    }

    /// Sets the latch (allocation-free); `Err` with the errno, or when the stage has none.
    /// In a replay of a recording, what it gave in the process.
    pub fn set_latch(&mut self) -> Result<(), i32> {
        let r = match (self.clock, self.latch) {
            (Clock::Recorded(rec), _) => used::recorded_latch_set(rec),
            (_, latch) => latch.map_or(Err(libc::EINVAL), Latch::set),
        };
        if r.is_ok() {
            self.latched = true;
        }
        if let Some(u) = self.used.as_deref_mut() {
            u.rec.flags |= match r {
                Ok(()) => StageInputs::LATCH_SET,
                Err(_) => StageInputs::LATCH_SET_FAILED,
            };
        }
        r
    }
}

/// A stage: what it does with its input and on its tick. Its ports, side inputs and
/// outputs are its own fields.
pub trait Stage {
    /// Its main input's item.
    type In;
    /// Its exit report's own fields.
    type Report: serde::Serialize;
    /// Once, before the first wake-up, at the driver's start (the [`StageInputs::started_ns`]
    /// of its stamps).
    fn on_start(&mut self, _now_ns: u64) {}
    /// Every wake-up, before the input: read side inputs.
    fn on_wake(&mut self, _cx: &mut Cx) {}
    /// A new input arrived (the newest; [`Driver`] counts the ones it dropped in `skipped`).
    fn on_input(&mut self, cx: &mut Cx, input: Self::In, skipped: u32);
    /// The tick is due (each poll of a poller without a tick of its own), or [`Cx::tick_now`]
    /// was asked for.
    fn on_tick(&mut self, _cx: &mut Cx) {}
    /// The loop has ended (shutdown): the steady state is over, so it may allocate and do
    /// I/O (a transmitter's goodbye frames, saving what was learnt, joining threads: the
    /// process's latency log closes after this, once every recorder is gone). An error ends
    /// the service with exit code 1.
    fn on_stop(&mut self, _now_ns: u64) -> Result<(), Box<dyn std::error::Error>> {
        Ok(())
    }
    /// Its report, given what the driver counted.
    fn report(&mut self, counts: &DriverCounts) -> Self::Report;
}

/// What the driver counted, for [`Stage::report`].
#[derive(Debug, Clone, Copy, Default)]
pub struct DriverCounts {
    /// The loop, latency and port counters of the exit report.
    pub stage: StageCounts,
    /// Wake-ups on an event deadline, without input.
    pub deadline_misses: u64,
}

/// A tick (or poll) that is due: its scheduled time and the lateness of the wake-up.
type Due = (u64, u64);

/// The driver's state of one stage: waiting, ticks, counters.
struct Driver {
    trigger: Trigger,
    /// The tick (or, for a poller without a tick, the poll) schedule.
    ticks: Option<Periodic>,
    poll: Option<Periodic>,
    stats: LoopStats,
    port_errors: u64,
    deadline_misses: u64,
}

impl Driver {
    fn new(trigger: Trigger, now_ns: u64) -> Driver {
        let periodic = |period_ns: u64, phase_ns: u64| {
            let period_ns = period_ns.max(1);
            let base = now_ns - now_ns % period_ns + phase_ns % period_ns;
            Periodic::starting_at(
                period_ns,
                if base > now_ns {
                    base
                } else {
                    base + period_ns
                },
            )
        };
        Driver {
            trigger,
            ticks: trigger.tick.map(|t| periodic(t.period_ns, t.phase_ns)),
            poll: match trigger.wake {
                Wake::Poll { period_ns } => Some(Periodic::starting_at(
                    period_ns.max(1),
                    now_ns + period_ns.max(1),
                )),
                Wake::Event { .. } => None,
            },
            stats: LoopStats::default(),
            port_errors: 0,
            deadline_misses: 0,
        }
    }

    /// When the next wake-up is due at the latest, without input.
    fn next_deadline(&self, now_ns: u64) -> u64 {
        let tick = self
            .ticks
            .as_ref()
            .map_or(u64::MAX, |t| t.next_deadline_ns());
        match (self.trigger.wake, &self.poll) {
            (_, Some(p)) => p.next_deadline_ns().min(tick),
            (Wake::Event { deadline_ns }, None) => now_ns.saturating_add(deadline_ns).min(tick),
            (Wake::Poll { .. }, None) => tick,
        }
    }

    /// When to stop sleeping for the wake-up due at `until`: [`Tick::spin_ns`] early if it is
    /// the tick, else at `until`.
    fn sleep_until_ns(&self, until: u64) -> u64 {
        match (self.trigger.tick, &self.ticks) {
            (Some(t), Some(p)) if p.next_deadline_ns() == until => until.saturating_sub(t.spin_ns),
            _ => until,
        }
    }

    /// The lateness to record in the loop hop at `now_ns`: the tick's if one is due, else the
    /// poll's; and the tick, for the stage.
    fn due(&mut self, now_ns: u64) -> (Option<Due>, Option<Due>) {
        let tick = self.ticks.as_mut().and_then(|t| t.due(now_ns));
        let poll = self.poll.as_mut().and_then(|p| p.due(now_ns));
        (tick, poll)
    }

    /// The loop's counters: the tick's overruns (or the poll's), every wake-up counted.
    fn loop_stats(&self) -> LoopStats {
        let schedule = self
            .ticks
            .as_ref()
            .or(self.poll.as_ref())
            .map(|p| p.stats())
            .unwrap_or_default();
        LoopStats {
            iterations: self.stats.iterations,
            ..schedule
        }
    }

    fn counts(&self, latency: LatencyStats) -> DriverCounts {
        DriverCounts {
            stage: StageCounts {
                loop_stats: self.loop_stats(),
                latency,
                port_errors: self.port_errors,
            },
            deadline_misses: self.deadline_misses,
        }
    }
}

/// The driver of one stage in a process: its latency log and its progress reporter, made
/// first so that other threads of the process can record into the same log and report
/// their loops in the same progress report (field-sim's camera and firmware threads).
pub struct Runner<'a> {
    ctx: &'a Context,
    ipc: &'a Ipc,
    latency: LatencyLog,
    progress: Reporter,
}

impl<'a> Runner<'a> {
    /// The driver of the service `ctx`, reporting its progress on `ipc`.
    pub fn new(ctx: &'a Context, ipc: &'a Ipc) -> Result<Runner<'a>, Box<dyn std::error::Error>> {
        Ok(Runner {
            ctx,
            ipc,
            latency: LatencyLog::create(&ctx.out, &ctx.name)?,
            progress: Reporter::new(ipc, &ctx.name)?,
        })
    }

    /// The process's latency log, for recorders of other threads.
    pub fn latency(&self) -> &LatencyLog {
        &self.latency
    }

    /// A wake-up counter for another loop of the process, in the same progress report.
    pub fn loop_counter(&mut self) -> Option<crate::progress::LoopCounter> {
        self.progress.counter()
    }

    /// Runs `stage` on its main `input` until shutdown; returns its exit report's fields.
    pub fn run<S: Stage, I: Input<Item = S::In>>(
        self,
        spec: Spec,
        mut input: I,
        mut stage: S,
    ) -> Result<S::Report, Box<dyn std::error::Error>> {
        let Runner {
            ctx,
            ipc,
            latency,
            mut progress,
        } = self;
        let mut rec = latency.recorder(spec.hops)?;
        let stamps = match spec.stamps {
            true => Some(ipc.publisher::<StageInputs>(
                &shared_types::services::stage_inputs(&ctx.name),
                crate::ipc::Qos::STREAM,
            )?),
            false => None,
        };
        let latch = spec
            .latched_by_estop
            .then(|| Latch::new(&ctx.config.stack.prefix, &ctx.name));
        let mut latched = latch.as_ref().is_some_and(Latch::is_set);
        let started = monotonic_ns();
        let mut warm_up = WarmUp::new(ctx, started);
        let mut driver = Driver::new(spec.trigger, started);
        let mut used = Used::new(started);
        stage.on_start(started);
        while !crate::signals::requested() {
            let now = monotonic_ns();
            let until = driver.next_deadline(now);
            let sleep_to = driver.sleep_until_ns(until);
            let event = matches!(spec.trigger.wake, Wake::Event { .. });
            let mut woken = if event {
                sleep_to > now && input.wait(Duration::from_nanos(sleep_to - now))
            } else {
                sleep_until(sleep_to);
                false
            };
            // The last stretch to the tick is spun; an input that comes meanwhile is handled
            // at once (and the spin resumes on the next pass).
            while !woken && sleep_to < until && monotonic_ns() < until {
                woken = event && input.wait(Duration::ZERO);
                // A thread of the same priority runs meanwhile (a transmitter's command
                // that came in the spin of another's slot); measured, a `pause` instead
                // left control's tick p99 at 3-156 us against 6-26 us.
                // SAFETY: no arguments.
                unsafe { libc::sched_yield() };
            }
            let now = monotonic_ns();
            warm_up.tick(now);
            progress.beat(now);
            rec.tick(now);
            driver.stats.iterations += 1;
            let (tick, poll) = driver.due(now);
            // The loop hop is the tick's lateness; a poller without a tick records its polls'.
            let (late, period) = match (&driver.ticks, &driver.poll) {
                (Some(t), _) => (tick, t.period_ns()),
                (None, Some(p)) => (poll, p.period_ns()),
                (None, None) => (None, 1),
            };
            if let (Some(h), Some((_, late))) = (spec.loop_hop, late) {
                rec.record_corrected(h, late, period);
            }
            let deadline_wake = matches!(spec.trigger.wake, Wake::Event { .. }) && !woken;
            if deadline_wake && tick.is_none() {
                driver.deadline_misses += 1;
            }
            // A poller without a tick of its own ticks at each poll.
            let tick = if driver.ticks.is_some() { tick } else { poll };
            if let (Some(l), true) = (latch.as_ref(), tick.is_some()) {
                latched = l.is_set();
            }
            let loop_stats = driver.loop_stats();
            used.begin(now, tick, latched);
            let taken = input.take();
            if let Ok(Some((item, skipped))) = &taken {
                used.main(I::id(item), *skipped);
            }
            let mut cx = Cx {
                now_ns: now,
                loop_stats,
                clock: Clock::Live,
                tick,
                tick_now: false,
                rec: Some(&mut rec),
                port_errors: &mut driver.port_errors,
                latched,
                latch: latch.as_ref(),
                used: stamps.is_some().then_some(&mut used),
                sent: 0,
                readings: 0,
            };
            let handled = wake(&mut stage, &mut cx, taken);
            let (tick_now, sent) = (cx.tick_now, cx.sent);
            latched = cx.latched;
            if let (Some(p), true) = (&stamps, handled || used.took_side_input()) {
                let mut r = used.finish(tick_now);
                r.sent = sent;
                if p.publish(r).is_err() {
                    driver.port_errors += 1;
                }
            }
        }
        crate::alloc::end_steady();
        rec.finish(monotonic_ns());
        // Before the log closes: the stage's other threads hold recorders of it.
        let stopped = stage.on_stop(monotonic_ns());
        let latency = latency.close_counted()?;
        stopped?;
        Ok(stage.report(&driver.counts(latency)))
    }
}

/// Runs `stage` on its main `input` until shutdown, in the service of `ctx`, with its
/// progress reports on `ipc`; returns its exit report's fields.
pub fn run<S: Stage, I: Input<Item = S::In>>(
    ctx: &Context,
    ipc: &Ipc,
    spec: Spec,
    input: I,
    stage: S,
) -> Result<S::Report, Box<dyn std::error::Error>> {
    Runner::new(ctx, ipc)?.run(spec, input, stage)
}

/// One wake-up of `stage`: side inputs, the input if there is one, the tick if due. True if
/// it handled an input or a tick (a wake-up whose stamps are published).
fn wake<S: Stage>(
    stage: &mut S,
    cx: &mut Cx,
    input: Result<Option<(S::In, u32)>, PortError>,
) -> bool {
    stage.on_wake(cx);
    let mut handled = false;
    match input {
        Ok(Some((item, skipped))) => {
            handled = true;
            stage.on_input(cx, item, skipped)
        }
        Ok(None) => {}
        Err(_) => cx.port_error(),
    }
    if cx.tick.is_some() || cx.tick_now {
        handled = true;
        stage.on_tick(cx);
    }
    handled
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// Records what it saw: (now, input or tick).
    #[derive(Default)]
    struct Probe {
        seen: Vec<(u64, Option<u32>, bool)>,
    }

    impl Stage for Probe {
        type In = u32;
        type Report = (u64, u64, u64);
        fn on_input(&mut self, cx: &mut Cx, input: u32, skipped: u32) {
            self.seen
                .push((cx.now_ns() / MS, Some(input + 100 * skipped), false));
        }
        fn on_tick(&mut self, cx: &mut Cx) {
            self.seen.push((cx.now_ns() / MS, None, true));
        }
        fn report(&mut self, c: &DriverCounts) -> (u64, u64, u64) {
            (
                c.stage.loop_stats.iterations,
                c.deadline_misses,
                c.stage.loop_stats.overruns,
            )
        }
    }

    fn spec(wake: Wake, tick: Option<u64>) -> Spec {
        Spec {
            hops: &["a"],
            loop_hop: None,
            trigger: Trigger {
                wake,
                tick: tick.map(|p| Tick {
                    period_ns: p * MS,
                    phase_ns: 0,
                    spin_ns: 0,
                }),
            },
            latched_by_estop: false,
            stamps: false,
        }
    }

    #[test]
    fn an_event_stage_wakes_on_each_input_and_on_its_deadline() {
        let mut p = Probe::default();
        let r = replay(
            spec(
                Wake::Event {
                    deadline_ns: 100 * MS,
                },
                None,
            ),
            &mut p,
            vec![(10 * MS, 1), (20 * MS, 2), (250 * MS, 3)],
            0,
            300 * MS,
        );
        assert_eq!(
            p.seen,
            [
                (10, Some(1), false),
                (20, Some(2), false),
                (250, Some(3), false)
            ]
        );
        // Two deadline wake-ups without input: at 120 and 220 ms.
        assert_eq!(r, (5, 2, 0));
    }

    #[test]
    fn a_ticking_stage_wakes_on_input_and_on_the_tick_and_a_poller_drops_older_inputs() {
        let mut p = Probe::default();
        replay(
            spec(
                Wake::Event {
                    deadline_ns: u64::MAX,
                },
                Some(5),
            ),
            &mut p,
            vec![(7 * MS, 1)],
            0,
            11 * MS,
        );
        assert_eq!(
            p.seen,
            [(5, None, true), (7, Some(1), false), (10, None, true)]
        );
        let mut p = Probe::default();
        replay(
            spec(Wake::Poll { period_ns: 10 * MS }, None),
            &mut p,
            vec![(MS, 1), (2 * MS, 2), (3 * MS, 3)],
            0,
            15 * MS,
        );
        // Polled at 10 ms: the newest of three, two dropped; a poller ticks at each poll.
        assert_eq!(p.seen, [(10, Some(203), false), (10, None, true)]);
    }

    #[test]
    fn the_driver_stops_sleeping_a_spin_before_the_tick_and_only_before_the_tick() {
        let trigger = |deadline_ms: u64, spin_ms: u64| Trigger {
            wake: Wake::Event {
                deadline_ns: deadline_ms * MS,
            },
            tick: Some(Tick {
                period_ns: 10 * MS,
                phase_ns: 0,
                spin_ns: spin_ms * MS,
            }),
        };
        // The tick at 10 ms is next: wake at 8 ms and spin the rest.
        let d = Driver::new(trigger(u64::MAX, 2), 0);
        assert_eq!(d.next_deadline(0), 10 * MS);
        assert_eq!(d.sleep_until_ns(10 * MS), 8 * MS);
        // An event deadline before the tick is slept to, not spun.
        let d = Driver::new(trigger(3, 2), 0);
        assert_eq!(d.next_deadline(0), 3 * MS);
        assert_eq!(d.sleep_until_ns(3 * MS), 3 * MS);
        // No spin: sleep to the tick.
        let d = Driver::new(trigger(u64::MAX, 0), 0);
        assert_eq!(d.sleep_until_ns(10 * MS), 10 * MS);
    }

    #[test]
    fn recorded_side_inputs_yield_what_was_published_by_now() {
        let mut s = Recorded::new(vec![(10, 'a'), (20, 'b'), (30, 'c')]);
        assert_eq!(s.latest(5), Ok(None));
        assert_eq!(s.latest(25), Ok(Some('b')));
        assert_eq!(s.next(40), Ok(Some('c')));
        assert_eq!(s.next(40), Ok(None));
    }
}
