//! Scenes (plain data): what a run renders and which effects it asks for. A scene is a layer
//! of each section of `settings`, read from a TOML file and/or command-line flags, resolved
//! over the declared defaults into the renderer's settings. Only what a scene names is
//! compiled in and dispatched: shading, jitter, the deep-buffer ring (depth > 1), gradients
//! (Dayal's filter or the temporal score), the temporal term of `assess`, hit feedback
//! (hit-check score or hit filter), per-leaf sample counts (adaptive filters), the hit filter.

use std::path::Path;

use clap::Args;
use glam::DVec3;
use serde::{Deserialize, Serialize};

pub use crate::data::camera::Motion;
use crate::data::camera::Camera;
use crate::frameless::FramelessSettings;
use crate::data::settings::*;

pub use crate::data::settings::SceneSettings;
use crate::data::volume::{RawLayout, ReadOptions, VolumeSpec};

/// A bad scene: the key (`section.name`) and what is wrong with it.
pub type SceneError = crate::SettingError;

fn bad(key: &'static str, message: impl std::fmt::Display) -> SceneError {
    SceneError::new(key, message)
}

/// A scene: a layer of every section, every key optional. The same struct is a TOML file and
/// the command line's flags (`--ratio` sets `sampler.ratio`); `examples/scenes/reference.toml`
/// lists every key with its default (`settings::sections` declares them).
#[derive(Clone, Debug, Default, PartialEq, Args, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)] // each field is the layer of the section of its name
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
    #[command(flatten, next_help_heading = "Strategy (run, view)")]
    pub strategy: StrategySection,
}

/// Everything a renderer needs, checked.
#[derive(Clone, Debug)]
pub struct ResolvedScene {
    /// The volume to load (`volume.spec` with a raw file's layout).
    pub volume: VolumeSpec,
    /// The transfer function (`volume.tf`): a preset's name or a file.
    pub tf: String,
    /// The camera at the start (`[camera]`: the orbit, or the explicit eye and target).
    pub camera: Camera,
    /// The camera path (`camera.motion`).
    pub motion: Motion,
    /// The frameless renderer's settings (the framed renderer's: `settings.render()`).
    pub settings: FramelessSettings,
    /// The `[run]` keys (how long `frameless run` runs and what it writes).
    pub run: RunSettings,
    /// Whether the loaded volume is turned by its file's stated orientation.
    pub orientation: crate::data::settings::Orientation,
    /// The `[strategy]` keys (which method makes each image).
    pub strategy: StrategySettings,
}

impl Scene {
    /// `over`'s keys replace this scene's, key by key.
    pub fn overlay(&mut self, over: &Scene) {
        self.volume.overlay(&over.volume);
        self.image.overlay(&over.image);
        self.camera.overlay(&over.camera);
        self.raycast.overlay(&over.raycast);
        self.sampler.overlay(&over.sampler);
        self.filter.overlay(&over.filter);
        self.run.overlay(&over.run);
        self.strategy.overlay(&over.strategy);
    }

    /// This scene over the declared defaults, each key checked.
    pub fn settings(&self) -> Result<SceneSettings, SceneError> {
        Ok(SceneSettings {
            volume: self.volume.resolve()?,
            image: self.image.resolve()?,
            camera: self.camera.resolve()?,
            raycast: self.raycast.resolve()?,
            sampler: self.sampler.resolve()?,
            filter: self.filter.resolve()?,
            run: self.run.resolve()?,
            strategy: self.strategy.resolve()?,
        })
    }

    /// Reads a scene file; errors name the file, the line and the key.
    pub fn load(path: &Path) -> Result<Scene, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read scene file {}: {e}", path.display()))?;
        let mut scene = Scene::parse(&text).map_err(|e| format!("scene file {}: {e}", path.display()))?;
        // A relative volume path is relative to the scene file.
        if let Some(spec) = &scene.volume.spec {
            let relative = Path::new(spec);
            if relative.is_relative() {
                if let Some(dir) = path.parent().filter(|dir| relative.extension().is_some() || dir.join(relative).is_dir()) {
                    scene.volume.spec = Some(dir.join(relative).display().to_string());
                }
            }
        }
        if let (Some(table), Some(dir)) = (&scene.strategy.calibration, path.parent()) {
            if Path::new(table).is_relative() {
                scene.strategy.calibration = Some(dir.join(table).display().to_string());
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

    /// This scene over the defaults, checked, as the renderer's settings.
    pub fn resolve(&self) -> Result<ResolvedScene, SceneError> {
        let full = self.settings()?;
        let v = &full.volume;
        let raw = match (v.dims, v.dtype) {
            (Some(dims), Some(dtype)) => Some(RawLayout { dims: dims.0, dtype: dtype.into(), endian: v.endian, spacing: v.spacing.map(|s| s.0).unwrap_or([1.0; 3]) }),
            (None, None) => None,
            (None, Some(_)) => return Err(bad("volume.dims", "a raw file needs both dims (WxHxD) and dtype")),
            (Some(_), None) => return Err(bad("volume.dtype", "a raw file needs both dims (WxHxD) and dtype")),
        };
        let volume = VolumeSpec::parse(&v.spec, raw).map_err(|e| bad("volume.spec", e))?.reading(ReadOptions { allow_trailing: v.allow_trailing, array: v.array.clone(), series: v.series.clone() });

        let c = &full.camera;
        let camera = match (c.eye, c.target) {
            (Some(eye), Some(target)) => Camera { eye: DVec3::from(eye.0), target: DVec3::from(target.0), up: DVec3::from(c.up.0), fov_y_degrees: c.fov },
            (None, None) => Camera::orbit(c.azimuth, c.elevation, c.distance, c.fov),
            (Some(_), None) => return Err(bad("camera.target", "eye and target go together")),
            (None, Some(_)) => return Err(bad("camera.eye", "eye and target go together")),
        };
        camera.validate().map_err(|e| bad("camera", e))?;

        let settings = FramelessSettings::of(&full);
        settings.check()?;
        Ok(ResolvedScene { volume, tf: v.tf.clone(), camera, motion: c.motion, settings, run: full.run.clone(), orientation: v.orientation, strategy: full.strategy.clone() })
    }
}
