//! The `allocate` stage (`sampler.allocation = "score"`, beyond the thesis, which gives every
//! leaf the same share): how many of an iteration's runs of coherent sampling each leaf
//! gets, a quarter spread evenly and the rest by the leaves' scores from the last `assess`
//! (see `glsl/allocate.comp`). Dispatched before `sample`, only when asked for. CPU
//! reference: `reference::allocate`.

use crate::gpu::{Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, PushConstants, Recorder};
use crate::shaders;
use crate::frameless::tree::TreeBuffers;

/// Percent of the runs spread evenly over the leaves (`glsl/shared/interface.glsl`).
pub use crate::shaders::interface::ALLOCATION_FLOOR_PERCENT;

crate::push_constants! {
    /// `Push` of `glsl/allocate.comp`.
    pub struct AllocatePush {
        pub leaf_count: u32,
        pub runs: u32,
        /// In [0, 1): where the systematic rounding of the shares starts.
        pub phase: f32,
    }
}

/// The `allocate` stage: its kernel and the first run of each leaf.
pub struct Allocate {
    kernel: Kernel,
    /// The first run of each leaf, and `runs` after the last (leaves + 1 words).
    pub run_start: Buffer,
}

/// The phase of iteration `iteration`'s rounding: the golden-ratio sequence, so that over
/// the iterations every leaf's fraction of a run becomes a run as often as it should.
pub fn phase(iteration: u32) -> f32 {
    ((iteration as f64 * 0.618_033_988_749_894_9).fract()) as f32
}

/// The runs of coherent sampling a dispatch of `samples` makes (`reference::sample::choose`).
pub fn runs_of(samples: u32, workgroup: u32, lanes: u32) -> u32 {
    samples.div_ceil(workgroup) * workgroup.div_ceil(lanes)
}

impl Allocate {
    /// The stage for `leaves` leaves.
    pub fn new(ctx: &Context, leaves: u32) -> Result<Allocate, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc { name: "allocate", spirv: shaders::ALLOCATE, bindings: &[BindingKind::StorageBuffer; 2], push: AllocatePush::FIELDS, spec_constants: &[] },
        )?;
        Ok(Allocate { kernel, run_start: Buffer::new(ctx, "allocate.run_start", (leaves as u64 + 1) * 4, BufferUsage::Storage)? })
    }

    /// Shares `runs` runs among the tree's leaves by their scores for `iteration`.
    pub fn record<'a>(&'a self, recorder: &mut Recorder<'a>, tree: &'a TreeBuffers, runs: u32, iteration: u32) {
        let push = AllocatePush { leaf_count: tree.leaf_count, runs, phase: phase(iteration) };
        recorder.dispatch_groups(&self.kernel, &[Binding::Buffer(&tree.leaf_score), Binding::Buffer(&self.run_start)], &push, [1, 1, 1]);
        recorder.barrier_compute_to_compute();
    }
}
