//! Frameless benchmark, the thesis' configuration (1024x768, 589,824 samples per iteration,
//! 1024 leaves): per-stage GPU times of the loop per data set (thesis Table 5.1) with the
//! shares of the tree stages and the sort, the sampling distributions (Table 5.5), the cost
//! of each scene-declared effect on and off, and the reconstruction filters on a static and a
//! rotating scene (Tables 5.6, 5.7). Every figure is mean, sigma and min over the iterations
//! after a warm-up, from GPU timestamps. `FRAMELESS_BENCH_ITERATIONS` (default 20) and
//! `FRAMELESS_BENCH_WARMUP` (default 10, enough for the tree to settle) set the counts;
//! `FRAMELESS_BENCH_SIZE=WxH` another image size. Configurations that a table compares run
//! side by side, an iteration of each in turn.

use frameless::app::bench::{Measured, Run};
use frameless::frameless::FramelessSettings;
use frameless::gpu::{Context, ContextOptions};
use frameless::frameless::reconstruct::{Filter, Reconstruction};
use frameless::frameless::sample::Distribution;
use frameless::scene::Motion;
use frameless::measure::stats::Summary;
use frameless::data::transfer::TransferFunction;
use frameless::data::volume::{Volume, VolumeSpec};

struct Bench {
    ctx: Context,
    width: u32,
    height: u32,
    warmup: u32,
    iterations: u32,
}

impl Bench {
    fn settings(&self) -> FramelessSettings {
        FramelessSettings::default().with(|c| { c.image.width = self.width; c.image.height = self.height; })
    }

    /// The configurations side by side (`bench::measure`: an iteration of each in turn).
    fn measure(&self, runs: &[(&Volume, &TransferFunction, FramelessSettings, Motion)]) -> anyhow::Result<Vec<Measured>> {
        let runs: Vec<Run> = runs.iter().map(|(volume, tf, settings, motion)| Run { label: String::new(), volume, tf, settings: settings.clone(), motion: *motion }).collect();
        Ok(frameless::app::bench::measure(&self.ctx, &runs, self.warmup, self.iterations, || {})?)
    }

    fn measure_one(&self, volume: &Volume, tf: &TransferFunction, settings: FramelessSettings, motion: Motion) -> anyhow::Result<Measured> {
        Ok(self.measure(&[(volume, tf, settings, motion)])?.remove(0))
    }
}

fn cell(s: Summary) -> String {
    format!("{:.2} ± {:.2} (min {:.2})", s.mean, s.sigma, s.min)
}

fn fitting(ctx: &Context, spec: &str, fallback: &str) -> anyhow::Result<Volume> {
    let (volume, note) = VolumeSpec::load_fitting(spec, fallback, ctx.info().max_image_dimension_3d, ctx.info().device_local_heap_bytes)?;
    if let Some(note) = note {
        eprintln!("{note}");
    }
    Ok(volume)
}

fn env_u32(name: &str, default: u32) -> u32 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn main() -> anyhow::Result<()> {
    let (width, height) = match std::env::var("FRAMELESS_BENCH_SIZE").ok().and_then(|s| s.split_once('x').map(|(w, h)| (w.parse(), h.parse()))) {
        Some((Ok(w), Ok(h))) => (w, h),
        _ => (1024, 768),
    };
    let bench = Bench {
        ctx: Context::new(&ContextOptions::from_env())?,
        width,
        height,
        warmup: env_u32("FRAMELESS_BENCH_WARMUP", 10),
        iterations: env_u32("FRAMELESS_BENCH_ITERATIONS", 20).max(2),
    };
    let base = bench.settings();
    println!(
        "device: {} ({}); {}x{}, {} samples per iteration (ratio {}), {} leaves; {} iterations after {} warm-up; GPU timestamps in ms, mean ± sigma (min)\n",
        bench.ctx.info().name,
        bench.ctx.info().driver_info,
        width,
        height,
        base.samples_per_iteration(),
        base.sampler.ratio,
        base.sampler.leaves,
        bench.iterations,
        bench.warmup
    );
    let bone = TransferFunction::from_spec("bone")?;
    let fire = TransferFunction::from_spec("fire")?;
    let sets = [("bucky", fitting(&bench.ctx, "bucky", "bucky")?, &bone), ("jet@256", fitting(&bench.ctx, "jet@256", "jet@128")?, &fire), ("chameleon@256", fitting(&bench.ctx, "chameleon@256", "chameleon@128")?, &bone)];

    println!("### Phase times, static scene, coherent sampling, raw reconstruction (thesis Table 5.1)\n");
    println!("| data set | sample | reconstruct | assess | sort | condition | split_merge | iteration | tree stages / iteration | sort / iteration |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, volume, tf) in &sets {
        let m = bench.measure_one(volume, tf, base.clone(), Motion::Static)?;
        let tree: f64 = ["assess", "sort", "condition", "split_merge"].iter().map(|s| m.stage(s).mean).sum();
        print!("| {name} |");
        for stage in ["sample", "reconstruct", "assess", "sort", "condition", "split_merge"] {
            print!(" {} |", cell(m.stage(stage)));
        }
        println!(" {} | {:.1}% | {:.2}% |", cell(m.iteration), 100.0 * tree / m.iteration.mean, 100.0 * m.stage("sort").mean / m.iteration.mean);
    }

    let (bucky, bucky_tf) = (&sets[0].1, sets[0].2);
    println!("\n### Sampling distributions, bucky, static (thesis Table 5.5)\n");
    println!("| distribution | sample | iteration | sample / coherent |");
    println!("|---|---|---|---|");
    let distributions = [Distribution::Coherent, Distribution::Tiles, Distribution::Random];
    let runs: Vec<_> = distributions.iter().map(|&distribution| (bucky, bucky_tf, base.with(|c| c.sampler.distribution = distribution), Motion::Static)).collect();
    let measured = bench.measure(&runs)?;
    let coherent_ms = measured[0].stage("sample").mean;
    for (distribution, m) in distributions.iter().zip(&measured) {
        println!("| {} | {} | {} | {:.2} |", distribution.name(), cell(m.stage("sample")), cell(m.iteration), m.stage("sample").mean / coherent_ms);
    }

    println!("\n### Effects on and off, bucky, rotating 1°/iteration\n");
    println!("Each effect is a specialization constant or a dispatch that only a scene asking for it gets. The first row measures the plain scene twice: its ratio is the noise floor of \"costs nothing\".\n");
    println!("| effect | stage | off | on | on / off |");
    println!("|---|---|---|---|---|");
    let rotate = Motion::Rotate(1.0, glam::DVec3::Y);
    // An effect this device refuses at this size (modelled warps' records at 1024x768 above a
    // maxStorageBufferRange of 128 MiB) gets a row saying so, and is not measured.
    let (effects, refused): (Vec<_>, Vec<_>) = frameless::app::bench::effects(&base).into_iter().partition(|e| e.2.check_device(bench.ctx.info()).is_ok());
    // The plain scene scores with the hit check, so it has hit feedback; without it (the
    // variance score) the sample kernel loses its atomics.
    let variance = base.with(|c| c.sampler.score = frameless::frameless::tree::ScoreMode::Variance);
    let mut runs = vec![(bucky, bucky_tf, base.clone(), rotate), (bucky, bucky_tf, variance, rotate)];
    runs.extend(effects.iter().map(|e| (bucky, bucky_tf, e.2.clone(), rotate)));
    let measured = bench.measure(&runs)?;
    let (plain, variance) = (&measured[0], &measured[1]);
    for ((label, stage, _), m) in effects.iter().zip(&measured[2..]) {
        let (off, on) = (plain.stage(stage), m.stage(stage));
        let ratio = if off.mean > 0.0 { format!("{:.3}", on.mean / off.mean) } else { "(not dispatched when off)".into() };
        println!("| {label} | {stage} | {} | {} | {ratio} |", cell(off), cell(on));
    }
    for (label, stage, settings) in &refused {
        let why = settings.check_device(bench.ctx.info()).err().map(|e| e.to_string()).unwrap_or_default();
        println!("| {label} | {stage} | | (refused at this size: {why}) | |");
    }
    println!("| hit feedback (off: variance score) | sample | {} | {} | {:.3} |", cell(variance.stage("sample")), cell(plain.stage("sample")), plain.stage("sample").mean / variance.stage("sample").mean);

    println!("\n### Reconstruction filters, static and rotating 1°/iteration (thesis Tables 5.6, 5.7)\n");
    println!("{}\n", frameless::app::bench::FILTER_NOTE);
    println!("| data set | filter | {} |", frameless::app::bench::FILTER_COLUMNS);
    println!("|---|---|---|---|---|---|---|");
    let filters = frameless::app::bench::TIMED_FILTERS;
    for (name, volume, tf) in &sets {
        let mut runs = Vec::new();
        for filter in filters {
            let settings = base.with(|c| { c.reconstruction = Reconstruction { filter, hit: false }; c.sampler.depth = if matches!(filter, Filter::Dayal { .. }) { 4 } else { 1 }; });
            runs.push((volume, *tf, settings.clone(), Motion::Static));
            runs.push((volume, *tf, settings, rotate));
        }
        let measured = bench.measure(&runs)?;
        for (filter, pair) in filters.iter().zip(measured.chunks(2)) {
            println!("| {name} | {} | {} |", filter.name(), frameless::app::bench::filter_cells(&pair[0], &pair[1], cell));
        }
    }
    println!("\n### The sampler's cost per step against the ray caster's, static, the default camera\n");
    println!("GPU time per ray-marching step: the coherent `sample` kernel at one sample per pixel (timed without the SIMD counter; its steps counted by the counter in a twin renderer of the same seeded iterations, which takes the same rays) against the framed `raycast` kernel (steps from its ray records), the same volume, camera and image, the three taking turns an iteration at a time. Mean ± sigma (min) over the iterations; the ratio of the means and of the minima. Goal of the equal-time issue: within 1.15x.\n");
    println!("| data set | sample, ns per step | raycast, ns per step | sample / raycast (means) | (minima) | steps per sample | steps per ray |");
    println!("|---|---|---|---|---|---|---|");
    for (name, volume, tf) in &sets {
        let settings = base.with(|c| { c.sampler.ratio = 1.0; c.sampler.count_steps = false; });
        let mut timed = frameless::frameless::FramelessRenderer::new(&bench.ctx, (*volume).clone(), tf, settings.clone())?;
        let mut counted = frameless::frameless::FramelessRenderer::new(&bench.ctx, (*volume).clone(), tf, settings.with(|c| c.sampler.count_steps = true))?;
        let mut framed = frameless::framed::render::FramedRenderer::new(&bench.ctx, (*volume).clone(), tf, settings.render())?;
        let (azimuth, elevation, distance, fov) = frameless::data::camera::Camera::default_orbit();
        let camera = frameless::data::camera::Camera::orbit(azimuth, elevation, distance, fov);
        let (mut sample_ns, mut raycast_ns) = (Vec::new(), Vec::new());
        let (mut steps, mut ray_steps) = (0u64, 0u64);
        for i in 0..bench.warmup + bench.iterations {
            let sample_ms = timed.iterate(&camera)?.ms("sample");
            counted.iterate(&camera)?;
            let lane_steps = counted.coherence()?.map_or(0, |c| c.lane_steps);
            let frame = framed.render(&camera)?;
            if i >= bench.warmup {
                sample_ns.push(sample_ms * 1e6 / lane_steps.max(1) as f64);
                raycast_ns.push(frame.times.ms("raycast") * 1e6 / frame.samples().max(1) as f64);
                steps += lane_steps;
                ray_steps = frame.samples();
            }
        }
        let (sample, raycast) = (Summary::of(&sample_ns), Summary::of(&raycast_ns));
        let samples = settings.samples_per_iteration() as f64 * bench.iterations as f64;
        let ns = |s: &Summary| format!("{:.1} ± {:.1} ({:.1})", s.mean, s.sigma, s.min);
        println!("| {name} | {} | {} | {:.2} | {:.2} | {:.1} | {:.1} |", ns(&sample), ns(&raycast), sample.mean / raycast.mean, sample.min / raycast.min, steps as f64 / samples, ray_steps as f64 / (width * height) as f64);
    }
    let messages = bench.ctx.validation_messages();
    if !messages.is_empty() {
        anyhow::bail!("validation reported {} message(s)", messages.len());
    }
    Ok(())
}
