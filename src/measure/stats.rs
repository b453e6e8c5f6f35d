//! Summary statistics of repeated GPU timings: mean, sample standard deviation, min, max,
//! median.

/// Summary of one series of measurements.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Summary {
    /// The mean.
    pub mean: f64,
    /// The sample standard deviation (0 for fewer than two values).
    pub sigma: f64,
    /// The smallest value.
    pub min: f64,
    /// The largest value.
    pub max: f64,
    /// The middle value (the mean of the two middle ones for an even count).
    pub median: f64,
    /// How many values.
    pub runs: usize,
}

impl Summary {
    /// Welford's algorithm, so a long series of near-equal values loses no precision.
    pub fn of(values: &[f64]) -> Summary {
        let (mut mean, mut m2) = (0.0, 0.0);
        let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, &v) in values.iter().enumerate() {
            let delta = v - mean;
            mean += delta / (i + 1) as f64;
            m2 += delta * (v - mean);
            min = min.min(v);
            max = max.max(v);
        }
        let n = values.len();
        let sigma = if n > 1 { (m2 / (n - 1) as f64).sqrt() } else { 0.0 };
        if n == 0 {
            return Summary { mean: 0.0, sigma: 0.0, min: 0.0, max: 0.0, median: 0.0, runs: 0 };
        }
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let median = if n % 2 == 1 { sorted[n / 2] } else { (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0 };
        Summary { mean, sigma, min, max, median, runs: n }
    }
}

#[cfg(test)]
mod tests {
    use super::Summary;

    #[test]
    fn summary_of_a_known_series() {
        let s = Summary::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!((s.mean, s.min, s.max, s.median, s.runs), (5.0, 2.0, 9.0, 4.5, 8));
        assert_eq!(Summary::of(&[3.0, 1.0, 2.0]).median, 2.0);
        assert!((s.sigma - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn summary_is_stable_for_large_offsets() {
        let values: Vec<f64> = (0..1000).map(|i| 1e9 + if i % 2 == 0 { 1e-3 } else { -1e-3 }).collect();
        let s = Summary::of(&values);
        assert!((s.sigma - 1e-3).abs() / 1e-3 < 1e-3, "{}", s.sigma);
    }
}
