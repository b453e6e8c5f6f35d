//! The measuring loop: configurations run side by side, an iteration of each in turn, so
//! that drift of the machine hits them alike; per-stage GPU times summarised as mean, sigma,
//! min and the number of iterations after the warm-up.

use super::base_camera;
use crate::frameless::{FramelessRenderer, FramelessSettings};
use crate::gpu::Context;
use crate::frameless::sample::CoherenceStats;
use crate::scene::Motion;
use crate::measure::stats::Summary;
use crate::data::transfer::TransferFunction;
use crate::data::volume::Volume;
use crate::Error;

/// Per-stage times of one configuration.
#[derive(Clone, Debug)]
pub struct Measured {
    /// The configuration's label.
    pub label: String,
    /// Its stages, in loop order.
    pub stages: Vec<&'static str>,
    /// Each stage's GPU ms over the measured iterations.
    pub times: Vec<Summary>,
    /// A whole iteration's GPU ms.
    pub iteration: Summary,
    /// Summed over the measured iterations, when counting was on.
    pub coherence: Option<CoherenceStats>,
    /// (stage, GPU ns) of every measured iteration, for the trace.
    pub timeline: Vec<Vec<(String, f64)>>,
}

impl Measured {
    /// The summary of stage `name` (empty where it did not run).
    pub fn stage(&self, name: &str) -> Summary {
        self.stages.iter().position(|s| *s == name).map(|i| self.times[i]).unwrap_or_default()
    }
}

/// One configuration of an experiment.
pub struct Run<'a> {
    /// Its label in the report.
    pub label: String,
    /// The volume.
    pub volume: &'a Volume,
    /// The transfer function.
    pub tf: &'a TransferFunction,
    /// The renderer's settings.
    pub settings: FramelessSettings,
    /// The camera path.
    pub motion: Motion,
}

/// Runs the configurations side by side, one iteration of each in turn.
pub fn measure(ctx: &Context, runs: &[Run], warmup: u32, iterations: u32, mut tick: impl FnMut()) -> Result<Vec<Measured>, Error> {
    let mut renderers = Vec::with_capacity(runs.len());
    for run in runs {
        let renderer = FramelessRenderer::new(ctx, run.volume.clone(), run.tf, run.settings.clone())?;
        // SIMD utilisation is reported at a width: refuse one the device does not deliver.
        if run.settings.sampler.count_steps {
            renderer.subgroup_layout().require_delivered()?;
        }
        renderers.push(renderer);
    }
    let mut measured: Vec<Measured> = runs
        .iter()
        .map(|r| Measured { label: r.label.clone(), stages: r.settings.stages(), times: Vec::new(), iteration: Summary::default(), coherence: r.settings.sampler.count_steps.then(CoherenceStats::default), timeline: Vec::new() })
        .collect();
    let mut per_stage: Vec<Vec<Vec<f64>>> = measured.iter().map(|m| vec![Vec::new(); m.stages.len()]).collect();
    let mut per_iteration = vec![Vec::new(); runs.len()];
    let mut seconds = vec![0.0; runs.len()];
    for i in 0..warmup + iterations {
        for (k, renderer) in renderers.iter_mut().enumerate() {
            // A world-time camera path moves by the GPU time this configuration has taken.
            let times = renderer.iterate(&runs[k].motion.camera_at(&base_camera(), i, seconds[k]))?;
            seconds[k] += times.total_ms() / 1e3;
            if i < warmup {
                continue;
            }
            let row: Vec<f64> = measured[k].stages.iter().map(|s| times.ms(s)).collect();
            per_iteration[k].push(row.iter().sum());
            for (all, v) in per_stage[k].iter_mut().zip(row) {
                all.push(v);
            }
            if let (Some(total), Some(stats)) = (measured[k].coherence.as_mut(), renderer.coherence()?) {
                total.add(&stats);
            }
            measured[k].timeline.push(times.scopes.clone());
        }
        tick();
    }
    for (k, m) in measured.iter_mut().enumerate() {
        m.times = per_stage[k].iter().map(|v| Summary::of(v)).collect();
        m.iteration = Summary::of(&per_iteration[k]);
    }
    Ok(measured)
}

/// A time as the report prints it.
pub fn cell(s: Summary) -> String {
    format!("{:.2} ± {:.2} (min {:.2}, n {})", s.mean, s.sigma, s.min, s.runs)
}

