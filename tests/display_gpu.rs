//! The viewer's `display` stage against its CPU reference: the window-to-image mapping
//! (same size, enlarged, shrunk, letterboxed either way), each overlay and both byte orders.
//! Bound: at most 1 in 255 per channel (the GPU's log2 and fused multiply-adds).

mod common;

use common::{assert_validation_clean, gpu};
use frameless::camera::Camera;
use frameless::display::{Display, AGE_HEAT, TILES_BY_SCORE, TILES_BY_STATE};
use frameless::frameless::{FramelessRenderer, FramelessSettings};
use frameless::gpu::{Buffer, BufferUsage, Recorder};
use frameless::raycast::RaycastSettings;
use frameless::reference::display::{display, DisplayData};
use frameless::transfer::TransferFunction;
use frameless::volume::procedural;

#[test]
fn display_matches_the_cpu_reference() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let (width, height) = (48, 40);
    let settings = FramelessSettings { raycast: RaycastSettings { width, height, ..RaycastSettings::default() }, leaves: 32, depth: 2, ratio: 0.5, ..FramelessSettings::default() };
    let mut renderer = FramelessRenderer::new(ctx, procedural("bucky", None).unwrap(), &tf, settings).unwrap();
    for i in 0..6 {
        renderer.iterate(&Camera::orbit(30.0 + i as f64, 20.0, 1.6, 40.0)).unwrap();
    }
    let inputs = renderer.display_inputs();
    let (image, meta, ring, tree) = (renderer.image().unwrap(), renderer.deep_meta().unwrap(), renderer.deep_ring().unwrap(), renderer.tree().unwrap());
    let leaf_rank: Vec<u32> = bytemuck::pod_collect_to_vec(&inputs.leaf_rank.download(ctx).unwrap()[..32 * 4]);
    let data = DisplayData { width, height, depth: 2, image: &image, meta: &meta, ring: &ring, tree: &tree, leaf_rank: &leaf_rank, iteration: inputs.iteration, background: inputs.background };
    let kernel = Display::new(ctx, 2).unwrap();
    for out in [[48, 40], [96, 80], [31, 23], [200, 60], [50, 170]] {
        for overlay in [0, TILES_BY_STATE, TILES_BY_SCORE, AGE_HEAT, AGE_HEAT | TILES_BY_STATE] {
            for bgra in [false, true] {
                let pixels = Buffer::new(ctx, "test.pixels", (out[0] * out[1] * 4) as u64, BufferUsage::Storage).unwrap();
                let mut r = Recorder::new(ctx, "test display").unwrap();
                r.scope("display", |r| kernel.record(r, &inputs, &pixels, out, overlay, bgra));
                r.submit().unwrap();
                let gpu: Vec<u32> = bytemuck::pod_collect_to_vec(&pixels.download(ctx).unwrap()[..(out[0] * out[1] * 4) as usize]);
                let reference = display(&data, out, overlay, bgra);
                for (i, (g, c)) in gpu.iter().zip(&reference).enumerate() {
                    let worst = (0..4).map(|k| ((g >> (8 * k)) & 255).abs_diff((c >> (8 * k)) & 255)).max().unwrap();
                    assert!(worst <= 1, "window {out:?}, overlay {overlay}, bgra {bgra}: pixel {i} is {g:#010x}, the reference {c:#010x}");
                }
            }
        }
    }
    assert_validation_clean(ctx);
}
