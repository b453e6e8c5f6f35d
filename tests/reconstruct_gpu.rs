//! Reconstruction filters: every filter on seeded synthetic deep buffers against the CPU
//! reference (max |diff| < 1e-4 per channel, a fortieth of an 8-bit step; decisions such as
//! radii and Dayal's box are identical), the `gradients` stage that Dayal's filter reads
//! against its reference (within 1e-6), the age filter on crafted spots, hard cases (all
//! weights underflowing, empty neighbourhoods, the counter's wrap), the filters' switching
//! themselves off on a converged static scene, and their error on a moving scene.

mod common;

use common::{assert_validation_clean, gpu};
use frameless::data::camera::Camera;
use frameless::frameless::deep_buffer::{f16_to_f32, f32_to_f16, DeepBuffer, DeepParts};
use frameless::frameless::{FramelessRenderer, FramelessSettings};
use frameless::gpu::{Buffer, BufferUsage, Context, Recorder};
use frameless::frameless::gradients::{Gradients, PixelGradient};
use frameless::frameless::leaf_map::LeafMap;
use frameless::framed::raycast::RenderSettings;
use frameless::frameless::reconstruct::{AgeWeighting, Filter, FilterFrame, Reconstruct, Reconstruction};
use frameless::reference::pcg_hash;
use frameless::reference::reconstruct::{reconstruct, DeepSamples, LeafInputs};
use frameless::framed::render::FramedRenderer;
use frameless::scene::Motion;
use frameless::data::transfer::TransferFunction;
use frameless::frameless::tree::{Tree, TreeBuffers, TreeLimits};
use frameless::data::volume::{procedural, Volume};

/// A valid deep-buffer sample (`SAMPLE_VALID` of `glsl/shared/interface.glsl`).
const VALID: u32 = frameless::shaders::interface::SAMPLE_VALID;

/// A deep buffer with its tree, as plain data.
struct Synthetic {
    width: u32,
    height: u32,
    depth: u32,
    colour: Vec<[f32; 4]>,
    meta: Vec<[u32; 2]>,
    ring: Vec<u32>,
    gradient: Vec<PixelGradient>,
    /// Colours stored as f16 on the GPU (`colour` then holds the values the halves decode to).
    half: bool,
    tree: Tree,
    leaf_samples: Vec<u32>,
    frame: FilterFrame,
}

impl Synthetic {
    /// Seeded: ages 0..40 (some across the counter's wrap), about 1 in 8 samples missing,
    /// leaf rates from 0 to 2, every leaf state.
    fn random(seed: u32, width: u32, height: u32, depth: u32, iteration: u32, epoch_age: u32) -> Synthetic {
        let mut next = common::seeded(seed);
        let unit = common::unit;
        let pixels = width * height;
        let samples = (pixels * depth) as usize;
        let mut colour = Vec::with_capacity(samples);
        let mut meta = Vec::with_capacity(samples);
        for _ in 0..samples {
            let alpha = unit(next());
            colour.push([unit(next()) * alpha, unit(next()) * alpha, unit(next()) * alpha, alpha]);
            let valid = next() % 8 != 0;
            let age = next() % 40;
            let offset = (next() & 0x7FFF) | ((next() & 0x7FFF) << 15);
            meta.push([iteration.wrapping_sub(age), if valid { VALID | offset } else { offset }]);
        }
        // Gradient records: about 1 in 4 pixels without a previous sample, the others up to
        // 40 iterations back (some across the counter's wrap).
        let gradient = (0..pixels)
            .map(|_| PixelGradient { g: [unit(next()) * 0.2, unit(next()) * 0.2, unit(next()) * 0.2, unit(next())], history: [iteration.wrapping_sub(1 + next() % 40), (next() % 4 != 0) as u32, 0, 0] })
            .collect();
        let ring = (0..pixels).map(|_| next() % depth).collect();
        // An irregular tiling: a balanced one after a few updates by random scores (64 leaves,
        // or a pixel each in a smaller image).
        let leaves = 64.min(pixels);
        let mut tree = Tree::build(width, height, leaves).unwrap();
        let limits = TreeLimits { min_area: 1, max_area: width * height, ops: 8 };
        for _ in 0..6 {
            let keys: Vec<u32> = (0..leaves).map(|_| next() % 16).collect();
            let rotation = next() % leaves;
            frameless::reference::tree::update(&mut tree, &keys, rotation, &limits);
        }
        for state in tree.leaf_state.iter_mut() {
            *state = next() % 3;
        }
        let leaf_samples = tree.leaves.iter().map(|&slot| {
            let b = tree.nodes[slot as usize].bounds;
            let area = (b[2] - b[0]) * (b[3] - b[1]);
            next() % (2 * area + 1)
        });
        let leaf_samples = leaf_samples.collect();
        // pull_push's stale weights from about 1 (age 1) to about 1/6400 (age 40).
        let frame = FilterFrame { iteration, epoch: iteration.wrapping_sub(epoch_age), background: [0.08, 0.08, 0.1], width, height, stale_scale: 0.05 };
        Synthetic { width, height, depth, colour, meta, ring, gradient, half: false, tree, leaf_samples, frame }
    }

    fn samples(&self) -> DeepSamples<'_> {
        DeepSamples { width: self.width, height: self.height, depth: self.depth, colour: &self.colour, meta: &self.meta, ring: &self.ring, gradient: &self.gradient }
    }

    fn reference(&self, reconstruction: &Reconstruction) -> Vec<[f32; 4]> {
        reconstruct(reconstruction, &self.samples(), &LeafInputs::new(&self.tree, &self.leaf_samples), self.frame)
    }

    /// The deep buffer on the GPU.
    fn upload(&self, ctx: &Context) -> DeepBuffer {
        let deep = DeepBuffer::new(ctx, self.width, self.height, self.depth, DeepParts { gradients: true, half: self.half, ..DeepParts::default() }).unwrap();
        common::upload_colours(ctx, &deep.colour, &self.colour, self.half);
        deep.meta.upload(ctx, bytemuck::cast_slice(&self.meta)).unwrap();
        if self.depth > 1 {
            deep.ring.upload(ctx, bytemuck::cast_slice(&self.ring)).unwrap();
        }
        deep.gradient.upload(ctx, bytemuck::cast_slice(&self.gradient)).unwrap();
        deep
    }

    /// The same buffers on the GPU through the `leaf_map`, `reconstruct` (and `hit`) kernels.
    fn gpu(&self, ctx: &Context, reconstruction: Reconstruction) -> Vec<[f32; 4]> {
        let deep = self.upload(ctx);
        let tree = TreeBuffers::new(ctx, &self.tree).unwrap();
        let leaf_samples = Buffer::with_data(ctx, "test.leaf_samples", bytemuck::cast_slice(&self.leaf_samples)).unwrap();
        let pixels = (self.width * self.height) as usize;
        let image = Buffer::new(ctx, "test.image", pixels as u64 * 16, BufferUsage::Storage).unwrap();
        let kernels = Reconstruct::new(ctx, self.width, self.height, self.depth, self.half, reconstruction).unwrap();
        let leaf_map = LeafMap::new(ctx, self.width, self.height).unwrap();
        let mut r = Recorder::new(ctx, "test reconstruct").unwrap();
        r.scope("leaf_map", |r| leaf_map.record(r, &tree));
        r.scope("reconstruct", |r| kernels.record(r, &deep, &tree, &leaf_samples, Some(&leaf_map.map), &image, self.frame));
        r.scope("hit", |r| kernels.record_hit(r, &tree, &leaf_map.map, &image, self.frame));
        r.submit().unwrap();
        bytemuck::pod_collect_to_vec(&image.download(ctx).unwrap()[..pixels * 16])
    }

    /// The `gradients` stage on the GPU for the samples of the frame's iteration.
    fn gpu_gradients(&self, ctx: &Context) -> Vec<PixelGradient> {
        let deep = self.upload(ctx);
        let kernel = Gradients::new(ctx, self.depth, self.half).unwrap();
        let mut r = Recorder::new(ctx, "test gradients").unwrap();
        r.scope("gradients", |r| kernel.record(r, &deep, self.width, self.height, self.frame.iteration));
        r.submit().unwrap();
        bytemuck::pod_collect_to_vec(&deep.gradient.download(ctx).unwrap()[..(self.width * self.height) as usize * 32])
    }
}

fn max_difference(a: &[[f32; 4]], b: &[[f32; 4]]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs())).fold(0.0, |m, d| if d.is_nan() { f32::INFINITY } else { m.max(d) })
}

fn all_filters() -> Vec<Reconstruction> {
    let mut all = Vec::new();
    let mains = [
        Filter::Raw,
        Filter::Gauss { radius: 3, sigma: 1.5 },
        Filter::Gauss { radius: 1, sigma: 0.05 },
        Filter::AdaptiveGauss,
        Filter::Age { k: 8 },
        Filter::Age { k: 5 },
        Filter::Age { k: 1 },
        Filter::PullPush,
    ];
    for filter in mains {
        all.push(Reconstruction { filter, hit: false });
    }
    for weighting in [AgeWeighting::Exp, AgeWeighting::Pow2Age, AgeWeighting::Pow2Depth, AgeWeighting::NewestOne, AgeWeighting::Equal] {
        for tube in [false, true] {
            all.push(Reconstruction { filter: Filter::Dayal { weighting, tube }, hit: false });
        }
    }
    all.push(Reconstruction { filter: Filter::Raw, hit: true });
    all.push(Reconstruction { filter: Filter::Age { k: 5 }, hit: true });
    all.push(Reconstruction { filter: Filter::PullPush, hit: true });
    all
}

#[test]
fn every_filter_matches_the_cpu_reference() {
    let (_guard, ctx) = gpu();
    for (seed, depth, iteration, epoch_age, half) in [(1, 1, 1000, 5, false), (2, 3, 7, 0, false), (3, 8, 3, 20, false), (4, 8, 123_456, 1000, false), (5, 4, 9, 3, true)] {
        // Iteration 3 or 7 with ages up to 40: samples from before the counter's wrap.
        let mut data = Synthetic::random(seed, 61, 37, depth, iteration, epoch_age);
        if half {
            // f16 colours: the reference reads the values the halves hold.
            data.half = true;
            for c in data.colour.iter_mut() {
                *c = c.map(|v| f16_to_f32(f32_to_f16(v)));
            }
        }
        for reconstruction in all_filters() {
            let gpu_image = data.gpu(ctx, reconstruction);
            let reference = data.reference(&reconstruction);
            assert!(gpu_image.iter().flatten().all(|c| c.is_finite()), "{}: non-finite output", reconstruction.name());
            let max = max_difference(&gpu_image, &reference);
            assert!(max < 1e-4, "{:?} at depth {depth}, seed {seed}: max |GPU - reference| = {max}", reconstruction);
            if reconstruction.filter == Filter::Raw && !reconstruction.hit {
                // Raw is a copy: bit-identical.
                assert_eq!(bytemuck::cast_slice::<_, u32>(&gpu_image), bytemuck::cast_slice::<_, u32>(&reference));
            }
        }
    }
    assert_validation_clean(ctx);
}

#[test]
fn the_gradients_stage_matches_the_cpu_reference() {
    let (_guard, ctx) = gpu();
    // Iteration 5 with records up to 40 back: across the counter's wrap.
    for (seed, depth, iteration, half) in [(11, 1, 1000, false), (12, 4, 5, false), (13, 8, 77, true)] {
        let mut data = Synthetic::random(seed, 61, 37, depth, iteration, 3);
        if half {
            data.half = true;
            for c in data.colour.iter_mut() {
                *c = c.map(|v| f16_to_f32(f32_to_f16(v)));
            }
        }
        // About half the pixels sampled in this iteration (their newest layer), so both
        // branches and every kind of neighbour (fresh, older, none) occur.
        let pixels = data.width * data.height;
        for p in 0..pixels {
            let newest = if depth > 1 { data.ring[p as usize] } else { 0 };
            let m = &mut data.meta[(newest * pixels + p) as usize];
            if pcg_hash(p ^ seed) % 2 == 0 {
                m[0] = iteration;
            }
        }
        let mut reference = data.gradient.clone();
        frameless::reference::gradients::gradients(&data.samples(), &mut reference, iteration);
        let gpu = data.gpu_gradients(ctx);
        let mut updated = 0;
        for (p, (a, b)) in gpu.iter().zip(&reference).enumerate() {
            assert_eq!(a.history, b.history, "pixel {p}, seed {seed}: history");
            let max = (0..4).map(|c| (a.g[c] - b.g[c]).abs()).fold(0.0f32, f32::max);
            assert!(a.g.iter().all(|v| v.is_finite()) && max <= 1e-6, "pixel {p}, seed {seed}: GPU {:?}, reference {:?}", a.g, b.g);
            updated += (b.history[0] == iteration && b.history[1] == 1) as u32;
        }
        assert!(updated > pixels / 4, "only {updated} pixels updated");
    }
    assert_validation_clean(ctx);
}

#[test]
fn underflowing_weights_and_empty_neighbourhoods_stay_finite() {
    let (_guard, ctx) = gpu();
    // Every sample 10^6 iterations old (e^(-3.47 a) is 0 in any float), or no sample at all.
    let mut data = Synthetic::random(9, 23, 19, 8, 2_000_000, 0);
    for (i, m) in data.meta.iter_mut().enumerate() {
        m[0] = data.frame.iteration.wrapping_sub(1_000_000 + (i as u32 % 7));
        if i % 3 == 0 {
            m[1] &= !VALID;
        }
    }
    // A block with no sample in reach of the 7x7 filter.
    for y in 0..12 {
        for x in 0..12 {
            for layer in 0..8 {
                data.meta[(layer * 23 * 19 + y * 23 + x) as usize][1] &= !VALID;
            }
        }
    }
    for reconstruction in all_filters() {
        let gpu_image = data.gpu(ctx, reconstruction);
        assert!(gpu_image.iter().flatten().all(|c| c.is_finite()), "{}: NaN or Inf", reconstruction.name());
        let max = max_difference(&gpu_image, &data.reference(&reconstruction));
        assert!(max < 1e-4, "{}: max |GPU - reference| = {max}", reconstruction.name());
        // The empty corner shows the background.
        let corner = gpu_image[0];
        assert_eq!(corner, [0.08, 0.08, 0.1, 0.0], "{}: the unsampled corner", reconstruction.name());
    }
    assert_validation_clean(ctx);
}

#[test]
fn pull_push_fills_the_image_from_the_current_samples_on_every_shape() {
    let (_guard, ctx) = gpu();
    let pull_push = Reconstruction { filter: Filter::PullPush, hit: false };
    // One current sample among stale and missing ones: its colour everywhere (a motion too
    // large to measure: stale samples weigh 0).
    let mut data = Synthetic::random(21, 13, 7, 1, 5000, 0);
    data.frame.stale_scale = frameless::frameless::reconstruct::stale_scale_for(f64::INFINITY, 0.5);
    for (i, (c, m)) in data.colour.iter_mut().zip(data.meta.iter_mut()).enumerate() {
        let current = i == 7 * 13 / 2;
        if current {
            *c = [0.2, 0.4, 0.6, 0.8];
        }
        m[0] = if current { 5000 } else { 4990 };
    }
    let image = data.gpu(ctx, pull_push);
    let max = max_difference(&image, &vec![[0.2, 0.4, 0.6, 0.8]; image.len()]);
    assert!(max < 1e-5, "one current sample: the image differs from its colour by {max}");
    assert!(max_difference(&image, &data.reference(&pull_push)) < 1e-5);
    // A camera that did not move: stale samples weigh as current ones, and where every pixel
    // has one the image is the raw one.
    let mut data = Synthetic::random(29, 19, 11, 1, 300, 4);
    data.frame.stale_scale = frameless::frameless::reconstruct::stale_scale_for(0.0, 0.1);
    for m in data.meta.iter_mut() {
        m[1] |= VALID;
    }
    let raw = data.gpu(ctx, Reconstruction { filter: Filter::Raw, hit: false });
    let max = max_difference(&data.gpu(ctx, pull_push), &raw);
    assert!(max < 1e-5, "no motion: pull_push differs from raw by {max}");
    // Images of one pixel, one row, one column, odd and even sides: the pyramid's shapes.
    for (seed, width, height) in [(22, 1, 1), (23, 1, 9), (24, 9, 1), (25, 2, 2), (26, 17, 3), (27, 64, 33)] {
        for epoch_age in [0, 3] {
            let data = Synthetic::random(seed, width, height, 2, 100, epoch_age);
            let gpu_image = data.gpu(ctx, pull_push);
            assert!(gpu_image.iter().flatten().all(|c| c.is_finite()), "{width}x{height}: NaN or Inf");
            let max = max_difference(&gpu_image, &data.reference(&pull_push));
            assert!(max < 1e-4, "{width}x{height}, epoch {epoch_age} back: max |GPU - reference| = {max}");
        }
    }
    // One pixel of packed halves (8 bytes), which every filter still binds as f32 colour
    // texels of 16 bytes.
    let mut data = Synthetic::random(28, 1, 1, 1, 100, 0);
    data.half = true;
    for c in data.colour.iter_mut() {
        *c = c.map(|v| f16_to_f32(f32_to_f16(v)));
    }
    for reconstruction in all_filters() {
        let max = max_difference(&data.gpu(ctx, reconstruction), &data.reference(&reconstruction));
        assert!(max < 1e-4, "{}: one pixel of halves: max |GPU - reference| = {max}", reconstruction.name());
    }
    assert_validation_clean(ctx);
}

/// A 9x9 depth-1 buffer, every sample current (age 0) and of colour `up_to_date`, except the
/// pixels in `stale` (age 10, colour `stale_colour`).
fn spots(stale: &[(u32, u32)]) -> Synthetic {
    let mut data = Synthetic::random(5, 9, 9, 1, 500, 0);
    for (i, (c, m)) in data.colour.iter_mut().zip(data.meta.iter_mut()).enumerate() {
        let (x, y) = (i as u32 % 9, i as u32 / 9);
        let old = stale.contains(&(x, y));
        *c = if old { [1.0, 0.0, 0.0, 1.0] } else { [0.25 + 0.01 * x as f32, 0.5, 0.75 - 0.01 * y as f32, 1.0] };
        *m = [if old { 490 } else { 500 }, VALID | 0x3FFF | (0x3FFF << 15)];
    }
    data
}

#[test]
fn age_filter_replaces_spots_and_never_touches_an_up_to_date_pixel() {
    let (_guard, ctx) = gpu();
    // A single spot (all 8 neighbours newer) and a cluster of three (5 or 6 newer each).
    let stale = [(2, 2), (6, 5), (6, 6), (7, 6)];
    let data = spots(&stale);
    let raw = data.gpu(ctx, Reconstruction { filter: Filter::Raw, hit: false });
    for (k, replaced) in [(8, vec![(2, 2)]), (5, stale.to_vec())] {
        let image = data.gpu(ctx, Reconstruction { filter: Filter::Age { k }, hit: false });
        for y in 0..9 {
            for x in 0..9 {
                let i = (y * 9 + x) as usize;
                if replaced.contains(&(x, y)) {
                    // Replaced by its newer neighbours: no red left.
                    assert!(image[i][0] < 0.4 && image[i][1] > 0.45, "k = {k}: spot ({x}, {y}) kept {:?}", image[i]);
                } else {
                    assert_eq!(image[i].map(f32::to_bits), raw[i].map(f32::to_bits), "k = {k}: pixel ({x}, {y}) changed");
                }
            }
        }
    }
    assert_validation_clean(ctx);
}

fn camera() -> Camera {
    Camera::orbit(30.0, 20.0, 2.2, 40.0)
}

fn frameless(ctx: &Context, volume: &Volume, reconstruction: Reconstruction, width: u32, height: u32, depth: u32, ratio: f64) -> FramelessRenderer {
    let tf = TransferFunction::preset("bone").unwrap();
    let settings = FramelessSettings::default().with(|c| { (c.image.width, c.image.height) = (width, height); c.sampler.leaves = 64; c.sampler.depth = depth; c.sampler.ratio = ratio; c.reconstruction = reconstruction; });
    FramelessRenderer::new(ctx, volume.clone(), &tf, settings).unwrap()
}

fn framed(ctx: &Context, volume: &Volume, camera: &Camera, width: u32, height: u32) -> Vec<[f32; 4]> {
    let tf = TransferFunction::preset("bone").unwrap();
    let mut renderer = FramedRenderer::new(ctx, volume.clone(), &tf, RenderSettings::sized(width, height)).unwrap();
    renderer.render(camera).unwrap().colour
}

#[test]
fn filters_switch_themselves_off_on_a_converged_static_scene() {
    let (_guard, ctx) = gpu();
    let (width, height) = (64, 48);
    let bucky = procedural("bucky", None).unwrap();
    let reference = framed(ctx, &bucky, &camera(), width, height);
    let switching_off = [
        Reconstruction { filter: Filter::AdaptiveGauss, hit: false },
        Reconstruction { filter: Filter::Dayal { weighting: AgeWeighting::Exp, tube: false }, hit: false },
        Reconstruction { filter: Filter::Age { k: 5 }, hit: false },
        Reconstruction { filter: Filter::PullPush, hit: false },
        Reconstruction { filter: Filter::Raw, hit: true },
    ];
    for reconstruction in switching_off {
        let mut renderer = frameless(ctx, &bucky, reconstruction, width, height, 4, 0.75);
        for _ in 0..60 {
            renderer.iterate(&camera()).unwrap();
        }
        let image = renderer.image().unwrap();
        let max = max_difference(&image, &reference);
        // The hit filter blanks only tiles whose every ray missed the volume's box, where the
        // raw image is the background too; at the fringe a partly covered miss tile may differ.
        let bound = if reconstruction.hit { 2.0 / 255.0 } else { 1e-5 };
        assert!(max < bound, "{}: converged image differs from the framed one by {max}", reconstruction.name());
    }
    // The static Gaussian blurs by design, converged or not.
    let mut gauss = frameless(ctx, &bucky, Reconstruction { filter: Filter::Gauss { radius: 3, sigma: 1.5 }, hit: false }, width, height, 1, 0.75);
    for _ in 0..60 {
        gauss.iterate(&camera()).unwrap();
    }
    let max = max_difference(&gauss.image().unwrap(), &reference);
    assert!(max > 0.02, "the static Gaussian should blur a converged image (max diff {max})");
    assert_validation_clean(ctx);
}

/// Mean squared error over RGB.
fn mse(a: &[[f32; 4]], b: &[[f32; 4]]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (0..3).map(|c| ((p[c] - q[c]) as f64).powi(2)).sum::<f64>()).sum::<f64>() / (3 * a.len()) as f64
}

#[test]
fn the_hit_filter_lowers_the_error_of_a_shifting_scene() {
    let (_guard, ctx) = gpu();
    let (width, height) = (96, 72);
    // The elongated jet, so that both motions move its silhouette; 15% of the pixels sampled
    // per iteration, so that stale pixels remain.
    let jet = procedural("jet", Some(64)).unwrap();
    let motions = [("rotate 5°", Motion::Rotate(5.0, glam::DVec3::Y)), ("shift", Motion::Shift(0.02, 0.01))];
    let filters = [
        Reconstruction { filter: Filter::Raw, hit: false },
        Reconstruction { filter: Filter::Gauss { radius: 1, sigma: 0.75 }, hit: false },
        Reconstruction { filter: Filter::Age { k: 5 }, hit: false },
        Reconstruction { filter: Filter::AdaptiveGauss, hit: false },
        Reconstruction { filter: Filter::Dayal { weighting: AgeWeighting::Exp, tube: false }, hit: false },
        Reconstruction { filter: Filter::Raw, hit: true },
    ];
    let (warm_up, measured) = (20, 20);
    for (label, motion) in motions {
        let references: Vec<Vec<[f32; 4]>> = (warm_up..warm_up + measured).map(|i| framed(ctx, &jet, &motion.camera(&camera(), i), width, height)).collect();
        let mut errors = Vec::new();
        for reconstruction in filters {
            let mut renderer = frameless(ctx, &jet, reconstruction, width, height, 4, 0.15);
            let mut total = 0.0;
            for i in 0..warm_up + measured {
                renderer.iterate(&motion.camera(&camera(), i)).unwrap();
                if i >= warm_up {
                    total += mse(&renderer.image().unwrap(), &references[(i - warm_up) as usize]);
                }
            }
            errors.push(total / measured as f64);
        }
        eprintln!("{label}: mean squared error against the framed image per filter:");
        for (reconstruction, error) in filters.iter().zip(&errors) {
            eprintln!("  {:<16} {error:.3e}", reconstruction.name());
        }
        // Measured, not required, for the blurring filters: with coherent sampling without
        // replacement so few pixels are stale that their blur of fine detail costs more than
        // the staleness they hide (see the README). After a shift the hit filter, with
        // per-view hit states, hides the stale samples the box has left behind. (By 15% while
        // the tree update froze; by 4.6% since it no longer does: raw's own error halved, from
        // 1.30e-3 to 6.1e-4, and raw+hit's with it, from 1.11e-3 to 5.8e-4.)
        assert!(errors.iter().all(|e| e.is_finite()), "{label}: {errors:?}");
        if label == "shift" {
            assert!(errors[5] < 0.97 * errors[0], "{label}: raw+hit ({:.3e}) should beat raw ({:.3e})", errors[5], errors[0]);
        }
    }
    assert_validation_clean(ctx);
}
