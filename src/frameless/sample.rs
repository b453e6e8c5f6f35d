//! The `sample` stage: frameless samples chosen by a sampling distribution, marched, pushed
//! into the deep buffer, with feedback to the tree. CPU references: `reference::sample`
//! (pixel choice, exact) and `reference::raycast` (the marched colour).

use crate::frameless::deep_buffer::DeepBuffer;
use crate::framed::gpu_volume::{with_volume_bindings, VolumeBindings};
use crate::gpu::{PushConstants, Binding, BindingKind, Buffer, Context, GpuError, Kernel, KernelDesc, Recorder, SpecConstant};
use crate::framed::raycast::RaycastVariant;
use crate::shaders;
use crate::measure::subgroups::SubgroupLayout;
use crate::frameless::tree::TreeBuffers;

pub use crate::data::settings::{Distribution, JitterPattern};

/// What the sampling kernel is compiled with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SampleVariant {
    /// The ray-marching variant.
    pub raycast: RaycastVariant,
    /// The sampling distribution.
    pub distribution: Distribution,
    /// The deep buffer's depth.
    pub depth: u32,
    /// Hit states fed back into the leaves.
    pub hit_feedback: bool,
    /// What counts as a hit in that feedback (compiled in only with it).
    pub hit_test: crate::frameless::tree::HitTest,
    /// Per-leaf sample counts kept.
    pub sample_counts: bool,
    /// The jitter positions.
    pub jitter_pattern: JitterPattern,
    /// Count SIMD utilisation (per-subgroup sums and maxima of ray steps).
    pub coherence: bool,
    /// Invocations per workgroup: 64, or a size of `WORKGROUPS`.
    pub workgroup: u32,
    /// Deep-buffer colours stored as f16.
    pub half_colour: bool,
    /// Subgroups of this many lanes (subgroup size control); the device's choice if `None`.
    pub subgroup_size: Option<u32>,
    /// Sub-pixel jitter (an amplitude above 0).
    pub jitter: bool,
    /// The volume read from its storage buffer, and the bytes of a voxel (`GpuVolume`).
    pub volume_buffer: bool,
    /// The buffer holds packed neighbours.
    pub volume_neighbours: bool,
    /// The packed neighbours in bricks (`GpuVolume::bricked`), streamed in as samples need
    /// them (`GpuVolume::streamed`).
    pub bricked: bool,
    /// See `bricked`.
    pub streamed: bool,
    /// The pages of a streamed atlas and the slots of each (`GpuVolume::atlas_pages`).
    pub atlas_pages: u32,
    /// See `atlas_pages`.
    pub page_slots: u32,
    /// Coherent runs shared among the leaves by `allocate` (`sampler.allocation = "score"`).
    pub allocate: bool,
    /// Bytes of a voxel.
    pub voxel_bytes: u32,
    /// Keep each sample's distance from the eye (for `reproject`).
    pub distances: bool,
    /// Coherent samples go to the holes of their tile first (after reprojection;
    /// `sampler.holes_first`, `reference::sample::choose_in_workgroups`).
    pub holes_first: bool,
    /// Where in its tile each sample of a coherent run goes (`FramelessSettings::tile_order`:
    /// `auto` resolved, the permuted order wherever sampling is not coherent).
    pub tile_order: crate::data::settings::TileOrder,
    /// Modelled warps of this many lanes (`sampler.model_lanes`; 0: none): each invocation
    /// writes its steps and pixel for `model_warps`, and coherent runs are laid out for that
    /// width instead of the delivered one.
    pub model_lanes: u32,
    /// Sort-first (`distributed::sort_first`): only the leaves the renderer owns are sampled
    /// and every stored sample is listed for the display rank's `gather`.
    pub shared: bool,
}


/// Invocations per workgroup of `sample.comp` unless a variant is chosen.
pub const SAMPLE_GROUP: u32 = crate::shaders::interface::DEFAULT_SAMPLE_GROUP;

/// The workgroup sizes the sampling kernel is built for (64 the default; the thesis' CUDA
/// kernel settled on 48).
pub use crate::data::settings::WORKGROUPS;

fn spirv_for(workgroup: u32) -> Result<&'static [u8], GpuError> {
    if workgroup == SAMPLE_GROUP {
        return Ok(shaders::SAMPLE);
    }
    shaders::SAMPLE_VARIANTS
        .iter()
        .find(|(size, _)| size.parse::<u32>().ok() == Some(workgroup))
        .map(|(_, spirv)| *spirv)
        .ok_or_else(|| GpuError::Unsupported(format!("a sampling workgroup of {workgroup} invocations (built: {WORKGROUPS:?})")))
}

/// Bins of the per-subgroup utilisation histogram.
pub const UTILISATION_BINS: usize = crate::shaders::interface::UTILISATION_BINS as usize;

/// SIMD utilisation of one sampling dispatch, counted exactly by the kernel: each subgroup
/// adds its lanes' ray steps and its slowest lane's steps times the subgroup size (what the
/// SIMD unit spends). Mirror of the `Coherence` block of `glsl/sample.comp`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CoherenceStats {
    /// Sum over lanes of their ray-marching steps.
    pub lane_steps: u64,
    /// Sum over subgroups of their slowest lane's steps times the subgroup's size.
    pub lane_slots: u64,
    /// Subgroups counted.
    pub subgroups: u32,
    /// Subgroups by utilisation, bin k holding [k/20, (k+1)/20) (the last includes 1).
    pub histogram: [u32; UTILISATION_BINS],
    /// Sum over live lanes of the L1 distance (pixels) from the lane's pixel to its
    /// subgroup's centroid (integer, floored), and the lanes counted.
    pub spread: u64,
    /// See `spread`.
    pub lanes: u64,
}

impl CoherenceStats {
    /// Bytes of the GPU block.
    pub const BYTES: u64 = 4 * (5 + UTILISATION_BINS as u64 + 4);

    /// From the block's words as the kernel left them.
    pub fn from_words(words: &[u32]) -> CoherenceStats {
        let mut histogram = [0; UTILISATION_BINS];
        histogram.copy_from_slice(&words[5..5 + UTILISATION_BINS]);
        CoherenceStats {
            lane_steps: words[0] as u64 | (words[1] as u64) << 32,
            lane_slots: words[2] as u64 | (words[3] as u64) << 32,
            subgroups: words[4],
            histogram,
            spread: words[5 + UTILISATION_BINS] as u64 | (words[6 + UTILISATION_BINS] as u64) << 32,
            lanes: words[7 + UTILISATION_BINS] as u64 | (words[8 + UTILISATION_BINS] as u64) << 32,
        }
    }

    /// Useful lane steps over the lane steps the subgroups occupied (1: perfectly coherent).
    pub fn utilisation(&self) -> f64 {
        if self.lane_slots == 0 {
            return 1.0;
        }
        self.lane_steps as f64 / self.lane_slots as f64
    }

    /// The fraction of the subgroups (or warps) counted whose utilisation is below one half.
    pub fn below_half(&self) -> f64 {
        let below: u32 = self.histogram[..UTILISATION_BINS / 2].iter().sum();
        below as f64 / self.subgroups.max(1) as f64
    }

    /// Warp iterations: the sum over warps of `lanes` lanes of their slowest lane's steps, the
    /// march's cost in warp instructions (of the modelled figures, or of the native ones at the
    /// advertised width).
    pub fn warp_iterations(&self, lanes: u32) -> u64 {
        self.lane_slots / lanes.max(1) as u64
    }

    /// How far apart a subgroup's rays start: the mean L1 distance (pixels) of a lane's pixel
    /// from its subgroup's centroid; memory divergence that utilisation does not count.
    pub fn spread_per_lane(&self) -> f64 {
        if self.lanes == 0 {
            return 0.0;
        }
        self.spread as f64 / self.lanes as f64
    }

    /// Sums over several dispatches.
    pub fn add(&mut self, other: &CoherenceStats) {
        self.lane_steps += other.lane_steps;
        self.lane_slots += other.lane_slots;
        self.subgroups += other.subgroups;
        for (a, b) in self.histogram.iter_mut().zip(other.histogram) {
            *a += b;
        }
        self.spread += other.spread;
        self.lanes += other.lanes;
    }
}

/// Everything one sampling dispatch binds.
pub struct SampleBindings<'a> {
    /// The volume's binding group.
    pub volume: VolumeBindings<'a>,
    /// The tree.
    pub tree: &'a TreeBuffers,
    /// The deep buffer.
    pub deep: &'a DeepBuffer,
    /// Each leaf's samples of the iteration.
    pub leaf_samples: &'a Buffer,
    /// The `CoherenceStats` block (a placeholder unless counting).
    pub coherence: &'a Buffer,
    /// The first run of each leaf (`allocate`; a placeholder unless allocating by score).
    pub run_start: &'a Buffer,
    /// Each invocation's steps and pixel (`model_warps`; a placeholder unless modelling).
    pub invocations: &'a Buffer,
    /// Sort-first: per leaf position 1 where this renderer samples it, and the list of the
    /// samples it stored (placeholders unless shared).
    pub owned: &'a Buffer,
    /// See `owned`.
    pub shared_list: &'a Buffer,
    /// Sort-first, coherent: the owned leaves' runs (`RunShares::owned_runs`), and how many
    /// there are where only they are dispatched (`None`: the whole budget is).
    pub owned_runs: &'a Buffer,
    /// See `owned_runs`.
    pub owned_run_count: Option<u32>,
}

crate::push_constants! {
    /// `Push` of `glsl/sample.comp`.
    pub struct SamplePush {
        pub iteration: u32,
        pub sample_count: u32,
        pub leaf_count: u32,
        pub seed: u32,
        /// Coherent runs shared equally (`reference::sample::RunShares`, the same for every
        /// invocation): runs a leaf, leaves with one more, the first of those.
        pub run_share: u32,
        pub run_extra: u32,
        pub run_rotation: u32,
        /// Sort-first, coherent: the runs `owned_runs` holds; NONE where the whole budget is
        /// dispatched.
        pub owned_run_count: u32,
    }
}

/// How coherent runs are shared equally among the leaves in an iteration (`sampler.allocation
/// = "equal"`): of the runs that hold a live sample, every leaf gets `share` and the `extra`
/// leaves from `rotation` on (mod the leaf count) one more. The same for every invocation, so
/// the host computes it for `glsl/sample.comp` (push constants run_share, run_extra,
/// run_rotation); `reference::sample` takes the same shares and checks what they give.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunShares {
    /// Runs every leaf gets.
    pub share: u32,
    /// Leaves that get one more.
    pub extra: u32,
    /// The first of them.
    pub rotation: u32,
}

impl RunShares {
    /// For `samples` samples in workgroups of `workgroup` invocations, runs of `lanes`, over
    /// `leaf_count` leaves (at least 1), in `iteration`.
    pub fn new(samples: u32, workgroup: u32, lanes: u32, leaf_count: u32, iteration: u32) -> RunShares {
        let live_runs = (samples / workgroup) * workgroup.div_ceil(lanes) + (samples % workgroup).div_ceil(lanes);
        let leaves = leaf_count.max(1);
        let (share, extra) = (live_runs / leaves, live_runs % leaves);
        // u64: the product of two numbers below the leaf count.
        let rotation = ((iteration % leaves) as u64 * extra as u64 % leaves as u64) as u32;
        RunShares { share, extra, rotation }
    }

    /// The runs (by index in the whole budget's dispatch) of the leaf positions `owned` marks
    /// (1) among `leaf_count`, ascending: what a sort-first rank dispatches alone. Leaf position
    /// l holds the block of slot p = l - rotation (mod the leaf count): share + 1 runs for the
    /// first `extra` slots, share after them.
    pub fn owned_runs(&self, owned: &[u32], leaf_count: u32) -> Vec<u32> {
        let leaves = leaf_count.max(1);
        let (q, r) = (self.share, self.extra);
        let mut runs: Vec<u32> = Vec::new();
        for (position, _) in owned.iter().enumerate().filter(|(_, &o)| o != 0).take(leaves as usize) {
            let p = ((position as u64 + leaves as u64 - self.rotation as u64 % leaves as u64) % leaves as u64) as u32;
            let (first, count) = if p < r { (p * (q + 1), q + 1) } else { (r * (q + 1) + (p - r) * q, q) };
            runs.extend(first..first + count);
        }
        runs.sort_unstable();
        runs
    }
}

/// The `sample` stage: its kernel, compiled for a variant.
pub struct Sample {
    kernel: Kernel,
    /// What it was compiled with.
    pub variant: SampleVariant,
    /// How the device lays this kernel's workgroups out in subgroups (probed): coherent
    /// sampling runs `lanes()` invocations per tile (the delivered width unless warps are
    /// modelled), and CPU references and counts take it.
    pub layout: SubgroupLayout,
}

/// What `sample` binds, slot by slot: the volume's group, then the tree (nodes, leaves), the
/// deep buffer (colours, meta, ring), the leaves' states and sample counts, the counters, the
/// colours again as halves, the distances, the runs' starts, the pending leaves, the claims,
/// the invocations' steps and pixels, the owned leaves, the listed samples and the owned runs
/// (sort-first).
pub const BINDINGS: [BindingKind; 27] = with_volume_bindings([
    BindingKind::TexelBuffer4,  // tree nodes, four words a texel
    BindingKind::TexelBuffer,   // leaves
    BindingKind::StorageBuffer, // deep colour
    BindingKind::StorageBuffer, // deep meta
    BindingKind::StorageBuffer, // ring
    BindingKind::StorageBuffer, // leaf states
    BindingKind::StorageBuffer, // leaf samples
    BindingKind::StorageBuffer, // coherence
    BindingKind::StorageBuffer, // deep colour as halves
    BindingKind::StorageBuffer, // deep distance
    BindingKind::TexelBuffer,   // first run of each leaf
    BindingKind::StorageBuffer, // leaf pending
    BindingKind::StorageBuffer, // claims
    BindingKind::StorageBuffer, // invocations (modelled warps)
    BindingKind::TexelBuffer,   // owned leaves (sort-first)
    BindingKind::StorageBuffer, // listed samples (sort-first)
    BindingKind::TexelBuffer,   // owned runs (sort-first, coherent)
]);

impl Sample {
    /// The stage compiled for `variant`.
    pub fn new(ctx: &Context, variant: SampleVariant) -> Result<Sample, GpuError> {
        let layout = crate::measure::subgroups::probe(ctx, variant.workgroup, variant.subgroup_size)?;
        let bindings = BINDINGS;
        let desc = KernelDesc {
                name: "sample",
                spirv: spirv_for(variant.workgroup)?,
                bindings: &bindings,
                push: SamplePush::FIELDS,
                spec_constants: &[
                    SpecConstant::bool("SHADING", variant.raycast.shading),
                    SpecConstant::bool("EMPTY_SPACE_SKIPPING", variant.raycast.empty_space_skipping),
                    SpecConstant::bool("HARDWARE_FILTER", variant.raycast.hardware_filter),
                    SpecConstant::new("DISTRIBUTION", variant.distribution.code()),
                    SpecConstant::new("DEPTH", variant.depth),
                    SpecConstant::bool("HIT_FEEDBACK", variant.hit_feedback),
                    SpecConstant::bool("SAMPLE_COUNTS", variant.sample_counts),
                    SpecConstant::new("JITTER_PATTERN", variant.jitter_pattern.code()),
                    SpecConstant::bool("COHERENCE", variant.coherence),
                    SpecConstant::bool("HALF_COLOUR", variant.half_colour),
                    SpecConstant::bool("HIT_MATTER", variant.hit_feedback && variant.hit_test == crate::frameless::tree::HitTest::Matter),
                    SpecConstant::new("COHERENT_LANES", if variant.model_lanes > 0 { variant.model_lanes } else { layout.delivered() }),
                    SpecConstant::bool("JITTER", variant.jitter),
                    SpecConstant::bool("VOLUME_BUFFER", variant.volume_buffer),
                    SpecConstant::new("VOXEL_BYTES", variant.voxel_bytes),
                    SpecConstant::bool("VOLUME_NEIGHBOURS", variant.volume_neighbours),
                    SpecConstant::bool("DISTANCES", variant.distances),
                    SpecConstant::bool("BRICKED", variant.bricked),
                    SpecConstant::bool("ALLOCATE", variant.allocate),
                    SpecConstant::bool("STREAMED", variant.streamed),
                    SpecConstant::new("ATLAS_PAGES", variant.atlas_pages),
                    SpecConstant::new("ATLAS_PAGE_SLOTS", variant.page_slots),
                    SpecConstant::bool("HOLES_FIRST", variant.holes_first),
                    SpecConstant::bool("LUT_HALF", variant.raycast.lut_half(ctx.info())),
                    SpecConstant::new("ORDER", variant.tile_order.code()),
                    SpecConstant::bool("MODEL_WARPS", variant.model_lanes > 0),
                    SpecConstant::bool("PREINTEGRATED", variant.raycast.preintegrated),
                    SpecConstant::bool("ADAPTIVE", variant.raycast.adaptive),
                    SpecConstant::bool("SHARED", variant.shared),
                ],
            };
        let kernel = match variant.subgroup_size {
            Some(size) => Kernel::with_subgroup_size(ctx, &desc, size)?,
            None => Kernel::new(ctx, &desc)?,
        };
        Ok(Sample { kernel, variant, layout })
    }

    /// How the coherent runs of `samples` samples are shared among `leaf_count` leaves in
    /// `iteration` (equal allocation), for this kernel's workgroup and run width.
    pub fn run_shares(&self, samples: u32, leaf_count: u32, iteration: u32) -> RunShares {
        RunShares::new(samples, self.kernel.local_size()[0], self.lanes(), leaf_count, iteration)
    }

    /// Whether a sort-first rank may dispatch only its owned runs (`RunShares::owned_runs`):
    /// coherent sampling compiled `SHARED`, its runs filling whole workgroups.
    pub fn compacts_runs(&self) -> bool {
        self.variant.shared && self.variant.distribution == Distribution::Coherent && !self.variant.allocate && self.kernel.local_size()[0] % self.lanes() == 0
    }

    /// Invocations of a coherent run (one tile each): the modelled warp width where warps are
    /// modelled, else the width the device delivers.
    pub fn lanes(&self) -> u32 {
        if self.variant.model_lanes > 0 { self.variant.model_lanes } else { self.layout.delivered() }
    }

    /// Takes `samples` samples in `iteration`; with `new_hit_states` (and hit feedback) the
    /// leaves' hit states start again from undefined; with `claims_stale` (the counter was
    /// set), as where the claims' stamp wraps, the pixels' claims are cleared first.
    pub fn record<'a>(&'a self, recorder: &mut Recorder<'a>, b: &SampleBindings<'a>, iteration: u32, samples: u32, seed: u32, new_hit_states: bool, claims_stale: bool) {
        if claims_stale || crate::frameless::deep_buffer::claims_expire(iteration) {
            b.deep.record_clear_claims(recorder);
        }
        if new_hit_states && self.variant.hit_feedback {
            recorder.fill_buffer(&b.tree.leaf_state, crate::frameless::tree::LEAF_UNDEFINED);
        }
        if self.variant.sample_counts {
            recorder.fill_buffer(b.leaf_samples, 0);
        }
        if self.variant.coherence {
            recorder.fill_buffer(b.coherence, 0);
        }
        if self.variant.shared {
            // The list's count: none listed yet.
            recorder.fill_buffer_range(b.shared_list, 0, 16, 0);
        }
        let shares = self.run_shares(samples, b.tree.leaf_count, iteration);
        let owned_run_count = b.owned_run_count.unwrap_or(crate::frameless::tree::NONE);
        let push = SamplePush { iteration, sample_count: samples, leaf_count: b.tree.leaf_count, seed, run_share: shares.share, run_extra: shares.extra, run_rotation: shares.rotation, owned_run_count };
        let own = [
            Binding::Buffer(&b.tree.nodes),
            Binding::Buffer(&b.tree.leaves),
            Binding::Buffer(&b.deep.colour),
            Binding::Buffer(&b.deep.meta),
            Binding::Buffer(&b.deep.ring),
            Binding::Buffer(&b.tree.leaf_state),
            Binding::Buffer(b.leaf_samples),
            Binding::Buffer(b.coherence),
            // The same colours seen as packed halves (only the HALF_COLOUR kernel uses them).
            Binding::Buffer(&b.deep.colour),
            Binding::Buffer(&b.deep.distance),
            Binding::Buffer(b.run_start),
            Binding::Buffer(&b.tree.leaf_pending),
            Binding::Buffer(&b.deep.claim),
            Binding::Buffer(b.invocations),
            Binding::Buffer(b.owned),
            Binding::Buffer(b.shared_list),
            Binding::Buffer(b.owned_runs),
        ];
        let bindings = [b.volume.list().as_slice(), &own].concat();
        // Sort-first, coherent: only the owned runs, a run a subgroup's worth of invocations.
        let items = b.owned_run_count.map_or(samples, |runs| runs * self.lanes());
        if items > 0 {
            recorder.dispatch(&self.kernel, &bindings, &push, [items, 1, 1]);
        }
        recorder.barrier_compute_to_compute();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The owned runs of a partition of the leaves are a partition of the live runs, each
    /// leaf's block where its slot puts it.
    #[test]
    fn owned_runs_partition_the_live_runs() {
        for (samples, leaves, iteration) in [(1000, 7, 3), (64, 16, 0), (50_000, 1024, 12345), (8, 3, 1)] {
            let shares = RunShares::new(samples, 64, 8, leaves, iteration);
            let live = (samples / 64) * 8 + (samples % 64).div_ceil(8);
            let all = shares.owned_runs(&vec![1; leaves as usize], leaves);
            assert_eq!(all, (0..live).collect::<Vec<_>>(), "{samples} samples, {leaves} leaves");
            let (even, odd): (Vec<u32>, Vec<u32>) = ((0..leaves).map(|l| (l % 2 == 0) as u32).collect(), (0..leaves).map(|l| (l % 2 == 1) as u32).collect());
            let mut joined = [shares.owned_runs(&even, leaves), shares.owned_runs(&odd, leaves)].concat();
            joined.sort_unstable();
            assert_eq!(joined, all);
        }
        // Leaf position 0 holds the block of slot -rotation: with 7 leaves, 3 extra from slot 0.
        let shares = RunShares { share: 2, extra: 3, rotation: 5 };
        let mut one = vec![0; 7];
        one[5] = 1;
        assert_eq!(shares.owned_runs(&one, 7), vec![0, 1, 2]);
        one = vec![0; 7];
        one[1] = 1;
        // Position 1 is slot 3: after three blocks of 3.
        assert_eq!(shares.owned_runs(&one, 7), vec![9, 10]);
    }
}
