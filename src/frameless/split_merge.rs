//! The `split_merge` stage: carries out min(merges, splits) pairs in O(1) each, keeping the
//! leaf count constant. CPU reference: `reference::tree::update`.

use crate::gpu::{Binding, BindingKind, Context, GpuError, Kernel, KernelDesc, Recorder};
use crate::shaders;
use crate::frameless::tree::TreeBuffers;

/// The `split_merge` stage: its kernel.
pub struct SplitMerge {
    kernel: Kernel,
}

impl SplitMerge {
    /// The stage.
    pub fn new(ctx: &Context) -> Result<SplitMerge, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc { name: "split_merge", spirv: shaders::SPLIT_MERGE, bindings: &[BindingKind::StorageBuffer; 6], push: &[], spec_constants: &[] },
        )?;
        Ok(SplitMerge { kernel })
    }

    /// Records the splits and merges `condition` chose.
    pub fn record<'a>(&'a self, recorder: &mut Recorder<'a>, tree: &'a TreeBuffers) {
        let bindings = [
            Binding::Buffer(&tree.nodes),
            Binding::Buffer(&tree.leaves),
            Binding::Buffer(&tree.header),
            Binding::Buffer(&tree.merge_list),
            Binding::Buffer(&tree.split_list),
            Binding::Buffer(&tree.leaf_state),
        ];
        // One workgroup applies the operations the condition listed.
        recorder.dispatch_groups(&self.kernel, &bindings, &(), [1, 1, 1]);
        recorder.barrier_compute_to_compute();
    }
}
