//! `frameless run`: the frameless loop for a number of iterations, its frames, per-iteration
//! stage times, summary and trace.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

use frameless::app::bench::report::{Csv, Report};
use frameless::app::bench::{Progress, ProgressStyle, StageRecord};
use frameless::frameless::display::{Display, Overlays, TILES_BY_STATE};
use frameless::frameless::sample::CoherenceStats;
use frameless::frameless::FramelessRenderer;
use frameless::gpu::Context;
use frameless::measure::stats::Summary;
use frameless::scene::Scene;

use crate::common::*;

#[derive(Args)]
pub(crate) struct RunArgs {
    /// A scene file (TOML; see examples/scenes/reference.toml). Flags given as well override its keys.
    #[arg(long)]
    scene: Option<PathBuf>,
    #[command(flatten)]
    settings: Scene,
    /// Output folder.
    #[arg(long, default_value = "frameless-run")]
    out: PathBuf,
    /// Print the JSON summary on stdout.
    #[arg(long)]
    json: bool,
    /// Run past one device, one process a rank under MPI: `mpirun -np N frameless run
    /// --distributed sort-first ...` shares the 2-d tree's leaves among the ranks (runs of the
    /// leaves in depth-first order, neighbours on screen), each rank holds the whole volume on
    /// its own Vulkan device and samples only its leaves, rank 0 gathers the samples into its
    /// deep buffer, makes the image (the single device's for the same samples) and updates the
    /// tree, which it sends every rank before the next iteration. Writes the last frame and
    /// summary.json (each rank's sample time, exchange time, bytes). Needs a frameless built
    /// with the feature `mpi`.
    #[arg(long, value_enum, value_name = "MODE")]
    distributed: Option<DistributedRun>,
    /// With --distributed: move the cuts between the ranks' leaves every N iterations, by the
    /// ranks' measured sample times (0: never).
    #[arg(long, value_name = "N", default_value_t = frameless::distributed::sort_first::DEFAULT_BALANCE_EVERY, requires = "distributed")]
    balance_every: u32,
}

/// How `run --distributed` divides the work.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum DistributedRun {
    /// Each rank a run of the 2-d tree's leaves; rank 0 gathers the samples.
    SortFirst,
}

pub(crate) fn run(args: &RunArgs) -> anyhow::Result<()> {
    let scene = scene_of(&args.scene, &args.settings)?;
    if scene.strategy.method != frameless::strategy::Strategy::Frameless {
        return crate::strategy::run(scene, &args.out, args.json);
    }
    if scene.strategy.calibration.is_some() {
        bail!("--calibration is the table of --strategy auto");
    }
    if args.distributed.is_some() {
        return run_sort_first(args, scene);
    }
    if scene.run.tiles && scene.settings.upscales() {
        bail!("--tiles draws the tiles of the image the loop makes, which --image-sample-distance makes smaller than the one shown: use one or the other");
    }
    // The output folder first: a place that cannot be written is refused before any GPU work.
    let style = if args.json { ProgressStyle::Off } else { ProgressStyle::for_stderr() };
    let mut report = Report::new(&args.out, Progress::new(style, "frameless run", scene.run.iterations as u64))?;
    let Setup { ctx, volume, tf, scene } = setup(scene)?;
    let (width, height) = (scene.settings.image.width, scene.settings.image.height);
    let name = volume.name.clone();
    // Read where it lies in its file (an uncompressed raw or NIfTI file), not held in memory.
    let mapped = volume.data.is_mapped();
    let mut renderer = FramelessRenderer::new(&ctx, volume, &tf, scene.settings.clone())?;
    let mut stages = scene.settings.stages();
    if renderer.streamed() {
        // The bricks the last iteration missed come in first.
        stages.insert(0, "stream");
    }
    let iterations = scene.run.iterations;
    let count = scene.settings.sampler.count_steps;
    let mut header = vec!["iteration".to_string()];
    header.extend(stages.iter().map(|s| format!("{s}_ms")));
    if count {
        header.extend(["rays".to_string(), "steps".to_string()]);
    }
    // Modelled warps: their figures summed over the iterations after the warm-up.
    let lanes = scene.settings.sampler.model_lanes;
    if lanes > 0 {
        header.extend([format!("warp_iterations_{lanes}"), format!("simd_utilisation_{lanes}")]);
    }
    let model_lines = scene.settings.sampler.model_lines;
    if model_lines {
        header.extend([format!("lines_per_request_{lanes}"), format!("lines_per_step_{lanes}")]);
    }
    let mut modelled = CoherenceStats::default();
    let mut lines = frameless::frameless::model_lines::LineStats::default();
    // The iterations after the warm-up that replayed (every `model_lines_every`).
    let mut replayed = 0u32;
    // With --count-steps too: the native counter's sums, to set beside the modelled ones.
    let mut native = CoherenceStats::default();
    let (mut rays, mut steps) = (Vec::new(), Vec::new());
    let mut csv = Csv::new(&header.iter().map(String::as_str).collect::<Vec<_>>());
    // The first iteration is a warm-up (first touch of every buffer); the summary leaves it out.
    let mut record = StageRecord::new(stages.clone(), 1);
    let mut frames = Vec::new();
    // `--tiles`: the frames written through the viewer's display stage, the tiles drawn over them.
    let tiles = if scene.run.tiles { Some(Display::new(&ctx, scene.settings.sampler.depth)?) } else { None };
    // A world-time camera path moves by the GPU time the iterations have taken.
    let mut seconds = 0.0;
    // Of the image the loop makes (smaller than the shown one with --image-sample-distance).
    let made = renderer.settings().clone();
    let mut samples_used = Vec::new();
    // A streamed volume: the first iteration whose samples missed no brick, and the GPU time
    // up to its end; the bricks uploaded.
    let (mut complete_at, mut uploaded) = (None, 0u64);
    // A failure mid-run (a frame that cannot be written, a broken tree) stops the loop; the
    // iterations done so far still go to stages.csv before the error is reported.
    let mut done = 0;
    let outcome: anyhow::Result<()> = 'run: {
        for i in 0..iterations {
            let samples = renderer.samples();
            let times = match renderer.iterate(&scene.motion.camera_at(&scene.camera, i, seconds)) {
                Ok(times) => times,
                Err(e) => break 'run Err(e.into()),
            };
            let ms = times.total_ms();
            if let Some(step) = renderer.stream_step() {
                uploaded += step.uploaded as u64;
                if step.missing == 0 && complete_at.is_none() {
                    complete_at = Some((i, seconds * 1e3 + ms));
                }
            }
            seconds += ms / 1e3;
            if i > 0 {
                samples_used.push(samples as f64);
            }
            let row = record.record(&times);
            let mut fields = vec![i.to_string()];
            fields.extend(row.iter().map(|v| format!("{v:.4}")));
            match renderer.coherence() {
                Ok(Some(c)) => {
                    fields.extend([samples.to_string(), c.lane_steps.to_string()]);
                    if i > 0 {
                        native.add(&c);
                        rays.push(samples as f64);
                        steps.push(c.lane_steps as f64);
                    }
                }
                Ok(None) => {}
                Err(e) => break 'run Err(e.into()),
            }
            match renderer.modelled_warps() {
                Ok(Some(m)) => {
                    fields.extend([m.warp_iterations(lanes).to_string(), format!("{:.6}", m.utilisation())]);
                    if i > 0 {
                        modelled.add(&m);
                    }
                }
                Ok(None) => {}
                Err(e) => break 'run Err(e.into()),
            }
            match renderer.modelled_lines() {
                Ok(Some(m)) => {
                    fields.extend([format!("{:.6}", m.lines_per_request()), format!("{:.6}", m.lines_per_step())]);
                    if i > 0 {
                        lines.add(&m);
                        replayed += 1;
                    }
                }
                // An iteration that did not replay (`model_lines_every`): empty cells.
                Ok(None) if model_lines => fields.extend([String::new(), String::new()]),
                Ok(None) => {}
                Err(e) => break 'run Err(e.into()),
            }
            csv.row(&fields);
            done = i + 1;
            let last = i + 1 == iterations;
            if last || (scene.run.every > 0 && (i + 1) % scene.run.every == 0) {
                let path = args.out.join(format!("frame_{:06}.png", i + 1));
                if let Err(e) = write_frame(&ctx, &renderer, &path, tiles.as_ref()) {
                    break 'run Err(e.context(format!("iteration {}", i + 1)));
                }
                frames.push(path.display().to_string());
            }
            report.progress.tick();
        }
        Ok(())
    };
    if let Err(error) = outcome {
        report.write_csv("stages.csv", csv)?;
        return Err(error.context(format!("frameless run stopped; stages.csv holds the {done} iterations done and {} frame(s) were written", frames.len())));
    }
    report.write_csv("stages.csv", csv)?;
    report.trace_timeline(&format!("run: {name}"), "run", &record.timeline);
    let mut stage_ms = serde_json::Map::new();
    for (stage, summary) in stages.iter().zip(record.summaries()) {
        stage_ms.insert(stage.to_string(), serde_json::to_value(summary)?);
    }
    let (per_stage, iteration_ms) = (&record.per_stage, &record.per_iteration);
    let mut summary = summary(&ctx, &name, (width, height), stage_ms);
    extend(&mut summary, serde_json::json!({
        "image_sample_distance": made.sampler.image_sample_distance,
        "volume_mapped": mapped,
        "made_width": made.image.width,
        "made_height": made.image.height,
        "iterations": iterations,
        "warmup_iterations": 1,
        "samples_per_iteration": renderer.settings().samples_per_iteration(),
        "distribution": scene.settings.sampler.distribution.name(),
        "tile_order": renderer.settings().tile_order().name(),
        "leaves": scene.settings.sampler.leaves,
        "depth": scene.settings.sampler.depth,
        "filter": scene.settings.reconstruction.name(),
        "motion": scene.motion.to_string(),
        "iteration_ms": record.iteration(),
        "frames": frames,
        "checks": renderer.checks_run(),
    }));
    // NaN or infinite values left in the last image and in what the loop keeps.
    let health = renderer.health()?;
    for (key, value) in serde_json::to_value(health)?.as_object().into_iter().flatten() {
        summary[key.as_str()] = value.clone();
    }
    if scene.settings.sampler.budget_ms > 0.0 {
        summary["budget_ms"] = serde_json::json!(scene.settings.sampler.budget_ms);
        // Whether it held, read from the last iterations; where not, the user is told why.
        let sample_stage = stages.iter().position(|s| *s == "sample");
        let fixed_ms: Vec<f64> = iteration_ms.iter().enumerate().map(|(i, total)| total - sample_stage.map_or(0.0, |k| per_stage[k][i])).collect();
        if let Some(verdict) = frameless::frameless::budget::Verdict::of(scene.settings.sampler.budget_ms, iteration_ms, &fixed_ms, &samples_used) {
            if let Some(warning) = verdict.warning(scene.settings.sampler.budget_ms, width, height) {
                eprintln!("warning: {warning}");
            }
            summary["budget"] = serde_json::to_value(verdict)?;
        }
    }
    // Where the count changes from one iteration to the next, its summary.
    if scene.settings.sampler.budget_ms > 0.0 || scene.settings.sampler.ratio_of == frameless::data::settings::RatioOf::Covered {
        summary["samples_per_iteration"] = serde_json::to_value(Summary::of(&samples_used))?;
    }
    if let Some(covered) = renderer.covered_pixels() {
        summary["covered_pixels"] = serde_json::json!(covered);
    }
    if let Some(step) = renderer.stream_step() {
        // A streamed volume: what the last iteration still missed.
        summary["stream_last_iteration"] = serde_json::to_value(step)?;
        summary["stream_uploaded"] = serde_json::json!(uploaded);
        summary["stream_complete_iteration"] = serde_json::json!(complete_at.map(|c| c.0));
        summary["stream_complete_gpu_ms"] = serde_json::json!(complete_at.map(|c| c.1));
    }
    if count {
        // The sample stage's own times (not the first stage's: `reproject`, `predict` or
        // `allocate` may come before it).
        let sample_ms: f64 = stages.iter().position(|s| *s == "sample").map_or(0.0, |k| per_stage[k].iter().sum());
        summary["rays"] = serde_json::to_value(Summary::of(&rays))?;
        summary["steps"] = serde_json::to_value(Summary::of(&steps))?;
        summary["sample_ns_per_step"] = serde_json::json!(sample_ms * 1e6 / steps.iter().sum::<f64>().max(1.0));
    }
    if lanes > 0 {
        // Modelled, not measured: what warps of this width would do with the same rays.
        let judged = iterations.saturating_sub(1).max(1) as f64;
        summary["modelled_warps"] = serde_json::json!({
            "modelled": true,
            "lanes": lanes,
            "simd_utilisation": modelled.utilisation(),
            "below_half": modelled.below_half(),
            "warp_iterations_per_iteration": modelled.warp_iterations(lanes) as f64 / judged,
            "steps_per_iteration": modelled.lane_steps as f64 / judged,
            "warps_per_iteration": modelled.subgroups as f64 / judged,
            "spread_pixels_per_lane": modelled.spread_per_lane(),
            "histogram": modelled.histogram,
        });
        if model_lines {
            // The replay checks itself: every lane's steps as the sampler recorded them.
            summary["modelled_warps"]["lines"] = serde_json::json!({
                "lines_per_request": lines.lines_per_request(),
                "lines_per_step": lines.lines_per_step(),
                "cells_per_step": lines.cells_per_step(),
                "requests_per_iteration": lines.requests as f64 / replayed.max(1) as f64,
                "warp_steps_per_iteration": lines.rounds as f64 / replayed.max(1) as f64,
                "replayed_steps_per_iteration": lines.steps as f64 / replayed.max(1) as f64,
                "replay_mismatches": lines.mismatches,
                "replayed_iterations": replayed,
            });
        }
        // At the width the device delivers, in consecutive subgroups at the advertised width,
        // the modelled figures are the native counter's: say whether they were.
        let layout = renderer.subgroup_layout();
        if count && lanes == layout.delivered() && layout.advertised == lanes {
            summary["modelled_warps"]["native_equal"] = serde_json::json!(native == modelled);
        }
    }
    report.write("summary.json", &serde_json::to_string_pretty(&summary)?)?;
    report.finish(None)?;
    if args.json {
        say!("{summary}");
    } else {
        say!("{} {}x{}, {} iterations of {} samples ({}), on {}", name, width, height, iterations, renderer.settings().samples_per_iteration(), scene.settings.sampler.distribution.name(), ctx.info().name);
        say!("  {:<12} {:>9} {:>9} {:>9}", "stage", "mean ms", "sigma", "min");
        for (stage, s) in stages.iter().zip(record.summaries()) {
            say!("  {stage:<12} {:9.3} {:9.3} {:9.3}", s.mean, s.sigma, s.min);
        }
        if lanes > 0 {
            say!("  modelled warps of {lanes} lanes: SIMD utilisation {:.3}, {:.0} warp iterations an iteration, {:.1}% of warps below half", modelled.utilisation(), modelled.warp_iterations(lanes) as f64 / iterations.saturating_sub(1).max(1) as f64, 100.0 * modelled.below_half());
            if model_lines {
                say!("  modelled lines at {lanes} lanes: {:.2} distinct 64-byte lines a request, {:.2} a warp step, {:.2} macro cells a warp step", lines.lines_per_request(), lines.lines_per_step(), lines.cells_per_step());
            }
        }
        say!("  wrote {} frame(s), stages.csv, summary.json and trace.json to {}", frames.len(), args.out.display());
    }
    if !health.is_clean() {
        bail!("NaN or infinite values after the last iteration: {health:?}");
    }
    Ok(())
}

/// Writes the renderer's image to `path`; with `tiles` (a `display` stage), the leaves' tiles
/// drawn over it by hit state, as the viewer's `display` kernel draws them.
pub(crate) fn write_frame(ctx: &Context, renderer: &FramelessRenderer, path: &std::path::Path, tiles: Option<&Display>) -> anyhow::Result<()> {
    let (width, height) = renderer.shown_size();
    // Refused where a pixel is NaN or infinite, with the tiles drawn over it or not.
    let plain = crate::strategy::rgb_of(&renderer.image()?)?;
    let rgb: Vec<u8> = match tiles {
        Some(display) if renderer.settings().uses_tree() => {
            let overlays = Overlays { bits: TILES_BY_STATE, axes: None };
            let rgba = display.draw(ctx, &renderer.display_inputs(overlays.bits), [width, height], &overlays)?;
            rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect()
        }
        _ => plain,
    };
    frameless::framed::render::write_png(path, width, height, &rgb)?;
    Ok(())
}

#[cfg(not(feature = "mpi"))]
fn run_sort_first(_args: &RunArgs, _scene: frameless::scene::ResolvedScene) -> anyhow::Result<()> {
    bail!("--distributed needs a frameless built with MPI: `cargo build --release --features mpi` (`FRAMELESS_MPI=1 scripts/setup` installs OpenMPI and libclang), then `mpirun -np N frameless run --distributed sort-first ...`")
}

/// `run --distributed sort-first`: this process one rank of the MPI run; rank 0 writes the
/// last frame and the summary.
#[cfg(feature = "mpi")]
fn run_sort_first(args: &RunArgs, scene: frameless::scene::ResolvedScene) -> anyhow::Result<()> {
    use frameless::distributed::mpi::run_sort_first;
    use mpi::traits::Communicator;

    if scene.run.tiles {
        bail!("--tiles is not drawn by --distributed (rank 0 writes the plain frame)");
    }
    let Some(universe) = mpi::initialize() else { bail!("MPI could not be initialised (is this process started by mpirun, and MPI not initialised twice?)") };
    let world = universe.world();
    let rank0 = world.rank() == 0;
    let iterations = scene.run.iterations;
    // Only rank 0 writes: its folder is checked before any GPU work.
    let style = if args.json || !rank0 { ProgressStyle::Off } else { ProgressStyle::for_stderr() };
    let mut report = if rank0 { Some(Report::new(&args.out, Progress::new(style, "frameless run --distributed sort-first", iterations as u64))?) } else { None };
    let Setup { ctx, volume, tf, scene } = setup(scene)?;
    let name = volume.name.clone();
    let (motion, base) = (scene.motion.clone(), scene.camera);
    let camera_at = move |i: u32, seconds: f64| motion.camera_at(&base, i, seconds);
    let mut tick = |_: u32| {
        if let Some(report) = &mut report {
            report.progress.tick();
        }
    };
    let run = run_sort_first(&world, &ctx, volume, &tf, &scene.settings, iterations, args.balance_every, &camera_at, &mut tick)?;
    let (Some(run), Some(mut report)) = (run, report) else { return Ok(()) };
    let path = args.out.join(format!("frame_{iterations:06}.png"));
    write_frame(&ctx, &run.display, &path, None)?;
    // The image stages' GPU times and the host iteration times, after the first iteration.
    let warm = |v: &[f64]| Summary::of(if v.len() > 1 { &v[1..] } else { v });
    let mut stage_ms = serde_json::Map::new();
    let image_stages: Vec<&str> = run.image_times.last().map(|t| t.scopes.iter().map(|(n, _)| n.as_str()).collect()).unwrap_or_default();
    for stage in &image_stages {
        let ms: Vec<f64> = run.image_times.iter().map(|t| t.ms(stage)).collect();
        stage_ms.insert(stage.to_string(), serde_json::to_value(warm(&ms))?);
    }
    let image_ms: Vec<f64> = run.image_times.iter().map(|t| t.total_ms()).collect();
    let (width, height) = (scene.settings.image.width, scene.settings.image.height);
    let health = run.display.health()?;
    let mut summary = summary(&ctx, &name, (width, height), stage_ms);
    extend(&mut summary, serde_json::json!({
        "distributed": "sort-first",
        "iterations": iterations,
        "warmup_iterations": 1,
        "samples_per_iteration": scene.settings.samples_per_iteration(),
        "leaves": scene.settings.sampler.leaves,
        "depth": scene.settings.sampler.depth,
        "filter": scene.settings.reconstruction.name(),
        "motion": scene.motion.to_string(),
        "balance_every": args.balance_every,
        "ranks": run.ranks,
        "cuts": run.cuts,
        "rank0_image_ms": warm(&image_ms),
        "iteration_host_ms": warm(&run.iteration_ms),
        "frames": [path.display().to_string()],
    }));
    for (key, value) in serde_json::to_value(health)?.as_object().into_iter().flatten() {
        summary[key.as_str()] = value.clone();
    }
    report.write("summary.json", &serde_json::to_string_pretty(&summary)?)?;
    report.finish(None)?;
    if args.json {
        say!("{summary}");
    } else {
        say!("sort-first over {} ranks: {name} {width}x{height}, {iterations} iterations of {} samples, on {}", run.ranks.len(), scene.settings.samples_per_iteration(), ctx.info().name);
        say!("  {:>4} {:>8} {:>9} {:>11} {:>12} {:>12}", "rank", "leaves", "samples", "sample ms", "exchange ms", "bytes sent");
        for r in &run.ranks {
            say!("  {:>4} {:>8.1} {:>9.1} {:>11.3} {:>12.3} {:>12.0}", r.rank, r.leaves, r.samples, r.sample_ms, r.exchange_ms, r.bytes_sent);
        }
        say!("  rank 0's image stages {:.3} ms an iteration (GPU), an iteration {:.3} ms (host clock, rank 0)", warm(&image_ms).mean, warm(&run.iteration_ms).mean);
        say!("  wrote {} and summary.json to {}", path.display(), args.out.display());
    }
    if !health.is_clean() {
        bail!("NaN or infinite values after the last iteration: {health:?}");
    }
    Ok(())
}
