//! Reference of the viewer's `display` stage (`glsl/display.comp`): the same integer mapping
//! of window pixels to image pixels and the same overlays, in f32. Tests allow 1 in 255 per
//! channel (the GPU's log2 and fused multiply-adds may round the other way).

use crate::frameless::display::{AnatomyAxes, Overlays, AGE_HEAT, ANATOMY_AXES, TILES_BY_SCORE, TILES_BY_STATE};
use crate::shaders::interface::{AXIS_A_RGB, AXIS_R_RGB, AXIS_S_RGB, GLYPH_A, GLYPH_R, GLYPH_S};
use crate::frameless::tree::Tree;

/// A valid deep-buffer sample (`SAMPLE_VALID` of `glsl/shared/interface.glsl`).
const VALID: u32 = crate::shaders::interface::SAMPLE_VALID;

/// What `display` reads, as plain data.
pub struct DisplayData<'a> {
    /// The loop's image width.
    pub width: u32,
    /// Its height.
    pub height: u32,
    /// The deep buffer's depth.
    pub depth: u32,
    /// The reconstructed image.
    pub image: &'a [[f32; 4]],
    /// The deep buffer's meta words (iteration, valid bit | offset).
    pub meta: &'a [[u32; 2]],
    /// The newest layer of each pixel.
    pub ring: &'a [u32],
    /// The 2-d tree.
    pub tree: &'a Tree,
    /// Each leaf's rank by score.
    pub leaf_rank: &'a [u32],
    /// The current iteration.
    pub iteration: u32,
    /// The background colour.
    pub background: [f32; 3],
}

fn heat(t: f32) -> [f32; 3] {
    let t = t.clamp(0.0, 1.0);
    [3.0, 2.0, 1.0].map(|c| (1.5 - (4.0 * t - c).abs()).clamp(0.0, 1.0))
}

/// `anatomy_axes` of `glsl/display.comp`: window pixel p over `rgb`, in the same integers.
fn anatomy_axes(axes: &AnatomyAxes, p: [i32; 2], mut rgb: [f32; 3]) -> [f32; 3] {
    let q = [p[0] - axes.origin[0], p[1] - axes.origin[1]];
    if q[0].abs() > 64 || q[1].abs() > 64 {
        return rgb;
    }
    for slot in 0..3 {
        let which = axes.which[slot];
        let colour = [AXIS_R_RGB, AXIS_A_RGB, AXIS_S_RGB][which as usize];
        let colour = [colour >> 16, colour >> 8, colour].map(|c| (c & 255) as f32 / 255.0);
        let e = [axes.ends[slot][0] - axes.origin[0], axes.ends[slot][1] - axes.origin[1]];
        let along = e[0] * q[0] + e[1] * q[1];
        let across = e[0] * q[1] - e[1] * q[0];
        let length2 = e[0] * e[0] + e[1] * e[1];
        if along >= 0 && along <= length2 && 4 * across * across <= 9 * length2 {
            rgb = colour;
        }
        let label = axes.labels[slot];
        let g = [(p[0] - label[0]) >> 1, (p[1] - label[1]) >> 1];
        if p[0] >= label[0] && p[1] >= label[1] && g[0] < 5 && g[1] < 6 {
            let glyph = [GLYPH_R, GLYPH_A, GLYPH_S][which as usize];
            if (glyph >> (g[1] * 5 + g[0])) & 1 != 0 {
                rgb = colour;
            }
        }
    }
    rgb
}

/// The window's pixels, 4 bytes each in the swapchain's byte order.
pub fn display(d: &DisplayData, out: [u32; 2], overlays: &Overlays, bgra: bool) -> Vec<u32> {
    let overlay = overlays.drawn();
    let (w, h) = (d.width, d.height);
    let by_width = out[0] * h <= out[1] * w;
    let (num, den) = if by_width { (out[0], w) } else { (out[1], h) };
    let shown = [w * num / den, h * num / den];
    let origin = [((out[0] - shown[0]) / 2) as i64, ((out[1] - shown[1]) / 2) as i64];
    // The leaf (node slot) of every image pixel.
    let leaf_of = super::tree::leaf_map(d.tree);
    let mut pixels = Vec::with_capacity((out[0] * out[1]) as usize);
    for oy in 0..out[1] {
        for ox in 0..out[0] {
            let at = [ox as i64 - origin[0], oy as i64 - origin[1]];
            let mut rgb = d.background.map(|c| c * 0.5);
            if at[0] >= 0 && at[1] >= 0 && at[0] < shown[0] as i64 && at[1] < shown[1] as i64 {
                let map = |a: i64, limit: u32| ((a as u32 * den) / num).min(limit - 1);
                let xy = [map(at[0], w), map(at[1], h)];
                let pixel = (xy[1] * w + xy[0]) as usize;
                let c = d.image[pixel];
                rgb = [c[0], c[1], c[2]];
                if overlay & AGE_HEAT != 0 {
                    let layer = if d.depth > 1 { d.ring[pixel] } else { 0 };
                    let m = d.meta[(layer * w * h) as usize + pixel];
                    let age = if m[1] & VALID != 0 { d.iteration.wrapping_sub(m[0]) as f32 } else { 64.0 };
                    let hot = heat((1.0 + age).log2() / 6.0);
                    rgb = [0, 1, 2].map(|k| rgb[k] + (hot[k] - rgb[k]) * 0.6);
                }
                if overlay & (TILES_BY_STATE | TILES_BY_SCORE) != 0 {
                    let leaf = d.tree.nodes[leaf_of[pixel] as usize];
                    let (position, b) = (leaf.leaf_pos as usize, leaf.bounds);
                    let before = [map((at[0] - 1).max(0), w), map((at[1] - 1).max(0), h)];
                    let left = xy[0] == b[0] && (at[0] == 0 || before[0] != xy[0]);
                    let top = xy[1] == b[1] && (at[1] == 0 || before[1] != xy[1]);
                    if left || top {
                        rgb = if overlay & TILES_BY_SCORE != 0 {
                            heat(d.leaf_rank[position] as f32 / (d.tree.leaves.len() as u32 - 1).max(1) as f32)
                        } else {
                            crate::frameless::display::tile_rgb(d.tree.leaf_state[position]).map(|c| c as f32 / 255.0)
                        };
                    }
                }
            }
            if let Some(axes) = overlays.axes.as_ref().filter(|_| overlay & ANATOMY_AXES != 0) {
                rgb = anatomy_axes(axes, [ox as i32, oy as i32], rgb);
            }
            let q = rgb.map(|c| (c.clamp(0.0, 1.0) * 255.0 + 0.5) as u32);
            pixels.push(if bgra { q[2] | q[1] << 8 | q[0] << 16 | 255 << 24 } else { q[0] | q[1] << 8 | q[2] << 16 | 255 << 24 });
        }
    }
    pixels
}
