//! `defaults`: whether each default of how the kernels read their inputs is the measured best.
//! The framed ray caster (the march every renderer shares) with each choice of the table
//! (`raycast.lut`: f32, half) and of the volume's memory (`raycast.volume_memory`: image,
//! buffer, neighbours, bricks) the volume allows, and with `auto`, which resolves to one of them
//! on this device; the renders interleaved, GPU time of the `raycast` stage. The report says,
//! per data set, the fastest choice by the mean and by the minimum and what `auto` chose.

use std::fmt::Write as _;

use super::measure::cell;
use super::report::{Csv, Report};
use super::{turned_cameras, Setup, TURNED_CAMERAS as CAMERAS, TURN_DEGREES};
use crate::data::settings::{LutPrecision, VolumeMemory};
use crate::framed::raycast::RenderSettings;
use crate::framed::render::FramedRenderer;
use crate::measure::stats::Summary;
use crate::Error;

/// The choices measured, `auto` first.
const LUTS: [LutPrecision; 3] = [LutPrecision::Auto, LutPrecision::F32, LutPrecision::Half];
const MEMORIES: [VolumeMemory; 5] = [VolumeMemory::Auto, VolumeMemory::Image, VolumeMemory::Buffer, VolumeMemory::Neighbours, VolumeMemory::Bricks];

/// Progress ticks: each camera of each data set.
pub(super) fn ticks(s: &Setup) -> u64 {
    s.volumes.len() as u64 * CAMERAS as u64
}

/// One measured choice: its settings' label, what auto resolved to, and the times.
struct Choice {
    lut: LutPrecision,
    memory: VolumeMemory,
    resolved: String,
    ms: Vec<f64>,
}

/// Per data set, every choice the volume allows, `s.plan.iterations` renders at each camera by
/// each in turn; the table, `defaults.csv` and the JSON rows with a verdict per data set.
pub(super) fn defaults(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let base = s.base.render();
    let cameras = turned_cameras();
    let mut csv = Csv::new(&["volume", "lut", "volume_memory", "resolved", "ms_mean", "ms_sigma", "ms_min"]);
    let (mut rows, mut verdicts) = (Vec::new(), Vec::new());
    let _ = writeln!(
        out.report,
        "\n## Defaults: each way of reading the table and the volume\n\nThe framed ray caster at {}x{}, {CAMERAS} cameras ({TURN_DEGREES}° apart), {} timed renders each by each choice in turn (GPU time of the `raycast` stage: mean ± sigma, min, n): the table (`--lut`) and the volume's memory (`--volume-memory`), `auto` as it resolves on this device ({}). A choice the volume does not allow (floats in neighbours or bricks) is left out.\n",
        base.image.width, base.image.height, s.plan.iterations, s.ctx.info().name
    );
    for (spec, volume) in &s.volumes {
        let mut choices = Vec::new();
        let mut renderers = Vec::new();
        for lut in LUTS {
            for memory in MEMORIES {
                // Every table with the default memory, every memory with the default table.
                if lut != LutPrecision::Auto && memory != VolumeMemory::Auto {
                    continue;
                }
                let settings: RenderSettings = base.with(|r| { r.raycast.lut = lut; r.raycast.volume_memory = memory; });
                let renderer = match FramedRenderer::new(s.ctx, volume.clone(), &s.bone, settings) {
                    Ok(renderer) => renderer,
                    Err(Error::Gpu(crate::gpu::GpuError::Unsupported(_))) => continue,
                    Err(e) => return Err(e),
                };
                let resolved = resolved(&renderer, s);
                choices.push(Choice { lut, memory, resolved, ms: Vec::new() });
                renderers.push(renderer);
            }
        }
        for camera in &cameras {
            for renderer in renderers.iter_mut() {
                renderer.render(camera)?;
            }
            for _ in 0..s.plan.iterations {
                for (choice, renderer) in choices.iter_mut().zip(renderers.iter_mut()) {
                    choice.ms.push(renderer.render(camera)?.times.ms("raycast"));
                }
            }
            out.progress.tick();
        }
        let _ = writeln!(out.report, "| {spec} | lut | volume memory | resolves to | GPU ms (raycast) |\n|---|---|---|---|---|");
        let summaries: Vec<Summary> = choices.iter().map(|c| Summary::of(&c.ms)).collect();
        for (choice, time) in choices.iter().zip(&summaries) {
            let _ = writeln!(out.report, "| | {} | {} | {} | {} |", choice.lut, choice.memory, choice.resolved, cell(*time));
            csv.row(&[spec.clone(), choice.lut.to_string(), choice.memory.to_string(), choice.resolved.clone(), format!("{:.4}", time.mean), format!("{:.4}", time.sigma), format!("{:.4}", time.min)]);
            rows.push(serde_json::json!({ "volume": spec, "lut": choice.lut.to_string(), "volume_memory": choice.memory.to_string(), "resolved": choice.resolved, "ms": { "mean": time.mean, "sigma": time.sigma, "min": time.min, "runs": time.runs } }));
        }
        // Per setting, the fastest of its explicit choices (the other setting at auto) against
        // what auto resolved to.
        for (setting, explicit) in [("lut", choices.iter().enumerate().filter(|(_, c)| c.lut != LutPrecision::Auto).map(|(i, _)| i).collect::<Vec<_>>()), ("volume_memory", choices.iter().enumerate().filter(|(_, c)| c.memory != VolumeMemory::Auto).map(|(i, _)| i).collect())] {
            let name = |i: usize| if setting == "lut" { choices[i].lut.to_string() } else { choices[i].memory.to_string() };
            let by = |key: fn(&Summary) -> f64| explicit.iter().copied().min_by(|&a, &b| key(&summaries[a]).total_cmp(&key(&summaries[b])));
            let (Some(mean), Some(min)) = (by(|t| t.mean), by(|t| t.min)) else { continue };
            let auto = &choices[0].resolved;
            let chosen = auto.split(", ").find(|part| explicit.iter().any(|&i| *part == name(i))).unwrap_or("").to_string();
            let auto_time = explicit.iter().copied().find(|&i| name(i) == chosen).map(|i| summaries[i]);
            let (over_mean, over_min) = auto_time.map_or((f64::NAN, f64::NAN), |t| (t.mean / summaries[mean].mean, t.min / summaries[min].min));
            let _ = writeln!(out.report, "\n{spec}, `{setting}`: fastest {} by the mean, {} by the minimum; auto resolves to {chosen} ({over_mean:.2}x the fastest mean, {over_min:.2}x the fastest minimum).", name(mean), name(min));
            verdicts.push(serde_json::json!({ "volume": spec, "setting": setting, "fastest_mean": name(mean), "fastest_min": name(min), "auto": chosen, "auto_over_fastest_mean": over_mean, "auto_over_fastest_min": over_min }));
        }
        // The bricked layout (the layout of volumes larger than one buffer) against the defaults.
        if let Some(bricks) = choices.iter().position(|c| c.memory == VolumeMemory::Bricks) {
            let (mean, min) = (summaries[bricks].mean / summaries[0].mean, summaries[bricks].min / summaries[0].min);
            let _ = writeln!(out.report, "\n{spec}: bricks take {mean:.2}x the defaults' time ({min:.2}x by the minima).");
            verdicts.push(serde_json::json!({ "volume": spec, "setting": "bricks", "bricks_over_default": mean, "bricks_over_default_min": min }));
        }
        let _ = writeln!(out.report);
    }
    out.write_csv("defaults.csv", csv)?;
    out.json("defaults", serde_json::json!({ "rows": rows, "verdicts": verdicts }));
    Ok(())
}

/// What the renderer's kernels read: the table and the volume's memory, as resolved.
fn resolved(renderer: &FramedRenderer, s: &Setup) -> String {
    let variant = renderer.settings().variant();
    let lut = if variant.lut_half(s.ctx.info()) { LutPrecision::Half } else { LutPrecision::F32 };
    let v = renderer.gpu_volume();
    let memory = match (v.in_buffer, v.neighbours, v.bricked) {
        (false, _, _) => VolumeMemory::Image,
        (true, false, _) => VolumeMemory::Buffer,
        (true, true, false) => VolumeMemory::Neighbours,
        (true, true, true) => VolumeMemory::Bricks,
    };
    format!("{lut}, {memory}")
}
