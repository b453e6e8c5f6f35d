//! The `frameless` command line: `info` and `render`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context as _};
use clap::{Args, Parser, Subcommand};
use glam::DVec3;

use frameless::camera::Camera;
use frameless::gpu::{Context, ContextOptions};
use frameless::raycast::{RaycastSettings, RaycastVariant};
use frameless::render::FramedRenderer;
use frameless::transfer::{TransferFunction, PRESETS};
use frameless::frameless::{FramelessRenderer, FramelessSettings, STAGES};
use frameless::sample::Distribution;
use frameless::scene::Motion;
use frameless::stats::Summary;
use frameless::tree::ScoreMode;
use frameless::volume::{DataType, Endian, RawLayout, VolumeSpec};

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
}

#[derive(Args)]
struct RenderArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Output PNG.
    #[arg(long, default_value = "frameless.png")]
    out: PathBuf,
    /// Print one JSON object on stdout instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct RunArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Iterations to run.
    #[arg(long, default_value_t = 100)]
    iterations: u32,
    /// Camera path: static, rotate:DEG, shift:DX,DY, sudden_shift:DX,DY@ITER,
    /// gradual_shift:DX,DY@START+DURATION, zoom:FACTOR (per iteration; shifts in world units).
    #[arg(long, default_value = "static", allow_hyphen_values = true)]
    motion: String,
    /// Samples per iteration as a fraction of the pixels.
    #[arg(long, default_value_t = 0.75)]
    ratio: f64,
    /// Sampling distribution: random, tiles or coherent.
    #[arg(long, default_value = "coherent")]
    distribution: String,
    /// Leaves of the 2-d tree.
    #[arg(long, default_value_t = 1024)]
    leaves: u32,
    /// Deep-buffer depth (samples kept per pixel), 1 ..= 8.
    #[arg(long, default_value_t = 1)]
    depth: u32,
    /// Tile score: variance, weighted, or weighted_hit (weighted, miss tiles unweighted).
    #[arg(long, default_value = "weighted_hit")]
    score: String,
    /// Reconstruction filter (raw for now).
    #[arg(long, default_value = "raw")]
    filter: String,
    /// Write a PNG every this many iterations (0: only the last).
    #[arg(long, default_value_t = 0)]
    every: u32,
    /// Seed of the sampling hash.
    #[arg(long, default_value_t = 0)]
    seed: u32,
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
struct CommonArgs {
    /// The volume: bucky, jet or chameleon (optionally NAME@N: longest side N voxels), or a file
    /// (.nii, .nii.gz, .nrrd, .nhdr, or .raw with --dims/--dtype or an Open SciVis name).
    #[arg(long, default_value = "bucky")]
    volume: String,
    /// Size of a headerless raw file, WxHxD.
    #[arg(long)]
    dims: Option<String>,
    /// Voxel type of a headerless raw file: u8, u16, i16 or f32.
    #[arg(long)]
    dtype: Option<String>,
    /// Byte order of a headerless raw file.
    #[arg(long, default_value = "little")]
    endian: String,
    /// Voxel spacing of a headerless raw file, X,Y,Z.
    #[arg(long)]
    spacing: Option<String>,
    /// Transfer function: a preset or a ParaView colour-map .json.
    #[arg(long, default_value = "bone", help = format!("Transfer function: a preset ({}) or a ParaView colour-map .json", PRESETS.join(", ")))]
    tf: String,
    #[arg(long, default_value_t = 512)]
    width: u32,
    #[arg(long, default_value_t = 512)]
    height: u32,
    /// Orbit camera: degrees about the vertical axis.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    azimuth: f64,
    /// Orbit camera: degrees above the horizontal plane.
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    elevation: f64,
    /// Orbit camera: distance from the volume's centre, in units of its longest side.
    #[arg(long, default_value_t = 2.2)]
    distance: f64,
    /// Explicit camera position X,Y,Z (overrides the orbit; needs --target).
    #[arg(long, allow_hyphen_values = true)]
    eye: Option<String>,
    /// Point the explicit camera looks at, X,Y,Z.
    #[arg(long, allow_hyphen_values = true)]
    target: Option<String>,
    /// Up direction of the explicit camera, X,Y,Z.
    #[arg(long, default_value = "0,1,0", allow_hyphen_values = true)]
    up: String,
    /// Vertical field of view in degrees.
    #[arg(long, default_value_t = 40.0)]
    fov: f64,
    /// Distance between samples along a ray, in voxels.
    #[arg(long, default_value_t = 1.0)]
    step: f64,
    /// Early ray termination once the accumulated opacity reaches this.
    #[arg(long, default_value_t = 0.99)]
    ert: f64,
    /// Sub-pixel jitter amplitude in pixels (0 .. 0.5).
    #[arg(long, default_value_t = 0.0)]
    jitter: f64,
    /// Gradient shading (compiled in only when asked for).
    #[arg(long)]
    shading: bool,
    /// Turn off empty-space skipping (for measuring what it saves).
    #[arg(long)]
    no_skipping: bool,
    /// Interpolate with the texture unit's trilinear filter instead of eight exact fetches.
    #[arg(long)]
    hardware_filter: bool,
}

fn parse_vec3(text: &str, what: &str) -> anyhow::Result<DVec3> {
    let parts: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--{what} '{text}': expected X,Y,Z"))?;
    match parts.as_slice() {
        [x, y, z] => Ok(DVec3::new(*x, *y, *z)),
        _ => bail!("--{what} '{text}': expected three numbers X,Y,Z"),
    }
}

fn open_context() -> anyhow::Result<Context> {
    Ok(Context::new(&ContextOptions::from_env())?)
}

fn info(json: bool) -> anyhow::Result<()> {
    let ctx = open_context()?;
    let info = ctx.info();
    if json {
        println!("{}", serde_json::to_string_pretty(info)?);
        return Ok(());
    }
    println!("devices:");
    for (i, (name, kind)) in ctx.devices().iter().enumerate() {
        println!("  [{i}] {name} ({kind:?}){}", if i == info.index { "  <- chosen" } else { "" });
    }
    println!("device:            {} ({:?}, vendor {:#06x}, device {:#06x})", info.name, info.kind, info.vendor_id, info.device_id);
    println!("driver:            {} {}", info.driver_name, info.driver_info);
    println!("Vulkan API:        {}", info.api_version);
    println!("subgroup size:     {} (min {}, max {}), in compute: {}", info.subgroup_size, info.min_subgroup_size, info.max_subgroup_size, info.subgroup_in_compute);
    println!("subgroup ops:      {}", info.subgroup_operations.join(", "));
    println!("timestamps:        period {} ns, {} valid bits", info.timestamp_period_ns, info.timestamp_valid_bits);
    println!("max 3-D image:     {}", info.max_image_dimension_3d);
    println!("max storage range: {} bytes", info.max_storage_buffer_range);
    println!("device-local heap: {:.0} MiB", info.device_local_heap_bytes as f64 / 1048576.0);
    println!("push constants:    {} bytes", info.max_push_constants_size);
    println!("workgroup:         {} invocations, size {:?}, {} bytes shared", info.max_compute_workgroup_invocations, info.max_compute_workgroup_size, info.max_compute_shared_memory);
    println!("validation:        {}", if info.validation { "on" } else { "off (FRAMELESS_VALIDATION=1 turns it on)" });
    Ok(())
}

/// What both `render` and `run` set up from the common arguments.
struct Setup {
    ctx: Context,
    volume: frameless::volume::Volume,
    tf: TransferFunction,
    camera: Camera,
    settings: RaycastSettings,
    variant: RaycastVariant,
}

fn setup(args: &CommonArgs) -> anyhow::Result<Setup> {
    let raw = match (&args.dims, &args.dtype) {
        (Some(dims), Some(dtype)) => Some(RawLayout {
            dims: RawLayout::parse_dims(dims)?,
            dtype: DataType::parse(dtype)?,
            endian: Endian::parse(&args.endian)?,
            spacing: match &args.spacing {
                Some(s) => parse_vec3(s, "spacing")?.to_array(),
                None => [1.0; 3],
            },
        }),
        (None, None) => None,
        _ => bail!("a raw file needs both --dims WxHxD and --dtype u8|u16|i16|f32"),
    };
    let tf = TransferFunction::from_spec(&args.tf)?;
    let camera = match (&args.eye, &args.target) {
        (Some(eye), Some(target)) => Camera {
            eye: parse_vec3(eye, "eye")?,
            target: parse_vec3(target, "target")?,
            up: parse_vec3(&args.up, "up")?,
            fov_y_degrees: args.fov,
        },
        (None, None) => Camera::orbit(args.azimuth, args.elevation, args.distance, args.fov),
        _ => bail!("--eye and --target go together"),
    };
    camera.validate().map_err(|e| anyhow::anyhow!("camera: {e}"))?;
    let settings = RaycastSettings {
        width: args.width,
        height: args.height,
        step_voxels: args.step,
        ert_threshold: args.ert,
        jitter: args.jitter,
        ..RaycastSettings::default()
    };
    let variant = RaycastVariant { shading: args.shading, empty_space_skipping: !args.no_skipping, hardware_filter: args.hardware_filter };

    let spec = VolumeSpec::parse(&args.volume, raw)?;
    let ctx = open_context()?;
    spec.check_fits_before_load(ctx.info().max_image_dimension_3d, ctx.info().device_local_heap_bytes)?;
    let volume = spec.load()?;
    for warning in &volume.warnings {
        eprintln!("warning: {warning}");
    }
    Ok(Setup { ctx, volume, tf, camera, settings, variant })
}

fn render(args: &RenderArgs) -> anyhow::Result<()> {
    let Setup { ctx, volume, tf, camera, settings, variant } = setup(&args.common)?;
    let (dims, voxel_type) = (volume.dims, volume.data.type_name());
    let name = volume.name.clone();
    let mut renderer = FramedRenderer::new(&ctx, volume, &tf, settings, variant)?;
    let frame = renderer.render(&camera)?;
    frame.write_png(&args.out)?;
    let nan_pixels = frame.nan_pixels();
    let validation = ctx.validation_messages();
    if args.json {
        let mut stage_ms = serde_json::Map::new();
        for (scope, ns) in &frame.times.scopes {
            let entry = stage_ms.entry(scope.clone()).or_insert(serde_json::json!(0.0));
            *entry = serde_json::json!(entry.as_f64().unwrap_or(0.0) + ns / 1e6);
        }
        let report = serde_json::json!({
            "device": ctx.info().name,
            "volume": name,
            "dims": dims,
            "voxel_type": voxel_type,
            "width": frame.width,
            "height": frame.height,
            "stage_ms": stage_ms,
            "nan_pixels": nan_pixels,
            "hit_pixels": frame.hit_pixels(),
            "samples": frame.samples(),
            "validation_messages": validation.len(),
            "out": args.out.display().to_string(),
        });
        println!("{report}");
    } else {
        println!("{} {}x{}x{} {} -> {} ({}x{}) on {}", name, dims[0], dims[1], dims[2], voxel_type, args.out.display(), frame.width, frame.height, ctx.info().name);
        for (scope, ns) in &frame.times.scopes {
            println!("  {scope:<10} {:9.3} ms", ns / 1e6);
        }
        println!("  rays hit {} of {}, {} samples, {} NaN pixels", frame.hit_pixels(), frame.colour.len(), frame.samples(), nan_pixels);
    }
    if nan_pixels > 0 {
        bail!("{nan_pixels} pixels are NaN or infinite");
    }
    Ok(())
}

fn run(args: &RunArgs) -> anyhow::Result<()> {
    let motion = Motion::parse(&args.motion).map_err(anyhow::Error::msg)?;
    let distribution = Distribution::parse(&args.distribution).map_err(anyhow::Error::msg)?;
    let score = match args.score.as_str() {
        "variance" => ScoreMode::Variance,
        "weighted" => ScoreMode::Weighted,
        "weighted_hit" => ScoreMode::WeightedHitCheck,
        other => bail!("unknown score '{other}': use variance, weighted or weighted_hit"),
    };
    if args.filter != "raw" {
        bail!("unknown filter '{}': only raw is built so far", args.filter);
    }
    if args.iterations == 0 {
        bail!("--iterations must be at least 1");
    }
    let Setup { ctx, volume, tf, camera, settings, variant } = setup(&args.common)?;
    let frameless_settings = FramelessSettings { raycast: settings, variant, ratio: args.ratio, distribution, leaves: args.leaves, depth: args.depth, score, seed: args.seed, ..FramelessSettings::default() };
    let (width, height) = (frameless_settings.raycast.width, frameless_settings.raycast.height);
    let name = volume.name.clone();
    let mut renderer = FramelessRenderer::new(&ctx, volume, &tf, frameless_settings)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut csv = format!("iteration,{}\n", STAGES.map(|s| format!("{s}_ms")).join(","));
    let mut per_stage: Vec<Vec<f64>> = vec![Vec::new(); STAGES.len()];
    let progress = std::io::IsTerminal::is_terminal(&std::io::stderr()) && !args.json;
    let mut frames = Vec::new();
    for i in 0..args.iterations {
        let times = renderer.iterate(&motion.camera(&camera, i))?;
        let row: Vec<f64> = STAGES.iter().map(|s| times.ms(s)).collect();
        csv += &format!("{i},{}\n", row.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(","));
        // The first iteration is a warm-up (first touch of every buffer); the summary leaves it out.
        if i > 0 {
            for (stage, v) in row.iter().enumerate() {
                per_stage[stage].push(*v);
            }
        }
        let last = i + 1 == args.iterations;
        if last || (args.every > 0 && (i + 1) % args.every == 0) {
            let path = args.out.join(format!("frame_{:06}.png", i + 1));
            let image = renderer.image()?;
            if image.iter().any(|p| p.iter().any(|c| !c.is_finite())) {
                bail!("iteration {}: the image has NaN or infinite pixels", i + 1);
            }
            let mut rgb: Vec<u8> = image.iter().flat_map(|p| [p[0], p[1], p[2]].map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)).collect();
            if args.tiles && renderer.settings().uses_tree() {
                draw_tiles(&mut rgb, width, &renderer.tree()?);
            }
            frameless::render::write_png(&path, width, height, &rgb)?;
            frames.push(path.display().to_string());
        }
        if progress {
            let done = (i + 1) as usize * 40 / args.iterations as usize;
            eprint!("\riterating [{}{}] {}/{}", "#".repeat(done), " ".repeat(40 - done), i + 1, args.iterations);
        }
    }
    if progress {
        eprintln!();
    }
    let csv_path = args.out.join("stages.csv");
    std::fs::write(&csv_path, csv).with_context(|| format!("cannot write {}", csv_path.display()))?;
    let mut stages = serde_json::Map::new();
    for (stage, values) in STAGES.iter().zip(&per_stage) {
        stages.insert(stage.to_string(), serde_json::to_value(Summary::of(values))?);
    }
    let iteration_ms: Vec<f64> = (0..per_stage[0].len()).map(|i| per_stage.iter().map(|v| v[i]).sum()).collect();
    let summary = serde_json::json!({
        "device": ctx.info().name,
        "volume": name,
        "width": width,
        "height": height,
        "iterations": args.iterations,
        "warmup_iterations": 1,
        "samples_per_iteration": renderer.settings().samples_per_iteration(),
        "distribution": distribution.name(),
        "leaves": args.leaves,
        "depth": args.depth,
        "motion": args.motion,
        "stage_ms": stages,
        "iteration_ms": Summary::of(&iteration_ms),
        "frames": frames,
        "validation_messages": ctx.validation_messages().len(),
    });
    std::fs::write(args.out.join("summary.json"), serde_json::to_string_pretty(&summary)?)?;
    if args.json {
        println!("{summary}");
    } else {
        println!("{} {}x{}, {} iterations of {} samples ({}), on {}", name, width, height, args.iterations, renderer.settings().samples_per_iteration(), distribution.name(), ctx.info().name);
        println!("  {:<12} {:>9} {:>9} {:>9}", "stage", "mean ms", "sigma", "min");
        for (stage, values) in STAGES.iter().zip(&per_stage) {
            let s = Summary::of(values);
            println!("  {stage:<12} {:9.3} {:9.3} {:9.3}", s.mean, s.sigma, s.min);
        }
        println!("  wrote {} frame(s), {} and summary.json to {}", frames.len(), csv_path.display(), args.out.display());
    }
    Ok(())
}

/// Outlines every leaf's tile in green (hit), red (miss) or grey (undefined).
fn draw_tiles(rgb: &mut [u8], width: u32, tree: &frameless::tree::Tree) {
    for (position, &slot) in tree.leaves.iter().enumerate() {
        let b = tree.nodes[slot as usize].bounds;
        let colour = match tree.leaf_state[position] {
            frameless::tree::LEAF_HIT => [40, 200, 60],
            frameless::tree::LEAF_MISS => [200, 50, 40],
            _ => [120, 120, 120],
        };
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Info { json } => info(*json),
        Command::Render(args) => render(args),
        Command::Run(args) => run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            let chain: Vec<String> = error.chain().map(|e| e.to_string()).collect();
            eprintln!("error: {}", chain.join(": "));
            ExitCode::FAILURE
        }
    }
}
