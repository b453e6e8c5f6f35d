//! `budget`: does the time budget hold? The frameless loop with `--budget-ms` (its sample
//! count set each iteration by `budget::SampleBudget` from the GPU time of the last), static
//! and rotating, the volume filling the view, at half and at twice the GPU time an iteration
//! takes at the default sample count. Per run: the GPU time per iteration after the first
//! `SETTLE` against the budget (the equal-time issue's goal: within 10% after 10 iterations),
//! the share of iterations within 10% of it, and the samples the controller chose.

use std::fmt::Write as _;

use super::equal_time::close_up;
use super::report::{Csv, Report};
use super::Setup;
// TOLERANCE: how close to the budget an iteration counts as held, the share `frameless run`
// judges its own budget by.
use crate::frameless::budget::TOLERANCE;
use crate::frameless::FramelessRenderer;
use crate::scene::Motion;
use crate::measure::stats::Summary;
use crate::Error;

/// Iterations the controller has before it is judged (the goal's 10).
pub(super) const SETTLE: u32 = 10;
/// Iterations at the default sample count that set the budgets (their median).
const PROBE: u32 = 10;
/// The budgets, as multiples of the probed iteration time.
const BUDGETS: [f64; 2] = [0.5, 2.0];

fn motions() -> [(&'static str, Motion); 2] {
    [("static", Motion::Static), ("rotating 2°", Motion::Rotate(2.0, glam::DVec3::Y))]
}

/// Progress ticks: per data set the probe, then every run.
pub(super) fn ticks(s: &Setup) -> u64 {
    let judged = s.plan.quality_iterations as u64;
    s.volumes.len() as u64 * (PROBE as u64 + (motions().len() * BUDGETS.len()) as u64 * (SETTLE as u64 + judged))
}

/// GPU ms of one iteration: the sum of its stages' timestamps.
fn iteration_ms(renderer: &mut FramelessRenderer, camera: &crate::data::camera::Camera) -> Result<f64, Error> {
    Ok(renderer.iterate(camera)?.total_ms())
}

pub(super) fn budget(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let base = close_up();
    let judged = s.plan.quality_iterations;
    let _ = writeln!(
        out.report,
        "\n## The time budget held, the volume filling the view\n\nThe frameless loop with a time budget (`--budget-ms`): each iteration's sample count follows from the GPU time of the last (`budget::SampleBudget`), starting from the default count ({} samples, ratio {}). Budgets: {} and {} times the median GPU time of {PROBE} static iterations at the default count. Judged over the {judged} iterations after the first {SETTLE}: GPU ms per iteration as mean ± sigma (min), the mean against the budget (goal of the equal-time issue: within {:.0}%), the share of iterations within {:.0}% of the budget, and the samples per iteration the controller chose (mean, and at the last iteration). Rotating: 2° an iteration about the vertical axis.\n\n| volume | motion | budget ms | GPU ms / iteration | mean / budget | iterations within {:.0}% | samples (mean) | samples (last) |\n|---|---|---|---|---|---|---|---|",
        s.base.samples_per_iteration(),
        s.base.sampler.ratio,
        BUDGETS[0],
        BUDGETS[1],
        100.0 * TOLERANCE,
        100.0 * TOLERANCE,
        100.0 * TOLERANCE
    );
    let mut csv = Csv::new(&["volume", "motion", "budget_ms", "iteration", "samples", "gpu_ms"]);
    let mut rows = Vec::new();
    for (spec, volume) in s.volumes.iter().map(|(spec, volume)| (spec.as_str(), volume)) {
        // The budgets follow from this device's time for this data set.
        let mut probe = FramelessRenderer::new(s.ctx, volume.clone(), &s.bone, s.base.clone())?;
        let mut probed = Vec::new();
        for _ in 0..PROBE {
            probed.push(iteration_ms(&mut probe, &base)?);
            out.progress.tick();
        }
        let default_ms = Summary::of(&probed).median;
        if !(default_ms.is_finite() && default_ms > 0.0) {
            return Err(Error::Settings(format!("budget, {spec}: the device timed an iteration at {default_ms} ms; a time budget needs its GPU timestamps")));
        }
        drop(probe);
        for (motion_name, motion) in motions() {
            for multiple in BUDGETS {
                let budget_ms = multiple * default_ms;
                let settings = s.base.with(|c| c.sampler.budget_ms = budget_ms);
                // The renderer's own budget (`SampleBudget`) sets each iteration's samples.
                let mut renderer = FramelessRenderer::new(s.ctx, volume.clone(), &s.bone, settings)?;
                let (mut times, mut samples) = (Vec::new(), Vec::new());
                for i in 0..SETTLE + judged {
                    let taken = renderer.samples();
                    let ms = iteration_ms(&mut renderer, &motion.camera(&base, i))?;
                    csv.row(&[spec.to_string(), motion_name.to_string(), format!("{budget_ms:.4}"), i.to_string(), taken.to_string(), format!("{ms:.4}")]);
                    if i >= SETTLE {
                        times.push(ms);
                        samples.push(taken as f64);
                    }
                    out.progress.tick();
                }
                let health = renderer.health()?;
                if !health.is_clean() {
                    return Err(Error::Settings(format!("budget, {spec} {motion_name} at {budget_ms:.2} ms: non-finite values {health:?}")));
                }
                let time = Summary::of(&times);
                let held = times.iter().filter(|&&ms| (ms - budget_ms).abs() <= TOLERANCE * budget_ms).count() as f64 / times.len().max(1) as f64;
                let last = samples.last().copied().unwrap_or(0.0);
                let mean_samples = Summary::of(&samples).mean;
                let _ = writeln!(
                    out.report,
                    "| {spec} | {motion_name} | {budget_ms:.2} | {:.3} ± {:.3} ({:.3}) | {:.3} | {:.0}% | {mean_samples:.0} | {last:.0} |",
                    time.mean,
                    time.sigma,
                    time.min,
                    time.mean / budget_ms,
                    100.0 * held
                );
                rows.push(serde_json::json!({
                    "volume": spec, "motion": motion_name, "budget_ms": budget_ms, "default_ms": default_ms,
                    "ms_per_iteration": time.mean, "ms_per_iteration_sigma": time.sigma, "ms_per_iteration_min": time.min,
                    "mean_over_budget": time.mean / budget_ms, "share_within_tolerance": held, "tolerance": TOLERANCE,
                    "samples_mean": mean_samples, "samples_last": last, "settle_iterations": SETTLE, "judged_iterations": judged,
                }));
            }
        }
    }
    out.write_csv("budget.csv", csv)?;
    out.json("budget", serde_json::json!(rows));
    Ok(())
}
