//! Reference of the `allocate` stage, in f32 and in the kernel's order of operations.

use crate::shaders::interface::{ALLOCATE_GROUP, ALLOCATION_FLOOR_PERCENT};

fn weight(score: f32) -> f32 {
    if score > 0.0 {
        score.min(1e30)
    } else {
        0.0
    }
}

/// The first run of each leaf for `runs` runs over leaves with `scores` and rounding `phase`,
/// and `runs` after the last: what `allocate.comp` writes. The kernel may round a product
/// differently (its division is not correctly rounded), so a start may differ by one where
/// a share lies on a run's boundary; the last is `runs` exactly.
pub fn allocate(scores: &[f32], runs: u32, phase: f32) -> Vec<u32> {
    let n = scores.len() as u32;
    let group = ALLOCATE_GROUP;
    let chunk = n.div_ceil(group);
    let bounds = |t: u32| ((t * chunk).min(n), ((t * chunk).min(n) + chunk).min(n));
    let partial: Vec<f32> = (0..group).map(|t| {
        let (first, last) = bounds(t);
        let mut sum = 0.0f32;
        for leaf in first..last {
            sum += weight(scores[leaf as usize]);
        }
        sum
    }).collect();
    let total: f32 = partial.iter().fold(0.0f32, |a, &b| a + b);
    let floor_share = ALLOCATION_FLOOR_PERCENT as f32 / 100.0;
    let even = if total > 0.0 { floor_share / n as f32 } else { 1.0 / n as f32 };
    let scale = if total > 0.0 { (1.0 - floor_share) / total } else { 0.0 };
    let mut starts = vec![0u32; n as usize + 1];
    let mut before = 0.0f32;
    for t in 0..group {
        let (first, last) = bounds(t);
        let mut cumulative = before;
        for leaf in first..last {
            let share = leaf as f32 * even + cumulative * scale;
            let start = runs as f32 * share + phase;
            starts[leaf as usize] = (start as u32).min(runs);
            cumulative += weight(scores[leaf as usize]);
        }
        before += partial[t as usize];
    }
    starts[n as usize] = runs;
    starts
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The starts rise, end at `runs`, give every leaf its floor share at least (rounded
    /// down), and the rest in proportion to the scores, within one run.
    #[test]
    fn runs_follow_the_scores_above_an_even_floor() {
        let scores: Vec<f32> = (0..1000).map(|i| if i % 10 == 0 { 9.0 } else if i % 3 == 0 { f32::NAN } else { 1.0 }).collect();
        for (runs, phase) in [(10_000, 0.0), (10_000, 0.7), (3_000, 0.3), (700, 0.9)] {
            let starts = allocate(&scores, runs, phase);
            assert_eq!((starts[0], starts[1000]), (0, runs));
            let counts: Vec<u32> = starts.windows(2).map(|w| w[1] - w[0]).collect();
            let total: f64 = scores.iter().map(|&s| weight(s) as f64).sum();
            for (leaf, &count) in counts.iter().enumerate() {
                let expected = runs as f64 * (0.25 / 1000.0 + 0.75 * weight(scores[leaf]) as f64 / total);
                assert!((count as f64 - expected).abs() < 1.01, "runs {runs} leaf {leaf}: {count} runs for a share of {expected:.3}");
            }
        }
        // No score at all: an even share; one leaf only: every run.
        let even = allocate(&[0.0; 8], 80, 0.5);
        assert!(even.windows(2).all(|w| w[1] - w[0] == 10), "{even:?}");
        assert_eq!(allocate(&[3.0], 17, 0.2), vec![0, 17]);
    }
}
