//! The `upscale` stage: where the loop makes its image smaller than it is shown
//! (`sampler.image_sample_distance` D > 1, VTK's image sample distance: the deep buffer, the
//! tree and the reconstruction at about 1/D the width and height, so an iteration's samples
//! cover D^2 times the share of the pixels), the reconstructed image interpolated bilinearly
//! to the shown size. Kernel `glsl/upscale.comp`; CPU reference `reference::upscale`.
//! Built and dispatched only when D > 1.

use crate::gpu::{Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, PushConstants, Recorder};
use crate::shaders;

crate::push_constants! {
    /// `Push` of `glsl/upscale.comp`.
    pub struct UpscalePush {
        pub width: u32,
        pub height: u32,
        pub shown_width: u32,
        pub shown_height: u32,
    }
}

/// The size an image of `shown` pixels is made at for image sample distance `distance`
/// (>= 1): each side divided by it, rounded, at least one pixel.
pub fn made_size(shown: (u32, u32), distance: f64) -> (u32, u32) {
    let side = |n: u32| ((n as f64 / distance).round() as u32).clamp(1, n.max(1));
    (side(shown.0), side(shown.1))
}

/// The kernel and the shown image it writes (four f32 a pixel, row by row).
pub struct Upscale {
    kernel: Kernel,
    /// The shown image.
    pub shown: Buffer,
    push: UpscalePush,
}

impl Upscale {
    /// The stage from the `made` image (`image`, read through its texel view) to a `shown` one.
    pub fn new(ctx: &Context, image: &Buffer, made: (u32, u32), shown: (u32, u32)) -> Result<Upscale, GpuError> {
        if !image.has_texel_view_of(4) {
            return Err(GpuError::Unsupported(format!(
                "upscale reads the made image of {} x {} pixels as texels, more than maxTexelBufferElements ({}): use a larger image sample distance or a smaller image",
                made.0,
                made.1,
                ctx.info().max_texel_buffer_elements
            )));
        }
        let kernel = Kernel::new(
            ctx,
            &KernelDesc { name: "upscale", spirv: shaders::UPSCALE, bindings: &[BindingKind::TexelBuffer4, BindingKind::StorageBuffer], push: UpscalePush::FIELDS, spec_constants: &[] },
        )?;
        let shown_buffer = Buffer::new(ctx, "upscale.shown", shown.0 as u64 * shown.1 as u64 * 16, BufferUsage::Storage)?;
        Ok(Upscale { kernel, shown: shown_buffer, push: UpscalePush { width: made.0, height: made.1, shown_width: shown.0, shown_height: shown.1 } })
    }

    /// Interpolates `made` (the reconstructed image, read through its texel view) into `shown`.
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, made: &'a Buffer) {
        let bindings = [Binding::Buffer(made), Binding::Buffer(&self.shown)];
        r.dispatch(&self.kernel, &bindings, &self.push, [self.push.width * self.push.height, 1, 1]);
        r.barrier_compute_to_compute();
    }

    /// The shown size.
    pub fn shown_size(&self) -> (u32, u32) {
        (self.push.shown_width, self.push.shown_height)
    }
}
