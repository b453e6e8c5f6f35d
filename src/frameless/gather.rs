//! The `gather` stage (sort-first, `distributed::sort_first`): the display rank writes the
//! samples the other ranks took into its deep buffer, as its own `sample` stage would have
//! stored them. Each rank's `sample` (compiled `SHARED`) lists the samples it stored
//! (`ListedSample`, two quads each); the lists travel to the display rank, which gathers them
//! after its own sampling and before `reconstruct`. Kernel `glsl/gather.comp`; CPU reference
//! `reference::gather::gather`. Built and dispatched only in a sort-first run.

use crate::frameless::deep_buffer::DeepBuffer;
use crate::gpu::{Binding, BindingKind, Buffer, Context, GpuError, Kernel, KernelDesc, PushConstants, Recorder, SpecConstant};
use crate::shaders;

/// Bytes of one listed sample (`SHARED_SAMPLE_QUADS` quads).
pub const LISTED_BYTES: usize = crate::shaders::interface::SHARED_SAMPLE_QUADS as usize * 16;

/// Bytes before the first listed sample in `sample`'s list (its count, padded to a quad).
pub const LIST_HEADER_BYTES: usize = 16;

/// One sample as `sample` lists it: its pixel, its meta words (iteration; valid bit and
/// sub-pixel offset) and its colour, f32 RGBA (rounded to f16 where the deep buffer holds halves).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ListedSample {
    /// Row-major pixel of the made image.
    pub pixel: u32,
    /// The deep buffer's meta words.
    pub meta: [u32; 2],
    /// Unused (the first quad's fourth word).
    pub pad: u32,
    /// Colour, premultiplied RGBA as the ray left it.
    pub colour: [f32; 4],
}

crate::push_constants! {
    /// `Push` of `glsl/gather.comp`.
    pub struct GatherPush {
        pub count: u32,
        pub pixels: u32,
    }
}

/// The stage's kernel, for one deep buffer's depth and colour format.
pub struct Gather {
    kernel: Kernel,
}

impl Gather {
    /// The stage for a deep buffer of `depth` layers, f16 colours where `half`.
    pub fn new(ctx: &Context, depth: u32, half: bool) -> Result<Gather, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc {
                name: "gather",
                spirv: shaders::GATHER,
                bindings: &[BindingKind::StorageBuffer; 4],
                push: GatherPush::FIELDS,
                spec_constants: &[SpecConstant::new("DEPTH", depth), SpecConstant::bool("HALF_COLOUR", half)],
            },
        )?;
        Ok(Gather { kernel })
    }

    /// Writes the first `count` samples of `listed` (`ListedSample`s, one after another) into `deep`.
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, deep: &'a DeepBuffer, listed: &'a Buffer, count: u32) {
        if count == 0 {
            return;
        }
        let push = GatherPush { count, pixels: deep.pixels };
        let bindings = [Binding::Buffer(listed), Binding::Buffer(&deep.colour), Binding::Buffer(&deep.meta), Binding::Buffer(&deep.ring)];
        r.dispatch(&self.kernel, &bindings, &push, [count, 1, 1]);
        r.barrier_compute_to_compute();
    }
}

/// The samples of a `sample` list read back (its count, then the samples), at most `capacity`.
pub fn listed_of(bytes: &[u8], capacity: usize) -> Vec<ListedSample> {
    let count = bytes.get(..4).map_or(0, |w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]) as usize).min(capacity);
    let end = (LIST_HEADER_BYTES + count * LISTED_BYTES).min(bytes.len());
    let whole = (end.saturating_sub(LIST_HEADER_BYTES)) / LISTED_BYTES;
    bytemuck::pod_collect_to_vec(&bytes[LIST_HEADER_BYTES..LIST_HEADER_BYTES + whole * LISTED_BYTES])
}
