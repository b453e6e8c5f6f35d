//! Sort-last on one device (`distributed::sort_last`), under validation: every part rendered
//! in turn with the march clipped to its box, composited by binary swap, against the whole
//! volume's image, and each part's image against the f64 CPU reference fed the same part.

mod common;

use common::{assert_validation_clean, ball, gpu, image_difference, look, orbit_cameras, MAX_BOUND, MEAN_BOUND};
use frameless::data::camera::Camera;
use frameless::data::settings::VolumeMemory;
use frameless::data::transfer::TransferFunction;
use frameless::data::volume::{procedural, Volume};
use frameless::distributed::sort_last::{part_settings, InProcess, PartSource};
use frameless::distributed::split::Split;
use frameless::framed::part::Part;
use frameless::framed::raycast::RenderSettings;
use frameless::framed::render::FramedRenderer;
use frameless::reference;

/// The largest difference of two images in 8-bit levels (RGB, as the PNG writes them).
fn levels_apart(a: &[[f32; 4]], b: &[[f32; 4]]) -> u8 {
    let level = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as i32;
    a.iter().zip(b).flat_map(|(p, q)| (0..3).map(move |c| (level(p[c]) - level(q[c])).unsigned_abs() as u8)).max().unwrap_or(0)
}

/// Cameras that look through the faces between parts: orbits, and axis-parallel views whose
/// centre ray (odd image size) runs in the plane of a face.
fn cameras() -> Vec<Camera> {
    let mut cameras = orbit_cameras();
    cameras.push(look([0.0, 0.0, 2.5], [0.0, 0.0, 0.0]));
    cameras.push(look([2.2, 0.0, 0.0], [0.0, 0.0, 0.0]));
    cameras
}

/// The whole volume's image and sort-last's at 1, 2, 4 and 8 parts, for every camera: NaN-free
/// and within `levels` of each other; returns the largest difference seen.
fn compare(label: &str, volume: Volume, tf: &str, settings: RenderSettings, levels: u8) -> u8 {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::from_spec(tf).expect("preset");
    let mut whole = FramedRenderer::new(ctx, volume.clone(), &tf, settings.clone()).expect("renderer");
    let source = PartSource::whole(volume);
    let mut splits: Vec<(u32, InProcess)> = [1, 2, 4, 8].map(|parts| (parts, InProcess::new(ctx, &source, parts, &tf, &settings).expect("sort-last"))).into();
    let mut worst = 0;
    for (i, camera) in cameras().iter().enumerate() {
        let expected = whole.render(camera).expect("render").colour;
        for (parts, split) in &mut splits {
            let parts = *parts;
            let (image, images) = split.render(camera).expect("sort-last");
            assert_eq!(images.len(), parts as usize);
            assert!(image.iter().flatten().all(|v| v.is_finite()), "{label} camera {i}, {parts} parts: NaN or Inf");
            let apart = levels_apart(&image, &expected);
            eprintln!("{label} camera {i}, {parts} parts: at most {apart} levels from the whole volume's image");
            assert!(apart <= levels, "{label} camera {i}, {parts} parts: {apart} levels from the whole volume's image (bound {levels})");
            worst = worst.max(apart);
        }
    }
    assert_validation_clean(ctx);
    worst
}

fn sized(side: u32) -> RenderSettings {
    RenderSettings::sized(side, side)
}

/// Without early ray termination every sample of the whole volume's march is taken by exactly
/// one part: the images agree to rounding, within 1 level of 255, faces between parts included
/// (the ball and the procedural volumes have matter across every face).
#[test]
fn sort_last_is_the_whole_volume_s_image_within_a_level() {
    let no_ert = |s: RenderSettings| s.with(|s| s.raycast.ert = 1.0);
    compare("ball", ball([40, 36, 44]), "bone", no_ert(sized(65)), 1);
    compare("chameleon@48", procedural("chameleon", Some(48)).unwrap(), "bone", no_ert(sized(65)), 1);
    compare("jet@64 shaded, bricks", procedural("jet", Some(64)).unwrap(), "fire", no_ert(sized(65)).with(|s| {
        s.raycast.shading = true;
        s.raycast.volume_memory = VolumeMemory::Bricks;
    }), 1);
}

/// With early ray termination (the default, 0.99) a part cannot know the opacity in front of
/// it, so the back parts go on where the whole volume's ray stopped: the difference is bounded
/// by what termination leaves out (1 - 0.99 of the colour, 2.55 levels) plus rounding, and
/// sort-last's image is the closer of the two to the image without termination.
#[test]
fn with_early_termination_sort_last_differs_by_at_most_what_termination_leaves_out() {
    let volume = procedural("chameleon", Some(48)).unwrap();
    compare("chameleon@48, ert 0.99", volume.clone(), "bone", sized(65), 4);
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::from_spec("bone").unwrap();
    let camera = Camera::orbit(30.0, 20.0, 2.2, 40.0);
    let exact = FramedRenderer::new(ctx, volume.clone(), &tf, sized(65).with(|s| s.raycast.ert = 1.0)).unwrap().render(&camera).unwrap().colour;
    let whole = FramedRenderer::new(ctx, volume.clone(), &tf, sized(65)).unwrap().render(&camera).unwrap().colour;
    let (parts, _) = InProcess::new(ctx, &PartSource::whole(volume), 4, &tf, &sized(65)).unwrap().render(&camera).unwrap();
    let error = |image: &[[f32; 4]]| image.iter().zip(&exact).map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).abs() as f64).sum::<f64>()).sum::<f64>();
    assert!(error(&parts) <= error(&whole), "sort-last {} from the image without termination, the whole volume's {}", error(&parts), error(&whole));
    assert_validation_clean(ctx);
}

/// Each part's image (its march clipped to its box, in the whole volume's frame) against the
/// f64 reference fed the same part, parameters and table.
#[test]
fn each_part_matches_the_reference() {
    let (_guard, ctx) = gpu();
    let volume = procedural("chameleon", Some(48)).unwrap();
    let tf = TransferFunction::from_spec("bone").unwrap();
    let settings = sized(33);
    let split = Split::new(volume.dims, 4).unwrap();
    let source = PartSource::whole(volume.clone());
    for index in 0..4 {
        let part = split.part(index, Part::halo(false)).unwrap();
        let mut renderer = FramedRenderer::new(ctx, source.volume(&part).unwrap(), &tf, part_settings(&settings, part)).unwrap();
        for (i, camera) in cameras().iter().enumerate() {
            let frame = renderer.render(camera).unwrap();
            let params = renderer.params(camera).unwrap();
            let expected: Vec<[f64; 4]> = reference::raycast(&params, renderer.volume(), renderer.table(), renderer.steps(), false).iter().map(|p| p.colour).collect();
            let (mean, max) = image_difference(&frame.colour, &expected);
            assert!(mean < MEAN_BOUND && max < MAX_BOUND, "part {index} camera {i}: mean |diff| {mean:.5}, max {max:.5}");
        }
    }
    // A part's renderer refuses what would differ at the faces between parts.
    let part = split.part(0, 1).unwrap();
    let preintegrated = part_settings(&settings, part).with(|s| s.raycast.classification = frameless::data::settings::Classification::Preintegrated);
    let refused = FramedRenderer::new(ctx, source.volume(&part).unwrap(), &tf, preintegrated).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(refused.contains("post-classified with fixed steps"), "{refused}");
    assert_validation_clean(ctx);
}
