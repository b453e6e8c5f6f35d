//! References of the tree stages: `assess` in f64, and the integer tree update
//! (`sort` -> `condition` -> `split_merge`), which must reproduce the GPU's tree exactly.

use super::sort::{ordered_key, sort_pairs};
use crate::frameless::gradients::PixelGradient;
use crate::frameless::tree::{area, split_bounds, ScoreMode, Tree, TreeLimits, LEAF_MISS, LEAF_UNDEFINED, NONE};
use crate::types::TreeNode;

/// Score of every leaf position, as `assess.comp` computes it, in f64; `temporal` = (the
/// `gradients` stage's records, the weight of the mean squared temporal gradient); `pending`
/// = each leaf's mark of a streamed brick's mean (`TreeBuffers::leaf_pending`, STREAMED).
pub fn assess(tree: &Tree, image: &[[f32; 4]], temporal: Option<(&[PixelGradient], f32)>, pending: Option<&[u32]>, iteration: u32, budget: u32, mode: ScoreMode) -> Vec<f64> {
    tree.leaves
        .iter()
        .enumerate()
        .map(|(position, &slot)| {
            let b = tree.nodes[slot as usize].bounds;
            let w = b[2] - b[0];
            let tile = area(b);
            let budget = crate::frameless::assess::evaluated_budget(budget);
            let stride = if tile <= budget { 1 } else { tile.div_ceil(budget) };
            let phase = iteration % stride;
            // Two passes in f64: the mean, then the squared deviations.
            let indices: Vec<usize> = (phase..tile).step_by(stride as usize).map(|linear| ((b[1] + linear / w) * tree.width + b[0] + linear % w) as usize).collect();
            let pixels: Vec<[f32; 4]> = indices.iter().map(|&i| image[i]).collect();
            let n = pixels.len().max(1) as f64;
            let variance: f64 = (0..3)
                .map(|ch| {
                    let mean = pixels.iter().map(|p| p[ch] as f64).sum::<f64>() / n;
                    pixels.iter().map(|p| (p[ch] as f64 - mean).powi(2)).sum::<f64>() / n
                })
                .sum();
            let change = match temporal {
                Some((gradients, weight)) if weight > 0.0 => weight as f64 * indices.iter().map(|&i| (gradients[i].g[2] as f64).powi(2)).sum::<f64>() / n,
                _ => 0.0,
            };
            let mut score = variance + change;
            if pending.is_some_and(|p| p[position] == iteration.wrapping_add(1)) {
                score = score.max(crate::frameless::assess::PENDING_SCORE);
            }
            let weighted = match mode {
                ScoreMode::Variance => false,
                ScoreMode::Weighted => true,
                ScoreMode::WeightedHit => tree.leaf_state[position] != LEAF_MISS,
            };
            if weighted {
                score * tile as f64
            } else {
                score
            }
        })
        .collect()
}

/// The pixels `assess` counts as covered (with COVERED): the area of every leaf whose hit
/// state is not a miss.
pub fn covered_pixels(tree: &Tree) -> u32 {
    tree.leaves
        .iter()
        .enumerate()
        .filter(|&(position, _)| tree.leaf_state[position] != LEAF_MISS)
        .map(|(_, &slot)| area(tree.nodes[slot as usize].bounds))
        .sum()
}

/// Counts of one tree update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct UpdateCounts {
    /// Merge-and-split pairs carried out (the header's merge and split counts, both).
    pub pairs: u32,
}

/// The sort input `assess` writes: leaf position p's key and p at (p + rotation) % L.
pub fn sort_input(keys_by_position: &[u32], rotation: u32) -> (Vec<u32>, Vec<u32>) {
    let n = keys_by_position.len();
    let mut keys = vec![0u32; n];
    let mut values = vec![0u32; n];
    for (p, &key) in keys_by_position.iter().enumerate() {
        let slot = (p + rotation as usize) % n;
        keys[slot] = key;
        values[slot] = p as u32;
    }
    (keys, values)
}

/// sort -> condition -> split_merge on the CPU, from the sort key of each leaf position and
/// the tie rotation of the iteration.
pub fn update(tree: &mut Tree, keys_by_position: &[u32], rotation: u32, limits: &TreeLimits) -> UpdateCounts {
    let leaf_count = tree.leaves.len() as u32;
    let (input_keys, input_values) = sort_input(keys_by_position, rotation);
    let (sorted_keys, sorted_values) = sort_pairs(&input_keys, &input_values);
    let ops = limits.ops.min(leaf_count / 2);
    if ops == 0 {
        return UpdateCounts::default();
    }
    let mut rank = vec![0u32; leaf_count as usize];
    for (r, &p) in sorted_values.iter().enumerate() {
        rank[p as usize] = r as u32;
    }
    // Splits: the highest-scored leaves that can be split, searched downwards (none can beat
    // the lowest key).
    let (lowest, highest) = (sorted_keys[0], sorted_keys[leaf_count as usize - 1]);
    let mut split_list = Vec::new();
    for high in (0..leaf_count as usize).rev() {
        if split_list.len() == ops as usize || sorted_keys[high] <= lowest {
            break;
        }
        let split_position = sorted_values[high];
        if let Some((a, b)) = split_bounds(tree.nodes[tree.leaves[split_position as usize] as usize].bounds) {
            if area(a).min(area(b)) >= limits.min_area {
                split_list.push(split_position);
            }
        }
    }
    // Merges: pairs of sibling leaves searched upwards, each found at its higher-ranked member
    // (none can beat the highest key); listed by the left leaf, scored by the higher member.
    let mut merge_list = Vec::new();
    let mut merge_keys = Vec::new();
    for (r, &position) in sorted_values.iter().enumerate() {
        if merge_list.len() == ops as usize || sorted_keys[r] >= highest {
            break;
        }
        let slot = tree.leaves[position as usize];
        let parent_slot = tree.nodes[slot as usize].parent;
        if parent_slot == NONE {
            continue;
        }
        let parent = tree.nodes[parent_slot as usize];
        let sibling = tree.nodes[if parent.child0 == slot { parent.child1 } else { parent.child0 } as usize];
        if sibling.child0 == NONE && (rank[sibling.leaf_pos as usize] as usize) < r && area(parent.bounds) <= limits.max_area {
            merge_list.push(tree.nodes[parent.child0 as usize].leaf_pos);
            merge_keys.push(sorted_keys[r]);
        }
    }
    // The pairs: the prefix where the split outscores the merge twice over (the higher score
    // of the pair doubled bounds what both leaves score together).
    let pairs = merge_keys.iter().zip(&split_list).take_while(|&(&merge, &split)| split_pays(sorted_keys[rank[split as usize] as usize], merge)).count();
    for k in 0..pairs {
        let left_position = merge_list[k];
        let left = tree.leaves[left_position as usize];
        let parent_slot = tree.nodes[left as usize].parent;
        let parent = tree.nodes[parent_slot as usize];
        let sibling = parent.child1;
        let sibling_position = tree.nodes[sibling as usize].leaf_pos;
        tree.nodes[sibling as usize] = TreeNode { bounds: parent.bounds, parent: parent.parent, child0: NONE, child1: NONE, leaf_pos: sibling_position };
        let grandparent = parent.parent;
        if grandparent == NONE {
            tree.root = sibling;
        } else if tree.nodes[grandparent as usize].child0 == parent_slot {
            tree.nodes[grandparent as usize].child0 = sibling;
        } else {
            tree.nodes[grandparent as usize].child1 = sibling;
        }
        tree.leaf_state[sibling_position as usize] = LEAF_UNDEFINED;

        let split_position = split_list[k];
        let node = tree.leaves[split_position as usize];
        let (first, second) = split_bounds(tree.nodes[node as usize].bounds).expect("split candidates can be split");
        tree.nodes[left as usize] = TreeNode { bounds: first, parent: node, child0: NONE, child1: NONE, leaf_pos: split_position };
        tree.nodes[parent_slot as usize] = TreeNode { bounds: second, parent: node, child0: NONE, child1: NONE, leaf_pos: left_position };
        let n = &mut tree.nodes[node as usize];
        n.child0 = left;
        n.child1 = parent_slot;
        n.leaf_pos = NONE;
        tree.leaves[split_position as usize] = left;
        tree.leaves[left_position as usize] = parent_slot;
        tree.leaf_state[split_position as usize] = LEAF_UNDEFINED;
        tree.leaf_state[left_position as usize] = LEAF_UNDEFINED;
    }
    UpdateCounts { pairs: pairs as u32 }
}

/// Whether a split's sort key outscores a merge's twice over, in integers as `condition.comp`
/// compares them: for a non-negative score one more binary exponent is 2^23 more in its key
/// (exactly twice for normal scores); above a zero merge any normal score pays; keys of
/// infinite and NaN scores never pay as merges.
pub fn split_pays(split_key: u32, merge_key: u32) -> bool {
    merge_key < 0xFF80_0000 && split_key > merge_key + 0x80_0000
}

/// Sort keys of f32 scores.
pub fn keys_of(scores: &[f32]) -> Vec<u32> {
    scores.iter().map(|&s| ordered_key(s)).collect()
}

/// Reference of the `leaf_map` stage: the node slot of every pixel's leaf, row by row, filled
/// from the tiles themselves.
pub fn leaf_map(tree: &Tree) -> Vec<u32> {
    let mut map = vec![NONE; (tree.width * tree.height) as usize];
    for &slot in &tree.leaves {
        let b = tree.nodes[slot as usize].bounds;
        for y in b[1]..b[3] {
            map[(y * tree.width + b[0]) as usize..(y * tree.width + b[2]) as usize].fill(slot);
        }
    }
    map
}
