//! `motion` (issue 18): the thesis' loop against predictive tiling (`sampler.predict`), against
//! reprojection (`sampler.reproject`) and against both after the camera moves, on every data set
//! asked for, in the close-up view of `equal_time` (the volume filling the view): a slow
//! rotation, a shift and a jump by a fifth of the volume, at sample ratios 0.1 and 0.25. Per
//! run: PSNR and FLIP against the framed image at the same camera, PSNR at the fringe, the
//! iterations until the image is as good as before a jump and until the tree has adapted to
//! it (`Tree::tiling_error`), and the GPU time per iteration.

use std::fmt::Write as _;

use super::fringe::{Pooled, References, FRINGE_LAG};
use super::report::{Csv, Report};
use super::Setup;
use crate::frameless::FramelessRenderer;
use crate::measure::quality;
use crate::framed::render::FramedRenderer;
use crate::scene::Motion;
use crate::measure::stats::Summary;
use crate::Error;

/// Sample ratios the experiment runs.
const RATIOS: [f64; 2] = [0.1, 0.25];

/// The variants: label (the `variant` key of results.json), whether samples are reprojected,
/// whether the tiling is predicted, and every how many iterations they warp while the camera
/// keeps moving (`reproject_every`: what reprojection's accuracy costs in time), and whether
/// the sampler goes to the holes first (`holes_first`).
const VARIANTS: [(&str, bool, bool, u32, bool); 7] = [
    ("thesis", false, false, 1, false),
    ("predictive", false, true, 1, false),
    ("reprojection", true, false, 1, false),
    ("both", true, true, 1, false),
    ("reprojection_every_2", true, false, 2, false),
    ("reprojection_every_3", true, false, 3, false),
    ("reprojection_holes_first", true, false, 1, true),
];

/// After a jump, a run has recovered once its PSNR is within this of its PSNR just before.
const RECOVERED_DB: f64 = 1.0;

pub(super) fn ticks(s: &Setup) -> u64 {
    let (_, jumping) = schedule(s);
    s.volumes.len() as u64 * (2 * s.plan.quality_iterations + jumping) as u64
}

/// The jump's schedule: at the adaptation experiment's iteration (`Plan::shift_at`), once the
/// tree has settled on the first view, and watched for `JUMP_WATCHED` iterations after it, so
/// that the tree's converged tiling is that of the new view, not of a tree still settling.
fn schedule(s: &Setup) -> (u32, u32) {
    (s.plan.shift_at, s.plan.shift_at + JUMP_WATCHED)
}

/// Iterations watched after the jump; its tree has converged over the last `CONVERGED` of them.
const JUMP_WATCHED: u32 = 30;
const CONVERGED: usize = 10;

pub(super) fn motion(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let base = super::equal_time::close_up();
    let iterations = s.plan.quality_iterations;
    let (jump_at, jump_iterations) = schedule(s);
    // Per motion: the camera, the iterations scored and the iterations run.
    let motions = [
        ("rotating 2°", Motion::Rotate(2.0, glam::DVec3::Y), 5..iterations, iterations),
        ("shifting", Motion::Shift(0.003, 0.0015), 5..iterations, iterations),
        ("jumping by a fifth", Motion::SuddenShift(0.2, 0.1, jump_at), jump_at..jump_at + 10, jump_iterations),
    ];
    let names: Vec<&str> = s.volumes.iter().map(|(spec, _)| spec.as_str()).collect();
    let _ = writeln!(
        out.report,
        "\n## Motion: the thesis' loop against predictive tiling and reprojection, {}, the volume filling the view\n\nThe camera moves per iteration; each run is scored against the framed image at the same camera. PSNR of the mean error, mean FLIP and fringe PSNR (the pixels whose framed opacity changed by more than 0.1 in the last {FRINGE_LAG} iterations) over the iterations after the first 5 for the rotation (2° an iteration) and the shift, and over the 10 from the jump (by a fifth of the volume at iteration {jump_at}, once the tree has settled on the first view; watched for {JUMP_WATCHED} iterations after it). Recovery: iterations from the jump until the PSNR is within {RECOVERED_DB} dB of its value just before it; the tree adapted: until its tiling error (the variance its tiles leave unresolved in the framed image, as in the adaptation experiment) is within 10% of its mean over the last {CONVERGED} iterations. GPU ms per iteration: mean ± sigma (min) over the same iterations. Variants: the thesis' loop, predictive tiling (the tree updated toward the new view before it is sampled), reprojection (the samples moved with the camera), both, reprojection only every 2 or 3 iterations while the camera keeps moving (`reproject_every`, each sample warped from the view it was taken in), and reprojection with the sampler going to the holes first (`holes_first`). Raw reconstruction, deep-buffer depth 1, {} leaves.\n\n| volume | motion | ratio | variant | PSNR dB | fringe PSNR dB | FLIP | recovery iterations | tree adapted, iterations | GPU ms / iteration |\n|---|---|---|---|---|---|---|---|---|---|",
        names.join(", "),
        s.base.sampler.leaves
    );
    let mut csv = Csv::new(&["volume", "motion", "ratio", "variant", "iteration", "psnr_db", "gpu_ms"]);
    let mut rows = Vec::new();
    // PSNR over the iterations at ratio 0.25, a plot per data set and motion, after the table.
    let mut plots = Vec::new();
    for (spec, volume) in s.volumes.iter().map(|(spec, volume)| (spec.as_str(), volume)) {
        for (motion_name, motion, window, iterations) in &motions {
            let iterations = *iterations;
            let mut framed = FramedRenderer::new(s.ctx, volume.clone(), &s.bone, s.base.render())?;
            let mut runs = Vec::new();
            for ratio in RATIOS {
                for (variant, reproject, predict, reproject_every, holes_first) in VARIANTS {
                    let settings = s.base.with(|c| { c.sampler.ratio = ratio; c.sampler.reproject = reproject; c.sampler.predict = predict; c.sampler.reproject_every = reproject_every; c.sampler.holes_first = holes_first; });
                    runs.push((ratio, variant, FramelessRenderer::new(s.ctx, volume.clone(), &s.bone, settings)?));
                }
            }
            let mut psnr = vec![Vec::new(); runs.len()];
            let mut flip = vec![Vec::new(); runs.len()];
            let mut gpu_ms = vec![Vec::new(); runs.len()];
            let mut fringes = vec![Pooled::default(); runs.len()];
            let jumping = matches!(motion, Motion::SuddenShift(..));
            let mut tiling = vec![Vec::new(); runs.len()];
            let mut references = References::new(FRINGE_LAG);
            for i in 0..iterations {
                let camera = motion.camera(&base, i);
                references.push(i, framed.render(&camera)?.colour);
                let fringe = if window.contains(&i) { references.fringe(i) } else { None };
                for (k, (ratio, variant, renderer)) in runs.iter_mut().enumerate() {
                    let times = renderer.iterate(&camera)?;
                    let ms = times.total_ms();
                    let image = renderer.image()?;
                    let reference = references.newest();
                    let db = quality::psnr(&image, reference);
                    if let Some(mask) = &fringe {
                        fringes[k].add(&image, reference, mask);
                    }
                    if window.contains(&i) {
                        flip[k].push(quality::flip(&image, reference, s.plan.width, s.plan.height));
                        gpu_ms[k].push(ms);
                    }
                    psnr[k].push(db);
                    if jumping {
                        tiling[k].push(renderer.tree()?.tiling_error(reference));
                    }
                    csv.row(&[spec.to_string(), motion_name.to_string(), ratio.to_string(), variant.to_string(), i.to_string(), format!("{db:.4}"), format!("{ms:.4}")]);
                }
                out.progress.tick();
            }
            for (k, (ratio, variant, renderer)) in runs.iter().enumerate() {
                let health = renderer.health()?;
                if !health.is_clean() {
                    return Err(Error::Settings(format!("motion, {spec} {motion_name} {variant} @{ratio}: non-finite values {health:?}")));
                }
                let settled = &psnr[k][window.start as usize..window.end as usize];
                // The PSNR of the mean squared error: an exact image (100 dB) does not swamp it.
                let pooled = quality::psnr_of_mse(settled.iter().map(|db| 10f64.powf(-db / 10.0)).sum::<f64>() / settled.len().max(1) as f64);
                // The tree has adapted once its tiling error is within 10% of its mean over the
                // last iterations.
                let adapt = jumping.then(|| {
                    let series = &tiling[k];
                    let converged = series[series.len() - CONVERGED..].iter().sum::<f64>() / CONVERGED as f64;
                    super::adaptation::iterations_to_adapt(series, jump_at as usize, converged).map(|n| n as u32)
                });
                let recovery = jumping.then(|| {
                    let before = psnr[k][jump_at.saturating_sub(1) as usize];
                    psnr[k][jump_at as usize..].iter().position(|&db| db >= before - RECOVERED_DB).map(|n| n as u32)
                });
                let time = Summary::of(&gpu_ms[k]);
                let f = Summary::of(&flip[k]).mean;
                let counted = |v: Option<Option<u32>>| match v {
                    None => "".to_string(),
                    Some(None) => format!("not within {} iterations", iterations - window.start),
                    Some(Some(n)) => n.to_string(),
                };
                let _ = writeln!(out.report, "| {spec} | {motion_name} | {ratio} | {variant} | {pooled:.2} | {} | {f:.4} | {} | {} | {:.3} ± {:.3} ({:.3}) |", fringes[k].cell(), counted(recovery), counted(adapt), time.mean, time.sigma, time.min);
                rows.push(serde_json::json!({
                    "volume": spec, "motion": motion_name, "ratio": ratio, "variant": variant,
                    "psnr_db": pooled, "fringe_psnr_db": fringes[k].psnr(), "flip": f,
                    "recovery_iterations": recovery.flatten(), "adapt_iterations": adapt.flatten(),
                    "ms_per_iteration": time.mean, "ms_per_iteration_sigma": time.sigma, "ms_per_iteration_min": time.min,
                    "psnr_db_per_iteration": psnr[k],
                    "tiling_error_per_iteration": tiling[k],
                }));
            }
            let series: Vec<(String, Vec<(f64, f64)>)> = runs
                .iter()
                .zip(&psnr)
                .filter(|((ratio, _, _), _)| *ratio == RATIOS[1])
                .map(|((_, variant, _), db)| (variant.to_string(), db.iter().enumerate().map(|(i, &v)| (i as f64, v)).collect()))
                .collect();
            let file = format!("motion_{}_{}.svg", spec.replace(['@', '/', '.'], "_"), motion_name.split(' ').next().unwrap_or("motion"));
            out.write(&file, &crate::measure::plot::lines(&format!("PSNR over time, {spec}, {motion_name}, ratio {}", RATIOS[1]), "iteration", "PSNR dB", &series))?;
            plots.push((format!("{spec}, {motion_name}"), file));
        }
    }
    against_the_thesis(&rows, out);
    let _ = writeln!(out.report);
    for (title, file) in plots {
        let _ = writeln!(out.report, "![motion {title}]({file})\n");
    }
    out.write_csv("motion.csv", csv)?;
    out.json("motion", serde_json::Value::Array(rows));
    Ok(())
}

/// The table of what each variant gains over the thesis' loop of the same volume, motion and
/// ratio, and what it costs: PSNR difference, and time per iteration over the thesis' loop's by
/// the means (and by the minima).
fn against_the_thesis(rows: &[serde_json::Value], out: &mut Report) {
    let others: Vec<&str> = VARIANTS.iter().map(|v| v.0).filter(|&v| v != "thesis").collect();
    let _ = writeln!(out.report, "\nAgainst the thesis' loop of the same volume, motion and ratio: PSNR gained, and GPU time per iteration over the thesis' loop's by the means (by the minima).\n\n| volume | motion | ratio | {} |\n|---|---|---|{}", others.join(" | "), "---|".repeat(others.len()));
    let key = |r: &serde_json::Value| (r["volume"].clone(), r["motion"].clone(), r["ratio"].clone());
    for thesis in rows.iter().filter(|r| r["variant"] == "thesis") {
        let f = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap_or(f64::NAN);
        let cells: Vec<String> = others
            .iter()
            .map(|&v| match rows.iter().find(|r| key(r) == key(thesis) && r["variant"] == v) {
                Some(r) => format!("{:+.1} dB, {:.2}x ({:.2}x)", f(r, "psnr_db") - f(thesis, "psnr_db"), f(r, "ms_per_iteration") / f(thesis, "ms_per_iteration"), f(r, "ms_per_iteration_min") / f(thesis, "ms_per_iteration_min")),
                None => String::new(),
            })
            .collect();
        let _ = writeln!(out.report, "| {} | {} | {} | {} |", thesis["volume"].as_str().unwrap_or(""), thesis["motion"].as_str().unwrap_or(""), thesis["ratio"], cells.join(" | "));
    }
}
