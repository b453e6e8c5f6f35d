//! `quality`: every filter's error against the framed image at the same camera over time
//! (PSNR, SSIM, FLIP, and at the fringe) for a slow rotation, a slow shift and a jump.

use std::fmt::Write as _;

use super::fringe::{Pooled, References, FRINGE_LAG};
use super::report::{Csv, Report};
use super::{base_camera, Setup};
use crate::frameless::{FramelessRenderer, FramelessSettings};
use crate::measure::quality;
use crate::frameless::reconstruct::{AgeWeighting, Filter, Reconstruction};
use crate::framed::render::FramedRenderer;
use crate::scene::Motion;
use crate::measure::stats::Summary;
use crate::frameless::tree::{HitStates, HitTest};
use crate::Error;

/// Weights of the temporal score term the quality experiment runs (with the raw filter).
pub const QUALITY_TEMPORAL: [f32; 2] = [32.0, 256.0];

/// Image quality over time against the framed reference at the same camera.
pub(super) fn quality_over_time(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let (spec, volume) = s.first();
    let (plan, base) = (&s.plan, &s.base);
    let quality_filters = [
        Reconstruction { filter: Filter::Raw, hit: false },
        Reconstruction { filter: Filter::Gauss { radius: 1, sigma: 0.75 }, hit: false },
        Reconstruction { filter: Filter::AdaptiveGauss, hit: false },
        Reconstruction { filter: Filter::Age { k: 5 }, hit: false },
        Reconstruction { filter: Filter::Dayal { weighting: AgeWeighting::Exp, tube: false }, hit: false },
        Reconstruction { filter: Filter::Raw, hit: true },
    ];
    // The filters with per-view hit states and the box hit test (the defaults), the hit
    // filter with the thesis' sticky states and with the matter test for comparison, and raw
    // with the temporal term in the tile score.
    let raw = Reconstruction { filter: Filter::Raw, hit: false };
    let raw_hit = Reconstruction { filter: Filter::Raw, hit: true };
    let configurations: Vec<(String, FramelessSettings)> = quality_filters
        .iter()
        .map(|&reconstruction| (reconstruction.name(), FramelessSettings { reconstruction, ..base.clone() }))
        .chain([
            ("raw+hit (sticky hit states)".to_string(), base.with(|c| { c.reconstruction = raw_hit; c.sampler.hit_states = HitStates::Sticky; })),
            ("raw+hit (matter hit test)".to_string(), base.with(|c| { c.reconstruction = raw_hit; c.sampler.hit_test = HitTest::Matter; })),
        ])
        .chain(QUALITY_TEMPORAL.iter().map(|&temporal| (format!("raw, temporal score {temporal}"), base.with(|c| { c.reconstruction = raw; c.sampler.temporal = temporal; }))))
        .collect();
    // A slow rotation, a slow shift, and a fast motion: a jump by a fifth of the volume's size
    // a third of the way through.
    let jump_at = plan.quality_iterations / 3;
    let _ = writeln!(out.report, "\n## Image quality over time, {spec} (PSNR, SSIM and FLIP against the framed image at the same camera)\n\nDeep-buffer depth 4; means over the iterations after the first 5 (which fill the empty buffer), for the jump (by a fifth of the volume's size at iteration {jump_at}) over the 10 iterations from it; SSIM and FLIP over one iteration in {} of the long windows (every one of the jump's). Fringe: the PSNR pooled over the pixels whose framed opacity changed by more than 0.1 in the last {FRINGE_LAG} iterations, the band the silhouette swept over.", plan.perceptual_every.max(1));
    let mut quality_json = serde_json::Map::new();
    let mut quality_csv = Csv::new(&["motion", "filter", "iteration", "psnr_db", "ssim", "flip"]);
    // Means over the iterations after the first 5 (which fill the empty buffer), or, for the
    // jump, over the 10 from the jump on (before and long after it the image is converged).
    let motions = [
        ("rotating 2°", Motion::Rotate(2.0, glam::DVec3::Y), 5..plan.quality_iterations),
        ("shifting", Motion::Shift(0.003, 0.0015), 5..plan.quality_iterations),
        ("jumping", Motion::SuddenShift(0.2, 0.1, jump_at), jump_at..(jump_at + 10).min(plan.quality_iterations)),
    ];
    for (motion_name, motion, window) in motions {
        let (from, count) = (window.start as usize, window.len());
        // The iterations that get SSIM and FLIP: every one of a short window, every
        // `perceptual_every`-th of a long one.
        let every = if count > 50 { plan.perceptual_every.max(1) } else { 1 };
        let perceptual = |i: u32| window.contains(&i) && (i - window.start) % every == 0;
        let perceptual_iterations: Vec<u32> = window.clone().filter(|&i| perceptual(i)).collect();
        let mut framed = FramedRenderer::new(s.ctx, volume.clone(), &s.bone, base.render())?;
        let mut renderers = Vec::new();
        // Every filter at the default sample ratio, and at a quarter of the pixels.
        let mut labels = Vec::new();
        for ratio in [base.sampler.ratio, 0.25] {
            for (name, settings) in &configurations {
                renderers.push(FramelessRenderer::new(s.ctx, volume.clone(), &s.bone, settings.with(|c| { c.sampler.depth = 4; c.sampler.ratio = ratio; }))?);
                labels.push((name.clone(), ratio));
            }
        }
        let mut series: Vec<(String, Vec<(f64, f64)>)> = labels.iter().map(|(name, ratio)| (format!("{name} @{ratio}"), Vec::new())).collect();
        let mut ssims = vec![Vec::new(); labels.len()];
        let mut flips = vec![Vec::new(); labels.len()];
        let mut fringes = vec![Pooled::default(); labels.len()];
        let mut references = References::new(FRINGE_LAG);
        for i in 0..plan.quality_iterations {
            let camera = motion.camera(&base_camera(), i);
            references.push(i, framed.render(&camera)?.colour);
            let reference = references.newest();
            let fringe = if window.contains(&i) { references.fringe(i) } else { None };
            for (k, renderer) in renderers.iter_mut().enumerate() {
                renderer.iterate(&camera)?;
                let image = renderer.image()?;
                if let Some(mask) = &fringe {
                    fringes[k].add(&image, reference, mask);
                }
                let psnr = quality::psnr(&image, reference);
                let (ssim, flip) = if perceptual(i) { (Some(quality::ssim(&image, reference, plan.width, plan.height)), Some(quality::flip(&image, reference, plan.width, plan.height))) } else { (None, None) };
                series[k].1.push((i as f64, psnr));
                ssims[k].extend(ssim);
                flips[k].extend(flip);
                let text = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v:.5}"));
                quality_csv.row(&[motion_name.to_string(), series[k].0.clone(), i.to_string(), format!("{psnr:.4}"), text(ssim), text(flip)]);
            }
            out.progress.tick();
        }
        let _ = writeln!(out.report, "\n| motion | filter @ sample ratio | PSNR of the mean error dB | min PSNR dB | mean SSIM | mean FLIP | final PSNR dB | fringe PSNR dB |\n|---|---|---|---|---|---|---|---|");
        for (k, (name, points)) in series.iter().enumerate() {
            // The first iterations fill the empty buffer; the means leave the first 5 out.
            let settled: Vec<f64> = points.iter().skip(from).take(count).map(|p| p.1).collect();
            let settled_ssim = &ssims[k];
            let p = Summary::of(&settled);
            // The PSNR of the mean squared error: an exact image (100 dB) does not swamp it.
            let pooled = quality::psnr_of_mse(settled.iter().map(|db| 10f64.powf(-db / 10.0)).sum::<f64>() / settled.len().max(1) as f64);
            let s = Summary::of(settled_ssim);
            let f = Summary::of(&flips[k]);
            let last = points.last().map(|p| p.1).unwrap_or(0.0);
            let _ = writeln!(out.report, "| {motion_name} | {name} | {:.2} | {:.2} | {:.4} | {:.4} | {last:.2} | {} |", pooled, p.min, s.mean, f.mean, fringes[k].cell());
            quality_json.insert(format!("{motion_name} {name}"), serde_json::json!({"psnr_db": points.iter().map(|p| p.1).collect::<Vec<_>>(), "ssim": ssims[k], "flip": flips[k], "perceptual_iterations": perceptual_iterations, "fringe_psnr_db": fringes[k].psnr()}));
        }
        let file = format!("quality_{}.svg", motion_name.split(' ').next().unwrap_or("motion"));
        // The plot shows the default ratio (all of them would crowd it); the table has both.
        let plotted: Vec<(String, Vec<(f64, f64)>)> = series.iter().zip(&labels).filter(|(_, l)| l.1 == base.sampler.ratio).map(|(s, _)| s.clone()).collect();
        out.write(&file, &crate::measure::plot::lines(&format!("PSNR over time, {motion_name}, ratio {}", base.sampler.ratio), "iteration", "PSNR dB", &plotted))?;
        let _ = writeln!(out.report, "\n![quality {motion_name}]({file})\n");
    }
    out.write_csv("quality.csv", quality_csv)?;
    out.json("quality", serde_json::Value::Object(quality_json));
    Ok(())
}

