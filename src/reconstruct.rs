//! The `reconstruct` stage: turns the deep buffer into the displayed image. Raw mode for
//! now (newest sample per pixel, background where none). CPU reference: `reference::reconstruct`.

use crate::deep_buffer::DeepBuffer;
use crate::gpu::{Binding, BindingKind, Buffer, Context, GpuError, Kernel, KernelDesc, Recorder, SpecConstant};
use crate::shaders;

pub struct Reconstruct {
    kernel: Kernel,
}

impl Reconstruct {
    pub fn new(ctx: &Context, depth: u32) -> Result<Reconstruct, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc {
                name: "reconstruct",
                spirv: shaders::RECONSTRUCT,
                bindings: &[BindingKind::StorageBuffer; 4],
                push_constant_bytes: 20,
                spec_constants: &[SpecConstant { id: 0, value: /* DEPTH= */ depth }],
            },
        )?;
        Ok(Reconstruct { kernel })
    }

    pub fn record<'a>(&'a self, recorder: &mut Recorder<'a>, deep: &'a DeepBuffer, image: &'a Buffer, background: [f32; 3]) {
        let mut push = [0u32; 5];
        push[..3].copy_from_slice(&background.map(f32::to_bits));
        push[4] = deep.pixels;
        let bindings = [Binding::Buffer(&deep.colour), Binding::Buffer(&deep.meta), Binding::Buffer(&deep.ring), Binding::Buffer(image)];
        recorder.dispatch(&self.kernel, &bindings, bytemuck::bytes_of(&push), [deep.pixels, 1, 1]);
        recorder.barrier_compute_to_compute();
    }
}
