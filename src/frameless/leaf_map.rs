//! The `leaf_map` stage: the node slot of every pixel's leaf, painted tile by tile (a
//! workgroup per leaf, more for large images, each taking every so many rows), so that the per-pixel readers of the tree, the adaptive filters and
//! the `hit` filter, find a pixel's leaf with one load instead of a root-to-leaf walk each
//! (beyond the thesis). Kernel `glsl/leaf_map.comp`; CPU reference `reference::tree::leaf_map`.
//! Dispatched only when a filter that reads it is compiled in.

use crate::gpu::{PushConstants, Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, Recorder};
use crate::shaders;
use crate::frameless::tree::TreeBuffers;

/// The kernel and the map it paints (a u32 node slot per pixel, row by row).
pub struct LeafMap {
    kernel: Kernel,
    /// The map: each pixel's leaf node slot.
    pub map: Buffer,
    width: u32,
    pixels: usize,
    /// Workgroups per leaf, each painting every `row_groups`-th row of the tile.
    row_groups: u32,
}

crate::push_constants! {
    /// `Push` of `glsl/leaf_map.comp`.
    pub struct LeafMapPush {
        pub width: u32,
    }
}

impl LeafMap {
    /// The stage for a `width` x `height` image.
    pub fn new(ctx: &Context, width: u32, height: u32) -> Result<LeafMap, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc { name: "leaf_map", spirv: shaders::LEAF_MAP, bindings: &[BindingKind::StorageBuffer; 3], push: LeafMapPush::FIELDS, spec_constants: &[] },
        )?;
        let map = Buffer::new(ctx, "leaf_map.map", width as u64 * height as u64 * 4, BufferUsage::Storage)?;
        // A tile of the whole image costs an invocation about (rows / groups) x (columns / 64 +
        // 2) loop iterations: keep that within 2^15 (llvmpipe ends a loop after 65535).
        let per_row = (width as u64).div_ceil(kernel.local_size()[0] as u64) + 2;
        let row_groups = (height as u64 * per_row).div_ceil(1 << 15).max(1) as u32;
        Ok(LeafMap { kernel, map, width, pixels: width as usize * height as usize, row_groups })
    }

    /// Paints the map from the tree as it is now.
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, tree: &'a TreeBuffers) {
        let bindings = [Binding::Buffer(&tree.nodes), Binding::Buffer(&tree.leaves), Binding::Buffer(&self.map)];
        // `row_groups` workgroups per leaf position.
        r.dispatch_groups(&self.kernel, &bindings, &LeafMapPush { width: self.width }, [tree.leaf_count, self.row_groups, 1]);
        r.barrier_compute_to_compute();
    }

    /// The map as it is on the GPU now (a readback, for tests).
    pub fn download(&self, ctx: &Context) -> Result<Vec<u32>, GpuError> {
        Ok(bytemuck::pod_collect_to_vec(&self.map.download(ctx)?[..self.pixels * 4]))
    }
}
