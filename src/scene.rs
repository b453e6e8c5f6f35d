//! Scenes (plain data): what a run renders and which effects it asks for. A scene is the
//! sections of `settings`, read from a TOML file and/or command-line flags over
//! `Scene::defaults`, and resolved into the renderer's settings. Only what a scene names is
//! compiled in and dispatched: shading, jitter, the deep-buffer ring (depth > 1), gradients
//! (Dayal's filter or the temporal score), the temporal term of `assess`, hit feedback
//! (hit-check score or hit filter), per-leaf sample counts (adaptive filters), the hit filter.

use std::path::Path;

use clap::Args;
use glam::DVec3;
use serde::{Deserialize, Serialize};

pub use crate::camera::Motion;
use crate::camera::Camera;
use crate::frameless::FramelessSettings;
use crate::raycast::{RaycastSettings, RaycastVariant};
use crate::reconstruct::{Filter, Reconstruction};
use crate::settings::{overlay, CameraSection, FilterSection, ImageSection, RaycastSection, RunSection, SamplerSection, Vec3, VolumeSection};
use crate::tree::TreeLimits;
use crate::volume::{RawLayout, VolumeSpec};

/// A bad scene: the key (`section.name`) and what is wrong with it.
pub type SceneError = crate::SettingError;

fn bad(key: &'static str, message: impl std::fmt::Display) -> SceneError {
    SceneError::new(key, message)
}

/// A key `Scene::defaults` sets, read after the overlay on the defaults (so it is set).
fn need<T>(key: &str) -> T {
    unreachable!("Scene::defaults sets {key}")
}

/// A scene: every section, every key optional (`Scene::defaults` fills what is not given).
/// The same struct is a TOML file and the command line's flags (`--ratio` sets
/// `sampler.ratio`); `examples/scenes/reference.toml` lists every key with its default.
#[derive(Clone, Debug, Default, PartialEq, Args, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scene {
    #[command(flatten, next_help_heading = "Volume")]
    pub volume: VolumeSection,
    #[command(flatten, next_help_heading = "Image")]
    pub image: ImageSection,
    #[command(flatten, next_help_heading = "Camera")]
    pub camera: CameraSection,
    #[command(flatten, next_help_heading = "Ray casting")]
    pub raycast: RaycastSection,
    #[command(flatten, next_help_heading = "Sampler (run, view)")]
    pub sampler: SamplerSection,
    #[command(flatten, next_help_heading = "Filter (run, view)")]
    pub filter: FilterSection,
    #[command(flatten, next_help_heading = "Run (run)")]
    pub run: RunSection,
}

/// Everything a renderer needs, checked.
#[derive(Clone, Debug)]
pub struct ResolvedScene {
    pub volume: VolumeSpec,
    pub tf: String,
    pub camera: Camera,
    pub motion: Motion,
    pub settings: FramelessSettings,
    pub iterations: u32,
    pub every: u32,
    /// Whether the loaded volume is turned by its file's stated orientation.
    pub orientation: crate::settings::Orientation,
}

impl Scene {
    /// Every default, written once: the renderer's own defaults where it has them. Keys
    /// without a default (a raw file's layout, an explicit camera, tile size limits) stay unset.
    pub fn defaults() -> Scene {
        let f = FramelessSettings::default();
        let r = &f.raycast;
        let (gauss_radius, gauss_sigma, age_k, dayal_weighting, dayal_tube) = Filter::DEFAULT_PARAMETERS;
        let c = Camera::default_orbit();
        Scene {
            volume: VolumeSection {
                spec: Some("bucky".into()),
                dims: None,
                dtype: None,
                endian: Some(crate::settings::Endian::Little),
                spacing: None,
                tf: Some("bone".into()),
                orientation: Some(crate::settings::Orientation::Anatomical),
            },
            image: ImageSection { width: Some(r.width), height: Some(r.height), background: Some(Vec3(r.background)) },
            camera: CameraSection { azimuth: Some(c.0), elevation: Some(c.1), distance: Some(c.2), fov: Some(c.3), eye: None, target: None, up: Some(Vec3([0.0, 1.0, 0.0])), motion: Some(Motion::Static) },
            raycast: RaycastSection {
                step: Some(r.step_voxels),
                ert: Some(r.ert_threshold),
                jitter: Some(r.jitter),
                shading: Some(f.variant.shading),
                empty_space_skipping: Some(f.variant.empty_space_skipping),
                hardware_filter: Some(f.variant.hardware_filter),
                volume_memory: Some(f.variant.volume_memory),
                lut: Some(f.variant.lut),
                atlas_mb: Some(f.variant.atlas_mb),
                upload_mb: Some(f.variant.upload_mb),
            },
            sampler: SamplerSection {
                ratio: Some(f.ratio),
                distribution: Some(f.distribution),
                leaves: Some(f.leaves),
                depth: Some(f.depth),
                score: Some(f.score),
                hit_states: Some(f.hit_states),
                hit_test: Some(f.hit_test),
                temporal: Some(f.temporal),
                jitter_pattern: Some(f.jitter_pattern),
                tile_order: Some(f.tile_order),
                seed: Some(f.seed),
                assess_budget: Some(f.assess_budget),
                workgroup: Some(f.workgroup),
                half_colour: Some(f.half_colour),
                count_steps: Some(f.coherence),
                budget_ms: Some(f.budget_ms),
                ratio_of: Some(f.ratio_of),
                allocation: Some(f.allocation),
                subgroup_size: Some(f.subgroup_size.unwrap_or(0)),
                check_every: Some(f.check_every),
                reproject: Some(f.reproject),
                predict: Some(f.predict),
                reproject_every: Some(f.reproject_every),
                holes_first: Some(f.holes_first),
                image_sample_distance: Some(f.image_sample_distance),
                min_area: None,
                max_area: None,
            },
            filter: FilterSection {
                name: Some(f.reconstruction.filter_name()),
                gauss_radius: Some(gauss_radius),
                gauss_sigma: Some(gauss_sigma),
                age_k: Some(age_k),
                dayal_weighting: Some(dayal_weighting),
                dayal_tube: Some(dayal_tube),
            },
            run: RunSection { iterations: Some(100), every: Some(0) },
        }
    }

    /// Reads a scene file; errors name the file, the line and the key.
    pub fn load(path: &Path) -> Result<Scene, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read scene file {}: {e}", path.display()))?;
        let mut scene = Scene::parse(&text).map_err(|e| format!("scene file {}: {e}", path.display()))?;
        // A relative volume path is relative to the scene file.
        if let Some(spec) = &scene.volume.spec {
            let relative = Path::new(spec);
            if relative.is_relative() && relative.extension().is_some() {
                if let Some(dir) = path.parent() {
                    scene.volume.spec = Some(dir.join(relative).display().to_string());
                }
            }
        }
        Ok(scene)
    }

    /// Parses a scene; an error names the key (`sampler.hit_states: unknown ...`).
    pub fn parse(text: &str) -> Result<Scene, String> {
        serde_path_to_error::deserialize(toml::Deserializer::new(text)).map_err(|e| {
            let path = e.path().to_string();
            let message = e.into_inner().to_string().trim_end().replace('\n', " ");
            if path == "." { message } else { format!("`{path}`: {message}") }
        })
    }

    /// This scene laid over the defaults, checked, as the renderer's settings.
    pub fn resolve(&self) -> Result<ResolvedScene, SceneError> {
        let full = overlay(&Scene::defaults(), self).map_err(|e| bad("scene", e))?;
        let v = &full.volume;
        let raw = match (v.dims, v.dtype) {
            (Some(dims), Some(dtype)) => Some(RawLayout {
                dims: dims.0,
                dtype: dtype.into(),
                endian: v.endian.unwrap_or_else(|| need("volume.endian")),
                spacing: v.spacing.map(|s| s.0).unwrap_or([1.0; 3]),
            }),
            (None, None) => None,
            (None, Some(_)) => return Err(bad("volume.dims", "a raw file needs both dims (WxHxD) and dtype")),
            (Some(_), None) => return Err(bad("volume.dtype", "a raw file needs both dims (WxHxD) and dtype")),
        };
        if let Some(Vec3(spacing)) = v.spacing {
            if spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
                return Err(bad("volume.spacing", format!("{spacing:?}: spacings must be positive")));
            }
        }
        let spec = v.spec.clone().unwrap_or_else(|| need("volume.spec"));
        let volume = VolumeSpec::parse(&spec, raw).map_err(|e| bad("volume.spec", e))?;

        let i = &full.image;
        let background = i.background.unwrap_or_else(|| need("image.background")).0;
        if background.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err(bad("image.background", format!("{background:?}: components lie in 0 ..= 1")));
        }

        let c = &full.camera;
        let up = c.up.unwrap_or_else(|| need("camera.up")).0;
        let fov = c.fov.unwrap_or_else(|| need("camera.fov"));
        let camera = match (c.eye, c.target) {
            (Some(eye), Some(target)) => Camera { eye: DVec3::from(eye.0), target: DVec3::from(target.0), up: DVec3::from(up), fov_y_degrees: fov },
            (None, None) => Camera::orbit(
                c.azimuth.unwrap_or_else(|| need("camera.azimuth")),
                c.elevation.unwrap_or_else(|| need("camera.elevation")),
                c.distance.unwrap_or_else(|| need("camera.distance")),
                fov,
            ),
            (Some(_), None) => return Err(bad("camera.target", "eye and target go together")),
            (None, Some(_)) => return Err(bad("camera.eye", "eye and target go together")),
        };
        camera.validate().map_err(|e| bad("camera", e))?;
        let motion = c.motion.unwrap_or_else(|| need("camera.motion"));

        let r = &full.raycast;
        let step = r.step.unwrap_or_else(|| need("raycast.step"));
        if !(step.is_finite() && step > 0.0) {
            return Err(bad("raycast.step", format!("{step}: the step must be a positive number of voxels")));
        }
        let ert = r.ert.unwrap_or_else(|| need("raycast.ert"));
        if !(ert > 0.0 && ert <= 1.0) {
            return Err(bad("raycast.ert", format!("{ert}: the threshold lies in (0, 1]")));
        }
        let jitter = r.jitter.unwrap_or_else(|| need("raycast.jitter"));
        if !(0.0..=0.5).contains(&jitter) {
            return Err(bad("raycast.jitter", format!("{jitter}: the amplitude lies in 0 ..= 0.5 pixel")));
        }

        let s = &full.sampler;
        let f = &full.filter;
        let name = f.name.unwrap_or_else(|| need("filter.name"));
        let filter = Filter::of(
            name.kind,
            f.gauss_radius.unwrap_or_else(|| need("filter.gauss_radius")),
            f.gauss_sigma.unwrap_or_else(|| need("filter.gauss_sigma")),
            f.age_k.unwrap_or_else(|| need("filter.age_k")),
            f.dayal_weighting.unwrap_or_else(|| need("filter.dayal_weighting")),
            f.dayal_tube.unwrap_or_else(|| need("filter.dayal_tube")),
        );
        let seed = s.seed.unwrap_or_else(|| need("sampler.seed"));
        let raycast = RaycastSettings {
            width: i.width.unwrap_or_else(|| need("image.width")),
            height: i.height.unwrap_or_else(|| need("image.height")),
            step_voxels: step,
            ert_threshold: ert,
            jitter,
            jitter_seed: seed,
            background,
            aspect: None,
        };
        let variant = RaycastVariant {
            shading: r.shading.unwrap_or_else(|| need("raycast.shading")),
            empty_space_skipping: r.empty_space_skipping.unwrap_or_else(|| need("raycast.empty_space_skipping")),
            hardware_filter: r.hardware_filter.unwrap_or_else(|| need("raycast.hardware_filter")),
            volume_memory: r.volume_memory.unwrap_or_else(|| need("raycast.volume_memory")),
            lut: r.lut.unwrap_or_else(|| need("raycast.lut")),
            atlas_mb: r.atlas_mb.unwrap_or_else(|| need("raycast.atlas_mb")),
            upload_mb: r.upload_mb.unwrap_or_else(|| need("raycast.upload_mb")),
            // A measurement of `bench --only scaling`, not a scene setting.
            brick_steps: false,
        };
        let subgroup_size = s.subgroup_size.unwrap_or_else(|| need("sampler.subgroup_size"));
        let mut settings = FramelessSettings {
            raycast,
            variant,
            ratio: s.ratio.unwrap_or_else(|| need("sampler.ratio")),
            distribution: s.distribution.unwrap_or_else(|| need("sampler.distribution")),
            leaves: s.leaves.unwrap_or_else(|| need("sampler.leaves")),
            depth: s.depth.unwrap_or_else(|| need("sampler.depth")),
            jitter_pattern: s.jitter_pattern.unwrap_or_else(|| need("sampler.jitter_pattern")),
            tile_order: s.tile_order.unwrap_or_else(|| need("sampler.tile_order")),
            score: s.score.unwrap_or_else(|| need("sampler.score")),
            hit_states: s.hit_states.unwrap_or_else(|| need("sampler.hit_states")),
            hit_test: s.hit_test.unwrap_or_else(|| need("sampler.hit_test")),
            assess_budget: s.assess_budget.unwrap_or_else(|| need("sampler.assess_budget")),
            temporal: s.temporal.unwrap_or_else(|| need("sampler.temporal")),
            workgroup: s.workgroup.unwrap_or_else(|| need("sampler.workgroup")),
            half_colour: s.half_colour.unwrap_or_else(|| need("sampler.half_colour")),
            coherence: s.count_steps.unwrap_or_else(|| need("sampler.count_steps")),
            budget_ms: s.budget_ms.unwrap_or_else(|| need("sampler.budget_ms")),
            ratio_of: s.ratio_of.unwrap_or_else(|| need("sampler.ratio_of")),
            allocation: s.allocation.unwrap_or_else(|| need("sampler.allocation")),
            subgroup_size: (subgroup_size > 0).then_some(subgroup_size),
            check_every: s.check_every.unwrap_or_else(|| need("sampler.check_every")),
            reproject: s.reproject.unwrap_or_else(|| need("sampler.reproject")),
            predict: s.predict.unwrap_or_else(|| need("sampler.predict")),
            reproject_every: s.reproject_every.unwrap_or_else(|| need("sampler.reproject_every")),
            holes_first: s.holes_first.unwrap_or_else(|| need("sampler.holes_first")),
            image_sample_distance: s.image_sample_distance.unwrap_or_else(|| need("sampler.image_sample_distance")),
            limits: None,
            reconstruction: Reconstruction { filter, hit: name.hit },
            seed,
            ..FramelessSettings::default()
        };
        if s.min_area.is_some() || s.max_area.is_some() {
            let derived = settings.tree_limits();
            let limits = TreeLimits { min_area: s.min_area.unwrap_or(derived.min_area), max_area: s.max_area.unwrap_or(derived.max_area), ..derived };
            if limits.min_area == 0 || limits.min_area > limits.max_area {
                return Err(bad("sampler.min_area", format!("tile sizes {} ..= {} pixels: need 1 <= min_area <= max_area", limits.min_area, limits.max_area)));
            }
            settings.limits = Some(limits);
        }
        settings.check()?;
        let iterations = full.run.iterations.unwrap_or_else(|| need("run.iterations"));
        if iterations == 0 {
            return Err(bad("run.iterations", "at least 1"));
        }
        let tf = v.tf.clone().unwrap_or_else(|| need("volume.tf"));
        let orientation = v.orientation.unwrap_or_else(|| need("volume.orientation"));
        Ok(ResolvedScene { volume, tf, camera, motion, settings, iterations, every: full.run.every.unwrap_or_else(|| need("run.every")), orientation })
    }
}
