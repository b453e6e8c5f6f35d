//! A time budget for the frameless loop: the number of samples of the next iteration follows
//! from the GPU time the last one took, so that an iteration takes about `target_ms`.
//!
//! The controller steps the sample count on a log scale by half the log of target / measured
//! time, each step clamped to [1/2, 2] and rounded away from the count (so a count of 1 still
//! grows). For an iteration time a + b n (a fixed part, b per
//! sample) it moves toward n* = (T - a) / b monotonically, without overshoot: the step's factor
//! on the remaining log-error lies in (1/2, 1), 1 - b n / 2 (a + b n); slow where the fixed part
//! is most of the budget. Noise moves the count by half of it in log
//! terms. Plain data, no GPU: tested on a synthetic cost model.

/// The controller's state.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleBudget {
    /// The GPU time an iteration should take, ms.
    pub target_ms: f64,
    /// Samples of the next iteration.
    pub samples: u32,
    /// The fewest samples it gives.
    pub min_samples: u32,
    /// The most.
    pub max_samples: u32,
}

/// How much of the log-error one step corrects (1: all at once, which overshoots with a
/// fixed part and noise; 1/2 converges monotonically).
const GAIN: f64 = 0.5;

impl SampleBudget {
    /// Starts at `samples`, held within [min, max].
    pub fn new(target_ms: f64, samples: u32, min_samples: u32, max_samples: u32) -> SampleBudget {
        let min_samples = min_samples.max(1);
        let max_samples = max_samples.max(min_samples);
        SampleBudget { target_ms, samples: samples.clamp(min_samples, max_samples), min_samples, max_samples }
    }

    /// The samples of the next iteration, after one that took `measured_ms` with `self.samples`.
    /// A measurement that is not a positive number leaves the count as it is.
    pub fn next(&mut self, measured_ms: f64) -> u32 {
        if !(measured_ms.is_finite() && measured_ms > 0.0 && self.target_ms > 0.0) {
            return self.samples;
        }
        let factor = (self.target_ms / measured_ms).powf(GAIN).clamp(0.5, 2.0);
        // Rounded away from the count, so that a small count still moves (1 x 1.1 is 2, not 1).
        let scaled = self.samples as f64 * factor;
        let next = if factor > 1.0 { scaled.ceil() } else { scaled.floor() };
        self.samples = (next.max(self.min_samples as f64).min(self.max_samples as f64)) as u32;
        self.samples
    }
}

/// How many of a run's last iterations its verdict reads (the controller settles before).
pub const JUDGED_ITERATIONS: usize = 10;
/// How far from the budget, as a share of it, an iteration may lie and still count as on it
/// (a `Verdict` counts a median below the budget as held too: the count may be at its cap).
pub const TOLERANCE: f64 = 0.1;

/// Whether a run held its budget, read from its last iterations.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Verdict {
    /// The median GPU time of the judged iterations is at most `TOLERANCE` above the budget.
    pub held: bool,
    /// Iterations judged (the last ones).
    pub judged_iterations: usize,
    /// Their median GPU time.
    pub median_ms: f64,
    /// The median time of the stages that do not shrink with the samples: a budget below it
    /// cannot be held at this image size and with these stages, whatever the count.
    pub floor_ms: f64,
    /// Their median sample count.
    pub median_samples: f64,
}

impl Verdict {
    /// From per-iteration GPU times, the part of each that does not shrink with the samples,
    /// and the sample counts (equal lengths; the last `JUDGED_ITERATIONS` are read). None for
    /// an empty run or series of unequal lengths.
    pub fn of(target_ms: f64, iteration_ms: &[f64], fixed_ms: &[f64], samples: &[f64]) -> Option<Verdict> {
        let n = iteration_ms.len();
        if n == 0 || fixed_ms.len() != n || samples.len() != n {
            return None;
        }
        let judged = n.min(JUDGED_ITERATIONS);
        let median = |v: &[f64]| crate::measure::stats::Summary::of(&v[n - judged..]).median;
        let median_ms = median(iteration_ms);
        Some(Verdict { held: median_ms <= target_ms * (1.0 + TOLERANCE), judged_iterations: judged, median_ms, floor_ms: median(fixed_ms), median_samples: median(samples) })
    }

    /// What a user is told where the budget did not hold: why, and what would help.
    pub fn warning(&self, target_ms: f64, width: u32, height: u32) -> Option<String> {
        if self.held {
            return None;
        }
        let why = if self.floor_ms >= target_ms {
            format!(
                "{:.1} ms of it is in the stages that do not shrink with the samples (all but `sample`) at {width}x{height}: ask for a budget above that, a smaller image, or fewer effects",
                self.floor_ms
            )
        } else {
            format!("the stages that do not shrink with the samples take {:.1} ms, below the budget: more iterations let the count settle", self.floor_ms)
        };
        Some(format!(
            "the budget of {target_ms} ms was not held: the last {} iterations took a median {:.1} ms with a median {:.0} samples; {why}",
            self.judged_iterations, self.median_ms, self.median_samples
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The iteration time of a synthetic device: 2 ms fixed, 0.01 ms a sample, with a
    /// deterministic +-`noise` relative disturbance.
    fn cost(samples: u32, iteration: u32, noise: f64) -> f64 {
        let wobble = ((iteration as f64 * 2.399).sin()) * noise;
        (2.0 + 0.01 * samples as f64) * (1.0 + wobble)
    }

    #[test]
    fn it_holds_the_budget_within_ten_percent_after_ten_iterations() {
        // (settle: where the fixed 2 ms is most of the target, the measured time hardly moves
        // with the count and each step corrects only that share of the error; from 1 sample
        // to 50 at a 2.5 ms target takes about 30 steps.)
        for (start, target, settle) in [(100u32, 20.0f64, 10), (100_000, 20.0, 10), (5_000, 50.0, 10), (2_000, 5.0, 10), (1, 2.5, 30)] {
            let mut budget = SampleBudget::new(target, start, 1, 1_000_000);
            let mut times = Vec::new();
            for i in 0..60 {
                let t = cost(budget.samples, i, 0.0);
                times.push(t);
                budget.next(t);
            }
            for (i, t) in times.iter().enumerate().skip(settle) {
                assert!((t - target).abs() <= 0.1 * target, "start {start}, target {target}: iteration {i} took {t}");
            }
            // No oscillation: the error keeps its sign while it shrinks.
            let errors: Vec<f64> = times.iter().map(|t| t - target).collect();
            assert!(errors.windows(2).all(|w| w[1].abs() <= w[0].abs() + 1e-9 && (w[0] * w[1] >= 0.0 || w[1].abs() < 1e-6)), "start {start}: {errors:?}");
        }
    }

    #[test]
    fn noise_moves_it_little_and_limits_hold() {
        let mut budget = SampleBudget::new(20.0, 1_800, 1, 1_000_000);
        let mut counts = Vec::new();
        for i in 0..60 {
            budget.next(cost(budget.samples, i, 0.2));
            counts.push(budget.samples as f64);
        }
        // The ideal is 1800 samples; with +-20% noise the count stays within +-15% of it.
        assert!(counts[10..].iter().all(|&n| (n - 1800.0).abs() <= 0.15 * 1800.0), "{counts:?}");
        // A target below the fixed part drives it to the minimum, and no further.
        let mut tiny = SampleBudget::new(1.0, 1_000, 16, 100_000);
        for i in 0..30 {
            tiny.next(cost(tiny.samples, i, 0.0));
        }
        assert_eq!(tiny.samples, 16);
        // A bad measurement changes nothing.
        assert_eq!(tiny.next(f64::NAN), 16);
        assert_eq!(tiny.next(0.0), 16);
        let mut huge = SampleBudget::new(1e6, 10, 1, 500);
        for _ in 0..20 {
            huge.next(1.0);
        }
        assert_eq!(huge.samples, 500);
    }

    #[test]
    fn the_verdict_reads_the_last_iterations_and_names_the_floor() {
        // Settling at first (far above), then within the tolerance: held.
        let times: Vec<f64> = (0..30).map(|i| if i < 20 { 80.0 } else { 21.0 }).collect();
        let fixed = vec![5.0; 30];
        let samples = vec![1000.0; 30];
        let v = Verdict::of(20.0, &times, &fixed, &samples).expect("verdict");
        assert!(v.held && v.judged_iterations == 10 && v.median_ms == 21.0, "{v:?}");
        assert_eq!(v.warning(20.0, 64, 64), None);
        // Stages that cost more than the budget on their own: not held, and the floor named.
        let v = Verdict::of(20.0, &[60.0; 12], &[55.0; 12], &[16.0; 12]).expect("verdict");
        assert!(!v.held && v.floor_ms == 55.0 && v.median_samples == 16.0, "{v:?}");
        let warning = v.warning(20.0, 1024, 768).expect("a warning");
        assert!(warning.contains("55.0 ms") && warning.contains("1024x768"), "{warning}");
        // Just outside the tolerance, with a floor below the budget: not held, settling named.
        let v = Verdict::of(20.0, &[22.5; 5], &[4.0; 5], &[900.0; 5]).expect("verdict");
        assert!(!v.held && v.judged_iterations == 5);
        assert!(v.warning(20.0, 64, 64).expect("a warning").contains("settle"));
        // Nothing to judge, or series that do not line up.
        assert_eq!(Verdict::of(20.0, &[], &[], &[]), None);
        assert_eq!(Verdict::of(20.0, &[1.0, 2.0], &[1.0], &[1.0, 2.0]), None);
    }
}
