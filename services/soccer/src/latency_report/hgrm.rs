//! The `.hgrm` files: a histogram's percentile distribution in the text format of
//! HdrHistogram's `outputPercentileDistribution`.

use std::fmt::Write as _;

use hdrhistogram::Histogram;
use runtime::latency;

use super::TICKS_PER_HALF_DISTANCE;

/// One row of a percentile distribution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PercentileRow {
    /// The highest value equivalent to the bucket reached, in the histogram's unit.
    pub value: u64,
    /// The percentile tick, 0 ..= 100.
    pub percentile: f64,
    /// Values up to and including the bucket.
    pub total_count: u64,
}

/// The next percentile tick after `to` (HdrHistogram's `PercentileIterator`): the distance
/// to 100 % is halved again and again, and each half is cut into `ticks_per_half_distance`
/// equal steps.
pub(super) fn next_tick(to: f64, ticks_per_half_distance: u32) -> f64 {
    let halvings = ((100.0 / (100.0 - to)).ln() / 2f64.ln()) as u32;
    let ticks = f64::from(ticks_per_half_distance) * 2f64.powi(halvings.saturating_add(1) as i32);
    to + 100.0 / ticks
}

/// The rows of `h`'s percentile distribution, computed as the reference implementation
/// (Java `PercentileIterator`) does, in percent units: a row whenever the cumulative
/// percentage reaches the next tick, several per bucket if the bucket spans several ticks;
/// the last bucket gives one row at its tick and one at 100 %. (`Histogram::iter_quantiles`
/// steps in quantile units, whose rounding moves some rows to the next bucket.)
pub fn percentile_rows(h: &Histogram<u64>, ticks_per_half_distance: u32) -> Vec<PercentileRow> {
    let total = h.len();
    let mut rows = Vec::new();
    if total == 0 {
        return rows;
    }
    let ticks = ticks_per_half_distance.max(1);
    let mut to = 0.0_f64;
    let mut cum: u64 = 0;
    for v in h.iter_recorded() {
        cum = cum.saturating_add(v.count_at_value());
        let value = v.value_iterated_to();
        let last = cum >= total;
        while 100.0 * cum as f64 / total as f64 >= to {
            rows.push(PercentileRow {
                value,
                percentile: to,
                total_count: cum,
            });
            if last {
                break;
            }
            let next = next_tick(to, ticks);
            to = if next > to { next } else { 100.0 };
        }
        if last {
            rows.push(PercentileRow {
                value,
                percentile: 100.0,
                total_count: cum,
            });
            break;
        }
    }
    rows
}

/// The percentile distribution of `h` in the text format of HdrHistogram's
/// `outputPercentileDistribution`: values divided by `value_scaling` (1000 turns ns into
/// µs), [`TICKS_PER_HALF_DISTANCE`] ticks per half distance, and the mean, max and bucket
/// footer.
pub fn percentile_distribution(h: &Histogram<u64>, value_scaling: f64) -> String {
    let digits = usize::from(h.sigfig());
    let mut s = String::new();
    let _ = write!(
        s,
        "{:>12} {:>14} {:>10} {:>14}\n\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    );
    for row in percentile_rows(h, TICKS_PER_HALF_DISTANCE) {
        let value = row.value as f64 / value_scaling;
        let q = row.percentile / 100.0;
        let total = row.total_count;
        if row.percentile != 100.0 {
            let _ = writeln!(
                s,
                "{value:12.digits$} {q:2.12} {total:10} {:14.2}",
                1.0 / (1.0 - q)
            );
        } else {
            let _ = writeln!(s, "{value:12.digits$} {q:2.12} {total:10}");
        }
    }
    let _ = writeln!(
        s,
        "#[Mean    = {:12.digits$}, StdDeviation   = {:12.digits$}]",
        h.mean() / value_scaling,
        h.stdev() / value_scaling
    );
    let _ = writeln!(
        s,
        "#[Max     = {:12.digits$}, Total count    = {:12}]",
        h.max() as f64 / value_scaling,
        h.len()
    );
    let _ = writeln!(
        s,
        "#[Buckets = {:12}, SubBuckets     = {:12}]",
        h.buckets(),
        latency::sub_bucket_count(h.sigfig())
    );
    s
}
