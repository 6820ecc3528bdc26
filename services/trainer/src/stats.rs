//! The statistics of the experiments' reports: Student's t and 95 % confidence intervals of
//! a mean. (The least-squares line is [`charts::line::linear_fit`], which the charts'
//! regression series draw.)

/// Two-sided 97.5 % quantile of Student's t with `df` degrees of freedom (df ≥ 1; above 30
/// the normal's 1.96 is used).
pub fn t_975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::NAN,
        1..=30 => T[df - 1],
        _ => 1.96,
    }
}

/// Mean and the half-width of its 95 % confidence interval (Student's t; NaN half-width
/// with fewer than two values).
pub fn mean_ci95(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, f64::NAN);
    }
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
    (mean, t_975(n - 1) * (var / n as f64).sqrt())
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, nine terms: about 15 digits).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection.
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let sum = C[1..]
        .iter()
        .enumerate()
        .fold(C[0], |a, (i, c)| a + c / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The regularised incomplete beta function I_x(a, b), by its continued fraction (Lentz's
/// method), using the symmetry I_x(a, b) = 1 − I_{1−x}(b, a) where it converges faster.
fn incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    if x > (a + 1.0) / (a + b + 2.0) {
        return 1.0 - incomplete_beta(1.0 - x, b, a);
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp() / a;
    let tiny = 1e-300;
    let (mut c, mut d) = (1.0, 1.0 - (a + b) * x / (a + 1.0));
    d = 1.0 / if d.abs() < tiny { tiny } else { d };
    let mut f = d;
    for m in 1..300 {
        let m = m as f64;
        for num in [
            m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m)),
            -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0)),
        ] {
            d = 1.0 + num * d;
            d = 1.0 / if d.abs() < tiny { tiny } else { d };
            c = 1.0 + num / c;
            if c.abs() < tiny {
                c = tiny;
            }
            f *= c * d;
        }
        if (c * d - 1.0).abs() < 1e-15 {
            break;
        }
    }
    front * f
}

/// Two-sided p-value of Student's t statistic `t` with `df` degrees of freedom.
pub fn t_two_sided_p(t: f64, df: usize) -> f64 {
    if df == 0 || !t.is_finite() {
        return if t.is_infinite() { 0.0 } else { f64::NAN };
    }
    let v = df as f64;
    incomplete_beta(v / (v + t * t), v / 2.0, 0.5)
}

/// The t value whose two-sided p-value is `p` (0 < p < 1), with `df` degrees of freedom:
/// the (1 − p/2) quantile, found by bisection.
pub fn t_quantile_two_sided(p: f64, df: usize) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1e4f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if t_two_sided_p(mid, df) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A paired comparison: the mean of the differences, its interval at confidence
/// 1 − `alpha` (Student's t), and the two-sided p-value of "the mean difference is 0".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Paired {
    /// Mean difference.
    pub mean: f64,
    /// Interval at confidence 1 − alpha.
    pub low: f64,
    /// Its upper end.
    pub high: f64,
    /// Two-sided p-value of the paired t-test.
    pub p: f64,
}

/// Paired t-test of `diffs` (one difference per seed) with an interval at 1 − `alpha`.
/// All-equal differences give p = 0 (or 1 when they are all 0) and a zero-width interval.
pub fn paired(diffs: &[f64], alpha: f64) -> Paired {
    let n = diffs.len();
    let mean = diffs.iter().sum::<f64>() / n.max(1) as f64;
    if n < 2 {
        return Paired {
            mean,
            low: f64::NAN,
            high: f64::NAN,
            p: f64::NAN,
        };
    }
    let var = diffs.iter().map(|d| (d - mean) * (d - mean)).sum::<f64>() / (n - 1) as f64;
    let se = (var / n as f64).sqrt();
    if se == 0.0 {
        return Paired {
            mean,
            low: mean,
            high: mean,
            p: if mean == 0.0 { 1.0 } else { 0.0 },
        };
    }
    let half = t_quantile_two_sided(alpha, n - 1) * se;
    Paired {
        mean,
        low: mean - half,
        high: mean + half,
        p: t_two_sided_p(mean / se, n - 1),
    }
}

/// Holm's step-down adjustment of a family of p-values (same order as given): the k-th
/// smallest is multiplied by (m − k + 1), made monotone, capped at 1. It controls the
/// family-wise error rate at any level, like Bonferroni, and rejects at least as much.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut adjusted = vec![0.0; m];
    let mut running = 0.0f64;
    for (k, &i) in order.iter().enumerate() {
        running = running.max(((m - k) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_distribution_matches_tables() {
        // Two-sided 5 % points of the table above, and 1 % points from a textbook table.
        for (df, t) in [(1, 12.706), (4, 2.776), (9, 2.262), (29, 2.045)] {
            assert!((t_two_sided_p(t, df) - 0.05).abs() < 2e-4, "df {df}");
            assert!((t_quantile_two_sided(0.05, df) - t).abs() < 2e-3, "df {df}");
        }
        for (df, t) in [(9, 3.250), (5, 4.032)] {
            assert!((t_quantile_two_sided(0.01, df) - t).abs() < 2e-3, "df {df}");
        }
        assert!((t_two_sided_p(0.0, 7) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn holm_adjusts_step_down() {
        // m = 4: sorted 0.01, 0.02, 0.03, 0.5 → 0.04, 0.06, 0.06 (monotone), 0.5.
        let a = holm(&[0.03, 0.01, 0.5, 0.02]);
        let want = [0.06, 0.04, 0.5, 0.06];
        for (x, w) in a.iter().zip(want) {
            assert!((x - w).abs() < 1e-12, "{a:?}");
        }
    }

    #[test]
    fn a_paired_difference_with_known_statistics() {
        // Mean 1, sd 1, n = 10: t = 3.162, df 9, p = 0.0115; 95 % half-width 2.262 / √10.
        let d = [0.0, 2.0, 0.0, 2.0, 0.0, 2.0, 0.0, 2.0, 1.0, 1.0];
        let sd = (d.iter().map(|x: &f64| (x - 1.0).powi(2)).sum::<f64>() / 9.0).sqrt();
        let r = paired(&d, 0.05);
        assert!((r.mean - 1.0).abs() < 1e-12);
        let half = 2.262 * sd / 10f64.sqrt();
        assert!((r.high - r.mean - half).abs() < 2e-3, "{r:?}");
        let t = 1.0 / (sd / 10f64.sqrt());
        assert!((r.p - t_two_sided_p(t, 9)).abs() < 1e-12);
        assert!(r.p > 0.001 && r.p < 0.05, "{r:?}");
    }

    #[test]
    fn confidence_interval_of_known_values() {
        let (m, h) = mean_ci95(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(m, 3.0);
        // s = sqrt(2.5), t(4) = 2.776.
        assert!((h - 2.776 * (2.5f64 / 5.0).sqrt()).abs() < 1e-9);
        assert!(mean_ci95(&[1.0]).1.is_nan());
    }
}
