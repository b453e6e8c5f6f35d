//! The `reconstruct` stage (thesis chapter 4): turns the deep buffer into the displayed
//! image with one main filter, optionally followed by the subsequent `hit` filter. Kernels
//! `glsl/reconstruct.comp` (the filter is a specialization constant: each filter its own
//! pipeline) and `glsl/hit.comp`. CPU reference: `reference::reconstruct`.

use crate::frameless::deep_buffer::DeepBuffer;
use crate::gpu::{PushConstants, Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, Recorder, SpecConstant};
use crate::shaders::{self, interface};
use crate::frameless::tree::TreeBuffers;
use crate::SettingError;

/// Largest filter radius (7x7).
pub use crate::shaders::interface::MAX_RADIUS;

pub use crate::data::settings::AgeWeighting;
use crate::data::settings::{FilterKind, FilterName, FilterSettings};

/// The main reconstruction filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Filter {
    /// Newest sample per pixel (4.1.2).
    Raw,
    /// Static Gaussian over the newest samples (4.1.3).
    Gauss {
        /// Its radius in pixels.
        radius: u32,
        /// Its sigma in pixels.
        sigma: f32,
    },
    /// Gaussian sized by the leaf's sampling rate (4.1.4).
    AdaptiveGauss,
    /// Dayal et al.'s adaptive space-time filter (4.1.1).
    Dayal {
        /// How older samples weigh.
        weighting: AgeWeighting,
        /// The "tube" shape.
        tube: bool,
    },
    /// Spot filter by age signature: at least `k` of 8 neighbours newer (4.2).
    Age {
        /// Newer neighbours (of 8) that make a pixel a spot.
        k: u32,
    },
    /// Pull-push interpolation (Gortler et al. 1996) of each pixel's newest sample, weighted
    /// 1 when it shows the current view and less the further a stale one has moved against
    /// how far apart the current ones lie (`FilterFrame::stale_scale`): the samples of the
    /// current view fill the pixels between them, so the image follows a moving camera at the
    /// cost of resolution instead of showing old views (beyond the thesis), and keeps the
    /// stale ones where the camera moves slowly against the sampling. On a converged static
    /// scene every weight is 1 and the image is the raw one.
    PullPush,
}

/// What `reconstruct` binds, slot by slot: the deep buffer's colours (0, four words a texel,
/// and 8 as halves), meta words (1, two a texel) and ring (2) are read through their texel
/// views. pull_push's pyramid is written as storage (10, 11) and read through texel views (12,
/// its colours four words a texel, and 13).
const BINDINGS: [BindingKind; 14] = {
    let mut bindings = [BindingKind::StorageBuffer; 14];
    bindings[0] = BindingKind::TexelBuffer4;
    bindings[1] = BindingKind::TexelBuffer2;
    bindings[2] = BindingKind::TexelBuffer;
    bindings[8] = BindingKind::TexelBuffer;
    bindings[12] = BindingKind::TexelBuffer4;
    bindings[13] = BindingKind::TexelBuffer;
    bindings
};

impl Filter {
    /// The filter of `kind` with the parameters of `keys` (each kind takes its own).
    pub fn of(kind: FilterKind, keys: &FilterSettings) -> Filter {
        match kind {
            FilterKind::Raw => Filter::Raw,
            FilterKind::Gauss => Filter::Gauss { radius: keys.gauss_radius, sigma: keys.gauss_sigma },
            FilterKind::AdaptiveGauss => Filter::AdaptiveGauss,
            FilterKind::Dayal => Filter::Dayal { weighting: keys.dayal_weighting, tube: keys.dayal_tube },
            FilterKind::Age => Filter::Age { k: keys.age_k },
            FilterKind::PullPush => Filter::PullPush,
        }
    }

    /// The filter of `kind` with the declared default parameters.
    pub fn default_of(kind: FilterKind) -> Filter {
        Filter::of(kind, &FilterSettings::default())
    }

    /// The filter's kind, without its parameters.
    pub fn kind(&self) -> FilterKind {
        match self {
            Filter::Raw => FilterKind::Raw,
            Filter::Gauss { .. } => FilterKind::Gauss,
            Filter::AdaptiveGauss => FilterKind::AdaptiveGauss,
            Filter::Dayal { .. } => FilterKind::Dayal,
            Filter::Age { .. } => FilterKind::Age,
            Filter::PullPush => FilterKind::PullPush,
        }
    }

    /// The kind's one spelling.
    pub fn name(&self) -> &'static str {
        self.kind().name()
    }

    /// The kernel's FILTER specialization constant: the kind's code (`interface.glsl`).
    fn code(&self) -> u32 {
        self.kind().code()
    }

    /// Whether the filter reads the leaves' sampling rates R.
    pub fn needs_sample_counts(&self) -> bool {
        matches!(self, Filter::AdaptiveGauss | Filter::Dayal { .. })
    }

    /// Whether the filter reads the deep buffer's gradient estimates.
    pub fn needs_gradients(&self) -> bool {
        matches!(self, Filter::Dayal { .. })
    }

    /// Checks the parameters; the error names the key.
    pub fn validate(&self) -> Result<(), SettingError> {
        match *self {
            Filter::Gauss { radius, sigma } => {
                if radius > MAX_RADIUS {
                    return Err(SettingError::new("filter.gauss_radius", format!("gauss radius {radius}: at most {MAX_RADIUS} (7x7)")));
                }
                // Narrower than a hundredth of a pixel is the raw image; 2 sigma^2 must not underflow.
                if !(sigma.is_finite() && sigma >= 0.01) {
                    return Err(SettingError::new("filter.gauss_sigma", format!("gauss sigma {sigma}: must be a number of at least 0.01 pixels")));
                }
            }
            Filter::Age { k } if !(1..=8).contains(&k) => return Err(SettingError::new("filter.age_k", format!("age filter k = {k}: use 1 ..= 8 newer neighbours"))),
            _ => {}
        }
        Ok(())
    }
}

/// The main filter and whether the `hit` filter follows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reconstruction {
    /// The main filter.
    pub filter: Filter,
    /// Whether the hit filter follows it.
    pub hit: bool,
}

impl Default for Reconstruction {
    fn default() -> Self {
        Reconstruction::of(&FilterSettings::default())
    }
}

impl Reconstruction {
    /// The reconstruction a scene's `[filter]` keys ask for.
    pub fn of(keys: &FilterSettings) -> Reconstruction {
        Reconstruction { filter: Filter::of(keys.name.kind, keys), hit: keys.name.hit }
    }

    /// `NAME` or `NAME+hit` (a main filter followed by the hit filter), default parameters.
    pub fn parse(text: &str) -> Result<Reconstruction, String> {
        let name: FilterName = text.parse()?;
        Ok(Reconstruction { filter: Filter::default_of(name.kind), hit: name.hit })
    }

    /// The filters as a scene names them.
    pub fn filter_name(&self) -> FilterName {
        FilterName { kind: self.filter.kind(), hit: self.hit }
    }

    /// `NAME` or `NAME+hit`.
    pub fn name(&self) -> String {
        self.filter_name().to_string()
    }

    /// Whether the filters read the 2-d tree (sampling rates or hit states), each pixel's leaf
    /// through the `leaf_map` stage's map.
    pub fn needs_tree(&self) -> bool {
        self.hit || self.filter.needs_sample_counts()
    }
}

/// Per-dispatch inputs of the filters.
#[derive(Clone, Copy, Debug)]
pub struct FilterFrame {
    /// The current iteration.
    pub iteration: u32,
    /// Iteration of the last camera change: samples from then on are current.
    pub epoch: u32,
    /// The background colour.
    pub background: [f32; 3],
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// pull_push: a stale sample `a` iterations old weighs 1 / (1 + (stale_scale a^2)^2), a
    /// step at x = 1 for x^2 = stale_scale a^2 = (how far it moved / how far apart the current
    /// samples lie)^2 (`stale_scale_for`).
    pub stale_scale: f32,
}

/// `FilterFrame::stale_scale` for an image moving `motion` pixels an iteration and current
/// samples `density` to a pixel: a stale sample has moved about `motion age` pixels, the
/// current ones lie about 1 / (2 sqrt(density)) apart, so x^2 = 4 density motion^2 age^2.
/// Finite and non-negative for any input (an unknown motion: infinite, so stale samples weigh 0).
pub fn stale_scale_for(motion: f64, density: f64) -> f32 {
    let scale = 4.0 * density.clamp(0.0, 1.0) * motion * motion;
    if scale.is_finite() { scale.min(f32::MAX as f64) as f32 } else { f32::MAX }
}

crate::push_constants! {
    /// `Push` of `glsl/reconstruct.comp`.
    pub struct ReconstructPush {
        pub background: [f32; 4],
        pub width: u32,
        pub height: u32,
        pub iteration: u32,
        pub epoch: u32,
        /// gauss
        pub sigma: f32,
        /// gauss
        pub radius: u32,
        /// age: newer neighbours needed
        pub age_k: u32,
        /// pull_push: the pyramid level a pass writes (0: the image)
        pub level: u32,
        /// pull_push: `FilterFrame::stale_scale`
        pub stale_scale: f32,
    }
}

crate::push_constants! {
    /// `Push` of `glsl/hit.comp`.
    pub struct HitPush {
        pub background: [f32; 4],
        pub width: u32,
        pub height: u32,
    }
}

/// The kernel code of the static Gaussian's row pass.
const GAUSS_ROWS: u32 = interface::FILTER_GAUSS_ROWS;
/// The kernel codes of pull_push's passes into the pyramid: pull (level 1 from the image's
/// samples, and level l > 1 from level l - 1) and push (level l's final colours from level
/// l + 1's).
const PULL_IMAGE: u32 = interface::FILTER_PULL_IMAGE;
const PULL: u32 = interface::FILTER_PULL;
const PUSH: u32 = interface::FILTER_PUSH;

// A pass of its own never takes a main filter's code.
const _: () = {
    let passes = [GAUSS_ROWS, PULL_IMAGE, PULL, PUSH];
    let mut p = 0;
    while p < passes.len() {
        let mut k = 0;
        while k < FilterKind::ALL.len() {
            assert!(FilterKind::ALL[k].code() != passes[p], "a reconstruct pass shares its FILTER code with a main filter");
            k += 1;
        }
        p += 1;
    }
};

/// The levels of the pull-push pyramid above a `width` x `height` image: level l + 1 halves
/// level l (rounding up) until 1x1. Mirrored by `level_size` in `glsl/reconstruct.comp`.
pub fn pyramid_levels(width: u32, height: u32) -> Vec<(u32, u32)> {
    let mut levels = Vec::new();
    let (mut w, mut h) = (width, height);
    while w > 1 || h > 1 {
        w = w.div_ceil(2);
        h = h.div_ceil(2);
        levels.push((w, h));
    }
    levels
}

/// pull_push's passes and its pyramid above the image (levels 1 .. top, one after another):
/// a colour (vec4) and a weight (float) a texel.
struct Pyramid {
    pull_image: Kernel,
    pull: Kernel,
    push: Kernel,
    colour: Buffer,
    weight: Buffer,
    levels: Vec<(u32, u32)>,
}

/// The filter kernels of one reconstruction.
pub struct Reconstruct {
    kernel: Kernel,
    /// The static Gaussian's row pass and the rows it writes (two vec4 a pixel).
    gauss_rows: Option<(Kernel, Buffer)>,
    pyramid: Option<Pyramid>,
    hit: Option<Kernel>,
    reconstruction: Reconstruction,
}

impl Reconstruct {
    /// The kernels for an image of `width` x `height` pixels.
    pub fn new(ctx: &Context, width: u32, height: u32, depth: u32, half_colour: bool, reconstruction: Reconstruction) -> Result<Reconstruct, GpuError> {
        let pixels = width * height;
        let (weighting, tube) = match reconstruction.filter {
            Filter::Dayal { weighting, tube } => (weighting.code(), tube as u32),
            _ => (0, 0),
        };
        let pass = |name: &str, code: u32| {
            Kernel::new(
                ctx,
                &KernelDesc {
                    name,
                    spirv: shaders::RECONSTRUCT,
                    bindings: &BINDINGS,
                    push: ReconstructPush::FIELDS,
                    spec_constants: &[
                        SpecConstant::new("DEPTH", depth),
                        SpecConstant::new("FILTER", code),
                        SpecConstant::new("WEIGHTING", weighting),
                        SpecConstant::new("TUBE", tube),
                        SpecConstant::bool("HALF_COLOUR", half_colour),
                    ],
                },
            )
        };
        let kernel = pass(&format!("reconstruct.{}", reconstruction.filter.name()), reconstruction.filter.code())?;
        let gauss_rows = match reconstruction.filter {
            Filter::Gauss { .. } => Some((pass("reconstruct.gauss_rows", GAUSS_ROWS)?, Buffer::new(ctx, "reconstruct.gauss_rows", pixels as u64 * 32, BufferUsage::Storage)?)),
            _ => None,
        };
        let pyramid = match reconstruction.filter {
            Filter::PullPush => {
                let levels = pyramid_levels(width, height);
                // At least one texel, so that a 1x1 image still binds a buffer.
                let texels = levels.iter().map(|&(w, h)| (w * h) as u64).sum::<u64>().max(1);
                let colour = Buffer::new(ctx, "reconstruct.pyramid_colour", texels * 16, BufferUsage::Storage)?;
                if !colour.has_texel_view_of(4) {
                    let limit = ctx.info().max_texel_buffer_elements;
                    return Err(GpuError::Unsupported(format!("pull_push's pyramid of {texels} colours for a {width}x{height} image (maxTexelBufferElements is {limit}): use a smaller image or another filter")));
                }
                Some(Pyramid {
                    pull_image: pass("reconstruct.pull_image", PULL_IMAGE)?,
                    pull: pass("reconstruct.pull", PULL)?,
                    push: pass("reconstruct.push", PUSH)?,
                    colour,
                    weight: Buffer::new(ctx, "reconstruct.pyramid_weight", texels * 4, BufferUsage::Storage)?,
                    levels,
                })
            }
            _ => None,
        };
        let hit = if reconstruction.hit {
            Some(Kernel::new(
                ctx,
                &KernelDesc { name: "hit", spirv: shaders::HIT, bindings: &[BindingKind::StorageBuffer; 4], push: HitPush::FIELDS, spec_constants: &[] },
            )?)
        } else {
            None
        };
        Ok(Reconstruct { kernel, gauss_rows, pyramid, hit, reconstruction })
    }

    fn push(&self, frame: &FilterFrame) -> ReconstructPush {
        let (radius, sigma) = match self.reconstruction.filter {
            Filter::Gauss { radius, sigma } => (radius, sigma),
            _ => (0, 1.0),
        };
        let age_k = match self.reconstruction.filter {
            Filter::Age { k } => k,
            _ => 0,
        };
        let [red, green, blue] = frame.background;
        ReconstructPush {
            background: [red, green, blue, 0.0],
            width: frame.width,
            height: frame.height,
            iteration: frame.iteration,
            epoch: frame.epoch,
            sigma,
            radius,
            age_k,
            level: 0,
            stale_scale: frame.stale_scale,
        }
    }

    /// Records the main filter into `image`. `leaf_map`, the `leaf_map` stage's map of this
    /// iteration, must be given when the filter reads sampling rates.
    #[allow(clippy::too_many_arguments)]
    pub fn record<'a>(&'a self, r: &mut Recorder<'a>, deep: &'a DeepBuffer, tree: &'a TreeBuffers, leaf_samples: &'a Buffer, leaf_map: Option<&'a Buffer>, image: &'a Buffer, frame: FilterFrame) {
        debug_assert!(leaf_map.is_some() || !self.reconstruction.filter.needs_sample_counts(), "filter {} reads the leaf map", self.reconstruction.filter.name());
        let bindings = [
            Binding::Buffer(&deep.colour),
            Binding::Buffer(&deep.meta),
            Binding::Buffer(&deep.ring),
            Binding::Buffer(&deep.gradient),
            Binding::Buffer(&tree.nodes),
            // The filters that do not read the map see the nodes there, untouched.
            Binding::Buffer(leaf_map.unwrap_or(&tree.nodes)),
            Binding::Buffer(leaf_samples),
            Binding::Buffer(image),
            // The same colours seen as packed halves (only the HALF_COLOUR kernel uses them).
            Binding::Buffer(&deep.colour),
            // Only the static Gaussian uses rows; the others see the image there, untouched.
            Binding::Buffer(self.gauss_rows.as_ref().map_or(image, |(_, rows)| rows)),
            // Only pull_push uses the pyramid; the others see the image and the deep buffer's
            // colours (which have texel views) there, untouched.
            Binding::Buffer(self.pyramid.as_ref().map_or(image, |p| &p.colour)),
            Binding::Buffer(self.pyramid.as_ref().map_or(image, |p| &p.weight)),
            Binding::Buffer(self.pyramid.as_ref().map_or(&deep.colour, |p| &p.colour)),
            Binding::Buffer(self.pyramid.as_ref().map_or(&deep.meta, |p| &p.weight)),
        ];
        let push = self.push(&frame);
        if let Some((rows, _)) = &self.gauss_rows {
            r.dispatch(rows, &bindings, &push, [frame.width * frame.height, 1, 1]);
            r.barrier_compute_to_compute();
        }
        if let Some(pyramid) = &self.pyramid {
            // Pull up to the top, then push the final colours down to level 1; the main pass
            // below pushes level 1 into the image, 2x2 pixels an invocation.
            let top = pyramid.levels.len() as u32;
            let level_push = |level: u32| ReconstructPush { level, ..push };
            for level in 1..=top {
                let (w, h) = pyramid.levels[level as usize - 1];
                let pull = if level == 1 { &pyramid.pull_image } else { &pyramid.pull };
                r.dispatch(pull, &bindings, &level_push(level), [w * h, 1, 1]);
                r.barrier_compute_to_compute();
            }
            for level in (1..top).rev() {
                let (w, h) = pyramid.levels[level as usize - 1];
                r.dispatch(&pyramid.push, &bindings, &level_push(level), [w * h, 1, 1]);
                r.barrier_compute_to_compute();
            }
        }
        // pull_push's main pass makes the 2x2 pixels below each texel of level 1.
        let items = match &self.pyramid {
            Some(pyramid) => pyramid.levels.first().map_or(1, |&(w, h)| w * h),
            None => frame.width * frame.height,
        };
        r.dispatch(&self.kernel, &bindings, &push, [items, 1, 1]);
        r.barrier_compute_to_compute();
    }

    /// Records the subsequent hit filter over `image` (nothing unless it was asked for), with
    /// the `leaf_map` stage's map of this iteration.
    pub fn record_hit<'a>(&'a self, r: &mut Recorder<'a>, tree: &'a TreeBuffers, leaf_map: &'a Buffer, image: &'a Buffer, frame: FilterFrame) {
        let Some(hit) = &self.hit else { return };
        let bindings = [Binding::Buffer(&tree.nodes), Binding::Buffer(leaf_map), Binding::Buffer(&tree.leaf_state), Binding::Buffer(image)];
        let [red, green, blue] = frame.background;
        let push = HitPush { background: [red, green, blue, 0.0], width: frame.width, height: frame.height };
        r.dispatch(hit, &bindings, &push, [frame.width * frame.height, 1, 1]);
        r.barrier_compute_to_compute();
    }
}
