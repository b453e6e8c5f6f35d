//! The `model_lines` stage: the memory coherence of the sampler's rays at a modelled warp width
//! (`sampler.model_lines`, at `sampler.model_lanes`). The rays of the last `sample` dispatch
//! are marched again in lock step with the sampler's own march, one iteration a round, and per
//! modelled warp, round and read (the same read instruction in every lane: the sample's words
//! or texels, and with shading its gradient's) the distinct 64-byte lines of volume memory its
//! active lanes touch are counted, as are the distinct macro cells the warp looks up: the
//! analogue of the profilers' sectors per request. Lines are of the memory as the volume's
//! layout stores it (`--volume-memory`: an image's texels taken as laid out linearly, plain
//! words, the 4x4-word tiles of packed neighbours, bricks in their slots). Kernel
//! `glsl/model_lines.comp`; CPU reference `reference::model_lines` (the counting, from the
//! kernel's trace of what each lane read); the replay checks itself against the steps the
//! sampler recorded. Compiled and dispatched only when asked for; not for streamed volumes
//! (the replay would mark bricks).

use crate::framed::gpu_volume::{with_volume_bindings, VolumeBindings};
use crate::frameless::sample::SampleVariant;
use crate::gpu::{Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, PushConstants, Recorder, SpecConstant};
use crate::shaders;

crate::push_constants! {
    /// `Push` of `glsl/model_lines.comp`.
    pub struct ModelLinesPush {
        pub invocations: u32,
        pub group: u32,
        pub lanes: u32,
        pub width: u32,
        pub trace_rounds: u32,
    }
}

/// Invocations of a replaying workgroup: 64 consecutive ones of a sampling workgroup (a
/// modelled warp, at most 64 lanes, never spans two).
pub const MODEL_GROUP: u32 = 64;

/// Reads of one site (a trilinear sample) and sites of an iteration with shading (the sample
/// and its gradient's six): `glsl/model_lines.comp`'s SITE_READS and SITES.
pub const SITE_READS: u32 = 8;
/// See `SITE_READS`.
pub const SITES: u32 = 7;

/// What `model_lines` counted over one sampling dispatch. Mirror of the `Lines` block.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LineStats {
    /// Distinct 64-byte lines over (warp, round, read) with an active lane.
    pub lines: u64,
    /// (warp, round, read) with an active lane: the warps' load instructions.
    pub requests: u64,
    /// Distinct macro cells over (warp, round).
    pub cells: u64,
    /// (warp, round) in which a lane did an iteration's work: the warps' march iterations.
    pub rounds: u64,
    /// The replayed steps of every lane.
    pub steps: u64,
    /// Lanes whose replay took other steps than the sampler recorded (0 where it is exact).
    pub mismatches: u32,
}

impl LineStats {
    /// Bytes of the GPU block.
    pub const BYTES: u64 = 4 * 11;

    /// From the block's words as the kernel left them.
    pub fn from_words(w: &[u32]) -> LineStats {
        let wide = |i: usize| w[i] as u64 | (w[i + 1] as u64) << 32;
        LineStats { lines: wide(0), requests: wide(2), cells: wide(4), rounds: wide(6), steps: wide(8), mismatches: w[10] }
    }

    /// Distinct lines per load instruction of a warp (1: every active lane's read in one line).
    pub fn lines_per_request(&self) -> f64 {
        self.lines as f64 / self.requests.max(1) as f64
    }

    /// Distinct lines per march iteration of a warp (the lines per warp step).
    pub fn lines_per_step(&self) -> f64 {
        self.lines as f64 / self.rounds.max(1) as f64
    }

    /// Distinct macro cells per march iteration of a warp.
    pub fn cells_per_step(&self) -> f64 {
        self.cells as f64 / self.rounds.max(1) as f64
    }

    /// Sums over several dispatches.
    pub fn add(&mut self, other: &LineStats) {
        self.lines += other.lines;
        self.requests += other.requests;
        self.cells += other.cells;
        self.rounds += other.rounds;
        self.steps += other.steps;
        self.mismatches += other.mismatches;
    }
}

/// What `model_lines` binds, slot by slot: the volume's group, then the invocations the sampler
/// wrote, the counts and the trace.
pub const BINDINGS: [BindingKind; 13] = with_volume_bindings([BindingKind::StorageBuffer; 3]);

/// The stage: its kernel and the figures it counts.
pub struct ModelLines {
    kernel: Kernel,
    /// The counted figures (`LineStats`' block).
    pub stats: Buffer,
    trace: Buffer,
    trace_rounds: u32,
    reads: u32,
    lanes: u32,
    group: u32,
    width: u32,
}

impl ModelLines {
    /// Replays for warps of `lanes` lanes the rays of the sampler compiled as `variant`, on an
    /// image `width` pixels wide; with `trace_rounds` above 0 the first replaying workgroup's
    /// first rounds are kept (`trace`).
    pub fn new(ctx: &Context, variant: &SampleVariant, lanes: u32, width: u32, trace_rounds: u32) -> Result<ModelLines, GpuError> {
        if variant.streamed {
            return Err(GpuError::Unsupported("modelled lines of a streamed volume (the replay would mark the bricks it reads): model them on a volume the device holds".into()));
        }
        if variant.raycast.preintegrated {
            return Err(GpuError::Unsupported("modelled lines of a pre-integrated march (its read of the sample before, after a skip, is a site the model does not count): model them with classification post".into()));
        }
        if lanes == 0 || lanes > MODEL_GROUP || !lanes.is_power_of_two() {
            return Err(GpuError::Unsupported(format!("modelled lines at {lanes} lanes: a power of two up to {MODEL_GROUP}")));
        }
        let r = &variant.raycast;
        let kernel = Kernel::new(
            ctx,
            &KernelDesc {
                name: "model_lines",
                spirv: shaders::MODEL_LINES,
                bindings: &BINDINGS,
                push: ModelLinesPush::FIELDS,
                spec_constants: &[
                    SpecConstant::bool("SHADING", r.shading),
                    SpecConstant::bool("EMPTY_SPACE_SKIPPING", r.empty_space_skipping),
                    SpecConstant::bool("HARDWARE_FILTER", r.hardware_filter),
                    SpecConstant::bool("VOLUME_BUFFER", variant.volume_buffer),
                    SpecConstant::new("VOXEL_BYTES", variant.voxel_bytes),
                    SpecConstant::bool("VOLUME_NEIGHBOURS", variant.volume_neighbours),
                    SpecConstant::bool("BRICKED", variant.bricked),
                    SpecConstant::new("ATLAS_PAGES", variant.atlas_pages),
                    SpecConstant::new("ATLAS_PAGE_SLOTS", variant.page_slots),
                    SpecConstant::bool("LUT_HALF", r.lut_half(ctx.info())),
                    SpecConstant::bool("ADAPTIVE", r.adaptive),
                ],
            },
        )?;
        let reads = SITE_READS * if r.shading { SITES } else { 1 };
        let trace_words = (trace_rounds as u64 * (reads as u64 + 1) * MODEL_GROUP as u64).max(1);
        Ok(ModelLines {
            kernel,
            stats: Buffer::new(ctx, "model_lines.stats", LineStats::BYTES, BufferUsage::Storage)?,
            trace: Buffer::new(ctx, "model_lines.trace", trace_words * 4, BufferUsage::Storage)?,
            trace_rounds,
            reads,
            lanes,
            group: variant.workgroup,
            width,
        })
    }

    /// Replays the last sampling dispatch, of `samples` samples, from what it wrote to
    /// `invocations`.
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, volume: &VolumeBindings<'a>, invocations: &'a Buffer, samples: u32) {
        r.fill_buffer(&self.stats, 0);
        if self.trace_rounds > 0 {
            r.fill_buffer(&self.trace, crate::shaders::interface::NONE);
        }
        let groups = samples.div_ceil(self.group);
        let push = ModelLinesPush { invocations: groups * self.group, group: self.group, lanes: self.lanes, width: self.width, trace_rounds: self.trace_rounds };
        let own = [Binding::Buffer(invocations), Binding::Buffer(&self.stats), Binding::Buffer(&self.trace)];
        let bindings = [volume.list().as_slice(), &own].concat();
        r.dispatch_groups(&self.kernel, &bindings, &push, [groups * self.group.div_ceil(MODEL_GROUP), 1, 1]);
        r.barrier_compute_to_compute();
    }

    /// The figures of the last dispatch counted (a readback).
    pub fn download(&self, ctx: &Context) -> Result<LineStats, GpuError> {
        let words: Vec<u32> = bytemuck::pod_collect_to_vec(&self.stats.download(ctx)?[..LineStats::BYTES as usize]);
        Ok(LineStats::from_words(&words))
    }

    /// The first workgroup's traced rounds: per round, per read and then the macro cell, per
    /// lane of the 64, the line (or cell) or `NONE` (a readback, for tests); and the reads a
    /// round.
    pub fn download_trace(&self, ctx: &Context) -> Result<(Vec<u32>, u32), GpuError> {
        let words = self.trace_rounds as usize * (self.reads as usize + 1) * MODEL_GROUP as usize;
        Ok((bytemuck::pod_collect_to_vec(&self.trace.download(ctx)?[..words * 4]), self.reads))
    }
}
