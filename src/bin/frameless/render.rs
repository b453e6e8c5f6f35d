//! `frameless render`: one framed image, its stages' GPU times.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

use frameless::data::settings::{CameraSection, ImageSection, RaycastSection, VolumeSection};
use frameless::framed::render::FramedRenderer;
use frameless::measure::stats::Summary;
use frameless::scene::Scene;

use crate::common::*;

/// The sections `render` reads: one image needs no sampler, filter or run.
#[derive(Args)]
pub(crate) struct FramedScene {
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
pub(crate) struct RenderArgs {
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
    /// With --distributed: each rank's means over the renders after the first.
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
    /// Render past one device, one process a part under MPI: `mpirun -np N frameless render
    /// --distributed sort-last ...` (N a power of two) splits the volume's voxels among the
    /// ranks by a k-d tree, each rank generates or reads only its part (and a halo of one voxel,
    /// two with shading) and casts its rays through it on its own Vulkan device, binary swap
    /// composites the parts' images, and rank 0 writes the PNG and the report (each rank's GPU
    /// time, compositing time, bytes sent). Post-classified, fixed steps. Needs a frameless
    /// built with the feature `mpi`.
    #[arg(long, value_enum, value_name = "MODE")]
    distributed: Option<Distributed>,
    /// With --distributed over two ranks or more: also measure the link between ranks 0 and 1
    /// by ping-pong (latency of 8 bytes, bandwidth of an image's worth), `link` in the report.
    #[arg(long, requires = "distributed")]
    measure_link: bool,
}

/// How `render --distributed` divides the work.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum Distributed {
    /// Each rank a part of the volume; the images composited in visibility order.
    SortLast,
}

pub(crate) fn render(args: &RenderArgs) -> anyhow::Result<()> {
    let f = &args.settings;
    if f.camera.motion.is_some() {
        bail!("--motion moves the camera of run and view; render draws one image");
    }
    let flags = Scene { volume: f.volume.clone(), image: f.image.clone(), camera: f.camera.clone(), raycast: f.raycast.clone(), ..Scene::default() };
    let scene = scene_of(&args.scene, &flags)?;
    if args.distributed.is_some() {
        return render_sort_last(args, scene);
    }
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
    let warm: Vec<(String, Summary)> = warm.into_iter().map(|(scope, v)| (scope, Summary::of(&v))).collect();
    if args.json {
        // The first (cold) render's times, and with --repeat the warm ones' summaries.
        let mut stage_ms = serde_json::Map::new();
        for (scope, ns) in &first.scopes {
            let entry = stage_ms.entry(scope.clone()).or_insert(serde_json::json!(0.0));
            *entry = serde_json::json!(entry.as_f64().unwrap_or(0.0) + ns / 1e6);
        }
        let stage_ms_repeat: serde_json::Map<String, serde_json::Value> = warm.iter().map(|(scope, s)| (scope.clone(), serde_json::to_value(s).unwrap_or_default())).collect();
        let mut report = summary(&ctx, &name, (frame.width, frame.height), stage_ms);
        extend(&mut report, serde_json::json!({
            "dims": dims,
            "voxel_type": voxel_type,
            "stage_ms_repeat": stage_ms_repeat,
            "repeat": args.repeat,
            "nan_pixels": nan_pixels,
            "hit_pixels": frame.hit_pixels(),
            "samples": frame.samples(),
            // The ray caster's cost per step (warm median with --repeat), to hold the sampler's against.
            "rays": frame.ray_info.len(),
            "image_sample_distance": distance,
            // The pre-integrated table's build (`preintegrate`, once when the renderer is made).
            "preintegrate_ms": renderer.preintegrate_ms(),
            "raycast_ns_per_step": warm.iter().find(|(s, _)| s == "raycast").map_or(first.ms("raycast"), |(_, s)| s.median) * 1e6 / frame.samples().max(1) as f64,
            "out": args.out.display().to_string(),
            "saved_volume": saved_volume,
            // A streamed volume: the passes, the first and the complete image's GPU time.
            "stream": frame.stream,
        }));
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
        if let Some(ms) = renderer.preintegrate_ms() {
            say!("  {:<10} {ms:9.3} ms (the pre-integrated table, built once)", "preintegrate");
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

#[cfg(not(feature = "mpi"))]
fn render_sort_last(_args: &RenderArgs, _scene: frameless::scene::ResolvedScene) -> anyhow::Result<()> {
    bail!("--distributed needs a frameless built with MPI: `cargo build --release --features mpi` (`FRAMELESS_MPI=1 scripts/setup` installs OpenMPI and libclang), then `mpirun -np N frameless render --distributed sort-last ...`")
}

/// `render --distributed sort-last`: this process one rank of the MPI run.
#[cfg(feature = "mpi")]
fn render_sort_last(args: &RenderArgs, scene: frameless::scene::ResolvedScene) -> anyhow::Result<()> {
    use frameless::distributed::mpi::{measure_link, render_sort_last};
    use frameless::distributed::sort_last::PartSource;

    if args.image_sample_distance.is_some_and(|d| d != 1.0) || args.save_volume.is_some() {
        bail!("--distributed renders the image at full size from the parts: --image-sample-distance and --save-volume are not taken with it");
    }
    let Some(universe) = mpi::initialize() else { bail!("MPI could not be initialised (is this process started by mpirun, and MPI not initialised twice?)") };
    let world = universe.world();
    let tf = frameless::data::transfer::TransferFunction::from_spec(&scene.tf)?;
    let ctx = open_context()?;
    let source = PartSource::open(&scene.volume, scene.orientation)?;
    let settings = scene.settings.render();
    let rendered = render_sort_last(&world, &ctx, &source, &tf, &settings, &scene.camera, args.repeat)?;
    let (width, height) = settings.size();
    let link = if args.measure_link { measure_link(&world, width as usize * height as usize * 16) } else { None };
    let Some(image) = rendered else { return Ok(()) };
    let frame = frameless::framed::render::Frame { width, height, colour: image.colour, ray_info: Vec::new(), times: Default::default(), stream: None, brick_steps: None };
    frame.write_png(&args.out)?;
    let nan_pixels = frame.nan_pixels();
    let dims = source.dims();
    let whole_voxels: u64 = dims.iter().map(|&d| d as u64).product();
    let ranks = image.ranks.len() as u64;
    // The largest part's voxels against an equal share of the whole.
    let largest_share = image.ranks.iter().map(|r| r.voxels).max().unwrap_or(0) as f64 / (whole_voxels as f64 / ranks as f64);
    let slowest = image.ranks.iter().map(|r| r.raycast_ms).fold(0.0, f64::max);
    if args.json {
        let report = serde_json::json!({
            "device": ctx.info().name,
            "volume": source.name(),
            "dims": dims,
            "width": width,
            "height": height,
            "distributed": "sort-last",
            "repeat": args.repeat,
            "ranks": image.ranks,
            "largest_part_share": largest_share,
            "slowest_raycast_ms": slowest,
            "link": link,
            "validation_messages": ctx.validation_messages().len(),
            "nan_pixels": nan_pixels,
            "out": args.out.display().to_string(),
        });
        say!("{report}");
    } else {
        say!("sort-last over {ranks} ranks: {} {}x{}x{} -> {} ({width}x{height}) on {}", source.name(), dims[0], dims[1], dims[2], args.out.display(), ctx.info().name);
        say!("  {:>4} {:>24} {:>12} {:>10} {:>12} {:>9} {:>10} {:>12}", "rank", "part", "voxels", "raycast", "composite", "gather", "image", "bytes sent");
        for r in &image.ranks {
            let part = format!("{:?}..{:?}", r.min, r.max);
            say!("  {:>4} {part:>24} {:>12} {:>7.2} ms {:>9.2} ms {:>6.2} ms {:>7.2} ms {:>12}", r.rank, r.voxels, r.raycast_ms, r.composite_ms, r.gather_ms, r.image_ms, r.bytes_sent);
        }
        say!("  the image on rank 0 {:.2} ms after the ranks started (host clock)", image.ranks[0].image_ms);
        say!("  largest part {largest_share:.3} of an equal share (with its halo), {nan_pixels} NaN pixels");
        if let Some(link) = link {
            say!("  link between ranks 0 and 1: {:.1} µs one way (8 bytes), {:.2} GB/s ({} bytes)", link.latency_us, link.gb_per_s, link.bytes);
        }
    }
    if nan_pixels > 0 {
        bail!("{nan_pixels} pixels are NaN or infinite");
    }
    Ok(())
}
