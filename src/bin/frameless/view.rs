//! `frameless view`: the viewer.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

use frameless::data::transfer::TransferFunction;
use frameless::scene::Scene;

use crate::common::*;

#[derive(Args)]
pub(crate) struct ViewArgs {
    /// A scene file (TOML; see examples/scenes/reference.toml). Flags given as well override its keys.
    #[arg(long)]
    scene: Option<PathBuf>,
    #[command(flatten)]
    settings: Scene,
    /// Sampling time per displayed frame, ms (at least one iteration a frame); not
    /// `--budget-ms`, which sets each iteration's GPU time (`sampler.budget_ms`).
    #[arg(long, default_value_t = 16.0)]
    frame_ms: f64,
    /// Save the window's image to this PNG after --after displayed frames, then exit.
    #[arg(long)]
    screenshot: Option<PathBuf>,
    /// Displayed frames before --screenshot is taken.
    #[arg(long, default_value_t = 60)]
    after: u32,
    /// Folder for the screenshots the P key saves (shot_000.png, ...).
    #[arg(long, default_value = ".")]
    shots: PathBuf,
    /// Overlays to start with, comma-separated: tiles (by hit state), scores (tiles by score
    /// rank), ages (heat map of sample age), axes (the patient axes R, A, S in a corner);
    /// without it, axes for a volume whose file states its orientation, none otherwise.
    #[arg(long, value_delimiter = ',')]
    overlay: Vec<String>,
}

pub(crate) fn view(args: &ViewArgs) -> anyhow::Result<()> {
    if !(args.frame_ms.is_finite() && args.frame_ms >= 0.0) {
        bail!("--frame-ms {}: a time in milliseconds, 0 or more", args.frame_ms);
    }
    if args.screenshot.is_some() && args.after == 0 {
        bail!("--after must be at least 1 displayed frame");
    }
    let mut overlay = 0;
    for name in &args.overlay {
        overlay |= match name.as_str() {
            "tiles" => frameless::frameless::display::TILES_BY_STATE,
            "scores" => frameless::frameless::display::TILES_BY_SCORE,
            "ages" => frameless::frameless::display::AGE_HEAT,
            "axes" => frameless::frameless::display::ANATOMY_AXES,
            other => bail!("unknown overlay '{other}': use tiles, scores, ages or axes"),
        };
    }
    if args.settings.run != Default::default() {
        bail!("--iterations and --every are for run; view runs until its window closes");
    }
    let scene = scene_of(&args.scene, &args.settings)?;
    use frameless::app::view::ViewStrategy;
    use frameless::strategy::{Calibration, Strategy};
    let strategy = match (scene.strategy.method, &scene.strategy.calibration) {
        (Strategy::Auto, Some(path)) => ViewStrategy::Auto(Calibration::load(std::path::Path::new(path))?),
        (Strategy::Auto, None) => ViewStrategy::Auto(Calibration::builtin()?),
        (_, Some(_)) => bail!("--calibration is the table of --strategy auto"),
        (Strategy::Framed, None) => ViewStrategy::Framed,
        (Strategy::Frameless, None) => ViewStrategy::Frameless,
    };
    let tf = TransferFunction::from_spec(&scene.tf)?;
    let volume = scene.volume.load()?.oriented(scene.orientation);
    for warning in &volume.warnings {
        eprintln!("warning: {warning}");
    }
    if args.overlay.is_empty() && volume.directions.is_some() {
        overlay = frameless::frameless::display::ANATOMY_AXES;
    }
    frameless::app::view::run(frameless::app::view::ViewOptions {
        volume,
        tf,
        settings: scene.settings,
        camera: scene.camera,
        budget: std::time::Duration::from_secs_f64(args.frame_ms / 1e3),
        screenshot: args.screenshot.clone().map(|path| (path, args.after)),
        shots: args.shots.clone(),
        overlay,
        validation: false,
        strategy,
    })?;
    Ok(())
}
