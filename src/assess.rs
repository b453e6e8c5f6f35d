//! The `assess` stage: per-leaf luminance variance of the reconstructed image, written as
//! sort keys; with a temporal weight, plus the leaf's mean squared temporal gradient from the
//! `gradients` stage. CPU reference: `reference::tree::assess`.

use crate::gpu::{PushConstants, Binding, BindingKind, Buffer, Context, GpuError, Kernel, KernelDesc, Recorder, SpecConstant};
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
    /// Weight of the temporal term; 0: not compiled in (`TEMPORAL` off).
    pub temporal: f32,
}

crate::push_constants! {
    /// `Push` of `glsl/assess.comp`.
    pub struct AssessPush {
        pub leaf_count: u32,
        pub width: u32,
        pub iteration: u32,
        /// Most pixels evaluated per leaf and iteration; 0 = all.
        pub budget: u32,
        /// Leaf position p goes to sort input (p + rotation) % leaf_count.
        pub rotation: u32,
        /// Weight of the temporal term (read only with TEMPORAL).
        pub temporal: f32,
    }
}

/// What `assess` binds, slot by slot: the image (3) is read through its texel view.
const BINDINGS: [BindingKind; 8] = {
    let mut bindings = [BindingKind::StorageBuffer; 8];
    bindings[3] = BindingKind::TexelBuffer;
    bindings
};

impl Assess {
    pub fn new(ctx: &Context, mode: ScoreMode, temporal: f32) -> Result<Assess, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc {
                name: "assess",
                spirv: shaders::ASSESS,
                bindings: &BINDINGS,
                push: AssessPush::FIELDS,
                spec_constants: &[SpecConstant { id: 0, value: /* SCORE_MODE= */ mode as u32 }, SpecConstant::bool(1, /* TEMPORAL= */ temporal > 0.0)],
            },
        )?;
        Ok(Assess { kernel, mode, temporal })
    }

    /// Scores every leaf from `image` (newest colour per pixel, `width` wide) and, with a
    /// temporal weight, `gradients` (one `PixelGradient` a pixel; any buffer otherwise); at
    /// most `budget` pixels per leaf (0: all), the subsample's phase following `iteration`.
    #[allow(clippy::too_many_arguments)]
    pub fn record<'a>(&'a self, recorder: &mut Recorder<'a>, tree: &'a TreeBuffers, image: &'a Buffer, gradients: &'a Buffer, width: u32, iteration: u32, budget: u32, keys: &'a SortBuffers) {
        let push = AssessPush { leaf_count: tree.leaf_count, width, iteration, budget, rotation: tie_rotation(iteration, tree.leaf_count), temporal: self.temporal };
        let bindings = [
            Binding::Buffer(&tree.nodes),
            Binding::Buffer(&tree.leaves),
            Binding::Buffer(&tree.leaf_state),
            Binding::Buffer(image),
            Binding::Buffer(&tree.leaf_score),
            Binding::Buffer(&keys.keys),
            Binding::Buffer(&keys.values),
            Binding::Buffer(gradients),
        ];
        let groups = tree.leaf_count.min(MAX_GROUPS);
        recorder.dispatch_groups(&self.kernel, &bindings, &push, [groups, 1, 1]);
        recorder.barrier_compute_to_compute();
    }
}
