//! The deep buffer (thesis 3.1.2): `depth` samples per pixel, newest first by a per-pixel
//! ring index; colour, iteration and sub-pixel offset per sample, gradients when a filter
//! reads them. Layout in `glsl/shared/deep_buffer.glsl`.

use crate::gpu::{Buffer, BufferUsage, Context, GpuError, Recorder};

/// Most samples a pixel keeps.
pub const MAX_DEPTH: u32 = 8;

pub struct DeepBuffer {
    pub colour: Buffer,
    pub meta: Buffer,
    /// Newest layer per pixel; a 4-byte placeholder when depth is 1 (no ring work).
    pub ring: Buffer,
    /// x, y and temporal gradient per sample; a placeholder unless gradients are on.
    pub gradient: Buffer,
    pub depth: u32,
    pub pixels: u32,
}

impl DeepBuffer {
    pub fn new(ctx: &Context, width: u32, height: u32, depth: u32, gradients: bool) -> Result<DeepBuffer, GpuError> {
        debug_assert!((1..=MAX_DEPTH).contains(&depth));
        let pixels = width * height;
        let samples = pixels as u64 * depth as u64;
        let buffer = DeepBuffer {
            colour: Buffer::new(ctx, "deep_buffer.colour", samples * 16, BufferUsage::Storage)?,
            meta: Buffer::new(ctx, "deep_buffer.meta", samples * 8, BufferUsage::Storage)?,
            ring: Buffer::new(ctx, "deep_buffer.ring", if depth > 1 { pixels as u64 * 4 } else { 4 }, BufferUsage::Storage)?,
            gradient: Buffer::new(ctx, "deep_buffer.gradient", if gradients { samples * 16 } else { 16 }, BufferUsage::Storage)?,
            depth,
            pixels,
        };
        // No sample yet: every meta word invalid, every ring at layer 0.
        let mut recorder = Recorder::new(ctx, "clear deep buffer")?;
        recorder.fill_buffer(&buffer.meta, 0);
        recorder.fill_buffer(&buffer.ring, 0);
        recorder.fill_buffer(&buffer.colour, 0);
        recorder.fill_buffer(&buffer.gradient, 0);
        recorder.submit()?;
        Ok(buffer)
    }
}
