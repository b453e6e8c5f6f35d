//! The `display` stage of the viewer: the reconstructed image scaled into the window's
//! pixels, packed to 8 bits, with the overlays (tile boundaries by hit state or score rank,
//! age heat map). Kernel `glsl/display.comp`. Display only: nothing feeds back into sampling.

use crate::gpu::{PushConstants, Binding, BindingKind, Buffer, Context, GpuError, Kernel, KernelDesc, Recorder, SpecConstant};
use crate::shaders;

/// Overlay bits of `glsl/display.comp`.
pub use crate::shaders::interface::{AGE_HEAT, ANATOMY_AXES, TILES_BY_SCORE, TILES_BY_STATE};

use crate::data::camera::CameraBasis;
use crate::data::volume::orientation::Directions;

/// Length of a drawn anatomy axis in window pixels, and its origin's distance from the
/// window's left and bottom edges.
const AXIS_PIXELS: f64 = 30.0;
const AXES_MARGIN: i32 = 46;

/// The patient axes R, A, S as the window shows them: where each starts and ends and where its
/// letter goes, in window pixels (x right, y down), farthest from the eye first so that the
/// nearest is drawn on top. Integer positions, so that the kernel and its reference draw the
/// same pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AnatomyAxes {
    /// Where the axes start.
    pub origin: [i32; 2],
    /// Per drawn axis: its end and its letter's top-left corner.
    pub ends: [[i32; 2]; 3],
    /// Each letter's top-left corner.
    pub labels: [[i32; 2]; 3],
    /// Which axis each is: 0 right, 1 anterior, 2 superior.
    pub which: [u32; 3],
}

impl AnatomyAxes {
    /// The axes of a volume whose voxel axes run along the patient directions `directions`
    /// (RAS, `Volume::directions`) seen through `basis`, drawn in the bottom-left corner of a
    /// window of `out` pixels; None where the window is too small to hold them.
    pub fn new(basis: &CameraBasis, directions: &Directions, out: [u32; 2]) -> Option<AnatomyAxes> {
        if out[0] < 4 * AXES_MARGIN as u32 || out[1] < 4 * AXES_MARGIN as u32 {
            return None;
        }
        let origin = [AXES_MARGIN, out[1] as i32 - AXES_MARGIN];
        // World axis i runs along patient direction directions[i]: patient axis k runs along
        // the world vector (directions[0][k], directions[1][k], directions[2][k]).
        let mut axes: Vec<(f64, usize, [f64; 2])> = (0..3)
            .map(|k| {
                let world = glam::DVec3::new(directions[0][k], directions[1][k], directions[2][k]).normalize_or_zero();
                (world.dot(basis.forward), k, [world.dot(basis.right), -world.dot(basis.up)])
            })
            .collect();
        axes.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let mut result = AnatomyAxes { origin, ..AnatomyAxes::default() };
        for (slot, (_, k, screen)) in axes.into_iter().enumerate() {
            let at = |scale: f64| [0, 1].map(|c| origin[c] + (screen[c] * AXIS_PIXELS * scale).round() as i32);
            let tip = at(1.45);
            result.ends[slot] = at(1.0);
            // The letter (10 x 12 pixels) centred beyond the tip.
            result.labels[slot] = [tip[0] - 5, tip[1] - 6];
            result.which[slot] = k as u32;
        }
        Some(result)
    }
}

/// What `display` draws over the image: overlay bits (`TILES_BY_STATE`, ...) and, for
/// ANATOMY_AXES, the axes, without which that bit draws nothing.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Overlays {
    /// Overlay bits.
    pub bits: u32,
    /// The axes, for ANATOMY_AXES.
    pub axes: Option<AnatomyAxes>,
}

impl Overlays {
    /// The bits the kernel is given: ANATOMY_AXES only with axes to draw.
    pub fn drawn(&self) -> u32 {
        if self.axes.is_some() { self.bits } else { self.bits & !ANATOMY_AXES }
    }
}

/// The outline colour of a tile in `state` (`LEAF_HIT`, ...), as (r, g, b) bytes.
pub fn tile_rgb(state: u32) -> [u8; 3] {
    use crate::shaders::interface::{TILE_HIT_RGB, TILE_MISS_RGB, TILE_UNDEFINED_RGB};
    let rgb = match state {
        crate::frameless::tree::LEAF_HIT => TILE_HIT_RGB,
        crate::frameless::tree::LEAF_MISS => TILE_MISS_RGB,
        _ => TILE_UNDEFINED_RGB,
    };
    [(rgb >> 16) as u8, (rgb >> 8) as u8, rgb as u8]
}

/// What `display` reads of a frameless renderer.
pub struct DisplayInputs<'a> {
    /// The image shown.
    pub image: &'a Buffer,
    /// The deep buffer's meta words (the ages overlay).
    pub deep_meta: &'a Buffer,
    /// Each pixel's newest layer.
    pub ring: &'a Buffer,
    /// The tree's nodes (the tiles overlay).
    pub nodes: &'a Buffer,
    /// The tree's header.
    pub header: &'a Buffer,
    /// Each leaf's hit state.
    pub leaf_state: &'a Buffer,
    /// Each leaf's rank by score.
    pub leaf_rank: &'a Buffer,
    /// The image's width.
    pub width: u32,
    /// Its height.
    pub height: u32,
    /// The deep buffer's depth.
    pub depth: u32,
    /// Leaves of the tree.
    pub leaf_count: u32,
    /// The iteration the image shows.
    pub iteration: u32,
    /// The background colour.
    pub background: [f32; 3],
}

crate::push_constants! {
    /// `Push` of `glsl/display.comp`.
    pub struct DisplayPush {
        pub background: [f32; 4],
        /// The reconstructed image.
        pub width: u32,
        pub height: u32,
        /// The window.
        pub out_width: u32,
        pub out_height: u32,
        pub iteration: u32,
        pub overlay: u32,
        pub leaf_count: u32,
        pub bgra: u32,
        /// `AnatomyAxes`, farthest first: (end x, end y, letter x, letter y) each.
        pub axis_0: [i32; 4],
        pub axis_1: [i32; 4],
        pub axis_2: [i32; 4],
        /// (origin x, origin y, which axes as 2 bits each, farthest first).
        pub axes_origin: [i32; 4],
    }
}

/// The `display` stage: its kernel.
pub struct Display {
    kernel: Kernel,
}

impl Display {
    /// The stage for a deep buffer of `depth` layers.
    pub fn new(ctx: &Context, depth: u32) -> Result<Display, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc {
                name: "display",
                spirv: shaders::DISPLAY,
                bindings: &[BindingKind::StorageBuffer; 8],
                push: DisplayPush::FIELDS,
                spec_constants: &[SpecConstant::new("DEPTH", depth)],
            },
        )?;
        Ok(Display { kernel })
    }

    /// Fills `pixels` (out_width x out_height, 4 bytes each, B-G-R-A when `bgra`) with the
    /// image and `overlays`.
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, inputs: &DisplayInputs<'a>, pixels: &'a Buffer, out: [u32; 2], overlays: &Overlays, bgra: bool) {
        let [red, green, blue] = inputs.background;
        let axes = overlays.axes.unwrap_or_default();
        let axis = |slot: usize| [axes.ends[slot][0], axes.ends[slot][1], axes.labels[slot][0], axes.labels[slot][1]];
        let which = axes.which[0] | axes.which[1] << 2 | axes.which[2] << 4;
        let push = DisplayPush {
            background: [red, green, blue, 0.0],
            width: inputs.width,
            height: inputs.height,
            out_width: out[0],
            out_height: out[1],
            iteration: inputs.iteration,
            overlay: overlays.drawn(),
            leaf_count: inputs.leaf_count,
            bgra: bgra as u32,
            axis_0: axis(0),
            axis_1: axis(1),
            axis_2: axis(2),
            axes_origin: [axes.origin[0], axes.origin[1], which as i32, 0],
        };
        let bindings = [
            Binding::Buffer(inputs.image),
            Binding::Buffer(inputs.deep_meta),
            Binding::Buffer(inputs.ring),
            Binding::Buffer(inputs.nodes),
            Binding::Buffer(inputs.header),
            Binding::Buffer(inputs.leaf_state),
            Binding::Buffer(inputs.leaf_rank),
            Binding::Buffer(pixels),
        ];
        r.dispatch(&self.kernel, &bindings, &push, [out[0] * out[1], 1, 1]);
        r.barrier_compute_to_transfer();
    }

    /// The image of `inputs` with `overlays` drawn over it, `out` pixels of R-G-B-A bytes, read
    /// back: what `frameless run --tiles` writes (the kernel the viewer shows, in a buffer).
    pub fn draw(&self, ctx: &Context, inputs: &DisplayInputs<'_>, out: [u32; 2], overlays: &Overlays) -> Result<Vec<u8>, GpuError> {
        let bytes = out[0] as u64 * out[1] as u64 * 4;
        let pixels = Buffer::new(ctx, "display.pixels", bytes, crate::gpu::BufferUsage::Storage)?;
        let mut r = Recorder::new(ctx, "display")?;
        r.scope("display", |r| self.record(r, inputs, &pixels, out, overlays, false));
        r.submit()?;
        let mut rgba = pixels.download(ctx)?;
        rgba.truncate(bytes as usize);
        Ok(rgba)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::camera::Camera;

    /// A volume turned anatomically: x left, y superior, z anterior (`orientation`).
    const ANATOMICAL: Directions = [[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]];

    #[test]
    fn seen_from_the_front_right_is_left_superior_up_and_anterior_nearest() {
        let front = Camera::orbit(0.0, 0.0, 2.2, 40.0);
        let axes = AnatomyAxes::new(&front.basis(), &ANATOMICAL, [400, 300]).unwrap();
        assert_eq!(axes.origin, [46, 254]);
        let at = |k: u32| axes.which.iter().position(|&w| w == k).unwrap();
        let (r, a, s) = (at(0), at(1), at(2));
        // The patient's right appears on the viewer's left, as a face seen from the front.
        assert_eq!(axes.ends[r], [16, 254]);
        assert_eq!(axes.ends[s], [46, 224]);
        // Anterior points at the eye: drawn as a dot, last (nearest).
        assert_eq!(axes.ends[a], axes.origin);
        assert_eq!(a, 2);
    }

    #[test]
    fn as_stored_axes_follow_the_stated_directions() {
        // Stored RAS (x right, y anterior, z superior), seen from +z (the top of the head).
        let top = Camera { eye: glam::DVec3::new(0.0, 0.0, 2.0), target: glam::DVec3::ZERO, up: glam::DVec3::Y, fov_y_degrees: 40.0 };
        let ras = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let axes = AnatomyAxes::new(&top.basis(), &ras, [400, 300]).unwrap();
        let at = |k: u32| axes.which.iter().position(|&w| w == k).unwrap();
        assert_eq!(axes.ends[at(0)], [76, 254], "right along +x, to the window's right");
        assert_eq!(axes.ends[at(1)], [46, 224], "anterior along +y, up");
        assert_eq!(axes.ends[at(2)], axes.origin, "superior at the eye");
        assert!(AnatomyAxes::new(&top.basis(), &ras, [120, 300]).is_none(), "too narrow a window");
    }
}
