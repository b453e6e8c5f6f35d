//! The `seed` stage: the deep buffer seeded from a framed image (one new sample a made pixel,
//! the shown pixel under its centre), so that a frameless renderer taking over from framed
//! rendering starts from what the screen shows (the auto strategy's switch, issue 43 item 4).
//! Kernel `glsl/seed.comp`; CPU reference `reference::seed::seed`. Built and dispatched only
//! when a renderer is seeded (`FramelessRenderer::seed`).

use crate::frameless::deep_buffer::DeepBuffer;
use crate::gpu::{Binding, BindingKind, Buffer, Context, GpuError, Kernel, KernelDesc, PushConstants, Recorder, SpecConstant};
use crate::shaders;

crate::push_constants! {
    /// `Push` of `glsl/seed.comp`.
    pub struct SeedPush {
        pub width: u32,
        pub height: u32,
        pub shown_width: u32,
        pub shown_height: u32,
        pub iteration: u32,
    }
}

/// The stage's kernel, for one deep buffer's depth and colour format.
pub struct Seed {
    kernel: Kernel,
}

impl Seed {
    /// The stage for a deep buffer of `depth` layers, f16 colours where `half`.
    pub fn new(ctx: &Context, depth: u32, half: bool) -> Result<Seed, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc {
                name: "seed",
                spirv: shaders::SEED,
                bindings: &[BindingKind::StorageBuffer; 4],
                push: SeedPush::FIELDS,
                spec_constants: &[SpecConstant::new("DEPTH", depth), SpecConstant::bool("HALF_COLOUR", half)],
            },
        )?;
        Ok(Seed { kernel })
    }

    /// Seeds `deep` (a `made` image's) from `framed` (`shown` pixels of f32 RGBA), the new
    /// samples stamped `iteration`.
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, deep: &'a DeepBuffer, framed: &'a Buffer, made: (u32, u32), shown: (u32, u32), iteration: u32) {
        let push = SeedPush { width: made.0, height: made.1, shown_width: shown.0, shown_height: shown.1, iteration };
        let bindings = [Binding::Buffer(framed), Binding::Buffer(&deep.colour), Binding::Buffer(&deep.meta), Binding::Buffer(&deep.ring)];
        r.dispatch(&self.kernel, &bindings, &push, [made.0 * made.1, 1, 1]);
        r.barrier_compute_to_compute();
    }
}
