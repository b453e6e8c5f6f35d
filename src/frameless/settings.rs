//! `FramelessSettings`: everything that decides what one iteration does (the scene's
//! `[image]`, `[raycast]` and `[sampler]` keys as they are declared, the filter, what the
//! evaluation adds), and what follows from them: the stages dispatched, the effects compiled in,
//! the buffers an image needs and whether a device holds them.

use crate::data::settings::{Allocation, ImageSettings, RaycastSettings, RatioOf, SamplerSettings, SceneSettings, TileOrder};
use crate::framed::raycast::{RaycastVariant, RenderSettings};
use crate::frameless::gradients::PixelGradient;
use crate::frameless::reconstruct::{Filter, Reconstruction};
use crate::frameless::sample::{Distribution, SampleVariant};
use crate::frameless::tree::{ScoreMode, TreeLimits};
use crate::SettingError;

/// Stage names in loop order, as they appear in every timing table.
pub const STAGES: [&str; 6] = ["sample", "reconstruct", "assess", "sort", "condition", "split_merge"];

/// Everything that decides what one iteration does.
#[derive(Clone, Debug)]
pub struct FramelessSettings {
    /// The scene's `[image]`, `[raycast]` and `[sampler]` keys as `settings::sections`
    /// declares them (`image.width` is `settings.image.width`).
    pub image: ImageSettings,
    /// `[raycast]`.
    pub raycast: RaycastSettings,
    /// `[sampler]`.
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
            model_lanes: self.sampler.model_lanes,
            shared: false,
        }
    }

    /// What the sampler's rays are cast with: these keys as the framed renderer takes them.
    pub fn render(&self) -> RenderSettings {
        RenderSettings { image: self.image.clone(), raycast: self.raycast.clone(), seed: self.sampler.seed, aspect: self.aspect, brick_steps: false, part: None }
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

    /// The ratio's samples an iteration (at least one).
    pub fn samples_per_iteration(&self) -> u32 {
        ((self.sampler.ratio * self.pixels() as f64).round() as u32).max(1)
    }

    /// The most samples an iteration can take: 16 a pixel (the largest ratio, and the time
    /// budget's ceiling).
    pub fn max_samples(&self) -> u32 {
        self.pixels().saturating_mul(16)
    }

    /// The tree's size limits and operations an iteration.
    pub fn tree_limits(&self) -> TreeLimits {
        let limits = self.limits.unwrap_or_else(|| TreeLimits::for_budget(self.image.width, self.image.height, self.sampler.leaves, self.samples_per_iteration()));
        TreeLimits { min_area: self.sampler.min_area.unwrap_or(limits.min_area), max_area: self.sampler.max_area.unwrap_or(limits.max_area), ..limits }
    }

    /// Lanes per subgroup the sampling kernel asks for; `None`: the device's choice.
    pub fn subgroup_size(&self) -> Option<u32> {
        (self.sampler.subgroup_size > 0).then_some(self.sampler.subgroup_size)
    }

    /// Whether iteration `iteration` replays its rays for lines (`model_lines`, every
    /// `model_lines_every`).
    pub fn replays_lines(&self, iteration: u32) -> bool {
        self.sampler.model_lines && iteration % self.sampler.model_lines_every.max(1) == 0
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
        if self.sampler.model_lanes > self.sampler.workgroup {
            return bad("sampler.model_lanes", format!("warps of {} lanes in workgroups of {} invocations: a warp never spans two workgroups (use at most sampler.workgroup)", self.sampler.model_lanes, self.sampler.workgroup));
        }
        if self.sampler.model_lines && !(1..=crate::frameless::model_lines::MODEL_GROUP).contains(&self.sampler.model_lanes) {
            return bad("sampler.model_lines", format!("modelled lines count the warps of sampler.model_lanes: set it to a power of two up to {} (not {})", crate::frameless::model_lines::MODEL_GROUP, self.sampler.model_lanes));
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
        if self.sampler.model_lanes > 0 {
            // Each invocation's steps, pixel and offset, for as many samples as an iteration may take
            // (16 a pixel: `max_samples`).
            buffers.push(("model_warps.invocations", 16 * crate::frameless::model_warps::INVOCATION_BYTES));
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
        if self.sampler.model_lanes > 0 {
            stages.push("model_warps");
        }
        if self.sampler.model_lines {
            stages.push("model_lines");
        }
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


#[cfg(test)]
mod tests {
    use super::*;

    /// Modelled warps hold each invocation's steps and pixel for the most samples an iteration
    /// may take: the device check counts that buffer, so a too large image is refused naming
    /// it rather than failing its allocation.
    #[test]
    fn modelled_warps_are_counted_among_the_buffers_a_pixel_needs() {
        let off = FramelessSettings::default();
        let on = off.with(|c| c.sampler.model_lanes = 32);
        assert!(!off.per_pixel_buffers().iter().any(|(name, _)| *name == "model_warps.invocations"));
        let bytes = on.per_pixel_buffers().iter().find(|(name, _)| *name == "model_warps.invocations").map(|b| b.1);
        assert_eq!(bytes, Some(on.max_samples() as u64 / on.pixels() as u64 * crate::frameless::model_warps::INVOCATION_BYTES));
    }
}
