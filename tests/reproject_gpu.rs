//! The `reproject` stage: seeded synthetic deep buffers warped between views on the GPU
//! against `reference::reproject`, on ordinary and hard camera changes (a camera passing into
//! the volume, a 180-degree turn, a zoom by 10x, distances of 0 and none); then the stage in
//! the loop: dispatched only when asked for and the camera changed, and worth it (the image
//! right after a turn is closer to the framed one than without); and predictive tiling: the
//! tree updated toward the new view before it is sampled, valid, and closer to the new view's
//! tiling after a jump than the thesis' loop.
//!
//! Tolerances: a pixel's winner is exact, except where f32 rounding may decide otherwise
//! (around a candidate within 5e-5 px of a pixel's edge or middle, which decide the pixels
//! it covers, or candidates of one kind and age whose distances differ by less than 1e-5
//! relative: `reference::reproject::ambiguous`), which must be under 5% of the pixels; the
//! landed offset within 2e-4 px (the 15-bit packing is 3e-5), the new distance within 1e-4
//! relative; colours and iterations are copied bit for bit.

mod common;

use common::{assert_validation_clean, gpu};
use frameless::data::camera::Camera;
use frameless::frameless::deep_buffer::{f16_to_f32, f32_to_f16, DeepBuffer, DeepParts};
use frameless::frameless::{FramelessRenderer, FramelessSettings};
use frameless::gpu::{Context, Recorder};
use frameless::framed::raycast::RenderSettings;
use frameless::reference::reproject::{ambiguous, landings, unpack_offset, winners};
use frameless::framed::render::FramedRenderer;
use frameless::frameless::reproject::Reproject;
use frameless::data::transfer::TransferFunction;
use frameless::types::RaycastParams;
use frameless::data::volume::procedural;
use glam::DVec3;

const VALID: u32 = frameless::shaders::interface::SAMPLE_VALID;

/// A deep buffer as plain data, with the distances reprojection warps by.
struct Synthetic {
    width: u32,
    height: u32,
    depth: u32,
    half: bool,
    colour: Vec<[f32; 4]>,
    meta: Vec<[u32; 2]>,
    distance: Vec<f32>,
}

impl Synthetic {
    /// Seeded: about 1 in 10 samples empty, ages 0..300 (across the counter's wrap when
    /// `iteration` is small), distances 0 ..= 4 world units with some exactly 0 and some
    /// none (-1), distinct colours.
    fn random(seed: u32, width: u32, height: u32, depth: u32, half: bool, iteration: u32) -> Synthetic {
        let mut next = common::seeded(seed);
        let unit = common::unit;
        let samples = (width * height * depth) as usize;
        let (mut colour, mut meta, mut distance) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..samples {
            let mut c = [unit(next()), unit(next()), unit(next()), unit(next())];
            // Distinct, so that a landed colour names its source.
            c[0] = i as f32 / samples as f32;
            if half {
                c = c.map(|v| f16_to_f32(f32_to_f16(v)));
            }
            colour.push(c);
            let valid = next() % 10 != 0;
            let age = next() % 300;
            let offset = (next() & 0x7FFF) | ((next() & 0x7FFF) << 15);
            meta.push([iteration.wrapping_sub(age), if valid { VALID | offset } else { 0 }]);
            distance.push(match next() % 16 {
                0 => -1.0,
                1 => 0.0,
                _ => 4.0 * unit(next()),
            });
        }
        Synthetic { width, height, depth, half, colour, meta, distance }
    }

    fn upload(&self, ctx: &Context) -> DeepBuffer {
        let deep = DeepBuffer::new(ctx, self.width, self.height, self.depth, DeepParts { half: self.half, distances: true, ..DeepParts::default() }).unwrap();
        common::upload_colours(ctx, &deep.colour, &self.colour, self.half);
        deep.meta.upload(ctx, bytemuck::cast_slice(&self.meta)).unwrap();
        deep.distance.upload(ctx, bytemuck::cast_slice(&self.distance)).unwrap();
        if self.depth > 1 {
            let ring: Vec<u32> = (0..self.width * self.height).map(|p| p % self.depth).collect();
            deep.ring.upload(ctx, bytemuck::cast_slice(&ring)).unwrap();
        }
        deep
    }
}

/// What the GPU left in the deep buffer after reprojecting.
struct Warped {
    colour: Vec<[f32; 4]>,
    meta: Vec<[u32; 2]>,
    distance: Vec<f32>,
    ring: Vec<u32>,
}

/// `previous[j - 1]`: the view of j iterations ago (`Reproject::set_views`).
fn reproject_on_gpu(ctx: &Context, input: &Synthetic, previous: &[RaycastParams], current: &RaycastParams, iteration: u32) -> Warped {
    let deep = input.upload(ctx);
    let mut stage = Reproject::new(ctx, input.width, input.height, input.depth, input.half, previous.len() as u32).unwrap();
    stage.set_views(previous, current).unwrap();
    let mut r = Recorder::new(ctx, "test reproject").unwrap();
    r.scope("reproject", |r| stage.record(r, &deep, iteration));
    r.submit().unwrap();
    let n = (input.width * input.height * input.depth) as usize;
    let colour_bytes = deep.colour.download(ctx).unwrap();
    let colour = if input.half {
        let halves: Vec<u16> = bytemuck::pod_collect_to_vec(&colour_bytes[..n * 8]);
        halves.chunks_exact(4).map(|h| [0, 1, 2, 3].map(|c| f16_to_f32(h[c]))).collect()
    } else {
        bytemuck::pod_collect_to_vec(&colour_bytes[..n * 16])
    };
    let ring = if input.depth > 1 { bytemuck::pod_collect_to_vec(&deep.ring.download(ctx).unwrap()[..n / input.depth as usize * 4]) } else { vec![0; n] };
    Warped {
        colour,
        meta: bytemuck::pod_collect_to_vec(&deep.meta.download(ctx).unwrap()[..n * 8]),
        distance: bytemuck::pod_collect_to_vec(&deep.distance.download(ctx).unwrap()[..n * 4]),
        ring,
    }
}

fn view(camera: &Camera, width: u32, height: u32) -> RaycastParams {
    let settings = RenderSettings::sized(width, height);
    frameless::framed::raycast::params(&procedural("bucky", Some(16)).unwrap(), camera, &settings, 256).unwrap()
}

/// Compares the GPU's warped buffer with the reference; returns (pixels landed on, holes).
fn compare(label: &str, input: &Synthetic, warped: &Warped, previous: &[RaycastParams], current: &RaycastParams, iteration: u32) -> (usize, usize) {
    let pixels = (input.width * input.height) as usize;
    let landed = landings(previous, current, iteration, &input.meta, &input.distance);
    let won = winners(&landed, input.width, input.height);
    let unsure = ambiguous(&landed, &won, input.width, input.height, 5e-5, 1e-5);
    let unsure_count = unsure.iter().filter(|&&u| u).count();
    assert!(unsure_count * 20 <= pixels, "{label}: {unsure_count} of {pixels} pixels ambiguous");
    let mut filled = 0;
    for p in 0..pixels {
        let (meta, colour, distance) = (warped.meta[p], warped.colour[p], warped.distance[p]);
        assert!(colour.iter().all(|c| c.is_finite()) && distance.is_finite(), "{label}: pixel {p}: non-finite {colour:?} {distance}");
        for layer in 1..input.depth as usize {
            assert_eq!(warped.meta[layer * pixels + p][1] & VALID, 0, "{label}: pixel {p}: layer {layer} is not emptied");
        }
        assert_eq!(warped.ring[p], 0, "{label}: pixel {p}: the ring is not reset");
        filled += (meta[1] & VALID != 0) as usize;
        if unsure[p] {
            continue;
        }
        let Some((source, _)) = won[p] else {
            assert_eq!(meta[1] & VALID, 0, "{label}: pixel {p} should be a hole");
            continue;
        };
        let s = source as usize;
        let l = landed[s].unwrap();
        assert!(meta[1] & VALID != 0, "{label}: pixel {p}: sample {s} should land here");
        assert_eq!(colour, input.colour[s], "{label}: pixel {p}: the colour of sample {s} (bit for bit)");
        assert_eq!(meta[0], input.meta[s][0], "{label}: pixel {p}: sample {s} keeps its iteration");
        let offset = unpack_offset(meta[1]);
        // Clamped onto the pixel where the sample covers it as a splat.
        let (x, y) = ((p % input.width as usize) as f64, (p / input.width as usize) as f64);
        let expected = [(l.position[0] - x).clamp(0.0, 1.0), (l.position[1] - y).clamp(0.0, 1.0)];
        assert!((offset[0] - expected[0]).abs() < 2e-4 && (offset[1] - expected[1]).abs() < 2e-4, "{label}: pixel {p}: offset {offset:?}, expected {expected:?}");
        if l.distance < 0.0 {
            assert_eq!(distance, -1.0, "{label}: pixel {p}: no matter stays none");
        } else {
            assert!((distance as f64 - l.distance).abs() <= 1e-4 * l.distance.max(1e-3), "{label}: pixel {p}: distance {distance}, expected {}", l.distance);
        }
    }
    (filled, pixels - filled)
}

#[test]
fn reprojected_samples_match_the_reference() {
    let (_guard, ctx) = gpu();
    let (width, height) = (40, 30);
    let base = Camera::orbit(30.0, 20.0, 2.2, 40.0);
    let turn = |degrees: f64| Camera { eye: glam::DQuat::from_axis_angle(DVec3::Y, degrees.to_radians()) * base.eye, ..base };
    let zoomed = Camera { eye: base.eye * 0.1, ..base };
    let inside = Camera { eye: DVec3::new(0.05, 0.02, 0.1), ..base };
    let about_face = Camera { target: base.eye * 2.0, ..base };
    // The views the samples were taken in, the one of an iteration ago first (more than one:
    // `reproject_every` above 1, each sample warped from its own).
    let turning = [turn(3.0), turn(2.0), turn(1.0), base];
    let cases: [(&str, &[Camera], Camera, u32, bool); 10] = [
        ("unchanged, depth 1", &[base], base, 1, false),
        ("unchanged, depth 4", &[base], base, 4, false),
        ("a turn of 3 degrees", &[base], turn(3.0), 1, false),
        ("a turn of 3 degrees, depth 8, f16", &[base], turn(3.0), 8, true),
        ("a shift", &[base], Camera { eye: base.eye + DVec3::new(0.2, -0.1, 0.0), target: DVec3::new(0.2, -0.1, 0.0), ..base }, 2, false),
        ("a zoom by 10x into the volume", &[base], zoomed, 1, false),
        ("from inside the volume out", &[inside], base, 4, true),
        ("a 180-degree turn in place", &[base], about_face, 1, false),
        ("four views turning 1 degree an iteration, depth 2", &turning, turn(4.0), 2, false),
        ("four views, each sample from its own, f16", &turning, turn(4.0), 1, true),
    ];
    for (case, (label, from, to, depth, half)) in cases.iter().enumerate() {
        // An iteration counter just past its wrap: some samples are from before it.
        let iteration = 120;
        let mut input = Synthetic::random(case as u32 * 7 + 1, width, height, *depth, *half, iteration);
        if from.len() > 1 {
            // Ages 0 ..= 5: samples of each view and older.
            for m in &mut input.meta {
                m[0] = iteration.wrapping_sub(iteration.wrapping_sub(m[0]) % 6);
            }
        }
        let previous: Vec<RaycastParams> = from.iter().map(|c| view(c, width, height)).collect();
        let current = view(to, width, height);
        if previous.len() > 1 {
            // The views matter: warped from the oldest alone, many samples land elsewhere.
            let own = landings(&previous, &current, iteration, &input.meta, &input.distance);
            let oldest = landings(&previous[previous.len() - 1..], &current, iteration, &input.meta, &input.distance);
            let moved = own.iter().zip(&oldest).filter(|(a, b)| a.map(|l| l.pixel(width, height)) != b.map(|l| l.pixel(width, height))).count();
            assert!(moved * 10 > own.len(), "{label}: only {moved} of {} samples land elsewhere from the oldest view", own.len());
        }
        let warped = reproject_on_gpu(ctx, &input, &previous, &current, iteration);
        let (filled, holes) = compare(label, &input, &warped, &previous, &current, iteration);
        match *label {
            // Nothing lands in front of an eye that turned its back.
            "a 180-degree turn in place" => assert_eq!(filled, 0, "{label}"),
            // Every valid sample lands on its own pixel and splats onto 3 beside it: a hole
            // only where neither it nor its neighbours hold one (a sample at distance 0, at
            // the eye itself, projects nowhere).
            l if l.starts_with("unchanged") => {
                let pixels = (width * height) as usize;
                let empty = (0..pixels).filter(|p| (0..*depth as usize).all(|l| input.meta[l * pixels + p][1] & VALID == 0 || input.distance[l * pixels + p] == 0.0)).count();
                assert!(holes <= empty && (empty == 0 || holes < empty), "{label}: {holes} holes, {empty} pixels without a sample");
            }
            _ => assert!(filled > 0, "{label}: nothing landed"),
        }
    }
    assert_validation_clean(ctx);
}

#[test]
fn with_reproject_every_the_stage_waits_while_the_camera_keeps_moving() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let at = |degrees: f64| Camera::orbit(30.0 + degrees, 20.0, 1.6, 40.0);
    // Still, turning for six iterations, still again, then a single jump.
    let path = [at(0.0), at(0.0), at(1.0), at(2.0), at(3.0), at(4.0), at(5.0), at(6.0), at(6.0), at(6.0), at(20.0), at(20.0)];
    // Warped when the turn starts, every third iteration while it goes on, when it stops,
    // and at the jump; with reproject_every 1 on every change.
    let expected: [(u32, &[usize]); 2] = [(3, &[2, 5, 8, 10]), (1, &[2, 3, 4, 5, 6, 7, 10])];
    for (every, warped_at) in expected {
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, (settings(true)).with(|c| c.sampler.reproject_every = every)).unwrap();
        let mut warped = Vec::new();
        for (step, camera) in path.iter().enumerate() {
            let times = renderer.iterate(camera).unwrap();
            if times.dispatches.first().is_some_and(|d| d.kernel == "reproject.claim") {
                warped.push(step);
            }
        }
        assert_eq!(warped, warped_at, "reproject_every {every}");
        assert!(renderer.health().unwrap().is_clean());
    }
    let bad = (settings(true)).with(|c| c.sampler.reproject_every = 9);
    assert!(bad.check().is_err(), "at most 8 views");
    let idle = (settings(false)).with(|c| c.sampler.reproject_every = 2);
    assert!(idle.check().is_err_and(|e| e.to_string().contains("sampler.reproject_every")), "refused without reprojection or prediction");
    assert_validation_clean(ctx);
}

fn settings(reproject: bool) -> FramelessSettings {
    FramelessSettings::default().with(|c| { (c.image.width, c.image.height) = (48, 40); c.sampler.leaves = 32; c.sampler.ratio = 0.1; c.sampler.reproject = reproject; })
}

#[test]
fn the_stage_runs_only_when_asked_for_and_the_camera_changed() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let a = Camera::orbit(30.0, 20.0, 1.6, 40.0);
    let b = Camera::orbit(33.0, 20.0, 1.6, 40.0);
    for reproject in [false, true] {
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, settings(reproject)).unwrap();
        for (step, camera) in [a, a, b, b].iter().enumerate() {
            let times = renderer.iterate(camera).unwrap();
            let names: Vec<&str> = times.dispatches.iter().map(|d| d.kernel.as_str()).collect();
            let expected = reproject && step == 2;
            assert_eq!(names.starts_with(&["reproject.claim", "reproject.gather", "sample"]), expected, "reproject {reproject}, step {step}: {names:?}");
            assert!(expected || names[0] == "sample", "reproject {reproject}, step {step}: {names:?}");
            let sample = times.dispatches.iter().find(|d| d.kernel == "sample").unwrap();
            assert_eq!(sample.spec_constants.iter().find(|c| c.0 == "DISTANCES").map(|c| c.1), Some(reproject as u32), "DISTANCES");
        }
        assert!(renderer.health().unwrap().is_clean());
        assert!(renderer.settings().stages().contains(&"reproject") == reproject);
    }
    assert_validation_clean(ctx);
}

#[test]
fn sample_distances_match_the_reference_ray() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let camera = Camera::orbit(30.0, 20.0, 1.6, 40.0);
    let mut s = settings(true);
    s.sampler.ratio = 1.0;
    let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
    renderer.iterate(&camera).unwrap();
    let (meta, distance) = (renderer.deep_meta().unwrap(), renderer.deep_distance().unwrap());
    let params = renderer.inputs().params(&camera).unwrap();
    let (mut with_matter, mut without) = (0, 0);
    for (p, m) in meta.iter().enumerate() {
        if m[1] & VALID == 0 {
            continue;
        }
        let o = unpack_offset(m[1]);
        let position = [(p % 48) as f64 + o[0], (p / 48) as f64 + o[1]];
        let r = frameless::reference::raycast::ray(&params, &renderer.inputs().volume, renderer.inputs().table(), renderer.inputs().steps(), false, position);
        if r.distance < 0.0 {
            // The f32 march may meet a trace of matter the f64 one does not, or the reverse,
            // only where the opacity is tiny; then its distance lies on the ray in the box.
            without += 1;
            assert!(distance[p] < 0.0 || r.colour[3] < 1e-3, "pixel {p}: GPU distance {} where the reference meets nothing", distance[p]);
        } else {
            with_matter += 1;
            if r.colour[3] > 1e-3 {
                assert!((distance[p] as f64 - r.distance).abs() < 1e-3 * r.distance.max(1.0), "pixel {p}: distance {} vs reference {}", distance[p], r.distance);
            }
        }
    }
    assert!(with_matter > 100 && without > 100, "{with_matter} rays with matter, {without} without");
    assert_validation_clean(ctx);
}

/// Mean absolute difference from the framed image over RGB.
fn error(image: &[[f32; 4]], framed: &[[f32; 4]]) -> f64 {
    image.iter().zip(framed).map(|(a, b)| (0..3).map(|c| (a[c] - b[c]).abs() as f64).sum::<f64>()).sum::<f64>() / (3 * image.len()) as f64
}

#[test]
fn after_a_turn_reprojection_is_closer_to_the_framed_image() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let a = Camera::orbit(30.0, 20.0, 1.4, 40.0);
    let b = Camera::orbit(36.0, 20.0, 1.4, 40.0);
    let framed = FramedRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, settings(false).render()).unwrap().render(&b).unwrap();
    let mut errors = Vec::new();
    for reproject in [false, true] {
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, settings(reproject)).unwrap();
        // Converged on the first view (ratio 0.1: 40 iterations cover every pixel about 4 times).
        for _ in 0..40 {
            renderer.iterate(&a).unwrap();
        }
        let mut after = Vec::new();
        for _ in 0..3 {
            renderer.iterate(&b).unwrap();
            after.push(error(&renderer.image().unwrap(), &framed.colour));
        }
        assert!(renderer.health().unwrap().is_clean());
        errors.push(after);
    }
    let (thesis, reprojected) = (&errors[0], &errors[1]);
    eprintln!("mean |error| in the 3 iterations after the turn: without {thesis:?}, with reprojection {reprojected:?}");
    for i in 0..3 {
        assert!(reprojected[i] < 0.85 * thesis[i], "iteration {i} after the turn: error {} with reprojection against {} without", reprojected[i], thesis[i]);
    }
    assert_validation_clean(ctx);
}

#[test]
fn prediction_updates_the_tree_before_sampling_only_when_the_camera_changed() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let a = Camera::orbit(30.0, 20.0, 1.6, 40.0);
    let b = Camera::orbit(33.0, 20.0, 1.6, 40.0);
    let tree_update = ["assess", "sort_rank", "condition", "split_merge"];
    for reproject in [false, true] {
        let s = (settings(reproject)).with(|c| c.sampler.predict = true);
        let limits = s.tree_limits();
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
        for (step, camera) in [a, a, b, b].iter().enumerate() {
            let times = renderer.iterate(camera).unwrap();
            let names: Vec<&str> = times.dispatches.iter().map(|d| d.kernel.as_str()).collect();
            let mut expected = vec![];
            if step == 2 {
                expected.extend(["reproject.claim", "reproject.gather", "reconstruct.raw"]);
                expected.extend(tree_update);
            }
            expected.extend(["sample", "reconstruct.raw"]);
            expected.extend(tree_update);
            assert_eq!(names, expected, "reproject {reproject}, step {step}");
            assert!(times.ms("predict") > 0.0 || step != 2, "the predict stage is timed");
            frameless::reference::check::invariants(&renderer.tree().unwrap(), Some((1, limits.max_area))).unwrap_or_else(|e| panic!("reproject {reproject}, step {step}: {e}"));
        }
        assert!(renderer.health().unwrap().is_clean());
        assert!(renderer.settings().stages().starts_with(&["reproject", "predict", "sample"]));
    }
    assert!((settings(false)).with(|c| { c.sampler.predict = true; c.sampler.distribution = frameless::frameless::sample::Distribution::Random; }).check().is_err(), "random sampling keeps no tree to predict");
    assert_validation_clean(ctx);
}

#[test]
fn after_a_jump_the_predicted_tiling_is_closer_to_the_new_view() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let a = Camera::orbit(30.0, 20.0, 1.4, 40.0);
    // A jump: the volume moves by a fifth of its size in the image plane.
    let basis = a.basis();
    let shift = basis.right * 0.2 + basis.up * 0.1;
    let b = Camera { eye: a.eye + shift, target: a.target + shift, ..a };
    let framed = FramedRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, settings(false).render()).unwrap().render(&b).unwrap();
    let mut errors = Vec::new();
    for predict in [false, true] {
        // Small tiles allowed, so that the tree has somewhere to go.
        let mut s = (settings(false)).with(|c| { c.sampler.predict = predict; c.sampler.leaves = 256; });
        s.limits = Some(frameless::frameless::tree::TreeLimits { min_area: 2, ops: 32, ..s.tree_limits() });
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
        for _ in 0..60 {
            renderer.iterate(&a).unwrap();
        }
        let times = renderer.iterate(&b).unwrap();
        // A jump of several tiles' sides: prediction updates the tree several times over.
        let updates = times.dispatches.iter().filter(|d| d.kernel == "condition").count();
        assert!(if predict { updates > 2 } else { updates == 1 }, "predict {predict}: {updates} tree updates in the jump's iteration");
        errors.push(renderer.tree().unwrap().tiling_error(&framed.colour));
    }
    eprintln!("tiling error in the new view after the jump's iteration: thesis {:.4e}, predicted {:.4e}", errors[0], errors[1]);
    // Measured 7.8% lower with one update of 32 pairs, 38% lower with as many as the jump calls
    // for (256 leaves, 32 pairs an update in the loop).
    assert!(errors[1] < 0.7 * errors[0], "prediction left the tiling about as far from the new view: {} against {}", errors[1], errors[0]);
    assert_validation_clean(ctx);
}

/// Holes first: in a still scene (the pixels not yet sampled are holes, as those a warp
/// leaves), the sampler's choices against `reference::sample` given the same holes, exactly,
/// for equal shares and allocation by score, depth 1 and 2, in either order of a tile's places
/// (the permuted order's alternatives, the strata order's stratum); fewer land on a pixel that has a
/// sample than the uniform choice's would (at most half with equal shares); after a turn,
/// fewer than half the holes are left.
#[test]
fn holes_first_sends_samples_to_the_pixels_with_no_sample() {
    use frameless::data::settings::Allocation;
    use std::collections::HashSet;
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let a = Camera::orbit(30.0, 20.0, 1.6, 40.0);
    use frameless::data::settings::TileOrder;
    let strata = TileOrder::Strata;
    for (depth, allocation, tile_order) in [(1, Allocation::Equal, TileOrder::Permuted), (2, Allocation::Equal, TileOrder::Permuted), (1, Allocation::Score, TileOrder::Permuted), (1, Allocation::Equal, strata), (2, Allocation::Score, strata)] {
        let s = (settings(true)).with(|c| { c.sampler.depth = depth; c.sampler.allocation = allocation; c.sampler.tile_order = tile_order; c.sampler.ratio = 0.25; c.sampler.seed = 3; c.sampler.holes_first = true; });
        assert!(s.wants_holes_first());
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s.clone()).unwrap();
        let pixels = (48 * 40) as usize;
        for step in 0..4u32 {
            let (meta, ring, tree) = (renderer.deep_meta().unwrap(), renderer.deep_ring().unwrap(), renderer.tree().unwrap());
            let holes: Vec<bool> = (0..pixels).map(|p| meta[ring[p] as usize * pixels + p][1] & VALID == 0).collect();
            let times = renderer.iterate(&a).unwrap();
            let sample = times.dispatches.iter().find(|d| d.kernel == "sample").unwrap();
            assert_eq!(sample.spec_constants.iter().find(|c| c.0 == "HOLES_FIRST").map(|c| c.1), Some(1), "HOLES_FIRST");
            let starts = renderer.run_starts().unwrap();
            let (samples, lanes) = (s.samples_per_iteration(), renderer.subgroup_layout().delivered());
            let choose = |hole: Option<&dyn Fn(u32) -> bool>| -> HashSet<u32> {
                (0..samples).map(|i| frameless::reference::sample::choose_in_workgroups(s.sampler.workgroup, i, samples, step, s.sampler.seed, s.sampler.distribution, s.tile_order(), &tree, lanes, 0.0, s.sampler.jitter_pattern, starts.as_deref(), hole).pixel).collect()
            };
            let is_hole = |p: u32| holes[p as usize];
            let expected = choose(Some(&is_hole));
            let meta = renderer.deep_meta().unwrap();
            let sampled: HashSet<u32> = (0..meta.len()).filter(|&i| meta[i][0] == step && meta[i][1] & VALID != 0).map(|i| (i % pixels) as u32).collect();
            assert!(sampled == expected, "depth {depth}, {allocation:?}, {tile_order}, iteration {step}: {} pixels sampled, {} expected, {} in common", sampled.len(), expected.len(), sampled.intersection(&expected).count());
            let filled = |set: &HashSet<u32>| set.iter().filter(|&&p| holes[p as usize]).count();
            let uniform = choose(None);
            // Samples that found no hole: at most half as many as the uniform choice's with
            // equal shares, fewer by score (a leaf given as many samples as pixels has no
            // place to spare).
            let (missed, missed_uniform) = (expected.len() - filled(&expected), uniform.len() - filled(&uniform));
            eprintln!("depth {depth}, {allocation:?}, {tile_order}, iteration {step}: {missed} samples on pixels with a sample, {missed_uniform} by the uniform choice");
            if step > 0 {
                let bound = if allocation == Allocation::Equal { missed_uniform / 2 } else { missed_uniform - 1 };
                assert!(missed <= bound, "depth {depth}, {allocation:?}, {tile_order}, iteration {step}: {missed} samples on pixels with a sample, {missed_uniform} by the uniform choice");
            }
        }
        assert!(renderer.health().unwrap().is_clean());
    }
    // After a turn (converged on the first view), the holes the warp left.
    let b = Camera::orbit(40.0, 20.0, 1.6, 40.0);
    let mut left = Vec::new();
    for holes_first in [false, true] {
        let s = (settings(true)).with(|c| { c.sampler.ratio = 0.25; c.sampler.holes_first = holes_first; });
        let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, s).unwrap();
        for _ in 0..20 {
            renderer.iterate(&a).unwrap();
        }
        renderer.iterate(&b).unwrap();
        left.push(renderer.deep_meta().unwrap().iter().filter(|m| m[1] & VALID == 0).count());
    }
    eprintln!("holes left after the turn: uniform {}, holes first {}", left[0], left[1]);
    assert!(left[1] + left[0] / 10 < left[0], "holes left after the turn: uniform {}, holes first {}", left[0], left[1]);
    assert_validation_clean(ctx);
}
