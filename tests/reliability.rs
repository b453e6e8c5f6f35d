//! Reliability: the `check` kernel against its CPU reference on intact and broken trees
//! (exactly), the hard cases of the framed ray caster through the whole frameless loop (every
//! filter, depths 1 and 8, f16 colours, every distribution, a camera flying through the
//! volume while it turns) with nothing NaN and the tree intact, and a soak of 10^4 iterations
//! across the wrap of the iteration counter with memory flat.

mod common;

use common::{assert_validation_clean, ball, gpu, look, orbit_cameras, synthetic};
use frameless::data::camera::{Camera, Motion};
use frameless::frameless::check::Check;
use frameless::frameless::{FramelessRenderer, FramelessSettings};
use frameless::gpu::{Context, Recorder};
use frameless::framed::raycast::RenderSettings;
use frameless::frameless::reconstruct::Reconstruction;
use frameless::frameless::check::CheckReport;
use frameless::reference::check::check_tree;
use frameless::framed::render::FramedRenderer;
use frameless::frameless::sample::Distribution;
use frameless::shaders::interface::*;
use frameless::data::transfer::TransferFunction;
use frameless::frameless::tree::{Tree, TreeBuffers, NONE};
use frameless::data::volume::{Volume, VolumeSpec, VoxelData};
use glam::DVec3;

/// The GPU check of `tree` with `scores`.
fn gpu_check(ctx: &Context, tree: &Tree, scores: &[f32], min_area: u32, max_area: u32) -> CheckReport {
    let buffers = TreeBuffers::new(ctx, tree).unwrap();
    buffers.leaf_score.upload(ctx, bytemuck::cast_slice(scores)).unwrap();
    let check = Check::new(ctx, tree.leaves.len() as u32).unwrap();
    let mut r = Recorder::new(ctx, "check test").unwrap();
    check.record(&mut r, &buffers, &buffers.leaf_score, tree.width, tree.height, min_area, max_area);
    r.submit().unwrap();
    check.report(ctx).unwrap()
}

#[test]
fn the_gpu_check_matches_its_reference_on_intact_and_broken_trees() {
    let (_guard, ctx) = gpu();
    let (width, height, leaves) = (37, 29, 24);
    let intact = Tree::build(width, height, leaves).unwrap();
    let scores: Vec<f32> = (0..leaves).map(|i| i as f32 * 0.5).collect();
    let inner = intact.nodes.iter().position(|n| n.child0 != NONE && n.parent != NONE).unwrap();
    let leaf_slot = intact.leaves[5] as usize;
    type Breaker = Box<dyn Fn(&mut Tree, &mut Vec<f32>, &mut (u32, u32))>;
    let cases: Vec<(&str, Option<u32>, Breaker)> = vec![
        ("intact", None, Box::new(|_, _, _| {})),
        ("root moved", Some(CHECK_ROOT), Box::new(|t, _, _| t.root = 1)),
        ("leaf slot past the pool", Some(CHECK_LEAF_SLOT), Box::new(|t, _, _| t.leaves[3] = 2 * t.leaves.len() as u32 + 7)),
        ("leaf names another position", Some(CHECK_LEAF_LINK), Box::new(move |t, _, _| t.nodes[leaf_slot].leaf_pos = 6)),
        ("leaf bounds leave the image", Some(CHECK_BOUNDS), Box::new(move |t, _, _| t.nodes[leaf_slot].bounds[2] = width + 3)),
        ("children do not halve", Some(CHECK_CHILD), Box::new(move |t, _, _| t.nodes[inner].bounds[0] += 1)),
        ("child names another parent", Some(CHECK_CHILD), Box::new(move |t, _, _| {
            let child = t.nodes[inner].child1 as usize;
            t.nodes[child].parent = 0;
        })),
        // Its node is then unlisted too, but the broken link is the lower code.
        ("leaf missing from the array", Some(CHECK_LEAF_LINK), Box::new(move |t, _, _| t.leaves[5] = t.leaves[6])),
        // A leaf grown over its neighbours: its parent no longer halves into it (and the walks
        // leave part of it unreached).
        ("overlap", Some(CHECK_CHILD), Box::new(move |t, _, _| {
            let b = &mut t.nodes[leaf_slot].bounds;
            b[2] = (b[2] + 2).min(width);
            b[0] = b[0].saturating_sub(2);
        })),
        ("area below the limit", Some(CHECK_AREA), Box::new(|_, _, limits| limits.0 = 1000)),
        ("NaN score", Some(CHECK_SCORE), Box::new(|_, s, _| s[7] = f32::NAN)),
        ("infinite score", Some(CHECK_SCORE), Box::new(|_, s, _| s[0] = f32::INFINITY)),
    ];
    for (label, expected, breaker) in cases {
        let (mut tree, mut s, mut limits) = (intact.clone(), scores.clone(), (1, width * height));
        breaker(&mut tree, &mut s, &mut limits);
        let reference = check_tree(&tree, &s, limits.0, limits.1);
        let device = gpu_check(ctx, &tree, &s, limits.0, limits.1);
        assert_eq!(device, reference, "{label}: the GPU check differs from its reference");
        assert_eq!(reference.first.map(|f| f.0), expected, "{label}: {:?}", reference.describe());
        assert_eq!(reference.failures == 0, expected.is_none(), "{label}");
    }
    // A cycle: an inner node's child points back at the root, whose halves it cannot be.
    let mut cyclic = intact.clone();
    let child = cyclic.nodes[0].child0 as usize;
    cyclic.nodes[child].child0 = 0;
    let reference = check_tree(&cyclic, &scores, 1, width * height);
    assert!(reference.failures > 0);
    assert_eq!(gpu_check(ctx, &cyclic, &scores, 1, width * height), reference);
    assert_validation_clean(ctx);
}

#[test]
fn the_check_runs_inside_the_loop_and_stops_nothing_that_is_intact() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let settings = FramelessSettings::default().with(|c| { (c.image.width, c.image.height) = (48, 40); c.sampler.leaves = 64; c.sampler.check_every = 3; });
    assert!(settings.stages().contains(&"check"));
    assert!(!FramelessSettings::default().stages().contains(&"check"), "a scene that asks for no check has no check stage");
    let mut renderer = FramelessRenderer::new(ctx, ball([24, 24, 24]), &tf, settings).unwrap();
    let motion = Motion::Rotate(7.0, DVec3::Y);
    let mut checked = 0;
    for i in 0..30 {
        let times = renderer.iterate(&motion.camera(&Camera::orbit(30.0, 20.0, 2.0, 40.0), i)).unwrap();
        checked += (times.ms("check") > 0.0) as u32;
    }
    assert_eq!((renderer.checks_run(), checked), (10, 10), "one check every third iteration, each timed");
    let random = FramelessSettings::default().with(|c| { c.sampler.distribution = Distribution::Random; c.sampler.check_every = 1; });
    assert!(random.check().is_err(), "random sampling keeps no tree to check");
    assert_validation_clean(ctx);
}

/// One configuration of the loop the hard cases run through.
struct Config {
    distribution: Distribution,
    filter: &'static str,
    depth: u32,
    half: bool,
    temporal: f32,
}

const CONFIGS: [Config; 9] = [
    Config { distribution: Distribution::Coherent, filter: "raw", depth: 1, half: false, temporal: 0.0 },
    Config { distribution: Distribution::Coherent, filter: "gauss", depth: 8, half: true, temporal: 0.0 },
    Config { distribution: Distribution::Tiles, filter: "adaptive_gauss", depth: 8, half: false, temporal: 0.0 },
    Config { distribution: Distribution::Coherent, filter: "age", depth: 8, half: true, temporal: 0.0 },
    Config { distribution: Distribution::Coherent, filter: "dayal", depth: 8, half: false, temporal: 0.0 },
    Config { distribution: Distribution::Coherent, filter: "dayal+hit", depth: 1, half: true, temporal: 0.0 },
    Config { distribution: Distribution::Random, filter: "raw", depth: 8, half: true, temporal: 0.0 },
    Config { distribution: Distribution::Tiles, filter: "raw+hit", depth: 1, half: false, temporal: 1.0 },
    Config { distribution: Distribution::Random, filter: "gauss", depth: 1, half: false, temporal: 0.0 },
];

/// A camera flying through the middle of the volume from front to back while it turns
/// about the vertical: it starts outside, passes the centre and leaves behind it.
fn fly_through(i: u32) -> Camera {
    let angle = (i as f64 * 23.0).to_radians();
    let eye = DVec3::new(0.05, 0.02, 1.5 - 0.3 * i as f64);
    Camera { eye, target: eye + DVec3::new(angle.sin(), 0.0, -angle.cos()), up: DVec3::Y, fov_y_degrees: 40.0 }
}

/// Runs one hard case through the frameless loop: first static at `camera` (coherent, raw, one
/// sample a pixel) until it must equal the framed image, then, for three of the
/// configurations (chosen by `index`), a flight through the volume with the tree checked on
/// the device every iteration; nothing may be NaN or infinite and the tree stays intact.
fn through_the_loop(ctx: &Context, index: usize, label: &str, volume: &Volume, tf: &str, raycast: RenderSettings, camera: Camera) {
    let tf = TransferFunction::from_spec(tf).unwrap();
    let base = FramelessSettings::default().with(|c| { c.image = raycast.image.clone(); c.raycast = raycast.raycast.clone(); c.sampler.seed = raycast.seed; c.sampler.leaves = 16; c.sampler.ratio = 1.0; });
    let framed = FramedRenderer::new(ctx, volume.clone(), &tf, raycast).unwrap().render(&camera).unwrap();
    assert_eq!(framed.nan_pixels(), 0, "{label}: the framed image has NaN pixels");
    let mut renderer = FramelessRenderer::new(ctx, volume.clone(), &tf, base.clone()).unwrap();
    for _ in 0..40 {
        renderer.iterate(&camera).unwrap();
    }
    let health = renderer.health().unwrap();
    assert!(health.is_clean(), "{label}, static: {health:?}");
    let image = renderer.image().unwrap();
    let max = image.iter().zip(&framed.colour).flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs())).fold(0f32, f32::max);
    assert!(max < 1e-5, "{label}: the converged frameless image differs from the framed one by {max}");

    for k in 0..3 {
        let c = &CONFIGS[(3 * index + k) % CONFIGS.len()];
        let mut s = base.with(|n| { n.sampler.distribution = c.distribution; n.sampler.depth = c.depth; n.sampler.half_colour = c.half; n.sampler.temporal = c.temporal; n.sampler.ratio = 0.3; });
        s.reconstruction = Reconstruction::parse(c.filter).unwrap();
        s.sampler.check_every = if s.uses_tree() { 1 } else { 0 };
        let what = format!("{label}, {:?} {} depth {} f16 {}", c.distribution, c.filter, c.depth, c.half);
        let mut renderer = FramelessRenderer::new(ctx, volume.clone(), &tf, s.clone()).unwrap_or_else(|e| panic!("{what}: {e}"));
        for i in 0..11 {
            renderer.iterate(&fly_through(i)).unwrap_or_else(|e| panic!("{what}, iteration {i}: {e}"));
        }
        let health = renderer.health().unwrap();
        assert!(health.is_clean(), "{what}: {health:?}");
        if s.uses_tree() {
            frameless::reference::check::invariants(&renderer.tree().unwrap(), None).unwrap_or_else(|e| panic!("{what}: {e}"));
            assert_eq!(renderer.checks_run(), 11, "{what}");
        }
    }
}

fn small(width: u32, height: u32) -> RenderSettings {
    RenderSettings::sized(width, height)
}

#[test]
fn hard_cameras_through_the_frameless_loop() {
    let (_guard, ctx) = gpu();
    let cameras = [
        ("centre ray along -z", look([0.0, 0.0, 2.0], [0.0, 0.0, 0.0])),
        ("rays in a face plane", look([0.5, 0.0, 2.0], [0.5, 0.0, 0.0])),
        ("centre ray along an edge", look([0.5, 0.5, 2.0], [0.5, 0.5, 0.0])),
        ("centre ray through a corner", look([2.0, 2.0, 2.0], [0.5, 0.5, 0.5])),
        ("inside the volume", look([0.1, 0.05, 0.0], [1.0, 0.3, 0.2])),
        ("on a face, looking in", look([0.5, 0.0, 0.0], [0.0, 0.0, 0.0])),
        ("fov 1", Camera { fov_y_degrees: 1.0, ..Camera::orbit(30.0, 20.0, 2.0, 40.0) }),
        ("fov 179", Camera { fov_y_degrees: 179.0, ..Camera::orbit(30.0, 20.0, 2.0, 40.0) }),
    ];
    for (index, (label, camera)) in cameras.into_iter().enumerate() {
        through_the_loop(ctx, index, label, &ball([24, 24, 24]), "bone", small(33, 33), camera);
    }
    assert_validation_clean(ctx);
}

#[test]
fn hard_volumes_through_the_frameless_loop() {
    let (_guard, ctx) = gpu();
    let orbit = orbit_cameras()[0];
    let mut index = 8;
    for dims in [[1, 1, 1], [1, 16, 16], [16, 1, 1]] {
        let volume = synthetic(dims, [1.0; 3], |x, y, z| (40 + 50 * ((x + y + z) % 4)) as u8);
        through_the_loop(ctx, index, &format!("{dims:?}"), &volume, "grayscale", small(33, 25), orbit);
        index += 1;
    }
    let needle = synthetic([16, 16, 16], [1.0, 1.0, 100.0], |x, y, z| ((x * 7 + y * 13 + z * 29) % 256) as u8);
    through_the_loop(ctx, index, "spacing 100:1", &needle, "grayscale", small(41, 41), orbit);
    through_the_loop(ctx, index + 1, "step 0.01", &ball([8, 8, 8]), "bone", small(21, 21).with(|r| r.raycast.step = 0.01), orbit);
    through_the_loop(ctx, index + 2, "step 100", &ball([16, 16, 16]), "opaque", small(33, 33).with(|r| r.raycast.step = 100.0), orbit);
    through_the_loop(ctx, index + 3, "opaque", &ball([20, 20, 20]), "opaque", small(33, 33), orbit);
    through_the_loop(ctx, index + 4, "transparent", &ball([20, 20, 20]), "transparent", small(33, 33), orbit);
    assert_validation_clean(ctx);
}

#[test]
fn hard_data_through_the_frameless_loop() {
    let (_guard, ctx) = gpu();
    let orbit = orbit_cameras()[1];
    let dims = [12u32, 12, 12];
    let count = (dims[0] * dims[1] * dims[2]) as usize;
    let dir = std::env::temp_dir().join(format!("frameless-reliability-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Floats spanning 1e-30 .. 1e30, and a float file with NaN and infinite voxels, loaded
    // from disk as a user's would be.
    let extreme: Vec<f32> = (0..count).map(|i| 10f64.powf(-30.0 + 60.0 * i as f64 / (count - 1) as f64) as f32).collect();
    let broken: Vec<f32> = (0..count).map(|i| match i % 7 { 0 => f32::NAN, 3 => f32::INFINITY, 5 => f32::NEG_INFINITY, _ => (i % 50) as f32 }).collect();
    for (index, (name, values)) in [("extreme", extreme), ("nan_and_inf", broken)].into_iter().enumerate() {
        let path = dir.join(format!("{name}_12x12x12_float32.raw"));
        std::fs::write(&path, values.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>()).unwrap();
        let volume = VolumeSpec::parse(path.to_str().unwrap(), None).unwrap().load().unwrap();
        assert_eq!(volume.warnings.is_empty(), name == "extreme", "{name}: {:?}", volume.warnings);
        through_the_loop(ctx, 17 + index, name, &volume, "grayscale", small(33, 33), orbit);
    }
    let full: Vec<u16> = (0..count).map(|i| ((i * 65535) / (count - 1)) as u16).collect();
    let volume = Volume::new("u16 full range", dims, [1.0; 3], VoxelData::U16(full.into()), |v| v * 65535.0).unwrap();
    through_the_loop(ctx, 19, "u16 full range", &volume, "grayscale", small(33, 33), orbit);
    std::fs::remove_dir_all(&dir).ok();
    assert_validation_clean(ctx);
}

#[cfg(feature = "apps")]
#[test]
fn a_soak_across_the_counter_wrap_keeps_memory_flat_and_the_tree_intact() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let settings = FramelessSettings::default().with(|c| { (c.image.width, c.image.height) = (32, 32); c.sampler.leaves = 64; c.sampler.check_every = 500; c.sampler.depth = 4; });
    let mut renderer = FramelessRenderer::new(ctx, ball([16, 16, 16]), &tf, settings).unwrap();
    let iterations = 10_000;
    let mut progress = frameless::app::bench::Progress::new(frameless::app::bench::ProgressStyle::Off, "soak", iterations);
    let report = frameless::app::soak::soak(ctx, &mut renderer, &Camera::orbit(30.0, 20.0, 2.0, 40.0), &Motion::Rotate(0.5, DVec3::Y), iterations, &mut progress).unwrap();
    eprintln!("{report:?}");
    assert_eq!(report.iterations, iterations);
    assert!(report.first_iteration > u32::MAX - iterations as u32, "the counter starts near 2^32 and wraps");
    assert_eq!((report.checks, report.checks_failed), (20, 0), "{:?}", report.failure);
    assert!(report.health.is_clean(), "{:?}", report.health);
    assert!(report.passed());
    assert_eq!(report.device_mb_end, report.device_mb_start, "device memory grew");
    assert_validation_clean(ctx);
    // Host memory: flat within 1% plus a page cache's worth of slack (1 MB) at this length,
    // measured in a process of its own without the validation layer, whose own bookkeeping
    // grows (measured 2026-12-18: +2 MB after 10^4 iterations and +3 MB after 3 x 10^4 under
    // the layer, flat without it; probably its tracking of the texel-buffer push descriptors).
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_frameless"))
        .args(["soak", "--iterations", "10000", "--width", "32", "--height", "32", "--leaves", "64", "--depth", "4", "--check-every", "500", "--json"])
        .env_remove("FRAMELESS_VALIDATION")
        .output()
        .expect("run frameless soak");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let own: serde_json::Value = serde_json::from_slice(&output.stdout).expect("one JSON object");
    let (start, end) = (own["rss_mb_start"].as_f64().unwrap(), own["rss_mb_end"].as_f64().unwrap());
    assert!(end <= start * 1.01 + 1.0, "host memory grew from {start:.1} to {end:.1} MB");
}

#[test]
fn the_largest_image_the_device_allows_works_and_one_row_more_is_refused_naming_the_limit() {
    let (_guard, ctx) = gpu();
    let info = ctx.info();
    let tf = TransferFunction::preset("bone").unwrap();
    let at = |width: u32, height: u32, half_colour: bool| FramelessSettings::default().with(|c| { (c.image.width, c.image.height) = (width, height); c.sampler.depth = 8; c.sampler.leaves = 64; c.sampler.ratio = 0.01; c.sampler.half_colour = half_colour; });
    // Depth 8, f32 colours: 128 bytes a pixel in deep_buffer.colour, 64 in the meta words,
    // 16 in the image and 4 in the ring.
    let range = info.max_storage_buffer_range as u64;
    let most = at(1, 1, false).max_pixels(info);
    assert_eq!(most, (range / 128).min(info.device_local_heap_bytes / (128 + 64 + 16 + 4)));
    if at(1, 1, false).max_pixels(info) == range / 128 && range / 64 * (64 + 64 + 16 + 4) <= info.device_local_heap_bytes {
        assert_eq!(at(1, 1, true).max_pixels(info), range / 64, "f16 colours halve the deep buffer's colour");
    }
    let (width, height) = (1024, (most / 1024) as u32);
    // At the edge (where that is small enough to allocate in a test: lavapipe's 128 MiB range
    // gives 1024x1024): accepted, and an iteration runs clean.
    if most * 212 <= 1 << 30 {
        let mut renderer = FramelessRenderer::new(ctx, ball([16, 16, 16]), &tf, at(width, height, false)).unwrap();
        renderer.iterate(&Camera::orbit(30.0, 20.0, 2.0, 40.0)).unwrap();
        assert_eq!(renderer.health().unwrap().nan_pixels, 0);
    }
    let refused = FramelessRenderer::new(ctx, ball([16, 16, 16]), &tf, at(width, height + 1, false)).err().expect("one row more than the device allows");
    let message = refused.to_string();
    assert!(message.contains(&format!("at most {most} pixels")) && message.contains("image.width"), "{message}");
    assert!(message.contains("maxStorageBufferRange") || message.contains("heap"), "{message}");
    assert_validation_clean(ctx);
}
