//! The `frameless` command line: `info` and `render`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context as _};
use clap::{Args, Parser, Subcommand};

use frameless::gpu::{Context, ContextOptions};
use frameless::render::FramedRenderer;
use frameless::transfer::{TransferFunction, PRESETS};
use frameless::frameless::FramelessRenderer;
use frameless::scene::{ResolvedScene, Scene};
use frameless::stats::Summary;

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
    /// Open a window and explore the volume interactively, rendered frameless (H in the
    /// window lists the keys). Needs X11 or Wayland.
    View(ViewArgs),
    /// Run the evaluation (thesis chapter 5): phase, distribution, SIMD-utilisation, effect and
    /// filter timings and image quality over time; writes report.md, SVG plots, CSV, JSON and
    /// a Chrome trace (open trace.json in Perfetto or chrome://tracing).
    Bench(BenchArgs),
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
    #[command(flatten)]
    sampler: SamplerArgs,
    /// Iterations to run [default: 100].
    #[arg(long)]
    iterations: Option<u32>,
    /// Camera path: static, rotate:DEG[@X,Y,Z], shift:DX,DY, sudden_shift:DX,DY@ITER,
    /// gradual_shift:DX,DY@START+DURATION, zoom:FACTOR (per iteration; shifts in world units)
    /// [default: static].
    #[arg(long, allow_hyphen_values = true)]
    motion: Option<String>,
    /// Write a PNG every this many iterations (0: only the last) [default: 0].
    #[arg(long)]
    every: Option<u32>,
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
struct BenchArgs {
    /// quick (small images, minutes on 2 CPU cores) or thesis (1024x768, 589,824 samples,
    /// 1000 iterations per configuration).
    #[arg(long, default_value = "quick")]
    suite: String,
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
    /// Only these experiments, comma-separated: phases, ratios, distributions, workgroups,
    /// effects, filters, quality, adaptation, equal_budget, pareto [default: all].
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Output folder.
    #[arg(long, default_value = "frameless-bench")]
    out: PathBuf,
}

#[derive(Args)]
struct ViewArgs {
    #[command(flatten)]
    common: CommonArgs,
    #[command(flatten)]
    sampler: SamplerArgs,
    /// Sampling time per displayed frame, ms (at least one iteration a frame).
    #[arg(long, default_value_t = 16.0)]
    budget_ms: f64,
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
    /// rank), ages (heat map of sample age).
    #[arg(long, value_delimiter = ',')]
    overlay: Vec<String>,
}

/// The adaptive sampler's settings, shared by `run` and `view`.
#[derive(Args)]
struct SamplerArgs {
    /// Samples per iteration as a fraction of the pixels [default: 0.75].
    #[arg(long)]
    ratio: Option<f64>,
    /// Sampling distribution: random, tiles or coherent [default: coherent].
    #[arg(long)]
    distribution: Option<String>,
    /// Leaves of the 2-d tree [default: 1024].
    #[arg(long)]
    leaves: Option<u32>,
    /// Deep-buffer depth (samples kept per pixel), 1 ..= 8 [default: 1].
    #[arg(long)]
    depth: Option<u32>,
    /// Tile score: variance, weighted, or weighted_hit (weighted, miss tiles unweighted)
    /// [default: weighted_hit].
    #[arg(long)]
    score: Option<String>,
    /// How long leaf hit states hold: per_view (a camera change starts them again) or sticky
    /// (until the leaf is split or merged, as in the thesis) [default: per_view].
    #[arg(long)]
    hit_states: Option<String>,
    /// What makes a ray a hit for the leaf hit states: box (it meets the volume's bounding
    /// box, as in the thesis) or matter (it meets something the transfer function makes
    /// visible, so empty space inside the box counts as a miss) [default: box].
    #[arg(long)]
    hit_test: Option<String>,
    /// Weight of the temporal term of the tile score: the leaf's mean squared temporal
    /// gradient (luminance change per iteration) added to its variance, so that tiles whose
    /// content changes keep samples (beyond the thesis); 0 is off [default: 0].
    #[arg(long)]
    temporal: Option<f32>,
    /// Reconstruction filter: raw, gauss, adaptive_gauss, dayal or age, optionally followed by
    /// the hit filter as NAME+hit [default: raw].
    #[arg(long)]
    filter: Option<String>,
    /// Radius of the static Gaussian, 0 ..= 3 (7x7) [default: 3].
    #[arg(long)]
    gauss_radius: Option<u32>,
    /// Sigma of the static Gaussian, pixels [default: 1.5].
    #[arg(long)]
    gauss_sigma: Option<f32>,
    /// Age filter: newer neighbours (of 8) that make a pixel a spot; 8 strict, ~5 lenient [default: 5].
    #[arg(long)]
    age_k: Option<u32>,
    /// Dayal's age weighting: exp, pow2_age, pow2_depth, newest_one or equal [default: exp].
    #[arg(long)]
    dayal_weighting: Option<String>,
    /// Dayal's "tube" shape: 2-d Gaussian on the newest layer, older samples only at the pixel.
    #[arg(long)]
    dayal_tube: bool,
    /// Sub-pixel jitter positions: random or regular (a 4x4 pattern) [default: random].
    #[arg(long)]
    jitter_pattern: Option<String>,
    /// Seed of the sampling hash [default: 0].
    #[arg(long)]
    seed: Option<u32>,
    /// Invocations per workgroup of the sampling kernel: 32, 48, 64, 128 or 256 [default: 64].
    #[arg(long)]
    workgroup: Option<u32>,
    /// Keep deep-buffer colours as f16 instead of f32 (half the memory and bandwidth).
    #[arg(long)]
    half_colour: bool,
    /// Lanes per subgroup of the sampling kernel, where the device lets kernels choose
    /// (`frameless info` shows the range) [default: the device's choice].
    #[arg(long)]
    subgroup_size: Option<u32>,
}

/// Settings shared by `render`, `run` and `view`. Each flag overrides the same key of the scene file.
#[derive(Args)]
struct CommonArgs {
    /// A scene file (TOML; see examples/scenes/). Flags given as well override its keys.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// The volume: bucky, jet or chameleon (optionally NAME@N: longest side N voxels), or a file
    /// (.nii, .nii.gz, .nrrd, .nhdr, or .raw with --dims/--dtype or an Open SciVis name)
    /// [default: bucky].
    #[arg(long)]
    volume: Option<String>,
    /// Size of a headerless raw file, WxHxD.
    #[arg(long)]
    dims: Option<String>,
    /// Voxel type of a headerless raw file: u8, u16, i16 or f32.
    #[arg(long)]
    dtype: Option<String>,
    /// Byte order of a headerless raw file: little or big [default: little].
    #[arg(long)]
    endian: Option<String>,
    /// Voxel spacing of a headerless raw file, X,Y,Z.
    #[arg(long)]
    spacing: Option<String>,
    #[arg(long, help = format!("Transfer function: a preset ({}) or a ParaView colour-map .json [default: bone]", PRESETS.join(", ")))]
    tf: Option<String>,
    /// Image width [default: 512].
    #[arg(long)]
    width: Option<u32>,
    /// Image height [default: 512].
    #[arg(long)]
    height: Option<u32>,
    /// Orbit camera: degrees about the vertical axis [default: 30].
    #[arg(long, allow_negative_numbers = true)]
    azimuth: Option<f64>,
    /// Orbit camera: degrees above the horizontal plane [default: 20].
    #[arg(long, allow_negative_numbers = true)]
    elevation: Option<f64>,
    /// Orbit camera: distance from the volume's centre, in units of its longest side [default: 2.2].
    #[arg(long)]
    distance: Option<f64>,
    /// Explicit camera position X,Y,Z (overrides the orbit; needs --target).
    #[arg(long, allow_hyphen_values = true)]
    eye: Option<String>,
    /// Point the explicit camera looks at, X,Y,Z.
    #[arg(long, allow_hyphen_values = true)]
    target: Option<String>,
    /// Up direction of the explicit camera, X,Y,Z [default: 0,1,0].
    #[arg(long, allow_hyphen_values = true)]
    up: Option<String>,
    /// Vertical field of view in degrees [default: 40].
    #[arg(long)]
    fov: Option<f64>,
    /// Distance between samples along a ray, in voxels [default: 1].
    #[arg(long)]
    step: Option<f64>,
    /// Early ray termination once the accumulated opacity reaches this [default: 0.99].
    #[arg(long)]
    ert: Option<f64>,
    /// Sub-pixel jitter amplitude in pixels, 0 ..= 0.5 [default: 0].
    #[arg(long)]
    jitter: Option<f64>,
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

fn parse_vec3(text: &str, what: &str) -> anyhow::Result<[f64; 3]> {
    let parts: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--{what} '{text}': expected X,Y,Z"))?;
    match parts.as_slice() {
        [x, y, z] => Ok([*x, *y, *z]),
        _ => bail!("--{what} '{text}': expected three numbers X,Y,Z"),
    }
}

/// The scene file (or the defaults) with the flags given on the command line on top.
fn scene_of(common: &CommonArgs, sampler: Option<&SamplerArgs>, run: Option<&RunArgs>) -> anyhow::Result<ResolvedScene> {
    let mut scene = match &common.scene {
        Some(path) => Scene::load(path).map_err(anyhow::Error::msg)?,
        None => Scene::default(),
    };
    let c = common;
    set(&mut scene.volume.spec, &c.volume);
    if c.dims.is_some() {
        scene.volume.dims = c.dims.clone();
    }
    if c.dtype.is_some() {
        scene.volume.dtype = c.dtype.clone();
    }
    set(&mut scene.volume.endian, &c.endian);
    if let Some(spacing) = &c.spacing {
        scene.volume.spacing = Some(parse_vec3(spacing, "spacing")?);
    }
    set(&mut scene.volume.tf, &c.tf);
    set(&mut scene.image.width, &c.width);
    set(&mut scene.image.height, &c.height);
    set(&mut scene.camera.azimuth, &c.azimuth);
    set(&mut scene.camera.elevation, &c.elevation);
    set(&mut scene.camera.distance, &c.distance);
    set(&mut scene.camera.fov, &c.fov);
    if let Some(eye) = &c.eye {
        scene.camera.eye = Some(parse_vec3(eye, "eye")?);
    }
    if let Some(target) = &c.target {
        scene.camera.target = Some(parse_vec3(target, "target")?);
    }
    if let Some(up) = &c.up {
        scene.camera.up = parse_vec3(up, "up")?;
    }
    set(&mut scene.raycast.step, &c.step);
    set(&mut scene.raycast.ert, &c.ert);
    set(&mut scene.sampler.jitter, &c.jitter);
    scene.raycast.shading |= c.shading;
    scene.raycast.empty_space_skipping &= !c.no_skipping;
    scene.raycast.hardware_filter |= c.hardware_filter;
    if let Some(r) = run {
        set(&mut scene.run.iterations, &r.iterations);
        set(&mut scene.run.every, &r.every);
        set(&mut scene.camera.motion, &r.motion);
    }
    if let Some(r) = sampler {
        set(&mut scene.sampler.ratio, &r.ratio);
        set(&mut scene.sampler.distribution, &r.distribution);
        set(&mut scene.sampler.leaves, &r.leaves);
        set(&mut scene.sampler.depth, &r.depth);
        set(&mut scene.sampler.score, &r.score);
        set(&mut scene.sampler.hit_states, &r.hit_states);
        set(&mut scene.sampler.hit_test, &r.hit_test);
        set(&mut scene.sampler.temporal, &r.temporal);
        set(&mut scene.sampler.jitter_pattern, &r.jitter_pattern);
        set(&mut scene.sampler.seed, &r.seed);
        set(&mut scene.sampler.workgroup, &r.workgroup);
        scene.sampler.half_colour |= r.half_colour;
        set(&mut scene.sampler.subgroup_size, &r.subgroup_size);
        set(&mut scene.filter.name, &r.filter);
        set(&mut scene.filter.gauss_radius, &r.gauss_radius);
        set(&mut scene.filter.gauss_sigma, &r.gauss_sigma);
        set(&mut scene.filter.age_k, &r.age_k);
        set(&mut scene.filter.dayal_weighting, &r.dayal_weighting);
        scene.filter.dayal_tube |= r.dayal_tube;
    }
    let origin = match &common.scene {
        Some(path) => format!("scene {}", path.display()),
        None => "settings".into(),
    };
    scene.resolve().map_err(|e| anyhow::anyhow!("{origin}: {e}"))
}

fn set<T: Clone>(key: &mut T, flag: &Option<T>) {
    if let Some(value) = flag {
        *key = value.clone();
    }
}

fn open_context() -> anyhow::Result<Context> {
    Ok(Context::new(&ContextOptions::from_env())?)
}

fn info(json: bool) -> anyhow::Result<()> {
    let ctx = open_context()?;
    let info = ctx.info();
    // What the device really launches, for the sampling kernel's default workgroup.
    let layout = frameless::subgroups::probe(&ctx, 64, None)?;
    if json {
        let mut value = serde_json::to_value(info)?;
        value["subgroup_size_delivered"] = serde_json::json!(layout.delivered());
        value["subgroup_layout_faithful"] = serde_json::json!(layout.is_faithful());
        println!("{}", serde_json::to_string_pretty(&value)?);
        return Ok(());
    }
    println!("devices:");
    for (i, (name, kind)) in ctx.devices().iter().enumerate() {
        println!("  [{i}] {name} ({kind:?}){}", if i == info.index { "  <- chosen" } else { "" });
    }
    println!("device:            {} ({:?}, vendor {:#06x}, device {:#06x})", info.name, info.kind, info.vendor_id, info.device_id);
    println!("driver:            {} {}", info.driver_name, info.driver_info);
    println!("Vulkan API:        {}", info.api_version);
    println!("subgroup size:     {} advertised (min {}, max {}), in compute: {}", info.subgroup_size, info.min_subgroup_size, info.max_subgroup_size, info.subgroup_in_compute);
    println!("subgroups run:     {}", layout.describe());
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

/// What both `render` and `run` set up.
struct Setup {
    ctx: Context,
    volume: frameless::volume::Volume,
    tf: TransferFunction,
    scene: ResolvedScene,
}

fn setup(scene: ResolvedScene) -> anyhow::Result<Setup> {
    let tf = TransferFunction::from_spec(&scene.tf)?;
    let ctx = open_context()?;
    scene.volume.check_fits_before_load(ctx.info().max_image_dimension_3d, ctx.info().device_local_heap_bytes)?;
    let volume = scene.volume.load()?;
    for warning in &volume.warnings {
        eprintln!("warning: {warning}");
    }
    Ok(Setup { ctx, volume, tf, scene })
}

fn render(args: &RenderArgs) -> anyhow::Result<()> {
    let Setup { ctx, volume, tf, scene } = setup(scene_of(&args.common, None, None)?)?;
    let (dims, voxel_type) = (volume.dims, volume.data.type_name());
    let name = volume.name.clone();
    let mut renderer = FramedRenderer::new(&ctx, volume, &tf, scene.settings.raycast.clone(), scene.settings.variant)?;
    let frame = renderer.render(&scene.camera)?;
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
    let Setup { ctx, volume, tf, scene } = setup(scene_of(&args.common, Some(&args.sampler), Some(args))?)?;
    let (width, height) = (scene.settings.raycast.width, scene.settings.raycast.height);
    let name = volume.name.clone();
    let mut renderer = FramelessRenderer::new(&ctx, volume, &tf, scene.settings.clone())?;
    let stages = scene.settings.stages();
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut csv = format!("iteration,{}\n", stages.iter().map(|s| format!("{s}_ms")).collect::<Vec<_>>().join(","));
    let mut per_stage: Vec<Vec<f64>> = vec![Vec::new(); stages.len()];
    let progress = std::io::IsTerminal::is_terminal(&std::io::stderr()) && !args.json;
    let mut frames = Vec::new();
    let iterations = scene.iterations;
    for i in 0..iterations {
        let times = renderer.iterate(&scene.motion.camera(&scene.camera, i))?;
        let row: Vec<f64> = stages.iter().map(|s| times.ms(s)).collect();
        csv += &format!("{i},{}\n", row.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(","));
        // The first iteration is a warm-up (first touch of every buffer); the summary leaves it out.
        if i > 0 {
            for (stage, v) in row.iter().enumerate() {
                per_stage[stage].push(*v);
            }
        }
        let last = i + 1 == iterations;
        if last || (scene.every > 0 && (i + 1) % scene.every == 0) {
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
            let done = (i + 1) as usize * 40 / iterations as usize;
            eprint!("\riterating [{}{}] {}/{}", "#".repeat(done), " ".repeat(40 - done), i + 1, iterations);
        }
    }
    if progress {
        eprintln!();
    }
    let csv_path = args.out.join("stages.csv");
    std::fs::write(&csv_path, csv).with_context(|| format!("cannot write {}", csv_path.display()))?;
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
        "iterations": iterations,
        "warmup_iterations": 1,
        "samples_per_iteration": renderer.settings().samples_per_iteration(),
        "distribution": scene.settings.distribution.name(),
        "leaves": scene.settings.leaves,
        "depth": scene.settings.depth,
        "filter": scene.settings.reconstruction.name(),
        "motion": format!("{:?}", scene.motion),
        "stage_ms": stage_ms,
        "iteration_ms": Summary::of(&iteration_ms),
        "frames": frames,
        "validation_messages": ctx.validation_messages().len(),
    });
    std::fs::write(args.out.join("summary.json"), serde_json::to_string_pretty(&summary)?)?;
    if args.json {
        println!("{summary}");
    } else {
        println!("{} {}x{}, {} iterations of {} samples ({}), on {}", name, width, height, iterations, renderer.settings().samples_per_iteration(), scene.settings.distribution.name(), ctx.info().name);
        println!("  {:<12} {:>9} {:>9} {:>9}", "stage", "mean ms", "sigma", "min");
        for (stage, values) in stages.iter().zip(&per_stage) {
            let s = Summary::of(values);
            println!("  {stage:<12} {:9.3} {:9.3} {:9.3}", s.mean, s.sigma, s.min);
        }
        println!("  wrote {} frame(s), {} and summary.json to {}", frames.len(), csv_path.display(), args.out.display());
    }
    Ok(())
}

fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    use frameless::evaluation::{EvaluationOptions, ProgressStyle, Suite};
    let suite = Suite::parse(&args.suite).map_err(anyhow::Error::msg)?;
    frameless::evaluation::check_experiments(&args.only)?;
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
    let progress = if std::io::IsTerminal::is_terminal(&std::io::stderr()) { ProgressStyle::Bar } else { ProgressStyle::Lines };
    let options = EvaluationOptions { suite, volumes, out: args.out.clone(), size, iterations: args.iterations, only: args.only.clone(), progress };
    let written = frameless::evaluation::run(&ctx, &options)?;
    println!("wrote {} and {} other files to {}", written.report.display(), written.files.len() - 1, args.out.display());
    let messages = ctx.validation_messages();
    if !messages.is_empty() {
        bail!("the validation layer reported {} message(s)", messages.len());
    }
    Ok(())
}

fn view(args: &ViewArgs) -> anyhow::Result<()> {
    if !(args.budget_ms.is_finite() && args.budget_ms >= 0.0) {
        bail!("--budget-ms {}: a time in milliseconds, 0 or more", args.budget_ms);
    }
    if args.screenshot.is_some() && args.after == 0 {
        bail!("--after must be at least 1 displayed frame");
    }
    let mut overlay = 0;
    for name in &args.overlay {
        overlay |= match name.as_str() {
            "tiles" => frameless::display::TILES_BY_STATE,
            "scores" => frameless::display::TILES_BY_SCORE,
            "ages" => frameless::display::AGE_HEAT,
            other => bail!("unknown overlay '{other}': use tiles, scores or ages"),
        };
    }
    let scene = scene_of(&args.common, Some(&args.sampler), None)?;
    let tf = TransferFunction::from_spec(&scene.tf)?;
    let volume = scene.volume.load()?;
    for warning in &volume.warnings {
        eprintln!("warning: {warning}");
    }
    frameless::view::run(frameless::view::ViewOptions {
        volume,
        tf,
        settings: scene.settings,
        camera: scene.camera,
        budget: std::time::Duration::from_secs_f64(args.budget_ms / 1e3),
        screenshot: args.screenshot.clone().map(|path| (path, args.after)),
        shots: args.shots.clone(),
        overlay,
        validation: false,
    })?;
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
        Command::View(args) => view(args),
        Command::Bench(args) => bench(args),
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
