//! `pareto`: what accuracy costs in time: GPU time per image against its error, one knob
//! changed at a time, with the Pareto front and its knee.

use std::fmt::Write as _;

use super::report::{Csv, Report};
use super::{base_camera, Setup};
use crate::frameless::{FramelessRenderer, FramelessSettings};
use crate::measure::quality;

use crate::frameless::reconstruct::{AgeWeighting, Filter, Reconstruction};
use crate::framed::render::FramedRenderer;
use crate::scene::Motion;
use crate::measure::stats::Summary;
use crate::Error;

pub(super) const PARETO_KNOBS: usize = 13;

/// What accuracy costs in time: GPU time per displayed image against the error of the image
/// (against a framed reference at half the step), rotating 2°/iteration, one knob changed at
/// a time from the default; the Pareto front and its knee (the point farthest from the
/// line through the front's ends, in normalized coordinates).
pub(super) fn pareto(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let (ctx, plan, tf, base) = (s.ctx, &s.plan, &s.bone, &s.base);
    let (spec, volume) = s.first();
    let with_step = |step: f64| base.with(|c| c.raycast.step = step);
    let knobs: [(&str, FramelessSettings); PARETO_KNOBS] = [
        ("default", base.clone()),
        ("step 0.5", with_step(0.5)),
        ("step 2", with_step(2.0)),
        ("ratio 0.25", base.with(|c| c.sampler.ratio = 0.25)),
        ("ratio 0.5", base.with(|c| c.sampler.ratio = 0.5)),
        ("ratio 1.5", base.with(|c| c.sampler.ratio = 1.5)),
        ("depth 4 + dayal", base.with(|c| { c.sampler.depth = 4; c.reconstruction = Reconstruction { filter: Filter::Dayal { weighting: AgeWeighting::Exp, tube: false }, hit: false }; })),
        ("age filter", FramelessSettings { reconstruction: Reconstruction { filter: Filter::Age { k: 5 }, hit: false }, ..base.clone() }),
        ("gauss 7x7", FramelessSettings { reconstruction: Reconstruction { filter: Filter::Gauss { radius: 3, sigma: 1.5 }, hit: false }, ..base.clone() }),
        ("jitter 0.5", base.with(|c| c.raycast.jitter = 0.5)),
        ("a quarter of the leaves", base.with(|c| c.sampler.leaves = (base.sampler.leaves / 4).max(1))),
        ("4x the leaves", base.with(|c| c.sampler.leaves = (base.sampler.leaves * 4).min(base.pixels() / 2).max(1))),
        ("f16 deep buffer", base.with(|c| c.sampler.half_colour = true)),
    ];
    let motion = Motion::Rotate(2.0, glam::DVec3::Y);
    let mut reference = FramedRenderer::new(ctx, volume.clone(), tf, base.render().with(|r| r.raycast.step = 0.5))?;
    let mut renderers = Vec::new();
    for (_, settings) in &knobs {
        renderers.push(FramelessRenderer::new(ctx, volume.clone(), tf, settings.clone())?);
    }
    let mut time = vec![Vec::new(); knobs.len()];
    let mut error = vec![Vec::new(); knobs.len()];
    for i in 0..plan.quality_iterations {
        let camera = motion.camera(&base_camera(), i);
        let truth = reference.render(&camera)?.colour;
        for (k, renderer) in renderers.iter_mut().enumerate() {
            let times = renderer.iterate(&camera)?;
            if i >= 5 {
                time[k].push(times.total_ms());
                error[k].push(quality::mse(&renderer.image()?, &truth));
            }
            out.progress.tick();
        }
    }
    let points: Vec<(f64, f64)> = (0..knobs.len()).map(|k| (Summary::of(&time[k]).mean, Summary::of(&error[k]).mean)).collect();
    let front: Vec<usize> = (0..points.len()).filter(|&a| !(0..points.len()).any(|b| b != a && points[b].0 <= points[a].0 && points[b].1 <= points[a].1 && (points[b].0 < points[a].0 || points[b].1 < points[a].1))).collect();
    let mut sorted_front = front.clone();
    sorted_front.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0));
    let knee = knee_of(&sorted_front.iter().map(|&k| points[k]).collect::<Vec<_>>()).map(|i| sorted_front[i]);
    let _ = writeln!(out.report, "\n## What accuracy costs in time, {spec}, rotating 2°/iteration\n\nGPU time of an iteration (one displayed image) against the mean squared error of the image, the reference rendered framed at half the step. One knob changed at a time from the default (coherent, ratio 0.75, {} leaves, raw, step 1).\n\n| configuration | ms per image | MSE | PSNR dB | on the Pareto front |\n|---|---|---|---|---|", base.sampler.leaves);
    let mut csv = Csv::new(&["configuration", "ms_per_image", "mse"]);
    let mut json = Vec::new();
    for (k, (name, _)) in knobs.iter().enumerate() {
        let mark = if Some(k) == knee { "yes (knee)" } else if front.contains(&k) { "yes" } else { "" };
        let _ = writeln!(out.report, "| {name} | {:.2} | {:.3e} | {:.2} | {mark} |", points[k].0, points[k].1, -10.0 * points[k].1.max(1e-10).log10());
        csv.row(&[name.to_string(), format!("{:.4}", points[k].0), format!("{:.6e}", points[k].1)]);
        json.push(serde_json::json!({"configuration": name, "ms_per_image": points[k].0, "mse": points[k].1, "on_front": front.contains(&k), "knee": Some(k) == knee}));
    }
    let series: Vec<(String, Vec<(f64, f64)>)> = vec![
        ("configurations".to_string(), points.iter().map(|p| (p.0, -10.0 * p.1.max(1e-10).log10())).collect()),
        ("Pareto front".to_string(), sorted_front.iter().map(|&k| (points[k].0, -10.0 * points[k].1.max(1e-10).log10())).collect()),
    ];
    out.write("pareto.svg", &crate::measure::plot::scatter("PSNR against time per image", "ms per image", "PSNR dB", &series))?;
    let _ = writeln!(out.report, "\n![pareto](pareto.svg)\n");
    out.json("pareto", serde_json::Value::Array(json));
    out.write_csv("pareto.csv", csv)
}

/// Index of the point farthest from the line through the first and last (normalized to the
/// unit square); `None` for fewer than three points.
fn knee_of(front: &[(f64, f64)]) -> Option<usize> {
    if front.len() < 3 {
        return None;
    }
    let (x0, x1) = (front[0].0, front[front.len() - 1].0);
    let (ylo, yhi) = front.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
    let norm = |p: &(f64, f64)| ((p.0 - x0) / (x1 - x0).max(1e-12), (p.1 - ylo) / (yhi - ylo).max(1e-12));
    let (a, b) = (norm(&front[0]), norm(&front[front.len() - 1]));
    let distance = |p: (f64, f64)| ((b.1 - a.1) * p.0 - (b.0 - a.0) * p.1 + b.0 * a.1 - b.1 * a.0).abs();
    (1..front.len() - 1).max_by(|&i, &j| distance(norm(&front[i])).total_cmp(&distance(norm(&front[j]))))
}
