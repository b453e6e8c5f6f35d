//! The `reproject` stage (beyond the thesis): when the camera changes, every deep-buffer
//! sample is forward-warped into the new view by the distance its ray kept, newest (then
//! nearest) winning per pixel; what nothing lands on is left empty. Kernel
//! `glsl/reproject.comp` (passes claim, elect, gather); CPU reference `reference::reproject`.
//! Compiled and dispatched only when the scene asks for it (`sampler.reproject`).

use crate::deep_buffer::{colour_bytes, DeepBuffer, META_BYTES};
use crate::gpu::{Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, PushConstants, Recorder, SpecConstant};
use crate::shaders;
use crate::types::RaycastParams;

crate::push_constants! {
    /// `Push` of `glsl/reproject.comp`.
    pub struct ReprojectPush {
        pub iteration: u32,
    }
}

/// The passes of `glsl/reproject.comp`, in order.
const PASSES: [&str; 3] = ["reproject.claim", "reproject.elect", "reproject.gather"];

pub struct Reproject {
    passes: Vec<Kernel>,
    /// The view the deep buffer's samples were taken in (a host-written `RaycastParams`).
    previous: Buffer,
    /// Per pixel: the smallest landing key, then the elected sample.
    claim: Buffer,
    winner: Buffer,
    /// Per pixel: what landed there (copied into layer 0).
    landed_colour: Buffer,
    landed_meta: Buffer,
    landed_distance: Buffer,
    pixels: u32,
    half: bool,
}

impl Reproject {
    pub fn new(ctx: &Context, pixels: u32, depth: u32, half_colour: bool) -> Result<Reproject, GpuError> {
        let passes = PASSES
            .iter()
            .enumerate()
            .map(|(pass, name)| {
                Kernel::new(
                    ctx,
                    &KernelDesc {
                        name,
                        spirv: shaders::REPROJECT,
                        bindings: &[BindingKind::StorageBuffer; 12],
                        push: ReprojectPush::FIELDS,
                        spec_constants: &[
                            SpecConstant { id: 0, value: /* PASS= */ pass as u32 },
                            SpecConstant { id: 1, value: /* DEPTH= */ depth },
                            SpecConstant::bool(2, /* HALF_COLOUR= */ half_colour),
                        ],
                    },
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let n = pixels as u64;
        Ok(Reproject {
            passes,
            previous: Buffer::new(ctx, "reproject.previous", std::mem::size_of::<RaycastParams>() as u64, BufferUsage::HostStorage)?,
            claim: Buffer::new(ctx, "reproject.claim", n * 4, BufferUsage::Storage)?,
            winner: Buffer::new(ctx, "reproject.winner", n * 4, BufferUsage::Storage)?,
            landed_colour: Buffer::new(ctx, "reproject.landed_colour", n * colour_bytes(half_colour), BufferUsage::Storage)?,
            landed_meta: Buffer::new(ctx, "reproject.landed_meta", n * META_BYTES, BufferUsage::Storage)?,
            landed_distance: Buffer::new(ctx, "reproject.landed_distance", n * 4, BufferUsage::Storage)?,
            pixels,
            half: half_colour,
        })
    }

    /// Sets the view the deep buffer's samples were taken in (before the camera changes).
    pub fn set_previous(&mut self, previous: &RaycastParams) -> Result<(), GpuError> {
        self.previous.write(0, bytemuck::bytes_of(previous))
    }

    /// Warps `deep` from the previous view into `current` (the params of the new view), at
    /// `iteration` (which ages the samples' keys).
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, deep: &'a DeepBuffer, current: &'a Buffer, iteration: u32) {
        let bindings = [
            Binding::Buffer(&self.previous),
            Binding::Buffer(current),
            Binding::Buffer(&deep.meta),
            Binding::Buffer(&deep.distance),
            Binding::Buffer(&self.claim),
            Binding::Buffer(&self.winner),
            // Colours as vec4 and as packed halves (each kernel reads the one it was built for).
            Binding::Buffer(&deep.colour),
            Binding::Buffer(&deep.colour),
            Binding::Buffer(&self.landed_colour),
            Binding::Buffer(&self.landed_colour),
            Binding::Buffer(&self.landed_meta),
            Binding::Buffer(&self.landed_distance),
        ];
        let push = ReprojectPush { iteration };
        let samples = self.pixels * deep.depth;
        r.fill_buffer(&self.claim, u32::MAX);
        r.fill_buffer(&self.winner, u32::MAX);
        r.dispatch(&self.passes[0], &bindings, &push, [samples, 1, 1]);
        r.barrier_compute_to_compute();
        r.dispatch(&self.passes[1], &bindings, &push, [samples, 1, 1]);
        r.barrier_compute_to_compute();
        r.dispatch(&self.passes[2], &bindings, &push, [self.pixels, 1, 1]);
        r.barrier_compute_to_transfer();
        // What landed becomes layer 0, the newest of every pixel; older layers are empty.
        let n = self.pixels as u64;
        r.copy_buffer(&self.landed_colour, &deep.colour, n * colour_bytes(self.half));
        r.copy_buffer(&self.landed_meta, &deep.meta, n * META_BYTES);
        r.copy_buffer(&self.landed_distance, &deep.distance, n * 4);
        if deep.depth > 1 {
            r.fill_buffer_range(&deep.meta, n * META_BYTES, (deep.depth as u64 - 1) * n * META_BYTES, 0);
            r.fill_buffer(&deep.ring, 0);
        }
    }
}
