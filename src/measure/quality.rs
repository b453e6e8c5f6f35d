//! Image error metrics against a reference image (plain data, f64): mean squared error and
//! PSNR over RGB, SSIM (Wang et al. 2004) of the luminance with the usual 11x11 Gaussian
//! window (sigma 1.5, K1 = 0.01, K2 = 0.03, dynamic range 1), and NVIDIA's perceptual LDR-FLIP
//! (Andersson et al. 2020, through the `nv-flip` crate) on the 8-bit images as displayed.
//! Colours are clamped to [0, 1] as they are displayed.

/// Mean squared RGB error.
pub fn mse(image: &[[f32; 4]], reference: &[[f32; 4]]) -> f64 {
    assert_eq!(image.len(), reference.len(), "images of different sizes");
    let sum: f64 = image
        .iter()
        .zip(reference)
        .map(|(a, b)| (0..3).map(|c| (clamp(a[c]) - clamp(b[c])).powi(2)).sum::<f64>())
        .sum();
    sum / (3 * image.len().max(1)) as f64
}

/// Peak signal-to-noise ratio in dB (peak 1); identical images give infinity, reported
/// as 100 dB so that tables and plots stay finite.
pub fn psnr(image: &[[f32; 4]], reference: &[[f32; 4]]) -> f64 {
    psnr_of_mse(mse(image, reference))
}

/// PSNR in dB (peak 1) of a mean squared error, 100 dB for no error.
pub fn psnr_of_mse(e: f64) -> f64 {
    if e <= 1e-10 {
        100.0
    } else {
        -10.0 * e.log10()
    }
}

/// The fringe: the pixels whose reference opacity changed by more than 0.1 between `before`
/// and `now`, the band the volume's silhouette swept over, where tiles made for the old view
/// lag behind (the weak spot the thesis names after fast motion).
pub fn fringe(before: &[[f32; 4]], now: &[[f32; 4]]) -> Vec<bool> {
    assert_eq!(before.len(), now.len(), "images of different sizes");
    before.iter().zip(now).map(|(a, b)| (clamp(a[3]) - clamp(b[3])).abs() > 0.1).collect()
}

/// The share of the pixels whose colour (RGB, clamped to [0, 1]) differs between `before` and
/// `now` by more than `above` in some channel.
pub fn changed_share(before: &[[f32; 4]], now: &[[f32; 4]], above: f32) -> f64 {
    assert_eq!(before.len(), now.len(), "images of different sizes");
    let changed = before.iter().zip(now).filter(|(a, b)| (0..3).any(|c| (clamp(a[c]) - clamp(b[c])).abs() > f64::from(above))).count();
    changed as f64 / before.len().max(1) as f64
}

/// Summed squared RGB error and the number of channels summed over the pixels of `mask`,
/// to be pooled over several images (mean = sum / count).
pub fn masked_squared_error(image: &[[f32; 4]], reference: &[[f32; 4]], mask: &[bool]) -> (f64, u64) {
    assert!(image.len() == reference.len() && image.len() == mask.len(), "images of different sizes");
    let mut sum = 0.0;
    let mut count = 0;
    for ((a, b), _) in image.iter().zip(reference).zip(mask).filter(|(_, &m)| m) {
        sum += (0..3).map(|c| (clamp(a[c]) - clamp(b[c])).powi(2)).sum::<f64>();
        count += 3;
    }
    (sum, count)
}

fn clamp(v: f32) -> f64 {
    if v.is_nan() {
        0.0
    } else {
        (v as f64).clamp(0.0, 1.0)
    }
}

fn luminance(p: &[f32; 4]) -> f64 {
    0.2126 * clamp(p[0]) + 0.7152 * clamp(p[1]) + 0.0722 * clamp(p[2])
}

/// Mean SSIM of the luminance over all pixels (the window is clipped at the border and
/// renormalized).
pub fn ssim(image: &[[f32; 4]], reference: &[[f32; 4]], width: u32, height: u32) -> f64 {
    assert_eq!(image.len(), reference.len(), "images of different sizes");
    assert_eq!(image.len(), (width * height) as usize);
    const RADIUS: i64 = 5;
    const SIGMA: f64 = 1.5;
    let (c1, c2) = (0.01f64.powi(2), 0.03f64.powi(2));
    let x: Vec<f64> = image.iter().map(luminance).collect();
    let y: Vec<f64> = reference.iter().map(luminance).collect();
    let kernel: Vec<f64> = (-RADIUS..=RADIUS).map(|d| (-(d * d) as f64 / (2.0 * SIGMA * SIGMA)).exp()).collect();
    let (w, h) = (width as i64, height as i64);
    let mut total = 0.0;
    for py in 0..h {
        for px in 0..w {
            let (mut sw, mut mx, mut my, mut xx, mut yy, mut xy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            for dy in -RADIUS..=RADIUS {
                let qy = py + dy;
                if qy < 0 || qy >= h {
                    continue;
                }
                for dx in -RADIUS..=RADIUS {
                    let qx = px + dx;
                    if qx < 0 || qx >= w {
                        continue;
                    }
                    let k = kernel[(dy + RADIUS) as usize] * kernel[(dx + RADIUS) as usize];
                    let i = (qy * w + qx) as usize;
                    sw += k;
                    mx += k * x[i];
                    my += k * y[i];
                    xx += k * x[i] * x[i];
                    yy += k * y[i] * y[i];
                    xy += k * x[i] * y[i];
                }
            }
            let (mx, my) = (mx / sw, my / sw);
            // Clamped at 0: the variances of a flat window may round below zero.
            let vx = (xx / sw - mx * mx).max(0.0);
            let vy = (yy / sw - my * my).max(0.0);
            let cov = xy / sw - mx * my;
            total += ((2.0 * mx * my + c1) * (2.0 * cov + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2));
        }
    }
    total / (w * h).max(1) as f64
}

fn rgb8(image: &[[f32; 4]]) -> Vec<u8> {
    image.iter().flat_map(|p| [p[0], p[1], p[2]].map(|c| (clamp(c) * 255.0).round() as u8)).collect()
}

/// Mean LDR-FLIP error (0 identical, 1 worst) at FLIP's default viewing conditions (67
/// pixels per degree: a 0.7 m wide 4K monitor seen from 0.7 m).
pub fn flip(image: &[[f32; 4]], reference: &[[f32; 4]], width: u32, height: u32) -> f64 {
    assert_eq!(image.len(), reference.len(), "images of different sizes");
    assert_eq!(image.len(), (width * height) as usize);
    let test = nv_flip::FlipImageRgb8::with_data(width, height, &rgb8(image));
    let truth = nv_flip::FlipImageRgb8::with_data(width, height, &rgb8(reference));
    let error = nv_flip::flip(truth, test, nv_flip::DEFAULT_PIXELS_PER_DEGREE);
    nv_flip::FlipPool::from_image(&error).mean() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(width: u32, height: u32, shift: f32) -> Vec<[f32; 4]> {
        (0..width * height)
            .map(|i| {
                let (x, y) = ((i % width) as f32, (i / width) as f32);
                let v = 0.5 + 0.4 * ((x + shift) * 0.3).sin() * (y * 0.2).cos();
                [v, v * 0.8, v * 0.6, 1.0]
            })
            .collect()
    }

    #[test]
    fn the_changed_share_counts_pixels_past_the_threshold() {
        let a = vec![[0.5, 0.5, 0.5, 1.0]; 4];
        let mut b = a.clone();
        b[1][2] += 0.01;
        b[3][0] += 0.001;
        // Alpha is not a colour; values past 1 clamp.
        b[2][3] = 0.0;
        assert_eq!(changed_share(&a, &b, 1.0 / 255.0), 0.25);
        assert_eq!(changed_share(&[[2.0, 0.0, 0.0, 1.0]], &[[1.5, 0.0, 0.0, 1.0]], 0.0), 0.0);
    }

    #[test]
    fn identical_images_are_perfect() {
        let a = pattern(40, 30, 0.0);
        assert_eq!(mse(&a, &a), 0.0);
        assert_eq!(psnr(&a, &a), 100.0);
        assert!((ssim(&a, &a, 40, 30) - 1.0).abs() < 1e-12);
        assert!(flip(&a, &a, 40, 30).abs() < 1e-6);
    }

    #[test]
    fn more_difference_scores_worse() {
        let a = pattern(40, 30, 0.0);
        let near = pattern(40, 30, 0.3);
        let far = pattern(40, 30, 3.0);
        assert!(psnr(&a, &near) > psnr(&a, &far));
        assert!(ssim(&near, &a, 40, 30) > ssim(&far, &a, 40, 30));
        assert!(flip(&near, &a, 40, 30) < flip(&far, &a, 40, 30));
        // A uniform offset of 0.1: MSE 0.01, PSNR 20 dB.
        let offset: Vec<[f32; 4]> = a.iter().map(|p| [p[0] + 0.1, p[1] + 0.1, p[2] + 0.1, 1.0]).collect();
        assert!((psnr(&offset, &a) - 20.0).abs() < 1e-4);
    }

    #[test]
    fn the_fringe_is_where_opacity_changed_and_its_error_is_pooled_over_it() {
        let before = pattern(8, 4, 0.0);
        let mut now = before.clone();
        // Two pixels change coverage, one only slightly (not fringe), one colour only.
        now[5] = [0.2, 0.2, 0.2, 0.2];
        now[9][3] = 0.95;
        now[12][0] += 0.5;
        let mask = fringe(&before, &now);
        assert_eq!(mask.iter().filter(|&&m| m).count(), 1);
        assert!(mask[5]);
        let mut image = now.clone();
        image[5] = [0.5, 0.2, 0.2, 1.0];
        image[6][0] += 0.5; // outside the fringe: not counted
        let (sum, count) = masked_squared_error(&image, &now, &mask);
        assert_eq!(count, 3);
        assert!((sum - 0.09).abs() < 1e-6, "{sum}");
        assert!((psnr_of_mse(sum / count as f64) - psnr_of_mse(0.03)).abs() < 1e-5);
        assert_eq!(masked_squared_error(&image, &now, &[false; 32]), (0.0, 0));
    }

    #[test]
    fn nan_and_out_of_range_pixels_are_clamped() {
        let a = pattern(8, 8, 0.0);
        let mut b = a.clone();
        b[3] = [f32::NAN, 2.0, -1.0, 1.0];
        assert!(psnr(&b, &a).is_finite() && ssim(&b, &a, 8, 8).is_finite());
    }
}
