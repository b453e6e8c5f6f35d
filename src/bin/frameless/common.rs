//! What the commands share: the scene of a command (its file and flags over the declared
//! defaults), the flags' help with their defaults, the device, the volume set up.

use std::path::PathBuf;


use frameless::data::transfer::TransferFunction;
use frameless::gpu::{Context, ContextOptions};
use frameless::scene::{ResolvedScene, Scene, SceneSettings};


/// The scene file (or nothing) with the flags given on the command line laid over it, resolved
/// over the defaults.
pub(crate) fn scene_of(file: &Option<PathBuf>, flags: &Scene) -> anyhow::Result<ResolvedScene> {
    scene_over(&Scene::default(), file, flags)
}

/// `scene_of` over a command's own defaults `base` (which the file and the flags override).
pub(crate) fn scene_over(base: &Scene, file: &Option<PathBuf>, flags: &Scene) -> anyhow::Result<ResolvedScene> {
    let mut scene = base.clone();
    if let Some(path) = file {
        scene.overlay(&Scene::load(path).map_err(anyhow::Error::msg)?);
    }
    scene.overlay(flags);
    let origin = match file {
        Some(path) => format!("scene {}", path.display()),
        None => "settings".into(),
    };
    scene.resolve().map_err(|e| anyhow::anyhow!("{origin}: {e}"))
}

/// Appends each flag's default, from the declared keys, to its help: the defaults are written
/// once, and `--help` shows them.
pub(crate) fn with_defaults(command: clap::Command) -> clap::Command {
    let by_field = |settings: &SceneSettings| -> std::collections::HashMap<&'static str, String> {
        settings.keys().into_iter().filter_map(|key| Some((key.field(), key.text?))).collect()
    };
    let defaults = by_field(&SceneSettings::default());
    // The soak's own defaults lie over the common ones.
    let soak = Scene::parse(frameless::app::soak::DEFAULTS).ok().and_then(|s| s.settings().ok()).map(|s| by_field(&s)).unwrap_or_else(|| defaults.clone());
    command.mut_subcommands(|sub| {
        let defaults = if sub.get_name() == "soak" { &soak } else { &defaults };
        sub.mut_args(|arg| match (defaults.get(arg.get_id().as_str()), arg.get_help()) {
            (Some(value), Some(help)) => {
                let help = format!("{help} [default: {value}]");
                arg.help(help)
            }
            _ => arg,
        })
    })
}

pub(crate) fn open_context() -> anyhow::Result<Context> {
    Ok(Context::new(&ContextOptions::from_env())?)
}

/// What both `render` and `run` set up.
pub(crate) struct Setup {
    pub(crate) ctx: Context,
    pub(crate) volume: frameless::data::volume::Volume,
    pub(crate) tf: TransferFunction,
    pub(crate) scene: ResolvedScene,
}

pub(crate) fn setup(scene: ResolvedScene) -> anyhow::Result<Setup> {
    let tf = TransferFunction::from_spec(&scene.tf)?;
    let ctx = open_context()?;
    let streamable = frameless::framed::raycast::streamable(&scene.settings.raycast);
    scene.volume.check_fits_before_load(ctx.info().max_image_dimension_3d, ctx.info().device_local_heap_bytes, streamable)?;
    let volume = scene.volume.load()?.oriented(scene.orientation);
    for warning in &volume.warnings {
        eprintln!("warning: {warning}");
    }
    Ok(Setup { ctx, volume, tf, scene })
}

/// What the JSON summaries of `render` and `run` both begin with: the device, the volume, the
/// image's size, each stage's GPU ms and the validation layer's message count; each command adds
/// its own keys to it.
pub(crate) fn summary(ctx: &Context, volume: &str, size: (u32, u32), stage_ms: serde_json::Map<String, serde_json::Value>) -> serde_json::Value {
    serde_json::json!({
        "device": ctx.info().name,
        "volume": volume,
        "width": size.0,
        "height": size.1,
        "stage_ms": stage_ms,
        "validation_messages": ctx.validation_messages().len(),
    })
}

/// Adds `fields` (a JSON object) to `summary`.
pub(crate) fn extend(summary: &mut serde_json::Value, fields: serde_json::Value) {
    if let (Some(into), serde_json::Value::Object(fields)) = (summary.as_object_mut(), fields) {
        into.extend(fields);
    }
}
