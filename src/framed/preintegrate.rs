//! The `preintegrate` stage: the pre-integrated transfer-function table
//! (`raycast.classification = preintegrated`): N x N entries, the colour (premultiplied) and
//! opacity of a ray segment of one step whose value moves linearly from one entry of the 1-D
//! table to another, built on the GPU from the 1-D table once a renderer is made (it depends
//! on the transfer function and the step only), and read by the march in place of the 1-D
//! table, bilinearly between entries. Kernel `glsl/preintegrate.comp`; CPU reference
//! `reference::preintegrate` (f64).

use crate::gpu::{Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, PushConstants, Recorder, StageTimes};
use crate::shaders;

/// Entries a side of the pre-integrated table (the 1-D table it is built from has as many):
/// 256 x 256 entries of four f32, 1 MiB (the 1-D table's 1024 squared would be 16 MiB, and the
/// march's lookups would spread over all of it).
pub const PREINTEGRATED_ENTRIES: usize = 256;

crate::push_constants! {
    /// `Push` of `glsl/preintegrate.comp`.
    pub struct PreintegratePush {
        pub entries: u32,
        pub step: f32,
    }
}

/// The table of `tf` (its 1-D table: RGB and opacity per voxel length, `TransferFunction::lut`
/// at a step of one voxel) for a step of `step_voxels`, built on the device: the table (N x N
/// texels of four f32, front-major) and the stage's GPU time.
pub fn preintegrate(ctx: &Context, tf: &[[f32; 4]], step_voxels: f64) -> Result<(Buffer, StageTimes), GpuError> {
    let n = tf.len();
    if !(2..=4096).contains(&n) {
        return Err(GpuError::Unsupported(format!("a pre-integrated table of {n} entries a side (2 to 4096)")));
    }
    let kernel = Kernel::new(ctx, &KernelDesc { name: "preintegrate", spirv: shaders::PREINTEGRATE, bindings: &[BindingKind::StorageBuffer, BindingKind::StorageBuffer], push: PreintegratePush::FIELDS, spec_constants: &[] })?;
    let input = Buffer::with_data(ctx, "preintegrate.tf", bytemuck::cast_slice(tf))?;
    let table = Buffer::new(ctx, "preintegrate.table", (n * n * 16) as u64, BufferUsage::Storage)?;
    if !table.has_texel_view_of(4) {
        return Err(GpuError::Unsupported(format!("the pre-integrated table's {} texels exceed maxTexelBufferElements ({})", n * n, ctx.info().max_texel_buffer_elements)));
    }
    let push = PreintegratePush { entries: n as u32, step: step_voxels as f32 };
    let mut recorder = Recorder::new(ctx, "preintegrate")?;
    recorder.scope("preintegrate", |r| {
        r.dispatch(&kernel, &[Binding::Buffer(&input), Binding::Buffer(&table)], &push, [(n * n) as u32, 1, 1]);
        r.barrier_compute_to_compute();
    });
    let times = recorder.submit()?;
    Ok((table, times))
}

/// The table's entries on the host (what the CPU reference of the march is fed).
pub fn read_table(ctx: &Context, table: &Buffer) -> Result<Vec<[f32; 4]>, GpuError> {
    Ok(bytemuck::pod_collect_to_vec(&table.download(ctx)?))
}
