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
//! with no host readback inside it (the stage timestamps aside). A sort-first rank
//! (`distributed::sort_first`) runs the same two halves apart: `sample_share` records the
//! front up to `sample` and reads its samples back, the display rank's `finish_share` records
//! `gather` (the other ranks' samples into its deep buffer) and then the back from `gradients`
//! on (`record_sampling`, `record_image`).


pub mod allocate;
pub mod assess;
pub mod budget;
pub mod check;
pub mod condition;
pub mod deep_buffer;
pub mod display;
pub mod gather;
pub mod gradients;
pub mod leaf_map;
pub mod model_lines;
pub mod model_warps;
pub mod reconstruct;
mod readback;
pub mod reproject;
pub mod sample;
pub mod seed;
pub mod settings;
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
use crate::frameless::gradients::Gradients;
use crate::frameless::leaf_map::LeafMap;
use crate::frameless::model_lines::ModelLines;
use crate::frameless::model_warps::ModelWarps;
use crate::frameless::reconstruct::{FilterFrame, Reconstruct, Reconstruction};
use crate::framed::render::RayInputs;
use crate::frameless::reproject::Reproject;
use crate::frameless::sample::{CoherenceStats, Sample, SampleBindings};
use crate::data::settings::{Allocation, RatioOf};
use crate::frameless::allocate::Allocate;
use crate::frameless::budget::SampleBudget;
use crate::frameless::sort::{RadixSort, SortBuffers, SortPath};
use crate::frameless::split_merge::SplitMerge;
use crate::data::transfer::TransferFunction;
use crate::frameless::tree::{HitStates, Tree, TreeBuffers, TreeLimits};
use crate::data::volume::Volume;
use crate::Error;

pub use readback::Health;
pub use settings::{FramelessSettings, STAGES};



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
    /// Modelled warps (`sampler.model_lanes` > 0).
    model_warps: Option<ModelWarps>,
    model_lines: Option<ModelLines>,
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
    /// The time budget (`sampler.budget_ms` > 0): each iteration's sample count follows from
    /// the GPU time of the last.
    budget: Option<SampleBudget>,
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
    /// The `seed` stage, built when the renderer is first seeded (`seed`).
    seed: Option<crate::frameless::seed::Seed>,
    /// Sort-first: what a rank's share of an iteration needs (`new_shared`).
    share: Option<Share>,
    /// Sort-first: the iteration begun by `sample_share`, ended by `finish_share` or `skip_image`.
    pending: Option<Plan>,
}

/// What an iteration decided before it recorded anything (`FramelessRenderer::begin`).
#[derive(Clone, Copy, Debug)]
struct Plan {
    iteration: u32,
    samples: u32,
    frame: FilterFrame,
    /// The samples were warped toward this view (reprojection or prediction).
    moved: bool,
    /// How far the view's content moved since the views warped from, pixels (prediction).
    screen_motion: f64,
    /// The leaves' hit states start again (a new view with per-view hit states).
    new_hit_states: bool,
    /// The `check` stage runs in this iteration.
    check: bool,
}

/// A sort-first rank's buffers (`distributed::sort_first`): the leaves it samples, the list its
/// `sample` stage fills and where the host reads it and the leaves' feedback, and on the
/// display rank the `gather` stage with the other ranks' samples.
struct Share {
    /// Per leaf position 1 where this rank samples the leaf.
    owned: Buffer,
    /// Coherent sampling: the owned leaves' runs (`RunShares::owned_runs`).
    owned_runs: Buffer,
    /// `sample`'s list: a count, then `ListedSample`s (at most the iteration's samples).
    list: Buffer,
    list_readback: Buffer,
    /// The hit states, then the sample counts, per leaf position.
    leaves_readback: Buffer,
    /// The other ranks' samples (the display rank's `gather`).
    incoming: Buffer,
    gather: crate::frameless::gather::Gather,
    /// The most samples an iteration takes (the list's capacity).
    capacity: u32,
}

/// What one rank took in its share of a sort-first iteration (`FramelessRenderer::sample_share`).
#[derive(Clone, Debug, Default)]
pub struct Taken {
    /// The samples it stored, as its `sample` stage listed them.
    pub listed: Vec<crate::frameless::gather::ListedSample>,
    /// Per leaf position, the hit state after its samples (what the tree held for the leaves
    /// of others).
    pub leaf_state: Vec<u32>,
    /// Per leaf position, the samples it took in the iteration (0 for the leaves of others;
    /// kept only where a filter reads them).
    pub leaf_samples: Vec<u32>,
    /// The GPU time of its stages.
    pub times: StageTimes,
}

/// The samples of an iteration under `ratio_of = "covered"`: `ratio` x the `covered` pixels,
/// rounded, at least one a leaf (so that leaves known to miss still notice change) and at
/// most what the ratio gives the whole image.
pub fn covered_samples(ratio: f64, covered: u32, pixels: u32, leaves: u32) -> u32 {
    let most = ((ratio * pixels as f64).round() as u32).max(1);
    ((ratio * covered as f64).round() as u32).clamp(leaves.min(most), most)
}

impl FramelessRenderer {
    /// A renderer of `volume` through `tf` with `settings`, checked against the settings' own rules and the device's limits before anything is allocated.
    pub fn new(ctx: &Context, volume: Volume, tf: &TransferFunction, settings: FramelessSettings) -> Result<FramelessRenderer, Error> {
        FramelessRenderer::build(ctx, volume, tf, settings, false)
    }

    /// A renderer for one rank of a sort-first run (`distributed::sort_first`): its `sample`
    /// stage samples only the leaves `sample_share` is given and lists what it stored; the
    /// display rank gathers the others' lists (`finish_share`). Refused for what would make a
    /// rank's samples differ from the single renderer's or depend on another rank's: random
    /// sampling (no tiles to own), reprojection and prediction (a warp moves samples between
    /// tiles), allocation by score, a time budget and the covered ratio (the display rank's
    /// figures), modelled warps and a streamed volume.
    pub fn new_shared(ctx: &Context, volume: Volume, tf: &TransferFunction, settings: FramelessSettings) -> Result<FramelessRenderer, Error> {
        let refuse = |what: &str| Err(Error::Settings(format!("sort-first does not take {what}")));
        let sampler = &settings.sampler;
        if !settings.uses_tree() {
            return refuse("random sampling (distribution = \"random\" has no tiles to share among ranks)");
        }
        if settings.wants_warp() {
            return refuse("reprojection or prediction (a warp moves samples between the ranks' tiles)");
        }
        if sampler.allocation == Allocation::Score {
            return refuse("allocation by score (allocation = \"equal\" only)");
        }
        if sampler.budget_ms > 0.0 || sampler.ratio_of == RatioOf::Covered {
            return refuse("a time budget or ratio_of = \"covered\" (every rank takes the ratio's samples of the whole image)");
        }
        if sampler.model_lanes > 0 {
            return refuse("modelled warps (model_lanes = 0)");
        }
        let renderer = FramelessRenderer::build(ctx, volume, tf, settings, true)?;
        if renderer.streamed() {
            return refuse("a streamed volume (every rank holds the whole volume)");
        }
        Ok(renderer)
    }

    fn build(ctx: &Context, volume: Volume, tf: &TransferFunction, settings: FramelessSettings, shared: bool) -> Result<FramelessRenderer, Error> {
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
        let budget = (settings.sampler.budget_ms > 0.0).then(|| SampleBudget::new(settings.sampler.budget_ms, settings.samples_per_iteration(), 1, settings.max_samples()));
        let share = match shared {
            false => None,
            true => {
                let capacity = settings.samples_per_iteration();
                let list_bytes = (crate::frameless::gather::LIST_HEADER_BYTES + capacity as usize * crate::frameless::gather::LISTED_BYTES) as u64;
                Some(Share {
                    owned: Buffer::new(ctx, "share.owned", leaves as u64 * 4, BufferUsage::Storage)?,
                    // A run holds at least one live sample.
                    owned_runs: Buffer::new(ctx, "share.owned_runs", capacity as u64 * 4, BufferUsage::Storage)?,
                    list: Buffer::new(ctx, "share.list", list_bytes, BufferUsage::Storage)?,
                    list_readback: Buffer::new(ctx, "share.list.readback", list_bytes, BufferUsage::Readback)?,
                    leaves_readback: Buffer::new(ctx, "share.leaves.readback", leaves as u64 * 8, BufferUsage::Readback)?,
                    incoming: Buffer::new(ctx, "gather.listed", capacity as u64 * crate::frameless::gather::LISTED_BYTES as u64, BufferUsage::Storage)?,
                    gather: crate::frameless::gather::Gather::new(ctx, settings.sampler.depth, settings.sampler.half_colour)?,
                    capacity,
                })
            }
        };
        let mut variant = settings.sample_variant(&inputs.volume_gpu);
        variant.shared = shared;
        Ok(FramelessRenderer {
            ctx: ctx.clone(),
            sample: Sample::new(ctx, variant)?,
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
            model_warps: match settings.sampler.model_lanes {
                0 => None,
                lanes => Some(ModelWarps::new(ctx, lanes, settings.sampler.workgroup, settings.max_samples(), width)?),
            },
            model_lines: if settings.sampler.model_lines { Some(ModelLines::new(ctx, &settings.sample_variant(&inputs.volume_gpu), settings.sampler.model_lanes, width, 0)?) } else { None },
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
            budget,
            camera: None,
            warp_views: Vec::new(),
            camera_changed: false,
            motion_px: 0.0,
            stream_step: None,
            seed: None,
            share,
            pending: None,
        })
    }

    /// One iteration of the loop for `camera`; returns the GPU time of each stage.
    pub fn iterate(&mut self, camera: &Camera) -> Result<StageTimes, Error> {
        if self.share.is_some() {
            return Err(Error::Settings("a sort-first renderer (FramelessRenderer::new_shared) iterates by its share: sample_share, then finish_share or skip_image".into()));
        }
        let plan = self.begin(camera)?;
        let mut r = Recorder::new(&self.ctx, "frameless iteration")?;
        self.record_sampling(&mut r, &plan, None);
        self.record_image(&mut r, &plan);
        let times = r.submit()?;
        self.finish(&plan, times)
    }

    /// What an iteration for `camera` does, decided before anything is recorded: the camera's
    /// change (the samples warped toward it where asked for), the samples it takes, what the
    /// filters weigh by, whether the `check` stage runs.
    fn begin(&mut self, camera: &Camera) -> Result<Plan, Error> {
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
        // The current samples to a pixel once this iteration's are in (all of them since the
        // camera last changed), against which pull_push weighs the stale ones.
        let density = samples as f64 * (iteration.wrapping_sub(self.epoch) as f64 + 1.0) / (width as f64 * height as f64);
        let stale_scale = crate::frameless::reconstruct::stale_scale_for(self.motion_px, density);
        let frame = FilterFrame { iteration, epoch: self.epoch, background: s.image.background.0.map(|c| c as f32), width, height, stale_scale };
        Ok(Plan {
            iteration,
            samples,
            frame,
            moved,
            screen_motion,
            // A new view: with per-view hit states its samples classify every leaf again.
            new_hit_states: s.sampler.hit_states == HitStates::PerView && self.epoch == iteration,
            check: self.check.is_some() && (self.iterations_run + 1) % s.sampler.check_every.max(1) as u64 == 0,
        })
    }

    /// The iteration's front, up to its samples in the deep buffer: the bricks the last
    /// iteration missed, the warp toward a new view and predictive tiling, `allocate`,
    /// `sample` (and the modelled warps' stages that read what it did).
    /// (`owned_run_count`: sort-first's owned runs alone, where they are dispatched alone.)
    fn record_sampling<'a>(&'a self, r: &mut Recorder<'a>, plan: &Plan, owned_run_count: Option<u32>) {
        let s = &self.settings;
        let (iteration, samples, frame) = (plan.iteration, plan.samples, plan.frame);
        let width = s.image.width;
        let sample_bindings = SampleBindings {
            volume: self.inputs.volume_bindings(),
            tree: &self.tree,
            deep: &self.deep,
            leaf_samples: &self.leaf_samples,
            coherence: &self.coherence,
            run_start: self.allocate.as_ref().map_or(&self.tree.leaves, |a| &a.run_start),
            invocations: self.model_warps.as_ref().map_or(&self.coherence, |m| &m.invocations),
            owned: self.share.as_ref().map_or(&self.tree.leaves, |share| &share.owned),
            shared_list: self.share.as_ref().map_or(&self.tree.header, |share| &share.list),
            owned_runs: self.share.as_ref().map_or(&self.tree.leaves, |share| &share.owned_runs),
            owned_run_count,
        };
        // The bricks the last iteration found missing (a streamed volume).
        if let Some(stream) = self.inputs.volume_gpu.stream.as_ref() {
            stream.record_upload(r, self.inputs.volume_gpu.atlas());
        }
        if let (true, Some(reproject)) = (plan.moved, &self.reproject) {
            r.scope("reproject", |r| {
                reproject.record_warp(r, &self.deep, iteration);
                if s.sampler.reproject {
                    reproject.record_apply(r, &self.deep);
                }
            });
            if let Some(predict) = &self.predict {
                // The tree toward the new view before it is sampled, scored on what landed: as
                // many updates, with as many pairs, as the move calls for.
                let (rounds, limits) = self.limits.for_motion(plan.screen_motion, width, s.image.height, s.sampler.leaves);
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
            let runs = crate::frameless::allocate::runs_of(samples, s.sampler.workgroup, self.sample.lanes());
            r.scope("allocate", |r| allocate.record(r, &self.tree, runs, iteration));
        }
        r.scope("sample", |r| self.sample.record(r, &sample_bindings, iteration, samples, s.sampler.seed, plan.new_hit_states, self.claims_stale));
        if let Some(model_warps) = &self.model_warps {
            r.scope("model_warps", |r| model_warps.record(r, samples));
        }
        if let (Some(model_lines), Some(model_warps), true) = (&self.model_lines, &self.model_warps, s.replays_lines(iteration)) {
            r.scope("model_lines", |r| model_lines.record(r, &sample_bindings.volume, &model_warps.invocations, samples));
        }
    }

    /// The iteration's back, from the deep buffer to the displayed image and the tree's
    /// update: `gradients`, `leaf_map`, `reconstruct`, `hit`, `upscale`, then `assess`, `sort`,
    /// `condition`, `split_merge` and `check`.
    fn record_image<'a>(&'a self, r: &mut Recorder<'a>, plan: &Plan) {
        let s = &self.settings;
        let (iteration, frame) = (plan.iteration, plan.frame);
        let width = s.image.width;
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
        if s.uses_tree() {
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
        if let (true, Some((check, (min_area, max_area)))) = (plan.check, &self.check) {
            r.scope("check", |r| check.record(r, &self.tree, &self.tree.leaf_score, width, s.image.height, *min_area, *max_area));
        }
        if let Some(readback) = &self.covered_readback {
            r.copy_buffer(&self.covered, readback, 4);
        }
        if let Some(stream) = self.inputs.volume_gpu.stream.as_ref() {
            stream.record_marks(r, &self.inputs.volume_gpu.brick_marks);
        }
    }

    /// After the iteration's work ran (`times`): the stream's step, the next iteration's
    /// samples (covered pixels or the time budget), the counters, the check's verdict.
    fn finish(&mut self, plan: &Plan, times: StageTimes) -> Result<StageTimes, Error> {
        let s = &self.settings;
        if let Some(stream) = &mut self.inputs.volume_gpu.stream {
            self.stream_step = Some(stream.step(&self.inputs.volume)?);
        }
        if let Some(readback) = &self.covered_readback {
            let pixels: u32 = bytemuck::pod_read_unaligned(&readback.read()?[..4]);
            self.covered_pixels = Some(pixels);
            self.samples = covered_samples(s.sampler.ratio, pixels, s.pixels(), s.sampler.leaves);
        }
        if let Some(budget) = &mut self.budget {
            self.samples = budget.next(times.total_ms());
        }
        self.iteration = self.iteration.wrapping_add(1);
        self.iterations_run += 1;
        self.claims_stale = false;
        if let (true, Some((check, _))) = (plan.check, &self.check) {
            if let Some(broken) = check.report(&self.ctx)?.describe() {
                return Err(Error::BrokenTree { iteration: plan.iteration, problem: broken });
            }
        }
        Ok(times)
    }

    /// Sort-first, every rank: this rank's share of an iteration for `camera`, the samples of
    /// the leaves `owned` marks (1 a leaf position it samples, 0 elsewhere): its `sample`
    /// stage, then what it stored and the leaves' feedback read back. The display rank goes
    /// on with `finish_share`, every other rank with `skip_image`.
    pub fn sample_share(&mut self, camera: &Camera, owned: &[u32]) -> Result<Taken, Error> {
        let leaves = self.settings.sampler.leaves as usize;
        if self.share.is_none() {
            return Err(Error::Settings("a renderer not made for sort-first (FramelessRenderer::new_shared) does not take a share".into()));
        }
        if owned.len() != leaves {
            return Err(Error::Settings(format!("{} owned marks for {leaves} leaves", owned.len())));
        }
        if self.pending.is_some() {
            return Err(Error::Settings("a sort-first iteration was begun and not finished".into()));
        }
        let capacity = self.share.as_ref().map_or(0, |share| share.capacity);
        if self.samples() > capacity {
            return Err(Error::Settings(format!("a sort-first rank takes the ratio's {capacity} samples an iteration, not {} (set_samples)", self.samples())));
        }
        let plan = self.begin(camera)?;
        let share = self.share.as_ref().ok_or_else(|| Error::Settings("a sort-first renderer without its share".into()))?;
        // Coherent sampling: only the owned leaves' runs are dispatched, and at most their
        // lanes' samples listed.
        let mut most = share.capacity as usize;
        let owned_run_count = if self.sample.compacts_runs() {
            let lanes = self.sample.lanes();
            let shares = self.sample.run_shares(plan.samples, self.tree.leaf_count, plan.iteration);
            let runs = shares.owned_runs(owned, self.tree.leaf_count);
            Buffer::upload_many(&self.ctx, &[(&share.owned, bytemuck::cast_slice(owned)), (&share.owned_runs, bytemuck::cast_slice(&runs))])?;
            most = most.min(runs.len() * lanes as usize);
            Some(runs.len() as u32)
        } else {
            share.owned.upload(&self.ctx, bytemuck::cast_slice(owned))?;
            None
        };
        let mut r = Recorder::new(&self.ctx, "sort-first sample")?;
        self.record_sampling(&mut r, &plan, owned_run_count);
        r.barrier_compute_to_transfer();
        let listed_bytes = (crate::frameless::gather::LIST_HEADER_BYTES + most * crate::frameless::gather::LISTED_BYTES) as u64;
        r.copy_buffer(&share.list, &share.list_readback, listed_bytes.min(share.list.size()));
        let per_leaf = leaves as u64 * 4;
        r.copy_buffer_regions(&self.tree.leaf_state, &share.leaves_readback, &[(0, 0, per_leaf)]);
        r.copy_buffer_regions(&self.leaf_samples, &share.leaves_readback, &[(0, per_leaf, per_leaf)]);
        let times = r.submit()?;
        let listed = crate::frameless::gather::listed_of(share.list_readback.read()?, share.capacity as usize);
        let words: Vec<u32> = bytemuck::pod_collect_to_vec(&share.leaves_readback.read()?[..2 * leaves * 4]);
        let (leaf_state, leaf_samples) = words.split_at(leaves);
        self.pending = Some(plan);
        Ok(Taken { listed, leaf_state: leaf_state.to_vec(), leaf_samples: if self.settings.wants_sample_counts() { leaf_samples.to_vec() } else { vec![0; leaves] }, times })
    }

    /// Sort-first, the display rank, after its own `sample_share`: the other ranks' samples
    /// (`others`) into its deep buffer (`gather`), the leaves' hit states and sample counts of
    /// every rank's share (`leaf_state`, `leaf_samples`, merged), then the rest of the
    /// iteration (`reconstruct` to `split_merge`). Returns the GPU time of these stages.
    pub fn finish_share(&mut self, others: &[crate::frameless::gather::ListedSample], leaf_state: &[u32], leaf_samples: &[u32]) -> Result<StageTimes, Error> {
        let leaves = self.settings.sampler.leaves as usize;
        let (Some(share), Some(plan)) = (&self.share, self.pending) else {
            return Err(Error::Settings("finish_share follows the display rank's sample_share".into()));
        };
        if others.len() > share.capacity as usize || leaf_state.len() != leaves || leaf_samples.len() != leaves {
            return Err(Error::Settings(format!("{} samples gathered for an iteration of {} ({} and {} leaf words for {leaves} leaves)", others.len(), share.capacity, leaf_state.len(), leaf_samples.len())));
        }
        self.pending = None;
        let counts: &[u8] = if self.settings.wants_sample_counts() { bytemuck::cast_slice(leaf_samples) } else { &[] };
        Buffer::upload_many(&self.ctx, &[(&share.incoming, bytemuck::cast_slice(others)), (&self.tree.leaf_state, bytemuck::cast_slice(leaf_state)), (&self.leaf_samples, counts)])?;
        let mut r = Recorder::new(&self.ctx, "sort-first image")?;
        r.scope("gather", |r| share.gather.record(r, &self.deep, &share.incoming, others.len() as u32));
        self.record_image(&mut r, &plan);
        let times = r.submit()?;
        self.finish(&plan, times)
    }

    /// Sort-first, every rank but the display rank, after its `sample_share`: the iteration
    /// ends here (the display rank makes the image and updates the tree, `set_tree_state`
    /// brings its tree).
    pub fn skip_image(&mut self) -> Result<(), Error> {
        let Some(mut plan) = self.pending.take() else {
            return Err(Error::Settings("skip_image follows sample_share".into()));
        };
        plan.check = false;
        self.finish(&plan, StageTimes::default())?;
        Ok(())
    }

    /// What `sample` reads of the tree (sort-first: the display rank's, for the others).
    pub fn tree_state(&self) -> Result<crate::frameless::tree::TreeState, Error> {
        Ok(self.tree.download_state(&self.ctx)?)
    }

    /// Replaces what `sample` reads of the tree with `state` (sort-first: every rank but the
    /// display rank, before its share of an iteration).
    pub fn set_tree_state(&mut self, state: &crate::frameless::tree::TreeState) -> Result<(), Error> {
        Ok(self.tree.upload_state(&self.ctx, state)?)
    }

    /// Seeds the deep buffer from a framed image of `camera` (`framed`: `shown` pixels of f32
    /// RGBA on this device, as `FramedRenderer::shown_image` holds it): one sample a pixel, the
    /// shown pixel under its centre, stamped as the last iteration's (the start of the seed
    /// view's epoch), so that the loop goes on from the image the screen shows (the `seed`
    /// stage). Refused for a renderer that
    /// warps its samples, which needs each sample's distance that a framed image has not.
    pub fn seed(&mut self, camera: &Camera, framed: &Buffer, shown: (u32, u32)) -> Result<StageTimes, Error> {
        if self.reproject.is_some() {
            return Err(Error::Settings("a renderer that reprojects its samples is not seeded from a framed image: the seed has no distances to warp by".into()));
        }
        if shown.0 == 0 || shown.1 == 0 || framed.size() < shown.0 as u64 * shown.1 as u64 * 16 {
            return Err(Error::Settings(format!("a framed image of {}x{} pixels does not fit its {}-byte buffer", shown.0, shown.1, framed.size())));
        }
        if self.seed.is_none() {
            self.seed = Some(crate::frameless::seed::Seed::new(&self.ctx, self.deep.depth, self.deep.half)?);
        }
        // The seed's samples are its view's, stamped as the last iteration's, which starts that
        // view's epoch: the coming iteration at the same camera finds them current (one
        // iteration old), one at another camera stale (it starts the next epoch), as any
        // samples of the view before.
        let stamp = self.iteration.wrapping_sub(1);
        if self.camera != Some(*camera) {
            self.inputs.set_camera(camera)?;
            self.camera = Some(*camera);
            self.motion_px = 0.0;
        }
        self.epoch = stamp;
        let made = (self.settings.image.width, self.settings.image.height);
        let mut r = Recorder::new(&self.ctx, "seed")?;
        if let Some(seed) = &self.seed {
            r.scope("seed", |r| seed.record(r, &self.deep, framed, made, shown, stamp));
        }
        Ok(r.submit()?)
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

    /// Takes `samples` samples from the next iteration on (at least 1, at most 16 a pixel),
    /// instead of the settings' ratio; a time budget goes on from there.
    pub fn set_samples(&mut self, samples: u32) {
        self.samples = samples.clamp(1, self.settings.max_samples().max(1));
        if let Some(budget) = &mut self.budget {
            budget.samples = self.samples;
        }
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

    /// The iteration counter (wrapping).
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

    /// What the sampler's rays read: the volume on the device, the table, the parameters.
    pub fn inputs(&self) -> &RayInputs {
        &self.inputs
    }

    /// The tie rotation `assess` used in the iteration just run.
    pub fn last_tie_rotation(&self) -> u32 {
        tie_rotation(self.iteration.wrapping_sub(1), self.settings.sampler.leaves)
    }
}
