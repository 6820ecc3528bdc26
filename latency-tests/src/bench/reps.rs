//! Repetitions: the order a run measures in, and what an entry reports of its repetitions.
//!
//! On a shared 2-core VM a ratio of two transports measured minutes apart moves by ±30 %:
//! the other work on the machine comes and goes. So a run measures every transport once per
//! repetition, round-robin and counterbalanced ([`schedule`]: for each repetition, for each
//! payload size, every transport, in order in even repetitions and in reverse in odd ones,
//! A B B A A B …), and an entry reports, for each percentile, the median over its
//! repetitions ([`summarise`]). Two transports compared in one run then saw the same
//! machine, neither always runs first (right after the setup of a new pair of processes,
//! say), and one slow repetition moves neither median.

use super::report::Stats;
use super::Transport;

/// One measurement of a run: repetition `rep` (from 0) of `transport` at `payload` bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// The repetition, from 0.
    pub rep: usize,
    /// The transport.
    pub transport: Transport,
    /// Message size in bytes.
    pub payload: usize,
}

/// The interleaved order of a run: for each of `reps` repetitions, for each payload size in
/// `payloads`, every transport of `transports`, in order in even repetitions and reversed
/// in odd ones. So no transport is measured twice before every other one has been measured
/// once more, and each takes every place in the order alike.
pub fn schedule(reps: usize, payloads: &[usize], transports: &[Transport]) -> Vec<Step> {
    let mut steps = Vec::with_capacity(reps * payloads.len() * transports.len());
    for rep in 0..reps {
        for &payload in payloads {
            let mut order: Vec<Transport> = transports.to_vec();
            if rep % 2 == 1 {
                order.reverse();
            }
            for transport in order {
                steps.push(Step {
                    rep,
                    transport,
                    payload,
                });
            }
        }
    }
    steps
}

/// One repetition of an entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rep {
    /// The repetition, from 0.
    pub rep: usize,
    /// Where in the run it was measured: its index in the run's order of measurements.
    pub position: usize,
    /// Its percentiles.
    pub stats: Stats,
    /// Messages lost (UDP), not in the percentiles.
    pub lost: u64,
}

/// The median of `values`: the middle one of an odd count, the mean of the two middle ones
/// (rounded down) of an even count; 0 for none.
pub fn median(values: &[u64]) -> u64 {
    let mut sorted = values.to_vec();
    sorted.sort_unstable();
    let n = sorted.len();
    match n {
        0 => 0,
        _ if n % 2 == 1 => sorted[n / 2],
        _ => {
            let (a, b) = (sorted[n / 2 - 1], sorted[n / 2]);
            a + (b - a) / 2
        }
    }
}

/// The median of `values` as [`median`] takes it, for ratios; `None` for none.
pub fn median_f64(values: &[f64]) -> Option<f64> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(sorted[n / 2]),
        _ => Some((sorted[n / 2 - 1] + sorted[n / 2]) / 2.0),
    }
}

/// What an entry reports of its repetitions: p50, p99 and p99.9 are the medians of the
/// repetitions' own; min and max are over every sample; mean and count are over every
/// sample (the mean weighted by each repetition's count).
pub fn summarise(reps: &[Rep]) -> Stats {
    let of = |f: fn(&Stats) -> u64| median(&reps.iter().map(|r| f(&r.stats)).collect::<Vec<_>>());
    let count: u64 = reps.iter().map(|r| r.stats.count).sum();
    let weighted: f64 = reps
        .iter()
        .map(|r| r.stats.mean_ns * r.stats.count as f64)
        .sum();
    Stats {
        p50_ns: of(|s| s.p50_ns),
        p99_ns: of(|s| s.p99_ns),
        p999_ns: of(|s| s.p999_ns),
        max_ns: reps.iter().map(|r| r.stats.max_ns).max().unwrap_or(0),
        min_ns: reps.iter().map(|r| r.stats.min_ns).min().unwrap_or(0),
        mean_ns: if count > 0 {
            weighted / count as f64
        } else {
            0.0
        },
        count,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rep(rep: usize, p50_ns: u64, p99_ns: u64, count: u64) -> Rep {
        Rep {
            rep,
            position: rep,
            stats: Stats {
                p50_ns,
                p99_ns,
                p999_ns: p99_ns * 2,
                max_ns: p99_ns * 3,
                min_ns: p50_ns / 2,
                mean_ns: p50_ns as f64,
                count,
            },
            lost: 0,
        }
    }

    // Guards the interleaving: with the repetition loop innermost in `schedule` (A A A B B B)
    // this fails, and so does `bench_smoke`'s check of the report's order; so does it
    // without the reversal of odd repetitions (A B A B).
    #[test]
    fn the_schedule_measures_every_transport_once_per_repetition_counterbalanced() {
        let t = [Transport::IoxEvent, Transport::OwnHop];
        let steps = schedule(3, &[64, 128], &t);
        assert_eq!(steps.len(), 3 * 2 * 2);
        let names: Vec<(usize, &str, usize)> = steps
            .iter()
            .map(|s| (s.rep, s.transport.id(), s.payload))
            .collect();
        assert_eq!(
            names[..4],
            [
                (0, "iceoryx2-event", 64),
                (0, "own-hop", 64),
                (0, "iceoryx2-event", 128),
                (0, "own-hop", 128),
            ]
        );
        // Each repetition measures every transport at each size once, the odd ones in
        // reverse: A B, B A, A B.
        let r = [t[1], t[0]];
        for payload in [64, 128] {
            let seq: Vec<Transport> = steps
                .iter()
                .filter(|s| s.payload == payload)
                .map(|s| s.transport)
                .collect();
            assert_eq!(seq, [t, r, t].concat(), "{payload} B");
        }
    }

    #[test]
    fn the_median_is_the_middle_value_or_the_mean_of_the_two_middle_ones() {
        assert_eq!(median(&[]), 0);
        assert_eq!(median(&[7]), 7);
        assert_eq!(median(&[30, 10, 20]), 20);
        assert_eq!(median(&[40, 10, 30, 20]), 25);
        assert_eq!(median(&[5, 1, 1, 9, 100]), 5);
        assert_eq!(median_f64(&[]), None);
        assert_eq!(median_f64(&[1.2, 0.9, 1.0]), Some(1.0));
        assert_eq!(median_f64(&[1.0, 2.0]), Some(1.5));
    }

    // Guards the aggregation: with `p50_ns: reps[0].stats.p50_ns` (the first repetition)
    // in `summarise` this fails (90_000, not 60_000), and so does taking their mean (65_800).
    #[test]
    fn an_entry_reports_the_median_of_its_repetitions_not_the_first_or_the_mean() {
        let reps = [
            rep(0, 90_000, 900_000, 100),
            rep(1, 60_000, 100_000, 100),
            rep(2, 58_000, 120_000, 100),
            rep(3, 61_000, 110_000, 100),
            rep(4, 60_000, 5_000_000, 100),
        ];
        let s = summarise(&reps);
        assert_eq!(s.p50_ns, 60_000);
        assert_eq!(s.p99_ns, 120_000);
        assert_eq!(s.p999_ns, 240_000);
        assert_eq!(s.max_ns, 15_000_000);
        assert_eq!(s.min_ns, 29_000);
        assert_eq!(s.count, 500);
        assert!((s.mean_ns - 65_800.0).abs() < 1e-6, "{}", s.mean_ns);
    }

    #[test]
    fn the_mean_is_weighted_by_each_repetitions_count() {
        let s = summarise(&[rep(0, 100, 100, 1), rep(1, 400, 400, 3)]);
        assert_eq!(s.count, 4);
        assert!((s.mean_ns - 325.0).abs() < 1e-9, "{}", s.mean_ns);
        assert_eq!(summarise(&[]).count, 0);
    }
}
