//! `adaptation`: how fast the tree adapts after a sudden and a gradual shift (thesis Table
//! 5.8), measured so that it can tell configurations apart (issue 18 item 3): by the tiling's
//! error against the framed image, counted in iterations and tree operations from the start
//! of the motion, on every data set, with the smallest tile and the operations per iteration
//! as parameters so that a saturated tree shows as one.

use std::fmt::Write as _;

use super::report::{Csv, Report};
use super::{base_camera, Setup};
use crate::frameless::{FramelessRenderer, FramelessSettings};
use crate::framed::render::FramedRenderer;
use crate::scene::Motion;
use crate::frameless::tree::{HitStates, HitTest, ScoreMode, Tree, TreeLimits};
use crate::Error;

/// Mean, over the pixels that show the volume (framed opacity above 0.05), of the area of the
/// tile holding them: small once the tree has refined the volume, large while the volume sits
/// in tiles made for the background.
fn tile_area_over_volume(tree: &Tree, framed: &[[f32; 4]]) -> f64 {
    let (mut sum, mut count) = (0.0, 0u64);
    for &slot in &tree.leaves {
        let b = tree.nodes[slot as usize].bounds;
        let area = ((b[2] - b[0]) * (b[3] - b[1])) as f64;
        for y in b[1]..b[3] {
            for colour in &framed[(y * tree.width + b[0]) as usize..(y * tree.width + b[2]) as usize] {
                if colour[3] > 0.05 {
                    sum += area;
                    count += 1;
                }
            }
        }
    }
    if count == 0 {
        0.0
    } else {
        sum / count as f64
    }
}

/// Iterations from `start` until `series` is within 10% of `converged` (the first one at or
/// below 1.1 x it), or `None`.
pub fn iterations_to_adapt(series: &[f64], start: usize, converged: f64) -> Option<usize> {
    (start..series.len()).find(|&i| series[i] <= 1.1 * converged).map(|i| i - start)
}

/// 5.2.2 (Table 5.8), by the tiling's error (`Tree::tiling_error`): per configuration, the error
/// before the shift, right after it and converged (the mean over the last 10 iterations
/// watched), the iterations from the start of the motion until it is within 10% of converged,
/// and the tree operations (splits and merges) the tree made in those iterations.
pub(super) fn adaptation(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let (ctx, plan, tf, base) = (s.ctx, &s.plan, &s.bone, &s.base);
    let hit_check = ScoreMode::WeightedHit;
    let limits = base.tree_limits();
    // Each score with per-view hit states and the box hit test (the first data set only), the
    // hit-check score with the thesis' sticky states, with the matter test and with the
    // temporal term; on every data set the default with a quarter of the smallest tile, with
    // four times the operations, and with reprojection.
    let scores = [
        ("variance".to_string(), base.with(|c| c.sampler.score = ScoreMode::Variance)),
        ("weighted".to_string(), base.with(|c| c.sampler.score = ScoreMode::Weighted)),
        ("weighted_hit (sticky hit states)".to_string(), base.with(|c| { c.sampler.score = hit_check; c.sampler.hit_states = HitStates::Sticky; })),
        ("weighted_hit (matter hit test)".to_string(), base.with(|c| { c.sampler.score = hit_check; c.sampler.hit_test = HitTest::Matter; })),
        ("weighted_hit + temporal 32".to_string(), base.with(|c| { c.sampler.score = hit_check; c.sampler.temporal = 32.0; })),
    ];
    let everywhere = [
        (format!("weighted_hit (min area {}, {} ops)", limits.min_area, limits.ops), base.with(|c| c.sampler.score = hit_check)),
        (format!("weighted_hit, min area {}", (limits.min_area / 4).max(1)), base.with(|c| { c.sampler.score = hit_check; c.limits = Some(TreeLimits { min_area: (limits.min_area / 4).max(1), ..limits }); })),
        (format!("weighted_hit, {} ops", (limits.ops * 4).min(base.sampler.leaves / 2).max(1)), base.with(|c| { c.sampler.score = hit_check; c.limits = Some(TreeLimits { ops: (limits.ops * 4).min(base.sampler.leaves / 2).max(1), ..limits }); })),
        ("weighted_hit + reprojection".to_string(), base.with(|c| { c.sampler.score = hit_check; c.sampler.reproject = true; })),
        ("weighted_hit + reprojection + prediction".to_string(), base.with(|c| { c.sampler.score = hit_check; c.sampler.reproject = true; c.sampler.predict = true; })),
        (format!("weighted_hit, min area {} + reprojection + prediction", (limits.min_area / 4).max(1)), base.with(|c| { c.sampler.score = hit_check; c.sampler.reproject = true; c.sampler.predict = true; c.limits = Some(TreeLimits { min_area: (limits.min_area / 4).max(1), ..limits }); })),
    ];
    let duration = 20;
    let motions = [("sudden", Motion::SuddenShift(0.25, 0.0, plan.shift_at)), ("gradual", Motion::GradualShift(0.25, 0.0, plan.shift_at, duration))];
    let names: Vec<&str> = s.volumes.iter().map(|(spec, _)| spec.as_str()).collect();
    let _ = writeln!(
        out.report,
        "\n## Tree adaptation after a shift, {} (thesis Table 5.8)\n\nThe volume moves by a quarter of its size, suddenly at iteration {} or gradually over {duration} iterations from there. The tiling's error: the mean squared RGB error of showing each tile of the tree as its mean colour of the framed image at the same camera (the variance the tiles leave unresolved). Converged: its mean over the last 10 of {} iterations watched after the shift. Adapted: the error within 10% of converged, counted from the start of the motion, in iterations and in tree operations (splits plus merges). The mean tile area over the volume before the shift, beside the smallest tile a split may make, shows whether the tree was saturated (the old measure: when the tiles over the volume are already the smallest allowed, nothing can adapt faster). {} leaves, {} samples per iteration.\n\n| volume | shift | configuration | tile area over the volume before / min area | error before | error right after | error converged | iterations to adapt | tree operations to adapt |\n|---|---|---|---|---|---|---|---|---|",
        names.join(", "),
        plan.shift_at,
        plan.observe,
        base.sampler.leaves,
        base.samples_per_iteration()
    );
    let mut csv = Csv::new(&["volume", "shift", "configuration", "iteration", "tiling_error", "mean_tile_area_over_volume", "operations"]);
    let mut json = Vec::new();
    for (v, (spec, volume)) in s.volumes.iter().enumerate() {
        let configurations: Vec<&(String, FramelessSettings)> = if v == 0 { everywhere[..1].iter().chain(&scores).chain(&everywhere[1..]).collect() } else { everywhere.iter().collect() };
        let mut framed = FramedRenderer::new(ctx, volume.clone(), tf, base.render())?;
        for (name, motion) in motions {
            let mut renderers = Vec::new();
            for (_, settings) in &configurations {
                renderers.push(FramelessRenderer::new(ctx, volume.clone(), tf, settings.clone())?);
            }
            let (mut errors, mut areas, mut operations) = (vec![Vec::new(); configurations.len()], vec![Vec::new(); configurations.len()], vec![Vec::new(); configurations.len()]);
            let mut pairs_made = vec![0u32; configurations.len()];
            // The framed image of the current camera, rendered again only when the camera moves.
            let mut shown = (base_camera(), framed.render(&base_camera())?.colour);
            for i in 0..plan.shift_at + plan.observe {
                let camera = motion.camera(&base_camera(), i);
                if shown.0 != camera {
                    shown = (camera, framed.render(&camera)?.colour);
                }
                for (k, renderer) in renderers.iter_mut().enumerate() {
                    renderer.iterate(&camera)?;
                    // The operations (splits plus merges) of this iteration: twice its pairs.
                    let (tree, made) = renderer.tree_and_pairs_made()?;
                    let done = 2 * made.wrapping_sub(pairs_made[k]);
                    pairs_made[k] = made;
                    let (error, area) = (tree.tiling_error(&shown.1), tile_area_over_volume(&tree, &shown.1));
                    errors[k].push(error);
                    areas[k].push(area);
                    operations[k].push(done);
                    csv.row(&[spec.clone(), name.to_string(), configurations[k].0.clone(), i.to_string(), format!("{error:.6e}"), format!("{area:.2}"), done.to_string()]);
                }
                out.progress.tick();
            }
            for (k, (configuration, settings)) in configurations.iter().enumerate() {
                let start = plan.shift_at as usize;
                let series = &errors[k];
                let before = series[start - 10..start].iter().sum::<f64>() / 10.0;
                let converged = series[series.len() - 10..].iter().sum::<f64>() / 10.0;
                let right_after = series[start];
                let adapt = iterations_to_adapt(series, start, converged);
                let ops = adapt.map(|n| operations[k][start..=start + n].iter().map(|&o| o as u64).sum::<u64>());
                let area_before = areas[k][start - 10..start].iter().sum::<f64>() / 10.0;
                let min_area = settings.tree_limits().min_area;
                let cell = |v: Option<u64>| v.map_or_else(|| format!("not within {}", plan.observe), |n| n.to_string());
                let _ = writeln!(out.report, "| {spec} | {name} | {configuration} | {area_before:.0} / {min_area} | {before:.3e} | {right_after:.3e} | {converged:.3e} | {} | {} |", cell(adapt.map(|n| n as u64)), cell(ops));
                json.push(serde_json::json!({
                    "volume": spec, "shift": name, "configuration": configuration, "min_area": min_area, "ops_per_iteration": settings.tree_limits().ops,
                    "reproject": settings.sampler.reproject, "tile_area_before": area_before, "tiling_error_before": before, "tiling_error_after": right_after,
                    "tiling_error_converged": converged, "adapt_iterations": adapt, "adapt_operations": ops, "tiling_error": series, "operations": operations[k],
                }));
            }
        }
    }
    out.json("adaptation", serde_json::Value::Array(json));
    out.write_csv("adaptation.csv", csv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tiling_error_is_the_variance_the_tiles_leave() {
        // A 4x2 image, two tiles of 2x2: the left one flat, the right one half black, half white.
        let tree = Tree::build(4, 2, 2).unwrap();
        let grey = [0.5f32, 0.5, 0.5, 1.0];
        let image: Vec<[f32; 4]> = (0..8).map(|i| if i % 4 < 2 { grey } else if i % 4 == 2 { [0.0, 0.0, 0.0, 1.0] } else { [1.0, 1.0, 1.0, 1.0] }).collect();
        // Right tile: per channel 4 pixels at distance 0.5 from the mean 0.5: 4 x 0.25 x 3 channels.
        assert!((tree.tiling_error(&image) - 3.0 / 24.0).abs() < 1e-12);
        assert_eq!(tree.tiling_error(&vec![grey; 8]), 0.0);
        assert_eq!(iterations_to_adapt(&[5.0, 4.0, 9.0, 3.0, 1.1, 1.0], 2, 1.0), Some(2));
        assert_eq!(iterations_to_adapt(&[5.0, 4.0], 0, 1.0), None);
    }
}
