//! Scenes (plain data): what a run renders and which effects it asks for, from a TOML file
//! and/or command-line flags, and the camera paths that move the view between iterations.
//! Only what a scene names is compiled in and dispatched: shading, jitter, the deep-buffer
//! ring (depth > 1), gradients (Dayal's filter or the temporal score), the temporal term of
//! `assess`, hit feedback (hit-check score or hit filter), per-leaf sample counts (adaptive
//! filters), the hit filter kernel.

use std::path::Path;

use glam::DVec3;
use serde::Deserialize;

use crate::camera::Camera;
use crate::frameless::FramelessSettings;
use crate::raycast::{RaycastSettings, RaycastVariant};
use crate::reconstruct::{AgeWeighting, Filter, Reconstruction};
use crate::sample::{Distribution, JitterPattern};
use crate::tree::{HitStates, HitTest, ScoreMode, TreeLimits};
use crate::volume::{DataType, Endian, RawLayout, VolumeSpec};

/// A camera path, applied to a base camera at each iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Motion {
    Static,
    /// Orbit about an axis (world coordinates, through the target), degrees per iteration.
    Rotate(f64, DVec3),
    /// Move eye and target in the image plane, world units (right, up) per iteration.
    Shift(f64, f64),
    /// Jump by (right, up) at one iteration.
    SuddenShift(f64, f64, u32),
    /// Move by (right, up) in total, spread evenly over `duration` iterations from `start`.
    GradualShift(f64, f64, u32, u32),
    /// Multiply the distance to the target by this factor per iteration.
    Zoom(f64),
    /// Move back and forth between -(right, up) and +(right, up) at constant speed, one
    /// round trip every `period` iterations (a shift that stays in view however long it runs).
    Sway(f64, f64, u32),
}

impl Motion {
    /// `static`, `rotate:DEG` (about the vertical axis) or `rotate:DEG@X,Y,Z`, `shift:DX,DY`, `sudden_shift:DX,DY@ITER`,
    /// `gradual_shift:DX,DY@START+DURATION`, `zoom:FACTOR`, `sway:DX,DY@PERIOD`.
    pub fn parse(text: &str) -> Result<Motion, String> {
        let bad = || format!("bad motion '{text}': use static, rotate:DEG[@X,Y,Z], shift:DX,DY, sudden_shift:DX,DY@ITER, gradual_shift:DX,DY@START+DURATION, zoom:FACTOR or sway:DX,DY@PERIOD");
        let number = |s: &str| s.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(bad);
        let pair = |s: &str| -> Result<(f64, f64), String> {
            let (a, b) = s.split_once(',').ok_or_else(bad)?;
            Ok((number(a)?, number(b)?))
        };
        let (kind, arguments) = text.split_once(':').unwrap_or((text, ""));
        Ok(match kind {
            "static" => Motion::Static,
            "rotate" => {
                let (degrees, axis) = match arguments.split_once('@') {
                    Some((degrees, axis)) => {
                        let v: Vec<f64> = axis.split(',').map(number).collect::<Result<_, _>>()?;
                        let axis = match v.as_slice() {
                            [x, y, z] => DVec3::new(*x, *y, *z),
                            _ => return Err(bad()),
                        };
                        if !(axis.length() > 1e-12) {
                            return Err(format!("motion '{text}': the rotation axis must not be zero"));
                        }
                        (degrees, axis.normalize())
                    }
                    None => (arguments, DVec3::Y),
                };
                Motion::Rotate(number(degrees)?, axis)
            }
            "shift" => {
                let (dx, dy) = pair(arguments)?;
                Motion::Shift(dx, dy)
            }
            "sudden_shift" => {
                let (delta, at) = arguments.split_once('@').ok_or_else(bad)?;
                let (dx, dy) = pair(delta)?;
                Motion::SuddenShift(dx, dy, at.trim().parse().map_err(|_| bad())?)
            }
            "gradual_shift" => {
                let (delta, when) = arguments.split_once('@').ok_or_else(bad)?;
                let (start, duration) = when.split_once('+').ok_or_else(bad)?;
                let (dx, dy) = pair(delta)?;
                let duration: u32 = duration.trim().parse().map_err(|_| bad())?;
                Motion::GradualShift(dx, dy, start.trim().parse().map_err(|_| bad())?, duration.max(1))
            }
            "sway" => {
                let (amplitude, period) = arguments.split_once('@').ok_or_else(bad)?;
                let (dx, dy) = pair(amplitude)?;
                let period: u32 = period.trim().parse().map_err(|_| bad())?;
                if period < 2 {
                    return Err(format!("motion '{text}': the period is at least 2 iterations"));
                }
                Motion::Sway(dx, dy, period)
            }
            "zoom" => {
                let factor = number(arguments)?;
                if factor <= 0.0 {
                    return Err(bad());
                }
                Motion::Zoom(factor)
            }
            _ => return Err(bad()),
        })
    }

    /// The camera at `iteration`.
    pub fn camera(&self, base: &Camera, iteration: u32) -> Camera {
        let basis = base.basis();
        let shifted = |dx: f64, dy: f64| {
            let delta = basis.right * dx + basis.up * dy;
            Camera { eye: base.eye + delta, target: base.target + delta, ..*base }
        };
        let i = iteration as f64;
        match *self {
            Motion::Static => *base,
            Motion::Rotate(degrees, axis) => {
                let rotation = glam::DQuat::from_axis_angle(axis, (degrees * i).to_radians());
                Camera { eye: base.target + rotation * (base.eye - base.target), ..*base }
            }
            Motion::Shift(dx, dy) => shifted(dx * i, dy * i),
            Motion::SuddenShift(dx, dy, at) => {
                if iteration >= at {
                    shifted(dx, dy)
                } else {
                    *base
                }
            }
            Motion::GradualShift(dx, dy, start, duration) => {
                let t = ((i - start as f64) / duration as f64).clamp(0.0, 1.0);
                shifted(dx * t, dy * t)
            }
            Motion::Zoom(factor) => Camera { eye: base.target + (base.eye - base.target) * factor.powf(i), ..*base },
            Motion::Sway(dx, dy, period) => {
                // A triangle wave through 0 at iteration 0: 0 -> 1 -> -1 -> 0 per period.
                let phase = (iteration % period) as f64 / period as f64;
                let t = if phase < 0.25 { 4.0 * phase } else if phase < 0.75 { 2.0 - 4.0 * phase } else { 4.0 * phase - 4.0 };
                shifted(dx * t, dy * t)
            }
        }
    }
}

/// A bad scene: the key (`section.name`) and what is wrong with it.
pub type SceneError = crate::SettingError;

fn bad(key: &'static str, message: impl std::fmt::Display) -> SceneError {
    SceneError::new(key, message)
}

/// A scene as written in a TOML file; every key is optional (the defaults are shown by
/// `examples/scenes/reference.toml`). Command-line flags override single keys.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scene {
    pub volume: VolumeSection,
    pub image: ImageSection,
    pub camera: CameraSection,
    pub raycast: RaycastSection,
    pub sampler: SamplerSection,
    pub filter: FilterSection,
    pub run: RunSection,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VolumeSection {
    /// `bucky`, `jet`, `chameleon` (`NAME@N`) or a file; relative paths from the scene file.
    pub spec: String,
    pub dims: Option<String>,
    pub dtype: Option<String>,
    pub endian: String,
    pub spacing: Option<[f64; 3]>,
    /// A transfer-function preset or a ParaView colour-map .json.
    pub tf: String,
}

impl Default for VolumeSection {
    fn default() -> Self {
        VolumeSection { spec: "bucky".into(), dims: None, dtype: None, endian: "little".into(), spacing: None, tf: "bone".into() }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImageSection {
    pub width: u32,
    pub height: u32,
    pub background: [f64; 3],
}

impl Default for ImageSection {
    fn default() -> Self {
        let r = RaycastSettings::default();
        ImageSection { width: r.width, height: r.height, background: r.background }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraSection {
    pub azimuth: f64,
    pub elevation: f64,
    /// In units of the volume's longest side.
    pub distance: f64,
    pub fov: f64,
    pub eye: Option<[f64; 3]>,
    pub target: Option<[f64; 3]>,
    pub up: [f64; 3],
    /// The camera path, as `--motion`.
    pub motion: String,
}

impl Default for CameraSection {
    fn default() -> Self {
        CameraSection { azimuth: 30.0, elevation: 20.0, distance: 2.2, fov: 40.0, eye: None, target: None, up: [0.0, 1.0, 0.0], motion: "static".into() }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RaycastSection {
    /// Sample distance along a ray, in voxels.
    pub step: f64,
    /// Early ray termination threshold.
    pub ert: f64,
    pub shading: bool,
    pub empty_space_skipping: bool,
    pub hardware_filter: bool,
}

impl Default for RaycastSection {
    fn default() -> Self {
        RaycastSection { step: 1.0, ert: 0.99, shading: false, empty_space_skipping: true, hardware_filter: false }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SamplerSection {
    pub ratio: f64,
    pub distribution: String,
    pub leaves: u32,
    pub depth: u32,
    pub score: String,
    /// How long leaf hit states hold: per_view or sticky (the thesis').
    pub hit_states: String,
    /// What makes a ray a hit for those states: box (the thesis') or matter.
    pub hit_test: String,
    /// Sub-pixel jitter amplitude, 0 ..= 0.5 pixel.
    pub jitter: f64,
    pub jitter_pattern: String,
    pub seed: u32,
    pub assess_budget: u32,
    /// Weight of the temporal term of the tile score (0: off).
    pub temporal: f32,
    /// Invocations per workgroup of the sampling kernel: 32, 48, 64, 128 or 256.
    pub workgroup: u32,
    /// Deep-buffer colours as f16 instead of f32.
    pub half_colour: bool,
    /// Lanes per subgroup of the sampling kernel (needs subgroup size control); 0: the
    /// device's choice.
    pub subgroup_size: u32,
    pub min_area: Option<u32>,
    pub max_area: Option<u32>,
}

impl Default for SamplerSection {
    fn default() -> Self {
        let f = FramelessSettings::default();
        SamplerSection {
            ratio: f.ratio,
            distribution: f.distribution.name().into(),
            leaves: f.leaves,
            depth: f.depth,
            score: f.score.name().into(),
            hit_states: f.hit_states.name().into(),
            hit_test: f.hit_test.name().into(),
            jitter: 0.0,
            jitter_pattern: "random".into(),
            seed: 0,
            assess_budget: f.assess_budget,
            temporal: f.temporal,
            workgroup: f.workgroup,
            half_colour: f.half_colour,
            subgroup_size: 0,
            min_area: None,
            max_area: None,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterSection {
    /// `NAME` or `NAME+hit`.
    pub name: String,
    pub gauss_radius: u32,
    pub gauss_sigma: f32,
    pub age_k: u32,
    pub dayal_weighting: String,
    pub dayal_tube: bool,
}

impl Default for FilterSection {
    fn default() -> Self {
        FilterSection { name: "raw".into(), gauss_radius: 3, gauss_sigma: 1.5, age_k: 5, dayal_weighting: "exp".into(), dayal_tube: false }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSection {
    pub iterations: u32,
    /// Write a PNG every this many iterations (0: only the last).
    pub every: u32,
}

impl Default for RunSection {
    fn default() -> Self {
        RunSection { iterations: 100, every: 0 }
    }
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
}

impl Scene {
    /// Reads a scene file; errors name the file, the line and the key.
    pub fn load(path: &Path) -> Result<Scene, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read scene file {}: {e}", path.display()))?;
        let mut scene = Scene::parse(&text).map_err(|e| format!("scene file {}: {e}", path.display()))?;
        // A relative volume path is relative to the scene file.
        let relative = Path::new(&scene.volume.spec);
        if relative.is_relative() && relative.extension().is_some() {
            if let Some(dir) = path.parent() {
                scene.volume.spec = dir.join(relative).display().to_string();
            }
        }
        Ok(scene)
    }

    pub fn parse(text: &str) -> Result<Scene, String> {
        toml::from_str(text).map_err(|e| e.to_string().trim_end().replace('\n', " "))
    }

    /// Checks every key and builds the renderer settings.
    pub fn resolve(&self) -> Result<ResolvedScene, SceneError> {
        let v = &self.volume;
        let raw = match (&v.dims, &v.dtype) {
            (Some(dims), Some(dtype)) => Some(RawLayout {
                dims: RawLayout::parse_dims(dims).map_err(|e| bad("volume.dims", e))?,
                dtype: DataType::parse(dtype).map_err(|e| bad("volume.dtype", e))?,
                endian: Endian::parse(&v.endian).map_err(|e| bad("volume.endian", e))?,
                spacing: v.spacing.unwrap_or([1.0; 3]),
            }),
            (None, None) => None,
            (None, Some(_)) => return Err(bad("volume.dims", "a raw file needs both dims (WxHxD) and dtype")),
            (Some(_), None) => return Err(bad("volume.dtype", "a raw file needs both dims (WxHxD) and dtype")),
        };
        if let Some(spacing) = v.spacing {
            if spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
                return Err(bad("volume.spacing", format!("{spacing:?}: spacings must be positive")));
            }
        }
        let volume = VolumeSpec::parse(&v.spec, raw).map_err(|e| bad("volume.spec", e))?;

        let i = &self.image;
        if i.background.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err(bad("image.background", format!("{:?}: components lie in 0 ..= 1", i.background)));
        }

        let c = &self.camera;
        let camera = match (c.eye, c.target) {
            (Some(eye), Some(target)) => Camera { eye: DVec3::from(eye), target: DVec3::from(target), up: DVec3::from(c.up), fov_y_degrees: c.fov },
            (None, None) => Camera::orbit(c.azimuth, c.elevation, c.distance, c.fov),
            (Some(_), None) => return Err(bad("camera.target", "eye and target go together")),
            (None, Some(_)) => return Err(bad("camera.eye", "eye and target go together")),
        };
        camera.validate().map_err(|e| bad("camera", e))?;
        let motion = Motion::parse(&c.motion).map_err(|e| bad("camera.motion", e))?;

        let r = &self.raycast;
        if !(r.step.is_finite() && r.step > 0.0) {
            return Err(bad("raycast.step", format!("{}: the step must be a positive number of voxels", r.step)));
        }
        if !(r.ert > 0.0 && r.ert <= 1.0) {
            return Err(bad("raycast.ert", format!("{}: the threshold lies in (0, 1]", r.ert)));
        }

        let s = &self.sampler;
        if !(0.0..=0.5).contains(&s.jitter) {
            return Err(bad("sampler.jitter", format!("{}: the amplitude lies in 0 ..= 0.5 pixel", s.jitter)));
        }
        let distribution = Distribution::parse(&s.distribution).map_err(|e| bad("sampler.distribution", e))?;
        let score = ScoreMode::parse(&s.score).map_err(|e| bad("sampler.score", e))?;
        let hit_states = HitStates::parse(&s.hit_states).map_err(|e| bad("sampler.hit_states", e))?;
        let hit_test = HitTest::parse(&s.hit_test).map_err(|e| bad("sampler.hit_test", e))?;
        let jitter_pattern = JitterPattern::parse(&s.jitter_pattern).map_err(|e| bad("sampler.jitter_pattern", e))?;

        let f = &self.filter;
        let mut reconstruction = Reconstruction::parse(&f.name).map_err(|e| bad("filter.name", e))?;
        reconstruction.filter = match reconstruction.filter {
            Filter::Gauss { .. } => Filter::Gauss { radius: f.gauss_radius, sigma: f.gauss_sigma },
            Filter::Age { .. } => Filter::Age { k: f.age_k },
            Filter::Dayal { .. } => Filter::Dayal { weighting: AgeWeighting::parse(&f.dayal_weighting).map_err(|e| bad("filter.dayal_weighting", e))?, tube: f.dayal_tube },
            other => other,
        };

        let raycast = RaycastSettings {
            width: i.width,
            height: i.height,
            step_voxels: r.step,
            ert_threshold: r.ert,
            jitter: s.jitter,
            jitter_seed: s.seed,
            background: i.background,
        };
        let variant = RaycastVariant { shading: r.shading, empty_space_skipping: r.empty_space_skipping, hardware_filter: r.hardware_filter };
        let mut settings = FramelessSettings {
            raycast,
            variant,
            ratio: s.ratio,
            distribution,
            leaves: s.leaves,
            depth: s.depth,
            jitter_pattern,
            score,
            hit_states,
            hit_test,
            assess_budget: s.assess_budget,
            temporal: s.temporal,
            workgroup: s.workgroup,
            half_colour: s.half_colour,
            subgroup_size: (s.subgroup_size > 0).then_some(s.subgroup_size),
            limits: None,
            reconstruction,
            seed: s.seed,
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
        if self.run.iterations == 0 {
            return Err(bad("run.iterations", "at least 1"));
        }
        Ok(ResolvedScene { volume, tf: v.tf.clone(), camera, motion, settings, iterations: self.run.iterations, every: self.run.every })
    }
}

