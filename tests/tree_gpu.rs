//! The tree stages: `assess` against its f64 reference (including the cancellation-prone
//! tile), and the integer tree update (sort -> condition -> split_merge) against the CPU
//! reference, exactly, plus the tree's invariants over 10^5 randomized iterations, and the
//! `leaf_map` stage against its reference, exactly, on trees the updates made irregular.

mod common;

use common::{assert_validation_clean, gpu};
use frameless::frameless::assess::{tie_rotation, Assess};
use frameless::frameless::condition::Condition;
use frameless::gpu::{Buffer, Context, Recorder};
use frameless::frameless::gradients::PixelGradient;
use frameless::frameless::leaf_map::LeafMap;
use frameless::reference::tree::{self as reference, keys_of};
use frameless::frameless::sort::{RadixSort, SortBuffers, SortPath};
use frameless::frameless::split_merge::SplitMerge;
use frameless::frameless::tree::{ScoreMode, Tree, TreeBuffers, TreeLimits, LEAF_HIT, LEAF_MISS, NONE};

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 16) as u32
    }
    fn unit(&mut self) -> f32 {
        (self.next() >> 8) as f32 / 16_777_216.0
    }
}

/// Random scores with many ties, as real tiles produce (empty background tiles score 0).
fn random_scores(rng: &mut Rng, count: usize) -> Vec<f32> {
    (0..count).map(|_| if rng.next() % 3 == 0 { 0.0 } else { (rng.next() % 50) as f32 * 0.25 }).collect()
}

/// Scores of a scene: a disc at (cx, cy) that moves each iteration scores by area and noise,
/// the background scores 0.
fn scene_scores(rng: &mut Rng, tree: &Tree, iteration: u32) -> Vec<f32> {
    let t = iteration as f32 * 0.01;
    let (cx, cy) = (tree.width as f32 * (0.5 + 0.3 * t.cos()), tree.height as f32 * (0.5 + 0.3 * (1.3 * t).sin()));
    let radius = tree.width.min(tree.height) as f32 * 0.25;
    tree.leaves
        .iter()
        .map(|&slot| {
            let b = tree.nodes[slot as usize].bounds;
            let (x, y) = ((b[0] + b[2]) as f32 / 2.0, (b[1] + b[3]) as f32 / 2.0);
            let inside = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() < radius;
            if inside { frameless::frameless::tree::area(b) as f32 * (0.5 + rng.unit()) } else { 0.0 }
        })
        .collect()
}

#[test]
fn tree_invariants_hold_over_a_hundred_thousand_iterations() {
    let mut tree = Tree::build(96, 64, 64).unwrap();
    let limits = TreeLimits { min_area: 4, max_area: 2048, ops: 8 };
    let initial_max = tree.leaves.iter().map(|&s| frameless::frameless::tree::area(tree.nodes[s as usize].bounds)).max().unwrap();
    frameless::reference::check::invariants(&tree, Some((limits.min_area, initial_max.max(limits.max_area)))).unwrap();
    let mut rng = Rng(0x5eed);
    let mut pairs = 0u64;
    for iteration in 0..100_000u32 {
        let scores = if iteration % 2 == 0 { scene_scores(&mut rng, &tree, iteration) } else { random_scores(&mut rng, tree.leaves.len()) };
        let keys = keys_of(&scores);
        let counts = reference::update(&mut tree, &keys, tie_rotation(iteration, 64), &limits);
        pairs += counts.pairs as u64;
        assert_eq!(tree.leaves.len(), 64, "iteration {iteration}: the leaf count changed");
        if let Err(e) = frameless::reference::check::invariants(&tree, Some((limits.min_area, initial_max.max(limits.max_area)))) {
            panic!("iteration {iteration}: {e}");
        }
    }
    assert!(pairs > 10_000, "the property test must actually change the tree ({pairs} pairs)");
}

/// The update never stands still while a pair would pay: whenever some leaf that can be split
/// scores above twice the higher score of some pair of sibling leaves (parent within the size
/// limit), at least one pair is carried out, wherever those leaves rank. (The thesis' rule looks for merges
/// among the `ops` lowest leaves only and froze the tree when none of those had a leaf for a
/// sibling.)
#[test]
fn the_tree_update_never_freezes_while_a_pair_would_pay() {
    // What pays, in keys: strictly more than twice the merge's score.
    let key = |score: f32| keys_of(&[score])[0];
    assert!(reference::split_pays(key(2.0001), key(1.0)) && !reference::split_pays(key(2.0), key(1.0)));
    assert!(reference::split_pays(key(1e-30), key(0.0)) && !reference::split_pays(key(0.0), key(0.0)));
    assert!(!reference::split_pays(u32::MAX, key(f32::INFINITY)) && !reference::split_pays(key(f32::INFINITY), key(f32::NAN)));
    let mut rng = Rng(0xf7ee);
    for (width, height, leaves, ops) in [(96, 64, 64, 2), (160, 120, 256, 8)] {
        let mut tree = Tree::build(width, height, leaves).unwrap();
        let limits = TreeLimits { min_area: 4, max_area: width * height, ops };
        let mut checked = 0;
        for iteration in 0..2_000u32 {
            // Shape the tree irregularly, then check an update of random scores.
            let scores = if iteration % 2 == 0 { scene_scores(&mut rng, &tree, iteration) } else { random_scores(&mut rng, leaves as usize) };
            let keys = keys_of(&scores);
            let lowest_pair = (0..tree.leaves.len())
                .filter_map(|p| {
                    let node = tree.nodes[tree.leaves[p] as usize];
                    let parent = *tree.nodes.get(node.parent as usize)?;
                    let sibling = tree.nodes[if parent.child0 == tree.leaves[p] { parent.child1 } else { parent.child0 } as usize];
                    (sibling.child0 == NONE && frameless::frameless::tree::area(parent.bounds) <= limits.max_area).then(|| keys[p].max(keys[sibling.leaf_pos as usize]))
                })
                .min();
            let highest_split = (0..tree.leaves.len())
                .filter(|&p| frameless::frameless::tree::split_bounds(tree.nodes[tree.leaves[p] as usize].bounds).is_some_and(|(a, b)| frameless::frameless::tree::area(a).min(frameless::frameless::tree::area(b)) >= limits.min_area))
                .map(|p| keys[p])
                .max();
            let would_pay = matches!((lowest_pair, highest_split), (Some(m), Some(s)) if reference::split_pays(s, m));
            let counts = reference::update(&mut tree, &keys, tie_rotation(iteration, leaves), &limits);
            if would_pay {
                checked += 1;
                assert!(counts.pairs >= 1, "{leaves} leaves, iteration {iteration}: a pair would pay (merge key {lowest_pair:?}, split key {highest_split:?}) but none was carried out");
            }
            assert!(counts.pairs <= ops, "{leaves} leaves, iteration {iteration}: {} pairs, at most {ops}", counts.pairs);
            frameless::reference::check::invariants(&tree, Some((limits.min_area, limits.max_area))).unwrap();
        }
        assert!(checked > 1_000, "{leaves} leaves: only {checked} updates had a pair to make");
    }
}

fn gpu_update(ctx: &Context, stages: &(RadixSort, Condition, SplitMerge), tree: &TreeBuffers, sort: &SortBuffers, keys: &[u32], rotation: u32, limits: &TreeLimits, path: SortPath) {
    let (input_keys, input_values) = reference::sort_input(keys, rotation);
    sort.keys.upload(ctx, bytemuck::cast_slice(&input_keys)).unwrap();
    sort.values.upload(ctx, bytemuck::cast_slice(&input_values)).unwrap();
    let mut recorder = Recorder::new(ctx, "tree update test").unwrap();
    recorder.scope("sort", |r| stages.0.record(r, sort, tree.leaf_count, path));
    recorder.scope("condition", |r| stages.1.record(r, tree, sort, limits));
    recorder.scope("split_merge", |r| stages.2.record(r, tree));
    recorder.submit().unwrap();
}

#[test]
fn gpu_tree_update_reproduces_the_cpu_reference_exactly() {
    let (_guard, ctx) = gpu();
    let stages = (RadixSort::new(ctx).unwrap(), Condition::new(ctx).unwrap(), SplitMerge::new(ctx).unwrap());
    let mut rng = Rng(42);
    for (width, height, leaves, iterations, path) in [(160, 120, 256, 300, SortPath::Auto), (1024, 768, 1024, 20, SortPath::Auto), (512, 512, 32768, 3, SortPath::Radix)] {
        let mut tree = Tree::build(width, height, leaves).unwrap();
        for (i, state) in tree.leaf_state.iter_mut().enumerate() {
            *state = [LEAF_MISS, LEAF_HIT][i % 2];
        }
        let limits = TreeLimits::for_budget(width, height, leaves, width * height * 3 / 4);
        let buffers = TreeBuffers::new(ctx, &tree).unwrap();
        let sort = SortBuffers::new(ctx, "tree_test", leaves).unwrap();
        let mut changed = 0;
        for iteration in 0..iterations as u32 {
            let scores = if iteration % 2 == 0 { scene_scores(&mut rng, &tree, iteration) } else { random_scores(&mut rng, leaves as usize) };
            let keys = keys_of(&scores);
            let rotation = tie_rotation(iteration, leaves);
            gpu_update(ctx, &stages, &buffers, &sort, &keys, rotation, &limits, path);
            let counts = reference::update(&mut tree, &keys, rotation, &limits);
            changed += counts.pairs;
            let (gpu_tree, header) = buffers.download(ctx, width, height).unwrap();
            assert_eq!((header.merge_count, header.split_count), (counts.pairs, counts.pairs), "{leaves} leaves, iteration {iteration}: pair counts");
            assert_eq!(header.pairs_made, changed, "{leaves} leaves, iteration {iteration}: the pairs made since the build");
            assert!(gpu_tree == tree, "{leaves} leaves, iteration {iteration}: the GPU tree differs from the CPU reference");
            frameless::reference::check::invariants(&tree, None).unwrap();
        }
        assert!(changed > 0, "{leaves} leaves: no pair was carried out");
    }
    assert_validation_clean(ctx);
}

fn assess_on_gpu(ctx: &Context, tree: &Tree, image: &[[f32; 4]], temporal: Option<(&[PixelGradient], f32)>, iteration: u32, budget: u32, mode: ScoreMode) -> Vec<f32> {
    let buffers = TreeBuffers::new(ctx, tree).unwrap();
    let sort = SortBuffers::new(ctx, "assess_test", tree.leaves.len() as u32).unwrap();
    let image_buffer = Buffer::with_data(ctx, "assess_test.image", bytemuck::cast_slice(image)).unwrap();
    let placeholder = [PixelGradient::default()];
    let (records, weight) = temporal.unwrap_or((&placeholder, 0.0));
    let gradient_buffer = Buffer::with_data(ctx, "assess_test.gradients", bytemuck::cast_slice(records)).unwrap();
    let assess = Assess::new(ctx, mode, weight, false, false).unwrap();
    let mut recorder = Recorder::new(ctx, "assess test").unwrap();
    recorder.scope("assess", |r| assess.record(r, &buffers, &image_buffer, &gradient_buffer, tree.width, iteration, budget, &sort, &gradient_buffer));
    recorder.submit().unwrap();
    let scores: Vec<f32> = bytemuck::pod_collect_to_vec(&buffers.leaf_score.download(ctx).unwrap()[..tree.leaves.len() * 4]);
    let keys: Vec<u32> = bytemuck::pod_collect_to_vec(&sort.keys.download(ctx).unwrap()[..tree.leaves.len() * 4]);
    let values: Vec<u32> = bytemuck::pod_collect_to_vec(&sort.values.download(ctx).unwrap()[..tree.leaves.len() * 4]);
    let expected = reference::sort_input(&keys_of(&scores), tie_rotation(iteration, tree.leaves.len() as u32));
    assert!((keys, values) == expected, "the sort input is the ordered bits of the scores, rotated");
    scores
}

/// With COVERED, `assess` adds up the area of every leaf not known to miss, exactly as the
/// reference counts it, and scores the leaves as without it.
#[test]
fn assess_counts_the_covered_pixels() {
    let (_guard, ctx) = gpu();
    let (width, height) = (200, 150);
    let image: Vec<[f32; 4]> = (0..width * height).map(|i| [(i % 97) as f32 / 97.0, 0.5, (i % 13) as f32 / 13.0, 1.0]).collect();
    let mut tree = Tree::build(width, height, 100).unwrap();
    for (i, state) in tree.leaf_state.iter_mut().enumerate() {
        *state = [LEAF_MISS, LEAF_HIT, 0, LEAF_MISS][i % 4];
    }
    let expected = reference::covered_pixels(&tree);
    assert!(expected > 0 && expected < width * height, "{expected}: some leaves miss, some do not");
    let scores = |covered: bool| {
        let buffers = TreeBuffers::new(ctx, &tree).unwrap();
        let sort = SortBuffers::new(ctx, "covered_test", 100).unwrap();
        let image_buffer = Buffer::with_data(ctx, "covered_test.image", bytemuck::cast_slice(&image)).unwrap();
        let gradients = Buffer::with_data(ctx, "covered_test.gradients", bytemuck::cast_slice(&[PixelGradient::default()])).unwrap();
        let count = Buffer::with_data(ctx, "covered_test.count", bytemuck::cast_slice(&[0u32])).unwrap();
        let assess = Assess::new(ctx, ScoreMode::WeightedHit, 0.0, covered, false).unwrap();
        let mut recorder = Recorder::new(ctx, "covered test").unwrap();
        recorder.scope("assess", |r| assess.record(r, &buffers, &image_buffer, &gradients, width, 3, 0, &sort, &count));
        recorder.submit().unwrap();
        let scores: Vec<u32> = bytemuck::pod_collect_to_vec(&buffers.leaf_score.download(ctx).unwrap()[..400]);
        (scores, bytemuck::pod_read_unaligned::<u32>(&count.download(ctx).unwrap()[..4]))
    };
    let (with, counted) = scores(true);
    let (without, untouched) = scores(false);
    assert_eq!(counted, expected, "covered pixels");
    assert_eq!(untouched, 0, "without COVERED nothing is counted");
    assert!(with == without, "counting changed the scores");
    assert_validation_clean(ctx);
}

/// With STREAMED, a leaf a sample marked pending in this iteration (it took a missing brick's
/// mean) scores at least PENDING_SCORE times its area, as the reference does; a mark of an
/// earlier iteration changes nothing.
#[test]
fn assess_raises_the_leaves_pending_a_brick() {
    let (_guard, ctx) = gpu();
    let (width, height) = (200, 150);
    let image: Vec<[f32; 4]> = (0..width * height).map(|i| [(i % 5) as f32 * 0.01, 0.5, (i % 3) as f32 * 0.02, 1.0]).collect();
    let tree = Tree::build(width, height, 100).unwrap();
    let iteration = 9u32;
    let pending: Vec<u32> = (0..100).map(|i| [iteration + 1, iteration, 0][i % 3]).collect();
    let buffers = TreeBuffers::new(ctx, &tree).unwrap();
    buffers.leaf_pending.upload(ctx, bytemuck::cast_slice(&pending)).unwrap();
    let sort = SortBuffers::new(ctx, "pending_test", 100).unwrap();
    let image_buffer = Buffer::with_data(ctx, "pending_test.image", bytemuck::cast_slice(&image)).unwrap();
    let gradients = Buffer::with_data(ctx, "pending_test.gradients", bytemuck::cast_slice(&[PixelGradient::default()])).unwrap();
    let assess = Assess::new(ctx, ScoreMode::Weighted, 0.0, false, true).unwrap();
    let mut recorder = Recorder::new(ctx, "pending test").unwrap();
    recorder.scope("assess", |r| assess.record(r, &buffers, &image_buffer, &gradients, width, iteration, 0, &sort, &gradients));
    recorder.submit().unwrap();
    let scores: Vec<f32> = bytemuck::pod_collect_to_vec(&buffers.leaf_score.download(ctx).unwrap()[..400]);
    let expected = reference::assess(&tree, &image, None, Some(&pending), iteration, 0, ScoreMode::Weighted);
    for (position, (&g, &e)) in scores.iter().zip(&expected).enumerate() {
        let tile = frameless::frameless::tree::area(tree.nodes[tree.leaves[position] as usize].bounds) as f64;
        let bound = 1e-4 * e.abs() + 1e-6 * tile;
        assert!(g.is_finite() && (g as f64 - e).abs() <= bound, "leaf {position}: GPU {g} vs {e}");
        let floor = frameless::frameless::assess::PENDING_SCORE * tile;
        if pending[position] == iteration + 1 {
            assert!(g as f64 >= floor * (1.0 - 1e-6), "leaf {position} is pending: {g} < {floor}");
        } else {
            assert!((g as f64) < 0.01 * floor, "leaf {position} is not pending (mark {}): {g}", pending[position]);
        }
    }
    assert_validation_clean(ctx);
}

#[test]
fn assess_matches_the_f64_reference() {
    let (_guard, ctx) = gpu();
    let (width, height) = (200, 150);
    let mut rng = Rng(7);
    // Smooth regions, an edge and noise, so the variance varies across tiles.
    let image: Vec<[f32; 4]> = (0..width * height)
        .map(|i| {
            let (x, y) = ((i % width) as f32, (i / width) as f32);
            let edge = if x + 0.5 * y > 140.0 { 0.8 } else { 0.1 };
            [edge + 0.05 * rng.unit(), 0.3 + 0.002 * x, (0.5 * (y / 20.0).sin()).abs(), 1.0]
        })
        .collect();
    let mut tree = Tree::build(width, height, 100).unwrap();
    for (i, state) in tree.leaf_state.iter_mut().enumerate() {
        *state = [LEAF_MISS, LEAF_HIT, 0][i % 3];
    }
    // Temporal gradients: zero in most of the image, large along a band (a silhouette that
    // moved), small noise elsewhere; records without a sample keep g_t = 0.
    let gradients: Vec<PixelGradient> = (0..width * height)
        .map(|i| {
            let (x, y) = (i % width, i / width);
            let band = (x as i32 - y as i32 - 30).abs() < 6;
            let gt = if band { 0.4 + 0.1 * rng.unit() } else if i % 7 == 0 { 0.01 * rng.unit() } else { 0.0 };
            PixelGradient { g: [0.0, 0.0, gt, 0.5], history: [3, u32::from(gt > 0.0), 0, 0] }
        })
        .collect();
    // Relative 1e-4 of the score plus 1e-6 per pixel of the tile: f32 sums of up to 300 terms.
    for mode in [ScoreMode::Variance, ScoreMode::Weighted, ScoreMode::WeightedHit] {
        for (iteration, budget) in [(0, 0), (5, 64), (6, 64), (11, 17)] {
            for weight in [0.0, 0.5, 4.0] {
                let temporal = (weight > 0.0).then_some((gradients.as_slice(), weight));
                let gpu_scores = assess_on_gpu(ctx, &tree, &image, temporal, iteration, budget, mode);
                let expected = reference::assess(&tree, &image, temporal, None, iteration, budget, mode);
                for (position, (&g, &e)) in gpu_scores.iter().zip(&expected).enumerate() {
                    let tile = frameless::frameless::tree::area(tree.nodes[tree.leaves[position] as usize].bounds) as f64;
                    let bound = 1e-4 * e.abs() + 1e-6 * tile;
                    assert!(g.is_finite() && (g as f64 - e).abs() <= bound, "{mode:?} budget {budget} weight {weight} leaf {position}: GPU {g} vs {e} (bound {bound:e})");
                }
            }
        }
    }
    // The term is there: the band's leaves score higher with it than without.
    let without = reference::assess(&tree, &image, None, None, 0, 0, ScoreMode::Weighted);
    let with = reference::assess(&tree, &image, Some((&gradients, 4.0)), None, 0, 0, ScoreMode::Weighted);
    let raised = with.iter().zip(&without).filter(|(w, o)| *w > &(**o * 1.5 + 1e-9)).count();
    assert!(raised > 0 && with.iter().zip(&without).all(|(w, o)| w >= o), "the temporal term raised {raised} leaves");
    assert_validation_clean(ctx);
}

#[test]
fn assess_is_stable_where_the_naive_formula_cancels() {
    let (_guard, ctx) = gpu();
    let (width, height) = (1000, 1000);
    let mut rng = Rng(1234);
    let image: Vec<[f32; 4]> = (0..width * height)
        .map(|_| {
            let v = 1000.0 + 2e-3 * (rng.unit() - 0.5);
            [v, v, v, 1.0]
        })
        .collect();
    let tree = Tree::build(width, height, 1).unwrap();
    let gpu_score = assess_on_gpu(ctx, &tree, &image, None, 0, 0, ScoreMode::Variance)[0] as f64;
    let expected = reference::assess(&tree, &image, None, None, 0, 0, ScoreMode::Variance)[0];
    // Exact two-pass variance of the same f32 values, for the bound: of the pixels assess
    // reads, every stride-th of a tile above its most (MAX_EVALUATED).
    let stride = (image.len() as u32).div_ceil(frameless::frameless::assess::MAX_EVALUATED) as usize;
    assert!(stride > 1, "the tile is read in part");
    let read: Vec<f64> = image.iter().step_by(stride).map(|p| p[0] as f64).collect();
    let n = read.len() as f64;
    let mean = read.iter().sum::<f64>() / n;
    let exact = 3.0 * read.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    assert!((expected - exact).abs() / exact < 1e-6, "the f64 reference itself: {expected} vs {exact}");
    let relative = (gpu_score - exact).abs() / exact;
    assert!(relative < 1e-3, "GPU variance {gpu_score:e} vs exact {exact:e}: relative error {relative:e}");
    // The naive single-pass formula in f32 is useless here, which is why assess shifts.
    let (mut sum, mut square) = (0f32, 0f32);
    for p in &image {
        sum += p[0];
        square += p[0] * p[0];
    }
    let naive = 3.0 * (square / n as f32 - (sum / n as f32).powi(2)) as f64;
    assert!((naive - exact).abs() / exact > 0.5, "naive f32 would have passed ({naive:e}), so this test would prove nothing");
    assert_validation_clean(ctx);
}

#[test]
fn the_leaf_map_matches_the_cpu_reference_exactly() {
    let (_guard, ctx) = gpu();
    let mut rng = Rng(7);
    // One leaf, every pixel its own leaf, and irregular tilings after CPU tree updates
    // (tiles from one pixel to large merged ones, odd sizes, the non-power-of-two image), and
    // one tile of 4.35 million pixels: more than 65535 pixels per invocation of a workgroup,
    // where llvmpipe would end the loop (the kernel takes rows apart).
    for (width, height, leaves, iterations) in [(7, 5, 1, 0), (7, 5, 35, 0), (160, 120, 256, 60), (1024, 768, 1024, 40), (97, 61, 512, 30), (512, 512, 32768, 3), (2900, 1500, 1, 0)] {
        let mut tree = Tree::build(width, height, leaves).unwrap();
        let limits = TreeLimits { min_area: 1, max_area: width * height, ops: (leaves / 8).max(1) };
        for iteration in 0..iterations {
            let scores = if iteration % 2 == 0 { scene_scores(&mut rng, &tree, iteration) } else { random_scores(&mut rng, leaves as usize) };
            reference::update(&mut tree, &keys_of(&scores), tie_rotation(iteration, leaves), &limits);
        }
        frameless::reference::check::invariants(&tree, None).unwrap();
        let buffers = TreeBuffers::new(ctx, &tree).unwrap();
        let stage = LeafMap::new(ctx, width, height).unwrap();
        let mut recorder = Recorder::new(ctx, "leaf_map test").unwrap();
        // Every pixel starts as no slot, so a pixel the kernel misses shows.
        recorder.fill_buffer(&stage.map, NONE);
        recorder.scope("leaf_map", |r| stage.record(r, &buffers));
        recorder.submit().unwrap();
        let expected = reference::leaf_map(&tree);
        assert!(expected.iter().all(|&slot| tree.nodes[slot as usize].child0 == NONE), "the reference maps a pixel to an inner node");
        let got = stage.download(ctx).unwrap();
        if let Some(p) = (0..expected.len()).find(|&p| got[p] != expected[p]) {
            panic!("{width}x{height}, {leaves} leaves: pixel ({}, {}) maps to slot {}, the reference to {}", p as u32 % width, p as u32 / width, got[p], expected[p]);
        }
    }
    assert_validation_clean(ctx);
}
