//! `#[repr(C)]` mirrors of the structs in `glsl/shared/`, with compile-time size and
//! offset assertions so a field moved on one side fails the build.

use std::mem::{offset_of, size_of};

use bytemuck::{Pod, Zeroable};

/// Mirror of `RaycastParams` in `glsl/shared/raycast_params.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct RaycastParams {
    /// xyz: the eye in voxel space.
    pub eye_voxel: [f32; 4],
    /// xyz: the camera's forward direction (world, unit).
    pub forward: [f32; 4],
    /// xyz: the camera's right (world), scaled by tan(fov/2) x aspect.
    pub right: [f32; 4],
    /// xyz: the camera's up (world), scaled by tan(fov/2).
    pub up: [f32; 4],
    /// xyz: voxels per world unit along each axis.
    pub world_to_voxel: [f32; 4],
    /// xyz: the volume's size in voxels (its box is [0, dims]).
    pub dims: [f32; 4],
    /// xyz: the voxel-space box holding every non-empty macro cell, its low corner.
    pub skip_box_min: [f32; 4],
    /// xyz: its high corner.
    pub skip_box_max: [f32; 4],
    /// rgb: the background colour.
    pub background: [f32; 4],
    /// xyz: the macro-cell grid; w: a macro cell's edge in voxels.
    pub cell_dims: [u32; 4],
    /// x: width, y: height, z: transfer-table entries.
    pub image: [u32; 4],
    /// The sample distance along a ray, world units.
    pub step_world: f32,
    /// Early ray termination once the accumulated opacity reaches it.
    pub ert_threshold: f32,
    /// Transfer-function coordinate = (value - offset) x scale.
    pub value_offset: f32,
    /// See `value_offset`.
    pub value_scale: f32,
    /// Sub-pixel jitter amplitude in pixels, 0 ..= 0.5.
    pub jitter: f32,
    /// Seed of the jitter's hash.
    pub jitter_seed: u32,
    /// Bound on a ray's loop iterations (the lattice's length + 4).
    pub max_steps: u32,
    /// Padding to the std140 size.
    pub pad0: u32,
    /// Sort-last (CLIPPED): xyz the eye in the whole volume's voxel space (as `eye_voxel` is for a
    /// whole volume, so every part computes the same t where a ray crosses a face between
    /// parts); w 1 where the march is clipped to a part, else 0 (what the CPU reference reads).
    pub part_eye: [f32; 4],
    /// xyz: the low corner of the part's box in the whole volume's voxel space.
    pub part_min: [f32; 4],
    /// xyz: its high corner; w: the axes (bit a for axis a) whose high face it shares with
    /// another part (a ray in such a face's plane is the other part's).
    pub part_max: [f32; 4],
}

const _: () = {
    assert!(size_of::<RaycastParams>() == 256);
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
    assert!(offset_of!(RaycastParams, part_eye) == 208);
    assert!(offset_of!(RaycastParams, part_min) == 224);
    assert!(offset_of!(RaycastParams, part_max) == 240);
};

/// Mirror of `TreeNode` in `glsl/shared/tree.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct TreeNode {
    /// x0, y0, x1, y1 (exclusive), in pixels.
    pub bounds: [u32; 4],
    /// The parent's slot (`NONE` for the root).
    pub parent: u32,
    /// The first child's slot (`NONE` for a leaf).
    pub child0: u32,
    /// The second child's slot (`NONE` for a leaf).
    pub child1: u32,
    /// A leaf's position in the leaf array (`NONE` for an inner node).
    pub leaf_pos: u32,
}

/// Mirror of `TreeHeader` in `glsl/shared/tree.glsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct TreeHeader {
    /// The root's slot.
    pub root: u32,
    /// Merges the last `condition` chose.
    pub merge_count: u32,
    /// Splits the last `condition` chose.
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
    /// (g_x, g_y, g_t, luminance of the newest sample).
    pub g: [f32; 4],
    /// (iteration of that sample, 1 once there is one, 0, 0).
    pub history: [u32; 4],
}

impl PixelGradient {
    /// Bytes of one.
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
    /// A ray of the previous view looks along o + p.x a + p.y b (world).
    pub o: [f32; 4],
    /// See `o`.
    pub a: [f32; 4],
    /// See `o`.
    pub b: [f32; 4],
    /// The previous eye from the current one (world).
    pub delta: [f32; 4],
    /// A point at distance d lands at q.xy / q.z, q = c + (d / |dir|) (e0 + p.x e1 + p.y e2).
    pub c: [f32; 4],
    /// See `c`.
    pub e0: [f32; 4],
    /// See `c`.
    pub e1: [f32; 4],
    /// See `c`.
    pub e2: [f32; 4],
    /// x: width, y: height.
    pub image: [u32; 4],
}

const _: () = {
    assert!(size_of::<WarpParams>() == 144);
    assert!(offset_of!(WarpParams, delta) == 48);
    assert!(offset_of!(WarpParams, e2) == 112);
    assert!(offset_of!(WarpParams, image) == 128);
};
