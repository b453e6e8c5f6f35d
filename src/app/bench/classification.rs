//! `classification`: what pre-integration and adaptive steps buy: the framed ray caster's GPU
//! time and error at each step, each sample classified (post) and each step's segment
//! pre-integrated, with fixed and adaptive steps (`raycast.adaptive`), on every
//! data set, through the default transfer function (bone: smooth ramps) and through a thin
//! shell (`shell`: a narrow peak, the detail between samples pre-integration is for). The error is against a framed image at step 1/8, pre-integrated: both
//! classifications converge to the same integral of the trilinear field as the step shrinks,
//! and the report states how far the post-classified image at 1/8 still lies from it (the
//! reference's own uncertainty).

use std::fmt::Write as _;

use super::measure::cell;
use super::report::{Csv, Report};
use super::{turned_cameras, Setup, TURNED_CAMERAS as CAMERAS, TURN_DEGREES};
use crate::data::settings::Classification;
use crate::data::transfer::TransferFunction;
use crate::framed::raycast::RenderSettings;
use crate::framed::render::FramedRenderer;
use crate::measure::quality;
use crate::measure::stats::Summary;
use crate::Error;

/// The configurations measured: (classification, step in voxels, adaptive steps' error; 0 off).
pub(super) const CONFIGURATIONS: [(Classification, f64, f64); 10] = [
    (Classification::Post, 0.5, 0.0),
    (Classification::Post, 1.0, 0.0),
    (Classification::Post, 2.0, 0.0),
    (Classification::Preintegrated, 1.0, 0.0),
    (Classification::Preintegrated, 2.0, 0.0),
    (Classification::Preintegrated, 4.0, 0.0),
    (Classification::Post, 0.5, ADAPTIVE),
    (Classification::Post, 1.0, ADAPTIVE),
    (Classification::Preintegrated, 1.0, ADAPTIVE),
    (Classification::Preintegrated, 2.0, ADAPTIVE),
];

/// The adaptive steps' error measured (`raycast.adaptive`).
pub(super) const ADAPTIVE: f64 = 0.1;

/// The reference's step, voxels.
pub(super) const REFERENCE_STEP: f64 = 0.125;

/// The transfer functions: the experiments' default and a thin shell.
const TRANSFER_FUNCTIONS: [&str; 2] = ["bone", "shell"];

/// Progress ticks: a configuration's renders at each camera, per data set and transfer function.
pub(super) fn ticks(s: &Setup) -> u64 {
    s.volumes.len() as u64 * TRANSFER_FUNCTIONS.len() as u64 * CONFIGURATIONS.len() as u64 * CAMERAS as u64
}

/// Renders each configuration `s.plan.iterations` times at each camera (timed; the first image
/// scored), per data set and transfer function, and writes the table, `classification.csv` and the JSON rows with a
/// summary: pre-integrated at step 2 against post-classified at step 1 (the goal: at
/// least as accurate at no more than 0.6x the time), and each adaptive configuration against
/// the same with fixed steps.
pub(super) fn classification(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let base = s.base.render();
    let with = |classification: Classification, step: f64, adaptive: f64| -> RenderSettings { base.with(|r| { r.raycast.classification = classification; r.raycast.step = step; r.raycast.adaptive = adaptive; }) };
    let cameras = turned_cameras();
    let mut csv = Csv::new(&["volume", "tf", "classification", "step", "adaptive", "ms_mean", "ms_sigma", "ms_min", "psnr_db", "front"]);
    let mut rows = Vec::new();
    let mut summary = Vec::new();
    let mut adaptive_summary = Vec::new();
    let _ = writeln!(
        out.report,
        "\n## Classification: post against pre-integrated, at each step\n\nThe framed ray caster at {}x{}, {CAMERAS} cameras ({TURN_DEGREES}° apart about the vertical axis), {} timed renders each (GPU time of the `raycast` stage: mean ± sigma, min, n); the configurations' renders interleaved; the error (PSNR of the mean squared error over the cameras) against a framed image at step {REFERENCE_STEP}, pre-integrated. Pre-integration's table (256 x 256 entries, the `preintegrate` stage) is built once when the renderer is made, its time beside; `on the front`: no other configuration is as fast (by the mean) and as accurate, and better in one. Adaptive steps (`raycast.adaptive = {ADAPTIVE}`): a step spans up to 8 where a macro cell's values are nearly transparent or nearly uniform under the transfer function; `step` is then the shortest.\n",
        base.image.width, base.image.height, s.plan.iterations
    );
    let tfs: Vec<(&str, TransferFunction)> = TRANSFER_FUNCTIONS.iter().map(|&name| TransferFunction::preset(name).map(|tf| (name, tf))).collect::<Result<_, _>>().map_err(|e| Error::Settings(e.to_string()))?;
    for ((spec, volume), (tf_name, tf)) in s.volumes.iter().flat_map(|v| tfs.iter().map(move |t| (v, t))) {
        let tf_name = *tf_name;
        let (truth, spread_db) = converged(s.ctx, volume, tf, &cameras, |c| with(c, REFERENCE_STEP, 0.0))?;
        let _ = writeln!(out.report, "{spec}, {tf_name}: post-classified at step {REFERENCE_STEP} shows {spread_db:.1} dB against the reference.\n\n| {spec}, {tf_name} | step | adaptive | GPU ms (raycast) | PSNR dB | table built, ms | on the front |\n|---|---|---|---|---|---|---|");
        let mut renderers: Vec<FramedRenderer> = CONFIGURATIONS.iter().map(|&(classification, step, adaptive)| FramedRenderer::new(s.ctx, volume.clone(), tf, with(classification, step, adaptive))).collect::<Result<_, _>>()?;
        let (times, errors) = interleaved(&mut renderers, &cameras, &truth, s.plan.iterations, &mut || (0..CONFIGURATIONS.len()).for_each(|_| out.progress.tick()))?;
        let measured: Vec<_> = CONFIGURATIONS.iter().enumerate().map(|(i, &(classification, step, adaptive))| (classification, step, adaptive, times[i], quality::psnr_of_mse(errors[i].iter().sum::<f64>() / errors[i].len() as f64))).collect();
        let fronts = front_of(&measured.iter().map(|m| (m.3.mean, m.4)).collect::<Vec<_>>());
        for ((renderer, m), &front) in renderers.iter().zip(&measured).zip(&fronts) {
            let &(classification, step, adaptive, time, psnr) = m;
            let built = renderer.preintegrate_ms();
            let built_cell = built.map_or("(none)".to_string(), |b| format!("{b:.2}"));
            let adaptive_cell = if adaptive > 0.0 { adaptive.to_string() } else { "off".to_string() };
            let _ = writeln!(out.report, "| {} | {step} | {adaptive_cell} | {} | {psnr:.2} | {built_cell} | {} |", classification.name(), cell(time), if front { "yes" } else { "" });
            csv.row(&[spec.clone(), tf_name.to_string(), classification.name().to_string(), step.to_string(), adaptive.to_string(), format!("{:.4}", time.mean), format!("{:.4}", time.sigma), format!("{:.4}", time.min), format!("{psnr:.4}"), front.to_string()]);
            rows.push(serde_json::json!({ "volume": spec, "tf": tf_name, "classification": classification.name(), "step": step, "adaptive": adaptive, "ms": { "mean": time.mean, "sigma": time.sigma, "min": time.min, "runs": time.runs }, "psnr_db": psnr, "table_ms": built, "front": front }));
        }
        let find = |c: Classification, step: f64, adaptive: f64| measured.iter().find(|m| m.0 == c && m.1 == step && m.2 == adaptive).map(|m| (m.3, m.4));
        let mut compared = Vec::new();
        for &(classification, step, adaptive) in CONFIGURATIONS.iter().filter(|c| c.2 > 0.0) {
            if let (Some(fixed), Some(long)) = (find(classification, step, 0.0), find(classification, step, adaptive)) {
                let (change, ratio, ratio_min) = (long.1 - fixed.1, long.0.mean / fixed.0.mean, long.0.min / fixed.0.min);
                compared.push(format!("{} at step {step}: {change:+.2} dB at {ratio:.2}x the time ({ratio_min:.2}x by the minima)", classification.name()));
                adaptive_summary.push(serde_json::json!({ "volume": spec, "tf": tf_name, "classification": classification.name(), "step": step, "adaptive": adaptive, "db_change": change, "time_ratio": ratio, "time_ratio_min": ratio_min }));
            }
        }
        if !compared.is_empty() {
            let _ = writeln!(out.report, "\n{spec}, {tf_name}: adaptive steps against fixed ones: {}.", compared.join("; "));
        }
        if let (Some(post), Some(pre)) = (find(Classification::Post, 1.0, 0.0), find(Classification::Preintegrated, 2.0, 0.0)) {
            let (gain, ratio, ratio_min) = (pre.1 - post.1, pre.0.mean / post.0.mean, pre.0.min / post.0.min);
            let _ = writeln!(
                out.report,
                "\n{spec}, {tf_name}: pre-integrated at step 2 against post-classified at step 1: {gain:+.2} dB at {ratio:.2}x the time ({ratio_min:.2}x by the minima); the goal (at least as accurate at no more than 0.6x the time) is {}.\n",
                if gain >= 0.0 && ratio <= 0.6 && ratio_min <= 0.6 { "met" } else { "not met" }
            );
            summary.push(serde_json::json!({ "volume": spec, "tf": tf_name, "reference_spread_db": spread_db, "pre2_vs_post1_db": gain, "pre2_over_post1_time": ratio, "pre2_over_post1_time_min": ratio_min, "met": gain >= 0.0 && ratio <= 0.6 && ratio_min <= 0.6 }));
        }
    }
    out.write_csv("classification.csv", csv)?;
    out.json("classification", serde_json::json!({ "reference": format!("framed, pre-integrated, step {REFERENCE_STEP}"), "rows": rows, "summary": summary, "adaptive": adaptive_summary }));
    Ok(())
}

/// The front of time against error over (time, PSNR) points: whether each is on it, no other
/// point as fast and as accurate, and better in one.
pub(super) fn front_of(points: &[(f64, f64)]) -> Vec<bool> {
    points.iter().map(|&(t, e)| !points.iter().any(|&(ot, oe)| ot <= t && oe >= e && (ot < t || oe > e))).collect()
}

/// The reference of a data set, transfer function and cameras: the framed images at step
/// REFERENCE_STEP pre-integrated (`at(classification)` the settings at that step), and how far
/// the post-classified images at that step lie from them (PSNR of the mean squared error over
/// the cameras: the reference's own uncertainty).
pub(super) fn converged(ctx: &crate::gpu::Context, volume: &crate::data::volume::Volume, tf: &TransferFunction, cameras: &[crate::data::camera::Camera], at: impl Fn(Classification) -> RenderSettings) -> Result<(Vec<Vec<[f32; 4]>>, f64), Error> {
    let truth: Vec<Vec<[f32; 4]>> = {
        let mut reference = FramedRenderer::new(ctx, volume.clone(), tf, at(Classification::Preintegrated))?;
        cameras.iter().map(|c| reference.render(c).map(|f| f.colour)).collect::<Result<_, _>>()?
    };
    let mut post = FramedRenderer::new(ctx, volume.clone(), tf, at(Classification::Post))?;
    let spread: Vec<f64> = cameras.iter().zip(&truth).map(|(c, t)| post.render(c).map(|f| quality::mse(&f.colour, t))).collect::<Result<_, _>>()?;
    Ok((truth, quality::psnr_of_mse(spread.iter().sum::<f64>() / spread.len().max(1) as f64)))
}

/// Each renderer `iterations` times at each camera after one unmeasured image each, the
/// renders interleaved (one of each in turn, so that the host's drift falls on all alike): the
/// `raycast` stage's GPU time of each, and each one's squared error against `truth` at each
/// camera (its first measured image); `tick` after each camera.
pub(super) fn interleaved(renderers: &mut [FramedRenderer], cameras: &[crate::data::camera::Camera], truth: &[Vec<[f32; 4]>], iterations: u32, tick: &mut dyn FnMut()) -> Result<(Vec<Summary>, Vec<Vec<f64>>), Error> {
    let mut ms = vec![Vec::new(); renderers.len()];
    let mut errors = vec![Vec::new(); renderers.len()];
    for (camera, truth) in cameras.iter().zip(truth) {
        for renderer in renderers.iter_mut() {
            renderer.render(camera)?;
        }
        for k in 0..iterations {
            for (i, renderer) in renderers.iter_mut().enumerate() {
                let frame = renderer.render(camera)?;
                ms[i].push(frame.times.ms("raycast"));
                if k == 0 {
                    errors[i].push(quality::mse(&frame.colour, truth));
                }
            }
        }
        tick();
    }
    Ok((ms.iter().map(|m| Summary::of(m)).collect(), errors))
}
