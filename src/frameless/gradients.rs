//! The `gradients` stage: after `sample`, the spatial and temporal luminance gradients of
//! every pixel sampled in this iteration, for Dayal's filter (thesis 2.4.1, 4.1.1). Kernel
//! `glsl/gradients.comp`; CPU reference `reference::gradients`. Dispatched only when a
//! filter reads gradients (or `gradients` is asked for).

use crate::frameless::deep_buffer::DeepBuffer;
use crate::gpu::{PushConstants, Binding, BindingKind, Context, GpuError, Kernel, KernelDesc, Recorder, SpecConstant};
use crate::shaders;

pub use crate::types::PixelGradient;

/// The `gradients` stage: its kernel.
pub struct Gradients {
    kernel: Kernel,
}

crate::push_constants! {
    /// `Push` of `glsl/gradients.comp`.
    pub struct GradientsPush {
        pub width: u32,
        pub height: u32,
        pub iteration: u32,
    }
}

/// What `gradients` binds, slot by slot: the deep buffer's colours (0, and 4 as halves), meta
/// words (1) and ring (2) are read through their texel views; the gradients (3) are written.
/// The deep buffer's colours (four words a texel), meta (two), ring, the records, the halves.
const BINDINGS: [BindingKind; 5] = [BindingKind::TexelBuffer4, BindingKind::TexelBuffer2, BindingKind::TexelBuffer, BindingKind::StorageBuffer, BindingKind::TexelBuffer];

impl Gradients {
    /// The stage for a deep buffer of `depth` layers (f16 colours where `half_colour`).
    pub fn new(ctx: &Context, depth: u32, half_colour: bool) -> Result<Gradients, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc {
                name: "gradients",
                spirv: shaders::GRADIENTS,
                bindings: &BINDINGS,
                push: GradientsPush::FIELDS,
                spec_constants: &[SpecConstant::new("DEPTH", depth), SpecConstant::bool("HALF_COLOUR", half_colour)],
            },
        )?;
        Ok(Gradients { kernel })
    }

    /// Updates `deep.gradient` for the samples of `iteration` (after the sampling dispatch).
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, deep: &'a DeepBuffer, width: u32, height: u32, iteration: u32) {
        let bindings = [
            Binding::Buffer(&deep.colour),
            Binding::Buffer(&deep.meta),
            Binding::Buffer(&deep.ring),
            Binding::Buffer(&deep.gradient),
            // The same colours seen as packed halves (only the HALF_COLOUR kernel uses them).
            Binding::Buffer(&deep.colour),
        ];
        r.dispatch(&self.kernel, &bindings, &GradientsPush { width, height, iteration }, [width * height, 1, 1]);
        r.barrier_compute_to_compute();
    }
}

