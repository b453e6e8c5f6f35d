//! The `assess` stage: per-leaf luminance variance of the reconstructed image, written as
//! sort keys; with a temporal weight, plus the leaf's mean squared temporal gradient from the
//! `gradients` stage. CPU reference: `reference::tree::assess`.

use crate::gpu::{PushConstants, Binding, BindingKind, Buffer, Context, GpuError, Kernel, KernelDesc, Recorder, SpecConstant};
use crate::shaders;
use crate::frameless::sort::SortBuffers;
use crate::frameless::tree::{ScoreMode, TreeBuffers};

/// Workgroups `assess` launches at most; each loops over leaves beyond that.
const MAX_GROUPS: u32 = 16384;

/// Most pixels one leaf's score reads in an iteration, whatever the budget (a larger tile is
/// read every stride-th pixel, as a budget would have it): a leaf is one subgroup's, and
/// llvmpipe ends any loop nest of an invocation after 65535 iterations, so that at its
/// narrowest width (4 lanes) a lane may read at most 2^15 pixels.
pub const MAX_EVALUATED: u32 = 4 << 15;

/// The budget `assess` and its reference apply: `budget` (0: every pixel) capped at
/// `MAX_EVALUATED`.
pub fn evaluated_budget(budget: u32) -> u32 {
    if budget == 0 || budget > MAX_EVALUATED {
        MAX_EVALUATED
    } else {
        budget
    }
}

/// Where leaf position 0 enters the sort input in `iteration`: a Fibonacci-hash step, so
/// that among equal scores a different leaf ranks lowest each iteration.
/// The least score (before area weighting) of a leaf whose sample took a missing brick's
/// mean in this iteration (`STREAMED`): what the most varied tile scores, so that the sampler
/// returns there until the brick arrives.
pub const PENDING_SCORE: f64 = crate::shaders::interface::PENDING_SCORE_QUARTERS as f64 / 4.0;

/// Where ties in the leaves' scores start in `iteration` (so that no leaf always wins a tie).
pub fn tie_rotation(iteration: u32, leaf_count: u32) -> u32 {
    iteration.wrapping_mul(0x9E37_79B1) % leaf_count.max(1)
}

/// The `assess` stage: its kernel and what it scores by.
pub struct Assess {
    kernel: Kernel,
    /// The tile score.
    pub mode: ScoreMode,
    /// Weight of the temporal term; 0: not compiled in (`TEMPORAL` off).
    pub temporal: f32,
    /// Count the covered pixels (`COVERED`, for `sampler.ratio_of = "covered"`).
    pub covered: bool,
    /// Leaves pending a streamed brick score at least `PENDING_SCORE` (`STREAMED`).
    pub streamed: bool,
    /// The device's narrowest subgroup: how many leaves a workgroup may score at most.
    min_subgroup_size: u32,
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

/// What `assess` binds, slot by slot: the image (3) is read through its texel view of four
/// words (a pixel a fetch).
const BINDINGS: [BindingKind; 10] = {
    let mut bindings = [BindingKind::StorageBuffer; 10];
    bindings[3] = BindingKind::TexelBuffer4;
    bindings
};

impl Assess {
    /// The stage scoring by `mode`, with the temporal term where `temporal` > 0, the covered pixels counted where `covered`, streamed bricks' means excluded where `streamed`.
    pub fn new(ctx: &Context, mode: ScoreMode, temporal: f32, covered: bool, streamed: bool) -> Result<Assess, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc {
                name: "assess",
                spirv: shaders::ASSESS,
                bindings: &BINDINGS,
                push: AssessPush::FIELDS,
                spec_constants: &[
                    SpecConstant::new("SCORE_MODE", mode.code()),
                    SpecConstant::bool("TEMPORAL", temporal > 0.0),
                    SpecConstant::bool("COVERED", covered),
                    SpecConstant::bool("STREAMED", streamed),
                ],
            },
        )?;
        Ok(Assess { kernel, mode, temporal, covered, streamed, min_subgroup_size: ctx.info().min_subgroup_size })
    }

    /// Scores every leaf from `image` (newest colour per pixel, `width` wide) and, with a
    /// temporal weight, `gradients` (one `PixelGradient` a pixel; any buffer otherwise); at
    /// most `budget` pixels per leaf (0: all), the subsample's phase following `iteration`.
    /// With `covered` compiled in, adds the area of each leaf not known to miss to word 0 of
    /// `covered` (which the caller clears; any buffer otherwise).
    #[allow(clippy::too_many_arguments)]
    pub fn record<'a>(&'a self, recorder: &mut Recorder<'a>, tree: &'a TreeBuffers, image: &'a Buffer, gradients: &'a Buffer, width: u32, iteration: u32, budget: u32, keys: &'a SortBuffers, covered: &'a Buffer) {
        let push = AssessPush { leaf_count: tree.leaf_count, width, iteration, budget: evaluated_budget(budget), rotation: tie_rotation(iteration, tree.leaf_count), temporal: self.temporal };
        let bindings = [
            Binding::Buffer(&tree.nodes),
            Binding::Buffer(&tree.leaves),
            Binding::Buffer(&tree.leaf_state),
            Binding::Buffer(image),
            Binding::Buffer(&tree.leaf_score),
            Binding::Buffer(&keys.keys),
            Binding::Buffer(&keys.values),
            Binding::Buffer(gradients),
            Binding::Buffer(covered),
            Binding::Buffer(&tree.leaf_pending),
        ];
        // One subgroup a leaf: enough workgroups for subgroups of the device's narrowest width
        // (a wider device leaves the surplus groups idle; the kernel loops past MAX_GROUPS).
        let leaves_per_group = (self.kernel.local_size()[0] / self.min_subgroup_size.max(1)).max(1);
        let groups = tree.leaf_count.div_ceil(leaves_per_group).min(MAX_GROUPS);
        recorder.dispatch_groups(&self.kernel, &bindings, &push, [groups, 1, 1]);
        recorder.barrier_compute_to_compute();
    }
}
