//! The `assess` stage: per-leaf luminance variance of the reconstructed image, written as
//! sort keys. CPU reference: `reference::tree::assess`.

use crate::gpu::{Binding, BindingKind, Buffer, Context, GpuError, Kernel, KernelDesc, Recorder, SpecConstant};
use crate::shaders;
use crate::sort::SortBuffers;
use crate::tree::{ScoreMode, TreeBuffers};

/// Workgroups `assess` launches at most; each loops over leaves beyond that.
const MAX_GROUPS: u32 = 16384;

/// Where leaf position 0 enters the sort input in `iteration`: a Fibonacci-hash step, so
/// that among equal scores a different leaf ranks lowest each iteration.
pub fn tie_rotation(iteration: u32, leaf_count: u32) -> u32 {
    iteration.wrapping_mul(0x9E37_79B1) % leaf_count.max(1)
}

pub struct Assess {
    kernel: Kernel,
    pub mode: ScoreMode,
}

impl Assess {
    pub fn new(ctx: &Context, mode: ScoreMode) -> Result<Assess, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc {
                name: "assess",
                spirv: shaders::ASSESS,
                bindings: &[BindingKind::StorageBuffer; 7],
                push_constant_bytes: 20,
                spec_constants: &[SpecConstant { id: 0, value: /* SCORE_MODE= */ mode as u32 }],
            },
        )?;
        Ok(Assess { kernel, mode })
    }

    /// Scores every leaf from `image` (newest colour per pixel, `width` wide); at most
    /// `budget` pixels per leaf (0: all), the subsample's phase following `iteration`.
    pub fn record<'a>(&'a self, recorder: &mut Recorder<'a>, tree: &'a TreeBuffers, image: &'a Buffer, width: u32, iteration: u32, budget: u32, keys: &'a SortBuffers) {
        let push = [tree.leaf_count, width, iteration, budget, tie_rotation(iteration, tree.leaf_count)];
        let bindings = [
            Binding::Buffer(&tree.nodes),
            Binding::Buffer(&tree.leaves),
            Binding::Buffer(&tree.leaf_state),
            Binding::Buffer(image),
            Binding::Buffer(&tree.leaf_score),
            Binding::Buffer(&keys.keys),
            Binding::Buffer(&keys.values),
        ];
        let groups = tree.leaf_count.min(MAX_GROUPS);
        recorder.dispatch(&self.kernel, &bindings, bytemuck::bytes_of(&push), [groups * 64, 1, 1]);
        recorder.barrier_compute_to_compute();
    }
}
