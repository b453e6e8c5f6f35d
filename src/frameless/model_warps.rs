//! The `model_warps` stage: the sampler's SIMD utilisation at a warp width the device need not
//! have (`sampler.model_lanes`), computed exactly from what every invocation of the `sample`
//! dispatch did (its ray steps and its pixel). Warps are formed as devices form them, of
//! consecutive local invocation indices, the last of a workgroup partial where the workgroup is
//! not a multiple of the width, and each costs its slowest lane's steps times the width (the
//! SIMT model of a loop). The figures come in the native counter's layout
//! (`sample::CoherenceStats`): at the width the device delivers they equal it bit for bit.
//! Kernel `glsl/model_warps.comp`; CPU reference `reference::model_warps`. Compiled and
//! dispatched only when asked for.

use crate::frameless::sample::CoherenceStats;
use crate::gpu::{PushConstants, Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, Recorder};
use crate::shaders;

crate::push_constants! {
    /// `Push` of `glsl/model_warps.comp`.
    pub struct ModelWarpsPush {
        pub invocations: u32,
        pub group: u32,
        pub lanes: u32,
        pub width: u32,
    }
}

/// Bytes the sampler writes per invocation: steps, pixel and the sub-pixel offset (`uvec4`).
pub const INVOCATION_BYTES: u64 = 16;

/// The stage: its kernel, what the sampler writes for it and the figures it counts.
pub struct ModelWarps {
    kernel: Kernel,
    /// Per invocation of the sampling dispatch, (ray steps, pixel or `NONE`, the sub-pixel
    /// offset's x and y as f32 bits: what `model_lines` replays), written by `sample` compiled
    /// with `MODEL_WARPS`.
    pub invocations: Buffer,
    /// The modelled figures (`CoherenceStats`' block).
    pub stats: Buffer,
    /// The modelled warp width.
    pub lanes: u32,
    group: u32,
    width: u32,
}

impl ModelWarps {
    /// Warps of `lanes` lanes over sampling dispatches of at most `max_samples` samples in
    /// workgroups of `group`, on an image `width` pixels wide.
    pub fn new(ctx: &Context, lanes: u32, group: u32, max_samples: u32, width: u32) -> Result<ModelWarps, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc { name: "model_warps", spirv: shaders::MODEL_WARPS, bindings: &[BindingKind::StorageBuffer; 2], push: ModelWarpsPush::FIELDS, spec_constants: &[] },
        )?;
        let invocations = max_samples.div_ceil(group) as u64 * group as u64;
        Ok(ModelWarps {
            kernel,
            invocations: Buffer::new(ctx, "model_warps.invocations", invocations * INVOCATION_BYTES, BufferUsage::Storage)?,
            stats: Buffer::new(ctx, "model_warps.stats", CoherenceStats::BYTES, BufferUsage::Storage)?,
            lanes,
            group,
            width,
        })
    }

    /// Counts the warps of the last sampling dispatch, of `samples` samples.
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, samples: u32) {
        r.fill_buffer(&self.stats, 0);
        let groups = samples.div_ceil(self.group);
        let push = ModelWarpsPush { invocations: groups * self.group, group: self.group, lanes: self.lanes, width: self.width };
        let warps = groups * self.group.div_ceil(self.lanes);
        r.dispatch(&self.kernel, &[Binding::Buffer(&self.invocations), Binding::Buffer(&self.stats)], &push, [warps, 1, 1]);
        r.barrier_compute_to_compute();
    }

    /// The figures of the last dispatch counted (a readback).
    pub fn download(&self, ctx: &Context) -> Result<CoherenceStats, GpuError> {
        let words: Vec<u32> = bytemuck::pod_collect_to_vec(&self.stats.download(ctx)?[..CoherenceStats::BYTES as usize]);
        Ok(CoherenceStats::from_words(&words))
    }

    /// What the sampler wrote for `samples` samples: (ray steps, pixel or `NONE`) per
    /// invocation of its dispatch (a readback, for tests).
    pub fn download_invocations(&self, ctx: &Context, samples: u32) -> Result<Vec<[u32; 2]>, GpuError> {
        let invocations = samples.div_ceil(self.group) as usize * self.group as usize;
        let words: Vec<[u32; 4]> = bytemuck::pod_collect_to_vec(&self.invocations.download(ctx)?[..invocations * INVOCATION_BYTES as usize]);
        Ok(words.iter().map(|w| [w[0], w[1]]).collect())
    }
}
