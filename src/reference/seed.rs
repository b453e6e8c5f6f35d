//! Reference of the `seed` stage (`glsl/seed.comp`): integer indexing and copies, so the GPU
//! matches exactly (f16 colours through the same rounding, `deep_buffer::f32_to_f16`).

use crate::frameless::deep_buffer::{f16_to_f32, f32_to_f16};

/// The meta word of a sample at the pixel's centre (`pack_offset(vec2(0.5))`).
pub fn centre_offset() -> u32 {
    let q = (0.5f32 * 32767.0 + 0.5) as u32;
    crate::shaders::interface::SAMPLE_VALID | q | (q << 15)
}

/// Seeds a deep buffer of `made` pixels and `depth` layers (`colour` and `meta` at layer x
/// pixels + pixel, `ring` the newest layer a pixel, unused at depth 1) from `framed` (`shown`
/// pixels): one new sample a pixel, stamped `iteration`; with `half`, colours rounded to f16.
pub fn seed(colour: &mut [[f32; 4]], meta: &mut [[u32; 2]], ring: &mut [u32], depth: u32, made: (u32, u32), framed: &[[f32; 4]], shown: (u32, u32), iteration: u32, half: bool) {
    let pixels = made.0 * made.1;
    for pixel in 0..pixels {
        let (x, y) = (pixel % made.0, pixel / made.0);
        let sx = (((2 * x + 1) * shown.0) / (2 * made.0)).min(shown.0 - 1);
        let sy = (((2 * y + 1) * shown.1) / (2 * made.1)).min(shown.1 - 1);
        let value = framed[(sy * shown.0 + sx) as usize];
        let mut layer = 0;
        if depth > 1 {
            layer = (ring[pixel as usize] + 1) % depth;
            ring[pixel as usize] = layer;
        }
        let index = (layer * pixels + pixel) as usize;
        colour[index] = if half { value.map(|c| f16_to_f32(f32_to_f16(c))) } else { value };
        meta[index] = [iteration, centre_offset()];
    }
}
