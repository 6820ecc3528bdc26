//! Which opponent actions the `min` of max-min (and minimax-Q's linear program) runs over,
//! and the visit counts that decide it.
//!
//! # The problem
//!
//! Zero-Sum Q(λ) values a state by `max_a min_o Q(s, a, o)`, minimax-Q by the matrix game
//! `Q(s, ·, ·)`. Both treat every opponent action as one the opponent may choose. Until
//! `(s, ·, o)` has been visited, `Q(s, ·, o)` is only the initial value (0 here), which
//! says nothing about the game; yet with a table of many more entries than experience, the
//! `min` nearly always meets such an entry. When the learnt values are above the initial
//! value (a team that mostly wins), every action's worst case is then the initial value,
//! all actions tie, and the greedy choice is a coin toss; and the 0 is carried back through
//! every target `r + γ max_a' min_o' Q(s', a', o')`, so even well-visited states learn the
//! value of an opponent reply that was never seen.
//!
//! # The remedy: [`MinOver::Observed`]
//!
//! The `min` runs only over the opponent actions **observed in that state**: `o` counts
//! once some update started in `s` with the opponent playing `o` (with any own action).
//! When none has been observed (a state never visited), it runs over all of them, as
//! before, which there changes nothing since all entries hold the initial value.
//! minimax-Q solves its linear program over the same columns.
//!
//! Why this and not another remedy:
//! * The opponent's "action" of a game like the paper's is not chosen from a fixed menu:
//!   it is what is seen of the opponent (the cell its attacker stands in), and which cells
//!   are possible depends on the state (a ball in a corner has no opponent beyond the
//!   wall). The max-min is meant over the opponent's *feasible* replies in `s`; the set
//!   observed in `s` is the empirical estimate of that set, and it grows towards it with
//!   experience. An action never seen in `s` is not evidence of a bad reply, so it should
//!   not decide the worst case.
//! * It keeps the rule pessimistic about everything the opponent has been seen to do, so
//!   where experience is complete it is exactly the paper's max-min (and Littman's
//!   minimax-Q); the plain rule is the limit of it.
//! * Optimistic initial values would also break the ties, but they put a made-up number
//!   (how optimistic?) into every target, and the zero-sum rule's `min` then drives towards
//!   whichever entry is still optimistic: a bias of the same kind, with a free parameter.
//! * A tile coder's generalisation shares learning between nearby states, not between
//!   opponent actions: an opponent action never seen near `s` is still the initial value.
//!   So it does not remove the problem, though it shrinks it; this rule applies to a tile
//!   coder as well, with "observed in `s`" meaning observed in one of the tiles `s`
//!   activates.
//!
//! What it does not fix: an own action never tried in `s` against an observed opponent
//! action still has that entry at the initial value. That is the ordinary cold start of
//! every Q table, which exploration removes; it is not specific to the `min`.
//!
//! The plain rule, [`MinOver::All`], is each learner's default, as published (Fig. 5 of
//! Hwang et al., Littman 1994).
//!
//! # Visit counts
//!
//! [`Visits`] counts, for every weight `(row, a, o)`, the updates that trained it directly
//! (the entry whose trace an update sets to 1): the observed sets come from it, and so does
//! the [`Coverage`](crate::Coverage) report. It is preallocated at the size of the weight
//! table, and counting never allocates. A policy file of a [`MinOver::Observed`] learner
//! stores it, so a deployed policy takes the same `min` as in training.

use serde::{Deserialize, Serialize};

use crate::value::Features;

/// Which opponent actions the `min` over `o` (and minimax-Q's linear program) runs over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MinOver {
    /// Every opponent action (the published rules).
    #[default]
    All,
    /// The opponent actions observed in the state, or all of them where none has been
    /// (see the module docs).
    Observed,
}

impl MinOver {
    /// Both, in order.
    pub const ALL: [MinOver; 2] = [MinOver::All, MinOver::Observed];

    /// The name on the command line, in reports and policy files (`all`, `observed`).
    pub fn name(self) -> &'static str {
        match self {
            MinOver::All => "all",
            MinOver::Observed => "observed",
        }
    }
}

impl std::fmt::Display for MinOver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not a [`MinOver::name`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown opponent set `{0}`: expected all or observed")]
pub struct UnknownMinOver(pub String);

impl std::str::FromStr for MinOver {
    type Err = UnknownMinOver;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        MinOver::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownMinOver(s.to_string()))
    }
}

/// Per-weight counts of direct updates, laid out like the weights
/// (`(row * n_actions + a) * n_opponent_actions + o`).
#[derive(Debug, Clone, PartialEq)]
pub struct Visits {
    counts: Vec<u32>,
    n_actions: usize,
    n_opponent_actions: usize,
}

impl Visits {
    /// All zero, for a weight table of `n_rows` rows.
    pub fn new(n_rows: usize, n_actions: usize, n_opponent_actions: usize) -> Visits {
        Visits {
            counts: vec![0; n_rows * n_actions * n_opponent_actions],
            n_actions,
            n_opponent_actions,
        }
    }

    /// The counts, in weight order.
    pub fn counts(&self) -> &[u32] {
        &self.counts
    }

    /// Counts one direct update of weight `index` (saturating).
    pub(crate) fn record(&mut self, index: usize) {
        let c = &mut self.counts[index];
        *c = c.saturating_add(1);
    }

    /// Replaces the counts by `counts` (which must have the same length: policy loading
    /// checks it), or zeroes them.
    pub(crate) fn load(&mut self, counts: Option<&[u32]>) {
        match counts {
            Some(c) => self.counts.copy_from_slice(c),
            None => self.counts.fill(0),
        }
    }

    /// Whether opponent action `o` was observed in one of the rows of `f`.
    pub(crate) fn observed(&self, f: &Features, o: usize) -> bool {
        let (n_a, n_o) = (self.n_actions, self.n_opponent_actions);
        f.rows().iter().any(|&row| {
            let base = row * n_a * n_o + o;
            (0..n_a).any(|a| self.counts[base + a * n_o] > 0)
        })
    }

    /// Whether the `min` at `f` is restricted: `min_over` is [`MinOver::Observed`] and
    /// some opponent action was observed there.
    pub(crate) fn restricts(&self, min_over: MinOver, f: &Features) -> bool {
        min_over == MinOver::Observed && (0..self.n_opponent_actions).any(|o| self.observed(f, o))
    }

    /// Whether `o` takes part in the `min` at `f` (`restricted` from
    /// [`Visits::restricts`]).
    pub(crate) fn counts_in_min(&self, restricted: bool, f: &Features, o: usize) -> bool {
        !restricted || self.observed(f, o)
    }
}
