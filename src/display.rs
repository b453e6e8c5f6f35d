//! The `display` stage of the viewer: the reconstructed image scaled into the window's
//! pixels, packed to 8 bits, with the overlays (tile boundaries by hit state or score rank,
//! age heat map). Kernel `glsl/display.comp`. Display only: nothing feeds back into sampling.

use crate::gpu::{PushConstants, Binding, BindingKind, Buffer, Context, GpuError, Kernel, KernelDesc, Recorder, SpecConstant};
use crate::shaders;

/// Overlay bits of `glsl/display.comp`.
pub use crate::shaders::interface::{AGE_HEAT, TILES_BY_SCORE, TILES_BY_STATE};

/// The outline colour of a tile in `state` (`LEAF_HIT`, ...), as (r, g, b) bytes.
pub fn tile_rgb(state: u32) -> [u8; 3] {
    use crate::shaders::interface::{TILE_HIT_RGB, TILE_MISS_RGB, TILE_UNDEFINED_RGB};
    let rgb = match state {
        crate::tree::LEAF_HIT => TILE_HIT_RGB,
        crate::tree::LEAF_MISS => TILE_MISS_RGB,
        _ => TILE_UNDEFINED_RGB,
    };
    [(rgb >> 16) as u8, (rgb >> 8) as u8, rgb as u8]
}

/// What `display` reads of a frameless renderer.
pub struct DisplayInputs<'a> {
    pub image: &'a Buffer,
    pub deep_meta: &'a Buffer,
    pub ring: &'a Buffer,
    pub nodes: &'a Buffer,
    pub header: &'a Buffer,
    pub leaf_state: &'a Buffer,
    pub leaf_rank: &'a Buffer,
    pub width: u32,
    pub height: u32,
    pub depth: u32,
    pub leaf_count: u32,
    /// The iteration the image shows.
    pub iteration: u32,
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
    }
}

pub struct Display {
    kernel: Kernel,
}

impl Display {
    pub fn new(ctx: &Context, depth: u32) -> Result<Display, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc {
                name: "display",
                spirv: shaders::DISPLAY,
                bindings: &[BindingKind::StorageBuffer; 8],
                push: DisplayPush::FIELDS,
                spec_constants: &[SpecConstant { id: 0, value: /* DEPTH= */ depth }],
            },
        )?;
        Ok(Display { kernel })
    }

    /// Fills `pixels` (out_width x out_height, 4 bytes each, B-G-R-A when `bgra`).
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, inputs: &DisplayInputs<'a>, pixels: &'a Buffer, out: [u32; 2], overlay: u32, bgra: bool) {
        let [red, green, blue] = inputs.background;
        let push = DisplayPush {
            background: [red, green, blue, 0.0],
            width: inputs.width,
            height: inputs.height,
            out_width: out[0],
            out_height: out[1],
            iteration: inputs.iteration,
            overlay,
            leaf_count: inputs.leaf_count,
            bgra: bgra as u32,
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
}
