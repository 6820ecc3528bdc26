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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confidence_interval_of_known_values() {
        let (m, h) = mean_ci95(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(m, 3.0);
        // s = sqrt(2.5), t(4) = 2.776.
        assert!((h - 2.776 * (2.5f64 / 5.0).sqrt()).abs() < 1e-9);
        assert!(mean_ci95(&[1.0]).1.is_nan());
    }
}
