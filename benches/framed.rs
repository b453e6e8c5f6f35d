//! Framed rendering benchmark: each procedural data set at 1024x768 and 512x512, plus a
//! 256^3 volume at 512x512 (the size of the VTK comparison), the cost of each effect and of
//! each place the volume can be read from.
//! Prints per-stage GPU timestamps (mean, sigma, min over the runs after one warm-up) as a
//! Markdown table. `FRAMELESS_BENCH_RUNS` sets the number of runs (default 5).

use frameless::data::camera::Camera;
use frameless::gpu::{Context, ContextOptions};
use frameless::framed::raycast::RenderSettings;
use frameless::data::settings::RaycastSettings;
use frameless::framed::render::FramedRenderer;
use frameless::data::settings::{LutPrecision, VolumeMemory};
use frameless::measure::stats::Summary;
use frameless::data::transfer::TransferFunction;
use frameless::data::volume::{Volume, VolumeSpec};

fn fitting(ctx: &Context, spec: &str, fallback: &str) -> anyhow::Result<Volume> {
    let (volume, note) = VolumeSpec::load_fitting(spec, fallback, ctx.info().max_image_dimension_3d, ctx.info().device_local_heap_bytes)?;
    if let Some(note) = note {
        eprintln!("{note}");
    }
    Ok(volume)
}

fn measure(ctx: &Context, volume: &Volume, tf: &str, width: u32, height: u32, variant: RaycastSettings, runs: usize) -> anyhow::Result<(Summary, u64)> {
    let tf = TransferFunction::from_spec(tf)?;
    let settings = RenderSettings::sized(width, height);
    let mut renderer = FramedRenderer::new(ctx, volume.clone(), &tf, settings.with(|s| s.raycast = variant.clone()))?;
    let camera = Camera::orbit(30.0, 20.0, 2.2, 40.0);
    renderer.render(&camera)?; // warm-up, excluded
    let mut raycast_ms = Vec::with_capacity(runs);
    let mut samples = 0;
    for _ in 0..runs {
        let frame = renderer.render(&camera)?;
        raycast_ms.push(frame.times.ms("raycast"));
        samples = frame.samples();
    }
    Ok((Summary::of(&raycast_ms), samples))
}

fn row(label: &str, volume: &Volume, width: u32, height: u32, variant: &str, summary: Summary, samples: u64) {
    println!(
        "| {label} | {}x{}x{} | {width}x{height} | {variant} | raycast | {:.2} | {:.2} | {:.2} | {} | {:.1} |",
        volume.dims[0], volume.dims[1], volume.dims[2], summary.mean, summary.sigma, summary.min, summary.runs, samples as f64 / 1e6
    );
}

fn main() -> anyhow::Result<()> {
    let runs: usize = std::env::var("FRAMELESS_BENCH_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(5).max(1);
    let ctx = Context::new(&ContextOptions::from_env())?;
    println!("device: {} ({}), {} runs after 1 warm-up, step 1 voxel, GPU timestamps in ms\n", ctx.info().name, ctx.info().driver_info, runs);
    println!("| volume | grid | image | variant | stage | mean | sigma | min | runs | Msamples |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let plain = RaycastSettings::default();
    for (spec, fallback, tf) in [("bucky", "bucky", "bone"), ("jet", "jet@512", "fire"), ("chameleon", "chameleon@512", "bone")] {
        let volume = fitting(&ctx, spec, fallback)?;
        for (width, height) in [(1024, 768), (512, 512)] {
            let (summary, samples) = measure(&ctx, &volume, tf, width, height, plain.clone(), runs)?;
            row(&volume.name, &volume, width, height, "plain", summary, samples);
        }
    }
    // The VTK comparison: 256^3 uint8 at 512x512, equal sample distance (1 voxel).
    let cube = VolumeSpec::parse("bucky@256", None)?.load()?;
    let variants = [
        ("plain", plain.clone()),
        ("shading", plain.with(|r| r.shading = true)),
        ("no skipping", plain.with(|r| r.empty_space_skipping = false)),
        ("hardware filter", plain.with(|r| r.hardware_filter = true)),
        // Where the volume is read from ("plain" is auto: packed neighbours on a CPU device).
        ("volume as an image", plain.with(|r| r.volume_memory = VolumeMemory::Image)),
        ("volume in a buffer", plain.with(|r| r.volume_memory = VolumeMemory::Buffer)),
        ("volume as packed neighbours", plain.with(|r| r.volume_memory = VolumeMemory::Neighbours)),
        ("volume in bricks", plain.with(|r| r.volume_memory = VolumeMemory::Bricks)),
        // The transfer-function table ("plain" is auto: half pairs on a CPU device).
        ("table of f32 entries", plain.with(|r| r.lut = LutPrecision::F32)),
        ("table in half pairs", plain.with(|r| r.lut = LutPrecision::Half)),
    ];
    let chameleon = VolumeSpec::parse("chameleon@256", None)?.load()?;
    let mut bricking = Vec::new();
    for (name, volume) in [("bucky@256", &cube), ("chameleon@256", &chameleon)] {
        let mut by_label = Vec::new();
        for (label, variant) in variants.clone() {
            let (summary, samples) = measure(&ctx, volume, "bone", 512, 512, variant, runs)?;
            row(name, volume, 512, 512, label, summary, samples);
            by_label.push((label, summary));
        }
        let of = |label: &str| by_label.iter().find(|(l, _)| *l == label).map(|(_, s)| *s).expect("measured");
        bricking.push((name, of("volume in bricks"), of("volume as packed neighbours")));
    }
    // Issue: out of core, item 3 (goal: bricks within 15% of the unbricked ray caster).
    println!("\nBricking's cost on a volume that fits, the same frames in bricks and unbricked (packed neighbours), by the means and the minima:\n");
    println!("| volume | bricks / neighbours, mean | min |");
    println!("|---|---|---|");
    for (name, bricks, plain) in bricking {
        println!("| {name} | {:.3} | {:.3} |", bricks.mean / plain.mean, bricks.min / plain.min);
    }
    let messages = ctx.validation_messages();
    if !messages.is_empty() {
        anyhow::bail!("validation reported {} message(s)", messages.len());
    }
    Ok(())
}
