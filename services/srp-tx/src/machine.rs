//! The connection state machine of a transmitter, after the paper's Fig. 13 (making and
//! maintaining the connection between the control centre and a robot).
//!
//! [`step`] is a pure function of `(machine, event)`: the caller performs the returned
//! [`Action`] (open the link, start a session, close, wait) and feeds back what happened
//! as the next [`Event`]. Nothing here does I/O or reads a clock, so a test can walk every
//! transition.
//!
//! | state | event | next state | action |
//! |---|---|---|---|
//! | Disconnected | Start | Connecting | Connect |
//! | Connecting | Connected | Connected | BeginSession (back-off reset) |
//! | Connecting | ConnectFailed | Backoff | Wait(back-off) |
//! | Connected | WriteFailed, Stalled | Lost | CloseAndWait(back-off) |
//! | Backoff, Lost | BackoffElapsed | Connecting | Connect |
//! | Connected | Shutdown | Disconnected | CloseGracefully |
//! | Connecting | Shutdown | Disconnected | Close |
//! | Backoff, Lost | Shutdown | Disconnected | None |
//! | any other pair | | unchanged | None |
//!
//! Every wait is an exponential back-off with jitter: nominally 20 ms, doubling per failed
//! attempt, capped at 500 ms, and shortened by a random 0–25 % drawn from a deterministic
//! xorshift generator ([`prng::XorShift64`]) seeded by the caller (so transmitters started together do not retry
//! in lock-step). A successful connection resets the back-off.

use core::time::Duration;

use prng::XorShift64;
use shared_types::LinkState;

/// First back-off delay (nominal).
pub const BACKOFF_INITIAL: Duration = Duration::from_millis(20);
/// Longest back-off delay.
pub const BACKOFF_MAX: Duration = Duration::from_millis(500);

/// Why opening or writing the link failed, as far as the state machine cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FailKind {
    /// Nobody accepts connections at the endpoint.
    Refused,
    /// The endpoint does not exist.
    NotFound,
    /// The peer closed or reset the link.
    Reset,
    /// A write made no progress within the stall timeout.
    Stalled,
    /// Any other I/O error.
    Other,
}

/// What happened, as the caller reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Event {
    /// Begin connecting (start-up, or again after a shutdown).
    Start,
    /// The link opened.
    Connected,
    /// Opening the link failed.
    ConnectFailed(FailKind),
    /// A write on the open link failed.
    WriteFailed(FailKind),
    /// A write on the open link stalled past the stall timeout.
    Stalled,
    /// The wait ordered by the last [`Action::Wait`] or [`Action::CloseAndWait`] is over.
    BackoffElapsed,
    /// Stop for good (until the next [`Event::Start`]).
    Shutdown,
}

/// What the caller must do now.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Action {
    /// Nothing (the event does not apply in this state).
    None,
    /// Open the link, then report [`Event::Connected`] or [`Event::ConnectFailed`].
    Connect,
    /// The link is up: pick a new random session id, restart the sequence numbers, and
    /// stream commands.
    BeginSession,
    /// Wait this long, then report [`Event::BackoffElapsed`].
    Wait(Duration),
    /// Close the broken link, wait this long, then report [`Event::BackoffElapsed`].
    CloseAndWait(Duration),
    /// Send one stop frame with the closing flag (best effort), then close the link.
    CloseGracefully,
    /// Close the link without a goodbye.
    Close,
}

/// Exponential back-off with deterministic jitter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    /// Waits since the last successful connection.
    attempt: u32,
    /// The jitter's generator.
    rng: XorShift64,
}

impl Backoff {
    /// A back-off whose jitter comes from `seed` (any value; 0 is replaced by a constant).
    pub const fn new(seed: u64) -> Backoff {
        Backoff {
            attempt: 0,
            rng: XorShift64::new(seed),
        }
    }

    /// Waits ordered since the last successful connection.
    pub fn attempt(&self) -> u32 {
        self.attempt
    }

    /// The nominal delay of wait number `attempt` (0-based): 20 ms · 2^attempt, at most
    /// 500 ms.
    pub fn nominal(attempt: u32) -> Duration {
        let ms = BACKOFF_INITIAL.as_millis() as u64;
        let max = BACKOFF_MAX.as_millis() as u64;
        Duration::from_millis(ms.checked_shl(attempt.min(16)).unwrap_or(max).min(max))
    }

    /// The next delay: the nominal one, shortened by a random 0–25 %.
    fn next_delay(&mut self) -> Duration {
        let nominal_us = Self::nominal(self.attempt).as_micros() as u64;
        let jitter_us = self.rng.next_u64() % (nominal_us / 4 + 1);
        self.attempt = self.attempt.saturating_add(1);
        Duration::from_micros(nominal_us - jitter_us)
    }

    fn reset(&mut self) {
        self.attempt = 0;
    }
}

/// The link state plus the back-off that goes with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Machine {
    state: LinkState,
    backoff: Backoff,
}

impl Machine {
    /// A disconnected machine whose back-off jitter is seeded with `seed`.
    pub const fn new(seed: u64) -> Machine {
        Machine {
            state: LinkState::Disconnected,
            backoff: Backoff::new(seed),
        }
    }

    /// The current state.
    pub fn state(&self) -> LinkState {
        self.state
    }

    /// The back-off.
    pub fn backoff(&self) -> &Backoff {
        &self.backoff
    }

    /// [`step`] in place: moves to the next state and returns the action.
    pub fn handle(&mut self, event: Event) -> Action {
        let (next, action) = step(*self, event);
        *self = next;
        action
    }
}

/// The transition function: the next machine and what to do, for every (state, event).
pub fn step(machine: Machine, event: Event) -> (Machine, Action) {
    use Event as E;
    use LinkState as S;
    let mut m = machine;
    let action = match (m.state, event) {
        (S::Disconnected, E::Start) => {
            m.backoff.reset();
            m.state = S::Connecting;
            Action::Connect
        }
        (S::Connecting, E::Connected) => {
            m.backoff.reset();
            m.state = S::Connected;
            Action::BeginSession
        }
        (S::Connecting, E::ConnectFailed(_)) => {
            m.state = S::Backoff;
            Action::Wait(m.backoff.next_delay())
        }
        (S::Connected, E::WriteFailed(_) | E::Stalled) => {
            m.state = S::Lost;
            Action::CloseAndWait(m.backoff.next_delay())
        }
        (S::Backoff | S::Lost, E::BackoffElapsed) => {
            m.state = S::Connecting;
            Action::Connect
        }
        (S::Connected, E::Shutdown) => {
            m.state = S::Disconnected;
            Action::CloseGracefully
        }
        (S::Connecting, E::Shutdown) => {
            m.state = S::Disconnected;
            Action::Close
        }
        (S::Backoff | S::Lost, E::Shutdown) => {
            // The link is already closed; only the wait is abandoned.
            m.state = S::Disconnected;
            Action::None
        }
        // Everything else does not apply in the state it arrives in (a late timer, a
        // duplicate report): ignore it.
        (_, _) => Action::None,
    };
    (m, action)
}

#[cfg(test)]
mod tests {
    use super::*;
    use LinkState as S;

    const STATES: [LinkState; 5] = [
        S::Disconnected,
        S::Connecting,
        S::Connected,
        S::Lost,
        S::Backoff,
    ];

    const EVENTS: [Event; 10] = [
        Event::Start,
        Event::Connected,
        Event::ConnectFailed(FailKind::Refused),
        Event::ConnectFailed(FailKind::NotFound),
        Event::ConnectFailed(FailKind::Other),
        Event::WriteFailed(FailKind::Reset),
        Event::WriteFailed(FailKind::Other),
        Event::Stalled,
        Event::BackoffElapsed,
        Event::Shutdown,
    ];

    /// The action without its delay, so a table can name it.
    #[derive(Debug, PartialEq, Eq)]
    enum A {
        None,
        Connect,
        BeginSession,
        Wait,
        CloseAndWait,
        CloseGracefully,
        Close,
    }

    fn shape(a: Action) -> A {
        match a {
            Action::None => A::None,
            Action::Connect => A::Connect,
            Action::BeginSession => A::BeginSession,
            Action::Wait(_) => A::Wait,
            Action::CloseAndWait(_) => A::CloseAndWait,
            Action::CloseGracefully => A::CloseGracefully,
            Action::Close => A::Close,
        }
    }

    fn expected(state: LinkState, event: Event) -> (LinkState, A) {
        match (state, event) {
            (S::Disconnected, Event::Start) => (S::Connecting, A::Connect),
            (S::Connecting, Event::Connected) => (S::Connected, A::BeginSession),
            (S::Connecting, Event::ConnectFailed(_)) => (S::Backoff, A::Wait),
            (S::Connecting, Event::Shutdown) => (S::Disconnected, A::Close),
            (S::Connected, Event::WriteFailed(_)) => (S::Lost, A::CloseAndWait),
            (S::Connected, Event::Stalled) => (S::Lost, A::CloseAndWait),
            (S::Connected, Event::Shutdown) => (S::Disconnected, A::CloseGracefully),
            (S::Lost, Event::BackoffElapsed) => (S::Connecting, A::Connect),
            (S::Lost, Event::Shutdown) => (S::Disconnected, A::None),
            (S::Backoff, Event::BackoffElapsed) => (S::Connecting, A::Connect),
            (S::Backoff, Event::Shutdown) => (S::Disconnected, A::None),
            (s, _) => (s, A::None),
        }
    }

    #[test]
    fn every_state_event_pair_has_the_documented_transition() {
        for state in STATES {
            for event in EVENTS {
                let m = Machine {
                    state,
                    backoff: Backoff::new(7),
                };
                let (next, action) = step(m, event);
                assert_eq!(
                    (next.state(), shape(action)),
                    expected(state, event),
                    "{state:?} + {event:?}"
                );
                if shape(action) == A::None && next.state() == state {
                    assert_eq!(next, m, "{state:?} + {event:?} must change nothing");
                }
            }
        }
    }

    fn delay(a: Action) -> Duration {
        match a {
            Action::Wait(d) | Action::CloseAndWait(d) => d,
            other => panic!("not a wait: {other:?}"),
        }
    }

    #[test]
    fn a_session_from_start_to_shutdown() {
        let mut m = Machine::new(1);
        assert_eq!(m.handle(Event::Start), Action::Connect);
        assert_eq!(m.handle(Event::Connected), Action::BeginSession);
        assert_eq!(m.state(), S::Connected);
        let d = delay(m.handle(Event::WriteFailed(FailKind::Reset)));
        assert_eq!(m.state(), S::Lost);
        assert!(d <= BACKOFF_INITIAL && d >= BACKOFF_INITIAL * 3 / 4);
        assert_eq!(m.handle(Event::BackoffElapsed), Action::Connect);
        assert_eq!(m.handle(Event::Connected), Action::BeginSession);
        assert_eq!(m.handle(Event::Shutdown), Action::CloseGracefully);
        assert_eq!(m.state(), S::Disconnected);
    }

    #[test]
    fn backoff_doubles_from_20_ms_caps_at_500_ms_with_jitter() {
        let mut m = Machine::new(42);
        m.handle(Event::Start);
        let mut delays = Vec::new();
        for _ in 0..12 {
            delays.push(delay(m.handle(Event::ConnectFailed(FailKind::Refused))));
            assert_eq!(m.state(), S::Backoff);
            assert_eq!(m.handle(Event::BackoffElapsed), Action::Connect);
        }
        let nominal_ms = [20, 40, 80, 160, 320, 500, 500, 500, 500, 500, 500, 500];
        for (d, ms) in delays.iter().zip(nominal_ms) {
            let nominal = Duration::from_millis(ms);
            assert!(
                *d <= nominal && *d >= nominal * 3 / 4,
                "{d:?} vs {nominal:?}"
            );
        }
        // The jitter is not constant.
        assert!(delays[5..].windows(2).any(|w| w[0] != w[1]), "{delays:?}");
    }

    #[test]
    fn successful_connection_resets_the_backoff() {
        let mut m = Machine::new(3);
        m.handle(Event::Start);
        for _ in 0..5 {
            m.handle(Event::ConnectFailed(FailKind::NotFound));
            m.handle(Event::BackoffElapsed);
        }
        assert_eq!(m.backoff().attempt(), 5);
        m.handle(Event::Connected);
        assert_eq!(m.backoff().attempt(), 0);
        let d = delay(m.handle(Event::Stalled));
        assert!(d <= BACKOFF_INITIAL);
    }

    #[test]
    fn jitter_is_deterministic_per_seed() {
        let run = |seed| {
            let mut m = Machine::new(seed);
            m.handle(Event::Start);
            let mut out = [Duration::ZERO; 8];
            for d in out.iter_mut() {
                *d = delay(m.handle(Event::ConnectFailed(FailKind::Refused)));
                m.handle(Event::BackoffElapsed);
            }
            out
        };
        assert_eq!(run(9), run(9));
        assert_ne!(run(9), run(10));
        // Seed 0 is usable too.
        assert!(run(0).iter().all(|d| *d > Duration::ZERO));
    }

    #[test]
    fn nominal_saturates() {
        assert_eq!(Backoff::nominal(0), BACKOFF_INITIAL);
        assert_eq!(Backoff::nominal(40), BACKOFF_MAX);
        assert_eq!(Backoff::nominal(u32::MAX), BACKOFF_MAX);
    }
}
