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
    /// The modelled warps' figures (`sampler.model_lanes`) summed over the measured
    /// iterations, when warps were modelled.
    pub modelled: Option<CoherenceStats>,
    /// The modelled warp width (0: none).
    pub model_lanes: u32,
    /// The modelled lines' figures (`sampler.model_lines`) summed over the measured
    /// iterations, when lines were modelled.
    pub lines: Option<crate::frameless::model_lines::LineStats>,
    /// The measured iterations that replayed for lines (every `sampler.model_lines_every`).
    pub lines_iterations: u32,
    /// (stage, GPU ns) of every measured iteration, for the trace.
    pub timeline: Vec<Vec<(String, f64)>>,
}

impl Measured {
    /// The summary of stage `name` (empty where it did not run).
    pub fn stage(&self, name: &str) -> Summary {
        self.stages.iter().position(|s| *s == name).map(|i| self.times[i]).unwrap_or_default()
    }
}

/// The stage times of one renderer's iterations, as `frameless run` and the experiments
/// record them: each stage's GPU ms an iteration after the first `warmup` (the first touch of
/// every buffer), their sums, and every recorded iteration's scopes (the trace).
#[derive(Clone, Debug, Default)]
pub struct StageRecord {
    /// The stages, in loop order.
    pub stages: Vec<&'static str>,
    warmup: u32,
    recorded: u32,
    /// Per stage, its GPU ms of each iteration after the warm-up.
    pub per_stage: Vec<Vec<f64>>,
    /// The sum of the stages of each iteration after the warm-up.
    pub per_iteration: Vec<f64>,
    /// (scope, GPU ns) of every iteration recorded, warm-up included.
    pub timeline: Vec<Vec<(String, f64)>>,
}

impl StageRecord {
    /// A record of `stages`, the first `warmup` iterations left out of the summaries.
    pub fn new(stages: Vec<&'static str>, warmup: u32) -> StageRecord {
        StageRecord { per_stage: vec![Vec::new(); stages.len()], stages, warmup, ..StageRecord::default() }
    }

    /// Records one iteration's `times`; returns its GPU ms of each stage.
    pub fn record(&mut self, times: &crate::gpu::StageTimes) -> Vec<f64> {
        let row: Vec<f64> = self.stages.iter().map(|s| times.ms(s)).collect();
        if self.recorded >= self.warmup {
            self.per_iteration.push(row.iter().sum());
            for (all, v) in self.per_stage.iter_mut().zip(&row) {
                all.push(*v);
            }
        }
        self.recorded += 1;
        self.timeline.push(times.scopes.clone());
        row
    }

    /// Each stage's summary after the warm-up.
    pub fn summaries(&self) -> Vec<Summary> {
        self.per_stage.iter().map(|v| Summary::of(v)).collect()
    }

    /// A whole iteration's summary after the warm-up.
    pub fn iteration(&self) -> Summary {
        Summary::of(&self.per_iteration)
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
    // The warm-up iterations are not recorded at all (no trace of them either).
    let mut records: Vec<StageRecord> = runs.iter().map(|r| StageRecord::new(r.settings.stages(), 0)).collect();
    let mut coherence: Vec<Option<CoherenceStats>> = runs.iter().map(|r| r.settings.sampler.count_steps.then(CoherenceStats::default)).collect();
    let mut modelled: Vec<Option<CoherenceStats>> = runs.iter().map(|r| (r.settings.sampler.model_lanes > 0).then(CoherenceStats::default)).collect();
    let mut lines: Vec<Option<crate::frameless::model_lines::LineStats>> = runs.iter().map(|r| r.settings.sampler.model_lines.then(Default::default)).collect();
    let mut replayed = vec![0u32; runs.len()];
    let mut seconds = vec![0.0; runs.len()];
    for i in 0..warmup + iterations {
        for (k, renderer) in renderers.iter_mut().enumerate() {
            // A world-time camera path moves by the GPU time this configuration has taken.
            let times = renderer.iterate(&runs[k].motion.camera_at(&base_camera(), i, seconds[k]))?;
            seconds[k] += times.total_ms() / 1e3;
            if i < warmup {
                continue;
            }
            records[k].record(&times);
            if let (Some(total), Some(stats)) = (coherence[k].as_mut(), renderer.coherence()?) {
                total.add(&stats);
            }
            if let (Some(total), Some(stats)) = (modelled[k].as_mut(), renderer.modelled_warps()?) {
                total.add(&stats);
            }
            if let (Some(total), Some(stats)) = (lines[k].as_mut(), renderer.modelled_lines()?) {
                total.add(&stats);
                replayed[k] += 1;
            }
        }
        tick();
    }
    Ok(runs
        .iter()
        .zip(records)
        .zip(coherence.into_iter().zip(modelled).zip(lines.into_iter().zip(replayed)))
        .map(|((run, record), ((coherence, modelled), (lines, lines_iterations)))| Measured { label: run.label.clone(), times: record.summaries(), iteration: record.iteration(), stages: record.stages, coherence, modelled, model_lanes: run.settings.sampler.model_lanes, lines, lines_iterations, timeline: record.timeline })
        .collect())
}

/// A time as the report prints it.
pub fn cell(s: Summary) -> String {
    format!("{:.2} ± {:.2} (min {:.2}, n {})", s.mean, s.sigma, s.min, s.runs)
}

