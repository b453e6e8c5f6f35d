//! The counter gate: deterministic counts of the sampler's work on a few fixed, seeded scenes
//! (ray-marching steps, the warp iterations and warps of modelled 32-lane warps, and the
//! distinct 64-byte lines of volume memory their reads touch), held
//! against a checked-in baseline (`tests/counters/baseline.json`). Counts do not suffer the
//! timing noise of a shared CPU device, so a change that costs the sampler work (a worse layout,
//! more steps a ray) fails a test even where a benchmark could not tell. `frameless counters`
//! prints what moved; `--record` writes the baseline again.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::data::camera::Camera;
use crate::data::settings::{Distribution, TileOrder};
use crate::data::transfer::TransferFunction;
use crate::data::volume::procedural;
use crate::frameless::model_lines::LineStats;
use crate::frameless::sample::CoherenceStats;
use crate::frameless::{FramelessRenderer, FramelessSettings};
use crate::gpu::Context;
use crate::Error;

/// The modelled warp width the gate counts at (the GPUs' 32 lanes).
pub const GATE_LANES: u32 = 32;
/// Iterations a scene runs (the tree adapts between them).
pub const GATE_ITERATIONS: u32 = 4;
/// Where no exact match is to be expected (another device or driver than the baseline's,
/// whose float march may end a ray a step apart), the relative change a count may show.
pub const OTHER_DEVICE_TOLERANCE: f64 = 0.02;

/// One scene of the gate: a procedural volume at a small size, seeded settings.
#[derive(Clone, Debug)]
pub struct GateScene {
    /// Its name in the baseline.
    pub name: &'static str,
    /// The procedural volume and its largest side.
    pub volume: (&'static str, u32),
    /// The settings (model_lanes set by `count`).
    pub settings: FramelessSettings,
}

/// The gate's scenes: bucky and jet, the three distributions, both coherent tile orders.
pub fn scenes() -> Vec<GateScene> {
    let base = |distribution: Distribution, order: TileOrder| {
        FramelessSettings::default().with(|c| { (c.image.width, c.image.height) = (64, 48); c.sampler.leaves = 32; c.sampler.ratio = 0.5; c.sampler.seed = 7; c.sampler.distribution = distribution; c.sampler.tile_order = order; })
    };
    vec![
        GateScene { name: "bucky coherent", volume: ("bucky", 32), settings: base(Distribution::Coherent, TileOrder::Permuted) },
        GateScene { name: "bucky coherent strata", volume: ("bucky", 32), settings: base(Distribution::Coherent, TileOrder::Strata) },
        GateScene { name: "bucky random", volume: ("bucky", 32), settings: base(Distribution::Random, TileOrder::Permuted) },
        GateScene { name: "jet coherent", volume: ("jet", 48), settings: base(Distribution::Coherent, TileOrder::Permuted) },
        GateScene { name: "jet tiles", volume: ("jet", 48), settings: base(Distribution::Tiles, TileOrder::Permuted) },
    ]
}

/// What a scene's iterations did, summed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counts {
    /// Ray-marching steps of all samples.
    pub steps: u64,
    /// Warp iterations of `GATE_LANES`-lane warps (each warp's slowest lane's steps).
    pub warp_iterations: u64,
    /// Those warps that marched a step.
    pub warps: u64,
    /// Sum over live lanes of the L1 pixel distance to their warp's centroid.
    pub spread: u64,
    /// Distinct 64-byte lines of volume memory the warps' reads touched (`model_lines`).
    #[serde(default)]
    pub lines: u64,
    /// The warps' reads (requests) that touched them.
    #[serde(default)]
    pub requests: u64,
}

impl Counts {
    fn of(stats: &CoherenceStats, lines: &LineStats) -> Counts {
        Counts { steps: stats.lane_steps, warp_iterations: stats.warp_iterations(GATE_LANES), warps: stats.subgroups as u64, spread: stats.spread, lines: lines.lines, requests: lines.requests }
    }

    /// Each count by name.
    pub fn named(&self) -> [(&'static str, u64); 6] {
        [("steps", self.steps), ("warp_iterations", self.warp_iterations), ("warps", self.warps), ("spread", self.spread), ("lines", self.lines), ("requests", self.requests)]
    }
}

/// The checked-in baseline: where it was recorded and each scene's counts.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    /// The device and driver it was recorded on (exact comparison there).
    pub device: String,
    /// See `device`.
    pub driver: String,
    /// The modelled width and iterations (the baseline is void if they change).
    pub lanes: u32,
    /// See `lanes`.
    pub iterations: u32,
    /// By scene name.
    pub scenes: BTreeMap<String, Counts>,
}

/// Runs `scene` for `GATE_ITERATIONS` iterations with warps modelled at `GATE_LANES` and sums
/// its counts.
pub fn count(ctx: &Context, scene: &GateScene) -> Result<Counts, Error> {
    let tf = TransferFunction::preset("bone").map_err(|e| Error::Settings(e.to_string()))?;
    let volume = procedural(scene.volume.0, Some(scene.volume.1)).map_err(|e| Error::Settings(e.to_string()))?;
    let settings = scene.settings.clone().with(|c| { c.sampler.model_lanes = GATE_LANES; c.sampler.model_lines = true; });
    let mut renderer = FramelessRenderer::new(ctx, volume, &tf, settings)?;
    let (mut total, mut lines) = (CoherenceStats::default(), LineStats::default());
    for i in 0..GATE_ITERATIONS {
        renderer.iterate(&Camera::orbit(30.0 + 5.0 * i as f64, 20.0, 1.6, 40.0))?;
        total.add(&renderer.modelled_warps()?.unwrap_or_default());
        lines.add(&renderer.modelled_lines()?.unwrap_or_default());
    }
    if lines.mismatches > 0 {
        return Err(Error::Settings(format!("{}: the modelled lines' replay took other steps than the sampler in {} lanes", scene.name, lines.mismatches)));
    }
    Ok(Counts::of(&total, &lines))
}

/// Every scene's counts on `ctx`, as a baseline.
pub fn record(ctx: &Context) -> Result<Baseline, Error> {
    let mut counted = BTreeMap::new();
    for scene in scenes() {
        counted.insert(scene.name.to_string(), count(ctx, &scene)?);
    }
    Ok(Baseline { device: ctx.info().name.clone(), driver: ctx.info().driver_name.clone(), lanes: GATE_LANES, iterations: GATE_ITERATIONS, scenes: counted })
}

/// How far a count may move against `baseline` on `ctx`: not at all on the device and driver
/// it was recorded on (the seeds make every count exact there), `OTHER_DEVICE_TOLERANCE`
/// elsewhere.
pub fn tolerance(baseline: &Baseline, ctx: &Context) -> f64 {
    if baseline.device == ctx.info().name && baseline.driver == ctx.info().driver_name { 0.0 } else { OTHER_DEVICE_TOLERANCE }
}

/// Each count of `now` that moved from `then` by more than `tolerance` (relative), as a line:
/// scene, count, baseline, now, change.
pub fn moved(scene: &str, then: &Counts, now: &Counts, tolerance: f64) -> Vec<String> {
    then.named()
        .iter()
        .zip(now.named())
        .filter(|((_, a), (_, b))| (*b as f64 - *a as f64).abs() > tolerance * *a as f64)
        .map(|((name, a), (_, b))| format!("{scene}: {name} {a} -> {b} ({:+.2}%)", 100.0 * (b as f64 - *a as f64) / (*a).max(1) as f64))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_count_moves_only_past_its_tolerance() {
        let then = Counts { steps: 1000, warp_iterations: 200, warps: 10, spread: 50, lines: 400, requests: 300 };
        assert!(moved("s", &then, &then, 0.0).is_empty());
        let now = Counts { steps: 1010, ..then };
        assert_eq!(moved("s", &then, &now, 0.0), ["s: steps 1000 -> 1010 (+1.00%)"]);
        assert!(moved("s", &then, &now, 0.02).is_empty());
    }
}
