//! The frameless loop: the sampler's choices against the CPU reference (exactly), sample
//! colours against the f64 ray, the distributions' histograms (chi-square), the deep
//! buffer's ring order across the wrap of the iteration counter, convergence of a static
//! scene to the framed image, and the tree's invariants inside the running loop.

mod common;

use std::collections::{HashMap, HashSet};

use common::{assert_validation_clean, gpu};
use frameless::data::camera::Camera;
use frameless::frameless::{FramelessRenderer, FramelessSettings};
use frameless::framed::raycast::RenderSettings;
use frameless::reference::{self, sample::choose};
use frameless::framed::render::FramedRenderer;
use frameless::frameless::sample::{Distribution, JitterPattern};
use frameless::data::settings::TileOrder;
use frameless::data::transfer::TransferFunction;
use frameless::frameless::tree::{HitTest, Tree};
use frameless::data::volume::procedural;

fn settings(width: u32, height: u32, distribution: Distribution, leaves: u32, ratio: f64) -> FramelessSettings {
    FramelessSettings::default().with(|c| { (c.image.width, c.image.height) = (width, height); c.sampler.distribution = distribution; c.sampler.leaves = leaves; c.sampler.ratio = ratio; })
}

/// The framed image of bucky (bone) as the reference of a converged frameless one.
fn framed_bucky(ctx: &frameless::gpu::Context, width: u32, height: u32, camera: &Camera) -> frameless::framed::render::Frame {
    let tf = TransferFunction::preset("bone").unwrap();
    let settings = RenderSettings::sized(width, height);
    FramedRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, settings).unwrap().render(camera).unwrap()
}

fn camera() -> Camera {
    Camera::orbit(30.0, 20.0, 1.6, 40.0)
}

/// Upper 0.1% point of chi-square with `dof` degrees of freedom (Wilson-Hilferty).
fn chi_square_critical(dof: f64) -> f64 {
    let z = 3.09;
    dof * (1.0 - 2.0 / (9.0 * dof) + z * (2.0 / (9.0 * dof)).sqrt()).powi(3)
}

fn chi_square(counts: &[u64], expected: &[f64]) -> f64 {
    counts.iter().zip(expected).map(|(&c, &e)| (c as f64 - e).powi(2) / e).sum()
}

#[test]
fn sample_choices_and_colours_match_the_reference() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    for distribution in [Distribution::Random, Distribution::Tiles, Distribution::Coherent] {
        for (jitter, pattern) in [(0.0, JitterPattern::Random), (0.4, JitterPattern::Random), (0.5, JitterPattern::Regular)] {
            let mut s = settings(48, 40, distribution, 32, 0.5);
            s.raycast.jitter = jitter;
            s.sampler.jitter_pattern = pattern;
            s.sampler.seed = 99;
            let tree = Tree::build(48, 40, 32).unwrap();
            let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s.clone()).unwrap();
            renderer.set_iteration(7);
            renderer.iterate(&camera()).unwrap();
            let samples = s.samples_per_iteration();
            let lanes = renderer.subgroup_layout().delivered();
            let mut expected: HashMap<u32, Vec<[f64; 2]>> = HashMap::new();
            for i in 0..samples {
                let c = reference::sample::choose_in_workgroups(s.sampler.workgroup, i, samples, 7, 99, distribution, s.tile_order(), &tree, lanes, jitter, pattern, None, None);
                expected.entry(c.pixel).or_default().push(c.offset);
            }
            let meta = renderer.deep_meta().unwrap();
            let colour = renderer.deep_colour().unwrap();
            let sampled: HashSet<u32> = (0..meta.len() as u32).filter(|&p| meta[p as usize][1] & frameless::shaders::interface::SAMPLE_VALID != 0).collect();
            let wanted: HashSet<u32> = expected.keys().copied().collect();
            assert!(sampled == wanted, "{distribution:?} jitter {jitter}: {} pixels sampled, {} expected", sampled.len(), wanted.len());
            let params = renderer.inputs().params(&camera()).unwrap();
            for &p in &sampled {
                assert_eq!(meta[p as usize][0], 7, "the iteration is stored");
                let packed = meta[p as usize][1];
                let offset = [(packed & 0x7FFF) as f64 / 32767.0, ((packed >> 15) & 0x7FFF) as f64 / 32767.0];
                let candidates = &expected[&p];
                let matched = candidates.iter().find(|o| (o[0] - offset[0]).abs() < 2e-4 && (o[1] - offset[1]).abs() < 2e-4);
                let o = matched.unwrap_or_else(|| panic!("{distribution:?}: pixel {p} has offset {offset:?}, expected one of {candidates:?}"));
                let (x, y) = ((p % 48) as f64, (p / 48) as f64);
                let r = reference::raycast::ray(&params, &renderer.inputs().volume, renderer.inputs().table(), renderer.inputs().steps(), false, [x + o[0], y + o[1]]);
                for c in 0..4 {
                    let d = (colour[p as usize][c] as f64 - r.colour[c]).abs();
                    assert!(d < 8.0 / 255.0, "{distribution:?}: pixel {p} channel {c}: GPU {} vs reference {}", colour[p as usize][c], r.colour[c]);
                }
            }
        }
    }
    assert_validation_clean(ctx);
}

/// The sampler's march pre-integrated (`raycast.classification = preintegrated`, the table the
/// framed ray caster reads) and with adaptive steps (`raycast.adaptive`, the macro cells' words
/// it reads): each sample's colour is the reference ray's at the sample's position, fed the
/// same table and words, through a thin shell and the bone ramps.
#[test]
fn preintegrated_and_adaptive_samples_match_the_reference() {
    use frameless::data::settings::Classification;
    let (_guard, ctx) = gpu();
    for (name, classification, adaptive) in [("shell", Classification::Preintegrated, 0.0), ("bone", Classification::Preintegrated, 0.0), ("bone", Classification::Post, 0.1), ("bone", Classification::Preintegrated, 0.1)] {
        let tf = TransferFunction::preset(name).unwrap();
        let s = settings(48, 40, Distribution::Coherent, 32, 0.5).with(|c| { c.raycast.classification = classification; c.raycast.adaptive = adaptive; });
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
        renderer.iterate(&camera()).unwrap();
        assert_eq!(renderer.inputs().preintegrated.is_some(), classification == Classification::Preintegrated, "the table was built where pre-integrated");
        assert_eq!(matches!(renderer.inputs().steps(), frameless::framed::raycast::Steps::Adaptive(_)), adaptive > 0.0, "the steps adaptive where asked");
        let name = format!("{name}, {classification}, adaptive {adaptive}");
        let (meta, colour) = (renderer.deep_meta().unwrap(), renderer.deep_colour().unwrap());
        let params = renderer.inputs().params(&camera()).unwrap();
        let mut checked = 0;
        for p in (0..meta.len()).filter(|&p| meta[p][1] & frameless::shaders::interface::SAMPLE_VALID != 0) {
            let packed = meta[p][1];
            let offset = [(packed & 0x7FFF) as f64 / 32767.0, ((packed >> 15) & 0x7FFF) as f64 / 32767.0];
            let (x, y) = ((p % 48) as f64, (p / 48) as f64);
            let r = reference::raycast::ray(&params, &renderer.inputs().volume, renderer.inputs().table(), renderer.inputs().steps(), false, [x + offset[0], y + offset[1]]);
            for c in 0..4 {
                let d = (colour[p][c] as f64 - r.colour[c]).abs();
                assert!(d < 8.0 / 255.0, "{name}: pixel {p} channel {c}: GPU {} vs reference {}", colour[p][c], r.colour[c]);
            }
            checked += 1;
        }
        assert!(checked > 400, "{name}: {checked} samples checked");
    }
    assert_validation_clean(ctx);
}

/// Random sampling at 3 samples a pixel puts up to a dozen samples of one iteration on one
/// pixel: each pixel keeps min(samples, depth) of them, each a layer of its own whose colour,
/// offset and iteration are one sample's (no two samples' writes interleave).
#[test]
fn samples_landing_on_one_pixel_are_kept_whole() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    for depth in [1u32, 2, 4] {
        let mut s = settings(32, 24, Distribution::Random, 16, 3.0);
        s.raycast.jitter = 0.4;
        s.sampler.depth = depth;
        s.sampler.seed = 5;
        let tree = Tree::build(32, 24, 16).unwrap();
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s.clone()).unwrap();
        renderer.iterate(&camera()).unwrap();
        let samples = s.samples_per_iteration();
        let lanes = renderer.subgroup_layout().delivered();
        let mut expected: HashMap<u32, Vec<[f64; 2]>> = HashMap::new();
        for i in 0..samples {
            let c = choose(i, samples, 0, 5, Distribution::Random, &tree, lanes, 0.4, JitterPattern::Random);
            expected.entry(c.pixel).or_default().push(c.offset);
        }
        assert!(expected.values().any(|o| o.len() > depth as usize), "depth {depth}: some pixel has more samples than layers");
        let meta = renderer.deep_meta().unwrap();
        let colour = renderer.deep_colour().unwrap();
        let params = renderer.inputs().params(&camera()).unwrap();
        let pixels = 32 * 24u32;
        for p in 0..pixels {
            let mut candidates = expected.get(&p).cloned().unwrap_or_default();
            let kept = candidates.len().min(depth as usize);
            let layers: Vec<usize> = (0..depth).map(|l| (l * pixels + p) as usize).filter(|&i| meta[i][1] & frameless::shaders::interface::SAMPLE_VALID != 0).collect();
            assert_eq!(layers.len(), kept, "depth {depth}: pixel {p} keeps {} of its {} samples", layers.len(), candidates.len());
            for i in layers {
                assert_eq!(meta[i][0], 0, "the iteration is stored");
                let packed = meta[i][1];
                let offset = [(packed & 0x7FFF) as f64 / 32767.0, ((packed >> 15) & 0x7FFF) as f64 / 32767.0];
                // Each kept sample is a different one of the pixel's samples.
                let k = candidates.iter().position(|o| (o[0] - offset[0]).abs() < 2e-4 && (o[1] - offset[1]).abs() < 2e-4);
                let o = candidates.swap_remove(k.unwrap_or_else(|| panic!("depth {depth}: pixel {p} layer {i} has offset {offset:?}, none of the samples left")));
                let (x, y) = ((p % 32) as f64, (p / 32) as f64);
                let r = reference::raycast::ray(&params, &renderer.inputs().volume, renderer.inputs().table(), renderer.inputs().steps(), false, [x + o[0], y + o[1]]);
                for c in 0..4 {
                    let d = (colour[i][c] as f64 - r.colour[c]).abs();
                    assert!(d < 8.0 / 255.0, "depth {depth}: pixel {p} channel {c}: GPU {} vs the ray of its offset {}", colour[i][c], r.colour[c]);
                }
            }
        }
    }
    assert_validation_clean(ctx);
}

/// The claims that keep samples of one pixel apart carry 28 bits of the iteration: a counter
/// set to an iteration 2^28 after the last one, and the wrap of those bits, must not take the
/// old claims for its own (which would keep every sample out).
#[test]
fn claims_of_an_old_iteration_never_keep_samples_out() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let stamps = frameless::shaders::interface::CLAIM_STAMP_MASK + 1;
    let s = settings(32, 24, Distribution::Random, 16, 0.5);
    let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s.clone()).unwrap();
    let samples = s.samples_per_iteration();
    let tree = Tree::build(32, 24, 16).unwrap();
    // 5, then 5 + 2^28 (the same stamp, the counter set), then 2^28 - 1 and its successor in
    // the loop (the stamp wrapping to 0; the claims are cleared there, which a test cannot
    // show without 2^28 iterations between two of stamp 0).
    for (iteration, set) in [(5u32, true), (5 + stamps, true), (stamps - 1, true), (stamps, false)] {
        if set {
            renderer.set_iteration(iteration);
        }
        assert_eq!(renderer.iteration(), iteration);
        renderer.iterate(&camera()).unwrap();
        let lanes = renderer.subgroup_layout().delivered();
        let wanted: HashSet<u32> = (0..samples).map(|i| choose(i, samples, iteration, s.sampler.seed, Distribution::Random, &tree, lanes, s.raycast.jitter, s.sampler.jitter_pattern).pixel).collect();
        let meta = renderer.deep_meta().unwrap();
        for &p in &wanted {
            assert_eq!(meta[p as usize][0], iteration, "iteration {iteration}: pixel {p} was sampled but holds a sample of iteration {}", meta[p as usize][0]);
        }
    }
    assert_validation_clean(ctx);
}

#[test]
fn distributions_have_the_intended_probabilities() {
    let (_guard, ctx) = gpu();
    // Coherent runs are as wide as the subgroups the device delivers (probed).
    let subgroup = frameless::measure::subgroups::probe(ctx, 64, None).unwrap().delivered();
    let mut tree = Tree::build(128, 96, 64).unwrap();
    // An uneven tiling: some leaves merged, others split, as after adaptation.
    let limits = frameless::frameless::tree::TreeLimits { min_area: 8, max_area: 128 * 96, ops: 8 };
    for k in 0..20u32 {
        let keys: Vec<u32> = (0..64u32).map(|p| if (p + k) % 5 == 0 { 0x8000_0000 } else { 0x8000_0000 + p * 7 + k }).collect();
        reference::tree::update(&mut tree, &keys, 0, &limits);
    }
    frameless::reference::check::invariants(&tree, None).unwrap();
    let samples = 200_000u32;
    // random: uniform over pixels, binned into 8x8-pixel blocks.
    let mut blocks = vec![0u64; (128 / 8) * (96 / 8)];
    for i in 0..samples {
        let c = choose(i, samples, 3, 1, Distribution::Random, &tree, subgroup, 0.0, JitterPattern::Random);
        blocks[((c.pixel / 128 / 8) * 16 + (c.pixel % 128) / 8) as usize] += 1;
    }
    let expected = vec![samples as f64 / blocks.len() as f64; blocks.len()];
    let x2 = chi_square(&blocks, &expected);
    assert!(x2 < chi_square_critical(blocks.len() as f64 - 1.0), "random: chi-square {x2}");
    // tiles: every leaf equally likely, and uniform inside it (by quadrant).
    let mut leaves = vec![0u64; 64];
    let mut quadrants = vec![0u64; 4];
    for i in 0..samples {
        let c = choose(i, samples, 3, 1, Distribution::Tiles, &tree, subgroup, 0.0, JitterPattern::Random);
        let leaf = c.leaf.unwrap();
        leaves[leaf as usize] += 1;
        let b = tree.nodes[tree.leaves[leaf as usize] as usize].bounds;
        let (x, y) = (c.pixel % 128, c.pixel / 128);
        assert!(x >= b[0] && x < b[2] && y >= b[1] && y < b[3], "a sample left its tile");
        if (b[2] - b[0]) % 2 == 0 && (b[3] - b[1]) % 2 == 0 {
            quadrants[(((x - b[0]) * 2 / (b[2] - b[0])) + 2 * ((y - b[1]) * 2 / (b[3] - b[1]))) as usize] += 1;
        }
    }
    let x2 = chi_square(&leaves, &vec![samples as f64 / 64.0; 64]);
    assert!(x2 < chi_square_critical(63.0), "tiles: chi-square over leaves {x2}");
    let total: u64 = quadrants.iter().sum();
    let x2 = chi_square(&quadrants, &vec![total as f64 / 4.0; 4]);
    assert!(x2 < chi_square_critical(3.0), "tiles: chi-square over quadrants {x2}");
    // coherent: every leaf gets the same number of samples, within one subgroup.
    let mut coherent = vec![0u64; 64];
    for i in 0..samples {
        coherent[choose(i, samples, 3, 1, Distribution::Coherent, &tree, subgroup, 0.0, JitterPattern::Random).leaf.unwrap() as usize] += 1;
    }
    let (lo, hi) = (coherent.iter().min().unwrap(), coherent.iter().max().unwrap());
    assert!(hi - lo <= subgroup as u64, "coherent: leaf counts {lo} .. {hi}");

    // The GPU's per-leaf sample counts are the reference's histogram, exactly.
    let tf = TransferFunction::preset("bone").unwrap();
    for distribution in [Distribution::Tiles, Distribution::Coherent] {
        let mut s = settings(128, 96, distribution, 64, 2.0);
        s.sample_counts = true;
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s.clone()).unwrap();
        renderer.iterate(&camera()).unwrap();
        let initial = Tree::build(128, 96, 64).unwrap();
        let n = s.samples_per_iteration();
        let mut expected = vec![0u32; 64];
        for i in 0..n {
            expected[choose(i, n, 0, 0, distribution, &initial, subgroup, 0.0, JitterPattern::Random).leaf.unwrap() as usize] += 1;
        }
        assert_eq!(renderer.leaf_samples().unwrap(), expected, "{distribution:?}: GPU sample counts per leaf");
    }
    assert_validation_clean(ctx);
}

#[test]
fn deep_buffer_keeps_newest_first_across_the_counter_wrap() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let mut s = settings(24, 16, Distribution::Random, 8, 1.5);
    s.sampler.depth = 4;
    let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
    let start = u32::MAX - 3;
    renderer.set_iteration(start);
    for _ in 0..8 {
        renderer.iterate(&camera()).unwrap();
    }
    let now = renderer.iteration().wrapping_sub(1);
    assert_eq!(now, 3, "the counter wrapped");
    let meta = renderer.deep_meta().unwrap();
    let ring = renderer.deep_ring().unwrap();
    let pixels = 24 * 16;
    let mut full = 0;
    for p in 0..pixels {
        // From the newest layer backwards the ages never decrease, and each is below 8.
        let mut last_age = 0u32;
        let mut valid = 0;
        for k in 0..4 {
            let layer = (ring[p] + 4 - k) % 4;
            let [iteration, packed] = meta[layer as usize * pixels + p];
            if packed & 0x8000_0000 == 0 {
                continue;
            }
            valid += 1;
            let age = now.wrapping_sub(iteration);
            assert!(age < 8, "pixel {p}: age {age} from iteration {iteration}");
            assert!(age >= last_age, "pixel {p}: layer order is not newest first");
            last_age = age;
        }
        if valid == 4 {
            full += 1;
        }
    }
    assert!(full > pixels / 2, "most pixels should hold four samples after 8 iterations at ratio 1.5 ({full})");
    assert_validation_clean(ctx);
}

#[test]
fn a_static_scene_converges_to_the_framed_image() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let (width, height) = (64, 48);
    let framed = framed_bucky(ctx, width, height, &camera());
    for (distribution, half) in [(Distribution::Random, false), (Distribution::Tiles, false), (Distribution::Coherent, false), (Distribution::Coherent, true)] {
        let mut s = settings(width, height, distribution, 64, 1.0);
        s.sampler.half_colour = half;
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
        for iteration in 0..60 {
            let times = renderer.iterate(&camera()).unwrap();
            assert!(times.ms("sample") > 0.0);
            if distribution != Distribution::Random {
                let tree = renderer.tree().unwrap();
                assert_eq!(tree.leaves.len(), 64);
                if let Err(e) = frameless::reference::check::invariants(&tree, None) {
                    panic!("{distribution:?} iteration {iteration}: {e}");
                }
            }
        }
        let image = renderer.image().unwrap();
        let meta = renderer.deep_meta().unwrap();
        let unsampled = meta.iter().filter(|m| m[1] & 0x8000_0000 == 0).count();
        assert_eq!(unsampled, 0, "{distribution:?}: {unsampled} pixels never sampled in 60 iterations");
        let max = image.iter().zip(&framed.colour).flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs())).fold(0f32, f32::max);
        // f16 colours hold 11 significant bits: half an ulp of values below 1 is 2^-12.
        let bound = if half { 1.0 / 4096.0 } else { 1e-5 };
        assert!(max < bound, "{distribution:?} (f16 colours: {half}): the converged raw image differs from the framed one by {max}");
    }
    assert_validation_clean(ctx);
}

fn luminance(c: [f32; 4]) -> f64 {
    0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64
}

#[test]
fn gradients_of_a_converged_static_scene_match_the_framed_image() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let (width, height) = (48, 40);
    let framed = framed_bucky(ctx, width, height, &camera());
    let mut s = settings(width, height, Distribution::Tiles, 32, 0.75);
    s.sampler.depth = 2;
    s.gradients = true;
    let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
    for _ in 0..40 {
        renderer.iterate(&camera()).unwrap();
    }
    // Once every layer holds a sample, every neighbour shows the framed colour: g_x, g_y of
    // the pixels sampled last are the framed image's absolute luminance differences (thesis
    // 2.4.1, clamped at the border), g_t is 0, and g.w is the pixel's framed luminance.
    let last = renderer.iteration().wrapping_sub(1);
    let (meta, gradient) = (renderer.deep_meta().unwrap(), renderer.deep_gradient().unwrap());
    let pixels = (width * height) as usize;
    assert!(meta.iter().all(|m| m[1] & 0x8000_0000 != 0), "some layer never got a sample");
    let lum = |x: u32, y: u32| luminance(framed.colour[(y * width + x) as usize]);
    let mut checked = 0;
    for (p, record) in gradient.iter().enumerate() {
        if record.history != [last, 1, 0, 0] {
            continue;
        }
        let g = record.g;
        let (x, y) = ((p as u32) % width, (p as u32) / width);
        let here = lum(x, y);
        let gx = 0.5 * ((lum(x.saturating_sub(1), y) - here).abs() + (lum((x + 1).min(width - 1), y) - here).abs());
        let gy = 0.5 * ((lum(x, y.saturating_sub(1)) - here).abs() + (lum(x, (y + 1).min(height - 1)) - here).abs());
        assert!((g[0] as f64 - gx).abs() < 1e-5 && (g[1] as f64 - gy).abs() < 1e-5, "pixel ({x}, {y}): gradient {g:?}, framed ({gx}, {gy})");
        assert!(g[2].abs() < 1e-5, "pixel ({x}, {y}): temporal gradient {} of a static scene", g[2]);
        assert!((g[3] as f64 - here).abs() < 1e-5, "pixel ({x}, {y}): luminance {} against framed {here}", g[3]);
        checked += 1;
    }
    assert!(checked > pixels / 3, "only {checked} samples from the last iteration");
    assert_validation_clean(ctx);
}

/// Hit and miss leaves of `tree` checked against the framed rays under `test` (the box hit
/// bit, or an opacity above 0 for matter): (hit, miss, hit leaves without a hitting ray).
/// Every leaf is sampled each iteration in the tests that call it, without jitter, so each
/// sample marches its pixel's framed ray.
fn hit_states_against_rays(tree: &Tree, framed: &frameless::framed::render::Frame, width: u32, test: HitTest) -> (u32, u32, u32) {
    let hits = |p: usize| match test {
        HitTest::Box => framed.ray_info[p] & 0x8000_0000 != 0,
        HitTest::Matter => framed.colour[p][3] > 0.0,
    };
    let (mut hit, mut miss, mut stale) = (0, 0, 0);
    for (position, &slot) in tree.leaves.iter().enumerate() {
        let b = tree.nodes[slot as usize].bounds;
        let rays: Vec<bool> = (b[1]..b[3]).flat_map(|y| (b[0]..b[2]).map(move |x| (x, y))).map(|(x, y)| hits((y * width + x) as usize)).collect();
        let state = tree.leaf_state[position];
        // Every ray a hit means hit (or undefined: a leaf the last split_merge created).
        if rays.iter().all(|&h| h) {
            assert_ne!(state, frameless::frameless::tree::LEAF_MISS, "leaf {position} {b:?}: every ray hits ({test:?})");
        }
        if state == frameless::frameless::tree::LEAF_HIT {
            hit += 1;
            stale += rays.iter().all(|&h| !h) as u32;
        } else if state == frameless::frameless::tree::LEAF_MISS {
            miss += 1;
        }
    }
    (hit, miss, stale)
}

#[test]
fn leaf_hit_states_follow_the_rays() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let (width, height) = (64, 48);
    let framed = framed_bucky(ctx, width, height, &Camera::orbit(30.0, 20.0, 3.0, 40.0));
    let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, settings(width, height, Distribution::Coherent, 64, 1.0)).unwrap();
    for _ in 0..10 {
        renderer.iterate(&Camera::orbit(30.0, 20.0, 3.0, 40.0)).unwrap();
    }
    let (hit, miss, stale) = hit_states_against_rays(&renderer.tree().unwrap(), &framed, width, HitTest::Box);
    assert_eq!(stale, 0, "hit leaves without a ray that hits the box");
    assert!(hit > 0 && miss > 0, "{hit} hit and {miss} miss leaves: the camera should see both");
    assert!(hit + miss >= 56, "only {} of 64 leaves have a state after 10 iterations", hit + miss);
    assert_validation_clean(ctx);
}

/// With the matter test a ray hits only where it meets something visible: the leaves follow
/// the framed rays' opacity, and the empty space inside the box adds miss leaves.
#[test]
fn matter_hit_states_follow_the_visible_rays() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let (width, height) = (64, 48);
    let view = Camera::orbit(30.0, 20.0, 3.0, 40.0);
    let framed = framed_bucky(ctx, width, height, &view);
    let mut misses = Vec::new();
    for hit_test in [HitTest::Box, HitTest::Matter] {
        let s = (settings(width, height, Distribution::Coherent, 64, 1.0)).with(|c| c.sampler.hit_test = hit_test);
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
        for _ in 0..10 {
            renderer.iterate(&view).unwrap();
        }
        let tree = renderer.tree().unwrap();
        let (hit, miss, stale) = hit_states_against_rays(&tree, &framed, width, hit_test);
        assert_eq!(stale, 0, "{hit_test:?}: hit leaves without a hitting ray");
        assert!(hit > 0 && miss > 0, "{hit_test:?}: {hit} hit and {miss} miss leaves");
        misses.push(miss);
    }
    assert!(misses[1] > misses[0], "miss leaves: {} with the box test, {} with the matter test", misses[0], misses[1]);
    assert_validation_clean(ctx);
}

/// After the camera moves away, per-view hit states are those of the new view after one
/// iteration; the thesis' sticky ones keep leaves the box has left in the hit state.
#[test]
fn per_view_hit_states_follow_a_change_of_view() {
    use frameless::frameless::tree::HitStates;
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let (width, height) = (64, 48);
    let (near, far) = (Camera::orbit(30.0, 20.0, 1.6, 40.0), Camera::orbit(30.0, 20.0, 4.0, 40.0));
    let framed = framed_bucky(ctx, width, height, &far);
    for hit_states in [HitStates::PerView, HitStates::Sticky] {
        let s = (settings(width, height, Distribution::Coherent, 64, 1.0)).with(|c| c.sampler.hit_states = hit_states);
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
        for _ in 0..10 {
            renderer.iterate(&near).unwrap();
        }
        renderer.iterate(&far).unwrap();
        let (hit, miss, stale) = hit_states_against_rays(&renderer.tree().unwrap(), &framed, width, HitTest::Box);
        match hit_states {
            HitStates::PerView => assert!(stale == 0 && miss > 0 && hit > 0, "per view: {hit} hit ({stale} stale), {miss} miss"),
            HitStates::Sticky => assert!(stale > 0, "sticky: no stale hit leaf ({hit} hit, {miss} miss)"),
        }
    }
    assert_validation_clean(ctx);
}

#[test]
fn simd_utilisation_is_counted_exactly() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let (width, height) = (64, 48);
    // Every sample's ray is the framed ray through its pixel centre (no jitter): the framed
    // renderer's step counts give each lane's steps.
    let framed = framed_bucky(ctx, width, height, &camera());
    // The last case asks for the smallest subgroup size the device allows, where it lets
    // kernels choose.
    let required = ctx.info().subgroup_size_control.then_some(ctx.info().min_subgroup_size);
    let strata = TileOrder::Strata;
    for (distribution, workgroup, subgroup_size, order) in [(Distribution::Random, 64, None, TileOrder::Permuted), (Distribution::Tiles, 64, None, TileOrder::Permuted), (Distribution::Coherent, 64, None, TileOrder::Permuted), (Distribution::Coherent, 48, None, TileOrder::Permuted), (Distribution::Tiles, 256, None, TileOrder::Permuted), (Distribution::Coherent, 64, required, TileOrder::Permuted), (Distribution::Coherent, 64, None, strata), (Distribution::Coherent, 48, required, strata)] {
        let mut s = settings(width, height, distribution, 32, 0.6);
        s.sampler.tile_order = order;
        s.sampler.count_steps = true;
        s.sampler.seed = 5;
        s.sampler.workgroup = workgroup;
        s.sampler.subgroup_size = subgroup_size.unwrap_or(0);
        let samples = s.samples_per_iteration();
        let tree = Tree::build(width, height, 32).unwrap();
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
        renderer.iterate(&camera()).unwrap();
        let stats = renderer.coherence().unwrap().expect("counting is on");

        // The device's own grouping of invocations into subgroups, partial ones included.
        let layout = renderer.subgroup_layout().clone();
        eprintln!("{distribution:?}, workgroup {workgroup}: {}", layout.describe());
        let invocations = samples.div_ceil(workgroup) * workgroup;
        let choices: Vec<u32> = (0..invocations).map(|i| reference::sample::choose_in_workgroups(workgroup, i, samples, 0, 5, distribution, order, &tree, layout.delivered(), 0.0, JitterPattern::Random, None, None).pixel).collect();
        let steps: Vec<u32> = (0..invocations).map(|i| if i < samples { framed.ray_info[choices[i as usize] as usize] & 0x7FFF_FFFF } else { 0 }).collect();
        let mut expected = frameless::frameless::sample::CoherenceStats::default();
        // Subgroups never span two workgroups; slots count at the advertised width.
        for (w, group) in steps.chunks(workgroup as usize).enumerate() {
            for members in &layout.subgroups {
                // The spread of the live lanes' pixels around their centroid (floored), L1.
                let live: Vec<u32> = members.iter().map(|&m| w as u32 * workgroup + m).filter(|&i| i < samples).collect();
                if !live.is_empty() {
                    let xy: Vec<(u32, u32)> = live.iter().map(|&i| (choices[i as usize] % width, choices[i as usize] / width)).collect();
                    let n = xy.len() as u32;
                    let (cx, cy) = (xy.iter().map(|p| p.0).sum::<u32>() / n, xy.iter().map(|p| p.1).sum::<u32>() / n);
                    expected.spread += xy.iter().map(|p| (p.0.abs_diff(cx) + p.1.abs_diff(cy)) as u64).sum::<u64>();
                    expected.lanes += n as u64;
                }
                let lanes: Vec<u32> = members.iter().map(|&m| group[m as usize]).collect();
                let (sum, most) = (lanes.iter().sum::<u32>(), *lanes.iter().max().unwrap());
                if most == 0 {
                    continue;
                }
                let slots = most * layout.advertised;
                expected.lane_steps += sum as u64;
                expected.lane_slots += slots as u64;
                expected.subgroups += 1;
                let bin = if sum < 1 << 27 { sum * 20 / slots } else { (sum as f32 / slots as f32 * 20.0) as u32 };
                expected.histogram[bin.min(19) as usize] += 1;
            }
        }
        assert_eq!(stats, expected, "{distribution:?}, workgroup {workgroup}");
        let u = stats.utilisation();
        assert!(u > 0.0 && u <= 1.0, "{distribution:?}: utilisation {u}");
        eprintln!("{distribution:?}, workgroup {workgroup}: SIMD utilisation {u:.3} over {} subgroups, spread {:.2} pixels a lane", stats.subgroups, stats.spread_per_lane());
    }
    assert_validation_clean(ctx);
}

/// Modelled warps (`sampler.model_lanes`): at the width the device delivers, the
/// `model_warps` stage's figures are the native counter's bit for bit, on the counter test's
/// configurations (distributions, workgroups, subgroup sizes, tile orders) and two volumes,
/// over iterations whose trees differ; at every width up to the workgroup they are the CPU
/// reference's from what the sampler wrote; and at 32 and 64 lanes the whole chain is the
/// CPU's: the pixels as `reference::sample` lays runs out for that width, the steps the framed
/// renderer's, the figures `reference::model_warps`.
#[test]
fn modelled_warps_equal_the_native_counter_and_the_cpu_reference() {
    use frameless::reference::model_warps::model_warps;
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let (width, height) = (64, 48);
    let required = ctx.info().subgroup_size_control.then_some(ctx.info().min_subgroup_size);
    let strata = TileOrder::Strata;
    let configurations = [(Distribution::Random, 64, None, TileOrder::Permuted), (Distribution::Tiles, 64, None, TileOrder::Permuted), (Distribution::Coherent, 64, None, TileOrder::Permuted), (Distribution::Coherent, 48, None, TileOrder::Permuted), (Distribution::Tiles, 256, None, TileOrder::Permuted), (Distribution::Coherent, 64, required, TileOrder::Permuted), (Distribution::Coherent, 64, None, strata), (Distribution::Coherent, 48, required, strata)];
    let base = |distribution, workgroup, subgroup_size: Option<u32>, order, lanes| {
        settings(width, height, distribution, 32, 0.6).with(|c| { c.sampler.tile_order = order; c.sampler.seed = 5; c.sampler.workgroup = workgroup; c.sampler.subgroup_size = subgroup_size.unwrap_or(0); c.sampler.model_lanes = lanes; })
    };
    let mut compared = 0;
    for volume in ["bucky", "jet"] {
        for &(distribution, workgroup, subgroup_size, order) in &configurations {
            let layout = frameless::measure::subgroups::probe(ctx, workgroup, subgroup_size).unwrap();
            let delivered = layout.delivered();
            // The native counter forms the device's subgroups: where they are runs of consecutive
            // invocations, a modelled warp of the delivered width is one. Where the device
            // launches partial subgroups (fewer lanes than it advertises), the native counter
            // counts slots at the advertised width: the same warps, each slot count scaled.
            let consecutive = layout.subgroups.iter().all(|s| s.windows(2).all(|w| w[1] == w[0] + 1) && s[0] % delivered == 0);
            let partial = layout.advertised != delivered;
            let s = base(distribution, workgroup, subgroup_size, order, delivered).with(|c| c.sampler.count_steps = true);
            let mut renderer = FramelessRenderer::new(ctx, procedural(volume, Some(48)).unwrap(), &tf, s).unwrap();
            for i in 0..3 {
                let samples = renderer.samples();
                renderer.iterate(&Camera::orbit(30.0 + 7.0 * i as f64, 20.0, 1.6, 40.0)).unwrap();
                let (native, modelled) = (renderer.coherence().unwrap().unwrap(), renderer.modelled_warps().unwrap().unwrap());
                let invocations = renderer.model_warps().unwrap().download_invocations(ctx, samples).unwrap();
                assert_eq!(modelled, model_warps(&invocations, workgroup, delivered, width), "{volume} {distribution:?} {order:?}, workgroup {workgroup}: the stage against its reference");
                if consecutive && !partial {
                    assert_eq!(modelled, native, "{volume} {distribution:?} {order:?}, workgroup {workgroup}, {delivered} lanes, iteration {i}: modelled against native");
                    compared += 1;
                } else if consecutive {
                    let at_advertised = frameless::frameless::sample::CoherenceStats { lane_slots: modelled.lane_slots * (layout.advertised / delivered) as u64, histogram: native.histogram, ..modelled };
                    assert_eq!(at_advertised, native, "{volume} {distribution:?}, workgroup {workgroup}: partial subgroups of {delivered} lanes, {} advertised", layout.advertised);
                    compared += 1;
                } else {
                    eprintln!("{volume} {distribution:?}, workgroup {workgroup}: not consecutive subgroups ({}): native not compared", layout.describe());
                }
            }
        }
    }
    assert!(compared > 0, "no configuration had consecutive subgroups to compare the native counter with");
    // The whole chain on the CPU at modelled widths the device need not have.
    let framed = framed_bucky(ctx, width, height, &camera());
    let tree = Tree::build(width, height, 32).unwrap();
    for lanes in [4, 16, 32, 64] {
        for (distribution, order) in [(Distribution::Random, TileOrder::Permuted), (Distribution::Coherent, TileOrder::Permuted), (Distribution::Coherent, strata)] {
            let s = base(distribution, 64, None, order, lanes);
            let samples = s.samples_per_iteration();
            let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
            renderer.iterate(&camera()).unwrap();
            let modelled = renderer.modelled_warps().unwrap().unwrap();
            let invocations: Vec<[u32; 2]> = (0..samples.div_ceil(64) * 64)
                .map(|i| match i < samples {
                    true => {
                        let pixel = reference::sample::choose_in_workgroups(64, i, samples, 0, 5, distribution, order, &tree, lanes, 0.0, JitterPattern::Random, None, None).pixel;
                        [framed.ray_info[pixel as usize] & 0x7FFF_FFFF, pixel]
                    }
                    false => [0, frameless::shaders::interface::NONE],
                })
                .collect();
            assert_eq!(renderer.model_warps().unwrap().download_invocations(ctx, samples).unwrap(), invocations, "{distribution:?} {order:?} at {lanes} lanes: the sampler's pixels and steps");
            assert_eq!(modelled, model_warps(&invocations, 64, lanes, width), "{distribution:?} {order:?} at {lanes} lanes");
            let u = modelled.utilisation();
            assert!(u > 0.0 && u <= 1.0 && modelled.lane_slots % lanes as u64 == 0, "{distribution:?} at {lanes} lanes: utilisation {u}");
            eprintln!("{distribution:?} {order:?} at {lanes} modelled lanes: utilisation {u:.3}, {} warp iterations, spread {:.2}", modelled.lane_slots / lanes as u64, modelled.spread_per_lane());
        }
    }
    assert_validation_clean(ctx);
}

/// Modelled lines (`sampler.model_lines`): the replay is the sampler's march (every lane's
/// steps as the sampler recorded them), in every volume layout, with and without shading and
/// empty-space skipping, and with adaptive steps; the counts equal `reference::model_lines`' from the kernel's trace of
/// what each lane read, at 4 to 64 lanes; and a coherent layout reads fewer lines a request
/// than random sampling's.
#[test]
fn modelled_lines_replay_the_sampler_and_count_as_the_cpu_reference() {
    use frameless::data::settings::VolumeMemory;
    use frameless::reference::model_lines::model_lines;
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    // 64 samples: one sampling workgroup, one replaying workgroup, every round of it traced.
    let (width, height) = (16, 16);
    let rounds = 600;
    let layouts = [(VolumeMemory::Image, false, true, 0.0), (VolumeMemory::Buffer, false, true, 0.0), (VolumeMemory::Neighbours, true, true, 0.0), (VolumeMemory::Bricks, false, true, 0.0), (VolumeMemory::Neighbours, false, false, 0.0), (VolumeMemory::Image, false, true, 0.1)];
    for (memory, shading, skipping, adaptive) in layouts {
        // Every width for one layout, 8 and 32 lanes for the others.
        let widths: &[u32] = if shading { &[4, 8, 16, 32, 64] } else { &[8, 32] };
        for &lanes in widths {
            let s = settings(width, height, Distribution::Coherent, 16, 0.25).with(|c| { c.raycast.volume_memory = memory; c.raycast.shading = shading; c.raycast.empty_space_skipping = skipping; c.raycast.adaptive = adaptive; c.sampler.model_lanes = lanes; c.sampler.model_lines = true; c.sampler.seed = 3; });
            assert_eq!(s.samples_per_iteration(), 64);
            let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
            renderer.trace_model_lines(rounds).unwrap();
            renderer.iterate(&camera()).unwrap();
            let stats = renderer.modelled_lines().unwrap().unwrap();
            let (trace, reads) = renderer.model_lines_trace().unwrap().unwrap();
            let round_words = (reads as usize + 1) * 64;
            assert!(trace[trace.len() - round_words..].iter().all(|&w| w == frameless::shaders::interface::NONE), "{memory:?}: more than {rounds} rounds");
            let recorded: u64 = renderer.model_warps().unwrap().download_invocations(ctx, 64).unwrap().iter().map(|i| i[0] as u64).sum();
            let what = format!("{memory:?}, shading {shading}, skipping {skipping}, adaptive {adaptive}, {lanes} lanes");
            assert_eq!((stats.mismatches, stats.steps), (0, recorded), "{what}: the replay takes the sampler's steps");
            assert!(stats.steps > 0 && stats.requests > 0, "{what}: {stats:?}");
            let cpu = model_lines(&trace, reads, lanes);
            assert_eq!((stats.lines, stats.requests, stats.cells, stats.rounds), (cpu.lines, cpu.requests, cpu.cells, cpu.rounds), "{what}: the stage against its reference");
            assert_eq!(stats.cells > 0, skipping, "{what}: macro cells looked up only with empty-space skipping");
            eprintln!("{what}: {:.2} lines a request, {:.2} a warp step, {:.2} cells a warp step", stats.lines_per_request(), stats.lines_per_step(), stats.cells_per_step());
        }
    }
    // Neighbouring rays read neighbouring words: coherent runs touch fewer lines a request than
    // random samples, at 32 lanes.
    let per_request = |distribution| {
        let s = settings(64, 48, distribution, 32, 0.6).with(|c| { c.sampler.model_lanes = 32; c.sampler.model_lines = true; c.sampler.seed = 5; });
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
        renderer.iterate(&camera()).unwrap();
        let stats = renderer.modelled_lines().unwrap().unwrap();
        assert_eq!(stats.mismatches, 0);
        stats.lines_per_request()
    };
    let (random, coherent) = (per_request(Distribution::Random), per_request(Distribution::Coherent));
    assert!(coherent < random, "coherent {coherent:.2} lines a request against random {random:.2}");
    assert_validation_clean(ctx);
}

/// Two renderers with the same settings and seed, moving the same way, show bit-identical
/// images: no stage's result depends on the order in which invocations run. Without jitter:
/// two samples of one pixel in one iteration are then the same ray and the same colour, so
/// the order in which they take ring layers does not show (with jitter it does; see README).
#[test]
fn the_loop_is_reproducible_for_every_filter() {
    use frameless::frameless::reconstruct::Reconstruction;
    use frameless::scene::Motion;
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let motion = Motion::Rotate(3.0, glam::DVec3::Y);
    let mut failures = Vec::new();
    for name in ["raw", "gauss", "adaptive_gauss", "age", "dayal", "dayal+hit"] {
        let mut s = settings(160, 120, Distribution::Coherent, 256, 0.75);
        s.reconstruction = Reconstruction::parse(name).unwrap();
        s.sampler.depth = 4;
        let images: Vec<Vec<[f32; 4]>> = (0..2)
            .map(|_| {
                let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s.clone()).unwrap();
                for i in 0..20 {
                    renderer.iterate(&motion.camera(&camera(), i)).unwrap();
                }
                renderer.image().unwrap()
            })
            .collect();
        let differing = images[0].iter().zip(&images[1]).filter(|(a, b)| a.map(f32::to_bits) != b.map(f32::to_bits)).count();
        if differing > 0 {
            failures.push(format!("{name}: {differing} pixels"));
        }
    }
    assert!(failures.is_empty(), "pixels differ between two identical runs: {failures:?}");
    assert_validation_clean(ctx);
}

/// Allocation by score: the `allocate` stage against its reference (a start within one run,
/// the total exact), and the sampler's choices exactly as the reference makes them from the
/// same starts, in a converging scene whose scores differ from leaf to leaf: the leaves
/// with the highest scores get more samples than an equal share.
#[test]
fn allocation_by_score_shares_the_runs_by_the_scores() {
    use frameless::frameless::allocate::{phase, runs_of, Allocate};
    use frameless::data::settings::Allocation;
    let (_guard, ctx) = gpu();
    // The stage alone, on scores with zeros, NaN and a wide range.
    let tree = Tree::build(160, 120, 300).unwrap();
    let buffers = frameless::frameless::tree::TreeBuffers::new(ctx, &tree).unwrap();
    let scores: Vec<f32> = (0..300).map(|i| match i % 7 { 0 => 0.0, 1 => f32::NAN, 2 => 1e6, _ => (i as f32).sqrt() }).collect();
    buffers.leaf_score.upload(ctx, bytemuck::cast_slice(&scores)).unwrap();
    let allocate = Allocate::new(ctx, 300).unwrap();
    for (runs, iteration) in [(5000, 0), (1234, 5), (150, 17)] {
        let mut recorder = frameless::gpu::Recorder::new(ctx, "allocate test").unwrap();
        recorder.scope("allocate", |r| allocate.record(r, &buffers, runs, iteration));
        recorder.submit().unwrap();
        let gpu: Vec<u32> = bytemuck::pod_collect_to_vec(&allocate.run_start.download(ctx).unwrap()[..301 * 4]);
        let expected = reference::allocate::allocate(&scores, runs, phase(iteration));
        assert_eq!(gpu[300], runs);
        assert!(gpu.windows(2).all(|w| w[0] <= w[1]), "runs {runs}: the starts do not rise");
        for (leaf, (&g, &e)) in gpu.iter().zip(&expected).enumerate() {
            assert!(g.abs_diff(e) <= 1, "runs {runs}, leaf {leaf}: start {g} against {e}");
        }
    }
    // In the loop: the choices of the iteration after 8 converging ones, in either order of
    // a tile's places.
    let tf = TransferFunction::preset("bone").unwrap();
    for order in [TileOrder::Permuted, TileOrder::Strata] {
        let mut s = settings(96, 72, Distribution::Coherent, 64, 0.25);
        s.sampler.allocation = Allocation::Score;
        s.sampler.tile_order = order;
        s.limits = Some(frameless::frameless::tree::TreeLimits { min_area: 1, max_area: u32::MAX, ops: 0 });
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s.clone()).unwrap();
        for _ in 0..8 {
            renderer.iterate(&camera()).unwrap();
        }
        let tree = renderer.tree().unwrap();
        let times = renderer.iterate(&camera()).unwrap();
        assert!(times.dispatches.iter().any(|d| d.kernel == "allocate"), "allocate dispatched");
        let starts = renderer.run_starts().unwrap().unwrap();
        let samples = s.samples_per_iteration();
        let lanes = renderer.subgroup_layout().delivered();
        assert_eq!(starts[64], runs_of(samples, s.sampler.workgroup, lanes));
        let expected: HashSet<u32> = (0..samples).map(|i| reference::sample::choose_in_workgroups(s.sampler.workgroup, i, samples, 8, s.sampler.seed, Distribution::Coherent, order, &tree, lanes, 0.0, JitterPattern::Random, Some(&starts), None).pixel).collect();
        let meta = renderer.deep_meta().unwrap();
        let sampled: HashSet<u32> = (0..meta.len() as u32).filter(|&p| meta[p as usize][0] == 8 && meta[p as usize][1] & frameless::shaders::interface::SAMPLE_VALID != 0).collect();
        assert!(sampled == expected, "{order}: {} pixels sampled in iteration 8, {} expected", sampled.len(), expected.len());
        let counts: Vec<u32> = starts.windows(2).map(|w| w[1] - w[0]).collect();
        let (least, most) = (counts.iter().min().unwrap(), counts.iter().max().unwrap());
        assert!(most > &(2 * least.max(&1)), "{order}: runs per leaf {least} ..= {most}: the scores should make a difference");
    }
    assert_validation_clean(ctx);
}

/// `ratio_of = "covered"` (thesis 5.2.3): the ratio applies to the pixels of the leaves not
/// known to miss, as `assess` counted them on the tree the iteration sampled (the reference's
/// count on the same tree: with no tree operations the tree after the iteration is that
/// tree), so bucky small on screen gets a fraction of the image's samples, never fewer than
/// one a leaf.
#[test]
fn the_ratio_of_the_covered_pixels_follows_the_hit_states() {
    use frameless::frameless::covered_samples;
    use frameless::data::settings::RatioOf;
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let (width, height) = (128, 96);
    let far = Camera::orbit(30.0, 20.0, 4.0, 40.0);
    for ops in [0, 8] {
        let mut s = settings(width, height, Distribution::Coherent, 64, 0.5);
        s.sampler.ratio_of = RatioOf::Covered;
        if ops == 0 {
            s.limits = Some(frameless::frameless::tree::TreeLimits { min_area: 1, max_area: u32::MAX, ops: 0 });
        }
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s.clone()).unwrap();
        assert_eq!(renderer.samples(), s.samples_per_iteration(), "the first iteration knows nothing covered yet");
        for _ in 0..12 {
            renderer.iterate(&far).unwrap();
            let covered = renderer.covered_pixels().expect("counted");
            if ops == 0 {
                assert_eq!(covered, reference::tree::covered_pixels(&renderer.tree().unwrap()), "covered pixels against the reference");
            }
            assert_eq!(renderer.samples(), covered_samples(0.5, covered, width * height, 64));
        }
        let covered = renderer.covered_pixels().unwrap();
        assert!(covered > 0 && covered < width * height / 2, "bucky far away covers {covered} of {} pixels", width * height);
        assert!(renderer.samples() < s.samples_per_iteration() / 2 && renderer.samples() >= 64, "{} samples", renderer.samples());
    }
    assert_eq!(covered_samples(0.5, 0, 10_000, 64), 64, "nothing covered: one a leaf");
    assert_eq!(covered_samples(0.5, 10_000, 10_000, 64), 5_000, "all covered: the image's ratio");
    assert_eq!(covered_samples(0.001, 0, 1_000, 64), 1, "never more than the image's ratio gives");
    assert_validation_clean(ctx);
}

/// The volume in bricks changes nothing the loop shows: the same images, bit for bit, as the
/// packed neighbours unbricked, for a moving camera over a volume of many partial bricks;
/// and the sampler is built for bricks only when asked for (BRICKED, constant 18).
#[test]
fn a_bricked_volume_gives_the_same_frameless_images() {
    use frameless::scene::Motion;
    use frameless::data::settings::VolumeMemory;
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let motion = Motion::Rotate(4.0, glam::DVec3::Y);
    let run = |memory: VolumeMemory| {
        let mut s = settings(96, 72, Distribution::Coherent, 64, 0.5);
        s.raycast.volume_memory = memory;
        let mut renderer = FramelessRenderer::new(ctx, procedural("chameleon", Some(80)).unwrap(), &tf, s).unwrap();
        let mut bricked = None;
        let mut images = Vec::new();
        for i in 0..8 {
            let times = renderer.iterate(&motion.camera(&camera(), i)).unwrap();
            let sample = times.dispatches.iter().find(|d| d.kernel == "sample").expect("sample dispatched");
            bricked = sample.spec_constants.iter().find(|c| c.0 == "BRICKED").map(|c| c.1);
            images.push(renderer.image().unwrap());
        }
        (images, bricked)
    };
    let (plain, plain_flag) = run(VolumeMemory::Neighbours);
    let (bricks, bricks_flag) = run(VolumeMemory::Bricks);
    assert_eq!((plain_flag, bricks_flag), (Some(0), Some(1)));
    for (i, (a, b)) in plain.iter().zip(&bricks).enumerate() {
        let differing = a.iter().zip(b).filter(|(p, q)| p.map(f32::to_bits) != q.map(f32::to_bits)).count();
        assert_eq!(differing, 0, "iteration {i}: {differing} pixels differ between the bricked and the plain volume");
    }
    assert_validation_clean(ctx);
}

/// What one iteration dispatches, as the recorder saw it (kernel names and specialization
/// constants), for scenes that ask for different effects: only what a scene calls for is
/// compiled in and dispatched.
#[test]
fn only_the_effects_a_scene_calls_for_are_dispatched() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let base = "[image]\nwidth = 64\nheight = 48\n[sampler]\nleaves = 64\n";
    // The specialization constants by their names in the kernels.
    let spec = |d: &frameless::gpu::Dispatched, name: &str| d.spec_constants.iter().find(|c| c.0 == name).map(|c| c.1);
    let tree_stages = ["assess", "sort_rank", "condition", "split_merge"];
    let cases: [(&str, &str, &[&str], &[(&str, u32)]); 12] = [
        ("plain static", "", &["sample", "reconstruct.raw", "assess", "sort_rank", "condition", "split_merge"], &[("SHADING", 0), ("DEPTH", 1), ("HIT_FEEDBACK", 1), ("SAMPLE_COUNTS", 0), ("COHERENCE", 0), ("JITTER", 0), ("MODEL_WARPS", 0), ("ADAPTIVE", 0)]),
        ("adaptive steps", "[raycast]\nadaptive = 0.1\n", &["sample", "reconstruct.raw", "assess", "sort_rank", "condition", "split_merge"], &[("ADAPTIVE", 1), ("PREINTEGRATED", 0)]),
        ("shading", "[raycast]\nshading = true\n", &["sample", "reconstruct.raw", "assess", "sort_rank", "condition", "split_merge"], &[("SHADING", 1), ("JITTER", 0)]),
        ("depth 4 with Dayal", "[sampler]\ndepth = 4\n[filter]\nname = \"dayal\"\n", &["sample", "gradients", "leaf_map", "reconstruct.dayal", "assess", "sort_rank", "condition", "split_merge"], &[("DEPTH", 4), ("SAMPLE_COUNTS", 1)]),
        ("age+hit", "[filter]\nname = \"age+hit\"\n", &["sample", "leaf_map", "reconstruct.age", "hit", "assess", "sort_rank", "condition", "split_merge"], &[("DEPTH", 1), ("SAMPLE_COUNTS", 0)]),
        ("temporal score", "[sampler]\ntemporal = 8.0\n", &["sample", "gradients", "reconstruct.raw", "assess", "sort_rank", "condition", "split_merge"], &[("SAMPLE_COUNTS", 0)]),
        ("random sampling", "[sampler]\ndistribution = \"random\"\n", &["sample", "reconstruct.raw"], &[("DISTRIBUTION", 0), ("HIT_FEEDBACK", 0), ("SAMPLE_COUNTS", 0)]),
        ("jitter", "[raycast]\njitter = 0.3\n", &["sample", "reconstruct.raw", "assess", "sort_rank", "condition", "split_merge"], &[("JITTER", 1)]),
        ("tree check", "[sampler]\ncheck_every = 1\n", &["sample", "reconstruct.raw", "assess", "sort_rank", "condition", "split_merge", "check", "check"], &[("JITTER", 0)]),
        ("modelled warps", "[sampler]\nmodel_lanes = 32\n", &["sample", "model_warps", "reconstruct.raw", "assess", "sort_rank", "condition", "split_merge"], &[("MODEL_WARPS", 1), ("COHERENT_LANES", 32), ("COHERENCE", 0)]),
        ("modelled lines", "[sampler]\nmodel_lanes = 32\nmodel_lines = true\n", &["sample", "model_warps", "model_lines", "reconstruct.raw", "assess", "sort_rank", "condition", "split_merge"], &[("MODEL_WARPS", 1), ("COHERENT_LANES", 32)]),
        ("image made smaller", "[sampler]\nimage_sample_distance = 2.0\n", &["sample", "reconstruct.raw", "upscale", "assess", "sort_rank", "condition", "split_merge"], &[("JITTER", 0)]),
    ];
    for (label, extra, kernels, sample_constants) in cases {
        let parse = |text: &str| frameless::scene::Scene::parse(text).unwrap_or_else(|e| panic!("{label}: {e}"));
        let mut scene = parse(base);
        scene.overlay(&parse(extra));
        let scene = scene.resolve().unwrap();
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, scene.settings).unwrap();
        let times = renderer.iterate(&camera()).unwrap();
        let names: Vec<&str> = times.dispatches.iter().map(|d| d.kernel.as_str()).collect();
        assert_eq!(names, kernels, "{label}: the kernels dispatched");
        let sample = &times.dispatches[0];
        for &(name, value) in sample_constants {
            assert_eq!(spec(sample, name), Some(value), "{label}: sample.comp's {name}");
        }
        if let Some(assess) = times.dispatches.iter().find(|d| d.kernel == "assess") {
            assert_eq!(spec(assess, "TEMPORAL"), Some(label.starts_with("temporal") as u32), "{label}: TEMPORAL");
        }
        if label == "random sampling" {
            assert!(names.iter().all(|n| !tree_stages.contains(n)), "{label}: no tree stage");
        }
    }
    assert_validation_clean(ctx);
}

#[test]
fn an_image_made_smaller_is_upscaled_as_its_reference_says_and_spans_the_shown_view() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    // An odd size and a distance that divides neither side.
    let (width, height, distance) = (101, 77, 2.5);
    let mut s = settings(width, height, Distribution::Coherent, 16, 1.0);
    s.sampler.image_sample_distance = distance;
    assert!(s.upscales() && s.stages().contains(&"upscale"));
    let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
    let (made_width, made_height) = frameless::framed::upscale::made_size((width, height), distance);
    assert_eq!((made_width, made_height), (40, 31));
    assert_eq!((renderer.settings().image.width, renderer.settings().image.height), (made_width, made_height));
    assert_eq!(renderer.shown_size(), (width, height));
    for _ in 0..60 {
        let times = renderer.iterate(&camera()).unwrap();
        assert!(times.ms("upscale") > 0.0);
    }
    let unsampled = renderer.deep_meta().unwrap().iter().filter(|m| m[1] & 0x8000_0000 == 0).count();
    assert_eq!(unsampled, 0, "{unsampled} pixels of the made image never sampled in 60 iterations");
    let made = renderer.made_image().unwrap();
    let shown = renderer.image().unwrap();
    assert_eq!(shown.len(), (width * height) as usize);
    assert!(shown.iter().flatten().all(|c| c.is_finite()));
    // The kernel against its reference, fed the same made image: f32 bilinear weights in the
    // same order, a few roundings apart.
    let reference = frameless::reference::upscale::upscale(&made, made_width, made_height, width, height);
    let max = shown.iter().zip(&reference).flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs())).fold(0f32, f32::max);
    assert!(max < 1e-6, "upscale differs from its reference by {max}");
    // The made image is the framed image of the made size whose rays span the shown image's
    // field of view (its aspect, not the rounded sides'), once every pixel has its sample.
    let framed = FramedRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, RenderSettings::default().with(|r| { r.image.width = made_width; r.image.height = made_height; r.aspect = Some(width as f64 / height as f64); }))
    .unwrap()
    .render(&camera())
    .unwrap();
    let max = made.iter().zip(&framed.colour).flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs())).fold(0f32, f32::max);
    assert!(max < 1e-5, "the converged made image differs from the framed one by {max}");
    // A distance out of range is refused with its key.
    for bad in [0.5, 9.0, f64::NAN] {
        let mut s = settings(width, height, Distribution::Coherent, 16, 1.0);
        s.sampler.image_sample_distance = bad;
        let e = s.check().unwrap_err().to_string();
        assert!(e.contains("sampler.image_sample_distance"), "{bad}: {e}");
    }
    assert_validation_clean(ctx);
}

/// The tile order compiled in: `auto` (the default) takes strata with pull_push and age unless
/// holes first is on, the permuted order otherwise; the distributions without runs compile
/// the kernel they always did.
#[test]
fn the_tile_order_is_compiled_in_for_coherent_runs_only() {
    use frameless::frameless::reconstruct::{Filter, Reconstruction};
    assert_eq!(FramelessSettings::default().sampler.tile_order, TileOrder::Auto);
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let (raw, pull_push, age) = (Reconstruction { filter: Filter::Raw, hit: false }, Reconstruction { filter: Filter::PullPush, hit: false }, Reconstruction { filter: Filter::Age { k: 5 }, hit: false });
    let cases = [
        (Distribution::Coherent, TileOrder::Auto, raw, false, 0),
        (Distribution::Coherent, TileOrder::Auto, pull_push, false, 1),
        (Distribution::Coherent, TileOrder::Auto, age, false, 1),
        (Distribution::Coherent, TileOrder::Auto, pull_push, true, 0),
        (Distribution::Coherent, TileOrder::Strata, raw, false, 1),
        (Distribution::Coherent, TileOrder::Permuted, pull_push, false, 0),
        (Distribution::Tiles, TileOrder::Strata, raw, false, 0),
        (Distribution::Random, TileOrder::Auto, pull_push, false, 0),
    ];
    for (distribution, tile_order, reconstruction, holes_first, order) in cases {
        let s = (settings(64, 48, distribution, 16, 0.5)).with(|c| { c.sampler.tile_order = tile_order; c.reconstruction = reconstruction; c.sampler.holes_first = holes_first; c.sampler.reproject = holes_first; });
        assert_eq!(s.tile_order() as u32, order, "{distribution:?}, {tile_order}, {}", reconstruction.name());
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
        let times = renderer.iterate(&camera()).unwrap();
        let sample = times.dispatches.iter().find(|d| d.kernel == "sample").unwrap();
        assert_eq!(sample.spec_constants.iter().find(|c| c.0 == "ORDER").map(|c| c.1), Some(order), "{distribution:?}, {tile_order}, {}: ORDER", reconstruction.name());
    }
    assert_validation_clean(ctx);
}

/// A time budget (`sampler.budget_ms`) is the renderer's own: each iteration's sample count
/// follows from the GPU time of the last, down to one sample under a budget no iteration can
/// hold and up toward 16 a pixel under one every iteration undershoots.
#[test]
fn the_renderer_holds_its_own_time_budget() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let base = settings(48, 40, Distribution::Coherent, 16, 0.25);
    let start = base.samples_per_iteration();
    for (budget_ms, falls) in [(1e-6, true), (1e5, false)] {
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, base.with(|c| c.sampler.budget_ms = budget_ms)).unwrap();
        assert_eq!(renderer.samples(), start, "the ratio's count first");
        let mut counts = Vec::new();
        for _ in 0..12 {
            renderer.iterate(&camera()).unwrap();
            counts.push(renderer.samples());
        }
        if falls {
            assert!(counts.windows(2).all(|w| w[1] <= w[0]) && *counts.last().unwrap() == 1, "budget {budget_ms} ms: {counts:?}");
        } else {
            assert!(counts.windows(2).all(|w| w[1] >= w[0]) && *counts.last().unwrap() > start, "budget {budget_ms} ms: {counts:?}");
            assert!(*counts.last().unwrap() <= 16 * 48 * 40, "at most 16 samples a pixel: {counts:?}");
        }
    }
    assert_validation_clean(ctx);
}

/// The `seed` stage against its reference, exactly: a running loop's deep buffer (depth 1 and
/// 4, f32 and f16 colours, the made image the shown size and half of it) seeded from a framed
/// image, stamped as the last iteration's; then the loop goes on from it: at the seed's
/// camera, with the raw filter, every pixel shows the framed image (no flash back to older
/// samples).
/// A reprojecting renderer is refused.
#[test]
fn the_seed_stage_matches_its_reference_and_the_loop_goes_on_from_it() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let (width, height) = (40, 32);
    let view = Camera::orbit(75.0, 10.0, 1.8, 40.0);
    let framed = FramedRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, RenderSettings::sized(width, height));
    let mut framed = framed.unwrap();
    let image = framed.render(&view).unwrap().colour;
    for (depth, half, distance) in [(1, false, 1.0), (4, false, 1.0), (4, true, 1.0), (1, false, 2.0)] {
        let s = settings(width, height, Distribution::Coherent, 16, 0.25).with(|c| { c.sampler.depth = depth; c.sampler.half_colour = half; c.sampler.image_sample_distance = distance; });
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
        for _ in 0..5 {
            renderer.iterate(&camera()).unwrap();
        }
        let (mut colour, mut meta, mut ring) = (renderer.deep_colour().unwrap(), renderer.deep_meta().unwrap(), renderer.deep_ring().unwrap());
        let made = (renderer.settings().image.width, renderer.settings().image.height);
        let (buffer, shown) = framed.shown_image();
        let times = renderer.seed(&view, buffer, shown).unwrap();
        assert!(times.ms("seed") >= 0.0);
        reference::seed::seed(&mut colour, &mut meta, &mut ring, depth, made, &image, shown, renderer.iteration().wrapping_sub(1), half);
        let label = format!("depth {depth}, half {half}, distance {distance}");
        assert_eq!(renderer.deep_meta().unwrap(), meta, "{label}: meta");
        assert_eq!(renderer.deep_ring().unwrap(), ring, "{label}: ring");
        let gpu_colour = renderer.deep_colour().unwrap();
        assert!(gpu_colour.iter().zip(&colour).all(|(a, b)| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())), "{label}: colours differ from the reference");
        if depth == 1 && distance == 1.0 {
            // The next iteration at the seed's camera, with the raw filter: every pixel shows
            // the framed image, the seed where the iteration did not sample, a ray of the same
            // view (the framed ray's colour) where it did; none its older samples.
            let s = renderer.settings().clone().with(|c| c.reconstruction = frameless::frameless::reconstruct::Reconstruction { filter: frameless::frameless::reconstruct::Filter::Raw, hit: false });
            let mut raw = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
            raw.iterate(&camera()).unwrap();
            raw.seed(&view, buffer, shown).unwrap();
            let next = raw.iteration();
            raw.iterate(&view).unwrap();
            let (after, meta) = (raw.image().unwrap(), raw.deep_meta().unwrap());
            assert!(meta.iter().all(|m| m[0] == next || m[0] == next.wrapping_sub(1)), "every sample is the seed's or the iteration's");
            assert!(meta.iter().any(|m| m[0] == next.wrapping_sub(1)), "the seed's samples are kept where the iteration did not sample");
            for (p, (a, b)) in after.iter().zip(&image).enumerate() {
                assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6), "pixel {p}: {a:?} against the framed {b:?}");
            }
        }
    }
    let warping = settings(width, height, Distribution::Coherent, 16, 0.25).with(|c| c.sampler.reproject = true);
    let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, warping).unwrap();
    let (buffer, shown) = framed.shown_image();
    let error = renderer.seed(&view, buffer, shown).unwrap_err().to_string();
    assert!(error.contains("reproject"), "{error}");
    assert_validation_clean(ctx);
}
