//! `#[repr(C)]` mirrors of the structs in `glsl/shared/`, with compile-time size and
//! offset assertions so a field moved on one side fails the build.

use std::mem::{offset_of, size_of};

use bytemuck::{Pod, Zeroable};

/// Mirror of `RaycastParams` in `glsl/shared/raycast_params.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct RaycastParams {
    pub eye_voxel: [f32; 4],
    pub forward: [f32; 4],
    pub right: [f32; 4],
    pub up: [f32; 4],
    pub world_to_voxel: [f32; 4],
    pub dims: [f32; 4],
    pub skip_box_min: [f32; 4],
    pub skip_box_max: [f32; 4],
    pub background: [f32; 4],
    pub cell_dims: [u32; 4],
    pub image: [u32; 4],
    pub step_world: f32,
    pub ert_threshold: f32,
    pub value_offset: f32,
    pub value_scale: f32,
    pub jitter: f32,
    pub jitter_seed: u32,
    pub max_steps: u32,
    pub pad0: u32,
}

const _: () = {
    assert!(size_of::<RaycastParams>() == 208);
    assert!(offset_of!(RaycastParams, eye_voxel) == 0);
    assert!(offset_of!(RaycastParams, forward) == 16);
    assert!(offset_of!(RaycastParams, right) == 32);
    assert!(offset_of!(RaycastParams, up) == 48);
    assert!(offset_of!(RaycastParams, world_to_voxel) == 64);
    assert!(offset_of!(RaycastParams, dims) == 80);
    assert!(offset_of!(RaycastParams, skip_box_min) == 96);
    assert!(offset_of!(RaycastParams, skip_box_max) == 112);
    assert!(offset_of!(RaycastParams, background) == 128);
    assert!(offset_of!(RaycastParams, cell_dims) == 144);
    assert!(offset_of!(RaycastParams, image) == 160);
    assert!(offset_of!(RaycastParams, step_world) == 176);
    assert!(offset_of!(RaycastParams, ert_threshold) == 180);
    assert!(offset_of!(RaycastParams, value_offset) == 184);
    assert!(offset_of!(RaycastParams, value_scale) == 188);
    assert!(offset_of!(RaycastParams, jitter) == 192);
    assert!(offset_of!(RaycastParams, jitter_seed) == 196);
    assert!(offset_of!(RaycastParams, max_steps) == 200);
    assert!(offset_of!(RaycastParams, pad0) == 204);
};

/// Mirror of `TreeNode` in `glsl/shared/tree.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct TreeNode {
    /// x0, y0, x1, y1 (exclusive), in pixels.
    pub bounds: [u32; 4],
    pub parent: u32,
    pub child0: u32,
    pub child1: u32,
    pub leaf_pos: u32,
}

/// Mirror of `TreeHeader` in `glsl/shared/tree.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct TreeHeader {
    pub root: u32,
    pub merge_count: u32,
    pub split_count: u32,
    /// Merge-and-split pairs carried out since the tree was built (wrapping): every update,
    /// the loop's and predictive tiling's.
    pub pairs_made: u32,
}

const _: () = {
    assert!(size_of::<TreeNode>() == 4 * crate::shaders::interface::TREE_NODE_WORDS as usize);
    assert!(offset_of!(TreeNode, bounds) == 0);
    assert!(offset_of!(TreeNode, parent) == 16);
    assert!(offset_of!(TreeNode, child0) == 20);
    assert!(offset_of!(TreeNode, child1) == 24);
    assert!(offset_of!(TreeNode, leaf_pos) == 28);
    assert!(size_of::<TreeHeader>() == 16);
    assert!(offset_of!(TreeHeader, root) == 0);
    assert!(offset_of!(TreeHeader, merge_count) == 4);
    assert!(offset_of!(TreeHeader, split_count) == 8);
    assert!(offset_of!(TreeHeader, pairs_made) == 12);
};

/// Per pixel, as `glsl/gradients.comp` keeps it (`PixelGradient` in `glsl/shared/interface.glsl`): `g` = (g_x, g_y, g_t, luminance of the
/// newest sample), `history` = (iteration of that sample, 1 once there is one, 0, 0).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PixelGradient {
    pub g: [f32; 4],
    pub history: [u32; 4],
}

impl PixelGradient {
    pub const BYTES: u64 = std::mem::size_of::<PixelGradient>() as u64;
}

const _: () = {
    assert!(size_of::<PixelGradient>() == 32);
    assert!(offset_of!(PixelGradient, g) == 0);
    assert!(offset_of!(PixelGradient, history) == 16);
};

/// Mirror of `WarpParams` in `glsl/shared/interface.glsl`: how `reproject` maps a sample of
/// the previous view into the current one (`reproject::WarpParams::between`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct WarpParams {
    pub o: [f32; 4],
    pub a: [f32; 4],
    pub b: [f32; 4],
    pub delta: [f32; 4],
    pub c: [f32; 4],
    pub e0: [f32; 4],
    pub e1: [f32; 4],
    pub e2: [f32; 4],
    pub image: [u32; 4],
}

const _: () = {
    assert!(size_of::<WarpParams>() == 144);
    assert!(offset_of!(WarpParams, delta) == 48);
    assert!(offset_of!(WarpParams, e2) == 112);
    assert!(offset_of!(WarpParams, image) == 128);
};
