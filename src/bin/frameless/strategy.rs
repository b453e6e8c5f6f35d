//! `frameless run --strategy framed|auto`: each image made by the framed renderer, or per image
//! by the method the calibration table names (`app::strategy::AutoRenderer`); per image its
//! method and GPU time (images.csv), the frames and a summary.

use std::path::PathBuf;

use anyhow::bail;

use frameless::app::bench::report::{Csv, Report};
use frameless::app::bench::{Progress, ProgressStyle};
use frameless::app::strategy::{frame_ms, framed_seconds, AutoRenderer, DISPLAY_HZ};
use frameless::framed::render::FramedRenderer;
use frameless::measure::stats::Summary;
use frameless::scene::ResolvedScene;
use frameless::strategy::{Calibration, Method, Strategy};

use crate::common::*;

/// Iterations each frameless renderer of the table runs at the first camera before the first
/// image, for its time budget to find its sample count (as equal_time tunes them).
const TUNE_ITERATIONS: u32 = 30;

/// The method column of an iteration the auto strategy rests: the camera still, its whole
/// frame on screen, nothing made.
const REST: &str = "rest (the whole frame shown, the camera still)";

/// The image as 8-bit RGB, or an error where a pixel is NaN or infinite.
pub(crate) fn rgb_of(image: &[[f32; 4]]) -> anyhow::Result<Vec<u8>> {
    if image.iter().any(|p| p.iter().any(|c| !c.is_finite())) {
        bail!("the image has NaN or infinite pixels");
    }
    Ok(image.iter().flat_map(|p| [p[0], p[1], p[2]].map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)).collect())
}

/// The renderer of a strategy other than frameless.
enum Maker {
    /// The framed renderer (upscaled where the image is made smaller).
    Framed(Box<FramedRenderer>),
    Auto(Box<AutoRenderer>),
}

pub(crate) fn run(scene: ResolvedScene, out: &PathBuf, json: bool) -> anyhow::Result<()> {
    let strategy = scene.strategy.method;
    let s = &scene.settings;
    // What only the frameless loop measures or draws.
    for (on, flag) in [(scene.run.tiles, "--tiles"), (s.sampler.count_steps, "--count-steps"), (s.sampler.model_lanes > 0, "--model-lanes"), (s.sampler.model_lines, "--model-lines")] {
        if on {
            bail!("{flag} measures or draws the frameless loop: with --strategy {strategy} it does not apply (use --strategy frameless)");
        }
    }
    let table = match (&scene.strategy.calibration, strategy) {
        (Some(path), Strategy::Auto) => Some(Calibration::load(std::path::Path::new(path))?),
        (None, Strategy::Auto) => Some(Calibration::builtin()?),
        (Some(_), _) => bail!("--calibration is the table of --strategy auto"),
        (None, _) => None,
    };
    let style = if json { ProgressStyle::Off } else { ProgressStyle::for_stderr() };
    let iterations = scene.run.iterations;
    let mut report = Report::new(out, Progress::new(style, "frameless run", iterations as u64))?;
    let Setup { ctx, volume, tf, scene } = setup(scene)?;
    let settings = &scene.settings;
    let (width, height) = settings.size();
    let name = volume.name.clone();
    let distance = settings.sampler.image_sample_distance;
    // A whole framed frame's GPU time at the first camera (`app::strategy::frame_ms`): the
    // auto strategy's frame cost and its frameless methods' budgets (measured by its own
    // whole-frame renderer), and what the summary reports.
    let (mut maker, frame_ms) = match table {
        Some(table) => {
            let auto = AutoRenderer::new(&ctx, &volume, &tf, settings, table, &scene.camera, None, TUNE_ITERATIONS)?;
            let ms = auto.frame_ms;
            (Maker::Auto(Box::new(auto)), ms)
        }
        None => {
            let mut whole = FramedRenderer::new(&ctx, volume.clone(), &tf, settings.render())?;
            let ms = frame_ms(&mut whole, &scene.camera)?;
            let renderer = if distance > 1.0 { FramedRenderer::upscaled(&ctx, volume.clone(), &tf, settings.made().render(), settings.size())? } else { whole };
            (Maker::Framed(Box::new(renderer)), ms)
        }
    };
    let mut csv = Csv::new(&["iteration", "method", "gpu_ms"]);
    // World time: the GPU time of the images made, and a display frame for each iteration the
    // auto strategy rests (the camera still, the whole frame shown).
    let mut seconds = 0.0;
    let mut image = Vec::new();
    let (mut made_ms, mut frames, mut chosen) = (Vec::new(), Vec::new(), std::collections::BTreeMap::<String, u32>::new());
    for i in 0..iterations {
        let camera = scene.motion.camera_at(&scene.camera, i, seconds);
        let (method, ms) = match &mut maker {
            Maker::Framed(renderer) => {
                let frame = renderer.render(&camera)?;
                let ms = framed_seconds(&frame) * 1e3;
                image = frame.colour;
                (Some(Method::Framed { image_sample_distance: distance }.describe()), ms)
            }
            Maker::Auto(auto) => match auto.next(seconds, &camera)? {
                Some(made) => {
                    image = made.image;
                    (Some(made.method.describe()), made.seconds * 1e3)
                }
                None => (None, 0.0),
            },
        };
        // An iteration at rest waits a display frame of world time.
        seconds += if method.is_some() { ms / 1e3 } else { 1.0 / DISPLAY_HZ };
        if method.is_some() {
            made_ms.push(ms);
        }
        let method = method.unwrap_or_else(|| REST.into());
        *chosen.entry(method.clone()).or_default() += 1;
        csv.row(&[i.to_string(), method, format!("{ms:.4}")]);
        if i + 1 == iterations || (scene.run.every > 0 && (i + 1) % scene.run.every == 0) {
            let path = out.join(format!("frame_{:06}.png", i + 1));
            let rgb = rgb_of(&image).map_err(|e| e.context(format!("iteration {}", i + 1)))?;
            frameless::framed::render::write_png(&path, width, height, &rgb)?;
            frames.push(path.display().to_string());
        }
        report.progress.tick();
    }
    report.write_csv("images.csv", csv)?;
    let mut summary = summary(&ctx, &name, (width, height), serde_json::Map::new());
    extend(&mut summary, serde_json::json!({
        "strategy": strategy.name(),
        "calibration": match &maker { Maker::Auto(auto) => serde_json::json!(auto.table.source), Maker::Framed(_) => serde_json::Value::Null },
        "iterations": iterations,
        "image_sample_distance": distance,
        "frame_ms_at_first_camera": frame_ms,
        "image_ms": Summary::of(&made_ms),
        "images_made": made_ms.len(),
        "methods": chosen,
        "motion": scene.motion.to_string(),
        "frames": frames,
    }));
    report.write("summary.json", &serde_json::to_string_pretty(&summary)?)?;
    report.finish(None)?;
    if json {
        say!("{summary}");
    } else {
        say!("{} {}x{}, {} iterations, --strategy {} on {}", name, width, height, iterations, strategy, ctx.info().name);
        for (method, count) in &chosen {
            say!("  {count:>6} x {method}");
        }
        let s = Summary::of(&made_ms);
        say!("  image GPU ms: mean {:.3}, sigma {:.3}, min {:.3} ({} images made)", s.mean, s.sigma, s.min, made_ms.len());
        say!("  wrote {} frame(s), images.csv and summary.json to {}", frames.len(), out.display());
    }
    Ok(())
}
