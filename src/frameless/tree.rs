//! The 2-d tree that tiles the image (thesis 3.2.1): the plain-data tree with its initial
//! build and invariants, and its GPU buffers. The stages that change it are `assess`,
//! `sort`, `condition` and `split_merge`.

use crate::gpu::{Buffer, BufferUsage, Context, GpuError};
use crate::types::{TreeHeader, TreeNode};

/// No node, and the leaf states of the hit test (thesis 3.3.2; see `HitTest`) in atomicMax
/// order: `glsl/shared/interface.glsl`.
pub use crate::shaders::interface::{LEAF_HIT, LEAF_MISS, LEAF_UNDEFINED, NONE};

pub use crate::data::settings::{HitStates, HitTest, ScoreMode};

/// Size limits and the number of leaves examined per iteration for each operation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TreeLimits {
    /// Smallest tile a split may create, in pixels.
    pub min_area: u32,
    /// Largest tile a merge may create, in pixels.
    pub max_area: u32,
    /// At most this many merge-and-split pairs per update.
    pub ops: u32,
}

/// Most updates predictive tiling makes of the tree toward a new view (`TreeLimits::for_motion`).
pub const MAX_PREDICT_ROUNDS: u32 = 8;

impl TreeLimits {
    /// Defaults after the thesis (3.2.4): with t = samples / L, a tile of t pixels is the
    /// smallest that may still be split (so the children are at least t/2). Requiring children
    /// of t would forbid every split of a balanced tiling at sample ratios above 1/2, and
    /// merges only happen paired with splits. No upper limit; x = L/32.
    pub fn for_budget(width: u32, height: u32, leaves: u32, samples: u32) -> TreeLimits {
        TreeLimits {
            min_area: (samples / leaves.max(1) / 2).max(1),
            max_area: width * height,
            ops: (leaves / 32).clamp(1, (leaves / 2).max(1)),
        }
    }

    /// How predictive tiling updates the tree toward a view whose content moved `moved`
    /// pixels (`Camera::screen_motion`), in a `width` x `height` image tiled by `leaves`:
    /// the number of updates and their limits. A move within the mean tile's side: one update
    /// at the loop's limits. Further, m tile sides: every tile of the old view may be in the
    /// wrong place, and a tile reaches a new size by one split or merge a level (two levels
    /// halve its side), so 1 + 2 ceil(log2 m) updates (at most `MAX_PREDICT_ROUNDS`), each
    /// with ceil(m) times the pairs (at most a quarter of the leaves).
    pub fn for_motion(&self, moved: f64, width: u32, height: u32, leaves: u32) -> (u32, TreeLimits) {
        let tile = (width as f64 * height as f64 / leaves.max(1) as f64).sqrt();
        let m = moved / tile;
        if !(m > 1.0) {
            return (1, *self);
        }
        let rounds = if m.is_finite() { (1 + 2 * m.log2().ceil() as u32).min(MAX_PREDICT_ROUNDS) } else { MAX_PREDICT_ROUNDS };
        let most = (leaves / 4).max(self.ops);
        let ops = if m.is_finite() { (self.ops as f64 * m.ceil()).min(most as f64) as u32 } else { most };
        (rounds, TreeLimits { ops, ..*self })
    }
}

/// Halves the longer side (x on ties); `None` when that side is a single pixel.
pub fn split_bounds(b: [u32; 4]) -> Option<([u32; 4], [u32; 4])> {
    let (w, h) = (b[2] - b[0], b[3] - b[1]);
    if w >= h {
        (w >= 2).then(|| {
            let mid = b[0] + w / 2;
            ([b[0], b[1], mid, b[3]], [mid, b[1], b[2], b[3]])
        })
    } else {
        (h >= 2).then(|| {
            let mid = b[1] + h / 2;
            ([b[0], b[1], b[2], mid], [b[0], mid, b[2], b[3]])
        })
    }
}

/// Pixels of the bounds x0, y0, x1, y1 (exclusive).
pub fn area(b: [u32; 4]) -> u32 {
    (b[2] - b[0]) * (b[3] - b[1])
}

/// The tree as plain data, laid out exactly as on the GPU.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Tree {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// The node pool.
    pub nodes: Vec<TreeNode>,
    /// Node slot of each leaf position.
    pub leaves: Vec<u32>,
    /// The root's slot.
    pub root: u32,
    /// Hit state per leaf position.
    pub leaf_state: Vec<u32>,
}

impl Tree {
    /// A balanced tiling of `width` x `height` with `leaf_count` leaves, splitting leaves
    /// breadth first; 2L - 1 node slots.
    pub fn build(width: u32, height: u32, leaf_count: u32) -> Result<Tree, String> {
        if width == 0 || height == 0 {
            return Err("the image must be at least 1x1 pixels".into());
        }
        if leaf_count == 0 || leaf_count as u64 > width as u64 * height as u64 {
            return Err(format!("{leaf_count} leaves cannot tile a {width}x{height} image: use 1 .. {} leaves", width as u64 * height as u64));
        }
        let leaf = |bounds, parent, leaf_pos| TreeNode { bounds, parent, child0: NONE, child1: NONE, leaf_pos };
        let mut nodes = vec![leaf([0, 0, width, height], NONE, 0)];
        let mut leaves = vec![0u32];
        // Breadth first: split leaves in the order they were made, so the tiling is balanced.
        let mut queue = std::collections::VecDeque::from([0usize]);
        while leaves.len() < leaf_count as usize {
            let Some(position) = queue.pop_front() else {
                return Err(format!("{leaf_count} leaves cannot tile a {width}x{height} image"));
            };
            let slot = leaves[position];
            let Some((first, second)) = split_bounds(nodes[slot as usize].bounds) else { continue };
            let (a, b) = (nodes.len() as u32, nodes.len() as u32 + 1);
            let new_position = leaves.len();
            nodes.push(leaf(first, slot, position as u32));
            nodes.push(leaf(second, slot, new_position as u32));
            let n = &mut nodes[slot as usize];
            n.child0 = a;
            n.child1 = b;
            n.leaf_pos = NONE;
            leaves[position] = a;
            leaves.push(b);
            queue.push_back(position);
            queue.push_back(new_position);
        }
        let count = leaves.len();
        Ok(Tree { width, height, nodes, leaves, root: 0, leaf_state: vec![LEAF_UNDEFINED; count] })
    }

    /// The tiling's error on `framed`: the mean squared RGB error of showing each tile as its mean
    /// colour, the variance the tiles leave unresolved (each tile's variance weighted by its area,
    /// the thesis' weighted score, summed and divided by the pixels). A tiling that puts its small
    /// tiles where the image varies has a small one; right after the image moves it is large.
    pub fn tiling_error(&self, framed: &[[f32; 4]]) -> f64 {
        let mut total = 0.0;
        for &slot in &self.leaves {
            let b = self.nodes[slot as usize].bounds;
            let (mut sum, mut squares, mut n) = ([0.0f64; 3], 0.0f64, 0.0f64);
            for y in b[1]..b[3] {
                for c in &framed[(y * self.width + b[0]) as usize..(y * self.width + b[2]) as usize] {
                    for k in 0..3 {
                        sum[k] += c[k] as f64;
                        squares += c[k] as f64 * c[k] as f64;
                    }
                    n += 1.0;
                }
            }
            if n > 0.0 {
                // Sum of squares about the mean, channel by channel (f64: no cancellation to fear
                // at these sizes and values in [0, 1]).
                total += (squares - sum.iter().map(|s| s * s).sum::<f64>() / n).max(0.0);
            }
        }
        total / (3.0 * (self.width * self.height) as f64)
    }
}

/// What `sample` reads of the tree: its nodes, leaf array, header and the leaves' hit states.
/// In a sort-first run the display rank sends it to every other rank after each iteration's
/// update (`distributed::sort_first`), so that all sample the same tiles.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TreeState {
    /// The node pool (2L - 1 slots).
    pub nodes: Vec<TreeNode>,
    /// Node slot of each leaf position.
    pub leaves: Vec<u32>,
    /// The `TreeHeader` (its root).
    pub header: TreeHeader,
    /// Hit state per leaf position.
    pub leaf_state: Vec<u32>,
}

impl TreeState {
    /// Bytes of the state of a tree of `leaf_count` leaves.
    pub fn bytes_for(leaf_count: u32) -> usize {
        let n = leaf_count as usize;
        (2 * n - 1) * 32 + n * 4 + 16 + n * 4
    }

    /// The state as bytes: nodes, leaves, header, hit states.
    pub fn to_bytes(&self) -> Vec<u8> {
        [bytemuck::cast_slice(&self.nodes), bytemuck::cast_slice(&self.leaves), bytemuck::bytes_of(&self.header), bytemuck::cast_slice(&self.leaf_state)].concat()
    }

    /// The state of a tree of `leaf_count` leaves from `to_bytes`' bytes.
    pub fn from_bytes(bytes: &[u8], leaf_count: u32) -> Result<TreeState, String> {
        let n = leaf_count as usize;
        if n == 0 || bytes.len() != TreeState::bytes_for(leaf_count) {
            return Err(format!("a tree state of {} bytes is not one of {leaf_count} leaves ({} bytes)", bytes.len(), if n == 0 { 0 } else { TreeState::bytes_for(leaf_count) }));
        }
        let (nodes, rest) = bytes.split_at((2 * n - 1) * 32);
        let (leaves, rest) = rest.split_at(n * 4);
        let (header, leaf_state) = rest.split_at(16);
        Ok(TreeState { nodes: bytemuck::pod_collect_to_vec(nodes), leaves: bytemuck::pod_collect_to_vec(leaves), header: bytemuck::pod_read_unaligned(header), leaf_state: bytemuck::pod_collect_to_vec(leaf_state) })
    }

    /// The leaf positions in depth-first order from the root (first child first): neighbours
    /// in this order are neighbours on screen, and a run of them is a union of subtrees. An
    /// error where the nodes do not form a tree over every leaf once.
    pub fn leaves_depth_first(&self) -> Result<Vec<u32>, String> {
        let mut order = Vec::with_capacity(self.leaves.len());
        let mut stack = vec![self.header.root];
        let mut visited = 0usize;
        while let Some(slot) = stack.pop() {
            visited += 1;
            let node = self.nodes.get(slot as usize).filter(|_| visited <= self.nodes.len()).ok_or_else(|| format!("tree node {slot} is not in the pool of {} (or the nodes loop)", self.nodes.len()))?;
            if node.child0 == NONE {
                order.push(node.leaf_pos);
            } else {
                stack.push(node.child1);
                stack.push(node.child0);
            }
        }
        let mut seen = vec![false; self.leaves.len()];
        for &p in &order {
            match seen.get_mut(p as usize) {
                Some(s) if !*s => *s = true,
                _ => return Err(format!("leaf position {p} is out of range or reached twice")),
            }
        }
        if order.len() != self.leaves.len() {
            return Err(format!("{} of {} leaves reached from the root", order.len(), self.leaves.len()));
        }
        Ok(order)
    }
}

/// The tree on the GPU, with the per-leaf arrays and the lists `condition` fills.
pub struct TreeBuffers {
    /// The node pool.
    pub nodes: Buffer,
    /// Each leaf position's node slot.
    pub leaves: Buffer,
    /// The `TreeHeader`.
    pub header: Buffer,
    /// Each leaf's hit state.
    pub leaf_state: Buffer,
    /// Each leaf's score.
    pub leaf_score: Buffer,
    /// The leaves ranked by score (the sort's output).
    pub leaf_rank: Buffer,
    /// The merges `condition` chose.
    pub merge_list: Buffer,
    /// The splits `condition` chose.
    pub split_list: Buffer,
    /// Per leaf position: the iteration + 1 in which a sample of the leaf took a streamed
    /// brick's mean (`sample` writes it, `assess` reads it; 0 at first).
    pub leaf_pending: Buffer,
    /// Leaves.
    pub leaf_count: u32,
}

impl TreeBuffers {
    /// `tree` on the device.
    pub fn new(ctx: &Context, tree: &Tree) -> Result<TreeBuffers, GpuError> {
        let leaf_count = tree.leaves.len() as u32;
        let per_leaf = leaf_count as u64 * 4;
        let buffers = TreeBuffers {
            nodes: Buffer::new(ctx, "tree.nodes", (2 * leaf_count as u64) * 32, BufferUsage::Storage)?,
            leaves: Buffer::new(ctx, "tree.leaves", per_leaf, BufferUsage::Storage)?,
            header: Buffer::new(ctx, "tree.header", 16, BufferUsage::Storage)?,
            leaf_state: Buffer::new(ctx, "tree.leaf_state", per_leaf, BufferUsage::Storage)?,
            leaf_score: Buffer::new(ctx, "tree.leaf_score", per_leaf, BufferUsage::Storage)?,
            leaf_rank: Buffer::new(ctx, "tree.leaf_rank", per_leaf, BufferUsage::Storage)?,
            merge_list: Buffer::new(ctx, "tree.merge_list", per_leaf, BufferUsage::Storage)?,
            split_list: Buffer::new(ctx, "tree.split_list", per_leaf, BufferUsage::Storage)?,
            leaf_pending: Buffer::new(ctx, "tree.leaf_pending", per_leaf, BufferUsage::Storage)?,
            leaf_count,
        };
        buffers.upload(ctx, tree)?;
        Ok(buffers)
    }

    /// Replaces the GPU tree with `tree` (same leaf count).
    pub fn upload(&self, ctx: &Context, tree: &Tree) -> Result<(), GpuError> {
        self.nodes.upload(ctx, bytemuck::cast_slice(&tree.nodes))?;
        self.leaves.upload(ctx, bytemuck::cast_slice(&tree.leaves))?;
        self.leaf_state.upload(ctx, bytemuck::cast_slice(&tree.leaf_state))?;
        // No score yet (what `allocate` reads before the first `assess`).
        self.leaf_score.upload(ctx, &vec![0u8; tree.leaves.len() * 4])?;
        self.leaf_pending.upload(ctx, &vec![0u8; tree.leaves.len() * 4])?;
        let header = TreeHeader { root: tree.root, ..TreeHeader::default() };
        self.header.upload(ctx, bytemuck::bytes_of(&header))
    }

    /// Reads what `sample` reads of the tree back (`TreeState`; the sort-first display rank),
    /// in one submission.
    pub fn download_state(&self, ctx: &Context) -> Result<TreeState, GpuError> {
        let n = self.leaf_count as u64;
        let parts = Buffer::download_many(ctx, &[(&self.nodes, (2 * n - 1) * 32), (&self.leaves, n * 4), (&self.header, 16), (&self.leaf_state, n * 4)])?;
        Ok(TreeState { nodes: bytemuck::pod_collect_to_vec(&parts[0]), leaves: bytemuck::pod_collect_to_vec(&parts[1]), header: bytemuck::pod_read_unaligned(&parts[2]), leaf_state: bytemuck::pod_collect_to_vec(&parts[3]) })
    }

    /// Replaces what `sample` reads of the tree with `state` (the sort-first ranks that sample
    /// for the display rank), in one submission; an error where its leaf count differs.
    pub fn upload_state(&self, ctx: &Context, state: &TreeState) -> Result<(), GpuError> {
        let n = self.leaf_count as usize;
        if state.leaves.len() != n || state.leaf_state.len() != n || state.nodes.len() != 2 * n - 1 {
            return Err(GpuError::Interface { kernel: "tree".into(), problem: format!("a tree state of {} leaves for a tree of {n}", state.leaves.len()) });
        }
        Buffer::upload_many(ctx, &[(&self.nodes, bytemuck::cast_slice(&state.nodes)), (&self.leaves, bytemuck::cast_slice(&state.leaves)), (&self.header, bytemuck::bytes_of(&state.header)), (&self.leaf_state, bytemuck::cast_slice(&state.leaf_state))])
    }

    /// Reads the GPU tree back (tests and debugging only, never inside the frame loop).
    pub fn download(&self, ctx: &Context, width: u32, height: u32) -> Result<(Tree, TreeHeader), GpuError> {
        let n = self.leaf_count as usize;
        let nodes: Vec<TreeNode> = bytemuck::pod_collect_to_vec(&self.nodes.download(ctx)?[..(2 * n - 1) * 32]);
        let leaves: Vec<u32> = bytemuck::pod_collect_to_vec(&self.leaves.download(ctx)?[..n * 4]);
        let leaf_state: Vec<u32> = bytemuck::pod_collect_to_vec(&self.leaf_state.download(ctx)?[..n * 4]);
        let header: TreeHeader = bytemuck::pod_read_unaligned(&self.header.download(ctx)?[..16]);
        Ok((Tree { width, height, nodes, leaves, root: header.root, leaf_state }, header))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prediction_updates_more_the_further_the_view_moved() {
        let limits = TreeLimits { min_area: 3, max_area: 192 * 144, ops: 32 };
        // 1024 leaves of 27 pixels: a tile side of 5.2 pixels.
        let plan = |moved: f64| limits.for_motion(moved, 192, 144, 1024);
        assert_eq!(plan(0.0), (1, limits));
        assert_eq!(plan(5.0), (1, limits));
        assert_eq!(plan(f64::NAN), (1, limits));
        // 2.1 tile sides: 1 + 2 * 2 updates, 3 times the pairs.
        assert_eq!(plan(11.0), (5, TreeLimits { ops: 96, ..limits }));
        // 7.7 sides: 7 updates, the pairs capped at a quarter of the leaves.
        assert_eq!(plan(40.0), (7, TreeLimits { ops: 256, ..limits }));
        assert_eq!(plan(f64::INFINITY), (MAX_PREDICT_ROUNDS, TreeLimits { ops: 256, ..limits }));
        // Never fewer pairs than the loop's, never more than the tree can pair.
        let many = TreeLimits { ops: 512, ..limits };
        assert_eq!(many.for_motion(1e9, 192, 144, 1024).1.ops, 512);
        for leaves in [1, 2, 3, 64] {
            let (rounds, l) = TreeLimits { ops: 1, ..limits }.for_motion(1e6, 64, 64, leaves);
            assert!((1..=MAX_PREDICT_ROUNDS).contains(&rounds) && l.ops >= 1);
        }
    }
}
