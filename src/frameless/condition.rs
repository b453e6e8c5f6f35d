//! The `condition` stage: which of the lowest leaves merge and which of the highest split.
//! CPU reference: `reference::tree::update`.

use crate::gpu::{PushConstants, Binding, BindingKind, Context, GpuError, Kernel, KernelDesc, Recorder};
use crate::shaders;
use crate::frameless::sort::SortBuffers;
use crate::frameless::tree::{TreeBuffers, TreeLimits};

/// The `condition` stage: its kernel and its scan.
pub struct Condition {
    kernel: Kernel,
}

crate::push_constants! {
    /// `Push` of `glsl/condition.comp`.
    pub struct ConditionPush {
        pub leaf_count: u32,
        /// 1 ..= leaf_count / 2.
        pub ops: u32,
        pub min_area: u32,
        pub max_area: u32,
    }
}

impl Condition {
    /// The stage.
    pub fn new(ctx: &Context) -> Result<Condition, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc { name: "condition", spirv: shaders::CONDITION, bindings: &[BindingKind::StorageBuffer; 8], push: ConditionPush::FIELDS, spec_constants: &[] },
        )?;
        Ok(Condition { kernel })
    }

    /// Fills the merge and split lists from the sorted leaves.
    pub fn record<'a>(&'a self, recorder: &mut Recorder<'a>, tree: &'a TreeBuffers, sorted: &'a SortBuffers, limits: &TreeLimits) {
        let ops = limits.ops.min(tree.leaf_count / 2);
        if ops == 0 {
            return;
        }
        let push = ConditionPush { leaf_count: tree.leaf_count, ops, min_area: limits.min_area, max_area: limits.max_area };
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
        // One workgroup takes the whole sorted list.
        recorder.dispatch_groups(&self.kernel, &bindings, &push, [1, 1, 1]);
        recorder.barrier_compute_to_compute();
    }
}
