//! CPU reference of the `check` kernel (`glsl/check.comp`): the same walks and leaf checks,
//! the same failure count and the same lowest failure word, so the two match exactly.

use crate::shaders::interface::{CHECK_AREA, CHECK_BOUNDS, CHECK_CHILD, CHECK_COVER, CHECK_CYCLE, CHECK_LEAF_LINK, CHECK_LEAF_SLOT, CHECK_ROOT, CHECK_SCORE, CHECK_UNLISTED};
use crate::frameless::check::CheckReport;
use crate::frameless::tree::{area, split_bounds, Tree, NONE};

/// Checks `tree` (its node pool of 2L - 1 slots, leaf array and root) with leaf scores
/// `scores`, every leaf's area to lie in `min_area ..= max_area`.
pub fn check_tree(tree: &Tree, scores: &[f32], min_area: u32, max_area: u32) -> CheckReport {
    let leaf_count = tree.leaves.len() as u32;
    if leaf_count == 0 {
        return CheckReport { failures: 1, first: Some((CHECK_ROOT, 0)) };
    }
    // The GPU pool has 2L - 1 slots; a host tree with fewer is checked against what it has.
    let pool = (2 * leaf_count - 1).min(tree.nodes.len() as u32);
    let nodes = &tree.nodes;
    let mut report = CheckReport::default();
    let mut reached = vec![0u32; leaf_count as usize];
    // Pass 0: one walk per pixel.
    if tree.root < pool {
        for pixel in 0..tree.width * tree.height {
            let (x, y) = (pixel % tree.width, pixel / tree.width);
            let mut slot = tree.root;
            let mut ended = false;
            for _ in 0..=pool {
                let n = nodes[slot as usize];
                if n.child0 == NONE {
                    if n.leaf_pos >= leaf_count || tree.leaves[n.leaf_pos as usize] != slot {
                        report.fail(CHECK_UNLISTED, slot);
                    } else {
                        reached[n.leaf_pos as usize] += 1;
                    }
                    ended = true;
                    break;
                }
                let halves = split_bounds(n.bounds);
                let linked = |child: u32, bounds: [u32; 4]| child < pool && nodes[child as usize].parent == slot && nodes[child as usize].bounds == bounds;
                let Some((first, _)) = halves.filter(|(a, b)| linked(n.child0, *a) && linked(n.child1, *b)) else {
                    report.fail(CHECK_CHILD, slot);
                    ended = true;
                    break;
                };
                let in_first = x >= first[0] && x < first[2] && y >= first[1] && y < first[3];
                slot = if in_first { n.child0 } else { n.child1 };
            }
            if !ended {
                report.fail(CHECK_CYCLE, pixel);
            }
        }
    }
    // Pass 1: one check per leaf position.
    for position in 0..leaf_count {
        if position == 0 {
            let root = tree.root;
            if root >= pool || nodes[root as usize].parent != NONE || nodes[root as usize].bounds != [0, 0, tree.width, tree.height] {
                report.fail(CHECK_ROOT, 0);
            }
        }
        let slot = tree.leaves[position as usize];
        if slot >= pool {
            report.fail(CHECK_LEAF_SLOT, position);
            continue;
        }
        let n = nodes[slot as usize];
        if n.leaf_pos != position || n.child0 != NONE || n.child1 != NONE {
            report.fail(CHECK_LEAF_LINK, position);
            continue;
        }
        let b = n.bounds;
        if b[0] >= b[2] || b[1] >= b[3] || b[2] > tree.width || b[3] > tree.height {
            report.fail(CHECK_BOUNDS, position);
            continue;
        }
        let a = area(b);
        if reached[position as usize] != a {
            report.fail(CHECK_COVER, position);
            continue;
        }
        if a < min_area || a > max_area {
            report.fail(CHECK_AREA, position);
            continue;
        }
        if !scores[position as usize].is_finite() {
            report.fail(CHECK_SCORE, position);
        }
    }
    report
}

/// Checks the invariants of `tree`: the leaves tile the image exactly, every leaf position is
/// consistent, parent/child links agree, children halve their parent, and every leaf's area
/// lies in `area_range` when given; the message names the first broken one (`check_tree`'s
/// checks, scores aside).
pub fn invariants(tree: &Tree, area_range: Option<(u32, u32)>) -> Result<(), String> {
    let (min_area, max_area) = area_range.unwrap_or((0, u32::MAX));
    let scores = vec![0.0; tree.leaves.len()];
    match check_tree(tree, &scores, min_area, max_area).describe() {
        Some(problem) => Err(problem),
        None => Ok(()),
    }
}
