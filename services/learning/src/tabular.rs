//! The lookup table `Q(s, a, o)` (or `Q(s, a)` with one opponent action).

use serde::{Deserialize, Serialize};

use crate::value::{checked_table_len, Features, Layout, ShapeError, ValueFunction};

/// A dense table of `n_states * n_actions * n_opponent_actions` values.
///
/// Deserialising checks that the weight count matches the dimensions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TabularRepr")]
pub struct Tabular {
    n_states: usize,
    n_actions: usize,
    n_opponent_actions: usize,
    weights: Vec<f64>,
}

/// The unchecked serialised form of [`Tabular`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TabularRepr {
    n_states: usize,
    n_actions: usize,
    n_opponent_actions: usize,
    weights: Vec<f64>,
}

impl TryFrom<TabularRepr> for Tabular {
    type Error = ShapeError;

    fn try_from(r: TabularRepr) -> Result<Self, Self::Error> {
        let mut table = Tabular::new(r.n_states, r.n_actions, r.n_opponent_actions, 0.0)?;
        if r.weights.len() != table.weights.len() {
            return Err(ShapeError::WeightCount {
                found: r.weights.len(),
                expected: table.weights.len(),
            });
        }
        table.weights = r.weights;
        Ok(table)
    }
}

impl Tabular {
    /// A table with every entry set to `initial`.
    pub fn new(
        n_states: usize,
        n_actions: usize,
        n_opponent_actions: usize,
        initial: f64,
    ) -> Result<Tabular, ShapeError> {
        for (what, n) in [
            ("n_states", n_states),
            ("n_actions", n_actions),
            ("n_opponent_actions", n_opponent_actions),
        ] {
            if n == 0 {
                return Err(ShapeError::Empty { what });
            }
        }
        if !initial.is_finite() {
            return Err(ShapeError::InitialValue(initial));
        }
        let len = n_actions
            .checked_mul(n_opponent_actions)
            .ok_or(ShapeError::TooLarge {
                rows: n_states,
                row_len: usize::MAX,
                limit: crate::value::MAX_WEIGHTS,
            })
            .and_then(|row_len| checked_table_len(n_states, row_len))?;
        Ok(Tabular {
            n_states,
            n_actions,
            n_opponent_actions,
            weights: vec![initial; len],
        })
    }

    /// States (rows).
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// `Q(s, a, o)`.
    ///
    /// # Panics
    /// If an index is out of range.
    pub fn get(&self, s: usize, a: usize, o: usize) -> f64 {
        self.weights[self.checked_index(s, a, o)]
    }

    /// Sets `Q(s, a, o)`.
    ///
    /// # Panics
    /// If an index is out of range.
    pub fn set(&mut self, s: usize, a: usize, o: usize, value: f64) {
        let i = self.checked_index(s, a, o);
        self.weights[i] = value;
    }

    fn checked_index(&self, s: usize, a: usize, o: usize) -> usize {
        assert!(
            s < self.n_states && a < self.n_actions && o < self.n_opponent_actions,
            "Q({s}, {a}, {o}) is outside a table of {} x {} x {}",
            self.n_states,
            self.n_actions,
            self.n_opponent_actions
        );
        self.index(s, a, o)
    }
}

impl ValueFunction for Tabular {
    type Input = usize;

    fn n_rows(&self) -> usize {
        self.n_states
    }

    fn n_actions(&self) -> usize {
        self.n_actions
    }

    fn n_opponent_actions(&self) -> usize {
        self.n_opponent_actions
    }

    fn max_active_rows(&self) -> usize {
        1
    }

    /// # Panics
    /// If `state >= n_states`.
    fn features(&self, state: &usize, out: &mut Features) {
        assert!(
            *state < self.n_states,
            "state {state} is outside a table of {} states",
            self.n_states
        );
        out.clear();
        out.push(*state);
    }

    fn weights(&self) -> &[f64] {
        &self.weights
    }

    fn weights_mut(&mut self) -> &mut [f64] {
        &mut self.weights
    }

    fn layout(&self) -> Layout {
        Layout::Tabular
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_are_laid_out_state_then_action_then_opponent_action() {
        let mut t = Tabular::new(2, 3, 4, 0.5).unwrap();
        assert_eq!(t.weights().len(), 24);
        t.set(1, 2, 3, 7.0);
        assert_eq!(t.weights()[23], 7.0);
        assert_eq!(t.value(&1, 2, 3), 7.0);
        assert_eq!(t.get(0, 0, 0), 0.5);
    }

    #[test]
    fn empty_dimensions_and_bad_initial_values_are_refused() {
        assert_eq!(
            Tabular::new(0, 1, 1, 0.0),
            Err(ShapeError::Empty { what: "n_states" })
        );
        assert!(matches!(
            Tabular::new(1, 1, 1, f64::NAN),
            Err(ShapeError::InitialValue(_))
        ));
        assert!(matches!(
            Tabular::new(usize::MAX, 2, 2, 0.0),
            Err(ShapeError::TooLarge { .. })
        ));
    }

    #[test]
    fn serde_round_trips_and_checks_the_weight_count() {
        let mut t = Tabular::new(2, 2, 1, 0.0).unwrap();
        t.set(1, 1, 0, -0.25);
        let text = serde_json::to_string(&t).unwrap();
        let back: Tabular = serde_json::from_str(&text).unwrap();
        assert_eq!(back, t);
        let bad = r#"{"n_states":2,"n_actions":2,"n_opponent_actions":1,"weights":[0.0]}"#;
        assert!(serde_json::from_str::<Tabular>(bad).is_err());
    }
}
