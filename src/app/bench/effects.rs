//! `effects`: the cost of each effect a scene may ask for, on and off (what a scene does not
//! ask for costs nothing).

use std::fmt::Write as _;

use super::measure::cell;
use super::report::{csv_of_times, json_of_times, Report};
use super::Setup;
use crate::frameless::FramelessSettings;
use crate::scene::Motion;
use crate::Error;

use crate::frameless::reconstruct::{Filter, Reconstruction};

/// The scene-declared effects one at a time on top of `base`: (label, the stage that pays for
/// it, settings). The first is `base` itself, to measure the noise floor.
pub fn effects(base: &FramelessSettings) -> Vec<(&'static str, &'static str, FramelessSettings)> {
    vec![
        ("none (the plain scene again)", "sample", base.clone()),
        ("shading", "sample", base.with(|c| c.raycast.shading = true)),
        ("deep buffer depth 4 (ring)", "sample", base.with(|c| c.sampler.depth = 4)),
        ("gradients", "gradients", FramelessSettings { gradients: true, ..base.clone() }),
        ("per-leaf sample counts", "sample", FramelessSettings { sample_counts: true, ..base.clone() }),
        ("SIMD utilisation counting", "sample", base.with(|c| c.sampler.count_steps = true)),
        ("modelled 32-lane warps: what the sampler writes (its runs laid out for 32)", "sample", base.with(|c| c.sampler.model_lanes = 32)),
        ("modelled 32-lane warps: the model_warps stage", "model_warps", base.with(|c| c.sampler.model_lanes = 32)),
        ("modelled 32-lane lines: the model_lines stage (the rays marched again in lock step)", "model_lines", base.with(|c| { c.sampler.model_lanes = 32; c.sampler.model_lines = true; })),
        ("jitter 0.5", "sample", base.with(|c| c.raycast.jitter = 0.5)),
        ("pre-integrated classification", "sample", base.with(|c| c.raycast.classification = crate::data::settings::Classification::Preintegrated)),
        ("adaptive steps (error 0.1)", "sample", base.with(|c| c.raycast.adaptive = 0.1)),
        ("hit filter", "hit", FramelessSettings { reconstruction: Reconstruction { filter: Filter::Raw, hit: true }, ..base.clone() }),
        ("hit filter: the leaf map it reads", "leaf_map", FramelessSettings { reconstruction: Reconstruction { filter: Filter::Raw, hit: true }, ..base.clone() }),
        ("temporal score term (weight 8; needs gradients)", "assess", base.with(|c| c.sampler.temporal = 8.0)),
        ("reprojection (every iteration: the camera rotates)", "reproject", base.with(|c| c.sampler.reproject = true)),
        ("reprojection: the distances the sampler keeps", "sample", base.with(|c| c.sampler.reproject = true)),
    ]
}

/// Effects on and off (what a scene does not ask for costs nothing).
pub(super) fn effects_on_and_off(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let (spec, volume) = s.first();
    let rotate = Motion::Rotate(1.0, glam::DVec3::Y);
    let effects = effects(&s.base);
    let mut runs = vec![s.run("plain".into(), volume, s.base.clone(), rotate)];
    runs.extend(effects.iter().map(|(label, _, settings)| s.run(label.to_string(), volume, settings.clone(), rotate)));
    let measured = s.measure(&runs, out)?;
    out.trace("effects", &measured);
    let _ = writeln!(out.report, "\n## Effects on and off, {spec}, rotating\n\nThe first row measures the plain scene twice: its ratio is the noise floor.\n\n| effect | stage | off | on | on / off |\n|---|---|---|---|---|");
    for ((label, stage, _), m) in effects.iter().zip(&measured[1..]) {
        let (off, on) = (measured[0].stage(stage), m.stage(stage));
        let ratio = if off.mean > 0.0 { format!("{:.3}", on.mean / off.mean) } else { "not dispatched when off".into() };
        let _ = writeln!(out.report, "| {label} | {stage} | {} | {} | {ratio} |", cell(off), cell(on));
    }
    out.write_csv("effects.csv", csv_of_times(&measured))?;
    out.json("effects", json_of_times(&measured));
    Ok(())
}

