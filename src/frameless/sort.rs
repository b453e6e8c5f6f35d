//! The `sort` stage: our own LSD radix sort of (key, value) pairs on the GPU, replacing the
//! thesis' Thrust sort of leaf variances. Four stable 8-bit passes; subgroup ballots rank
//! equal digits, subgroup scans build the prefix sums, at any subgroup width and with
//! partial subgroups (see `glsl/shared/radix.glsl`), three dispatches per pass
//! (`sort_histogram`, `sort_scan`, `sort_scatter`). A few pairs (the leaf array of a default
//! tree) are sorted by counting instead (`sort_rank`: each pair counts the pairs before it),
//! which needs no barrier and fills every core of a CPU device. Measured on lavapipe (8
//! lanes, 2 cores, `SORT_TIMES=1 cargo test --release --test sort_gpu the_automatic --
//! --nocapture`): 1024 pairs in 0.48 ms by counting against 3.0 ms by the radix passes and
//! 2.7 ms by the one-workgroup radix sort this replaced (which was never the fastest of the
//! three, 256 to 16384 pairs); 2048 pairs 1.7 against 3.0, 4096 pairs 6.6 against 5.7.
//! The CPU reference is `reference::sort`.

use crate::gpu::{PushConstants, PushField, Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, Recorder};
use crate::shaders;

/// Elements one workgroup of the radix passes owns (`glsl/shared/interface.glsl`).
pub use crate::shaders::interface::SORT_BLOCK;

/// Largest input the counting sort takes by default (its work grows with the square; the
/// crossover with the radix passes on lavapipe lies between 2048 and 4096 pairs).
pub const RANK_MAX: u32 = 2048;

/// Largest input the counting sort takes at all: each invocation's loop reads every key, and
/// llvmpipe ends a loop nest after 65535 iterations (`DeviceInfo::loop_limit`).
pub const RANK_LIMIT: u32 = 32768;

/// Which path a sort takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SortPath {
    /// `sort_rank` up to `RANK_MAX` elements, the radix passes above.
    Auto,
    /// The counting sort, up to `RANK_LIMIT` elements (above it the radix passes).
    Rank,
    /// The radix passes.
    Radix,
}

/// Key/value arrays and the scratch a sort of up to `capacity` pairs needs.
pub struct SortBuffers {
    /// The keys, sorted in place.
    pub keys: Buffer,
    /// The values, moved with their keys.
    pub values: Buffer,
    scratch_keys: Buffer,
    scratch_values: Buffer,
    histogram: Buffer,
    capacity: u32,
}

impl SortBuffers {
    /// Buffers named `name` for up to `capacity` pairs.
    pub fn new(ctx: &Context, name: &str, capacity: u32) -> Result<SortBuffers, GpuError> {
        let bytes = capacity.max(1) as u64 * 4;
        let blocks = capacity.div_ceil(SORT_BLOCK).max(1) as u64;
        Ok(SortBuffers {
            keys: Buffer::new(ctx, &format!("{name}.keys"), bytes, BufferUsage::Storage)?,
            values: Buffer::new(ctx, &format!("{name}.values"), bytes, BufferUsage::Storage)?,
            scratch_keys: Buffer::new(ctx, &format!("{name}.scratch_keys"), bytes, BufferUsage::Storage)?,
            scratch_values: Buffer::new(ctx, &format!("{name}.scratch_values"), bytes, BufferUsage::Storage)?,
            histogram: Buffer::new(ctx, &format!("{name}.histogram"), 256 * blocks * 4, BufferUsage::Storage)?,
            capacity,
        })
    }

    /// The most pairs they hold.
    pub fn capacity(&self) -> u32 {
        self.capacity
    }
}

crate::push_constants! {
    /// `Push` of `glsl/sort_rank.comp`.
    pub struct SortRankPush {
        pub count: u32,
    }
}

crate::push_constants! {
    /// `Push` of `glsl/sort_histogram.comp` and `glsl/sort_scatter.comp`.
    pub struct SortPassPush {
        pub count: u32,
        pub shift: u32,
        pub blocks: u32,
    }
}

crate::push_constants! {
    /// `Push` of `glsl/sort_scan.comp`.
    pub struct SortScanPush {
        pub entries: u32,
    }
}

/// The compiled sort kernels.
pub struct RadixSort {
    rank: Kernel,
    histogram: Kernel,
    scan: Kernel,
    scatter: Kernel,
}

impl RadixSort {
    /// The sort's kernels.
    pub fn new(ctx: &Context) -> Result<RadixSort, GpuError> {
        let info = ctx.info();
        if !info.subgroup_operations.contains(&"ballot") || !info.subgroup_operations.contains(&"arithmetic") {
            return Err(GpuError::Unsupported(format!(
                "the radix sort needs subgroup ballot and arithmetic operations in compute (device: {:?})",
                info.subgroup_operations
            )));
        }
        let storage = BindingKind::StorageBuffer;
        let kernel = |name: &str, spirv: &[u8], bindings: &[BindingKind], push: &'static [PushField]| {
            Kernel::new(ctx, &KernelDesc { name, spirv, bindings, push, spec_constants: &[] })
        };
        let texel = BindingKind::TexelBuffer;
        Ok(RadixSort {
            rank: kernel("sort_rank", shaders::SORT_RANK, &[texel, texel, storage, storage], SortRankPush::FIELDS)?,
            histogram: kernel("sort_histogram", shaders::SORT_HISTOGRAM, &[storage; 2], SortPassPush::FIELDS)?,
            scan: kernel("sort_scan", shaders::SORT_SCAN, &[storage; 1], SortScanPush::FIELDS)?,
            scatter: kernel("sort_scatter", shaders::SORT_SCATTER, &[storage; 5], SortPassPush::FIELDS)?,
        })
    }

    /// Records a stable sort of the first `count` pairs of `buffers` by key, in place.
    pub fn record<'a>(&'a self, recorder: &mut Recorder<'a>, buffers: &'a SortBuffers, count: u32, path: SortPath) {
        debug_assert!(count <= buffers.capacity);
        if count <= 1 {
            return;
        }
        let path = match path {
            SortPath::Auto if count <= RANK_MAX => SortPath::Rank,
            SortPath::Auto => SortPath::Radix,
            SortPath::Rank if count > RANK_LIMIT => SortPath::Radix,
            path => path,
        };
        if path == SortPath::Rank {
            let bytes = count as u64 * 4;
            recorder.copy_buffer(&buffers.keys, &buffers.scratch_keys, bytes);
            recorder.copy_buffer(&buffers.values, &buffers.scratch_values, bytes);
            let bindings = [
                Binding::Buffer(&buffers.scratch_keys),
                Binding::Buffer(&buffers.scratch_values),
                Binding::Buffer(&buffers.keys),
                Binding::Buffer(&buffers.values),
            ];
            recorder.dispatch(&self.rank, &bindings, &SortRankPush { count }, [count, 1, 1]);
            recorder.barrier_compute_to_compute();
            return;
        }
        let blocks = count.div_ceil(SORT_BLOCK);
        let entries = 256 * blocks;
        let mut from = (&buffers.keys, &buffers.values);
        let mut to = (&buffers.scratch_keys, &buffers.scratch_values);
        for pass in 0..4u32 {
            let push = SortPassPush { count, shift: pass * 8, blocks };
            // One workgroup per block of SORT_BLOCK keys; the scan in one workgroup.
            recorder.dispatch_groups(&self.histogram, &[Binding::Buffer(from.0), Binding::Buffer(&buffers.histogram)], &push, [blocks, 1, 1]);
            recorder.barrier_compute_to_compute();
            recorder.dispatch_groups(&self.scan, &[Binding::Buffer(&buffers.histogram)], &SortScanPush { entries }, [1, 1, 1]);
            recorder.barrier_compute_to_compute();
            let bindings = [
                Binding::Buffer(from.0),
                Binding::Buffer(from.1),
                Binding::Buffer(&buffers.histogram),
                Binding::Buffer(to.0),
                Binding::Buffer(to.1),
            ];
            recorder.dispatch_groups(&self.scatter, &bindings, &push, [blocks, 1, 1]);
            recorder.barrier_compute_to_compute();
            std::mem::swap(&mut from, &mut to);
        }
    }
}
