//! Reference of the `gather` stage (`glsl/gather.comp`): copies and ring indices, so the GPU
//! matches exactly (f16 colours through the same rounding, `deep_buffer::f32_to_f16`).

use crate::frameless::deep_buffer::{f16_to_f32, f32_to_f16};
use crate::frameless::gather::ListedSample;

/// Writes `listed` into a deep buffer of `pixels` pixels and `depth` layers (`colour` and
/// `meta` at layer x pixels + pixel, `ring` the newest layer a pixel, unused at depth 1), in
/// order: each sample in the next layer of its pixel's ring; with `half`, colours rounded to
/// f16. A sample whose pixel lies outside the image is passed over.
pub fn gather(colour: &mut [[f32; 4]], meta: &mut [[u32; 2]], ring: &mut [u32], depth: u32, pixels: u32, listed: &[ListedSample], half: bool) {
    for sample in listed {
        let pixel = sample.pixel;
        if pixel >= pixels {
            continue;
        }
        let mut layer = 0;
        if depth > 1 {
            layer = (ring[pixel as usize] + 1) % depth;
            ring[pixel as usize] = layer;
        }
        let index = (layer * pixels + pixel) as usize;
        colour[index] = if half { sample.colour.map(|c| f16_to_f32(f32_to_f16(c))) } else { sample.colour };
        meta[index] = sample.meta;
    }
}
