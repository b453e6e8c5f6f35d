//! The adaptive frameless renderer: the loop of thesis Figure 3.1, entirely on the GPU.
//! `FramelessRenderer::iterate` records one iteration top to bottom:
//!
//! ```text
//! [reproject ->] [predict ->] [allocate ->] sample [-> gradients] [-> leaf_map] -> reconstruct [-> hit] -> assess -> sort -> condition -> split_merge [-> check]
//! ```
//!
//! (`reproject` and `predict` when the camera has changed, when asked for; `allocate` with
//! allocation by score; `check` every `check_every` iterations, when asked for: its two
//! result words are read back, as the covered pixels are with `ratio_of = "covered"`.)
//!
//! with no host readback inside it (the stage timestamps aside).


pub mod allocate;
pub mod assess;
pub mod budget;
pub mod check;
pub mod condition;
pub mod deep_buffer;
pub mod display;
pub mod gradients;
pub mod leaf_map;
pub mod reconstruct;
pub mod reproject;
pub mod sample;
pub mod sort;
pub mod split_merge;
pub mod tree;


use crate::framed::upscale::Upscale;
use crate::frameless::assess::{tie_rotation, Assess};
use crate::framed::stream::StreamStep;
use crate::data::camera::Camera;
use crate::frameless::check::Check;
use crate::frameless::condition::Condition;
use crate::frameless::deep_buffer::{DeepBuffer, DeepParts};
use crate::gpu::{Buffer, BufferUsage, Context, Recorder, StageTimes};
use crate::frameless::gradients::{Gradients, PixelGradient};
use crate::frameless::leaf_map::LeafMap;
use crate::framed::raycast::{RaycastVariant, RenderSettings};
use crate::frameless::reconstruct::{Filter, FilterFrame, Reconstruct, Reconstruction};
use crate::framed::render::RayInputs;
use crate::frameless::reproject::Reproject;
use crate::frameless::sample::{CoherenceStats, Distribution, Sample, SampleBindings, SampleVariant};
use crate::data::settings::{Allocation, ImageSettings, RaycastSettings, RatioOf, SamplerSettings, SceneSettings, TileOrder};
use crate::frameless::allocate::Allocate;
use crate::frameless::sort::{RadixSort, SortBuffers, SortPath};
use crate::frameless::split_merge::SplitMerge;
use crate::data::transfer::TransferFunction;
use crate::frameless::tree::{HitStates, ScoreMode, Tree, TreeBuffers, TreeLimits};
use crate::data::volume::Volume;
use crate::{Error, SettingError};

/// Stage names in loop order, as they appear in every timing table.
pub const STAGES: [&str; 6] = ["sample", "reconstruct", "assess", "sort", "condition", "split_merge"];

/// Everything that decides what one iteration does.
#[derive(Clone, Debug)]
pub struct FramelessSettings {
    /// The scene's `[image]`, `[raycast]` and `[sampler]` keys as `settings::sections`
    /// declares them (`image.width` is `settings.image.width`).
    pub image: ImageSettings,
    pub raycast: RaycastSettings,
    pub sampler: SamplerSettings,
    /// The shape (width / height) of the image the rays span where it is not this one's
    /// (`RenderSettings::aspect`; `made` sets it); `None`: width / height.
    pub aspect: Option<f64>,
    /// Size limits and operations per iteration; derived from the budget when `None`
    /// (`sampler.min_area` and `sampler.max_area` replace the derived sizes where set).
    pub limits: Option<TreeLimits>,
    /// The `gradients` stage (only filters that read gradients need it).
    pub gradients: bool,
    /// Per-leaf sample counts of the last iteration (the local sampling rate R).
    pub sample_counts: bool,
    /// The main reconstruction filter and whether `hit` follows it.
    pub reconstruction: Reconstruction,
}

impl Default for FramelessSettings {
    fn default() -> Self {
        FramelessSettings::of(&SceneSettings::default())
    }
}

impl FramelessSettings {
    /// The renderer's settings of a resolved scene: the rays of `[image]` and `[raycast]`, the
    /// sampler's `[sampler]` keys as they are, the filter of `[filter]`.
    pub fn of(scene: &SceneSettings) -> FramelessSettings {
        FramelessSettings {
            image: scene.image.clone(),
            raycast: scene.raycast.clone(),
            sampler: scene.sampler.clone(),
            aspect: None,
            limits: None,
            gradients: false,
            sample_counts: false,
            reconstruction: Reconstruction::of(&scene.filter),
        }
    }

    /// These settings with `change` made to them.
    pub fn with(&self, change: impl FnOnce(&mut FramelessSettings)) -> FramelessSettings {
        let mut changed = self.clone();
        change(&mut changed);
        changed
    }

    /// What these settings ask the sampling kernel to compile in, for `volume` as uploaded.
    pub fn sample_variant(&self, volume: &crate::framed::gpu_volume::GpuVolume) -> SampleVariant {
        SampleVariant {
            raycast: self.variant(),
            distribution: self.sampler.distribution,
            depth: self.sampler.depth,
            hit_feedback: self.wants_hit_feedback(),
            hit_test: self.sampler.hit_test,
            sample_counts: self.wants_sample_counts(),
            jitter_pattern: self.sampler.jitter_pattern,
            coherence: self.sampler.count_steps,
            workgroup: self.sampler.workgroup,
            half_colour: self.sampler.half_colour,
            subgroup_size: self.subgroup_size(),
            jitter: self.raycast.jitter > 0.0,
            volume_buffer: volume.in_buffer,
            volume_neighbours: volume.neighbours,
            bricked: volume.bricked,
            streamed: volume.streamed(),
            atlas_pages: volume.atlas_pages,
            page_slots: volume.page_slots,
            allocate: self.sampler.allocation == crate::data::settings::Allocation::Score,
            voxel_bytes: volume.voxel_bytes,
            distances: self.wants_warp(),
            holes_first: self.wants_holes_first(),
            tile_order: self.tile_order(),
        }
    }

    /// What the sampler's rays are cast with: these keys as the framed renderer takes them.
    pub fn render(&self) -> RenderSettings {
        RenderSettings { image: self.image.clone(), raycast: self.raycast.clone(), seed: self.sampler.seed, aspect: self.aspect, brick_steps: false }
    }

    /// The ray-marching variant the sampler compiles.
    pub fn variant(&self) -> RaycastVariant {
        RaycastVariant::of(&self.raycast, false)
    }

    /// Image width and height in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.image.width, self.image.height)
    }

    /// Pixels of the image (saturating: an image too large for any device is refused by
    /// `check_device`, which counts in u64).
    pub fn pixels(&self) -> u32 {
        self.image.width.saturating_mul(self.image.height)
    }

    pub fn samples_per_iteration(&self) -> u32 {
        ((self.sampler.ratio * self.pixels() as f64).round() as u32).max(1)
    }

    pub fn tree_limits(&self) -> TreeLimits {
        let limits = self.limits.unwrap_or_else(|| TreeLimits::for_budget(self.image.width, self.image.height, self.sampler.leaves, self.samples_per_iteration()));
        TreeLimits { min_area: self.sampler.min_area.unwrap_or(limits.min_area), max_area: self.sampler.max_area.unwrap_or(limits.max_area), ..limits }
    }

    /// Lanes per subgroup the sampling kernel asks for; `None`: the device's choice.
    pub fn subgroup_size(&self) -> Option<u32> {
        (self.sampler.subgroup_size > 0).then_some(self.sampler.subgroup_size)
    }

    /// Whether the tree is used at all (random sampling ignores it).
    pub fn uses_tree(&self) -> bool {
        self.sampler.distribution != Distribution::Random
    }

    /// Checks the settings: each `[sampler]` key on its own, then what the keys ask of each
    /// other; the message names the key.
    pub fn check(&self) -> Result<(), SettingError> {
        let bad = |key, message: String| Err(SettingError::new(key, message));
        self.sampler.check_keys()?;
        let limits = self.tree_limits();
        if (self.sampler.min_area.is_some() || self.sampler.max_area.is_some()) && (limits.min_area == 0 || limits.min_area > limits.max_area) {
            return bad("sampler.min_area", format!("tile sizes {} ..= {} pixels: need 1 <= min_area <= max_area", limits.min_area, limits.max_area));
        }
        if self.sampler.predict && !self.uses_tree() {
            return bad("sampler.predict", "predictive tiling updates the 2-d tree, which random sampling does not keep: use tiles or coherent".into());
        }
        if !(1..=crate::frameless::reproject::MAX_WARP_SPAN).contains(&self.sampler.reproject_every) {
            return bad("sampler.reproject_every", format!("{}: use 1 (every change) ..= {}", self.sampler.reproject_every, crate::frameless::reproject::MAX_WARP_SPAN));
        }
        if self.sampler.reproject_every > 1 && !self.wants_warp() {
            return bad("sampler.reproject_every", format!("{}: it spaces the warps of reprojection and prediction, and neither is on (sampler.reproject, sampler.predict)", self.sampler.reproject_every));
        }
        if self.sampler.check_every > 0 && !self.uses_tree() {
            return bad("sampler.check_every", "the check verifies the 2-d tree, which random sampling does not keep: use tiles or coherent".into());
        }
        if self.sampler.allocation == Allocation::Score && self.sampler.distribution != Distribution::Coherent {
            return bad("sampler.allocation", format!("allocation by score shares coherent sampling's runs among the leaves: use distribution = \"coherent\" (not {})", self.sampler.distribution.name()));
        }
        if self.sampler.ratio_of == RatioOf::Covered && !self.uses_tree() {
            return bad("sampler.ratio_of", "the covered pixels are counted over the 2-d tree's leaves, which random sampling does not keep: use tiles or coherent".into());
        }
        if self.sampler.ratio_of == RatioOf::Covered && self.sampler.budget_ms > 0.0 {
            return bad("sampler.ratio_of", "a time budget (sampler.budget_ms) sets each iteration's sample count itself: use it or ratio_of = \"covered\", not both".into());
        }
        if self.sampler.temporal > 0.0 && !self.uses_tree() {
            return bad("sampler.temporal", "the temporal term scores the 2-d tree's tiles, which random sampling does not keep: use tiles or coherent".into());
        }
        self.reconstruction.filter.validate()?;
        if self.reconstruction.needs_tree() && !self.uses_tree() {
            return bad("filter.name", format!("filter {} reads the 2-d tree, which random sampling does not keep: use tiles or coherent", self.reconstruction.name()));
        }
        Ok(())
    }

    /// The samples' distances and the warp into a new view: for reprojection or prediction.
    pub fn wants_warp(&self) -> bool {
        self.sampler.reproject || self.sampler.predict
    }

    /// Whether the loop's image is made smaller than it is shown (the `upscale` stage).
    pub fn upscales(&self) -> bool {
        self.sampler.image_sample_distance > 1.0
    }

    /// These settings as the loop runs them: where the image is made smaller than it is shown,
    /// `raycast`'s size is the made image's (`upscale::made_size`), its rays spanning the shown
    /// image's field of view; otherwise the same.
    pub fn made(&self) -> FramelessSettings {
        if !self.upscales() {
            return self.clone();
        }
        let shown = self.size();
        let (width, height) = crate::framed::upscale::made_size(shown, self.sampler.image_sample_distance);
        let aspect = self.aspect.unwrap_or(shown.0 as f64 / shown.1.max(1) as f64);
        self.with(|made| {
            (made.image.width, made.image.height) = (width, height);
            made.aspect = Some(aspect);
        })
    }

    /// Whether coherent sampling goes to the holes first: reprojection makes them.
    pub fn wants_holes_first(&self) -> bool {
        self.sampler.holes_first && self.sampler.reproject && self.sampler.distribution == Distribution::Coherent
    }

    /// The tile order the sampling kernel compiles in (`auto` resolved; permuted wherever
    /// sampling is not coherent, which places no runs). Measured at equal samples, the camera
    /// turning (docs/findings.md): strata +0.5..+2.0 dB with pull_push, +0.1..+0.3 with age,
    /// as good with raw, the hit filter's gain after a shift and holes first's after a turn
    /// smaller.
    pub fn tile_order(&self) -> TileOrder {
        match self.sampler.tile_order {
            _ if self.sampler.distribution != Distribution::Coherent => TileOrder::Permuted,
            TileOrder::Auto if matches!(self.reconstruction.filter, Filter::PullPush | Filter::Age { .. }) && !self.wants_holes_first() => TileOrder::Strata,
            TileOrder::Auto => TileOrder::Permuted,
            order => order,
        }
    }

    /// The `gradients` stage: asked for, or read by the filter or the temporal score.
    pub fn wants_gradients(&self) -> bool {
        self.gradients || self.reconstruction.filter.needs_gradients() || self.sampler.temporal > 0.0
    }

    /// Per-leaf sample counts: asked for, or read by the filter (tree distributions only).
    pub fn wants_sample_counts(&self) -> bool {
        self.uses_tree() && (self.sample_counts || self.reconstruction.filter.needs_sample_counts())
    }

    /// The `leaf_map` stage: read by the filters that look up each pixel's leaf.
    pub fn wants_leaf_map(&self) -> bool {
        self.uses_tree() && self.reconstruction.needs_tree()
    }

    /// Hit states fed back into the leaves: read by the hit-check score or the hit filter.
    pub fn wants_hit_feedback(&self) -> bool {
        self.uses_tree() && (self.sampler.score == ScoreMode::WeightedHit || self.reconstruction.hit || self.sampler.ratio_of == RatioOf::Covered)
    }

    /// Bytes a pixel takes in each buffer that grows with the image, by buffer name: what
    /// limits the image size on a device (`check_device`).
    pub fn per_pixel_buffers(&self) -> Vec<(&'static str, u64)> {
        let depth = self.sampler.depth as u64;
        let mut buffers = vec![
            ("deep_buffer.colour", depth * crate::frameless::deep_buffer::colour_bytes(self.sampler.half_colour)),
            ("deep_buffer.meta", depth * crate::frameless::deep_buffer::META_BYTES),
            ("reconstruct.image", 16),
            ("deep_buffer.claim", 4),
        ];
        if self.sampler.depth > 1 {
            buffers.push(("deep_buffer.ring", 4));
        }
        if self.wants_gradients() {
            buffers.push(("deep_buffer.gradient", PixelGradient::BYTES));
        }
        if matches!(self.reconstruction.filter, crate::frameless::reconstruct::Filter::Gauss { .. }) {
            buffers.push(("reconstruct.gauss_rows", 32));
        }
        if self.wants_leaf_map() {
            buffers.push(("leaf_map.map", 4));
        }
        if self.wants_warp() {
            buffers.push(("deep_buffer.distance", depth * 4));
            buffers.extend([("reproject.claim", crate::frameless::reproject::CLAIM_BYTES), ("reproject.landing", depth * crate::frameless::reproject::LANDING_BYTES), ("reproject.landed_meta", crate::frameless::deep_buffer::META_BYTES), ("reproject.landed_distance", 4)]);
            buffers.push(("reproject.landed_colour", crate::frameless::deep_buffer::colour_bytes(self.sampler.half_colour)));
        }
        buffers
    }

    /// The most pixels an image may have on a device with these settings: every per-pixel
    /// buffer within maxStorageBufferRange, all of them within the device-local heap.
    pub fn max_pixels(&self, info: &crate::gpu::DeviceInfo) -> u64 {
        let buffers = self.per_pixel_buffers();
        let range = info.max_storage_buffer_range as u64;
        let by_range = buffers.iter().map(|(_, bytes)| range / bytes).min().unwrap_or(u64::MAX);
        let by_heap = info.device_local_heap_bytes / buffers.iter().map(|(_, bytes)| bytes).sum::<u64>().max(1);
        by_range.min(by_heap)
    }

    /// Where the image is made smaller than it is shown, checks that the shown one
    /// (`upscale.shown`, 16 bytes a pixel) fits one storage buffer (`check_device` sees the
    /// made image's buffers only, in `made` settings).
    pub fn check_shown_image(&self, info: &crate::gpu::DeviceInfo) -> Result<(), SettingError> {
        let (width, height) = (self.image.width, self.image.height);
        let bytes = width as u64 * height as u64 * 16;
        let range = info.max_storage_buffer_range as u64;
        if !self.upscales() || bytes <= range {
            return Ok(());
        }
        let mib = |bytes: u64| bytes as f64 / 1048576.0;
        Err(SettingError::new("image.width", format!("a {width}x{height} image shown upscaled needs {:.0} MiB for upscale.shown (16 bytes a pixel), above the device's maxStorageBufferRange of {:.0} MiB: use a smaller image", mib(bytes), mib(range))))
    }

    /// Checks that the image fits the device (`max_pixels`) before anything is allocated; the
    /// message names the buffer and the limit, the largest image that fits and what else helps.
    pub fn check_device(&self, info: &crate::gpu::DeviceInfo) -> Result<(), SettingError> {
        let pixels = self.image.width as u64 * self.image.height as u64;
        let most = self.max_pixels(info);
        if pixels <= most {
            return Ok(());
        }
        let mib = |bytes: u64| bytes as f64 / 1048576.0;
        let range = info.max_storage_buffer_range as u64;
        let (name, per_pixel) = self.per_pixel_buffers().into_iter().max_by_key(|(_, bytes)| *bytes).unwrap_or(("reconstruct.image", 16));
        let limit = if pixels * per_pixel > range {
            format!("{:.0} MiB for {name} ({per_pixel} bytes a pixel), above the device's maxStorageBufferRange of {:.0} MiB", mib(pixels * per_pixel), mib(range))
        } else {
            let total: u64 = self.per_pixel_buffers().iter().map(|(_, b)| b * pixels).sum();
            format!("{:.0} MiB of buffers, above the device-local heap of {:.0} MiB", mib(total), mib(info.device_local_heap_bytes))
        };
        let side = (most as f64).sqrt() as u64;
        let mut hints = String::new();
        if self.sampler.depth > 1 {
            hints += ", or a smaller sampler.depth";
        }
        if !self.sampler.half_colour {
            hints += ", or sampler.half_colour";
        }
        Err(SettingError::new(
            "image.width",
            format!("a {}x{} image at depth {} needs {limit}: at most {most} pixels with these settings (about {side}x{side}){hints}", self.image.width, self.image.height, self.sampler.depth),
        ))
    }

    /// The timing scopes one iteration records, in loop order.
    pub fn stages(&self) -> Vec<&'static str> {
        let mut stages = vec![];
        if self.wants_warp() {
            stages.push("reproject");
        }
        if self.sampler.predict {
            stages.push("predict");
        }
        if self.sampler.allocation == Allocation::Score {
            stages.push("allocate");
        }
        stages.push("sample");
        if self.wants_gradients() {
            stages.push("gradients");
        }
        if self.wants_leaf_map() {
            stages.push("leaf_map");
        }
        stages.push("reconstruct");
        if self.reconstruction.hit {
            stages.push("hit");
        }
        if self.upscales() {
            stages.push("upscale");
        }
        if self.uses_tree() {
            stages.extend(&STAGES[2..]);
        }
        if self.sampler.check_every > 0 {
            stages.push("check");
        }
        stages
    }
}

/// NaN or infinite values in what the loop keeps (`FramelessRenderer::health`): pixels of
/// the image, deep-buffer samples (any layer), pixel gradients and leaf scores.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Health {
    pub nan_pixels: u64,
    pub nan_samples: u64,
    pub nan_gradients: u64,
    pub nan_scores: u64,
}

impl Health {
    pub fn is_clean(&self) -> bool {
        *self == Health::default()
    }
}

/// The GPU state of an adaptive frameless renderer.
pub struct FramelessRenderer {
    ctx: Context,
    inputs: RayInputs,
    sample: Sample,
    gradients: Option<Gradients>,
    leaf_map: Option<LeafMap>,
    reconstruct: Reconstruct,
    assess: Assess,
    sort: RadixSort,
    condition: Condition,
    split_merge: SplitMerge,
    /// The `check` stage and the leaf sizes it accepts (only when asked for).
    check: Option<(Check, (u32, u32))>,
    /// The `reproject` stage (for reprojection or prediction).
    reproject: Option<Reproject>,
    /// The `allocate` stage (allocation by score only).
    allocate: Option<Allocate>,
    /// What the `predict` stage reconstructs what landed with (the raw filter).
    predict: Option<Reconstruct>,
    /// Iterations since the renderer was made (the check runs on every check_every-th).
    iterations_run: u64,
    deep: DeepBuffer,
    tree: TreeBuffers,
    sort_buffers: SortBuffers,
    leaf_samples: Buffer,
    coherence: Buffer,
    image: Buffer,
    /// The made image interpolated to the shown size (`sampler.image_sample_distance` > 1).
    upscale: Option<Upscale>,
    /// The covered pixels `assess` counts (word 0), and where the host reads them back
    /// (only for `ratio_of = "covered"`).
    covered: Buffer,
    covered_readback: Option<Buffer>,
    /// What the last iteration counted (`ratio_of = "covered"`).
    covered_pixels: Option<u32>,
    settings: FramelessSettings,
    limits: TreeLimits,
    iteration: u32,
    /// Iteration of the last camera change, and the camera since then.
    epoch: u32,
    /// Whether the deep buffer's claims may carry the next iteration's stamp (the counter was
    /// set): cleared before it samples.
    claims_stale: bool,
    /// Samples of the next iteration: the settings' ratio, or what a time budget set.
    samples: u32,
    camera: Option<Camera>,
    /// The views of the iterations since the last warp, oldest first (reprojection or
    /// prediction): the views the deep buffer's samples are in.
    warp_views: Vec<Camera>,
    /// Whether the last iteration's camera differed from the one before.
    camera_changed: bool,
    /// How far the image moved at the last camera change, pixels (`Camera::screen_motion`;
    /// pull_push only).
    motion_px: f64,
    /// What the stream of a streamed volume did after the last iteration.
    stream_step: Option<StreamStep>,
}

/// The samples of an iteration under `ratio_of = "covered"`: `ratio` x the `covered` pixels,
/// rounded, at least one a leaf (so that leaves known to miss still notice change) and at
/// most what the ratio gives the whole image.
pub fn covered_samples(ratio: f64, covered: u32, pixels: u32, leaves: u32) -> u32 {
    let most = ((ratio * pixels as f64).round() as u32).max(1);
    ((ratio * covered as f64).round() as u32).clamp(leaves.min(most), most)
}

impl FramelessRenderer {
    pub fn new(ctx: &Context, volume: Volume, tf: &TransferFunction, settings: FramelessSettings) -> Result<FramelessRenderer, Error> {
        settings.check().map_err(|e| Error::Settings(e.to_string()))?;
        settings.check_shown_image(ctx.info()).map_err(|e| Error::Settings(e.to_string()))?;
        // The loop runs at the made size; `upscale` brings its image to the shown one.
        let shown = (settings.image.width, settings.image.height);
        let settings = settings.made();
        settings.check_device(ctx.info()).map_err(|e| Error::Settings(e.to_string()))?;
        let (width, height) = (settings.image.width, settings.image.height);
        let tree_model = Tree::build(width, height, settings.sampler.leaves).map_err(Error::Settings)?;
        let inputs = RayInputs::new(ctx, volume, tf, settings.render())?;
        let leaves = settings.sampler.leaves;
        let check = match settings.sampler.check_every {
            0 => None,
            _ => {
                // What a leaf's area may be: what the initial tiling has, or what splits and
                // merges within the limits make.
                let limits = settings.tree_limits();
                let areas = tree_model.leaves.iter().map(|&slot| crate::frameless::tree::area(tree_model.nodes[slot as usize].bounds));
                let (smallest, largest) = areas.fold((u32::MAX, 0), |(lo, hi), a| (lo.min(a), hi.max(a)));
                Some((Check::new(ctx, leaves)?, (smallest.min(limits.min_area), largest.max(limits.max_area))))
            }
        };
        let image = Buffer::new(ctx, "reconstruct.image", width as u64 * height as u64 * 16, BufferUsage::Storage)?;
        Ok(FramelessRenderer {
            ctx: ctx.clone(),
            sample: Sample::new(ctx, settings.sample_variant(&inputs.volume_gpu))?,
            gradients: if settings.wants_gradients() { Some(Gradients::new(ctx, settings.sampler.depth, settings.sampler.half_colour)?) } else { None },
            leaf_map: if settings.wants_leaf_map() { Some(LeafMap::new(ctx, width, height)?) } else { None },
            reconstruct: Reconstruct::new(ctx, width, height, settings.sampler.depth, settings.sampler.half_colour, settings.reconstruction)?,
            assess: Assess::new(ctx, settings.sampler.score, settings.sampler.temporal, settings.sampler.ratio_of == RatioOf::Covered, inputs.volume_gpu.streamed())?,
            sort: RadixSort::new(ctx)?,
            condition: Condition::new(ctx)?,
            split_merge: SplitMerge::new(ctx)?,
            check,
            allocate: if settings.sampler.allocation == Allocation::Score { Some(Allocate::new(ctx, leaves)?) } else { None },
            reproject: if settings.wants_warp() { Some(Reproject::new(ctx, width, height, settings.sampler.depth, settings.sampler.half_colour, settings.sampler.reproject_every)?) } else { None },
            predict: if settings.sampler.predict { Some(Reconstruct::new(ctx, width, height, 1, settings.sampler.half_colour, Reconstruction { filter: crate::frameless::reconstruct::Filter::Raw, hit: false })?) } else { None },
            iterations_run: 0,
            deep: DeepBuffer::new(ctx, width, height, settings.sampler.depth, DeepParts { gradients: settings.wants_gradients(), half: settings.sampler.half_colour, distances: settings.wants_warp(), claims: true })?,
            tree: TreeBuffers::new(ctx, &tree_model)?,
            sort_buffers: SortBuffers::new(ctx, "sort", leaves)?,
            leaf_samples: Buffer::new(ctx, "tree.leaf_samples", leaves as u64 * 4, BufferUsage::Storage)?,
            coherence: Buffer::new(ctx, "sample.coherence", if settings.sampler.count_steps { CoherenceStats::BYTES } else { 4 }, BufferUsage::Storage)?,
            upscale: if settings.upscales() { Some(Upscale::new(ctx, &image, (width, height), shown)?) } else { None },
            image,
            covered: Buffer::new(ctx, "assess.covered", 4, BufferUsage::Storage)?,
            covered_readback: if settings.sampler.ratio_of == RatioOf::Covered { Some(Buffer::new(ctx, "assess.covered.readback", 4, BufferUsage::Readback)?) } else { None },
            covered_pixels: None,
            limits: settings.tree_limits(),
            settings,
            inputs,
            iteration: 0,
            epoch: 0,
            claims_stale: false,
            samples: 0,
            camera: None,
            warp_views: Vec::new(),
            camera_changed: false,
            motion_px: 0.0,
            stream_step: None,
        })
    }

    /// One iteration of the loop for `camera`; returns the GPU time of each stage.
    pub fn iterate(&mut self, camera: &Camera) -> Result<StageTimes, Error> {
        // A changed camera: the samples so far were taken in the previous view (reprojected
        // from it when asked for).
        let mut moved = false;
        // How far the view's content moved since the views warped from, in pixels (what
        // predictive tiling scales with).
        let mut screen_motion = 0.0;
        // How far the image moves between two cameras (`Camera::screen_motion`).
        let half = glam::DVec3::from_array(self.inputs.volume.world_size()) / 2.0;
        let (width, height) = (self.settings.image.width, self.settings.image.height);
        let image_motion = |from: &Camera, to: &Camera| from.screen_motion(to, half, width, height);
        if let Some(reproject) = &mut self.reproject {
            // The samples are in the views of the iterations since the last warp: warped when
            // one differs from this one, and `reproject_every` of them have passed, or the
            // camera starts or stops moving (a single change at once).
            let pending = self.warp_views.iter().any(|v| v != camera);
            let changed = self.camera.is_some_and(|c| c != *camera);
            if pending && (self.warp_views.len() as u32 >= self.settings.sampler.reproject_every || changed != self.camera_changed) {
                let previous = self.warp_views.iter().rev().map(|v| self.inputs.params(v)).collect::<Result<Vec<_>, _>>()?;
                reproject.set_views(&previous, &self.inputs.params(camera)?)?;
                moved = true;
                if self.predict.is_some() {
                    screen_motion = image_motion(&self.warp_views[0], camera);
                }
            }
            if moved || !pending {
                self.warp_views.clear();
            }
            self.warp_views.push(*camera);
            self.camera_changed = changed;
        }
        if self.camera != Some(*camera) {
            // What pull_push weighs its stale samples by.
            if let (Some(previous), crate::frameless::reconstruct::Filter::PullPush) = (self.camera, self.settings.reconstruction.filter) {
                self.motion_px = image_motion(&previous, camera);
            }
            self.inputs.set_camera(camera)?;
            self.camera = Some(*camera);
            self.epoch = self.iteration;
        }
        let s = &self.settings;
        let iteration = self.iteration;
        let samples = if self.samples > 0 { self.samples } else { s.samples_per_iteration() };
        let width = s.image.width;
        // The current samples to a pixel once this iteration's are in (all of them since the
        // camera last changed), against which pull_push weighs the stale ones.
        let density = samples as f64 * (iteration.wrapping_sub(self.epoch) as f64 + 1.0) / (width as f64 * s.image.height as f64);
        let stale_scale = crate::frameless::reconstruct::stale_scale_for(self.motion_px, density);
        let frame = FilterFrame { iteration, epoch: self.epoch, background: s.image.background.0.map(|c| c as f32), width, height: s.image.height, stale_scale };
        let uses_tree = s.uses_tree();
        let sample_bindings = SampleBindings {
            params: &self.inputs.params_buffer,
            volume: &self.inputs.volume_gpu.image,
            lut: &self.inputs.lut_buffer,
            cell_empty: &self.inputs.cell_empty,
            tree: &self.tree,
            deep: &self.deep,
            leaf_samples: &self.leaf_samples,
            coherence: &self.coherence,
            words: &self.inputs.volume_gpu.words,
            brick_slots: &self.inputs.volume_gpu.brick_slots,
            brick_marks: &self.inputs.volume_gpu.brick_marks,
            pages: &self.inputs.volume_gpu.pages,
            run_start: self.allocate.as_ref().map_or(&self.tree.leaves, |a| &a.run_start),
        };
        let mut r = Recorder::new(&self.ctx, "frameless iteration")?;
        // The bricks the last iteration found missing (a streamed volume).
        let stream = self.inputs.volume_gpu.stream.as_ref();
        if let Some(stream) = stream {
            stream.record_upload(&mut r, self.inputs.volume_gpu.atlas());
        }
        // A new view: with per-view hit states its samples classify every leaf again.
        let new_hit_states = s.sampler.hit_states == HitStates::PerView && self.epoch == iteration;
        if let (true, Some(reproject)) = (moved, &self.reproject) {
            r.scope("reproject", |r| {
                reproject.record_warp(r, &self.deep, iteration);
                if s.sampler.reproject {
                    reproject.record_apply(r, &self.deep);
                }
            });
            if let Some(predict) = &self.predict {
                // The tree toward the new view before it is sampled, scored on what landed: as
                // many updates, with as many pairs, as the move calls for.
                let (rounds, limits) = self.limits.for_motion(screen_motion, width, s.image.height, s.sampler.leaves);
                r.scope("predict", |r| {
                    predict.record(r, &reproject.landed, &self.tree, &self.leaf_samples, None, &self.image, frame);
                    for _ in 0..rounds {
                        self.assess.record(r, &self.tree, &self.image, &self.deep.gradient, width, iteration, s.sampler.assess_budget, &self.sort_buffers, &self.covered);
                        self.sort.record(r, &self.sort_buffers, self.tree.leaf_count, SortPath::Auto);
                        self.condition.record(r, &self.tree, &self.sort_buffers, &limits);
                        self.split_merge.record(r, &self.tree);
                    }
                });
            }
        }
        if let Some(allocate) = &self.allocate {
            let runs = crate::frameless::allocate::runs_of(samples, s.sampler.workgroup, self.sample.layout.delivered());
            r.scope("allocate", |r| allocate.record(r, &self.tree, runs, iteration));
        }
        r.scope("sample", |r| self.sample.record(r, &sample_bindings, iteration, samples, s.sampler.seed, new_hit_states, self.claims_stale));
        if let Some(gradients) = &self.gradients {
            r.scope("gradients", |r| gradients.record(r, &self.deep, width, s.image.height, iteration));
        }
        if let Some(leaf_map) = &self.leaf_map {
            r.scope("leaf_map", |r| leaf_map.record(r, &self.tree));
        }
        let map = self.leaf_map.as_ref().map(|m| &m.map);
        r.scope("reconstruct", |r| self.reconstruct.record(r, &self.deep, &self.tree, &self.leaf_samples, map, &self.image, frame));
        if let (true, Some(map)) = (s.reconstruction.hit, map) {
            r.scope("hit", |r| self.reconstruct.record_hit(r, &self.tree, map, &self.image, frame));
        }
        if let Some(upscale) = &self.upscale {
            r.scope("upscale", |r| upscale.record(r, &self.image));
        }
        if uses_tree {
            r.scope("assess", |r| {
                if self.covered_readback.is_some() {
                    r.fill_buffer(&self.covered, 0);
                }
                self.assess.record(r, &self.tree, &self.image, &self.deep.gradient, width, iteration, s.sampler.assess_budget, &self.sort_buffers, &self.covered)
            });
            r.scope("sort", |r| self.sort.record(r, &self.sort_buffers, self.tree.leaf_count, SortPath::Auto));
            r.scope("condition", |r| self.condition.record(r, &self.tree, &self.sort_buffers, &self.limits));
            r.scope("split_merge", |r| self.split_merge.record(r, &self.tree));
        }
        let check = self.check.as_ref().filter(|_| (self.iterations_run + 1) % s.sampler.check_every as u64 == 0);
        if let Some((check, (min_area, max_area))) = check {
            r.scope("check", |r| check.record(r, &self.tree, &self.tree.leaf_score, width, s.image.height, *min_area, *max_area));
        }
        if let Some(readback) = &self.covered_readback {
            r.copy_buffer(&self.covered, readback, 4);
        }
        if let Some(stream) = stream {
            stream.record_marks(&mut r, &self.inputs.volume_gpu.brick_marks);
        }
        let times = r.submit()?;
        if let Some(stream) = &mut self.inputs.volume_gpu.stream {
            self.stream_step = Some(stream.step(&self.inputs.volume)?);
        }
        if let Some(readback) = &self.covered_readback {
            let pixels: u32 = bytemuck::pod_read_unaligned(&readback.read()?[..4]);
            self.covered_pixels = Some(pixels);
            self.samples = covered_samples(s.sampler.ratio, pixels, s.pixels(), s.sampler.leaves);
        }
        self.iteration = self.iteration.wrapping_add(1);
        self.iterations_run += 1;
        self.claims_stale = false;
        if let Some((check, _)) = check {
            if let Some(broken) = check.report(&self.ctx)?.describe() {
                return Err(Error::BrokenTree { iteration, problem: broken });
            }
        }
        Ok(times)
    }

    /// What the stream did after the last iteration (none unless the volume is streamed):
    /// the bricks its samples missed and how many came in for the next.
    pub fn stream_step(&self) -> Option<StreamStep> {
        self.stream_step
    }

    /// Whether the volume's bricks are streamed in (`stream`).
    pub fn streamed(&self) -> bool {
        self.inputs.volume_gpu.streamed()
    }

    /// How many times the `check` stage has run (all passed: a failure is an error).
    pub fn checks_run(&self) -> u64 {
        match self.settings.sampler.check_every {
            0 => 0,
            every => self.iterations_run / every as u64,
        }
    }

    /// The image as shown (a readback: for output, never inside the loop): the reconstructed
    /// one, upscaled where it is made smaller (`shown_size`).
    pub fn image(&self) -> Result<Vec<[f32; 4]>, Error> {
        let (width, height) = self.shown_size();
        let buffer = self.upscale.as_ref().map_or(&self.image, |u| &u.shown);
        Ok(bytemuck::pod_collect_to_vec(&buffer.download(&self.ctx)?[..width as usize * height as usize * 16]))
    }

    /// The reconstructed image at the size the loop makes it (`settings().raycast`; a
    /// readback, for tests).
    pub fn made_image(&self) -> Result<Vec<[f32; 4]>, Error> {
        let pixels = self.settings.pixels() as usize;
        Ok(bytemuck::pod_collect_to_vec(&self.image.download(&self.ctx)?[..pixels * 16]))
    }

    /// The size `image` has: the settings' image size as given, before `made` (where the
    /// loop's image is made smaller, `settings()` holds the made size).
    pub fn shown_size(&self) -> (u32, u32) {
        self.upscale.as_ref().map_or((self.settings.image.width, self.settings.image.height), |u| u.shown_size())
    }

    /// What the viewer's `display` stage reads: the image of the last iteration and the
    /// deep buffer and tree behind it. Where the image is made smaller than it is shown
    /// (`upscale`), the shown image, unless `overlay` draws the tiles or the ages, which are of
    /// the made image's pixels: then the made one (scaled by `display`, nearest).
    pub fn display_inputs(&self, overlay: u32) -> crate::frameless::display::DisplayInputs<'_> {
        let per_pixel = overlay & (crate::frameless::display::TILES_BY_STATE | crate::frameless::display::TILES_BY_SCORE | crate::frameless::display::AGE_HEAT) != 0;
        let (image, (width, height)) = match &self.upscale {
            Some(upscale) if !per_pixel => (&upscale.shown, upscale.shown_size()),
            _ => (&self.image, (self.settings.image.width, self.settings.image.height)),
        };
        crate::frameless::display::DisplayInputs {
            image,
            deep_meta: &self.deep.meta,
            ring: &self.deep.ring,
            nodes: &self.tree.nodes,
            header: &self.tree.header,
            leaf_state: &self.tree.leaf_state,
            leaf_rank: &self.tree.leaf_rank,
            width,
            height,
            depth: self.settings.sampler.depth,
            leaf_count: self.settings.sampler.leaves,
            iteration: self.iteration.wrapping_sub(1),
            background: self.settings.image.background.0.map(|c| c as f32),
        }
    }

    /// The tree as it is on the GPU now (a readback).
    pub fn tree(&self) -> Result<Tree, Error> {
        Ok(self.tree.download(&self.ctx, self.settings.image.width, self.settings.image.height)?.0)
    }

    /// The tree as it is on the GPU now and the merge-and-split pairs carried out since it was
    /// built, by the loop and by predictive tiling (wrapping; a readback).
    pub fn tree_and_pairs_made(&self) -> Result<(Tree, u32), Error> {
        let (tree, header) = self.tree.download(&self.ctx, self.settings.image.width, self.settings.image.height)?;
        Ok((tree, header.pairs_made))
    }

    /// How the device lays the sampling kernel's workgroups out in subgroups (probed).
    pub fn subgroup_layout(&self) -> &crate::measure::subgroups::SubgroupLayout {
        &self.sample.layout
    }

    /// The sampler's SIMD utilisation in the last iteration (a readback; `None` unless
    /// `coherence` is on).
    pub fn coherence(&self) -> Result<Option<CoherenceStats>, Error> {
        if !self.settings.sampler.count_steps {
            return Ok(None);
        }
        let words: Vec<u32> = bytemuck::pod_collect_to_vec(&self.coherence.download(&self.ctx)?[..CoherenceStats::BYTES as usize]);
        Ok(Some(CoherenceStats::from_words(&words)))
    }

    /// Per-leaf sample counts of the last iteration (zeros unless `sample_counts`).
    pub fn leaf_samples(&self) -> Result<Vec<u32>, Error> {
        Ok(bytemuck::pod_collect_to_vec(&self.leaf_samples.download(&self.ctx)?[..self.settings.sampler.leaves as usize * 4]))
    }

    /// The deep buffer's meta words (iteration, packed offset) of every layer (a readback).
    pub fn deep_meta(&self) -> Result<Vec<[u32; 2]>, Error> {
        let n = (self.deep.pixels * self.deep.depth) as usize;
        Ok(bytemuck::pod_collect_to_vec(&self.deep.meta.download(&self.ctx)?[..n * 8]))
    }

    /// The deep buffer's colours of every layer (a readback; f16 colours widened).
    pub fn deep_colour(&self) -> Result<Vec<[f32; 4]>, Error> {
        let n = (self.deep.pixels * self.deep.depth) as usize;
        let bytes = self.deep.colour.download(&self.ctx)?;
        if self.deep.half {
            let halves: Vec<u16> = bytemuck::pod_collect_to_vec(&bytes[..n * 8]);
            return Ok(halves.chunks_exact(4).map(|h| [0, 1, 2, 3].map(|c| crate::frameless::deep_buffer::f16_to_f32(h[c]))).collect());
        }
        Ok(bytemuck::pod_collect_to_vec(&bytes[..n * 16]))
    }

    /// The `gradients` stage's record of every pixel (a readback; zeros unless gradients
    /// are on).
    pub fn deep_gradient(&self) -> Result<Vec<PixelGradient>, Error> {
        let n = self.deep.pixels as usize;
        if !self.settings.wants_gradients() {
            return Ok(vec![PixelGradient::default(); n]);
        }
        Ok(bytemuck::pod_collect_to_vec(&self.deep.gradient.download(&self.ctx)?[..n * PixelGradient::BYTES as usize]))
    }

    /// The newest layer of every pixel (all 0 at depth 1; a readback).
    pub fn deep_ring(&self) -> Result<Vec<u32>, Error> {
        if self.deep.depth == 1 {
            return Ok(vec![0; self.deep.pixels as usize]);
        }
        Ok(bytemuck::pod_collect_to_vec(&self.deep.ring.download(&self.ctx)?[..self.deep.pixels as usize * 4]))
    }

    /// Every sample's distance from the eye (a readback; zeros unless reprojecting).
    pub fn deep_distance(&self) -> Result<Vec<f32>, Error> {
        let n = (self.deep.pixels * self.deep.depth) as usize;
        if !self.settings.wants_warp() {
            return Ok(vec![0.0; n]);
        }
        Ok(bytemuck::pod_collect_to_vec(&self.deep.distance.download(&self.ctx)?[..n * 4]))
    }

    /// The leaves' scores of the last `assess` (a readback; by leaf position).
    pub fn leaf_scores(&self) -> Result<Vec<f32>, Error> {
        Ok(bytemuck::pod_collect_to_vec(&self.tree.leaf_score.download(&self.ctx)?[..self.settings.sampler.leaves as usize * 4]))
    }

    /// Counts the NaN or infinite values in everything the loop keeps (a readback of the
    /// image, the deep buffer, the gradients and the tree's scores: for tests and reports).
    pub fn health(&self) -> Result<Health, Error> {
        let bad4 = |values: &[[f32; 4]]| values.iter().filter(|v| v.iter().any(|c| !c.is_finite())).count() as u64;
        Ok(Health {
            nan_pixels: bad4(&self.image()?),
            nan_samples: bad4(&self.deep_colour()?),
            nan_gradients: self.deep_gradient()?.iter().filter(|g| g.g.iter().any(|c| !c.is_finite())).count() as u64,
            nan_scores: if self.settings.uses_tree() { self.leaf_scores()?.iter().filter(|s| !s.is_finite()).count() as u64 } else { 0 },
        })
    }

    /// Takes `samples` samples from the next iteration on (a time budget's choice; at least 1,
    /// at most 16 a pixel), instead of the settings' ratio.
    pub fn set_samples(&mut self, samples: u32) {
        self.samples = samples.clamp(1, self.settings.pixels().saturating_mul(16).max(1));
    }

    /// The first run of each leaf the last `allocate` wrote (allocation by score; `None`
    /// otherwise): a readback.
    pub fn run_starts(&self) -> Result<Option<Vec<u32>>, Error> {
        match &self.allocate {
            Some(a) => Ok(Some(bytemuck::pod_collect_to_vec(&a.run_start.download(&self.ctx)?[..(self.settings.sampler.leaves as usize + 1) * 4]))),
            None => Ok(None),
        }
    }

    /// The pixels the last iteration found covered (`ratio_of = "covered"`; `None` otherwise
    /// and before the first iteration).
    pub fn covered_pixels(&self) -> Option<u32> {
        self.covered_pixels
    }

    /// Samples the next iteration takes.
    pub fn samples(&self) -> u32 {
        if self.samples > 0 { self.samples } else { self.settings.samples_per_iteration() }
    }

    /// The settings the loop runs (`FramelessSettings::made`: where the image is made smaller
    /// than it is shown, `raycast` holds the made size; `shown_size` the shown one).
    pub fn settings(&self) -> &FramelessSettings {
        &self.settings
    }

    pub fn iteration(&self) -> u32 {
        self.iteration
    }

    /// Starts the iteration counter at `iteration` (to exercise its wrap-around).
    pub fn set_iteration(&mut self, iteration: u32) {
        self.iteration = iteration;
        self.epoch = iteration;
        // The claims so far may carry this iteration's stamp.
        self.claims_stale = true;
    }

    pub fn inputs(&self) -> &RayInputs {
        &self.inputs
    }

    /// The tie rotation `assess` used in the iteration just run.
    pub fn last_tie_rotation(&self) -> u32 {
        tie_rotation(self.iteration.wrapping_sub(1), self.settings.sampler.leaves)
    }
}
