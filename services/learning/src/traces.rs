//! Replacing eligibility traces kept as a bounded list of the recently visited weights.
//!
//! "For all s, a, o" in the paper's loop touches only entries whose trace is non-zero, and
//! with decay `gamma * lambda < 1` those are the few entries visited in the last steps. The
//! list holds at most `capacity` entries, preallocated, so no update ever allocates:
//! * an entry whose trace falls below `cutoff` is dropped (its trace becomes 0);
//! * when the list is full, a newly visited entry replaces the least recently visited one,
//!   which — all traces decaying at the same rate — has the smallest trace.
//!
//! Both only ever drop the smallest traces; with the defaults (`cutoff` 1e-4, capacity 1024)
//! the difference from an unbounded trace table is below `alpha * |delta| * 1e-4` per step.

use crate::learner::AlphaSchedule;
use crate::observed::Visits;

/// Bounded list of `(weight index, trace)` pairs.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Traces {
    entries: Vec<(usize, f64)>,
    capacity: usize,
    cutoff: f64,
}

impl Traces {
    /// An empty list that will hold up to `capacity` entries (`capacity >= 1`).
    pub(crate) fn new(capacity: usize, cutoff: f64) -> Traces {
        Traces {
            entries: Vec::with_capacity(capacity),
            capacity,
            cutoff,
        }
    }

    /// Replacing trace: sets the trace of `index` to 1, whatever it was.
    ///
    /// The list is kept in order of last visit, oldest first: every trace is
    /// `(gamma * lambda)^(steps since its last visit)`, so the first entry is also the
    /// smallest, and it is the one a full list drops.
    pub(crate) fn replace(&mut self, index: usize) {
        if let Some(k) = self.entries.iter().position(|(i, _)| *i == index) {
            self.entries.remove(k);
        } else if self.entries.len() == self.capacity {
            self.entries.remove(0);
        }
        self.entries.push((index, 1.0));
    }

    /// For every traced weight `i`: `w[i] += step(i) * e`, then `e *= decay`; drops traces
    /// that fall below the cutoff. `step(i)` is `α δ`, with the weight's own α under
    /// [`AlphaSchedule::Visits`].
    pub(crate) fn apply(&mut self, weights: &mut [f64], decay: f64, step: impl Fn(usize) -> f64) {
        let cutoff = self.cutoff;
        self.entries.retain_mut(|(i, e)| {
            weights[*i] += step(*i) * *e;
            *e *= decay;
            *e >= cutoff
        });
    }

    /// [`Traces::apply`] of a TD error `delta` at the learning rate `alpha` under `schedule`:
    /// one step for every weight, or each weight's own from its `visits`.
    pub(crate) fn apply_delta(
        &mut self,
        weights: &mut [f64],
        decay: f64,
        delta: f64,
        (alpha, schedule): (f64, AlphaSchedule),
        visits: &Visits,
    ) {
        match schedule {
            AlphaSchedule::Global => {
                let step = alpha * delta;
                self.apply(weights, decay, |_| step);
            }
            AlphaSchedule::Visits => {
                self.apply(weights, decay, |i| {
                    schedule.rate(alpha, visits.count(i)) * delta
                });
            }
        }
    }

    /// Sets every trace to 0.
    pub(crate) fn clear(&mut self) {
        self.entries.clear();
    }

    /// The trace of weight `index` (0 if not traced).
    pub(crate) fn get(&self, index: usize) -> f64 {
        self.entries
            .iter()
            .find(|(i, _)| *i == index)
            .map_or(0.0, |&(_, e)| e)
    }

    /// Weights with a non-zero trace.
    pub(crate) fn len(&self) -> usize {
        self.entries.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replacing_sets_to_one_instead_of_adding() {
        let mut t = Traces::new(8, 1e-4);
        let mut w = [0.0; 4];
        t.replace(2);
        t.apply(&mut w, 0.5, |_| 1.0);
        assert_eq!(t.get(2), 0.5);
        t.replace(2);
        assert_eq!(t.get(2), 1.0, "an accumulating trace would be 1.5");
        assert_eq!(t.len(), 1);
    }

    #[test]
    fn apply_adds_step_times_trace_then_decays() {
        let mut t = Traces::new(8, 1e-4);
        let mut w = [0.0; 3];
        t.replace(0);
        t.apply(&mut w, 0.5, |_| 2.0); // w0 += 2 * 1
        t.replace(1);
        t.apply(&mut w, 0.5, |_| 1.0); // w0 += 1 * 0.5, w1 += 1 * 1
        assert_eq!(w, [2.5, 1.0, 0.0]);
        assert_eq!(t.get(0), 0.25);
        assert_eq!(t.get(1), 0.5);
    }

    #[test]
    fn traces_below_the_cutoff_are_dropped() {
        let mut t = Traces::new(8, 0.1);
        let mut w = [0.0; 1];
        t.replace(0);
        for _ in 0..3 {
            t.apply(&mut w, 0.5, |_| 0.0); // 0.5, 0.25, 0.125
        }
        assert_eq!(t.len(), 1);
        t.apply(&mut w, 0.5, |_| 0.0); // 0.0625 < 0.1
        assert_eq!(t.len(), 0);
        assert_eq!(t.get(0), 0.0);
    }

    #[test]
    fn a_full_list_evicts_the_oldest_entry_without_growing() {
        let mut t = Traces::new(2, 1e-9);
        let allocated = t.entries.capacity();
        let mut w = [0.0; 3];
        t.replace(0);
        t.apply(&mut w, 0.5, |_| 0.0);
        t.replace(1);
        t.apply(&mut w, 0.5, |_| 0.0);
        t.replace(2);
        assert_eq!(t.len(), 2);
        assert_eq!(t.get(0), 0.0, "the oldest, smallest trace goes");
        assert_eq!(t.get(1), 0.5);
        assert_eq!(t.get(2), 1.0);
        assert_eq!(t.entries.capacity(), allocated);
    }

    #[test]
    fn a_revisited_entry_becomes_the_newest() {
        // No decay at all: only the order of visits decides what a full list drops.
        let mut t = Traces::new(2, 1e-9);
        let mut w = [0.0; 3];
        t.replace(0);
        t.replace(1);
        t.replace(0);
        t.apply(&mut w, 1.0, |_| 0.0);
        t.replace(2);
        assert_eq!(t.get(1), 0.0, "1 is now the least recently visited");
        assert_eq!(t.get(0), 1.0);
        assert_eq!(t.get(2), 1.0);
    }
}
