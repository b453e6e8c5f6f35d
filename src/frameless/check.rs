//! The `check` stage: the 2-d tree's invariants verified on the device (beyond the thesis),
//! so a long run, the soak or the viewer, finds a broken tree the iteration it breaks rather
//! than by its pictures. Kernel `glsl/check.comp`; CPU reference
//! `reference::check::check_tree`. Compiled into a renderer and dispatched only when its
//! settings ask for a check every K iterations.

use crate::gpu::{Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, PushConstants, Recorder};
use crate::shaders::interface::{CHECK_AREA, CHECK_BOUNDS, CHECK_CHILD, CHECK_COVER, CHECK_CYCLE, CHECK_INDEX_BITS, CHECK_LEAF_LINK, CHECK_LEAF_SLOT, CHECK_ROOT, CHECK_SCORE, CHECK_UNLISTED};
use crate::shaders;
use crate::frameless::tree::TreeBuffers;

/// What a check found: how many checks failed, and the lowest (code, index) among them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CheckReport {
    /// Checks that failed.
    pub failures: u32,
    /// The lowest (code, index) among them.
    pub first: Option<(u32, u32)>,
}

impl CheckReport {
    /// From the kernel's result words: the count and the lowest failure word.
    pub fn from_words(failures: u32, first: u32) -> CheckReport {
        let first = (first != u32::MAX).then(|| (first >> CHECK_INDEX_BITS, first & ((1 << CHECK_INDEX_BITS) - 1)));
        CheckReport { failures, first }
    }

    pub(crate) fn fail(&mut self, code: u32, index: u32) {
        self.failures += 1;
        let word = (code, index.min((1 << CHECK_INDEX_BITS) - 1));
        self.first = Some(self.first.map_or(word, |f| f.min(word)));
    }

    /// The broken invariant in words, `None` when every check passed.
    pub fn describe(&self) -> Option<String> {
        let (code, index) = self.first?;
        let what = match code {
            CHECK_ROOT => "the root is not a whole-image node without a parent".to_string(),
            CHECK_LEAF_SLOT => format!("leaf position {index} holds a node slot past the pool"),
            CHECK_LEAF_LINK => format!("leaf position {index}'s node does not name it back or has children"),
            CHECK_BOUNDS => format!("leaf {index}'s bounds are empty or leave the image"),
            CHECK_CHILD => format!("inner node {index}'s children do not halve it or do not name it as parent"),
            CHECK_CYCLE => format!("the walk from the root to pixel {index} does not end (a cycle)"),
            CHECK_UNLISTED => format!("node {index} is a leaf the leaf array does not hold"),
            CHECK_COVER => format!("leaf {index} is reached by another number of pixels than its area (a gap or an overlap)"),
            CHECK_AREA => format!("leaf {index}'s area lies outside the size limits"),
            CHECK_SCORE => format!("leaf {index}'s score is NaN or infinite"),
            other => format!("unknown check {other} at {index}"),
        };
        Some(format!("{what} ({} failed check(s))", self.failures))
    }
}

crate::push_constants! {
    /// `Push` of `glsl/check.comp`.
    pub struct CheckPush {
        pub width: u32,
        pub height: u32,
        pub leaf_count: u32,
        /// 0: the per-pixel walks; 1: the per-leaf checks.
        pub pass_index: u32,
        pub min_area: u32,
        pub max_area: u32,
    }
}

/// The kernel, its per-leaf counters and its two result words.
pub struct Check {
    kernel: Kernel,
    reached: Buffer,
    result: Buffer,
}

impl Check {
    /// The stage for a tree of `leaf_count` leaves.
    pub fn new(ctx: &Context, leaf_count: u32) -> Result<Check, GpuError> {
        let kernel = Kernel::new(ctx, &KernelDesc { name: "check", spirv: shaders::CHECK, bindings: &[BindingKind::StorageBuffer; 6], push: CheckPush::FIELDS, spec_constants: &[] })?;
        Ok(Check {
            kernel,
            reached: Buffer::new(ctx, "check.reached", leaf_count as u64 * 4, BufferUsage::Storage)?,
            result: Buffer::new(ctx, "check.result", 8, BufferUsage::Storage)?,
        })
    }

    /// Checks the tree as it is now, each leaf's area to lie in `min_area ..= max_area`;
    /// `report` reads the outcome after the submit.
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, tree: &'a TreeBuffers, leaf_score: &'a Buffer, width: u32, height: u32, min_area: u32, max_area: u32) {
        r.fill_buffer(&self.reached, 0);
        // The count starts at 0, the lowest failure word at "none".
        r.fill_buffer_range(&self.result, 0, 4, 0);
        r.fill_buffer_range(&self.result, 4, 4, u32::MAX);
        let bindings = [
            Binding::Buffer(&tree.nodes),
            Binding::Buffer(&tree.leaves),
            Binding::Buffer(&tree.header),
            Binding::Buffer(leaf_score),
            Binding::Buffer(&self.reached),
            Binding::Buffer(&self.result),
        ];
        let push = CheckPush { width, height, leaf_count: tree.leaf_count, pass_index: 0, min_area, max_area };
        r.dispatch(&self.kernel, &bindings, &push, [width * height, 1, 1]);
        r.barrier_compute_to_compute();
        r.dispatch(&self.kernel, &bindings, &CheckPush { pass_index: 1, ..push }, [tree.leaf_count, 1, 1]);
        r.barrier_compute_to_compute();
    }

    /// What the last recorded check found (a readback of two words).
    pub fn report(&self, ctx: &Context) -> Result<CheckReport, GpuError> {
        let words: Vec<u32> = bytemuck::pod_collect_to_vec(&self.result.download(ctx)?[..8]);
        Ok(CheckReport::from_words(words[0], words[1]))
    }
}
