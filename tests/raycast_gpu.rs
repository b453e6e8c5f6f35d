//! The `raycast` kernel against the f64 CPU reference, under validation: ordinary cameras,
//! real volumes, every variant, and the hard cases that must stay numerically stable.

mod common;

use common::{assert_validation_clean, ball, gpu, image_difference, look, orbit_cameras, synthetic, MAX_BOUND, MEAN_BOUND};
use frameless::data::camera::Camera;
use frameless::data::settings::VolumeMemory;
use frameless::framed::raycast::RenderSettings;
use frameless::data::settings::RaycastSettings;
use frameless::reference;
use frameless::framed::render::FramedRenderer;
use frameless::data::transfer::TransferFunction;
use frameless::data::volume::{procedural, Volume, VolumeSpec, VoxelData};

struct Case<'a> {
    label: &'a str,
    volume: Volume,
    tf: &'a str,
    settings: RenderSettings,
    variant: RaycastSettings,
    cameras: Vec<Camera>,
}

fn small(width: u32, height: u32) -> RenderSettings {
    RenderSettings::sized(width, height)
}

/// Renders every camera on the GPU and on the CPU and checks the bound, NaN-freedom,
/// the hit flags and validation, with the volume in an image, in a storage buffer and (8- and
/// 16-bit volumes) as packed neighbours, plain and in bricks (all agreeing within 1e-5, the
/// three buffers bit for bit), or in an image only with the hardware filter.
fn check(case: Case<'_>) {
    let (_guard, ctx) = gpu();
    let packable = !matches!(case.volume.data, VoxelData::F32(_));
    let memories: &[VolumeMemory] = match (case.variant.hardware_filter, packable) {
        (true, _) => &[VolumeMemory::Image],
        (false, true) => &[VolumeMemory::Image, VolumeMemory::Buffer, VolumeMemory::Neighbours, VolumeMemory::Bricks],
        (false, false) => &[VolumeMemory::Image, VolumeMemory::Buffer],
    };
    let mut images: Vec<Vec<Vec<[f32; 4]>>> = Vec::new();
    for &volume_memory in memories {
        let variant = case.variant.with(|r| r.volume_memory = volume_memory);
        images.push(check_one(ctx, &Case { volume: case.volume.clone(), variant, cameras: case.cameras.clone(), settings: case.settings.clone(), ..case }));
    }
    for (memory, other) in memories.iter().zip(&images).skip(1) {
        for (i, (a, b)) in images[0].iter().zip(other).enumerate() {
            let d = a.iter().flatten().zip(b.iter().flatten()).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
            assert!(d < 1e-5, "{} camera {i}: the volume as an image and as {memory} differ by {d}", case.label);
        }
    }
    // Packed neighbours, plain or in bricks, are the plain buffer's values in the plain
    // buffer's order: bit-identical.
    if memories.len() == 4 {
        let bits = |images: &Vec<Vec<[f32; 4]>>| images.iter().flatten().flatten().map(|v| v.to_bits()).collect::<Vec<u32>>();
        assert!(bits(&images[1]) == bits(&images[2]), "{}: packed neighbours differ from the plain buffer", case.label);
        assert!(bits(&images[1]) == bits(&images[3]), "{}: bricks differ from the plain buffer", case.label);
    }
    assert_validation_clean(ctx);
}

/// One renderer of the case: the frames, checked against the reference.
fn check_one(ctx: &frameless::gpu::Context, case: &Case<'_>) -> Vec<Vec<[f32; 4]>> {
    let tf = TransferFunction::from_spec(case.tf).expect("preset");
    let shading = case.variant.shading;
    let mut renderer = FramedRenderer::new(ctx, case.volume.clone(), &tf, case.settings.clone().with(|s| s.raycast = case.variant.clone())).expect("renderer");
    let mut frames = Vec::new();
    for (i, camera) in case.cameras.iter().enumerate() {
        let frame = renderer.render(camera).expect("render");
        assert_eq!(frame.nan_pixels(), 0, "{} camera {i}: NaN or Inf pixels", case.label);
        let params = renderer.params(camera).expect("params");
        let expected = reference::raycast(&params, renderer.volume(), renderer.table(), renderer.steps(), shading);
        let colours: Vec<[f64; 4]> = expected.iter().map(|p| p.colour).collect();
        let (mean, max) = image_difference(&frame.colour, &colours);
        eprintln!("{} camera {i}: mean |diff| {mean:.2e}, max {max:.2e}", case.label);
        assert!(
            mean < MEAN_BOUND && max < MAX_BOUND,
            "{} camera {i}: mean |diff| {mean:.5} (bound {MEAN_BOUND:.5}), max {max:.5} (bound {MAX_BOUND:.5})",
            case.label
        );
        let hits_gpu: Vec<bool> = frame.ray_info.iter().map(|r| r & 0x8000_0000 != 0).collect();
        let hits_ref: Vec<bool> = expected.iter().map(|p| p.hit).collect();
        let disagree = hits_gpu.iter().zip(&hits_ref).filter(|(a, b)| a != b).count();
        // Rays that graze the box within f32 rounding may legitimately differ.
        assert!(disagree * 200 <= hits_gpu.len().max(200), "{} camera {i}: {disagree} hit flags differ", case.label);
        assert!(frame.times.ms("raycast") > 0.0, "no timestamp for raycast");
        frames.push(frame.colour);
    }
    frames
}

#[test]
fn procedural_volumes_match_reference() {
    for (spec, tf) in [("bucky", "bone"), ("chameleon@40", "bone"), ("jet@48", "fire")] {
        let volume = VolumeSpec::parse(spec, None).unwrap().load().unwrap();
        check(Case { label: spec, volume, tf, settings: small(80, 64), variant: RaycastSettings::default(), cameras: orbit_cameras() });
    }
}

/// Volumes of many bricks, none of whose sides is a multiple of the brick edge (partial
/// bricks at every far face), 8- and 16-bit: the bricked image is the unbricked one bit for
/// bit (in `check`), from outside and from inside the volume.
#[test]
fn bricked_volumes_of_many_bricks_match() {
    let cameras = orbit_cameras().into_iter().chain([look([0.1, 0.05, 0.0], [1.0, 0.3, 0.2]), look([0.0, 0.0, 2.0], [0.0, 0.0, 0.0])]).collect::<Vec<_>>();
    let bytes = synthetic([70, 33, 65], [1.0; 3], |x, y, z| ((x * 7 + y * 13 + z * 29) % 256) as u8);
    check(Case { label: "70x33x65 u8", volume: bytes, tf: "grayscale", settings: small(48, 40), variant: RaycastSettings::default(), cameras: cameras.clone() });
    let mut words = procedural("chameleon", Some(80)).unwrap();
    assert!(matches!(words.data, VoxelData::U16(_)) && words.dims.iter().all(|d| d % 32 != 0), "{:?}", words.dims);
    words.name = "chameleon@80".into();
    check(Case { label: "chameleon@80 u16", volume: words, tf: "bone", settings: small(48, 40), variant: RaycastSettings::default(), cameras });
}

#[test]
fn real_nifti_volume_matches_reference() {
    let volume = VolumeSpec::parse(common::data_file("anatomical.nii").to_str().unwrap(), None).unwrap().load().unwrap();
    check(Case { label: "anatomical.nii", volume, tf: "mri", settings: small(64, 64), variant: RaycastSettings::default(), cameras: orbit_cameras() });
}

#[test]
fn shading_jitter_and_no_skipping_match_reference() {
    let volume = procedural("bucky", None).unwrap();
    let settings = small(64, 48).with(|r| { r.raycast.jitter = 0.5; r.seed = 7; });
    check(Case { label: "shaded", volume: volume.clone(), tf: "bone", settings, variant: RaycastSettings::default().with(|r| { r.shading = true; r.empty_space_skipping = true; r.hardware_filter = false; }), cameras: orbit_cameras() });
    check(Case { label: "unskipped", volume, tf: "bone", settings: small(64, 48), variant: RaycastSettings::default().with(|r| { r.shading = false; r.empty_space_skipping = false; r.hardware_filter = false; }), cameras: orbit_cameras() });
}

#[test]
fn empty_space_skipping_is_exact() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let camera = Camera::orbit(40.0, 25.0, 2.0, 40.0);
    let render = |skipping: bool| {
        let volume = procedural("chameleon", Some(48)).unwrap();
        let mut renderer = FramedRenderer::new(ctx, volume, &tf, small(96, 96).with(|s| s.raycast.empty_space_skipping = skipping)).unwrap();
        renderer.render(&camera).unwrap()
    };
    let (skipped, full) = (render(true), render(false));
    let max = skipped.colour.iter().zip(&full.colour).flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs())).fold(0f32, f32::max);
    assert!(max < 1e-5, "skipping changed the image by {max}");
    assert!(skipped.samples() < full.samples(), "skipping took {} samples, not fewer than {}", skipped.samples(), full.samples());
    assert_validation_clean(ctx);
}

#[test]
fn axis_parallel_grazing_and_inside_cameras_are_stable() {
    let cameras = vec![
        look([0.0, 0.0, 2.0], [0.0, 0.0, 0.0]),  // centre ray along -z: x and y exactly 0
        look([0.5, 0.0, 2.0], [0.5, 0.0, 0.0]),  // rays in the plane x = face
        look([0.5, 0.5, 2.0], [0.5, 0.5, 0.0]),  // centre ray along an edge
        look([2.0, 2.0, 2.0], [0.5, 0.5, 0.5]),  // centre ray through a corner
        look([0.1, 0.05, 0.0], [1.0, 0.3, 0.2]), // inside the volume
        look([0.5, 0.0, 0.0], [0.0, 0.0, 0.0]),  // on a face, looking in
        look([0.0, 0.0, 0.5], [0.0, 0.0, 3.0]),  // on a face, looking out
    ];
    check(Case { label: "hard cameras", volume: ball([24, 24, 24]), tf: "bone", settings: small(33, 33), variant: RaycastSettings::default(), cameras: cameras.clone() });
    check(Case { label: "hard cameras shaded", volume: ball([24, 24, 24]), tf: "bone", settings: small(33, 33), variant: RaycastSettings::default().with(|r| { r.shading = true; r.empty_space_skipping = true; r.hardware_filter = false; }), cameras });
}

#[test]
fn degenerate_volume_shapes_are_stable() {
    let cameras = orbit_cameras().into_iter().chain([look([0.0, 0.0, 2.0], [0.0, 0.0, 0.0]), look([2.0, 0.0, 0.0], [0.0, 0.0, 0.0])]).collect::<Vec<_>>();
    for dims in [[1, 1, 1], [1, 16, 16], [16, 1, 1], [2, 1, 1]] {
        let volume = synthetic(dims, [1.0; 3], |x, y, z| (40 + 50 * ((x + y + z) % 4)) as u8);
        check(Case { label: &format!("{dims:?}"), volume, tf: "grayscale", settings: small(33, 25), variant: RaycastSettings::default(), cameras: cameras.clone() });
    }
}

#[test]
fn extreme_spacing_and_steps_are_stable() {
    let needle = synthetic([16, 16, 16], [1.0, 1.0, 100.0], |x, y, z| ((x * 7 + y * 13 + z * 29) % 256) as u8);
    check(Case { label: "spacing 100:1", volume: needle, tf: "grayscale", settings: small(41, 41), variant: RaycastSettings::default(), cameras: orbit_cameras() });
    let fine = small(21, 21).with(|r| r.raycast.step = 0.01);
    check(Case { label: "step 0.01", volume: ball([8, 8, 8]), tf: "bone", settings: fine, variant: RaycastSettings::default(), cameras: vec![Camera::orbit(20.0, 10.0, 2.0, 40.0)] });
    let coarse = small(33, 33).with(|r| r.raycast.step = 100.0);
    check(Case { label: "step 100", volume: ball([16, 16, 16]), tf: "opaque", settings: coarse, variant: RaycastSettings::default(), cameras: orbit_cameras() });
}

#[test]
fn opaque_and_transparent_transfer_functions_are_stable() {
    for tf in ["opaque", "transparent"] {
        check(Case { label: tf, volume: ball([20, 20, 20]), tf, settings: small(33, 33), variant: RaycastSettings::default(), cameras: orbit_cameras() });
        check(Case { label: tf, volume: ball([20, 20, 20]), tf, settings: small(33, 33), variant: RaycastSettings::default().with(|r| { r.shading = true; r.empty_space_skipping = true; r.hardware_filter = false; }), cameras: orbit_cameras() });
    }
}

#[test]
fn extreme_float_and_full_range_16_bit_data_are_stable() {
    let dims = [12u32, 12, 12];
    let count = (dims[0] * dims[1] * dims[2]) as usize;
    // Floats spanning 1e-30 .. 1e30 logarithmically.
    let floats: Vec<f64> = (0..count).map(|i| 10f64.powf(-30.0 + 60.0 * i as f64 / (count - 1) as f64)).collect();
    let bytes: Vec<u8> = floats.iter().flat_map(|&v| (v as f32).to_le_bytes()).collect();
    let dir = std::env::temp_dir().join(format!("frameless-float-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("extreme_12x12x12_float32.raw");
    std::fs::write(&path, bytes).unwrap();
    let volume = VolumeSpec::parse(path.to_str().unwrap(), None).unwrap().load().unwrap();
    assert!(volume.warnings.is_empty());
    check(Case { label: "floats 1e-30..1e30", volume, tf: "grayscale", settings: small(33, 33), variant: RaycastSettings::default(), cameras: orbit_cameras() });

    let full: Vec<u16> = (0..count).map(|i| ((i * 65535) / (count - 1)) as u16).collect();
    assert_eq!((full[0], full[count - 1]), (0, 65535));
    let volume = Volume::new("u16 full range", dims, [1.0; 3], VoxelData::U16(full.into()), |v| v * 65535.0).unwrap();
    check(Case { label: "u16 full range", volume, tf: "grayscale", settings: small(33, 33), variant: RaycastSettings::default().with(|r| { r.shading = true; r.empty_space_skipping = true; r.hardware_filter = false; }), cameras: orbit_cameras() });
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn hardware_filter_matches_reference() {
    for (spec, tf) in [("bucky", "bone"), ("chameleon@40", "bone")] {
        let volume = VolumeSpec::parse(spec, None).unwrap().load().unwrap();
        let variant = RaycastSettings::default().with(|r| { r.shading = false; r.empty_space_skipping = true; r.hardware_filter = true; });
        check(Case { label: spec, volume, tf, settings: small(80, 64), variant, cameras: orbit_cameras() });
    }
}

/// BRICK_STEPS counts every trilinear sample once, in the brick it read: without shading
/// (one sample a step) the counts add up to the samples the rays report, exactly, and the
/// image is the same as without counting.
#[test]
fn brick_step_counts_add_up_to_the_samples() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let volume = procedural("chameleon", Some(100)).unwrap();
    let counted_dims = volume.dims;
    let bricked = |brick_steps| small(80, 64).with(|s| {
        s.raycast.volume_memory = VolumeMemory::Bricks;
        s.brick_steps = brick_steps;
    });
    let camera = orbit_cameras()[0];
    let counted = FramedRenderer::new(ctx, volume.clone(), &tf, bricked(true)).unwrap().render(&camera).unwrap();
    let plain = FramedRenderer::new(ctx, volume, &tf, bricked(false)).unwrap().render(&camera).unwrap();
    let steps = counted.brick_steps.clone().expect("counted");
    assert_eq!(steps.len(), frameless::framed::bricks::bricks_of(counted_dims).iter().product::<u32>() as usize);
    assert_eq!(steps.iter().map(|&s| s as u64).sum::<u64>(), counted.samples());
    assert!(steps.iter().filter(|&&s| s > 0).count() > 1);
    assert!(plain.brick_steps.is_none());
    assert!(counted.colour == plain.colour);
    assert_validation_clean(ctx);
}

/// The transfer-function table in half pairs (`raycast.lut = "half"`, LUT_HALF) against its
/// reference (the table rounded to f16 as the kernel unpacks it) and against the f32 table:
/// the images differ (the rounding shows), by at most 2e-3 a channel; the pre-integrated table
/// too (its pairs along a row).
#[test]
fn the_table_in_half_pairs_matches_its_reference_and_the_f32_table() {
    use frameless::data::settings::LutPrecision;
    let (_guard, ctx) = gpu();
    use frameless::data::settings::Classification;
    for (spec, tf, classification) in [("chameleon@40", "bone", Classification::Post), ("jet@48", "fire", Classification::Post), ("chameleon@40", "shell", Classification::Preintegrated)] {
        let volume = VolumeSpec::parse(spec, None).unwrap().load().unwrap();
        let frames: Vec<Vec<Vec<[f32; 4]>>> = [LutPrecision::F32, LutPrecision::Half]
            .map(|lut| {
                let case = Case { label: spec, volume: volume.clone(), tf, settings: small(64, 48), variant: RaycastSettings::default().with(|r| { r.lut = lut; r.classification = classification; }), cameras: orbit_cameras() };
                check_one(ctx, &case)
            })
            .into();
        let most = frames[0].iter().flatten().flatten().zip(frames[1].iter().flatten().flatten()).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        eprintln!("{spec}, {tf}, {classification}: f32 and half tables differ by at most {most:.2e}");
        assert!(most > 0.0 && most < 2e-3, "{spec}, {tf}, {classification}: the f32 and half tables' images differ by {most}");
    }
    assert_validation_clean(ctx);
}

/// A framed image made smaller and shown upscaled (`FramedRenderer::upscaled`, `render
/// --image-sample-distance`): its frame is the made image, rendered alone with the shown
/// aspect, interpolated as `reference::upscale` says (f32 bilinear weights in the same order:
/// within 1e-6); its rays are the made image's, the `upscale` stage timed on its own.
#[test]
fn a_framed_image_made_smaller_is_the_upscaled_made_image() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    // An odd size and a distance that divides neither side.
    let (width, height, distance) = (101u32, 77u32, 2.5);
    let (made_width, made_height) = frameless::framed::upscale::made_size((width, height), distance);
    let made = RenderSettings::default().with(|r| { r.image.width = made_width; r.image.height = made_height; r.aspect = Some(width as f64 / height as f64); });
    let camera = look([0.3, 0.4, 2.2], [0.0, 0.0, 0.0]);
    let alone = FramedRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, made.clone()).unwrap().render(&camera).unwrap();
    let mut upscaled = FramedRenderer::upscaled(ctx, procedural("bucky", None).unwrap(), &tf, made, (width, height)).unwrap();
    let frame = upscaled.render(&camera).unwrap();
    assert_eq!((frame.width, frame.height), (width, height));
    assert_eq!(frame.colour.len(), (width * height) as usize);
    assert_eq!(frame.ray_info, alone.ray_info, "the rays cast are the made image's");
    assert!(frame.times.ms("upscale") > 0.0 && frame.times.ms("raycast") > 0.0);
    assert_eq!(frame.nan_pixels(), 0);
    let reference = reference::upscale::upscale(&alone.colour, made_width, made_height, width, height);
    let most = frame.colour.iter().zip(&reference).flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs())).fold(0f32, f32::max);
    assert!(most < 1e-6, "the upscaled frame differs from its reference by {most}");
    assert!(alone.hit_pixels() > 0 && alone.hit_pixels() < (made_width * made_height) as usize, "the camera sees the volume and background");
    assert_validation_clean(ctx);
}

/// The `upscale` stage alone, against its reference on a made image of distinct values, where
/// each invocation writes the shown pixels of one made pixel's cell: every shown pixel written
/// once and as the reference says (within 1e-6), at distances just above 1, between and at 8,
/// sides that divide and do not, and a made image of one pixel.
#[test]
fn the_upscale_stage_writes_every_shown_pixel_as_its_reference_says() {
    use frameless::gpu::{Buffer, BufferUsage, Recorder};
    let (_guard, ctx) = gpu();
    for (width, height, distance) in [(101u32, 77u32, 2.5), (64, 48, 1.01), (640, 480, 2.0), (1024, 768, 2.747), (33, 17, 8.0), (7, 5, 8.0), (300, 2, 3.3)] {
        let (made_width, made_height) = frameless::framed::upscale::made_size((width, height), distance);
        let made: Vec<[f32; 4]> = (0..made_width * made_height).map(|i| [(i % 97) as f32 / 97.0, (i % 13) as f32 * 0.25, (i as f32).sqrt(), 1.0 - (i % 7) as f32 / 7.0]).collect();
        let image = Buffer::new(ctx, "test made", made.len() as u64 * 16, BufferUsage::Storage).unwrap();
        image.upload(ctx, bytemuck::cast_slice(&made)).unwrap();
        let upscale = frameless::framed::upscale::Upscale::new(ctx, &image, (made_width, made_height), (width, height)).unwrap();
        // A value no pixel is given, so that a pixel left unwritten shows.
        upscale.shown.upload(ctx, bytemuck::cast_slice(&vec![[f32::NAN; 4]; (width * height) as usize])).unwrap();
        let mut r = Recorder::new(ctx, "test upscale").unwrap();
        r.scope("upscale", |r| upscale.record(r, &image));
        r.submit().unwrap();
        let shown: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&upscale.shown.download(ctx).unwrap());
        let reference = reference::upscale::upscale(&made, made_width, made_height, width, height);
        let label = format!("{width}x{height} from {made_width}x{made_height}");
        assert_eq!(shown.len(), reference.len(), "{label}");
        for (p, (a, b)) in shown.iter().zip(&reference).enumerate() {
            let most = (0..4).map(|c| (a[c] - b[c]).abs()).fold(0f32, f32::max);
            assert!(a.iter().all(|c| c.is_finite()) && most < 1e-6 * (1.0 + b[2].abs()), "{label}: shown pixel ({}, {}) is {a:?}, its reference {b:?}", p as u32 % width, p as u32 / width);
        }
    }
    assert_validation_clean(ctx);
}

/// The `preintegrate` stage against its f64 reference (`reference::preintegrate`, fed the same
/// 1-D table): every preset at steps of a half, one and two voxels, each entry (a fifth of
/// them, spread over the table) within 2e-4 a channel (the kernel's two-point quadrature of one
/// smooth integral, and f32); no entry NaN, none outside [0, 1], no colour above its opacity.
#[test]
fn the_preintegrated_table_matches_its_f64_reference() {
    use frameless::data::transfer::PRESETS;
    use frameless::framed::preintegrate::{preintegrate, read_table, PREINTEGRATED_ENTRIES};
    let (_guard, ctx) = gpu();
    let n = PREINTEGRATED_ENTRIES;
    for name in PRESETS {
        let tf = TransferFunction::preset(name).unwrap().lut(n, 1.0, (0.0, 1.0));
        for step in [0.5, 1.0, 2.0] {
            let (buffer, times) = preintegrate(ctx, &tf, step).expect("preintegrate");
            assert!(times.ms("preintegrate") > 0.0, "no timestamp for preintegrate");
            let table = read_table(ctx, &buffer).unwrap();
            assert_eq!(table.len(), n * n);
            assert!(table.iter().all(|e| e.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)) && e[..3].iter().all(|c| *c <= e[3] + 1e-6)), "{name} at {step}: an entry out of range");
            let mut most = 0.0f64;
            for i in (0..n * n).step_by(5) {
                let expected = reference::preintegrate::entry(&tf, step, i / n, i % n, 1);
                for c in 0..4 {
                    most = most.max((table[i][c] as f64 - expected[c]).abs());
                }
            }
            eprintln!("{name} at step {step}: the table within {most:.2e} of its reference");
            assert!(most < 2e-4, "{name} at step {step}: the table differs from its reference by {most}");
        }
    }
    assert_validation_clean(ctx);
}

/// The march with pre-integrated classification (`raycast.classification = preintegrated`)
/// against the reference fed the table the kernel read (bilinear in front and back, the front
/// after a skip read a step before): procedural and real volumes, shaded, in every volume
/// memory, through the bone ramps and a thin shell; and skipping empty space stays exact (the
/// front read after a skip is the sample the unskipped march took there, and the step out of a
/// non-empty cell into an empty one is taken).
#[test]
fn preintegrated_classification_matches_reference() {
    use frameless::data::settings::Classification;
    let pre = RaycastSettings::default().with(|r| r.classification = Classification::Preintegrated);
    for (spec, tf) in [("bucky", "bone"), ("jet@48", "fire")] {
        let volume = VolumeSpec::parse(spec, None).unwrap().load().unwrap();
        check(Case { label: spec, volume, tf, settings: small(72, 56), variant: pre.clone(), cameras: orbit_cameras() });
    }
    let volume = VolumeSpec::parse(common::data_file("anatomical.nii").to_str().unwrap(), None).unwrap().load().unwrap();
    check(Case { label: "anatomical.nii", volume, tf: "mri", settings: small(56, 56), variant: pre.clone(), cameras: orbit_cameras() });
    check(Case { label: "shaded", volume: procedural("bucky", None).unwrap(), tf: "bone", settings: small(64, 48), variant: pre.with(|r| r.shading = true), cameras: orbit_cameras() });
    check(Case { label: "chameleon@40 shell", volume: procedural("chameleon", Some(40)).unwrap(), tf: "shell", settings: small(64, 48), variant: pre.clone(), cameras: orbit_cameras() });
    let (_guard, ctx) = gpu();
    let camera = Camera::orbit(40.0, 25.0, 2.0, 40.0);
    for (name, step) in [("bone", 1.0), ("shell", 1.0), ("bone", 4.0), ("shell", 4.0)] {
        let tf = TransferFunction::preset(name).unwrap();
        let render = |skipping: bool| {
            let settings = small(96, 96).with(|s| s.raycast = pre.with(|r| { r.empty_space_skipping = skipping; r.step = step; }));
            FramedRenderer::new(ctx, procedural("chameleon", Some(48)).unwrap(), &tf, settings).unwrap().render(&camera).unwrap()
        };
        let (skipped, full) = (render(true), render(false));
        let max = skipped.colour.iter().zip(&full.colour).flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs())).fold(0f32, f32::max);
        eprintln!("{name} at step {step}: skipping changed the pre-integrated image by {max:.2e}, {} samples against {}", skipped.samples(), full.samples());
        assert!(max < 1e-5, "{name} at step {step}: skipping changed the pre-integrated image by {max}");
        assert!(skipped.samples() < full.samples());
    }
    assert_validation_clean(ctx);
}

/// Adaptive steps (`raycast.adaptive`) against the reference fed the same macro-cell words
/// (the stride each cell allows, each long step ending at the first lattice point past its
/// cell): post-classified and pre-integrated, shaded, in every volume memory. The kernel takes
/// a cell's exit 2^-21 short, so a lattice point at a cell's face may start the next step one
/// cell early: within the bounds, as every other rounding of the march.
#[test]
fn adaptive_steps_match_reference() {
    use frameless::data::settings::Classification;
    let adaptive = RaycastSettings::default().with(|r| r.adaptive = 0.1);
    for (spec, tf) in [("bucky", "bone"), ("jet@48", "fire")] {
        let volume = VolumeSpec::parse(spec, None).unwrap().load().unwrap();
        check(Case { label: spec, volume, tf, settings: small(72, 56), variant: adaptive.clone(), cameras: orbit_cameras() });
    }
    check(Case { label: "shaded", volume: procedural("bucky", None).unwrap(), tf: "bone", settings: small(64, 48), variant: adaptive.with(|r| r.shading = true), cameras: orbit_cameras() });
    let pre = adaptive.with(|r| r.classification = Classification::Preintegrated);
    check(Case { label: "chameleon@40 pre-integrated", volume: procedural("chameleon", Some(40)).unwrap(), tf: "bone", settings: small(64, 48), variant: pre, cameras: orbit_cameras() });
    // The steps the cases took are longer: fewer samples than at the fixed step.
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let samples = |error: f64| FramedRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, small(72, 56).with(|s| s.raycast.adaptive = error)).unwrap().render(&orbit_cameras()[0]).unwrap().samples();
    let (fixed, adaptive) = (samples(0.0), samples(0.1));
    eprintln!("bucky, bone: {adaptive} samples adaptive against {fixed}");
    assert!(adaptive < fixed, "adaptive steps took {adaptive} samples against {fixed}");
    assert_validation_clean(ctx);
}

/// A ball whose value falls from the middle out, through a faint haze with a thin shell at the
/// middle value (opacity 0.8 per voxel over 0.06 of the range: about a voxel thick) and
/// rendered at step 1: adaptive steps take the longest steps in the haze and every step where a
/// cell's values reach the shell, so the image keeps the shell (its image without the shell
/// differs by far more) within 2/255 of the fixed step's, for fewer samples. Both ways
/// (post-classified and pre-integrated).
#[test]
fn adaptive_steps_keep_a_thin_shell() {
    use frameless::data::settings::Classification;
    use frameless::data::transfer::Domain;
    let (_guard, ctx) = gpu();
    let shell = |peak: f64| TransferFunction {
        name: "haze and shell".into(),
        colour: vec![(0.0, [0.9, 0.8, 0.7])],
        opacity: vec![(0.0, 0.0), (0.05, 0.0), (0.1, 0.01), (0.47, 0.01), (0.5, peak), (0.53, 0.01), (1.0, 0.01)],
        domain: Domain::Normalised,
    };
    let camera = Camera::orbit(30.0, 20.0, 2.0, 40.0);
    for classification in [Classification::Post, Classification::Preintegrated] {
        let render = |adaptive: f64, peak: f64| {
            let settings = small(96, 96).with(|s| { s.raycast.adaptive = adaptive; s.raycast.classification = classification; });
            FramedRenderer::new(ctx, ball([48; 3]), &shell(peak), settings).unwrap().render(&camera).unwrap()
        };
        let (fixed, adaptive, bare) = (render(0.0, 0.8), render(0.02, 0.8), render(0.0, 0.01));
        let most = |a: &[[f32; 4]], b: &[[f32; 4]]| a.iter().zip(b).flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs())).fold(0f32, f32::max);
        let (error, shown) = (most(&adaptive.colour, &fixed.colour), most(&bare.colour, &fixed.colour));
        eprintln!("{classification}: adaptive steps differ by {error:.2e} ({} samples against {}); the shell shows by {shown:.2}", adaptive.samples(), fixed.samples());
        assert_eq!(adaptive.nan_pixels(), 0);
        assert!(shown > 0.3, "{classification}: the shell changes the image by only {shown}");
        assert!(error < 2.0 / 255.0, "{classification}: adaptive steps changed the image by {error}");
        assert!(adaptive.samples() * 10 < fixed.samples() * 8, "{classification}: adaptive steps took {} samples against {}", adaptive.samples(), fixed.samples());
    }
    assert_validation_clean(ctx);
}

/// `cpu_march`, the march as a plain Rust CPU kernel (the ceiling `bench --only ceiling`
/// measures lavapipe's code against), draws the kernel's image from the same table and macro
/// cells: within 1e-4 a channel (both f32, their roundings apart; measured 4.8e-7), the same
/// samples within 0.5% (a lattice point at a cell's face may fall either side), on two
/// threads as on one; what it does not do it refuses.
#[test]
fn the_cpu_kernel_draws_the_kernel_s_image() {
    use frameless::framed::cpu_march::CpuMarch;
    let (_guard, ctx) = gpu();
    for (spec, tf) in [("bucky", "bone"), ("jet@48", "fire"), ("chameleon@40", "bone")] {
        let tf = TransferFunction::preset(tf).unwrap();
        let mut renderer = FramedRenderer::new(ctx, VolumeSpec::parse(spec, None).unwrap().load().unwrap(), &tf, small(72, 56)).unwrap();
        let cpu = CpuMarch::new(&renderer).unwrap();
        for (i, camera) in orbit_cameras().iter().enumerate() {
            let frame = renderer.render(camera).unwrap();
            let params = renderer.params(camera).unwrap();
            let (one, two) = (cpu.image(&params, 1), cpu.image(&params, 2));
            assert!(one.colour == two.colour && one.steps == two.steps, "{spec} camera {i}: the threads changed the image");
            let colours: Vec<[f64; 4]> = one.colour.iter().map(|c| c.map(|v| v as f64)).collect();
            let (mean, max) = image_difference(&frame.colour, &colours);
            eprintln!("{spec} camera {i}: mean |diff| {mean:.2e}, max {max:.2e}; {} samples against the kernel's {}", one.steps, frame.samples());
            assert!(mean < 1e-6 && max < 1e-4, "{spec} camera {i}: mean {mean}, max {max}");
            assert!(one.steps.abs_diff(frame.samples()) * 200 <= frame.samples(), "{spec} camera {i}: {} samples against {}", one.steps, frame.samples());
        }
    }
    let tf = TransferFunction::preset("bone").unwrap();
    let shaded = FramedRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, small(16, 16).with(|s| s.raycast.shading = true)).unwrap();
    assert!(CpuMarch::new(&shaded).is_err_and(|e| e.contains("raycast.shading")));
    assert_validation_clean(ctx);
}
