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
//! An entry never visited is not evidence, so it never decides a worst case. The `min` of
//! own action `a` in `s` runs only over the opponent actions **observed in `s` against
//! `a`**: `o` counts once an update started in `s` with the learner playing `a` and the
//! opponent `o`. An action never tried in `s` keeps the plain `min` over all opponent
//! actions, which there is the initial value (an untried action is valued as in any Q
//! table); so does every action of a state never visited.
//!
//! minimax-Q cannot drop entries from the rows of its matrix game one by one, so it takes
//! the same rule as an imputation: the game's columns are the opponent actions observed in
//! `s` (against any action), and an entry of an action that was never tried against that
//! column counts as that action's worst observed value. A pure strategy `a` is then worth
//! exactly Zero-Sum Q(λ)'s worst case of `a`, and only entries that experience reached set
//! the mixed one.
//!
//! Why this and not another remedy:
//! * The opponent's "action" of a game like the paper's is not chosen from a fixed menu:
//!   it is what is seen of the opponent (the cell its attacker stands in), and which cells
//!   occur depends on the state (a ball in a corner has no opponent beyond the wall). The
//!   max-min is meant over the replies the opponent can make; the replies observed are the
//!   empirical estimate of that set, and it grows towards it with experience.
//! * Dropping a missing entry is the same as imputing it with the worst value observed for
//!   that action: the most pessimistic value the data support, so the zero-sum rule stays
//!   pessimistic about everything the opponent was seen to do, and where experience is
//!   complete it is exactly the paper's max-min (and Littman's minimax-Q).
//! * Restricting only the opponent actions to those observed in the state, against any
//!   own action, was tried first and measured (README, Learning): it leaves the entries
//!   `(s, a, o)` of an `o` seen with another action at the initial value, and those still
//!   decided about half of the helpers' greedy choices by a tie.
//! * Optimistic initial values would also break the ties, but they put a made-up number
//!   (how optimistic?) into every target, and the `min` then drives towards whichever entry
//!   is still optimistic: a bias of the same kind, with a free parameter.
//! * A tile coder's generalisation shares learning between nearby states, not between
//!   opponent actions or own actions: an entry never seen near `s` is still the initial
//!   value. It shrinks the problem but does not remove it; this rule applies to a tile
//!   coder as well (below).
//!
//! Its bias, stated: an action tried against few replies has its worst case taken over few
//! samples, so it can look better than a well-tried one. While learning, ε-greedy
//! exploration then tries it again until its replies are seen, which corrects it; a frozen
//! policy keeps whatever bias its table has.
//!
//! **With a tile coder** an input activates one tile per tiling, and what was seen is
//! shared between inputs as values are: `(a, o)` counts as observed at `x` when the visit
//! counts of its active tiles add up to at least one visit's worth (their sum is at least
//! the number of tilings, as after one update at `x` itself). For a table (one row) this is
//! "visited at least once".
//!
//! The plain rule, [`MinOver::All`], is each learner's default, as published (Fig. 5 of
//! Hwang et al., Littman 1994).
//!
//! # Visit counts
//!
//! [`Visits`] counts, for every weight `(row, a, o)`, the updates that trained it directly
//! (the entry whose trace an update sets to 1): the observed sets come from it, and so do
//! the [`Coverage`](crate::Coverage) report and the weights' own α under
//! [`AlphaSchedule::Visits`](crate::AlphaSchedule::Visits). It is preallocated at the size
//! of the weight table, and counting never allocates. A policy file of a
//! [`MinOver::Observed`] learner stores it, so a deployed policy takes the same `min` as in
//! training.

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

    /// The direct updates of weight `index`.
    pub(crate) fn count(&self, index: usize) -> u32 {
        self.counts[index]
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

    /// Whether `(a, o)` was observed at `f`: its rows' counts add up to one visit's worth.
    pub(crate) fn observed(&self, f: &Features, a: usize, o: usize) -> bool {
        let (n_a, n_o) = (self.n_actions, self.n_opponent_actions);
        let sum: u64 = f
            .rows()
            .iter()
            .map(|&row| u64::from(self.counts[(row * n_a + a) * n_o + o]))
            .sum();
        sum >= f.len() as u64
    }

    /// Whether `o` was observed at `f` against any action (summed over actions and rows).
    pub(crate) fn observed_any(&self, f: &Features, o: usize) -> bool {
        let (n_a, n_o) = (self.n_actions, self.n_opponent_actions);
        let sum: u64 = f
            .rows()
            .iter()
            .flat_map(|&row| (0..n_a).map(move |a| (row * n_a + a) * n_o + o))
            .map(|i| u64::from(self.counts[i]))
            .sum();
        sum >= f.len() as u64
    }
}
