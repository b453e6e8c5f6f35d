//! `frameless bench`: the thesis' chapter-5 experiments, measured with GPU timestamps, written
//! as a Markdown report with SVG plots, CSV and JSON data and a Chrome trace of the kernels.
//!
//! Configurations that an experiment compares run side by side, an iteration of each in turn,
//! so that drift of the machine hits them alike. Every time is mean, sigma, min and the number
//! of iterations after the warm-up.

use std::fmt::Write as _;
use std::path::PathBuf;

use crate::camera::Camera;
use crate::frameless::{FramelessRenderer, FramelessSettings};
use crate::gpu::Context;
use crate::quality;
use crate::raycast::{RaycastSettings, RaycastVariant};
use crate::reconstruct::{AgeWeighting, Filter, Reconstruction};
use crate::render::FramedRenderer;
use crate::sample::{CoherenceStats, Distribution, UTILISATION_BINS};
use crate::scene::Motion;
use crate::stats::Summary;
use crate::transfer::TransferFunction;
use crate::volume::{Volume, VolumeSpec};
use crate::Error;

/// How big the experiments are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Suite {
    /// Small images and few iterations: minutes on lavapipe (run by a test).
    Quick,
    /// The thesis' sizes: 1024x768, 589,824 samples, 1000 iterations.
    Thesis,
}

impl Suite {
    pub fn parse(text: &str) -> Result<Suite, String> {
        match text {
            "quick" => Ok(Suite::Quick),
            "thesis" => Ok(Suite::Thesis),
            other => Err(format!("unknown suite '{other}': use quick or thesis")),
        }
    }

    pub fn default_volumes(self) -> Vec<String> {
        let names: &[&str] = match self {
            Suite::Quick => &["bucky", "jet@64", "chameleon@64"],
            Suite::Thesis => &["bucky", "jet@256", "chameleon@256"],
        };
        names.iter().map(|s| s.to_string()).collect()
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct EvaluationOptions {
    pub suite: Suite,
    pub volumes: Vec<String>,
    pub out: PathBuf,
    /// Overrides the suite's image size.
    pub size: Option<(u32, u32)>,
    /// Overrides the suite's measured iterations per configuration.
    pub iterations: Option<u32>,
    /// Progress on stderr.
    pub progress: bool,
}

struct Plan {
    width: u32,
    height: u32,
    warmup: u32,
    iterations: u32,
    quality_iterations: u32,
}

impl Plan {
    fn of(options: &EvaluationOptions) -> Plan {
        let (width, height, warmup, iterations, quality_iterations) = match options.suite {
            Suite::Quick => (192, 144, 5, 15, 30),
            Suite::Thesis => (1024, 768, 10, 1000, 200),
        };
        let (width, height) = options.size.unwrap_or((width, height));
        let iterations = options.iterations.unwrap_or(iterations).max(2);
        Plan { width, height, warmup, iterations, quality_iterations: quality_iterations.max(iterations.min(quality_iterations)) }
    }

    fn settings(&self) -> FramelessSettings {
        FramelessSettings { raycast: RaycastSettings { width: self.width, height: self.height, ..RaycastSettings::default() }, ..FramelessSettings::default() }
    }
}

/// Per-stage times of one configuration.
#[derive(Clone, Debug)]
pub struct Measured {
    pub label: String,
    pub stages: Vec<&'static str>,
    pub times: Vec<Summary>,
    pub iteration: Summary,
    /// Summed over the measured iterations, when counting was on.
    pub coherence: Option<CoherenceStats>,
    /// (stage, GPU ns) of every measured iteration, for the trace.
    pub timeline: Vec<Vec<(String, f64)>>,
}

impl Measured {
    pub fn stage(&self, name: &str) -> Summary {
        self.stages.iter().position(|s| *s == name).map(|i| self.times[i]).unwrap_or_default()
    }
}

/// One configuration of an experiment.
pub struct Run<'a> {
    pub label: String,
    pub volume: &'a Volume,
    pub tf: &'a TransferFunction,
    pub settings: FramelessSettings,
    pub motion: Motion,
}

fn base_camera() -> Camera {
    Camera::orbit(30.0, 20.0, 2.2, 40.0)
}

/// Runs the configurations side by side, one iteration of each in turn.
pub fn measure(ctx: &Context, runs: &[Run], warmup: u32, iterations: u32, mut tick: impl FnMut()) -> Result<Vec<Measured>, Error> {
    let mut renderers = Vec::with_capacity(runs.len());
    for run in runs {
        renderers.push(FramelessRenderer::new(ctx, run.volume.clone(), run.tf, run.settings.clone())?);
    }
    let mut measured: Vec<Measured> = runs
        .iter()
        .map(|r| Measured { label: r.label.clone(), stages: r.settings.stages(), times: Vec::new(), iteration: Summary::default(), coherence: r.settings.coherence.then(CoherenceStats::default), timeline: Vec::new() })
        .collect();
    let mut per_stage: Vec<Vec<Vec<f64>>> = measured.iter().map(|m| vec![Vec::new(); m.stages.len()]).collect();
    let mut per_iteration = vec![Vec::new(); runs.len()];
    for i in 0..warmup + iterations {
        for (k, renderer) in renderers.iter_mut().enumerate() {
            let times = renderer.iterate(&runs[k].motion.camera(&base_camera(), i))?;
            if i < warmup {
                continue;
            }
            let row: Vec<f64> = measured[k].stages.iter().map(|s| times.ms(s)).collect();
            per_iteration[k].push(row.iter().sum());
            for (all, v) in per_stage[k].iter_mut().zip(row) {
                all.push(v);
            }
            if let (Some(total), Some(stats)) = (measured[k].coherence.as_mut(), renderer.coherence()?) {
                total.add(&stats);
            }
            measured[k].timeline.push(times.scopes.clone());
        }
        tick();
    }
    for (k, m) in measured.iter_mut().enumerate() {
        m.times = per_stage[k].iter().map(|v| Summary::of(v)).collect();
        m.iteration = Summary::of(&per_iteration[k]);
    }
    Ok(measured)
}

/// A time as the report prints it.
pub fn cell(s: Summary) -> String {
    format!("{:.2} ± {:.2} (min {:.2}, n {})", s.mean, s.sigma, s.min, s.runs)
}

/// Everything `frameless bench` wrote.
pub struct Written {
    pub report: PathBuf,
    pub files: Vec<PathBuf>,
}

struct Output {
    dir: PathBuf,
    report: String,
    json: serde_json::Map<String, serde_json::Value>,
    files: Vec<PathBuf>,
    trace: Vec<serde_json::Value>,
    trace_threads: usize,
}

impl Output {
    fn write(&mut self, name: &str, text: &str) -> Result<(), Error> {
        let path = self.dir.join(name);
        std::fs::write(&path, text).map_err(|e| Error::Output(format!("{}: {e}", path.display())))?;
        self.files.push(path);
        Ok(())
    }

    /// Adds the measured iterations of each configuration to the Chrome trace, one thread a
    /// configuration, the kernels' GPU times laid end to end.
    fn trace(&mut self, experiment: &str, measured: &[Measured]) {
        for m in measured {
            let tid = self.trace_threads;
            self.trace_threads += 1;
            self.trace.push(serde_json::json!({"name": "thread_name", "ph": "M", "pid": 1, "tid": tid, "args": {"name": format!("{experiment}: {}", m.label)}}));
            let mut t = 0.0;
            for (i, iteration) in m.timeline.iter().enumerate() {
                for (stage, ns) in iteration {
                    self.trace.push(serde_json::json!({"name": stage, "cat": experiment, "ph": "X", "pid": 1, "tid": tid, "ts": t / 1e3, "dur": ns / 1e3, "args": {"iteration": i}}));
                    t += ns;
                }
            }
        }
    }
}

fn csv_of_times(measured: &[Measured]) -> String {
    let mut csv = String::from("configuration,stage,mean_ms,sigma_ms,min_ms,max_ms,runs\n");
    for m in measured {
        for (stage, s) in m.stages.iter().zip(&m.times).map(|(a, b)| (a.to_string(), *b)).chain(std::iter::once(("iteration".to_string(), m.iteration))) {
            let _ = writeln!(csv, "{},{stage},{:.4},{:.4},{:.4},{:.4},{}", m.label, s.mean, s.sigma, s.min, s.max, s.runs);
        }
    }
    csv
}

fn json_of_times(measured: &[Measured]) -> serde_json::Value {
    serde_json::Value::Array(
        measured
            .iter()
            .map(|m| {
                let stages: serde_json::Map<String, serde_json::Value> = m.stages.iter().zip(&m.times).map(|(s, t)| (s.to_string(), serde_json::to_value(t).unwrap_or_default())).collect();
                let mut entry = serde_json::json!({"configuration": m.label, "stage_ms": stages, "iteration_ms": m.iteration});
                if let Some(c) = &m.coherence {
                    entry["simd_utilisation"] = serde_json::json!(c.utilisation());
                    entry["utilisation_histogram"] = serde_json::json!(c.histogram);
                    entry["subgroups"] = serde_json::json!(c.subgroups);
                }
                entry
            })
            .collect(),
    )
}

/// Runs the suite and writes `report.md`, the plots, `*.csv`, `results.json` and `trace.json`
/// into `options.out`.
pub fn run(ctx: &Context, options: &EvaluationOptions) -> Result<Written, Error> {
    let plan = Plan::of(options);
    std::fs::create_dir_all(&options.out).map_err(|e| Error::Output(format!("{}: {e}", options.out.display())))?;
    let mut out = Output { dir: options.out.clone(), report: String::new(), json: serde_json::Map::new(), files: Vec::new(), trace: Vec::new(), trace_threads: 0 };
    let mut volumes = Vec::new();
    for spec in &options.volumes {
        let parsed = VolumeSpec::parse(spec, None)?;
        parsed.check_fits_before_load(ctx.info().max_image_dimension_3d, ctx.info().device_local_heap_bytes)?;
        volumes.push((spec.clone(), parsed.load()?));
    }
    if volumes.is_empty() {
        return Err(Error::Settings("no volume to measure".into()));
    }
    let bone = TransferFunction::from_spec("bone")?;
    let base = plan.settings();
    let n = plan.warmup + plan.iterations;
    // Progress: one tick per interleaved iteration of every experiment.
    let volume_count = volumes.len() as u64;
    let total_ticks = (n as u64) * (volume_count /* phases */ + 2 /* ratios, distributions */ + 1 /* effects */ + volume_count /* filters */) + 2 * plan.quality_iterations as u64;
    let mut done = 0u64;
    let progress = options.progress;
    let mut tick = move || {
        done += 1;
        if progress {
            let filled = (done * 40 / total_ticks.max(1)).min(40) as usize;
            eprint!("\rframeless bench [{}{}] {done}/{total_ticks}", "#".repeat(filled), " ".repeat(40 - filled));
        }
    };

    let _ = writeln!(
        out.report,
        "# frameless bench ({:?} suite)\n\nDevice: {} ({}). Image {}x{}, {} samples per iteration (ratio {}), {} leaves, coherent sampling and raw reconstruction unless a table says otherwise. {} iterations per configuration after {} warm-up; GPU timestamps in ms as mean ± sigma (min, n). Configurations within a table ran side by side.\n",
        options.suite,
        ctx.info().name,
        ctx.info().driver_info,
        plan.width,
        plan.height,
        base.samples_per_iteration(),
        base.ratio,
        base.leaves,
        plan.iterations,
        plan.warmup
    );

    // 5.1.1/5.1.2: phase times per data set and motion (Tables 5.1-5.3), shares (Figure 5.1).
    let motions = [("static", Motion::Static), ("rotating", Motion::Rotate(1.0, glam::DVec3::Y)), ("shifting", Motion::Shift(0.002, 0.0))];
    let stage_names = ["sample", "reconstruct", "assess", "sort", "condition", "split_merge"];
    let _ = writeln!(out.report, "## Phase times (thesis Tables 5.1-5.3, Figure 5.1)\n");
    let _ = writeln!(out.report, "| data set | motion | {} | iteration | tree stages / iteration | sort / iteration |", stage_names.join(" | "));
    let _ = writeln!(out.report, "|---|---|{}---|---|---|", "---|".repeat(stage_names.len()));
    let mut all_phases = Vec::new();
    for (spec, volume) in &volumes {
        let runs: Vec<Run> = motions.iter().map(|(name, motion)| Run { label: format!("{spec} {name}"), volume, tf: &bone, settings: base.clone(), motion: *motion }).collect();
        let measured = measure(ctx, &runs, plan.warmup, plan.iterations, &mut tick)?;
        for ((name, _), m) in motions.iter().zip(&measured) {
            let tree: f64 = stage_names[2..].iter().map(|s| m.stage(s).mean).sum();
            let cells: Vec<String> = stage_names.iter().map(|s| cell(m.stage(s))).collect();
            let _ = writeln!(out.report, "| {spec} | {name} | {} | {} | {:.1}% | {:.2}% |", cells.join(" | "), cell(m.iteration), 100.0 * tree / m.iteration.mean, 100.0 * m.stage("sort").mean / m.iteration.mean);
        }
        out.trace("phases", &measured);
        all_phases.extend(measured);
    }
    let shares: Vec<(String, Vec<f64>)> = all_phases.iter().map(|m| (m.label.clone(), stage_names.iter().map(|s| m.stage(s).mean).collect())).collect();
    out.write("phase_shares.svg", &crate::plot::stacked_bars("Share of the iteration per phase", &stage_names, &shares))?;
    let _ = writeln!(out.report, "\n![phase shares](phase_shares.svg)\n");
    out.write("phases.csv", &csv_of_times(&all_phases))?;
    out.json.insert("phases".into(), json_of_times(&all_phases));

    // 5.1.3: sample ratios (Table 5.4) and distributions with exact SIMD utilisation (Table 5.5).
    let (first_spec, first) = (&volumes[0].0, &volumes[0].1);
    let ratios = [0.25, 0.5, 0.75, 1.0];
    let runs: Vec<Run> = ratios.iter().map(|&ratio| Run { label: format!("ratio {ratio}"), volume: first, tf: &bone, settings: FramelessSettings { ratio, ..base.clone() }, motion: Motion::Static }).collect();
    let measured = measure(ctx, &runs, plan.warmup, plan.iterations, &mut tick)?;
    let _ = writeln!(out.report, "## Samples against sampling time, {first_spec} (thesis Table 5.4)\n\n| ratio | samples | sample | µs per 1000 samples |\n|---|---|---|---|");
    for (run, m) in runs.iter().zip(&measured) {
        let samples = run.settings.samples_per_iteration();
        let _ = writeln!(out.report, "| {} | {samples} | {} | {:.2} |", run.settings.ratio, cell(m.stage("sample")), 1e6 * m.stage("sample").mean / samples as f64);
    }
    out.write("ratios.csv", &csv_of_times(&measured))?;
    out.json.insert("ratios".into(), json_of_times(&measured));

    let distributions = [Distribution::Coherent, Distribution::Tiles, Distribution::Random];
    let runs: Vec<Run> = distributions
        .iter()
        .map(|&distribution| Run { label: distribution.name().into(), volume: first, tf: &bone, settings: FramelessSettings { distribution, coherence: true, ..base.clone() }, motion: Motion::Static })
        .collect();
    let measured = measure(ctx, &runs, plan.warmup, plan.iterations, &mut tick)?;
    let _ = writeln!(
        out.report,
        "\n## Sampling distributions and SIMD utilisation, {first_spec} (thesis Table 5.5)\n\nUtilisation is counted by the sampling kernel, not inferred from time: the sum of all lanes' ray steps over the sum, per subgroup of {} lanes, of its slowest lane's steps times the subgroup size.\n\n| distribution | sample | sample / coherent | SIMD utilisation | subgroups below 50% |\n|---|---|---|---|---|",
        ctx.info().subgroup_size
    );
    let coherent_ms = measured[0].stage("sample").mean;
    let mut histograms = Vec::new();
    for m in &measured {
        let c = m.coherence.unwrap_or_default();
        let below: u32 = c.histogram[..UTILISATION_BINS / 2].iter().sum();
        let _ = writeln!(out.report, "| {} | {} | {:.2} | {:.3} | {:.1}% |", m.label, cell(m.stage("sample")), m.stage("sample").mean / coherent_ms, c.utilisation(), 100.0 * below as f64 / c.subgroups.max(1) as f64);
        let total = c.subgroups.max(1) as f64;
        histograms.push((m.label.clone(), c.histogram.iter().enumerate().map(|(k, &v)| ((k as f64 + 0.5) / UTILISATION_BINS as f64, v as f64 / total)).collect::<Vec<_>>()));
    }
    out.write("utilisation.svg", &crate::plot::lines("Subgroups by SIMD utilisation", "utilisation", "share of subgroups", &histograms))?;
    let _ = writeln!(out.report, "\n![utilisation histogram](utilisation.svg)\n");
    out.write("distributions.csv", &csv_of_times(&measured))?;
    out.json.insert("distributions".into(), json_of_times(&measured));
    out.trace("distributions", &measured);

    // Effects on and off (what a scene does not ask for costs nothing).
    let rotate = Motion::Rotate(1.0, glam::DVec3::Y);
    let effects: Vec<(&str, &str, FramelessSettings)> = vec![
        ("none (the plain scene again)", "sample", base.clone()),
        ("shading", "sample", FramelessSettings { variant: RaycastVariant { shading: true, ..base.variant }, ..base.clone() }),
        ("deep buffer depth 4", "sample", FramelessSettings { depth: 4, ..base.clone() }),
        ("gradients", "sample", FramelessSettings { gradients: true, ..base.clone() }),
        ("per-leaf sample counts", "sample", FramelessSettings { sample_counts: true, ..base.clone() }),
        ("SIMD utilisation counting", "sample", FramelessSettings { coherence: true, ..base.clone() }),
        ("jitter 0.5", "sample", FramelessSettings { raycast: RaycastSettings { jitter: 0.5, ..base.raycast.clone() }, ..base.clone() }),
        ("hit filter", "hit", FramelessSettings { reconstruction: Reconstruction { filter: Filter::Raw, hit: true }, ..base.clone() }),
    ];
    let mut runs = vec![Run { label: "plain".into(), volume: first, tf: &bone, settings: base.clone(), motion: rotate }];
    runs.extend(effects.iter().map(|(label, _, settings)| Run { label: label.to_string(), volume: first, tf: &bone, settings: settings.clone(), motion: rotate }));
    let measured = measure(ctx, &runs, plan.warmup, plan.iterations, &mut tick)?;
    let _ = writeln!(out.report, "## Effects on and off, {first_spec}, rotating\n\nThe first row measures the plain scene twice: its ratio is the noise floor.\n\n| effect | stage | off | on | on / off |\n|---|---|---|---|---|");
    for ((label, stage, _), m) in effects.iter().zip(&measured[1..]) {
        let (off, on) = (measured[0].stage(stage), m.stage(stage));
        let ratio = if off.mean > 0.0 { format!("{:.3}", on.mean / off.mean) } else { "not dispatched when off".into() };
        let _ = writeln!(out.report, "| {label} | {stage} | {} | {} | {ratio} |", cell(off), cell(on));
    }
    out.write("effects.csv", &csv_of_times(&measured))?;
    out.json.insert("effects".into(), json_of_times(&measured));

    // 5.1.4: filter times, static and rotating (Tables 5.6, 5.7).
    let filters = [Filter::Raw, Filter::Gauss { radius: 3, sigma: 1.5 }, Filter::AdaptiveGauss, Filter::Age { k: 5 }, Filter::Dayal { weighting: AgeWeighting::Exp, tube: false }];
    let _ = writeln!(out.report, "\n## Filter times, static and rotating (thesis Tables 5.6, 5.7)\n\n| data set | filter | reconstruct, static | reconstruct, rotating | rotating / static | share of the rotating iteration |\n|---|---|---|---|---|---|");
    let mut filter_times = Vec::new();
    for (spec, volume) in &volumes {
        let mut runs = Vec::new();
        for filter in filters {
            let settings = FramelessSettings { reconstruction: Reconstruction { filter, hit: false }, depth: if matches!(filter, Filter::Dayal { .. }) { 4 } else { 1 }, ..base.clone() };
            runs.push(Run { label: format!("{spec} {} static", filter.name()), volume, tf: &bone, settings: settings.clone(), motion: Motion::Static });
            runs.push(Run { label: format!("{spec} {} rotating", filter.name()), volume, tf: &bone, settings, motion: rotate });
        }
        let measured = measure(ctx, &runs, plan.warmup, plan.iterations, &mut tick)?;
        for (filter, pair) in filters.iter().zip(measured.chunks(2)) {
            let (a, b) = (pair[0].stage("reconstruct"), pair[1].stage("reconstruct"));
            let _ = writeln!(out.report, "| {spec} | {} | {} | {} | {:.2} | {:.1}% |", filter.name(), cell(a), cell(b), b.mean / a.mean, 100.0 * b.mean / pair[1].iteration.mean);
        }
        filter_times.extend(measured);
    }
    out.write("filters.csv", &csv_of_times(&filter_times))?;
    out.json.insert("filters".into(), json_of_times(&filter_times));

    // Image quality over time against the framed reference at the same camera.
    let quality_filters = [
        Reconstruction { filter: Filter::Raw, hit: false },
        Reconstruction { filter: Filter::Gauss { radius: 1, sigma: 0.75 }, hit: false },
        Reconstruction { filter: Filter::AdaptiveGauss, hit: false },
        Reconstruction { filter: Filter::Age { k: 5 }, hit: false },
        Reconstruction { filter: Filter::Dayal { weighting: AgeWeighting::Exp, tube: false }, hit: false },
        Reconstruction { filter: Filter::Raw, hit: true },
    ];
    let _ = writeln!(out.report, "\n## Image quality over time, {first_spec} (PSNR and SSIM against the framed image at the same camera)\n\nDeep-buffer depth 4; means over the iterations after the first 5 (which fill the empty buffer).");
    let mut quality_json = serde_json::Map::new();
    let mut quality_csv = String::from("motion,filter,iteration,psnr_db,ssim\n");
    for (motion_name, motion) in [("rotating 2°", Motion::Rotate(2.0, glam::DVec3::Y)), ("shifting", Motion::Shift(0.003, 0.0015))] {
        let mut framed = FramedRenderer::new(ctx, first.clone(), &bone, base.raycast.clone(), base.variant)?;
        let mut renderers = Vec::new();
        for reconstruction in quality_filters {
            renderers.push(FramelessRenderer::new(ctx, first.clone(), &bone, FramelessSettings { reconstruction, depth: 4, ..base.clone() })?);
        }
        let mut series: Vec<(String, Vec<(f64, f64)>)> = quality_filters.iter().map(|r| (r.name(), Vec::new())).collect();
        let mut ssims = vec![Vec::new(); quality_filters.len()];
        for i in 0..plan.quality_iterations {
            let camera = motion.camera(&base_camera(), i);
            let reference = framed.render(&camera)?.colour;
            for (k, renderer) in renderers.iter_mut().enumerate() {
                renderer.iterate(&camera)?;
                let image = renderer.image()?;
                let psnr = quality::psnr(&image, &reference);
                let ssim = quality::ssim(&image, &reference, plan.width, plan.height);
                series[k].1.push((i as f64, psnr));
                ssims[k].push(ssim);
                let _ = writeln!(quality_csv, "{motion_name},{},{i},{psnr:.4},{ssim:.5}", series[k].0);
            }
            tick();
        }
        let _ = writeln!(out.report, "\n| motion | filter | mean PSNR dB | min PSNR dB | mean SSIM | final PSNR dB |\n|---|---|---|---|---|---|");
        for (k, (name, points)) in series.iter().enumerate() {
            // The first iterations fill the empty buffer; the means leave the first 5 out.
            let settled: Vec<f64> = points.iter().skip(5).map(|p| p.1).collect();
            let settled_ssim: Vec<f64> = ssims[k].iter().skip(5).copied().collect();
            let p = Summary::of(&settled);
            let s = Summary::of(&settled_ssim);
            let last = points.last().map(|p| p.1).unwrap_or(0.0);
            let _ = writeln!(out.report, "| {motion_name} | {name} | {:.2} | {:.2} | {:.4} | {last:.2} |", p.mean, p.min, s.mean);
            quality_json.insert(format!("{motion_name} {name}"), serde_json::json!({"psnr_db": points.iter().map(|p| p.1).collect::<Vec<_>>(), "ssim": ssims[k]}));
        }
        let file = format!("quality_{}.svg", motion_name.split(' ').next().unwrap_or("motion"));
        out.write(&file, &crate::plot::lines(&format!("PSNR over time, {motion_name}"), "iteration", "PSNR dB", &series))?;
        let _ = writeln!(out.report, "\n![quality {motion_name}]({file})\n");
    }
    out.write("quality.csv", &quality_csv)?;
    out.json.insert("quality".into(), serde_json::Value::Object(quality_json));

    let _ = writeln!(
        out.report,
        "\n## Not measured yet\n\nTree adaptation after sudden and gradual shifts (Table 5.8), framed against frameless at equal sample budgets, the accuracy/time Pareto front, FLIP, workgroup- and subgroup-size sweeps.\n"
    );
    if progress {
        eprintln!();
    }
    let trace = serde_json::json!({"traceEvents": out.trace, "displayTimeUnit": "ms", "otherData": {"note": "GPU time of each kernel, laid end to end per configuration"}});
    let trace_text = serde_json::to_string(&trace).map_err(|e| Error::Output(e.to_string()))?;
    out.write("trace.json", &trace_text)?;
    let results = serde_json::json!({"suite": format!("{:?}", options.suite), "device": ctx.info().name, "width": plan.width, "height": plan.height, "iterations": plan.iterations, "warmup_iterations": plan.warmup, "experiments": out.json});
    let results_text = serde_json::to_string_pretty(&results).map_err(|e| Error::Output(e.to_string()))?;
    out.write("results.json", &results_text)?;
    let report = out.report.clone();
    out.write("report.md", &report)?;
    Ok(Written { report: options.out.join("report.md"), files: out.files })
}
