//! Linear least squares and how well a fit predicts what it was not fitted on: the cost
//! model of `bench --only subgroups` (the sampling kernel's time against its warp
//! iterations, lane slots, lines and rays). Solved by Householder QR on columns scaled to
//! unit norm, so that counts of a million and a constant term of one sit in one system
//! without the squared condition number of the normal equations.

/// A linear model `y = Σ coefficient_k x_k` fitted to rows of features.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearFit {
    /// One per feature, in the rows' order.
    pub coefficients: Vec<f64>,
    /// The coefficient of determination on the rows it was fitted to.
    pub r2: f64,
}

impl LinearFit {
    /// The least-squares fit of `y` on the rows `x` (every row as long as the first); `None`
    /// when there are fewer rows than features or the features are linearly dependent.
    pub fn of(x: &[Vec<f64>], y: &[f64]) -> Option<LinearFit> {
        let coefficients = least_squares(x, y)?;
        LinearFit::with(coefficients, x, y)
    }

    /// The fit of `y` on `x` that minimises the squared relative errors, Σ((p - y) / y)²
    /// (every `y` positive): a model meant to predict each run within a share of its time,
    /// not to favour the longest runs. `None` as for `of`, or where a `y` is not positive.
    pub fn relative(x: &[Vec<f64>], y: &[f64]) -> Option<LinearFit> {
        if y.iter().any(|&v| !(v > 0.0)) || x.len() != y.len() {
            return None;
        }
        let scaled: Vec<Vec<f64>> = x.iter().zip(y).map(|(row, v)| row.iter().map(|e| e / v).collect()).collect();
        let coefficients = least_squares(&scaled, &vec![1.0; y.len()])?;
        LinearFit::with(coefficients, x, y)
    }

    fn with(coefficients: Vec<f64>, x: &[Vec<f64>], y: &[f64]) -> Option<LinearFit> {
        let fit = LinearFit { coefficients, r2: 0.0 };
        let predicted: Vec<f64> = x.iter().map(|row| fit.predict(row)).collect();
        Some(LinearFit { r2: r_squared(y, &predicted), ..fit })
    }

    /// The model's value at `row`.
    pub fn predict(&self, row: &[f64]) -> f64 {
        self.coefficients.iter().zip(row).map(|(c, x)| c * x).sum()
    }
}

/// How a model predicts rows left out of its fit: each group of rows predicted by the fit to
/// all the others.
#[derive(Clone, Debug, PartialEq)]
pub struct HeldOut {
    /// Each row's prediction from the fit without its group (none where that fit is not
    /// determined: the other groups alone cannot tell its terms apart).
    pub predictions: Vec<Option<f64>>,
    /// 1 - (the held-out squared errors' sum) / (the total sum of squares) over the rows
    /// predicted: the predictive R².
    pub r2: f64,
    /// The largest |prediction - y| / y.
    pub max_relative_error: f64,
    /// The row of the largest relative error.
    pub worst: usize,
}

/// Leaves out each group in turn (`group[i]`: row i's; one group a row is leave-one-out) and
/// predicts it from `fit` (`LinearFit::of` or `LinearFit::relative`) of the rest; a group
/// whose fit without it is not determined is not predicted. `None` when no group is, or a `y`
/// is not positive (a relative error needs one).
pub fn held_out(x: &[Vec<f64>], y: &[f64], group: &[usize], fit: fn(&[Vec<f64>], &[f64]) -> Option<LinearFit>) -> Option<HeldOut> {
    if x.len() != y.len() || group.len() != y.len() || y.iter().any(|&v| !(v > 0.0)) {
        return None;
    }
    let mut predictions = vec![None; y.len()];
    let mut groups: Vec<usize> = group.to_vec();
    groups.sort_unstable();
    groups.dedup();
    for g in groups {
        let kept: Vec<usize> = (0..y.len()).filter(|&i| group[i] != g).collect();
        let Some(without) = fit(&kept.iter().map(|&i| x[i].clone()).collect::<Vec<_>>(), &kept.iter().map(|&i| y[i]).collect::<Vec<_>>()) else { continue };
        for i in (0..y.len()).filter(|&i| group[i] == g) {
            predictions[i] = Some(without.predict(&x[i]));
        }
    }
    let predicted: Vec<usize> = (0..y.len()).filter(|&i| predictions[i].is_some()).collect();
    let relative = |i: usize| predictions[i].map_or(0.0, |p| (p - y[i]).abs() / y[i]);
    let worst = predicted.iter().copied().max_by(|&a, &b| relative(a).total_cmp(&relative(b)))?;
    let (ys, ps): (Vec<f64>, Vec<f64>) = predicted.iter().map(|&i| (y[i], predictions[i].unwrap_or(0.0))).unzip();
    Some(HeldOut { r2: r_squared(&ys, &ps), max_relative_error: relative(worst), worst, predictions })
}

/// 1 - Σ(y - p)² / Σ(y - ȳ)²; 0 when every y is the same (nothing to explain) and the
/// predictions miss, 1 when they do not.
pub fn r_squared(y: &[f64], predicted: &[f64]) -> f64 {
    let mean = y.iter().sum::<f64>() / y.len().max(1) as f64;
    let total: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
    let residual: f64 = y.iter().zip(predicted).map(|(v, p)| (v - p).powi(2)).sum();
    if total > 0.0 {
        1.0 - residual / total
    } else if residual == 0.0 {
        1.0
    } else {
        0.0
    }
}

/// The x minimising |X x - y|₂ by Householder QR of X with its columns scaled to unit norm.
fn least_squares(x: &[Vec<f64>], y: &[f64]) -> Option<Vec<f64>> {
    let (m, n) = (x.len(), x.first()?.len());
    if m < n || n == 0 || y.len() != m || x.iter().any(|row| row.len() != n) {
        return None;
    }
    let scale: Vec<f64> = (0..n).map(|k| x.iter().map(|row| row[k] * row[k]).sum::<f64>().sqrt()).collect();
    if scale.iter().any(|&s| !(s > 0.0) || !s.is_finite()) {
        return None;
    }
    // Column-major copy of the scaled X, and y, both reflected in place.
    let mut a: Vec<Vec<f64>> = (0..n).map(|k| x.iter().map(|row| row[k] / scale[k]).collect()).collect();
    let mut b = y.to_vec();
    for k in 0..n {
        let norm = a[k][k..].iter().map(|v| v * v).sum::<f64>().sqrt();
        // Columns of unit norm: a pivot this small means column k lies in the span of the others.
        if norm < 1e-10 {
            return None;
        }
        let alpha = if a[k][k] > 0.0 { -norm } else { norm };
        let mut v: Vec<f64> = a[k][k..].to_vec();
        v[0] -= alpha;
        let vv: f64 = v.iter().map(|e| e * e).sum();
        let reflect = |col: &mut [f64]| {
            let d: f64 = v.iter().zip(col.iter()).map(|(p, q)| p * q).sum::<f64>() * 2.0 / vv;
            for (c, p) in col.iter_mut().zip(&v) {
                *c -= d * p;
            }
        };
        for col in a.iter_mut().skip(k) {
            reflect(&mut col[k..]);
        }
        reflect(&mut b[k..]);
    }
    // Back substitution in R (the upper triangle: a[col][row] for row <= col).
    let mut solution = vec![0.0; n];
    for k in (0..n).rev() {
        let s: f64 = (k + 1..n).map(|j| a[j][k] * solution[j]).sum();
        solution[k] = (b[k] - s) / a[k][k];
    }
    let coefficients: Vec<f64> = solution.iter().zip(&scale).map(|(c, s)| c / s).collect();
    coefficients.iter().all(|c| c.is_finite()).then_some(coefficients)
}

#[cfg(test)]
mod tests {
    use super::{held_out, LinearFit};

    /// Rows (a count near a million, a count near a thousand, 1) and y = 2e-6 a + 3e-3 b + 0.5.
    fn exact_rows() -> (Vec<Vec<f64>>, Vec<f64>) {
        let x: Vec<Vec<f64>> = (0..12).map(|i| vec![1e6 + 37_000.0 * (i * i % 7) as f64, 1000.0 + 90.0 * (i % 5) as f64, 1.0]).collect();
        let y = x.iter().map(|r| 2e-6 * r[0] + 3e-3 * r[1] + 0.5).collect();
        (x, y)
    }

    #[test]
    fn an_exact_linear_relation_is_recovered_and_predicted_held_out() {
        let (x, y) = exact_rows();
        let fit = LinearFit::of(&x, &y).unwrap();
        for (c, want) in fit.coefficients.iter().zip([2e-6, 3e-3, 0.5]) {
            assert!((c - want).abs() <= 1e-9 * want, "{c} against {want}");
        }
        assert!((fit.r2 - 1.0).abs() < 1e-12);
        let loo = held_out(&x, &y, &(0..12).collect::<Vec<_>>(), LinearFit::of).unwrap();
        assert!(loo.max_relative_error < 1e-9 && (loo.r2 - 1.0).abs() < 1e-9, "{loo:?}");
    }

    #[test]
    fn noise_shows_in_the_held_out_figures_not_hidden_by_the_fit() {
        let (x, mut y) = exact_rows();
        // One row off by 20%: the fit absorbs part of it, the held-out prediction does not.
        y[5] *= 1.2;
        let fit = LinearFit::of(&x, &y).unwrap();
        let loo = held_out(&x, &y, &(0..12).collect::<Vec<_>>(), LinearFit::of).unwrap();
        assert_eq!(loo.worst, 5);
        assert!(loo.r2 < fit.r2 && loo.max_relative_error > 0.1, "{loo:?} against R² {}", fit.r2);
        // Left out in groups of three (as by width): every row still predicted.
        let grouped = held_out(&x, &y, &(0..12).map(|i| i / 3).collect::<Vec<_>>(), LinearFit::relative).unwrap();
        assert!(grouped.predictions.iter().all(|p| p.is_some_and(f64::is_finite)));
    }

    #[test]
    fn the_relative_fit_weighs_small_runs_as_much_as_long_ones() {
        // y spans 1 to 1000; one long run 5% high. The plain fit spreads that absolute error
        // over the small runs; the relative fit keeps them close.
        let x: Vec<Vec<f64>> = (0..10).map(|i| vec![10f64.powf(i as f64 / 3.0), 1.0]).collect();
        let mut y: Vec<f64> = x.iter().map(|r| 2.0 * r[0] + 0.1).collect();
        y[9] *= 1.05;
        let worst = |fit: &LinearFit| (0..9).map(|i| (fit.predict(&x[i]) - y[i]).abs() / y[i]).fold(0.0, f64::max);
        let (plain, relative) = (LinearFit::of(&x, &y).unwrap(), LinearFit::relative(&x, &y).unwrap());
        assert!(worst(&relative) < 0.01 && worst(&plain) > worst(&relative), "relative {} plain {}", worst(&relative), worst(&plain));
    }

    #[test]
    fn a_group_the_others_cannot_determine_is_left_unpredicted() {
        // y = 2a + 3b + 1, where b is 0 except in the last group: without it, b is not determined.
        let x: Vec<Vec<f64>> = (0..9).map(|i| vec![i as f64, if i >= 6 { (i - 5) as f64 } else { 0.0 }, 1.0]).collect();
        let y: Vec<f64> = x.iter().map(|r| 2.0 * r[0] + 3.0 * r[1] + 1.0).collect();
        let h = held_out(&x, &y, &(0..9).map(|i| i / 3).collect::<Vec<_>>(), LinearFit::of).unwrap();
        assert!(h.predictions[..6].iter().all(|p| p.is_some()) && h.predictions[6..].iter().all(|p| p.is_none()), "{h:?}");
        assert!(h.max_relative_error < 1e-9 && h.worst < 6);
    }

    #[test]
    fn dependent_or_too_few_rows_are_refused() {
        let (x, y) = exact_rows();
        // A column twice another.
        let dependent: Vec<Vec<f64>> = x.iter().map(|r| vec![r[0], 2.0 * r[0], 1.0]).collect();
        assert!(LinearFit::of(&dependent, &y).is_none());
        assert!(LinearFit::of(&x[..2], &y[..2]).is_none());
        assert!(LinearFit::of(&[], &[]).is_none());
        // A relative error needs positive values.
        let mut zero = y.clone();
        zero[0] = 0.0;
        assert!(held_out(&x, &zero, &(0..12).collect::<Vec<_>>(), LinearFit::of).is_none());
        assert!(LinearFit::relative(&x, &zero).is_none());
    }
}
