//! The `condition` stage: which of the lowest leaves merge and which of the highest split.
//! CPU reference: `reference::tree::update`.

use crate::gpu::{Binding, BindingKind, Context, GpuError, Kernel, KernelDesc, Recorder};
use crate::shaders;
use crate::sort::SortBuffers;
use crate::tree::{TreeBuffers, TreeLimits};

pub struct Condition {
    kernel: Kernel,
}

impl Condition {
    pub fn new(ctx: &Context) -> Result<Condition, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc { name: "condition", spirv: shaders::CONDITION, bindings: &[BindingKind::StorageBuffer; 8], push_constant_bytes: 16, spec_constants: &[] },
        )?;
        Ok(Condition { kernel })
    }

    /// Fills the merge and split lists from the sorted leaves.
    pub fn record<'a>(&'a self, recorder: &mut Recorder<'a>, tree: &'a TreeBuffers, sorted: &'a SortBuffers, limits: &TreeLimits) {
        let ops = limits.ops.min(tree.leaf_count / 2);
        if ops == 0 {
            return;
        }
        let push = [tree.leaf_count, ops, limits.min_area, limits.max_area];
        let bindings = [
            Binding::Buffer(&tree.nodes),
            Binding::Buffer(&tree.leaves),
            Binding::Buffer(&sorted.keys),
            Binding::Buffer(&sorted.values),
            Binding::Buffer(&tree.leaf_rank),
            Binding::Buffer(&tree.header),
            Binding::Buffer(&tree.merge_list),
            Binding::Buffer(&tree.split_list),
        ];
        recorder.dispatch(&self.kernel, &bindings, bytemuck::bytes_of(&push), [128, 1, 1]);
        recorder.barrier_compute_to_compute();
    }
}
