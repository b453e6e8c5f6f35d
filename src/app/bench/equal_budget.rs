//! `equal_budget`: framed against frameless rendering at equal sample budgets.

use std::fmt::Write as _;

use super::fringe::{Pooled, References, FRINGE_LAG};
use super::report::{Csv, Report};
use super::{base_camera, Setup};
use crate::frameless::FramelessRenderer;
use crate::measure::quality;
use crate::frameless::reconstruct::{Filter, Reconstruction};
use crate::framed::render::FramedRenderer;
use crate::frameless::sample::Distribution;
use crate::scene::Motion;
use crate::measure::stats::Summary;
use crate::Error;

/// Framed against frameless rendering at equal sample budgets, rotating 2°/iteration: a
/// framed renderer with b samples per iteration completes a frame every 1/ratio iterations
/// and shows the last completed one; frameless renderers show their newest reconstruction.
pub(super) fn equal_budget(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let (ctx, plan, tf, base) = (s.ctx, &s.plan, &s.bone, &s.base);
    let (spec, volume) = s.first();
    let ratios = [0.125, 0.25, 0.5, 1.0];
    let methods: [(&str, Distribution, Reconstruction); 4] = [
        ("frameless random (Bishop), raw", Distribution::Random, Reconstruction { filter: Filter::Raw, hit: false }),
        ("adaptive, raw", Distribution::Coherent, Reconstruction { filter: Filter::Raw, hit: false }),
        ("adaptive, age", Distribution::Coherent, Reconstruction { filter: Filter::Age { k: 5 }, hit: false }),
        ("adaptive, gauss 3x3", Distribution::Coherent, Reconstruction { filter: Filter::Gauss { radius: 1, sigma: 0.75 }, hit: false }),
    ];
    let motion = Motion::Rotate(2.0, glam::DVec3::Y);
    let mut renderers = Vec::new();
    for &ratio in &ratios {
        for (_, distribution, reconstruction) in &methods {
            renderers.push(FramelessRenderer::new(ctx, volume.clone(), tf, base.with(|c| { c.sampler.ratio = ratio; c.sampler.distribution = *distribution; c.reconstruction = *reconstruction; }))?);
        }
    }
    let mut framed = FramedRenderer::new(ctx, volume.clone(), tf, base.render())?;
    let frames: Vec<u32> = ratios.iter().map(|r| (1.0 / r).round() as u32).collect();
    let longest = *frames.iter().max().unwrap_or(&1);
    // The oldest frame a framed renderer shows is 2 f - 1 iterations old.
    let mut references = References::new((2 * longest).max(FRINGE_LAG));
    let mut psnr = vec![Vec::new(); ratios.len() * (methods.len() + 1)];
    let mut fringes = vec![Pooled::default(); ratios.len() * (methods.len() + 1)];
    for i in 0..plan.quality_iterations {
        let camera = motion.camera(&base_camera(), i);
        references.push(i, framed.render(&camera)?.colour);
        let reference = references.newest();
        let measured = i >= 2 * longest;
        let fringe = if measured { references.fringe(i) } else { None };
        let mut score = |k: usize, image: &[[f32; 4]]| {
            psnr[k].push(quality::psnr(image, reference));
            if let Some(mask) = &fringe {
                fringes[k].add(image, reference, mask);
            }
        };
        for (b, &f) in frames.iter().enumerate() {
            // Frame k uses the camera of iteration f k and takes iterations f k .. f k + f - 1;
            // like a frameless image it is shown when the iteration that completes it ends, so
            // after iteration i the newest complete frame is k = (i + 1) / f - 1 (at ratio 1,
            // the current camera's).
            if measured {
                score(b * (methods.len() + 1), references.at((f * ((i + 1) / f)).saturating_sub(f)));
            }
            for m in 0..methods.len() {
                let renderer = &mut renderers[b * methods.len() + m];
                renderer.iterate(&camera)?;
                if measured {
                    score(b * (methods.len() + 1) + 1 + m, &renderer.image()?);
                }
            }
        }
        out.progress.tick();
    }
    let mut names = vec!["framed (last complete frame)".to_string()];
    names.extend(methods.iter().map(|m| m.0.to_string()));
    let _ = writeln!(
        out.report,
        "\n## Framed against frameless at equal sample budgets, {spec}, rotating 2°/iteration\n\nMean PSNR (dB) against the framed image at the current camera, after {} iterations of warm-up. A framed renderer at ratio r takes 1/r iterations a frame, with the camera of its first, and shows the newest complete one (at ratio 1, the current camera's, as a frameless image is). Samples, not time: see the equal-time experiment for what each costs.\n\n| method | {} | lowest ratio reaching framed rendering's PSNR at ratio 1 |\n|---|{}---|",
        2 * longest,
        ratios.iter().map(|r| format!("ratio {r}")).collect::<Vec<_>>().join(" | "),
        "---|".repeat(ratios.len())
    );
    let mean = |v: &Vec<f64>| Summary::of(v).mean;
    let target = mean(&psnr[(ratios.len() - 1) * (methods.len() + 1)]);
    let mut csv = Csv::new(&["method", "ratio", "mean_psnr_db", "fringe_psnr_db"]);
    let mut json = Vec::new();
    let mut fringe_table = String::new();
    for (m, name) in names.iter().enumerate() {
        let values: Vec<f64> = (0..ratios.len()).map(|b| mean(&psnr[b * (methods.len() + 1) + m])).collect();
        let fringe: Vec<&Pooled> = (0..ratios.len()).map(|b| &fringes[b * (methods.len() + 1) + m]).collect();
        let reaches = ratios.iter().zip(&values).find(|(_, v)| **v >= target).map(|(r, _)| r.to_string()).unwrap_or_else(|| "none measured".into());
        let _ = writeln!(out.report, "| {name} | {} | {reaches} |", values.iter().map(|v| format!("{v:.2}")).collect::<Vec<_>>().join(" | "));
        let _ = writeln!(fringe_table, "| {name} | {} |", fringe.iter().map(|p| p.cell()).collect::<Vec<_>>().join(" | "));
        for ((r, v), p) in ratios.iter().zip(&values).zip(&fringe) {
            csv.row(&[name.clone(), r.to_string(), format!("{v:.4}"), p.psnr().map_or_else(String::new, |p| format!("{p:.4}"))]);
            json.push(serde_json::json!({"method": name, "ratio": r, "mean_psnr_db": v, "fringe_psnr_db": p.psnr()}));
        }
    }
    let _ = writeln!(
        out.report,
        "\nAt the fringe (PSNR pooled over the pixels whose framed opacity changed by more than 0.1 in the last {FRINGE_LAG} iterations):\n\n| method | {} |\n|---|{}\n{fringe_table}",
        ratios.iter().map(|r| format!("ratio {r}")).collect::<Vec<_>>().join(" | "),
        "---|".repeat(ratios.len())
    );
    out.json("equal_budget", serde_json::Value::Array(json));
    out.write_csv("equal_budget.csv", csv)
}

