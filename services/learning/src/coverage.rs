//! How much of a value function experience has reached: [`Coverage`], computed from a
//! learner's [`Visits`](crate::Visits) and weights (at report time; it allocates).

use serde::{Deserialize, Serialize};

use crate::observed::Visits;
use crate::value::ValueFunction;

/// Mean, extremes and percentiles of a list of counts (nearest-rank percentiles; all 0 for
/// an empty list).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Distribution {
    /// Mean.
    pub mean: f64,
    /// Smallest.
    pub min: u64,
    /// 10th percentile.
    pub p10: u64,
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// Largest.
    pub max: u64,
}

impl Distribution {
    /// Of `values` (sorted here).
    pub fn of(mut values: Vec<u64>) -> Distribution {
        if values.is_empty() {
            return Distribution {
                mean: 0.0,
                min: 0,
                p10: 0,
                p50: 0,
                p90: 0,
                p99: 0,
                max: 0,
            };
        }
        values.sort_unstable();
        let n = values.len();
        // Nearest rank: the smallest value with at least p % of the values at or below it.
        let rank = |p: usize| values[(p * n).div_ceil(100).clamp(1, n) - 1];
        Distribution {
            mean: values.iter().sum::<u64>() as f64 / n as f64,
            min: values[0],
            p10: rank(10),
            p50: rank(50),
            p90: rank(90),
            p99: rank(99),
            max: values[n - 1],
        }
    }
}

/// What part of a value function experience has reached.
///
/// A *row* is a state of a table or a tile of a tile coder; an *entry* is one weight
/// `(row, a, o)`. A *visit* of a row is an update that started in it (an update of a tile
/// coder visits one tile per tiling); an entry is *visited* when an update trained it
/// directly (the step's own `(s, a, o)`), and *changed* when its weight is no longer the
/// initial value (eligibility traces also change entries that were not visited).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Coverage {
    /// Rows (states or tiles).
    pub rows: usize,
    /// Rows visited at least once.
    pub rows_visited: usize,
    /// `rows_visited / rows`.
    pub rows_visited_fraction: f64,
    /// Entries (`rows * actions * opponent actions`).
    pub entries: usize,
    /// Entries trained directly at least once.
    pub entries_visited: usize,
    /// `entries_visited / entries`.
    pub entries_visited_fraction: f64,
    /// Entries whose weight differs from the initial value.
    pub entries_changed: usize,
    /// `entries_changed / entries`.
    pub entries_changed_fraction: f64,
    /// `(row, o)` pairs: `rows * opponent actions`.
    pub row_opponent_pairs: usize,
    /// Pairs in which the opponent action was observed at least once.
    pub row_opponent_pairs_observed: usize,
    /// `row_opponent_pairs_observed / row_opponent_pairs`.
    pub row_opponent_pairs_observed_fraction: f64,
    /// Visits of each visited row.
    pub visits_per_visited_row: Distribution,
    /// Opponent actions observed in each visited row.
    pub opponent_actions_per_visited_row: Distribution,
}

impl Coverage {
    /// Of `values`, whose weights all started at `initial`, after the updates `visits`
    /// counted.
    ///
    /// # Panics
    /// If `visits` is not laid out like `values`.
    pub fn of<V: ValueFunction + ?Sized>(values: &V, visits: &Visits, initial: f64) -> Coverage {
        let (n_a, n_o) = (values.n_actions(), values.n_opponent_actions());
        let counts = visits.counts();
        assert_eq!(
            counts.len(),
            values.weights().len(),
            "visits of another table"
        );
        let rows = values.n_rows();
        let mut per_row = Vec::new();
        let mut observed_per_row = Vec::new();
        let mut pairs_observed = 0;
        for row in counts.chunks(n_a * n_o) {
            let visits: u64 = row.iter().map(|&c| u64::from(c)).sum();
            let observed = (0..n_o)
                .filter(|&o| (0..n_a).any(|a| row[a * n_o + o] > 0))
                .count();
            pairs_observed += observed;
            if visits > 0 {
                per_row.push(visits);
                observed_per_row.push(observed as u64);
            }
        }
        let entries = counts.len();
        let entries_visited = counts.iter().filter(|&&c| c > 0).count();
        let entries_changed = values.weights().iter().filter(|&&w| w != initial).count();
        let frac = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        Coverage {
            rows,
            rows_visited: per_row.len(),
            rows_visited_fraction: frac(per_row.len(), rows),
            entries,
            entries_visited,
            entries_visited_fraction: frac(entries_visited, entries),
            entries_changed,
            entries_changed_fraction: frac(entries_changed, entries),
            row_opponent_pairs: rows * n_o,
            row_opponent_pairs_observed: pairs_observed,
            row_opponent_pairs_observed_fraction: frac(pairs_observed, rows * n_o),
            visits_per_visited_row: Distribution::of(per_row),
            opponent_actions_per_visited_row: Distribution::of(observed_per_row),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let d = Distribution::of((1..=10).collect());
        assert_eq!(
            (d.min, d.p10, d.p50, d.p90, d.p99, d.max),
            (1, 1, 5, 9, 10, 10)
        );
        assert_eq!(d.mean, 5.5);
        let one = Distribution::of(vec![7]);
        assert_eq!((one.p10, one.p99, one.mean), (7, 7, 7.0));
        assert_eq!(Distribution::of(Vec::new()).max, 0);
    }
}
