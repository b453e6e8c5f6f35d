//! The `frameless` command line: `info`, `render`, `run`, `soak`, `view` and `bench`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::bail;

/// `println!` that returns the write's error from the function (which returns
/// `anyhow::Result`) instead of panicking: a closed pipe, a full disk.
macro_rules! say {
    ($($arg:tt)*) => {
        { use std::io::Write as _; writeln!(std::io::stdout().lock(), $($arg)*)? }
    };
}
use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand};

use frameless::gpu::{Context, ContextOptions};
use frameless::framed::render::FramedRenderer;
use frameless::app::bench::report::{Csv, Report};
use frameless::app::bench::{Experiment, Progress, ProgressStyle};
use frameless::frameless::{FramelessRenderer, FramelessSettings};
use frameless::scene::{ResolvedScene, Scene, SceneSettings};
use frameless::data::settings::{CameraSection, ImageSection, RaycastSection, Suite, VolumeSection};
use frameless::data::transfer::TransferFunction;
use frameless::measure::stats::Summary;

#[derive(Parser)]
#[command(name = "frameless", version, about = "Adaptive frameless ray casting of volume data on Vulkan compute.",
    long_about = "Adaptive frameless ray casting of volume data (CT, MRI, simulations) on a hand-written Vulkan compute engine.\n\
Runs on any Vulkan 1.3 device, including Mesa's lavapipe on the CPU. FRAMELESS_VALIDATION=1 enables the Khronos validation layer; FRAMELESS_DEVICE=<index or name> picks the device.")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the Vulkan device, driver, subgroup and timestamp properties and relevant limits.
    Info {
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Render one framed image of a volume to a PNG and print the GPU time of each stage.
    Render(RenderArgs),
    /// Run the adaptive frameless renderer for a number of iterations: PNG frames, a CSV of
    /// per-iteration stage times and a JSON summary (mean, sigma, min, max per stage).
    Run(RunArgs),
    /// Run the frameless loop for a long time and report what it leaves behind: by default
    /// 10^6 iterations of a 64x64 image under a rotating camera, the 2-d tree verified on the
    /// device every 1000 iterations, the iteration counter wrapping half way; host and device
    /// memory after the warm-up and at the end, NaNs, validation messages. The settings of
    /// run apply.
    Soak(SoakArgs),
    /// Open a window and explore the volume interactively, rendered frameless (H in the
    /// window lists the keys). Needs X11 or Wayland.
    View(ViewArgs),
    /// Run the evaluation (thesis chapter 5): phase, distribution, SIMD-utilisation, effect and
    /// filter timings and image quality over time; writes report.md, SVG plots, CSV, JSON and
    /// a Chrome trace (open trace.json in Perfetto or chrome://tracing).
    Bench(BenchArgs),
    /// Compare an image with a reference image (8-bit PNGs of one size): PSNR over RGB, SSIM,
    /// LDR-FLIP and the absolute differences in levels of 255, as the evaluation scores its
    /// images. Needs no GPU.
    Compare(CompareArgs),
}

#[derive(Args)]
struct CompareArgs {
    /// The image to score (PNG).
    image: PathBuf,
    /// The reference it is scored against (PNG of the same size).
    reference: PathBuf,
    /// Print one JSON object on stdout instead of text.
    #[arg(long)]
    json: bool,
}

/// The sections `render` reads: one image needs no sampler, filter or run.
#[derive(Args)]
struct FramedScene {
    #[command(flatten, next_help_heading = "Volume")]
    volume: VolumeSection,
    #[command(flatten, next_help_heading = "Image")]
    image: ImageSection,
    #[command(flatten, next_help_heading = "Camera")]
    camera: CameraSection,
    #[command(flatten, next_help_heading = "Ray casting")]
    raycast: RaycastSection,
}

#[derive(Args)]
struct RenderArgs {
    /// A scene file (TOML; see examples/scenes/reference.toml). Flags given as well override its keys.
    #[arg(long)]
    scene: Option<PathBuf>,
    #[command(flatten)]
    settings: FramedScene,
    /// Output PNG.
    #[arg(long, default_value = "frameless.png")]
    out: PathBuf,
    /// Render this many times in one process and report per stage the min, median and mean
    /// over the renders after the first (warm timings; the first, cold, is reported on its own).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    repeat: u32,
    /// Also write the volume as the renderer holds it (scaled, turned upright) to this file as
    /// raw voxels, x fastest, little-endian, for another program to read; its size, type and
    /// spacing are printed (`saved_volume` in the JSON), as `--dims`, `--dtype` and `--spacing`
    /// take them back.
    #[arg(long, value_name = "FILE.raw")]
    save_volume: Option<PathBuf>,
    /// Cast the rays of an image this many times narrower and lower than the one shown (VTK's
    /// image sample distance; 1 ..= 8, 1: off), spanning the shown field of view, and show it
    /// interpolated bilinearly on the GPU (the `upscale` stage, timed on its own): what a
    /// framed image costs at the coarse sizes VTK's interactive mode renders.
    #[arg(long, value_name = "D")]
    image_sample_distance: Option<f64>,
    /// Print one JSON object on stdout instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct RunArgs {
    /// A scene file (TOML; see examples/scenes/reference.toml). Flags given as well override its keys.
    #[arg(long)]
    scene: Option<PathBuf>,
    #[command(flatten)]
    settings: Scene,
    /// Draw the 2-d tree's tile boundaries over the written frames.
    #[arg(long)]
    tiles: bool,
    /// Output folder.
    #[arg(long, default_value = "frameless-run")]
    out: PathBuf,
    /// Print the JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct SoakArgs {
    /// A scene file (TOML; see examples/scenes/reference.toml). Flags given as well override its keys.
    #[arg(long)]
    scene: Option<PathBuf>,
    #[command(flatten)]
    settings: Scene,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct BenchArgs {
    /// quick (small images, minutes on 2 CPU cores) or thesis (1024x768, 589,824 samples,
    /// 1000 iterations per configuration).
    #[arg(long, value_enum, default_value_t = Suite::Quick)]
    suite: Suite,
    /// Volumes, comma-separated [default: bucky,jet@64,chameleon@64 (quick) or
    /// bucky,jet@256,chameleon@256 (thesis)].
    #[arg(long, value_delimiter = ',')]
    volumes: Vec<String>,
    /// Image size WxH instead of the suite's.
    #[arg(long)]
    size: Option<String>,
    /// Measured iterations per configuration instead of the suite's.
    #[arg(long)]
    iterations: Option<u32>,
    /// Only these experiments, comma-separated [default: all].
    #[arg(long, value_enum, value_delimiter = ',')]
    only: Vec<Experiment>,
    /// Output folder.
    #[arg(long, default_value = "frameless-bench")]
    out: PathBuf,
    /// Take up a run into the same --out that was cut short (Ctrl-C, killed): the experiments
    /// it finished, with the same options, are not run again.
    #[arg(long)]
    resume: bool,
}

#[derive(Args)]
struct ViewArgs {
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

/// The scene file (or nothing) with the flags given on the command line laid over it, resolved
/// over the defaults.
fn scene_of(file: &Option<PathBuf>, flags: &Scene) -> anyhow::Result<ResolvedScene> {
    scene_over(&Scene::default(), file, flags)
}

/// `scene_of` over a command's own defaults `base` (which the file and the flags override).
fn scene_over(base: &Scene, file: &Option<PathBuf>, flags: &Scene) -> anyhow::Result<ResolvedScene> {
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
fn with_defaults(command: clap::Command) -> clap::Command {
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

fn open_context() -> anyhow::Result<Context> {
    Ok(Context::new(&ContextOptions::from_env())?)
}

fn info(json: bool) -> anyhow::Result<()> {
    let ctx = open_context()?;
    let info = ctx.info();
    // What the device really launches, for the sampling kernel's default workgroup.
    let layout = frameless::measure::subgroups::probe(&ctx, 64, None)?;
    // The largest frameless image the limits allow (default settings, f32 colours).
    let most = |depth: u32| FramelessSettings::default().with(|c| c.sampler.depth = depth).max_pixels(info);
    if json {
        let mut value = serde_json::to_value(info)?;
        value["subgroup_size_delivered"] = serde_json::json!(layout.delivered());
        value["subgroup_layout_faithful"] = serde_json::json!(layout.is_faithful());
        value["frameless_max_pixels"] = serde_json::json!({"depth_1": most(1), "depth_8": most(frameless::frameless::deep_buffer::MAX_DEPTH)});
        say!("{}", serde_json::to_string_pretty(&value)?);
        return Ok(());
    }
    say!("devices:");
    for (i, (name, kind)) in ctx.devices().iter().enumerate() {
        say!("  [{i}] {name} ({kind:?}){}", if i == info.index { "  <- chosen" } else { "" });
    }
    say!("device:            {} ({:?}, vendor {:#06x}, device {:#06x})", info.name, info.kind, info.vendor_id, info.device_id);
    say!("driver:            {} {}", info.driver_name, info.driver_info);
    say!("Vulkan API:        {}", info.api_version);
    say!("subgroup size:     {} advertised (min {}, max {}), in compute: {}", info.subgroup_size, info.min_subgroup_size, info.max_subgroup_size, info.subgroup_in_compute);
    say!("subgroups run:     {}", layout.describe());
    say!("subgroup ops:      {}", info.subgroup_operations.join(", "));
    say!("64-bit atomics:    {}", if info.int64_atomics { "yes (--reproject and --predict can run)" } else { "no (--reproject and --predict are refused)" });
    say!("timestamps:        period {} ns, {} valid bits", info.timestamp_period_ns, info.timestamp_valid_bits);
    say!("max 3-D image:     {}", info.max_image_dimension_3d);
    say!("max storage range: {} bytes", info.max_storage_buffer_range);
    say!("largest frameless image: {} pixels at depth 1, {} at depth {} (default settings, f32 colours)", most(1), most(frameless::frameless::deep_buffer::MAX_DEPTH), frameless::frameless::deep_buffer::MAX_DEPTH);
    say!("device-local heap: {:.0} MiB", info.device_local_heap_bytes as f64 / 1048576.0);
    say!("push constants:    {} bytes", info.max_push_constants_size);
    say!("workgroup:         {} invocations, size {:?}, {} bytes shared", info.max_compute_workgroup_invocations, info.max_compute_workgroup_size, info.max_compute_shared_memory);
    say!("validation:        {}", if info.validation { "on" } else { "off (FRAMELESS_VALIDATION=1 turns it on)" });
    Ok(())
}

fn compare(args: &CompareArgs) -> anyhow::Result<()> {
    use frameless::measure::quality;
    let (width, height, image) = frameless::framed::render::read_png(&args.image)?;
    let (ref_width, ref_height, reference) = frameless::framed::render::read_png(&args.reference)?;
    if (width, height) != (ref_width, ref_height) {
        bail!("{} is {width}x{height}, {} is {ref_width}x{ref_height}: only images of one size are compared", args.image.display(), args.reference.display());
    }
    // Per pixel the RGB differences in levels of 255, as the images hold them.
    let differences: Vec<[f64; 3]> = image.iter().zip(&reference).map(|(a, b)| std::array::from_fn(|c| ((a[c] - b[c]).abs() * 255.0).round() as f64)).collect();
    let levels: Vec<f64> = differences.iter().map(|d| d.iter().cloned().fold(0.0, f64::max)).collect();
    let channel_sum: f64 = differences.iter().flatten().sum();
    let pixels = levels.len().max(1) as f64;
    let value = serde_json::json!({
        "width": width,
        "height": height,
        "psnr_db": quality::psnr(&image, &reference),
        "ssim": quality::ssim(&image, &reference, width, height),
        "flip": quality::flip(&image, &reference, width, height),
        "mean_abs_diff": channel_sum / (3.0 * pixels),
        "max_abs_diff": levels.iter().cloned().fold(0.0, f64::max),
        "pixels_over_8_levels": levels.iter().filter(|&&l| l > 8.0).count() as f64 / pixels,
    });
    if args.json {
        say!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        say!("{}x{} pixels: PSNR {:.2} dB, SSIM {:.4}, FLIP {:.4}; RGB differences in levels of 255: mean {:.2}, max {}, {:.2}% of pixels more than 8 apart",
            width, height, value["psnr_db"].as_f64().unwrap_or(0.0), value["ssim"].as_f64().unwrap_or(0.0), value["flip"].as_f64().unwrap_or(0.0),
            value["mean_abs_diff"].as_f64().unwrap_or(0.0), value["max_abs_diff"], 100.0 * value["pixels_over_8_levels"].as_f64().unwrap_or(0.0));
    }
    Ok(())
}

/// What both `render` and `run` set up.
struct Setup {
    ctx: Context,
    volume: frameless::data::volume::Volume,
    tf: TransferFunction,
    scene: ResolvedScene,
}

fn setup(scene: ResolvedScene) -> anyhow::Result<Setup> {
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

fn render(args: &RenderArgs) -> anyhow::Result<()> {
    let f = &args.settings;
    if f.camera.motion.is_some() {
        bail!("--motion moves the camera of run and view; render draws one image");
    }
    let flags = Scene { volume: f.volume.clone(), image: f.image.clone(), camera: f.camera.clone(), raycast: f.raycast.clone(), ..Scene::default() };
    let scene = scene_of(&args.scene, &flags)?;
    // The image made smaller and upscaled: refused before any GPU work where out of range.
    let distance = args.image_sample_distance.unwrap_or(1.0);
    let framed = scene.settings.with(|c| c.sampler.image_sample_distance = distance);
    framed.sampler.check_keys()?;
    let Setup { ctx, volume, tf, scene } = setup(scene)?;
    framed.check_shown_image(ctx.info())?;
    let (dims, voxel_type) = (volume.dims, volume.data.type_name());
    let name = volume.name.clone();
    let saved_volume = match &args.save_volume {
        Some(path) => {
            frameless::write_whole(path, volume.data.as_bytes())?;
            let dtype = match volume.data.type_name() {
                "uint8" => "u8",
                "uint16" => "u16",
                _ => "f32",
            };
            let spacing = volume.spacing;
            Some(serde_json::json!({"path": path.display().to_string(), "dims": dims, "dtype": dtype, "spacing": spacing}))
        }
        None => None,
    };
    // The made image's rays (the scene's own where nothing is made smaller).
    let made = framed.made().render();
    let mut renderer = if framed.upscales() {
        FramedRenderer::upscaled(&ctx, volume, &tf, made, framed.size())?
    } else {
        FramedRenderer::new(&ctx, volume, &tf, made)?
    };
    let mut frame = renderer.render(&scene.camera)?;
    // Warm timings: the renders after the first, per stage.
    let first = frame.times.clone();
    let mut warm: std::collections::BTreeMap<String, Vec<f64>> = std::collections::BTreeMap::new();
    for _ in 1..args.repeat {
        frame = renderer.render(&scene.camera)?;
        for (scope, ns) in &frame.times.scopes {
            warm.entry(scope.clone()).or_default().push(ns / 1e6);
        }
    }
    frame.write_png(&args.out)?;
    let nan_pixels = frame.nan_pixels();
    let validation = ctx.validation_messages();
    let warm: Vec<(String, Summary)> = warm.into_iter().map(|(scope, v)| (scope, Summary::of(&v))).collect();
    if args.json {
        // The first (cold) render's times, and with --repeat the warm ones' summaries.
        let mut stage_ms = serde_json::Map::new();
        for (scope, ns) in &first.scopes {
            let entry = stage_ms.entry(scope.clone()).or_insert(serde_json::json!(0.0));
            *entry = serde_json::json!(entry.as_f64().unwrap_or(0.0) + ns / 1e6);
        }
        let stage_ms_repeat: serde_json::Map<String, serde_json::Value> = warm.iter().map(|(scope, s)| (scope.clone(), serde_json::to_value(s).unwrap_or_default())).collect();
        let report = serde_json::json!({
            "device": ctx.info().name,
            "volume": name,
            "dims": dims,
            "voxel_type": voxel_type,
            "width": frame.width,
            "height": frame.height,
            "stage_ms": stage_ms,
            "stage_ms_repeat": stage_ms_repeat,
            "repeat": args.repeat,
            "nan_pixels": nan_pixels,
            "hit_pixels": frame.hit_pixels(),
            "samples": frame.samples(),
            // The ray caster's cost per step (warm median with --repeat), to hold the sampler's against.
            "rays": frame.ray_info.len(),
            "image_sample_distance": distance,
            "raycast_ns_per_step": warm.iter().find(|(s, _)| s == "raycast").map_or(first.ms("raycast"), |(_, s)| s.median) * 1e6 / frame.samples().max(1) as f64,
            "validation_messages": validation.len(),
            "out": args.out.display().to_string(),
            "saved_volume": saved_volume,
            // A streamed volume: the passes, the first and the complete image's GPU time.
            "stream": frame.stream,
        });
        say!("{report}");
    } else {
        say!("{} {}x{}x{} {} -> {} ({}x{}) on {}", name, dims[0], dims[1], dims[2], voxel_type, args.out.display(), frame.width, frame.height, ctx.info().name);
        if warm.is_empty() {
            for (scope, ns) in &first.scopes {
                say!("  {scope:<10} {:9.3} ms", ns / 1e6);
            }
        } else {
            say!("  {:<10} {:>9} {:>9} {:>9} {:>9}   ms, {} warm renders after the first", "stage", "first", "min", "median", "mean", args.repeat - 1);
            for (scope, s) in &warm {
                let cold = first.ms(scope);
                say!("  {scope:<10} {cold:9.3} {:9.3} {:9.3} {:9.3}", s.min, s.median, s.mean);
            }
        }
        say!("  rays hit {} of {}, {} samples, {} NaN pixels", frame.hit_pixels(), frame.colour.len(), frame.samples(), nan_pixels);
        if let Some(s) = &frame.stream {
            let state = if s.missing == 0 { "complete".to_string() } else { format!("{} bricks still missing: the atlas holds too few", s.missing) };
            say!(
                "  streamed: {} passes, first image {:.1} ms, last {:.1} ms ({state}); {} bricks uploaded, {} resident of {} slots in {} buffers, at most {} a pass",
                s.passes, s.first_ms, s.total_ms, s.uploaded, s.resident, s.atlas_slots, s.atlas_pages, s.upload_bricks
            );
        }
        if let Some(saved) = &saved_volume {
            let spacing = saved["spacing"].as_array().map(|s| s.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(",")).unwrap_or_default();
            say!("  volume written to {}: --dims {}x{}x{} --dtype {} --spacing {spacing}", saved["path"].as_str().unwrap_or(""), dims[0], dims[1], dims[2], saved["dtype"].as_str().unwrap_or(""));
        }
    }
    if nan_pixels > 0 {
        bail!("{nan_pixels} pixels are NaN or infinite");
    }
    Ok(())
}

fn run(args: &RunArgs) -> anyhow::Result<()> {
    let scene = scene_of(&args.scene, &args.settings)?;
    if args.tiles && scene.settings.upscales() {
        bail!("--tiles draws the tiles of the image the loop makes, which --image-sample-distance makes smaller than the one shown: use one or the other");
    }
    // The output folder first: a place that cannot be written is refused before any GPU work.
    let style = if args.json { ProgressStyle::Off } else { ProgressStyle::for_stderr() };
    let mut report = Report::new(&args.out, Progress::new(style, "frameless run", scene.iterations as u64))?;
    let Setup { ctx, volume, tf, scene } = setup(scene)?;
    let (width, height) = (scene.settings.image.width, scene.settings.image.height);
    let name = volume.name.clone();
    let mut renderer = FramelessRenderer::new(&ctx, volume, &tf, scene.settings.clone())?;
    let mut stages = scene.settings.stages();
    if renderer.streamed() {
        // The bricks the last iteration missed come in first.
        stages.insert(0, "stream");
    }
    let iterations = scene.iterations;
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
    let pixels = made.pixels();
    let mut budget = (made.sampler.budget_ms > 0.0).then(|| frameless::frameless::budget::SampleBudget::new(made.sampler.budget_ms, made.samples_per_iteration(), 1, pixels.saturating_mul(16)));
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
            if let Some(budget) = budget.as_mut() {
                renderer.set_samples(budget.next(ms));
            }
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
            if last || (scene.every > 0 && (i + 1) % scene.every == 0) {
                let path = args.out.join(format!("frame_{:06}.png", i + 1));
                if let Err(e) = write_frame(&renderer, &path, args.tiles) {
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

fn soak(args: &SoakArgs) -> anyhow::Result<()> {
    let defaults: Scene = toml::from_str(frameless::app::soak::DEFAULTS).map_err(|e| anyhow::anyhow!("the soak's defaults: {e}"))?;
    if args.settings.run.every.is_some() {
        bail!("--every writes frames of run; soak writes none");
    }
    let Setup { ctx, volume, tf, scene } = setup(scene_over(&defaults, &args.scene, &args.settings)?)?;
    let name = volume.name.clone();
    let mut renderer = FramelessRenderer::new(&ctx, volume, &tf, scene.settings.clone())?;
    let style = if args.json { ProgressStyle::Off } else { ProgressStyle::for_stderr() };
    let mut progress = Progress::new(style, "frameless soak", scene.iterations as u64);
    let report = frameless::app::soak::soak(&ctx, &mut renderer, &scene.camera, &scene.motion, scene.iterations as u64, &mut progress)?;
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

fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    use frameless::app::bench::EvaluationOptions;
    let suite = args.suite;
    let size = match &args.size {
        Some(text) => {
            let parsed = text.split_once('x').and_then(|(w, h)| Some((w.trim().parse::<u32>().ok()?, h.trim().parse::<u32>().ok()?)));
            match parsed {
                Some((w, h)) if w > 0 && h > 0 => Some((w, h)),
                _ => bail!("--size '{text}': expected WxH, for example 512x384"),
            }
        }
        None => None,
    };
    if args.iterations == Some(0) {
        bail!("--iterations must be at least 1");
    }
    let volumes = if args.volumes.is_empty() { suite.default_volumes() } else { args.volumes.clone() };
    let ctx = open_context()?;
    // A bar on a terminal; a line a percent when stderr goes to a log.
    let options = EvaluationOptions { suite, volumes, out: args.out.clone(), size, iterations: args.iterations, only: args.only.clone(), progress: ProgressStyle::for_stderr(), resume: args.resume };
    let written = frameless::app::bench::run(&ctx, &options)?;
    say!("wrote {} and {} other files to {}", written.report.display(), written.files.len() - 1, args.out.display());
    let messages = ctx.validation_messages();
    if !messages.is_empty() {
        bail!("the validation layer reported {} message(s)", messages.len());
    }
    Ok(())
}

fn view(args: &ViewArgs) -> anyhow::Result<()> {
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
    })?;
    Ok(())
}

/// Writes the renderer's image to `path` (with the tiles drawn over it when asked).
fn write_frame(renderer: &FramelessRenderer, path: &std::path::Path, tiles: bool) -> anyhow::Result<()> {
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
fn draw_tiles(rgb: &mut [u8], width: u32, tree: &frameless::frameless::tree::Tree) {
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

/// Help and version as clap writes them; a usage error as one line (the problem and the
/// values it would take), like every other error of this program.
fn exit_with(error: clap::Error) -> ! {
    use clap::error::ErrorKind;
    if matches!(error.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand) {
        error.exit();
    }
    let text = error.render().to_string();
    let line: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with("For more information")).collect();
    eprintln!("{} (--help lists the options)", line.join(" "));
    std::process::exit(2);
}

fn main() -> ExitCode {
    let matches = with_defaults(Cli::command()).try_get_matches().unwrap_or_else(|error| exit_with(error));
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|error| exit_with(error));
    let result = match &cli.command {
        Command::Info { json } => info(*json),
        Command::Render(args) => render(args),
        Command::Run(args) => run(args),
        Command::Soak(args) => soak(args),
        Command::View(args) => view(args),
        Command::Bench(args) => bench(args),
        Command::Compare(args) => compare(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of our output went away (`frameless info | head`): not an error of ours.
        Err(error) if error.chain().any(|e| e.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)) => ExitCode::SUCCESS,
        Err(error) => {
            let chain: Vec<String> = error.chain().map(|e| e.to_string()).collect();
            eprintln!("error: {}", chain.join(": "));
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    /// clap's own consistency checks over every subcommand: no two flags of one command share
    /// a name (a command-specific flag and a scene setting of the same name once did).
    #[test]
    fn the_command_line_is_consistent() {
        super::with_defaults(<super::Cli as clap::CommandFactory>::command()).debug_assert();
    }
}
