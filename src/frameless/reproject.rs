//! The `reproject` stage (beyond the thesis): when the camera changes, every deep-buffer
//! sample is forward-warped into the new view by the distance its ray kept, matter (then the
//! newest, then the nearest) winning per pixel; what nothing lands on is left empty. Kernel
//! `glsl/reproject.comp` (passes claim and gather); CPU reference `reference::reproject`.
//! Needs 64-bit atomics (`DeviceInfo::int64_atomics`): a claim is a key and a sample's index
//! in one word, elected by one atomicMin.
//! Compiled and dispatched only when the scene asks for it (`sampler.reproject`).

use crate::frameless::deep_buffer::{colour_bytes, DeepBuffer, DeepParts, META_BYTES};
use crate::gpu::{Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, PushConstants, Recorder, SpecConstant};
use crate::shaders::{self, interface};
use crate::types::{RaycastParams, WarpParams};
use glam::DVec3;

crate::push_constants! {
    /// `Push` of `glsl/reproject.comp`.
    pub struct ReprojectPush {
        pub iteration: u32,
        pub span: u32,
    }
}

/// The most views a warp takes samples from: the largest `sampler.reproject_every`.
pub use crate::data::settings::MAX_WARP_SPAN;

/// Bytes of a pixel's claim (a 64-bit word: key and sample index).
pub const CLAIM_BYTES: u64 = 8;

/// Bytes of a sample's landing (point, distance and key: four words).
pub const LANDING_BYTES: u64 = 16;

/// The passes of `glsl/reproject.comp`, in order.
const PASSES: [(&str, u32); 2] = [("reproject.claim", interface::REPROJECT_CLAIM), ("reproject.gather", interface::REPROJECT_GATHER)];

/// The `reproject` stage: its two passes and the buffers the samples land in.
pub struct Reproject {
    passes: Vec<Kernel>,
    /// How the previous views map into the current one (host-written `WarpParams`, the view
    /// of one iteration ago first).
    view: Buffer,
    /// How many views the next warp takes samples from, and the most it was built for.
    span: u32,
    max_span: u32,
    /// Per pixel: the smallest claim, a landing key and a sample's index, of the samples
    /// landing in it.
    claim: Buffer,
    /// Per sample: where it landed (pass claim's, for gather).
    landing: Buffer,
    /// Per pixel, what landed there: a deep buffer of depth 1 in the new view (copied into
    /// layer 0 of the loop's to reproject; read as it is to predict the tiling).
    pub landed: DeepBuffer,
    width: u32,
    height: u32,
}

/// What `reproject` binds, slot by slot: the warp (0) as a uniform block; the deep buffer's
/// meta words (1, two a texel), distances (2) and colours (4, four words a texel, and 5 as
/// halves) through their texel views; the claims (3), the landed buffers (6-9) and the
/// landings (10) as storage, and the landings (11, four words a texel) and the claims (12, two)
/// again as texels.
const BINDINGS: [BindingKind; 13] = {
    let mut bindings = [BindingKind::TexelBuffer; 13];
    let storage = [3, 6, 7, 8, 9, 10];
    let mut k = 0;
    while k < storage.len() {
        bindings[storage[k]] = BindingKind::StorageBuffer;
        k += 1;
    }
    bindings[0] = BindingKind::UniformBuffer;
    bindings[1] = BindingKind::TexelBuffer2;
    bindings[4] = BindingKind::TexelBuffer4;
    bindings[11] = BindingKind::TexelBuffer4;
    bindings[12] = BindingKind::TexelBuffer2;
    bindings
};

impl Reproject {
    /// For images of `width` x `height`, deep buffers of `depth` samples a pixel, and samples
    /// taken in up to `span` views (1 ..= `MAX_WARP_SPAN`; 1: the previous view only).
    pub fn new(ctx: &Context, width: u32, height: u32, depth: u32, half_colour: bool, span: u32) -> Result<Reproject, GpuError> {
        if !(1..=MAX_WARP_SPAN).contains(&span) {
            return Err(GpuError::Unsupported(format!("a warp from {span} views (1 ..= {MAX_WARP_SPAN})")));
        }
        if !ctx.info().int64_atomics {
            return Err(GpuError::Unsupported("64-bit storage-buffer atomics (shaderInt64 and shaderBufferInt64Atomics), which reprojection and prediction need".into()));
        }
        let pixels = width * height;
        let passes = PASSES
            .iter()
            .map(|&(name, pass)| {
                Kernel::new(
                    ctx,
                    &KernelDesc {
                        name,
                        spirv: shaders::REPROJECT,
                        bindings: &BINDINGS,
                        push: ReprojectPush::FIELDS,
                        spec_constants: &[
                            SpecConstant::new("PASS", pass),
                            SpecConstant::bool("HALF_COLOUR", half_colour),
                            SpecConstant::new("WARP_SPAN", span),
                        ],
                    },
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let n = pixels as u64;
        Ok(Reproject {
            passes,
            view: Buffer::new(ctx, "reproject.view", MAX_WARP_SPAN as u64 * std::mem::size_of::<WarpParams>() as u64, BufferUsage::HostStorage)?,
            span: 1,
            max_span: span,
            claim: Buffer::new(ctx, "reproject.claim", n * CLAIM_BYTES, BufferUsage::Storage)?,
            landing: Buffer::new(ctx, "reproject.landing", n * depth as u64 * LANDING_BYTES, BufferUsage::Storage)?,
            landed: DeepBuffer::new(ctx, width, height, 1, DeepParts { half: half_colour, distances: true, ..DeepParts::default() })?,
            width,
            height,
        })
    }

    /// Sets the views the next `record` warps between: those the deep buffer's samples were
    /// taken in, `previous[j - 1]` the view of j iterations ago (for the samples of that
    /// iteration; the last also for all older ones, warped into it when it was current), and
    /// the current one.
    pub fn set_views(&mut self, previous: &[RaycastParams], current: &RaycastParams) -> Result<(), GpuError> {
        if previous.is_empty() || previous.len() > self.max_span as usize {
            return Err(GpuError::Unsupported(format!("a warp from {} views (1 ..= {})", previous.len(), self.max_span)));
        }
        let warps: Vec<WarpParams> = previous.iter().map(|p| WarpParams::between(p, current)).collect();
        self.span = previous.len() as u32;
        self.view.write(0, bytemuck::cast_slice(&warps))
    }

    /// Warps `deep` between the views `set_views` set, at `iteration` (which ages the
    /// samples' keys), and makes what landed the deep buffer's content.
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, deep: &'a DeepBuffer, iteration: u32) {
        self.record_warp(r, deep, iteration);
        self.record_apply(r, deep);
    }

    /// Warps `deep` into `landed`, leaving `deep` as it is.
    pub fn record_warp<'a>(&'a self, r: &mut Recorder<'a>, deep: &'a DeepBuffer, iteration: u32) {
        let bindings = [
            Binding::Buffer(&self.view),
            Binding::Buffer(&deep.meta),
            Binding::Buffer(&deep.distance),
            Binding::Buffer(&self.claim),
            // Colours as vec4 and as packed halves (each kernel reads the one it was built for).
            Binding::Buffer(&deep.colour),
            Binding::Buffer(&deep.colour),
            Binding::Buffer(&self.landed.colour),
            Binding::Buffer(&self.landed.colour),
            Binding::Buffer(&self.landed.meta),
            Binding::Buffer(&self.landed.distance),
            Binding::Buffer(&self.landing),
            Binding::Buffer(&self.landing),
            Binding::Buffer(&self.claim),
        ];
        let push = ReprojectPush { iteration, span: self.span };
        // All ones: no claim.
        r.fill_buffer(&self.claim, u32::MAX);
        r.dispatch(&self.passes[0], &bindings, &push, [self.width, self.height, deep.depth]);
        r.barrier_compute_to_compute();
        r.dispatch(&self.passes[1], &bindings, &push, [self.width, self.height, 1]);
        r.barrier_compute_to_compute();
    }

    /// What landed becomes layer 0 of `deep`, the newest of every pixel; older layers are empty.
    pub fn record_apply<'a>(&'a self, r: &mut Recorder<'a>, deep: &'a DeepBuffer) {
        r.barrier_compute_to_transfer();
        let n = self.landed.pixels as u64;
        r.copy_buffer(&self.landed.colour, &deep.colour, n * colour_bytes(self.landed.half));
        r.copy_buffer(&self.landed.meta, &deep.meta, n * META_BYTES);
        r.copy_buffer(&self.landed.distance, &deep.distance, n * 4);
        if deep.depth > 1 {
            r.fill_buffer_range(&deep.meta, n * META_BYTES, (deep.depth as u64 - 1) * n * META_BYTES, 0);
            r.fill_buffer(&deep.ring, 0);
        }
    }
}

impl WarpParams {
    /// The warp from `previous` to `current` (same image size; see `WarpParams` in
    /// `glsl/shared/interface.glsl`), computed in f64: the previous view's ray direction as a
    /// linear function of the image position, the current view's projection as a matrix N
    /// whose rows give (x z, y z, z) in pixels, and N applied to both.
    pub fn between(previous: &RaycastParams, current: &RaycastParams) -> WarpParams {
        let v3 = |v: [f32; 4]| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
        let v4 = |v: DVec3| [v.x as f32, v.y as f32, v.z as f32, 0.0];
        let (width, height) = (current.image[0] as f64, current.image[1] as f64);
        let (forward, right, up) = (v3(previous.forward), v3(previous.right), v3(previous.up));
        // dir = forward + ndc.x right + ndc.y up, ndc = (2 x / w - 1, 1 - 2 y / h).
        let o = forward - right + up;
        let a = right * (2.0 / width);
        let b = up * (-2.0 / height);
        let delta = (v3(previous.eye_voxel) - v3(current.eye_voxel)) / v3(current.world_to_voxel);
        let (f, r, u) = (v3(current.forward), v3(current.right), v3(current.up));
        let rows = [(r / r.length_squared() + f) * (0.5 * width), (f - u / u.length_squared()) * (0.5 * height), f];
        let n = |v: DVec3| DVec3::new(rows[0].dot(v), rows[1].dot(v), rows[2].dot(v));
        WarpParams { o: v4(o), a: v4(a), b: v4(b), delta: v4(delta), c: v4(n(delta)), e0: v4(n(o)), e1: v4(n(a)), e2: v4(n(b)), image: [current.image[0], current.image[1], 0, 0] }
    }
}
