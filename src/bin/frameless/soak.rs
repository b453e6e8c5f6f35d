//! `frameless soak`: the loop for a long time, what it leaves behind.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

use frameless::app::bench::{Progress, ProgressStyle};
use frameless::frameless::FramelessRenderer;
use frameless::scene::Scene;

use crate::common::*;

#[derive(Args)]
pub(crate) struct SoakArgs {
    /// A scene file (TOML; see examples/scenes/reference.toml). Flags given as well override its keys.
    #[arg(long)]
    scene: Option<PathBuf>,
    #[command(flatten)]
    settings: Scene,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

pub(crate) fn soak(args: &SoakArgs) -> anyhow::Result<()> {
    let defaults: Scene = toml::from_str(frameless::app::soak::DEFAULTS).map_err(|e| anyhow::anyhow!("the soak's defaults: {e}"))?;
    if args.settings.run.every.is_some() || args.settings.run.tiles.is_some() {
        bail!("--every and --tiles are of the frames run writes; soak writes none");
    }
    let Setup { ctx, volume, tf, scene } = setup(scene_over(&defaults, &args.scene, &args.settings)?)?;
    let name = volume.name.clone();
    let mut renderer = FramelessRenderer::new(&ctx, volume, &tf, scene.settings.clone())?;
    let style = if args.json { ProgressStyle::Off } else { ProgressStyle::for_stderr() };
    let mut progress = Progress::new(style, "frameless soak", scene.run.iterations as u64);
    let report = frameless::app::soak::soak(&ctx, &mut renderer, &scene.camera, &scene.motion, scene.run.iterations as u64, &mut progress)?;
    progress.finish();
    let s = &scene.settings;
    if args.json {
        let mut value = serde_json::to_value(&report)?;
        value["rss_growth_percent"] = serde_json::json!(report.rss_growth_percent());
        value["passed"] = serde_json::json!(report.passed());
        value["device"] = serde_json::json!(ctx.info().name);
        // Whether validation_messages could count anything (FRAMELESS_VALIDATION=1).
        value["validation"] = serde_json::json!(ctx.info().validation);
        value["volume"] = serde_json::json!(name);
        value["width"] = serde_json::json!(s.image.width);
        value["height"] = serde_json::json!(s.image.height);
        value["check_every"] = serde_json::json!(s.sampler.check_every);
        value["motion"] = serde_json::json!(scene.motion.to_string());
        say!("{value}");
    } else {
        say!("{name} {}x{}, {} iterations ({}) from iteration {}, on {}", s.image.width, s.image.height, report.iterations, scene.motion, report.first_iteration, ctx.info().name);
        say!("  checks of the tree: {} run, {} failed{}", report.checks, report.checks_failed, report.failure.as_ref().map(|f| format!(": {f}")).unwrap_or_default());
        say!("  host memory (RSS): {:.1} MB after {} warm-up iterations, {:.1} MB at the end ({:+.2}%), {:.1} MB at most", report.rss_mb_start, report.warmup_iterations, report.rss_mb_end, report.rss_growth_percent(), report.rss_mb_max);
        say!("  device memory:     {:.1} MB after the warm-up, {:.1} MB at the end", report.device_mb_start, report.device_mb_end);
        say!("  GPU time {:.1} s, wall time {:.1} s", report.gpu_seconds, report.wall_seconds);
        let h = report.health;
        say!("  NaN or infinite: {} pixels, {} samples, {} gradients, {} scores; {} validation messages", h.nan_pixels, h.nan_samples, h.nan_gradients, h.nan_scores, report.validation_messages);
    }
    if !report.passed() {
        bail!("the soak failed: {}", report.failure.clone().unwrap_or_else(|| "NaN values or validation messages (see the report)".into()));
    }
    Ok(())
}
