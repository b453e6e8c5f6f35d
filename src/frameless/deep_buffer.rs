//! The deep buffer (thesis 3.1.2): `depth` samples per pixel, newest first by a per-pixel
//! ring index; colour, iteration and sub-pixel offset per sample, gradients when a filter
//! reads them, and the distance of its matter from the eye when `reproject` warps samples.
//! Layout in `glsl/shared/deep_buffer.glsl`.

use crate::gpu::{Buffer, BufferUsage, Context, GpuError, Recorder};

/// Most samples a pixel keeps.
pub use crate::data::settings::MAX_DEPTH;

/// Bytes of one sample's colour: f16 or f32 RGBA.
pub const fn colour_bytes(half: bool) -> u64 {
    if half { 8 } else { 16 }
}

/// Bytes of one sample's meta word pair (iteration, packed offset).
pub const META_BYTES: u64 = 8;

/// The deep buffer: `depth` samples a pixel with their ages (thesis 3.1.2).
pub struct DeepBuffer {
    /// Each sample's colour, layer l of pixel p at l x pixels + p.
    pub colour: Buffer,
    /// Each sample's (iteration, valid bit | sub-pixel offset).
    pub meta: Buffer,
    /// Newest layer per pixel; a 4-byte placeholder when depth is 1 (no ring work).
    pub ring: Buffer,
    /// Per pixel, the `sample` stage's claims of the current iteration (`CLAIM_STAMP_MASK` in
    /// `glsl/shared/interface.glsl`): no two samples of one iteration write one layer; a
    /// placeholder unless `DeepParts::claims`.
    pub claim: Buffer,
    /// The `gradients` stage's record per pixel; a placeholder unless gradients are on.
    pub gradient: Buffer,
    /// Per sample, the distance (world units) of what its ray met from the eye, negative for
    /// nothing (`march_ray`); a placeholder unless samples are reprojected.
    pub distance: Buffer,
    /// Samples kept a pixel.
    pub depth: u32,
    /// Pixels.
    pub pixels: u32,
    /// Colours as f16 (8 bytes a sample) instead of f32 (16 bytes).
    pub half: bool,
}

/// Which of a deep buffer's optional parts it has (each a placeholder otherwise).
#[derive(Clone, Copy, Debug, Default)]
pub struct DeepParts {
    /// The `gradients` stage's record per pixel.
    pub gradients: bool,
    /// Colours as f16 instead of f32.
    pub half: bool,
    /// Each sample's distance (for `reproject`).
    pub distances: bool,
    /// The `sample` stage's claims per pixel (a buffer it writes; not one `reproject` fills).
    pub claims: bool,
}

impl DeepBuffer {
    /// A deep buffer of `depth` layers for a `width` x `height` image, with the `parts` asked for.
    pub fn new(ctx: &Context, width: u32, height: u32, depth: u32, parts: DeepParts) -> Result<DeepBuffer, GpuError> {
        let DeepParts { gradients, half, distances, claims } = parts;
        debug_assert!((1..=MAX_DEPTH).contains(&depth));
        let pixels = width * height;
        let samples = pixels as u64 * depth as u64;
        let buffer = DeepBuffer {
            // At least one four-word texel: the filters bind it as f32 colour texels also where
            // they read packed halves (one pixel of halves is 8 bytes).
            colour: Buffer::new(ctx, "deep_buffer.colour", (samples * colour_bytes(half)).max(16), BufferUsage::Storage)?,
            meta: Buffer::new(ctx, "deep_buffer.meta", samples * META_BYTES, BufferUsage::Storage)?,
            ring: Buffer::new(ctx, "deep_buffer.ring", if depth > 1 { pixels as u64 * 4 } else { 4 }, BufferUsage::Storage)?,
            claim: Buffer::new(ctx, "deep_buffer.claim", if claims { pixels as u64 * 4 } else { 4 }, BufferUsage::Storage)?,
            gradient: Buffer::new(ctx, "deep_buffer.gradient", if gradients { pixels as u64 * crate::types::PixelGradient::BYTES } else { 32 }, BufferUsage::Storage)?,
            distance: Buffer::new(ctx, "deep_buffer.distance", if distances { samples * 4 } else { 4 }, BufferUsage::Storage)?,
            depth,
            pixels,
            half,
        };
        // No sample yet: every meta word invalid, every ring at layer 0, no claim.
        let mut recorder = Recorder::new(ctx, "clear deep buffer")?;
        recorder.fill_buffer(&buffer.meta, 0);
        recorder.fill_buffer(&buffer.ring, 0);
        buffer.record_clear_claims(&mut recorder);
        recorder.fill_buffer(&buffer.colour, 0);
        recorder.fill_buffer(&buffer.gradient, 0);
        recorder.fill_buffer(&buffer.distance, 0);
        recorder.submit()?;
        Ok(buffer)
    }

    /// Forgets every pixel's claims: at the start, and before an iteration whose claim stamp
    /// is 0 (`claims_expire`) or that does not follow the last one, so that a stamp never
    /// meets one of an iteration 2^28 before.
    pub fn record_clear_claims<'a>(&'a self, recorder: &mut Recorder<'a>) {
        recorder.fill_buffer(&self.claim, crate::shaders::interface::NO_CLAIM);
    }
}

/// Whether `iteration`'s claims start a new round of stamps (its stamp is 0): the claims of
/// the round before must be cleared first.
pub fn claims_expire(iteration: u32) -> bool {
    iteration & crate::shaders::interface::CLAIM_STAMP_MASK == 0
}

/// The f32 value of IEEE half-precision bits (what GLSL's `unpackHalf2x16` gives).
pub fn f16_to_f32(bits: u16) -> f32 {
    let sign = ((bits >> 15) as u32) << 31;
    let exponent = ((bits >> 10) & 0x1F) as u32;
    let mantissa = (bits & 0x3FF) as u32;
    let magnitude = match exponent {
        0 => {
            let v = mantissa as f32 * 2f32.powi(-24);
            return if sign != 0 { -v } else { v };
        }
        0x1F => 0x7F80_0000 | (mantissa << 13),
        _ => ((exponent + 127 - 15) << 23) | (mantissa << 13),
    };
    f32::from_bits(sign | magnitude)
}

/// Half-precision bits of `value`, rounded to nearest even (what `packHalf2x16` gives for
/// values in range).
pub fn f32_to_f16(value: f32) -> u16 {
    let bits = value.to_bits();
    let sign = ((bits >> 16) & 0x8000) as u16;
    let exponent = ((bits >> 23) & 0xFF) as i32;
    let mantissa = bits & 0x7F_FFFF;
    if exponent == 0xFF {
        return sign | 0x7C00 | if mantissa != 0 { 0x200 } else { 0 };
    }
    let e = exponent - 127 + 15;
    if e >= 0x1F {
        return sign | 0x7C00;
    }
    if e <= 0 {
        if e < -10 {
            return sign;
        }
        let m = (mantissa | 0x80_0000) >> (1 - e);
        let rounded = (m + 0xFFF + ((m >> 13) & 1)) >> 13;
        return sign | rounded as u16;
    }
    let rounded = ((e as u32) << 10 | (mantissa >> 13)) + (((mantissa & 0x1FFF) + ((mantissa >> 13) & 1) + 0xFFF) >> 13);
    sign | rounded as u16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_conversion_round_trips_and_rounds_to_nearest() {
        for bits in 0u16..=0xFFFF {
            let v = f16_to_f32(bits);
            if v.is_finite() {
                assert_eq!(f32_to_f16(v), bits, "bits {bits:#06x} -> {v}");
            }
        }
        assert_eq!(f16_to_f32(f32_to_f16(1.0)), 1.0);
        assert_eq!(f16_to_f32(f32_to_f16(0.1)), 0.099975586);
        assert_eq!(f32_to_f16(1.0 + 1.0 / 2048.0), 0x3C00, "ties to even");
        assert_eq!(f32_to_f16(1.0 + 3.0 / 2048.0), 0x3C02, "ties to even");
    }
}
