//! `ceiling`: how close to this machine the ray march is. The framed ray caster's `raycast`
//! stage (GPU timestamps) beside the same march written as a plain Rust CPU kernel
//! (`cpu_march`: the same rays, samples, table, skipping and early termination, on every core
//! the host has; wall-clock time), both on the same CPU where the device is lavapipe: ns per
//! sample taken, and their ratio. On a GPU the CPU kernel is a point of reference only.

use std::fmt::Write as _;

use super::measure::cell;
use super::report::{Csv, Report};
use super::{turned_cameras, Setup, TURNED_CAMERAS as CAMERAS, TURN_DEGREES};
use crate::framed::cpu_march::CpuMarch;
use crate::framed::render::FramedRenderer;
use crate::measure::stats::Summary;
use crate::Error;

/// Progress ticks: each camera of each data set.
pub(super) fn ticks(s: &Setup) -> u64 {
    s.volumes.len() as u64 * CAMERAS as u64
}

/// Per data set, `s.plan.iterations` renders at each camera by each, taking turns (after one
/// of each unmeasured), and the table, `ceiling.csv` and the JSON rows.
pub(super) fn ceiling(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let settings = s.base.render();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cameras = turned_cameras();
    let mut csv = Csv::new(&["volume", "gpu_ms_mean", "gpu_ms_min", "cpu_ms_mean", "cpu_ms_min", "gpu_steps", "cpu_steps", "gpu_ns_per_step", "cpu_ns_per_step", "gpu_ns_per_step_min", "cpu_ns_per_step_min"]);
    let mut rows = Vec::new();
    let _ = writeln!(
        out.report,
        "\n## The ceiling: the ray march as a plain Rust CPU kernel\n\nThe framed ray caster at {}x{} (GPU time of the `raycast` stage) and the same march as a plain Rust kernel on the host's {threads} threads (`cpu_march`, wall-clock time: the same rays, samples, table, empty-space skipping and early termination; post-classified, unshaded), {CAMERAS} cameras ({TURN_DEGREES}° apart), {} images each by each, taking turns: mean ± sigma (min, n) and ns per sample taken. Device: {}.\n\n| data set | GPU ms (raycast) | CPU kernel ms | samples (GPU / CPU) | ns a sample, GPU | ns a sample, CPU kernel | GPU / CPU (means, minima) |\n|---|---|---|---|---|---|---|",
        settings.image.width, settings.image.height, s.plan.iterations, s.ctx.info().name
    );
    for (spec, volume) in &s.volumes {
        let mut renderer = FramedRenderer::new(s.ctx, volume.clone(), &s.bone, settings.clone())?;
        let cpu = CpuMarch::new(&renderer).map_err(Error::Settings)?;
        let (mut gpu_ms, mut cpu_ms, mut gpu_steps, mut cpu_steps) = (Vec::new(), Vec::new(), 0u64, 0u64);
        for camera in &cameras {
            let params = renderer.params(camera)?;
            renderer.render(camera)?;
            cpu.image(&params, threads);
            for _ in 0..s.plan.iterations {
                let frame = renderer.render(camera)?;
                gpu_ms.push(frame.times.ms("raycast"));
                gpu_steps += frame.samples();
                let start = std::time::Instant::now();
                let image = cpu.image(&params, threads);
                cpu_ms.push(start.elapsed().as_secs_f64() * 1e3);
                cpu_steps += image.steps;
            }
            out.progress.tick();
        }
        let (gpu, cpu) = (Summary::of(&gpu_ms), Summary::of(&cpu_ms));
        let runs = gpu_ms.len() as f64;
        // ns a sample: an image's time over its samples (the mean image's).
        let per_step = |ms: f64, steps: u64| ms * 1e6 / (steps as f64 / runs);
        let (g, c, g_min, c_min) = (per_step(gpu.mean, gpu_steps), per_step(cpu.mean, cpu_steps), per_step(gpu.min, gpu_steps), per_step(cpu.min, cpu_steps));
        let _ = writeln!(out.report, "| {spec} | {} | {} | {gpu_steps} / {cpu_steps} | {g:.2} (min {g_min:.2}) | {c:.2} (min {c_min:.2}) | {:.2}x, {:.2}x |", cell(gpu), cell(cpu), g / c, g_min / c_min);
        csv.row(&[spec.clone(), format!("{:.4}", gpu.mean), format!("{:.4}", gpu.min), format!("{:.4}", cpu.mean), format!("{:.4}", cpu.min), gpu_steps.to_string(), cpu_steps.to_string(), format!("{g:.4}"), format!("{c:.4}"), format!("{g_min:.4}"), format!("{c_min:.4}")]);
        let summary = |s: Summary| serde_json::json!({ "mean": s.mean, "sigma": s.sigma, "min": s.min, "runs": s.runs });
        rows.push(serde_json::json!({ "volume": spec, "threads": threads, "gpu_ms": summary(gpu), "cpu_ms": summary(cpu), "gpu_steps": gpu_steps, "cpu_steps": cpu_steps, "gpu_ns_per_step": g, "cpu_ns_per_step": c, "gpu_ns_per_step_min": g_min, "cpu_ns_per_step_min": c_min, "gpu_over_cpu": g / c, "gpu_over_cpu_min": g_min / c_min }));
    }
    out.write_csv("ceiling.csv", csv)?;
    out.json("ceiling", serde_json::Value::Array(rows));
    Ok(())
}
