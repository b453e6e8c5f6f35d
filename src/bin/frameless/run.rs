//! `frameless run`: the frameless loop for a number of iterations, its frames, per-iteration
//! stage times, summary and trace.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

use frameless::app::bench::report::{Csv, Report};
use frameless::app::bench::{Progress, ProgressStyle};
use frameless::frameless::FramelessRenderer;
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
}

pub(crate) fn run(args: &RunArgs) -> anyhow::Result<()> {
    let scene = scene_of(&args.scene, &args.settings)?;
    if scene.run.tiles && scene.settings.upscales() {
        bail!("--tiles draws the tiles of the image the loop makes, which --image-sample-distance makes smaller than the one shown: use one or the other");
    }
    // The output folder first: a place that cannot be written is refused before any GPU work.
    let style = if args.json { ProgressStyle::Off } else { ProgressStyle::for_stderr() };
    let mut report = Report::new(&args.out, Progress::new(style, "frameless run", scene.run.iterations as u64))?;
    let Setup { ctx, volume, tf, scene } = setup(scene)?;
    let (width, height) = (scene.settings.image.width, scene.settings.image.height);
    let name = volume.name.clone();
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
    let (mut rays, mut steps) = (Vec::new(), Vec::new());
    let mut csv = Csv::new(&header.iter().map(String::as_str).collect::<Vec<_>>());
    let mut per_stage: Vec<Vec<f64>> = vec![Vec::new(); stages.len()];
    let mut timeline = Vec::new();
    let mut frames = Vec::new();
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
            let row: Vec<f64> = stages.iter().map(|s| times.ms(s)).collect();
            let mut fields = vec![i.to_string()];
            fields.extend(row.iter().map(|v| format!("{v:.4}")));
            match renderer.coherence() {
                Ok(Some(c)) => {
                    fields.extend([samples.to_string(), c.lane_steps.to_string()]);
                    if i > 0 {
                        rays.push(samples as f64);
                        steps.push(c.lane_steps as f64);
                    }
                }
                Ok(None) => {}
                Err(e) => break 'run Err(e.into()),
            }
            csv.row(&fields);
            done = i + 1;
            // The first iteration is a warm-up (first touch of every buffer); the summary leaves it out.
            if i > 0 {
                for (stage, v) in row.iter().enumerate() {
                    per_stage[stage].push(*v);
                }
            }
            timeline.push(times.scopes);
            let last = i + 1 == iterations;
            if last || (scene.run.every > 0 && (i + 1) % scene.run.every == 0) {
                let path = args.out.join(format!("frame_{:06}.png", i + 1));
                if let Err(e) = write_frame(&renderer, &path, scene.run.tiles) {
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
    report.trace_timeline(&format!("run: {name}"), "run", &timeline);
    let mut stage_ms = serde_json::Map::new();
    for (stage, values) in stages.iter().zip(&per_stage) {
        stage_ms.insert(stage.to_string(), serde_json::to_value(Summary::of(values))?);
    }
    let iteration_ms: Vec<f64> = (0..per_stage[0].len()).map(|i| per_stage.iter().map(|v| v[i]).sum()).collect();
    let summary = serde_json::json!({
        "device": ctx.info().name,
        "volume": name,
        "width": width,
        "height": height,
        "image_sample_distance": made.sampler.image_sample_distance,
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
        "stage_ms": stage_ms,
        "iteration_ms": Summary::of(&iteration_ms),
        "frames": frames,
        "checks": renderer.checks_run(),
        "validation_messages": ctx.validation_messages().len(),
    });
    // NaN or infinite values left in the last image and in what the loop keeps.
    let health = renderer.health()?;
    let mut summary = summary;
    for (key, value) in serde_json::to_value(health)?.as_object().into_iter().flatten() {
        summary[key.as_str()] = value.clone();
    }
    if scene.settings.sampler.budget_ms > 0.0 {
        summary["budget_ms"] = serde_json::json!(scene.settings.sampler.budget_ms);
        // Whether it held, read from the last iterations; where not, the user is told why.
        let sample_stage = stages.iter().position(|s| *s == "sample");
        let fixed_ms: Vec<f64> = iteration_ms.iter().enumerate().map(|(i, total)| total - sample_stage.map_or(0.0, |k| per_stage[k][i])).collect();
        if let Some(verdict) = frameless::frameless::budget::Verdict::of(scene.settings.sampler.budget_ms, &iteration_ms, &fixed_ms, &samples_used) {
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
    report.write("summary.json", &serde_json::to_string_pretty(&summary)?)?;
    report.finish(None)?;
    if args.json {
        say!("{summary}");
    } else {
        say!("{} {}x{}, {} iterations of {} samples ({}), on {}", name, width, height, iterations, renderer.settings().samples_per_iteration(), scene.settings.sampler.distribution.name(), ctx.info().name);
        say!("  {:<12} {:>9} {:>9} {:>9}", "stage", "mean ms", "sigma", "min");
        for (stage, values) in stages.iter().zip(&per_stage) {
            let s = Summary::of(values);
            say!("  {stage:<12} {:9.3} {:9.3} {:9.3}", s.mean, s.sigma, s.min);
        }
        say!("  wrote {} frame(s), stages.csv, summary.json and trace.json to {}", frames.len(), args.out.display());
    }
    if !health.is_clean() {
        bail!("NaN or infinite values after the last iteration: {health:?}");
    }
    Ok(())
}

/// Writes the renderer's image to `path` (with the tiles drawn over it when asked).
pub(crate) fn write_frame(renderer: &FramelessRenderer, path: &std::path::Path, tiles: bool) -> anyhow::Result<()> {
    let settings = renderer.settings();
    let (width, height) = renderer.shown_size();
    let image = renderer.image()?;
    if image.iter().any(|p| p.iter().any(|c| !c.is_finite())) {
        bail!("the image has NaN or infinite pixels");
    }
    let mut rgb: Vec<u8> = image.iter().flat_map(|p| [p[0], p[1], p[2]].map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)).collect();
    if tiles && settings.uses_tree() {
        draw_tiles(&mut rgb, width, &renderer.tree()?);
    }
    frameless::framed::render::write_png(path, width, height, &rgb)?;
    Ok(())
}

/// Outlines every leaf's tile in green (hit), red (miss) or grey (undefined).
pub(crate) fn draw_tiles(rgb: &mut [u8], width: u32, tree: &frameless::frameless::tree::Tree) {
    for (position, &slot) in tree.leaves.iter().enumerate() {
        let b = tree.nodes[slot as usize].bounds;
        let colour = frameless::frameless::display::tile_rgb(tree.leaf_state[position]);
        let mut put = |x: u32, y: u32| {
            let i = ((y * width + x) * 3) as usize;
            rgb[i..i + 3].copy_from_slice(&colour);
        };
        for x in b[0]..b[2] {
            put(x, b[1]);
        }
        for y in b[1]..b[3] {
            put(b[0], y);
        }
    }
}
