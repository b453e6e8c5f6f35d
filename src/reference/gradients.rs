//! Reference of the `gradients` stage (`glsl/gradients.comp`), in f32 with the kernel's
//! order of operations, so the GPU matches within a few f32 roundings (tests state the
//! bound).

use super::reconstruct::DeepSamples;
use crate::frameless::gradients::PixelGradient;

/// A valid deep-buffer sample (`SAMPLE_VALID` of `glsl/shared/interface.glsl`).
const VALID: u32 = crate::shaders::interface::SAMPLE_VALID;

fn luminance(c: [f32; 4]) -> f32 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// Updates `state` (one record a pixel) for the samples taken in `iteration`.
pub fn gradients(deep: &DeepSamples, state: &mut [PixelGradient], iteration: u32) {
    let (width, height) = (deep.width, deep.height);
    let pixels = width * height;
    let newest = |p: u32| (if deep.depth > 1 { deep.ring[p as usize] } else { 0 } * pixels + p) as usize;
    let difference = |p: u32, here: f32| {
        let i = newest(p);
        if deep.meta[i][1] & VALID == 0 {
            0.0
        } else {
            (luminance(deep.colour[i]) - here).abs()
        }
    };
    for p in 0..pixels {
        let i = newest(p);
        if deep.meta[i][1] & VALID == 0 || deep.meta[i][0] != iteration {
            continue;
        }
        let here = luminance(deep.colour[i]);
        let (x, y) = (p % width, p / width);
        let left = y * width + x.saturating_sub(1);
        let right = y * width + (x + 1).min(width - 1);
        let up = y.saturating_sub(1) * width + x;
        let down = (y + 1).min(height - 1) * width + x;
        let gx = 0.5 * (difference(left, here) + difference(right, here));
        let gy = 0.5 * (difference(up, here) + difference(down, here));
        let before = state[p as usize];
        let gt = if before.history[1] != 0 {
            let age = iteration.wrapping_sub(before.history[0]).max(1);
            (here - before.g[3]).abs() / age as f32
        } else {
            0.0
        };
        state[p as usize] = PixelGradient { g: [gx, gy, gt, here], history: [iteration, 1, 0, 0] };
    }
}
