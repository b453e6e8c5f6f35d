//! Reference of the `sample` stage's integer part: which pixel (and leaf) each invocation
//! samples and with which sub-pixel offset, bit for bit as `glsl/sample.comp` chooses them.

use super::raycast::pcg_hash;
use crate::frameless::sample::RunShares;
use crate::data::settings::{Distribution, JitterPattern, TileOrder};
use crate::frameless::tree::Tree;

pub use crate::frameless::sample::SAMPLE_GROUP;

fn below(hash: u32, n: u32) -> u32 {
    ((hash as u64 * n as u64) >> 32) as u32
}

fn hash_unit(v: u32) -> f64 {
    (pcg_hash(v) >> 8) as f64 / 16_777_216.0
}

/// `permute` of sample.comp: a permutation of [0, n) chosen by `hash` (an affine bijection of
/// the next power of two, walked along its cycle until it lands below n).
pub fn permute(x: u32, n: u32, hash: u32) -> u32 {
    let mask = if n > 1 { u32::MAX >> (n - 1).leading_zeros() } else { 0 };
    let (multiplier, increment) = (hash | 1, pcg_hash(hash));
    let mut y = x;
    loop {
        y = multiplier.wrapping_mul(y).wrapping_add(increment) & mask;
        if y < n {
            return y;
        }
    }
}

/// `stratum` of sample.comp: of the sample of rank `rank` among the `taken` of a tile of `area`
/// pixels in the strata order, its stratum's first step along the walk, its length, and the
/// sample's step in it (drawn from `order` and the rank; with more samples than pixels the
/// ranks wrap, a stratum of one).
pub fn stratum(rank: u32, taken: u32, area: u32, order: u32) -> (u32, u32, u32) {
    // At least as many samples as pixels: the ranks wrap, a pixel a stratum. No samples (a run
    // past the live ones, whose choice is never used): the same.
    if taken >= area || taken == 0 {
        return (rank % area, 1, 0);
    }
    let (shortest, longer) = (area / taken, area % taken);
    let size = shortest + (rank < longer) as u32;
    (rank * shortest + rank.min(longer), size, below(pcg_hash(order ^ rank), size))
}

/// `walk_place` of sample.comp: the place (row-major in a `width` x `height` tile of `area`
/// pixels) of step `along` of the strata order's walk: along bands of `STRATA_BAND` rows, each
/// band column by column, from a start drawn from `order`.
pub fn walk_place(along: u32, area: u32, width: u32, height: u32, order: u32) -> u32 {
    let band_rows = crate::shaders::interface::STRATA_BAND;
    let along = (along + below(order, area)) % area;
    let band = along / (band_rows * width);
    let rows = band_rows.min(height - band * band_rows);
    let j = along - band * band_rows * width;
    (band * band_rows + j % rows) * width + j / rows
}

/// One sample's choice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Choice {
    /// The pixel sampled.
    pub pixel: u32,
    /// Leaf position, `None` for random sampling.
    pub leaf: Option<u32>,
    /// Sub-pixel position in [0, 1)^2 (0.5, 0.5 is the centre).
    pub offset: [f64; 2],
}

/// What sample invocation `i` of `samples` chooses in `iteration`, with the default workgroup
/// size; coherent sampling gives runs of `lanes` consecutive invocations one tile
/// (`COHERENT_LANES`: the delivered subgroup width, `Sample::layout`).
#[allow(clippy::too_many_arguments)]
pub fn choose(i: u32, samples: u32, iteration: u32, seed: u32, distribution: Distribution, tree: &Tree, lanes: u32, jitter: f64, pattern: JitterPattern) -> Choice {
    choose_in_workgroups(SAMPLE_GROUP, i, samples, iteration, seed, distribution, TileOrder::Permuted, tree, lanes, jitter, pattern, None, None)
}

/// `choose` for workgroups of `workgroup` invocations (a run never spans two), a coherent
/// run's samples placed in their tile in `order` (as compiled in: `auto` resolved by
/// `FramelessSettings::tile_order`); with
/// `run_start` (the `allocate` stage's first run of each leaf), coherent runs go to the
/// leaves as it shares them instead of equally; with `hole` (whether a pixel's newest sample
/// is missing: `sampler.holes_first`), a coherent sample goes to the first hole among the
/// places of its tile that are its alone (its rank, rank + the leaf's samples, ..., at most
/// `HOLE_TRIES`, below the tile's area), else to its own place.
#[allow(clippy::too_many_arguments)]
pub fn choose_in_workgroups(workgroup: u32, i: u32, samples: u32, iteration: u32, seed: u32, distribution: Distribution, order: TileOrder, tree: &Tree, lanes: u32, jitter: f64, pattern: JitterPattern, run_start: Option<&[u32]>, hole: Option<&dyn Fn(u32) -> bool>) -> Choice {
    let width = tree.width;
    let pixels = tree.width * tree.height;
    let leaf_count = tree.leaves.len() as u32;
    let s = pcg_hash(iteration.wrapping_mul(0x9E37_79B9).wrapping_add(seed));
    let h1 = pcg_hash(i ^ s);
    let h2 = pcg_hash(h1);
    let h3 = pcg_hash(h2);
    let bounds = |leaf: u32| tree.nodes[tree.leaves[leaf as usize] as usize].bounds;
    let (pixel, leaf) = match distribution {
        Distribution::Random => (below(h1, pixels), None),
        Distribution::Tiles => {
            let leaf = below(h1, leaf_count);
            let b = bounds(leaf);
            ((b[1] + below(h3, b[3] - b[1])) * width + b[0] + below(h2, b[2] - b[0]), Some(leaf))
        }
        Distribution::Coherent => {
            let per_group = workgroup.div_ceil(lanes);
            let run = (i / workgroup) * per_group + (i % workgroup) / lanes;
            let lane = (i % workgroup) % lanes;
            let (leaf, rank, leaf_runs) = match run_start {
                Some(starts) => {
                    // The last leaf whose first run is not after this one.
                    let leaf = starts[..leaf_count as usize].partition_point(|&s| s <= run) as u32 - 1;
                    let first = starts[leaf as usize];
                    (leaf, (run - first) * lanes + lane, starts[leaf as usize + 1] - first)
                }
                None => {
                    // An equal share of the runs holding a live sample, q or q + 1 a leaf,
                    // a leaf's runs consecutive, the extra ones rotating with the iteration.
                    let RunShares { share: q, extra: r, rotation } = RunShares::new(samples, workgroup, lanes, leaf_count, iteration);
                    let big = r * (q + 1);
                    let (p, k) = if run < big {
                        (run / (q + 1), run % (q + 1))
                    } else if let (Some(m), Some(k)) = ((run - big).checked_div(q), (run - big).checked_rem(q)) {
                        (r + m, k)
                    } else {
                        // A run past the live ones (no sample).
                        (run, 0)
                    };
                    ((p + rotation) % leaf_count, k * lanes + lane, if p < r { q + 1 } else { q })
                }
            };
            let b = bounds(leaf);
            let tile_width = b[2] - b[0];
            let area = tile_width * (b[3] - b[1]);
            let hash = pcg_hash(s ^ pcg_hash(leaf));
            let pixel_of = |place: u32| (b[1] + place / tile_width) * width + b[0] + place % tile_width;
            let taken = leaf_runs * lanes;
            let tile_height = b[3] - b[1];
            let live_hole = hole.filter(|_| i < samples);
            let place = match order {
                TileOrder::Permuted => {
                    // The places rank, rank + taken, ... below the area are this sample's alone.
                    let mut places = (rank..area).step_by(taken.max(1) as usize).take(crate::shaders::interface::HOLE_TRIES as usize).map(|at| permute(at, area, hash));
                    live_hole.filter(|_| taken < area).and_then(|hole| places.find(|&p| hole(pixel_of(p)))).unwrap_or(permute(rank % area, area, hash))
                }
                TileOrder::Auto => unreachable!("the kernel compiles in a resolved tile order (FramelessSettings::tile_order), not auto"),
                TileOrder::Strata => {
                    // The places of its stratum are this sample's alone, from its own on.
                    let (first, size, step) = stratum(rank, taken, area, hash);
                    let at = |j: u32| walk_place(first + (step + j) % size, area, tile_width, tile_height, hash);
                    live_hole.and_then(|hole| (0..size.min(crate::shaders::interface::HOLE_TRIES)).map(at).find(|&p| hole(pixel_of(p)))).unwrap_or(at(0))
                }
            };
            (pixel_of(place), Some(leaf))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coherent_sampling_takes_no_pixel_of_a_tile_twice_before_all_had_one() {
        // Tiles of about 75 pixels, given fewer, as many and more samples than pixels, in
        // either order.
        let tree = Tree::build(40, 30, 16).unwrap();
        for ((samples, iteration), order) in [(600, 0), (1200, 7), (2400, 123), (200, 3)].into_iter().flat_map(|c| [TileOrder::Permuted, TileOrder::Strata].map(move |o| (c, o))) {
            let mut per_leaf: Vec<Vec<u32>> = vec![Vec::new(); tree.leaves.len()];
            for i in 0..samples {
                let c = choose_in_workgroups(SAMPLE_GROUP, i, samples, iteration, 5, Distribution::Coherent, order, &tree, 8, 0.0, JitterPattern::Random, None, None);
                per_leaf[c.leaf.unwrap() as usize].push(c.pixel);
            }
            for (leaf, pixels) in per_leaf.iter().enumerate() {
                let b = tree.nodes[tree.leaves[leaf] as usize].bounds;
                let area = ((b[2] - b[0]) * (b[3] - b[1])) as usize;
                let mut distinct = pixels.clone();
                distinct.sort_unstable();
                distinct.dedup();
                assert_eq!(distinct.len(), pixels.len().min(area), "leaf {leaf}: {} samples, area {area}", pixels.len());
                assert!(pixels.iter().all(|&p| (b[0]..b[2]).contains(&(p % 40)) && (b[1]..b[3]).contains(&(p / 40))));
            }
        }
    }

    #[test]
    fn the_strata_order_gives_every_stratum_one_sample() {
        let band = crate::shaders::interface::STRATA_BAND;
        // Tiles with partial bands, a single row or column, and one pixel.
        for (width, height) in [(10, 7), (13, 9), (1, 5), (6, 1), (1, 1), (32, 4)] {
            let area = width * height;
            // Where along the bands a place lies: the inverse of walk_place's walk.
            let along = |place: u32| {
                let (row, column) = (place / width, place % width);
                let first = row / band * band;
                first * width + column * band.min(height - first) + row - first
            };
            for taken in 1..=area + 3 {
                let order = pcg_hash(taken * 7 + width);
                let places: Vec<u32> = (0..taken).map(|rank| {
                    let (first, _, step) = stratum(rank, taken, area, order);
                    walk_place(first + step, area, width, height, order)
                }).collect();
                assert!(places.iter().all(|&p| p < area), "{width}x{height}, {taken} samples: {places:?}");
                let mut distinct = places.clone();
                distinct.sort_unstable();
                distinct.dedup();
                assert_eq!(distinct.len() as u32, taken.min(area), "{width}x{height}, {taken} samples: a pixel twice");
                if taken <= area {
                    // Rank k lies in the k-th stratum of the walk rotated by the start.
                    let (size, longer, start) = (area / taken, area % taken, below(order, area));
                    for (k, &p) in places.iter().enumerate() {
                        let k = k as u32;
                        let at = (along(p) + area - start) % area;
                        let first = k * size + k.min(longer);
                        assert!((first..first + size + (k < longer) as u32).contains(&at), "{width}x{height}, {taken} samples: rank {k} at {at}");
                    }
                }
            }
        }
    }

    #[test]
    fn coherent_runs_are_shared_equally_and_a_leafs_runs_are_consecutive() {
        // 16 leaves; fewer runs than leaves, a few each with a partial workgroup and run at the
        // end, several each; workgroups of 64 and 48 (a partial run in every workgroup at 32 lanes).
        let tree = Tree::build(40, 30, 16).unwrap();
        let leaves = tree.leaves.len();
        for (workgroup, lanes) in [(64, 8), (48, 32), (64, 16)] {
            let per_group = u32::div_ceil(workgroup, lanes);
            for samples in [40, 600, 1000, 2400] {
                let mut extra = vec![0u32; leaves];
                for iteration in 0..leaves as u32 {
                    let mut runs: Vec<Vec<u32>> = vec![Vec::new(); leaves];
                    for i in 0..samples {
                        let run = (i / workgroup) * per_group + (i % workgroup) / lanes;
                        let c = choose_in_workgroups(workgroup, i, samples, iteration, 5, Distribution::Coherent, TileOrder::Permuted, &tree, lanes, 0.0, JitterPattern::Random, None, None);
                        let leaf = &mut runs[c.leaf.unwrap() as usize];
                        if leaf.last() != Some(&run) {
                            leaf.push(run);
                        }
                    }
                    let live_runs: usize = runs.iter().map(Vec::len).sum();
                    let share = live_runs / leaves;
                    for (leaf, r) in runs.iter().enumerate() {
                        let label = format!("workgroup {workgroup}, {lanes} lanes, {samples} samples, iteration {iteration}, leaf {leaf}: runs {r:?}");
                        assert!(r.len() == share || r.len() == share + 1, "{label}: not an equal share of {live_runs}");
                        assert!(r.windows(2).all(|w| w[1] == w[0] + 1), "{label}: not consecutive");
                        extra[leaf] += (r.len() > share) as u32;
                    }
                }
                // Over as many iterations as leaves, every leaf had the extra run equally often.
                assert!(extra.iter().all(|&e| e == extra[0]), "workgroup {workgroup}, {lanes} lanes, {samples} samples: extra runs {extra:?}");
            }
        }
    }

    #[test]
    fn permute_is_a_bijection_of_every_size() {
        for n in [1, 2, 3, 5, 8, 17, 100, 255, 256, 257, 1000, 4097] {
            for hash in [0, 1, 0xDEAD_BEEF, u32::MAX] {
                let mut seen = vec![false; n as usize];
                for x in 0..n {
                    let y = permute(x, n, hash);
                    assert!(y < n && !seen[y as usize], "n {n}, hash {hash:#x}: {x} -> {y} twice or out of range");
                    seen[y as usize] = true;
                }
            }
        }
    }
}
