//! `classification`: what pre-integration buys: the framed ray caster's GPU time and error at
//! each step, each sample classified (post) and each step's segment pre-integrated, on every
//! data set, through the default transfer function (bone: smooth ramps) and through a thin
//! shell (`shell`: a narrow peak, the detail between samples pre-integration is for). The error is against a framed image at step 1/8, pre-integrated: both
//! classifications converge to the same integral of the trilinear field as the step shrinks,
//! and the report states how far the post-classified image at 1/8 still lies from it (the
//! reference's own uncertainty).

use std::fmt::Write as _;

use super::measure::cell;
use super::report::{Csv, Report};
use super::{base_camera, Setup};
use crate::data::settings::Classification;
use crate::data::transfer::TransferFunction;
use crate::framed::raycast::RenderSettings;
use crate::framed::render::FramedRenderer;
use crate::measure::quality;
use crate::measure::stats::Summary;
use crate::scene::Motion;
use crate::Error;

/// The configurations measured: (classification, step in voxels).
pub(super) const CONFIGURATIONS: [(Classification, f64); 6] =
    [(Classification::Post, 0.5), (Classification::Post, 1.0), (Classification::Post, 2.0), (Classification::Preintegrated, 1.0), (Classification::Preintegrated, 2.0), (Classification::Preintegrated, 4.0)];

/// The reference's step, voxels.
const REFERENCE_STEP: f64 = 0.125;

/// The cameras each configuration is measured at: the experiments' base camera turned about
/// the vertical axis by this many degrees each.
const CAMERAS: u32 = 4;
const TURN_DEGREES: f64 = 37.0;

/// The transfer functions: the experiments' default and a thin shell.
const TRANSFER_FUNCTIONS: [&str; 2] = ["bone", "shell"];

/// Progress ticks: a configuration's renders at each camera, per data set and transfer function.
pub(super) fn ticks(s: &Setup) -> u64 {
    s.volumes.len() as u64 * TRANSFER_FUNCTIONS.len() as u64 * CONFIGURATIONS.len() as u64 * CAMERAS as u64
}

/// Renders each configuration `s.plan.iterations` times at each camera (timed; the first image
/// scored), per data set and transfer function, and writes the table, `classification.csv` and the JSON rows with a
/// summary: pre-integrated at step 2 against post-classified at step 1 (the goal: at
/// least as accurate at no more than 0.6x the time).
pub(super) fn classification(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let base = s.base.render();
    let with = |classification: Classification, step: f64| -> RenderSettings { base.with(|r| { r.raycast.classification = classification; r.raycast.step = step; }) };
    let cameras: Vec<_> = (0..CAMERAS).map(|i| Motion::Rotate(TURN_DEGREES, glam::DVec3::Y).camera(&base_camera(), i)).collect();
    let mut csv = Csv::new(&["volume", "tf", "classification", "step", "ms_mean", "ms_sigma", "ms_min", "psnr_db"]);
    let mut rows = Vec::new();
    let mut summary = Vec::new();
    let _ = writeln!(
        out.report,
        "\n## Classification: post against pre-integrated, at each step\n\nThe framed ray caster at {}x{}, {CAMERAS} cameras ({TURN_DEGREES}° apart about the vertical axis), {} timed renders each (GPU time of the `raycast` stage: mean ± sigma, min, n); the error (PSNR of the mean squared error over the cameras) against a framed image at step {REFERENCE_STEP}, pre-integrated. Pre-integration's table (256 x 256 entries, the `preintegrate` stage) is built once when the renderer is made, its time beside.\n",
        base.image.width, base.image.height, s.plan.iterations
    );
    let tfs: Vec<(&str, TransferFunction)> = TRANSFER_FUNCTIONS.iter().map(|&name| TransferFunction::preset(name).map(|tf| (name, tf))).collect::<Result<_, _>>().map_err(|e| Error::Settings(e.to_string()))?;
    for ((spec, volume), (tf_name, tf)) in s.volumes.iter().flat_map(|v| tfs.iter().map(move |t| (v, t))) {
        let tf_name = *tf_name;
        let mut reference = FramedRenderer::new(s.ctx, volume.clone(), tf, with(Classification::Preintegrated, REFERENCE_STEP))?;
        let truth: Vec<Vec<[f32; 4]>> = cameras.iter().map(|c| reference.render(c).map(|f| f.colour)).collect::<Result<_, _>>()?;
        let mut post_reference = FramedRenderer::new(s.ctx, volume.clone(), tf, with(Classification::Post, REFERENCE_STEP))?;
        let spread: Vec<f64> = cameras.iter().zip(&truth).map(|(c, t)| post_reference.render(c).map(|f| quality::mse(&f.colour, t))).collect::<Result<_, _>>()?;
        let spread_db = quality::psnr_of_mse(spread.iter().sum::<f64>() / spread.len() as f64);
        let _ = writeln!(out.report, "{spec}, {tf_name}: post-classified at step {REFERENCE_STEP} shows {spread_db:.1} dB against the reference.\n\n| {spec}, {tf_name} | step | GPU ms (raycast) | PSNR dB | table built, ms |\n|---|---|---|---|---|");
        let mut measured = Vec::new();
        for &(classification, step) in &CONFIGURATIONS {
            let mut renderer = FramedRenderer::new(s.ctx, volume.clone(), tf, with(classification, step))?;
            let built = renderer.preintegrate_ms();
            let mut ms = Vec::new();
            let mut errors = Vec::new();
            for (camera, truth) in cameras.iter().zip(&truth) {
                for k in 0..s.plan.iterations {
                    let frame = renderer.render(camera)?;
                    ms.push(frame.times.ms("raycast"));
                    if k == 0 {
                        errors.push(quality::mse(&frame.colour, truth));
                    }
                }
                out.progress.tick();
            }
            let time = Summary::of(&ms);
            let psnr = quality::psnr_of_mse(errors.iter().sum::<f64>() / errors.len() as f64);
            let built_cell = built.map_or("(none)".to_string(), |b| format!("{b:.2}"));
            let _ = writeln!(out.report, "| {} | {step} | {} | {psnr:.2} | {built_cell} |", classification.name(), cell(time));
            csv.row(&[spec.clone(), tf_name.to_string(), classification.name().to_string(), step.to_string(), format!("{:.4}", time.mean), format!("{:.4}", time.sigma), format!("{:.4}", time.min), format!("{psnr:.4}")]);
            rows.push(serde_json::json!({ "volume": spec, "tf": tf_name, "classification": classification.name(), "step": step, "ms": { "mean": time.mean, "sigma": time.sigma, "min": time.min, "runs": time.runs }, "psnr_db": psnr, "table_ms": built }));
            measured.push((classification, step, time, psnr));
        }
        let find = |c: Classification, step: f64| measured.iter().find(|m| m.0 == c && m.1 == step);
        if let (Some(post), Some(pre)) = (find(Classification::Post, 1.0), find(Classification::Preintegrated, 2.0)) {
            let (gain, ratio, ratio_min) = (pre.3 - post.3, pre.2.mean / post.2.mean, pre.2.min / post.2.min);
            let _ = writeln!(
                out.report,
                "\n{spec}, {tf_name}: pre-integrated at step 2 against post-classified at step 1: {gain:+.2} dB at {ratio:.2}x the time ({ratio_min:.2}x by the minima); the goal (at least as accurate at no more than 0.6x the time) is {}.\n",
                if gain >= 0.0 && ratio <= 0.6 && ratio_min <= 0.6 { "met" } else { "not met" }
            );
            summary.push(serde_json::json!({ "volume": spec, "tf": tf_name, "reference_spread_db": spread_db, "pre2_vs_post1_db": gain, "pre2_over_post1_time": ratio, "pre2_over_post1_time_min": ratio_min, "met": gain >= 0.0 && ratio <= 0.6 && ratio_min <= 0.6 }));
        }
    }
    out.write_csv("classification.csv", csv)?;
    out.json("classification", serde_json::json!({ "reference": format!("framed, pre-integrated, step {REFERENCE_STEP}"), "rows": rows, "summary": summary }));
    Ok(())
}
