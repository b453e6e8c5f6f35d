//! The viewer's `display` stage against its CPU reference: the window-to-image mapping
//! (same size, enlarged, shrunk, letterboxed either way), each overlay (the patient axes seen
//! from two sides) and both byte orders.
//! Bound: at most 1 in 255 per channel (the GPU's log2 and fused multiply-adds).

mod common;

use common::{assert_validation_clean, gpu};
use frameless::data::camera::Camera;
use frameless::frameless::display::{AnatomyAxes, Display, Overlays, AGE_HEAT, ANATOMY_AXES, TILES_BY_SCORE, TILES_BY_STATE};
use frameless::frameless::{FramelessRenderer, FramelessSettings};
use frameless::gpu::{Buffer, BufferUsage, Recorder};

use frameless::reference::display::{display, DisplayData};
use frameless::data::transfer::TransferFunction;
use frameless::data::volume::procedural;

/// Bucky (bone) after `iterations` iterations, the camera turning a degree each.
fn turned(ctx: &frameless::gpu::Context, settings: FramelessSettings, iterations: u32) -> FramelessRenderer {
    let tf = TransferFunction::preset("bone").unwrap();
    let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, settings).unwrap();
    for i in 0..iterations {
        renderer.iterate(&Camera::orbit(30.0 + i as f64, 20.0, 1.6, 40.0)).unwrap();
    }
    renderer
}

#[test]
fn display_matches_the_cpu_reference() {
    let (_guard, ctx) = gpu();
    let (width, height) = (48, 40);
    let renderer = turned(ctx, FramelessSettings::default().with(|c| { (c.image.width, c.image.height) = (width, height); c.sampler.leaves = 32; c.sampler.depth = 2; c.sampler.ratio = 0.5; }), 6);
    let inputs = renderer.display_inputs(0);
    let (image, meta, ring, tree) = (renderer.image().unwrap(), renderer.deep_meta().unwrap(), renderer.deep_ring().unwrap(), renderer.tree().unwrap());
    let leaf_rank: Vec<u32> = bytemuck::pod_collect_to_vec(&inputs.leaf_rank.download(ctx).unwrap()[..32 * 4]);
    let data = DisplayData { width, height, depth: 2, image: &image, meta: &meta, ring: &ring, tree: &tree, leaf_rank: &leaf_rank, iteration: inputs.iteration, background: inputs.background };
    let kernel = Display::new(ctx, 2).unwrap();
    // An MNI-like volume turned anatomically (x left, y superior, z anterior), seen from the
    // default three-quarter view and from above.
    let directions = [[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]];
    let mut drawn = 0;
    for out in [[48, 40], [96, 80], [31, 23], [200, 60], [50, 170], [240, 200]] {
        for (overlay, camera) in [
            (0, None),
            (TILES_BY_STATE, None),
            (TILES_BY_SCORE, None),
            (AGE_HEAT, None),
            (AGE_HEAT | TILES_BY_STATE, None),
            (ANATOMY_AXES, Some(Camera::orbit(30.0, 20.0, 2.2, 40.0))),
            (ANATOMY_AXES | TILES_BY_STATE, Some(Camera::orbit(-70.0, 80.0, 2.2, 40.0))),
        ] {
            let axes = camera.and_then(|c| AnatomyAxes::new(&c.basis(), &directions, out));
            drawn += axes.is_some() as u32;
            let overlays = Overlays { bits: overlay, axes };
            for bgra in [false, true] {
                let pixels = Buffer::new(ctx, "test.pixels", (out[0] * out[1] * 4) as u64, BufferUsage::Storage).unwrap();
                let mut r = Recorder::new(ctx, "test display").unwrap();
                r.scope("display", |r| kernel.record(r, &inputs, &pixels, out, &overlays, bgra));
                r.submit().unwrap();
                let gpu: Vec<u32> = bytemuck::pod_collect_to_vec(&pixels.download(ctx).unwrap()[..(out[0] * out[1] * 4) as usize]);
                let reference = display(&data, out, &overlays, bgra);
                for (i, (g, c)) in gpu.iter().zip(&reference).enumerate() {
                    let worst = (0..4).map(|k| ((g >> (8 * k)) & 255).abs_diff((c >> (8 * k)) & 255)).max().unwrap();
                    assert!(worst <= 1, "window {out:?}, overlay {overlay}, bgra {bgra}: pixel {i} is {g:#010x}, the reference {c:#010x}");
                }
                if axes.is_some() {
                    // The axes are drawn: the axis colours are in the window.
                    let colours = [frameless::shaders::interface::AXIS_R_RGB, frameless::shaders::interface::AXIS_A_RGB, frameless::shaders::interface::AXIS_S_RGB];
                    for rgb in colours {
                        let (r, g, b) = ((rgb >> 16) & 255, (rgb >> 8) & 255, rgb & 255);
                        let packed = if bgra { b | g << 8 | r << 16 | 255 << 24 } else { r | g << 8 | b << 16 | 255 << 24 };
                        assert!(gpu.iter().filter(|&&p| p == packed).count() >= 10, "window {out:?}: axis colour {rgb:#08x} drawn");
                    }
                }
            }
        }
    }
    assert_eq!(drawn, 2, "the axes fit the 240x200 window only");
    assert_validation_clean(ctx);
}

#[test]
fn an_image_made_smaller_is_shown_upscaled_unless_tiles_or_ages_are_drawn_over_it() {
    let (_guard, ctx) = gpu();
    let (width, height) = (48, 40);
    let renderer = turned(ctx, FramelessSettings::default().with(|c| { (c.image.width, c.image.height) = (width, height); c.sampler.leaves = 16; c.sampler.ratio = 0.5; c.sampler.image_sample_distance = 2.0; }), 4);
    let shown = renderer.display_inputs(ANATOMY_AXES);
    assert_eq!((shown.width, shown.height), (width, height), "the upscaled image, the axes drawn in window pixels");
    let shown_colours: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&shown.image.download(ctx).unwrap()[..(width * height * 16) as usize]);
    assert_eq!(shown_colours, renderer.image().unwrap());
    for overlay in [TILES_BY_STATE, TILES_BY_SCORE, AGE_HEAT] {
        let made = renderer.display_inputs(overlay);
        assert_eq!((made.width, made.height), (24, 20), "overlay {overlay}: the made image, whose pixels the tiles and ages are of");
    }
    assert_validation_clean(ctx);
}
