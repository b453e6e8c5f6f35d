//! `adaptation`: iterations until the tree has adapted after a sudden and a gradual shift,
//! per score (thesis Table 5.8).

use std::fmt::Write as _;

use super::report::{Csv, Report};
use super::{base_camera, Setup};
use crate::frameless::{FramelessRenderer, FramelessSettings};
use crate::render::FramedRenderer;
use crate::scene::Motion;
use crate::tree::{HitStates, HitTest};
use crate::Error;

/// Mean, over the pixels that show the volume (framed opacity above 0.05), of the area of the
/// tile holding them: small once the tree has refined the volume, large while the volume sits
/// in tiles made for the background.
fn tile_area_over_volume(tree: &crate::tree::Tree, framed: &[[f32; 4]]) -> f64 {
    let mut area_of_pixel = vec![0u32; (tree.width * tree.height) as usize];
    for &slot in &tree.leaves {
        let b = tree.nodes[slot as usize].bounds;
        let area = (b[2] - b[0]) * (b[3] - b[1]);
        for y in b[1]..b[3] {
            area_of_pixel[(y * tree.width + b[0]) as usize..(y * tree.width + b[2]) as usize].fill(area);
        }
    }
    let (mut sum, mut count) = (0.0, 0u64);
    for (area, colour) in area_of_pixel.iter().zip(framed) {
        if colour[3] > 0.05 {
            sum += *area as f64;
            count += 1;
        }
    }
    if count == 0 {
        0.0
    } else {
        sum / count as f64
    }
}

/// 5.2.2 (Table 5.8): iterations until the tree has adapted after a sudden and a gradual
/// shift, per score. Adapted: the mean tile area over the pixels that show the volume (see
/// `tile_area_over_volume`) is back within 10% of its mean over the 10 iterations before the
/// shift; counted from the end of the movement.
pub(super) fn adaptation(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let (ctx, plan, tf, base) = (s.ctx, &s.plan, &s.bone, &s.base);
    let (spec, volume) = s.first();
    use crate::tree::ScoreMode;
    // Each score with per-view hit states and the box hit test, the hit-check score with the
    // thesis' sticky states, with the matter test, and with the temporal term.
    let hit_check = ScoreMode::WeightedHit;
    let scores = [
        ("variance", FramelessSettings { score: ScoreMode::Variance, ..base.clone() }),
        ("weighted", FramelessSettings { score: ScoreMode::Weighted, ..base.clone() }),
        ("weighted_hit", FramelessSettings { score: hit_check, ..base.clone() }),
        ("weighted_hit (sticky hit states)", FramelessSettings { score: hit_check, hit_states: HitStates::Sticky, ..base.clone() }),
        ("weighted_hit (matter hit test)", FramelessSettings { score: hit_check, hit_test: HitTest::Matter, ..base.clone() }),
        ("weighted_hit + temporal 32", FramelessSettings { score: hit_check, temporal: 32.0, ..base.clone() }),
    ];
    let duration = 20;
    let motions = [("sudden", Motion::SuddenShift(0.25, 0.0, plan.shift_at), plan.shift_at), ("gradual", Motion::GradualShift(0.25, 0.0, plan.shift_at, duration), plan.shift_at + duration)];
    let _ = writeln!(
        out.report,
        "\n## Tree adaptation after a shift, {spec} (thesis Table 5.8)\n\nThe volume moves by a quarter of its size, suddenly at iteration {} or gradually over {duration} iterations from there. Adapted: the mean tile area over the pixels that show the volume (framed opacity above 0.05) is back within 10% of its mean over the 10 iterations before the shift, counted from the end of the movement; watched for {} iterations.\n\n| shift | score | tile area before | tile area right after | iterations to adapt |\n|---|---|---|---|---|",
        plan.shift_at, plan.observe
    );
    let mut csv = Csv::new(&["shift", "score", "iteration", "mean_tile_area_over_volume"]);
    let mut json = Vec::new();
    let mut framed = FramedRenderer::new(ctx, volume.clone(), tf, base.raycast.clone(), base.variant)?;
    for (name, motion, end) in motions {
        let mut renderers = Vec::new();
        for (_, settings) in &scores {
            renderers.push(FramelessRenderer::new(ctx, volume.clone(), tf, settings.clone())?);
        }
        let mut areas = vec![Vec::new(); scores.len()];
        // The framed image of the current camera, rendered again only when the camera moves.
        let mut shown = (base_camera(), framed.render(&base_camera())?.colour);
        for i in 0..plan.shift_at + plan.observe {
            let camera = motion.camera(&base_camera(), i);
            if shown.0 != camera {
                shown = (camera, framed.render(&camera)?.colour);
            }
            let info = &shown.1;
            for (k, renderer) in renderers.iter_mut().enumerate() {
                renderer.iterate(&camera)?;
                let area = tile_area_over_volume(&renderer.tree()?, info);
                areas[k].push(area);
                csv.row(&[name.to_string(), scores[k].0.to_string(), i.to_string(), format!("{area:.2}")]);
            }
            out.progress.tick();
        }
        for (k, (score, _)) in scores.iter().enumerate() {
            let before = areas[k][(plan.shift_at - 10) as usize..plan.shift_at as usize].iter().sum::<f64>() / 10.0;
            let after = areas[k][end as usize];
            let iterations = (end as usize..areas[k].len()).find(|&i| areas[k][i] <= 1.1 * before).map(|i| i - end as usize);
            let adapted = iterations.map(|n| n.to_string()).unwrap_or_else(|| format!("not within {}", areas[k].len() - end as usize));
            let _ = writeln!(out.report, "| {name} | {score} | {before:.1} | {after:.1} | {adapted} |");
            json.push(serde_json::json!({"shift": name, "score": score, "tile_area_before": before, "tile_area_after": after, "iterations_to_adapt": iterations, "tile_area": areas[k]}));
        }
    }
    out.json("adaptation", serde_json::Value::Array(json));
    out.write_csv("adaptation.csv", csv)
}

