//! Reference of the `sample` stage's integer part: which pixel (and leaf) each invocation
//! samples and with which sub-pixel offset, bit for bit as `glsl/sample.comp` chooses them.

use super::raycast::pcg_hash;
use crate::sample::{Distribution, JitterPattern};
use crate::tree::Tree;

/// Invocations per workgroup of `sample.comp` (SAMPLE_GROUP) unless a variant is chosen.
pub const SAMPLE_GROUP: u32 = 64;

fn below(hash: u32, n: u32) -> u32 {
    ((hash as u64 * n as u64) >> 32) as u32
}

fn hash_unit(v: u32) -> f64 {
    (pcg_hash(v) >> 8) as f64 / 16_777_216.0
}

/// One sample's choice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Choice {
    pub pixel: u32,
    /// Leaf position, `None` for random sampling.
    pub leaf: Option<u32>,
    /// Sub-pixel position in [0, 1)^2 (0.5, 0.5 is the centre).
    pub offset: [f64; 2],
}

/// What sample invocation `i` of `samples` chooses in `iteration`, assuming subgroups of
/// `subgroup_size` consecutive invocations (as on lavapipe and NVIDIA) and the default
/// workgroup size.
#[allow(clippy::too_many_arguments)]
pub fn choose(i: u32, samples: u32, iteration: u32, seed: u32, distribution: Distribution, tree: &Tree, subgroup_size: u32, jitter: f64, pattern: JitterPattern) -> Choice {
    choose_in_workgroups(SAMPLE_GROUP, i, samples, iteration, seed, distribution, tree, subgroup_size, jitter, pattern)
}

/// `choose` for workgroups of `workgroup` invocations (a subgroup never spans two).
#[allow(clippy::too_many_arguments)]
pub fn choose_in_workgroups(workgroup: u32, i: u32, samples: u32, iteration: u32, seed: u32, distribution: Distribution, tree: &Tree, subgroup_size: u32, jitter: f64, pattern: JitterPattern) -> Choice {
    let width = tree.width;
    let pixels = tree.width * tree.height;
    let leaf_count = tree.leaves.len() as u32;
    let s = pcg_hash(iteration.wrapping_mul(0x9E37_79B9).wrapping_add(seed));
    let h1 = pcg_hash(i ^ s);
    let h2 = pcg_hash(h1);
    let h3 = pcg_hash(h2);
    let (pixel, leaf) = match distribution {
        Distribution::Random => (below(h1, pixels), None),
        _ => {
            let leaf = if distribution == Distribution::Tiles {
                below(h1, leaf_count)
            } else {
                let per_group = workgroup.div_ceil(subgroup_size);
                let subgroups = samples.div_ceil(workgroup) * per_group;
                let subgroup = (i / workgroup) * per_group + (i % workgroup) / subgroup_size;
                (subgroup.wrapping_add(iteration.wrapping_mul(subgroups))) % leaf_count
            };
            let b = tree.nodes[tree.leaves[leaf as usize] as usize].bounds;
            ((b[1] + below(h3, b[3] - b[1])) * width + b[0] + below(h2, b[2] - b[0]), Some(leaf))
        }
    };
    let mut offset = [0.5, 0.5];
    if jitter > 0.0 {
        let unit = match pattern {
            JitterPattern::Random => [hash_unit(h3 ^ 0x68E3_1DA4), hash_unit(h2 ^ 0xB529_7A4D)],
            JitterPattern::Regular => {
                let cell = iteration.wrapping_add(pixel) & 15;
                [((cell & 3) as f64 + 0.5) / 4.0, ((cell >> 2) as f64 + 0.5) / 4.0]
            }
        };
        offset = [0.5 + jitter * (2.0 * unit[0] - 1.0), 0.5 + jitter * (2.0 * unit[1] - 1.0)];
    }
    Choice { pixel, leaf, offset }
}
