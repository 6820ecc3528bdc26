//! Per-seed samples of one (team, opponent) series and their statistics: a seed's
//! per-round mean or least-squares slope is one sample, means over seeds with 95 % intervals.

use charts::line as plot;

use crate::headless::RoundResult;
use crate::stats::mean_ci95;

/// Per-seed samples of one (team, opponent) series.
#[derive(Debug, Clone, Default)]
pub(super) struct Series2 {
    /// seeds × rounds.
    pub(super) rounds: Vec<Vec<RoundResult>>,
}

impl Series2 {
    pub(super) fn per_seed(&self, f: impl Fn(&[RoundResult]) -> f64) -> Vec<f64> {
        self.rounds.iter().map(|r| f(r)).collect()
    }
    pub(super) fn mean_of(&self, g: impl Fn(&RoundResult) -> f64 + Copy) -> Vec<f64> {
        self.per_seed(|r| r.iter().map(g).sum::<f64>() / r.len().max(1) as f64)
    }
    pub(super) fn slope_of(&self, g: impl Fn(&RoundResult) -> f64 + Copy) -> Vec<f64> {
        self.per_seed(|r| {
            let pts: Vec<(f64, f64)> = r
                .iter()
                .enumerate()
                .map(|(i, x)| ((i + 1) as f64, g(x)))
                .collect();
            plot::linear_fit(&pts).map_or(f64::NAN, |(m, _)| m)
        })
        .into_iter()
        .filter(|v| v.is_finite())
        .collect()
    }
    pub(super) fn window_mean(
        &self,
        from: usize,
        to: usize,
        g: impl Fn(&RoundResult) -> f64 + Copy,
    ) -> Vec<f64> {
        self.per_seed(|r| {
            let w = &r[from.min(r.len())..to.min(r.len())];
            w.iter().map(g).sum::<f64>() / w.len().max(1) as f64
        })
    }
    /// Per round: mean over seeds and its CI half-width.
    pub(super) fn curve(&self, g: impl Fn(&RoundResult) -> f64 + Copy) -> Vec<(f64, f64, f64)> {
        let n = self.rounds.iter().map(|r| r.len()).min().unwrap_or(0);
        (0..n)
            .map(|i| {
                let v: Vec<f64> = self.rounds.iter().map(|r| g(&r[i])).collect();
                let (m, h) = mean_ci95(&v);
                ((i + 1) as f64, m, h)
            })
            .collect()
    }
}

pub(super) fn gf(r: &RoundResult) -> f64 {
    r.goals_for as f64
}
pub(super) fn ga(r: &RoundResult) -> f64 {
    r.goals_against as f64
}
pub(super) fn gd(r: &RoundResult) -> f64 {
    r.goals_for as f64 - r.goals_against as f64
}

pub(super) fn ci(values: &[f64]) -> String {
    let (m, h) = mean_ci95(values);
    if h.is_finite() {
        format!("{m:+.2} ± {h:.2}")
    } else {
        format!("{m:+.2}")
    }
}

pub(super) fn ci_plain(values: &[f64]) -> String {
    let (m, h) = mean_ci95(values);
    if h.is_finite() {
        format!("{m:.2} ± {h:.2}")
    } else {
        format!("{m:.2}")
    }
}

/// Whether the 95 % interval of `values` lies above 0, below 0, or contains it.
pub(super) fn sign_of(values: &[f64]) -> i32 {
    let (m, h) = mean_ci95(values);
    if !h.is_finite() {
        return 0;
    }
    if m - h > 0.0 {
        1
    } else if m + h < 0.0 {
        -1
    } else {
        0
    }
}
