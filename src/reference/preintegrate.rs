//! Reference of the `preintegrate` stage, in f64: the pre-integrated transfer-function table
//! (Engel, Kraus and Ertl 2001), fed the same 1-D table as the kernel.
//!
//! The 1-D table (`TransferFunction::lut` at a step of one voxel: colour, not premultiplied,
//! and opacity per voxel length), read as the kernels read it, linear between its N entries,
//! is the transfer function: colour c(v) and opacity a(v) piecewise linear in the table
//! position v, the extinction tau(v) = -ln(1 - a(v)) per voxel (a capped at `MOST_OPACITY`, so
//! that it is finite). Entry (f, b) of the N x N table (front-major: index f N + b) is what a
//! ray segment of `step` voxels shows where the value moves linearly from position f to
//! position b: with u from 0 to 1 along it and v(u) = f + u (b - f), the optical depth
//! D(u) = step ∫0^u tau(v(u')) du', the opacity 1 - exp(-D(1)) and the colour, premultiplied,
//! ∫0^1 c(v(u)) D'(u) exp(-D(u)) du.
//!
//! Exact to rounding: on each piece of the table the segment crosses (a and c linear in its
//! own parameter t), the depth is the piece's length times the mean of -ln w over w = 1 - a,
//! which is linear (`mean_depth`, in closed form); the colour, by parts, is
//! c0 e^-D0 - c1 e^-D1 + (c1 - c0) ∫0^1 e^-D(t) dt, whose one integral (of a smooth, bounded
//! function) is 8-point Gauss-Legendre on cuts of the piece where w halves and where the depth
//! grows by a quarter: the test that doubles the cuts moves no entry by 1e-12.

/// The opacity per voxel length a table entry is capped at: an extinction of 13.9 per voxel,
/// which leaves 1e-6 of the light after one voxel (the kernel caps it alike).
pub const MOST_OPACITY: f64 = 1.0 - 1.0 / 1_048_576.0;

/// The mean of -ln w over w linear from `w0` to `w1` (both in (0, 1]): (w ln w - w) between
/// them over their difference, or, where the two are within 1e-4 of each other (relative), its
/// Taylor series -ln m + (w1 - w0)^2 / (24 m^2) about the middle m (the next term is below
/// 1e-18 there, and the closed form would cancel).
pub fn mean_depth(w0: f64, w1: f64) -> f64 {
    let (dw, mid) = (w1 - w0, 0.5 * (w0 + w1));
    if dw.abs() < 1e-4 * mid {
        -mid.ln() + dw * dw / (24.0 * mid * mid)
    } else {
        let g = |w: f64| w * w.ln() - w;
        -(g(w1) - g(w0)) / dw
    }
}

/// The 8-point Gauss-Legendre nodes on [-1, 1] (the positive half) and their weights.
const GAUSS_8: [(f64, f64); 4] = [
    (0.183_434_642_495_649_8, 0.362_683_783_378_362_0),
    (0.525_532_409_916_329_0, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_2, 0.101_228_536_290_376_3),
];

/// ∫ f over [a, b] by 8-point Gauss-Legendre.
fn gauss(a: f64, b: f64, f: impl Fn(f64) -> f64) -> f64 {
    let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
    half * GAUSS_8.iter().map(|&(x, w)| w * (f(mid - half * x) + f(mid + half * x))).sum::<f64>()
}

/// The colour (premultiplied) and opacity of a segment of `step` voxels whose value moves
/// linearly from table position `front` to `back` (reals in [0, N - 1]), from `tf` (the 1-D
/// table: RGB and opacity per voxel length, linear between entries); `cuts` multiplies the
/// colour integral's cuts (1; more only to check convergence).
pub fn segment(tf: &[[f32; 4]], step: f64, front: f64, back: f64, cuts: usize) -> [f64; 4] {
    let last = tf.len() - 1;
    // The table at position v: its opacity's complement and its colour, linear between entries.
    let at = |v: f64| -> (f64, [f64; 3]) {
        let v = v.clamp(0.0, last as f64);
        let k = (v.floor() as usize).min(last.saturating_sub(1));
        let (k1, t) = ((k + 1).min(last), v - k as f64);
        let w = |k: usize| 1.0 - (tf[k][3] as f64).clamp(0.0, MOST_OPACITY);
        let c = |k: usize, ch: usize| tf[k][ch] as f64;
        (w(k) + t * (w(k1) - w(k)), std::array::from_fn(|ch| c(k, ch) + t * (c(k1, ch) - c(k, ch))))
    };
    let length = (back - front).abs();
    if length < 1e-12 {
        let (w, c) = at(front);
        let alpha = -(step * w.ln()).exp_m1();
        return [c[0] * alpha, c[1] * alpha, c[2] * alpha, alpha];
    }
    // The positions the segment crosses table entries at: each piece between two is linear.
    let mut breaks = vec![front];
    let (low, high) = (front.min(back), front.max(back));
    let inner: Vec<f64> = ((low.floor() as i64 + 1)..=(high.ceil() as i64 - 1)).map(|k| k as f64).filter(|&k| k > low && k < high).collect();
    if back > front {
        breaks.extend(inner);
    } else {
        breaks.extend(inner.into_iter().rev());
    }
    breaks.push(back);
    let mut colour = [0.0; 3];
    let mut depth = 0.0;
    for pair in breaks.windows(2) {
        let ((w0, c0), (w1, c1)) = (at(pair[0]), at(pair[1]));
        // The depth this piece adds per unit of its own parameter t.
        let scale = step * (pair[1] - pair[0]).abs() / length;
        let depth_at = |t: f64| depth + scale * t * mean_depth(w0, w0 + t * (w1 - w0));
        let end = depth_at(1.0);
        // Cuts where w halves towards its smaller end (-ln w steepens there), then each cut
        // piece into parts that add at most a quarter of depth.
        let mut at_t = vec![0.0, 1.0];
        let (small, large) = (w0.min(w1), w0.max(w1));
        let mut level = large / 2.0;
        while level > small {
            at_t.push((level - w0) / (w1 - w0));
            level /= 2.0;
        }
        at_t.sort_by(f64::total_cmp);
        let mut integral = 0.0;
        for cut in at_t.windows(2) {
            let (a, b) = (cut[0], cut[1]);
            let parts = (((depth_at(b) - depth_at(a)) / 0.25).ceil() as usize).clamp(1, 1 << 16) * cuts.max(1);
            for q in 0..parts {
                let (s, e) = (a + (b - a) * q as f64 / parts as f64, a + (b - a) * (q + 1) as f64 / parts as f64);
                integral += gauss(s, e, |t| (-depth_at(t)).exp());
            }
        }
        let (e0, e1) = ((-depth).exp(), (-end).exp());
        for (ch, out) in colour.iter_mut().enumerate() {
            *out += c0[ch] * e0 - c1[ch] * e1 + (c1[ch] - c0[ch]) * integral;
        }
        depth = end;
    }
    let alpha = -(-depth).exp_m1();
    [colour[0], colour[1], colour[2], alpha]
}

/// Entry (`front`, `back`) of the table: `segment` between those two entries.
pub fn entry(tf: &[[f32; 4]], step: f64, front: usize, back: usize, cuts: usize) -> [f64; 4] {
    segment(tf, step, front as f64, back as f64, cuts)
}

/// The whole table of `tf` (its N entries) for a step of `step` voxels: N x N entries, front-
/// major.
pub fn preintegrate(tf: &[[f32; 4]], step: f64) -> Vec<[f64; 4]> {
    let n = tf.len();
    (0..n * n).map(|i| entry(tf, step, i / n, i % n, 1)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::transfer::{TransferFunction, PRESETS};

    fn table(name: &str, n: usize) -> Vec<[f32; 4]> {
        TransferFunction::preset(name).unwrap().lut(n, 1.0, (0.0, 1.0))
    }

    #[test]
    fn a_constant_segment_is_post_classification() {
        // Front and back alike: the opacity corrected for the step, the colour times it.
        let tf = table("bone", 64);
        for k in [0, 20, 40, 63] {
            for step in [0.5, 1.0, 2.0] {
                let e = entry(&tf, step, k, k, 1);
                let a = (tf[k][3] as f64).min(MOST_OPACITY);
                let alpha = 1.0 - (1.0 - a).powf(step);
                assert!((e[3] - alpha).abs() < 1e-14, "{k} {step}: {} against {alpha}", e[3]);
                for ch in 0..3 {
                    assert!((e[ch] - tf[k][ch] as f64 * alpha).abs() < 1e-14);
                }
            }
        }
    }

    #[test]
    fn two_halves_composite_to_the_whole() {
        // A segment of 2 voxels from f to b is the segment of 1 voxel from f to the middle m
        // over the one from m to b (the value is linear along the segment, so each half moves
        // half the way): front-to-back, to rounding. On every preset, both ways.
        for name in PRESETS {
            let tf = table(name, 64);
            for (f, b) in [(0, 62), (10, 50), (62, 0), (40, 20), (30, 34), (5, 7)] {
                let m = (f + b) / 2;
                let whole = entry(&tf, 2.0, f, b, 1);
                let (first, second) = (entry(&tf, 1.0, f, m, 1), entry(&tf, 1.0, m, b, 1));
                let alpha = 1.0 - (1.0 - first[3]) * (1.0 - second[3]);
                assert!((whole[3] - alpha).abs() < 1e-12, "{name} {f}->{b}: {} against {alpha}", whole[3]);
                for ch in 0..3 {
                    let c = first[ch] + (1.0 - first[3]) * second[ch];
                    assert!((whole[ch] - c).abs() < 1e-12, "{name} {f}->{b} channel {ch}: {} against {c}", whole[ch]);
                }
            }
        }
    }

    #[test]
    fn twice_the_cuts_move_no_entry() {
        for name in ["bone", "opaque", "fire"] {
            let tf = table(name, 32);
            for f in 0..32 {
                for b in (0..32).step_by(5) {
                    let (once, twice) = (entry(&tf, 1.5, f, b, 1), entry(&tf, 1.5, f, b, 2));
                    for ch in 0..4 {
                        assert!((once[ch] - twice[ch]).abs() < 1e-12, "{name} {f}->{b}: {once:?} against {twice:?}");
                        assert!(once[ch].is_finite() && (0.0..=1.0 + 1e-12).contains(&once[ch]), "{name} {f}->{b}: {once:?}");
                    }
                }
            }
        }
        // The mean depth's two forms agree where they meet: the closed form just past the
        // switch against the series on the same interval.
        for w in [1e-6f64, 0.3, 1.0] {
            let (w0, w1) = (w, w * (1.0 - 1.01e-4));
            let (dw, mid) = (w1 - w0, 0.5 * (w0 + w1));
            let series = -mid.ln() + dw * dw / (24.0 * mid * mid);
            let closed = mean_depth(w0, w1);
            assert!((closed - series).abs() < 1e-10 * series.abs().max(1.0), "{w}: {closed} against {series}");
        }
    }
}
