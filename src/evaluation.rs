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
use crate::tree::{HitStates, HitTest};
use crate::transfer::TransferFunction;
use crate::volume::{Volume, VolumeSpec};
use crate::Error;

pub use crate::settings::Suite;

impl Suite {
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
    /// Only these experiments (names of `EXPERIMENTS`); all when empty.
    pub only: Vec<String>,
    /// Progress on stderr.
    pub progress: ProgressStyle,
}

struct Plan {
    width: u32,
    height: u32,
    warmup: u32,
    iterations: u32,
    quality_iterations: u32,
    /// SSIM and FLIP (seconds an image on the CPU at the thesis' size) every this many
    /// iterations of a long quality window; PSNR every iteration.
    perceptual_every: u32,
    /// Adaptation: the shift happens here and is watched this long.
    shift_at: u32,
    observe: u32,
}

impl Plan {
    fn of(options: &EvaluationOptions) -> Plan {
        let (width, height, warmup, iterations, quality_iterations, perceptual_every) = match options.suite {
            Suite::Quick => (192, 144, 5, 15, 30, 1),
            Suite::Thesis => (1024, 768, 10, 1000, 200, 10),
        };
        let (width, height) = options.size.unwrap_or((width, height));
        let iterations = options.iterations.unwrap_or(iterations).max(2);
        let (shift_at, observe) = match options.suite {
            Suite::Quick => (40, 80),
            Suite::Thesis => (100, 300),
        };
        Plan { width, height, warmup, iterations, quality_iterations, perceptual_every, shift_at, observe }
    }

    /// The defaults at the plan's size; small images get fewer leaves (at least 2 pixels each).
    fn settings(&self) -> FramelessSettings {
        let defaults = FramelessSettings::default();
        let leaves = defaults.leaves.min((self.width * self.height / 2).max(1));
        FramelessSettings { raycast: RaycastSettings { width: self.width, height: self.height, ..RaycastSettings::default() }, leaves, ..defaults }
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
        let renderer = FramelessRenderer::new(ctx, run.volume.clone(), run.tf, run.settings.clone())?;
        // SIMD utilisation is reported at a width: refuse one the device does not deliver.
        if run.settings.coherence {
            renderer.subgroup_layout().require_delivered()?;
        }
        renderers.push(renderer);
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

/// The scene-declared effects one at a time on top of `base`: (label, the stage that pays for
/// it, settings). The first is `base` itself, to measure the noise floor.
pub fn effects(base: &FramelessSettings) -> Vec<(&'static str, &'static str, FramelessSettings)> {
    vec![
        ("none (the plain scene again)", "sample", base.clone()),
        ("shading", "sample", FramelessSettings { variant: RaycastVariant { shading: true, ..base.variant }, ..base.clone() }),
        ("deep buffer depth 4 (ring)", "sample", FramelessSettings { depth: 4, ..base.clone() }),
        ("gradients", "gradients", FramelessSettings { gradients: true, ..base.clone() }),
        ("per-leaf sample counts", "sample", FramelessSettings { sample_counts: true, ..base.clone() }),
        ("SIMD utilisation counting", "sample", FramelessSettings { coherence: true, ..base.clone() }),
        ("jitter 0.5", "sample", FramelessSettings { raycast: RaycastSettings { jitter: 0.5, ..base.raycast.clone() }, ..base.clone() }),
        ("hit filter", "hit", FramelessSettings { reconstruction: Reconstruction { filter: Filter::Raw, hit: true }, ..base.clone() }),
        ("hit filter: the leaf map it reads", "leaf_map", FramelessSettings { reconstruction: Reconstruction { filter: Filter::Raw, hit: true }, ..base.clone() }),
        ("temporal score term (weight 8; needs gradients)", "assess", FramelessSettings { temporal: 8.0, ..base.clone() }),
    ]
}

/// The filters whose times the thesis' Tables 5.6 and 5.7 compare (Dayal's over depth 4).
pub const TIMED_FILTERS: [Filter; 5] = [Filter::Raw, Filter::Gauss { radius: 3, sigma: 1.5 }, Filter::AdaptiveGauss, Filter::Age { k: 5 }, Filter::Dayal { weighting: AgeWeighting::Exp, tube: false }];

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
    progress: Progress,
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

/// The experiments in the order a run takes them; `--only` picks some of them by these names.
pub const EXPERIMENTS: [&str; 10] = ["phases", "ratios", "distributions", "workgroups", "effects", "filters", "quality", "adaptation", "equal_budget", "pareto"];

/// Checks experiment names against `EXPERIMENTS`.
pub fn check_experiments(names: &[String]) -> Result<(), Error> {
    match names.iter().find(|n| !EXPERIMENTS.contains(&n.as_str())) {
        Some(unknown) => Err(Error::Settings(format!("unknown experiment '{unknown}': use {}", EXPERIMENTS.join(", ")))),
        None => Ok(()),
    }
}

/// How a run shows its progress on stderr.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressStyle {
    Off,
    /// A bar redrawn in place, for a terminal.
    Bar,
    /// A line at every whole percent, for a log file.
    Lines,
}

/// One tick per interleaved iteration of an experiment.
struct Progress {
    style: ProgressStyle,
    done: u64,
    total: u64,
    percent: u64,
}

impl Progress {
    fn tick(&mut self) {
        self.done += 1;
        let total = self.total.max(1);
        match self.style {
            ProgressStyle::Off => {}
            ProgressStyle::Bar => {
                let filled = (self.done * 40 / total).min(40) as usize;
                eprint!("\rframeless bench [{}{}] {}/{total}", "#".repeat(filled), " ".repeat(40 - filled), self.done);
            }
            ProgressStyle::Lines => {
                let percent = self.done * 100 / total;
                if percent > self.percent {
                    self.percent = percent;
                    eprintln!("frameless bench: {percent}% ({}/{total})", self.done);
                }
            }
        }
    }
}

/// What every experiment reads.
struct Setup<'a> {
    ctx: &'a Context,
    plan: Plan,
    volumes: Vec<(String, Volume)>,
    bone: TransferFunction,
    base: FramelessSettings,
}

impl Setup<'_> {
    /// The data set the single-volume experiments use.
    fn first(&self) -> (&str, &Volume) {
        (&self.volumes[0].0, &self.volumes[0].1)
    }

    fn run<'s>(&'s self, label: String, volume: &'s Volume, settings: FramelessSettings, motion: Motion) -> Run<'s> {
        Run { label, volume, tf: &self.bone, settings, motion }
    }

    fn measure(&self, runs: &[Run], out: &mut Output) -> Result<Vec<Measured>, Error> {
        measure(self.ctx, runs, self.plan.warmup, self.plan.iterations, || out.progress.tick())
    }

    /// Progress ticks the experiment takes.
    fn ticks(&self, experiment: &str) -> u64 {
        let n = (self.plan.warmup + self.plan.iterations) as u64;
        let volumes = self.volumes.len() as u64;
        let quality = self.plan.quality_iterations as u64;
        match experiment {
            "phases" | "filters" => n * volumes,
            "quality" => 3 * quality,
            "adaptation" => 2 * (self.plan.shift_at + self.plan.observe) as u64,
            "equal_budget" => quality,
            "pareto" => PARETO_KNOBS as u64 * quality,
            _ => n,
        }
    }
}

type Experiment = fn(&Setup, &mut Output) -> Result<(), Error>;

fn experiment(name: &str) -> Experiment {
    match name {
        "phases" => phases,
        "ratios" => ratios,
        "distributions" => distributions,
        "workgroups" => workgroups,
        "effects" => effects_on_and_off,
        "filters" => filter_times,
        "quality" => quality_over_time,
        "adaptation" => adaptation,
        "equal_budget" => equal_budget,
        _ => pareto,
    }
}

/// Runs the suite (or the experiments of `options.only`) and writes `report.md`, the plots,
/// `*.csv`, `results.json` and `trace.json` into `options.out`.
pub fn run(ctx: &Context, options: &EvaluationOptions) -> Result<Written, Error> {
    check_experiments(&options.only)?;
    let chosen: Vec<&str> = EXPERIMENTS.iter().copied().filter(|e| options.only.is_empty() || options.only.iter().any(|o| o == e)).collect();
    let plan = Plan::of(options);
    std::fs::create_dir_all(&options.out).map_err(|e| Error::Output(format!("{}: {e}", options.out.display())))?;
    let mut volumes = Vec::new();
    for spec in &options.volumes {
        let parsed = VolumeSpec::parse(spec, None)?;
        parsed.check_fits_before_load(ctx.info().max_image_dimension_3d, ctx.info().device_local_heap_bytes)?;
        volumes.push((spec.clone(), parsed.load()?));
    }
    if volumes.is_empty() {
        return Err(Error::Settings("no volume to measure".into()));
    }
    let base = plan.settings();
    let setup = Setup { ctx, plan, volumes, bone: TransferFunction::from_spec("bone")?, base };
    let total = chosen.iter().map(|e| setup.ticks(e)).sum();
    let progress = Progress { style: options.progress, done: 0, total, percent: 0 };
    let mut out = Output { dir: options.out.clone(), report: String::new(), json: serde_json::Map::new(), files: Vec::new(), trace: Vec::new(), trace_threads: 0, progress };

    let plan = &setup.plan;
    let which = if options.only.is_empty() { String::new() } else { format!(" Experiments: {}.", chosen.join(", ")) };
    let _ = writeln!(
        out.report,
        "# frameless bench ({:?} suite)\n\nDevice: {} ({}). Image {}x{}, {} samples per iteration (ratio {}), {} leaves, coherent sampling and raw reconstruction unless a table says otherwise. {} iterations per configuration after {} warm-up; GPU timestamps in ms as mean ± sigma (min, n). Configurations within a table ran side by side.{which}\n",
        options.suite,
        ctx.info().name,
        ctx.info().driver_info,
        plan.width,
        plan.height,
        setup.base.samples_per_iteration(),
        setup.base.ratio,
        setup.base.leaves,
        plan.iterations,
        plan.warmup
    );
    for name in &chosen {
        experiment(name)(&setup, &mut out)?;
    }
    if out.progress.style == ProgressStyle::Bar {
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

/// 5.1.1/5.1.2: phase times per data set and motion (Tables 5.1-5.3), shares (Figure 5.1).
fn phases(s: &Setup, out: &mut Output) -> Result<(), Error> {
    // Shifting back and forth (0.002 world units per iteration), so that the volume stays in
    // view over the thesis' 1000 iterations.
    let motions = [("static", Motion::Static), ("rotating", Motion::Rotate(1.0, glam::DVec3::Y)), ("shifting", Motion::Sway(0.1, 0.0, 200))];
    let stage_names = ["sample", "reconstruct", "assess", "sort", "condition", "split_merge"];
    let _ = writeln!(out.report, "## Phase times (thesis Tables 5.1-5.3, Figure 5.1)\n");
    let _ = writeln!(out.report, "| data set | motion | {} | iteration | tree stages / iteration | sort / iteration |", stage_names.join(" | "));
    let _ = writeln!(out.report, "|---|---|{}---|---|---|", "---|".repeat(stage_names.len()));
    let mut all_phases = Vec::new();
    for (spec, volume) in &s.volumes {
        let runs: Vec<Run> = motions.iter().map(|(name, motion)| s.run(format!("{spec} {name}"), volume, s.base.clone(), *motion)).collect();
        let measured = s.measure(&runs, out)?;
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
    Ok(())
}

/// Weights of the temporal score term the quality experiment runs (with the raw filter).
pub const QUALITY_TEMPORAL: [f32; 2] = [32.0, 256.0];

/// 5.1.3: samples against sampling time at several ratios (Table 5.4).
fn ratios(s: &Setup, out: &mut Output) -> Result<(), Error> {
    let (spec, volume) = s.first();
    let ratios = [0.25, 0.5, 0.75, 1.0];
    let runs: Vec<Run> = ratios.iter().map(|&ratio| s.run(format!("ratio {ratio}"), volume, FramelessSettings { ratio, ..s.base.clone() }, Motion::Static)).collect();
    let measured = s.measure(&runs, out)?;
    out.trace("ratios", &measured);
    let _ = writeln!(out.report, "## Samples against sampling time, {spec} (thesis Table 5.4)\n\n| ratio | samples | sample | µs per 1000 samples |\n|---|---|---|---|");
    for (run, m) in runs.iter().zip(&measured) {
        let samples = run.settings.samples_per_iteration();
        let _ = writeln!(out.report, "| {} | {samples} | {} | {:.2} |", run.settings.ratio, cell(m.stage("sample")), 1e6 * m.stage("sample").mean / samples as f64);
    }
    out.write("ratios.csv", &csv_of_times(&measured))?;
    out.json.insert("ratios".into(), json_of_times(&measured));
    Ok(())
}

/// 5.1.3: the sampling distributions with their exact SIMD utilisation (Table 5.5).
fn distributions(s: &Setup, out: &mut Output) -> Result<(), Error> {
    let (spec, volume) = s.first();
    let distributions = [Distribution::Coherent, Distribution::Tiles, Distribution::Random];
    let runs: Vec<Run> = distributions.iter().map(|&distribution| s.run(distribution.name().into(), volume, FramelessSettings { distribution, coherence: true, ..s.base.clone() }, Motion::Static)).collect();
    let measured = s.measure(&runs, out)?;
    let _ = writeln!(
        out.report,
        "\n## Sampling distributions and SIMD utilisation, {spec} (thesis Table 5.5)\n\nUtilisation is counted by the sampling kernel, not inferred from time: the sum of all lanes' ray steps over the sum, per subgroup of {} lanes, of its slowest lane's steps times the subgroup size.\n\n| distribution | sample | sample / coherent | SIMD utilisation | subgroups below 50% |\n|---|---|---|---|---|",
        s.ctx.info().subgroup_size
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
    Ok(())
}

/// Workgroup sizes (the thesis settled on 48 threads), and the subgroup sizes the device lets
/// a kernel require (VK_EXT_subgroup_size_control, core in Vulkan 1.3).
fn workgroups(s: &Setup, out: &mut Output) -> Result<(), Error> {
    let (spec, volume) = s.first();
    let info = s.ctx.info();
    let subgroup_sizes: Vec<Option<u32>> = if info.subgroup_size_control {
        (0..8).map(|k| 1u32 << k).filter(|s| (info.min_subgroup_size..=info.max_subgroup_size).contains(s)).map(Some).collect()
    } else {
        vec![None]
    };
    let mut runs = Vec::new();
    for distribution in [Distribution::Coherent, Distribution::Tiles] {
        for &subgroup_size in &subgroup_sizes {
            for workgroup in crate::sample::WORKGROUPS {
                let settings = FramelessSettings { distribution, workgroup, subgroup_size, coherence: true, ..s.base.clone() };
                let label = format!("{} {workgroup}/{}", distribution.name(), subgroup_size.unwrap_or(info.subgroup_size));
                runs.push(s.run(label, volume, settings, Motion::Static));
            }
        }
    }
    let measured = s.measure(&runs, out)?;
    out.trace("workgroups", &measured);
    let choice = if !info.subgroup_size_control {
        " but does not let kernels choose, so only its own choice is measured"
    } else if subgroup_sizes.len() == 1 {
        ", a single size"
    } else {
        ", each of which is measured"
    };
    let _ = writeln!(
        out.report,
        "## Workgroup and subgroup sizes, {spec}\n\nThe device allows subgroups of {} to {} lanes{choice}.\n\n| distribution | workgroup | subgroup | sample | SIMD utilisation |\n|---|---|---|---|---|",
        info.min_subgroup_size, info.max_subgroup_size
    );
    for (run, m) in runs.iter().zip(&measured) {
        let settings = &run.settings;
        let _ = writeln!(out.report, "| {} | {} | {} | {} | {:.3} |", settings.distribution.name(), settings.workgroup, settings.subgroup_size.unwrap_or(info.subgroup_size), cell(m.stage("sample")), m.coherence.unwrap_or_default().utilisation());
    }
    out.write("workgroups.csv", &csv_of_times(&measured))?;
    out.json.insert("workgroups".into(), json_of_times(&measured));
    Ok(())
}

/// Effects on and off (what a scene does not ask for costs nothing).
fn effects_on_and_off(s: &Setup, out: &mut Output) -> Result<(), Error> {
    let (spec, volume) = s.first();
    let rotate = Motion::Rotate(1.0, glam::DVec3::Y);
    let effects = effects(&s.base);
    let mut runs = vec![s.run("plain".into(), volume, s.base.clone(), rotate)];
    runs.extend(effects.iter().map(|(label, _, settings)| s.run(label.to_string(), volume, settings.clone(), rotate)));
    let measured = s.measure(&runs, out)?;
    out.trace("effects", &measured);
    let _ = writeln!(out.report, "\n## Effects on and off, {spec}, rotating\n\nThe first row measures the plain scene twice: its ratio is the noise floor.\n\n| effect | stage | off | on | on / off |\n|---|---|---|---|---|");
    for ((label, stage, _), m) in effects.iter().zip(&measured[1..]) {
        let (off, on) = (measured[0].stage(stage), m.stage(stage));
        let ratio = if off.mean > 0.0 { format!("{:.3}", on.mean / off.mean) } else { "not dispatched when off".into() };
        let _ = writeln!(out.report, "| {label} | {stage} | {} | {} | {ratio} |", cell(off), cell(on));
    }
    out.write("effects.csv", &csv_of_times(&measured))?;
    out.json.insert("effects".into(), json_of_times(&measured));
    Ok(())
}

/// What the filter-time tables say about their columns.
pub const FILTER_NOTE: &str = "The adaptive filters and `hit` also need the `leaf_map` stage (each pixel's leaf); the share counts it.";

/// The columns of a filter-time table after the data set and the filter.
pub const FILTER_COLUMNS: &str = "reconstruct, static | reconstruct, rotating | rotating / static | leaf_map, rotating | share of the rotating iteration";

/// A filter's cells under `FILTER_COLUMNS` from its static and its rotating run, times
/// formatted by `cell`.
pub fn filter_cells(still: &Measured, rotating: &Measured, cell: impl Fn(Summary) -> String) -> String {
    let (a, b, map) = (still.stage("reconstruct"), rotating.stage("reconstruct"), rotating.stage("leaf_map"));
    let map_cell = if map.runs > 0 { cell(map) } else { "not dispatched".into() };
    format!("{} | {} | {:.2} | {map_cell} | {:.1}%", cell(a), cell(b), b.mean / a.mean, 100.0 * (b.mean + map.mean) / rotating.iteration.mean)
}

/// 5.1.4: filter times, static and rotating (Tables 5.6, 5.7).
fn filter_times(s: &Setup, out: &mut Output) -> Result<(), Error> {
    let rotate = Motion::Rotate(1.0, glam::DVec3::Y);
    let _ = writeln!(out.report, "\n## Filter times, static and rotating (thesis Tables 5.6, 5.7)\n\n{FILTER_NOTE}\n\n| data set | filter | {FILTER_COLUMNS} |\n|---|---|---|---|---|---|---|");
    let mut all = Vec::new();
    for (spec, volume) in &s.volumes {
        let mut runs = Vec::new();
        for filter in TIMED_FILTERS {
            let settings = FramelessSettings { reconstruction: Reconstruction { filter, hit: false }, depth: if matches!(filter, Filter::Dayal { .. }) { 4 } else { 1 }, ..s.base.clone() };
            runs.push(s.run(format!("{spec} {} static", filter.name()), volume, settings.clone(), Motion::Static));
            runs.push(s.run(format!("{spec} {} rotating", filter.name()), volume, settings, rotate));
        }
        let measured = s.measure(&runs, out)?;
        out.trace("filters", &measured);
        for (filter, pair) in TIMED_FILTERS.iter().zip(measured.chunks(2)) {
            let _ = writeln!(out.report, "| {spec} | {} | {} |", filter.name(), filter_cells(&pair[0], &pair[1], cell));
        }
        all.extend(measured);
    }
    out.write("filters.csv", &csv_of_times(&all))?;
    out.json.insert("filters".into(), json_of_times(&all));
    Ok(())
}

/// The fringe compares the reference with the one this many iterations before.
const FRINGE_LAG: u32 = 4;

/// The framed references of the last iterations, by iteration.
struct References {
    kept: std::collections::VecDeque<(u32, Vec<[f32; 4]>)>,
    span: u32,
}

impl References {
    /// Keeps the references of the last `span` iterations.
    fn new(span: u32) -> References {
        References { kept: std::collections::VecDeque::new(), span }
    }

    fn push(&mut self, iteration: u32, image: Vec<[f32; 4]>) {
        self.kept.push_back((iteration, image));
        while self.kept.front().is_some_and(|(i, _)| iteration - i > self.span) {
            self.kept.pop_front();
        }
    }

    fn at(&self, iteration: u32) -> &[[f32; 4]] {
        self.kept.iter().find(|(i, _)| *i == iteration).map(|(_, image)| image.as_slice()).unwrap_or(&[])
    }

    fn newest(&self) -> &[[f32; 4]] {
        self.kept.back().map(|(_, image)| image.as_slice()).unwrap_or(&[])
    }

    /// The fringe of the newest reference (`quality::fringe` against FRINGE_LAG before).
    fn fringe(&self, iteration: u32) -> Option<Vec<bool>> {
        (iteration >= FRINGE_LAG).then(|| quality::fringe(self.at(iteration - FRINGE_LAG), self.newest()))
    }
}

/// Squared error pooled over the fringe pixels of several images.
#[derive(Clone, Copy, Debug, Default)]
struct Pooled {
    sum: f64,
    count: u64,
}

impl Pooled {
    fn add(&mut self, image: &[[f32; 4]], reference: &[[f32; 4]], mask: &[bool]) {
        let (sum, count) = quality::masked_squared_error(image, reference, mask);
        self.sum += sum;
        self.count += count;
    }

    fn psnr(&self) -> Option<f64> {
        (self.count > 0).then(|| quality::psnr_of_mse(self.sum / self.count as f64))
    }

    fn cell(&self) -> String {
        self.psnr().map_or_else(|| "no fringe".into(), |p| format!("{p:.2}"))
    }
}

/// Image quality over time against the framed reference at the same camera.
fn quality_over_time(s: &Setup, out: &mut Output) -> Result<(), Error> {
    let (spec, volume) = s.first();
    let (plan, base) = (&s.plan, &s.base);
    let quality_filters = [
        Reconstruction { filter: Filter::Raw, hit: false },
        Reconstruction { filter: Filter::Gauss { radius: 1, sigma: 0.75 }, hit: false },
        Reconstruction { filter: Filter::AdaptiveGauss, hit: false },
        Reconstruction { filter: Filter::Age { k: 5 }, hit: false },
        Reconstruction { filter: Filter::Dayal { weighting: AgeWeighting::Exp, tube: false }, hit: false },
        Reconstruction { filter: Filter::Raw, hit: true },
    ];
    // The filters with per-view hit states and the box hit test (the defaults), the hit
    // filter with the thesis' sticky states and with the matter test for comparison, and raw
    // with the temporal term in the tile score.
    let raw = Reconstruction { filter: Filter::Raw, hit: false };
    let raw_hit = Reconstruction { filter: Filter::Raw, hit: true };
    let configurations: Vec<(String, FramelessSettings)> = quality_filters
        .iter()
        .map(|&reconstruction| (reconstruction.name(), FramelessSettings { reconstruction, ..base.clone() }))
        .chain([
            ("raw+hit (sticky hit states)".to_string(), FramelessSettings { reconstruction: raw_hit, hit_states: HitStates::Sticky, ..base.clone() }),
            ("raw+hit (matter hit test)".to_string(), FramelessSettings { reconstruction: raw_hit, hit_test: HitTest::Matter, ..base.clone() }),
        ])
        .chain(QUALITY_TEMPORAL.iter().map(|&temporal| (format!("raw, temporal score {temporal}"), FramelessSettings { reconstruction: raw, temporal, ..base.clone() })))
        .collect();
    // A slow rotation, a slow shift, and a fast motion: a jump by a fifth of the volume's size
    // a third of the way through.
    let jump_at = plan.quality_iterations / 3;
    let _ = writeln!(out.report, "\n## Image quality over time, {spec} (PSNR, SSIM and FLIP against the framed image at the same camera)\n\nDeep-buffer depth 4; means over the iterations after the first 5 (which fill the empty buffer), for the jump (by a fifth of the volume's size at iteration {jump_at}) over the 10 iterations from it; SSIM and FLIP over one iteration in {} of the long windows (every one of the jump's). Fringe: the PSNR pooled over the pixels whose framed opacity changed by more than 0.1 in the last {FRINGE_LAG} iterations, the band the silhouette swept over.", plan.perceptual_every.max(1));
    let mut quality_json = serde_json::Map::new();
    let mut quality_csv = String::from("motion,filter,iteration,psnr_db,ssim,flip\n");
    // Means over the iterations after the first 5 (which fill the empty buffer), or, for the
    // jump, over the 10 from the jump on (before and long after it the image is converged).
    let motions = [
        ("rotating 2°", Motion::Rotate(2.0, glam::DVec3::Y), 5..plan.quality_iterations),
        ("shifting", Motion::Shift(0.003, 0.0015), 5..plan.quality_iterations),
        ("jumping", Motion::SuddenShift(0.2, 0.1, jump_at), jump_at..(jump_at + 10).min(plan.quality_iterations)),
    ];
    for (motion_name, motion, window) in motions {
        let (from, count) = (window.start as usize, window.len());
        // The iterations that get SSIM and FLIP: every one of a short window, every
        // `perceptual_every`-th of a long one.
        let every = if count > 50 { plan.perceptual_every.max(1) } else { 1 };
        let perceptual = |i: u32| window.contains(&i) && (i - window.start) % every == 0;
        let perceptual_iterations: Vec<u32> = window.clone().filter(|&i| perceptual(i)).collect();
        let mut framed = FramedRenderer::new(s.ctx, volume.clone(), &s.bone, base.raycast.clone(), base.variant)?;
        let mut renderers = Vec::new();
        // Every filter at the default sample ratio, and at a quarter of the pixels.
        let mut labels = Vec::new();
        for ratio in [base.ratio, 0.25] {
            for (name, settings) in &configurations {
                renderers.push(FramelessRenderer::new(s.ctx, volume.clone(), &s.bone, FramelessSettings { depth: 4, ratio, ..settings.clone() })?);
                labels.push((name.clone(), ratio));
            }
        }
        let mut series: Vec<(String, Vec<(f64, f64)>)> = labels.iter().map(|(name, ratio)| (format!("{name} @{ratio}"), Vec::new())).collect();
        let mut ssims = vec![Vec::new(); labels.len()];
        let mut flips = vec![Vec::new(); labels.len()];
        let mut fringes = vec![Pooled::default(); labels.len()];
        let mut references = References::new(FRINGE_LAG);
        for i in 0..plan.quality_iterations {
            let camera = motion.camera(&base_camera(), i);
            references.push(i, framed.render(&camera)?.colour);
            let reference = references.newest();
            let fringe = if window.contains(&i) { references.fringe(i) } else { None };
            for (k, renderer) in renderers.iter_mut().enumerate() {
                renderer.iterate(&camera)?;
                let image = renderer.image()?;
                if let Some(mask) = &fringe {
                    fringes[k].add(&image, reference, mask);
                }
                let psnr = quality::psnr(&image, reference);
                let (ssim, flip) = if perceptual(i) { (Some(quality::ssim(&image, reference, plan.width, plan.height)), Some(quality::flip(&image, reference, plan.width, plan.height))) } else { (None, None) };
                series[k].1.push((i as f64, psnr));
                ssims[k].extend(ssim);
                flips[k].extend(flip);
                let text = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v:.5}"));
                let _ = writeln!(quality_csv, "{motion_name},{},{i},{psnr:.4},{},{}", series[k].0, text(ssim), text(flip));
            }
            out.progress.tick();
        }
        let _ = writeln!(out.report, "\n| motion | filter @ sample ratio | PSNR of the mean error dB | min PSNR dB | mean SSIM | mean FLIP | final PSNR dB | fringe PSNR dB |\n|---|---|---|---|---|---|---|---|");
        for (k, (name, points)) in series.iter().enumerate() {
            // The first iterations fill the empty buffer; the means leave the first 5 out.
            let settled: Vec<f64> = points.iter().skip(from).take(count).map(|p| p.1).collect();
            let settled_ssim = &ssims[k];
            let p = Summary::of(&settled);
            // The PSNR of the mean squared error: an exact image (100 dB) does not swamp it.
            let pooled = quality::psnr_of_mse(settled.iter().map(|db| 10f64.powf(-db / 10.0)).sum::<f64>() / settled.len().max(1) as f64);
            let s = Summary::of(settled_ssim);
            let f = Summary::of(&flips[k]);
            let last = points.last().map(|p| p.1).unwrap_or(0.0);
            let _ = writeln!(out.report, "| {motion_name} | {name} | {:.2} | {:.2} | {:.4} | {:.4} | {last:.2} | {} |", pooled, p.min, s.mean, f.mean, fringes[k].cell());
            quality_json.insert(format!("{motion_name} {name}"), serde_json::json!({"psnr_db": points.iter().map(|p| p.1).collect::<Vec<_>>(), "ssim": ssims[k], "flip": flips[k], "perceptual_iterations": perceptual_iterations, "fringe_psnr_db": fringes[k].psnr()}));
        }
        let file = format!("quality_{}.svg", motion_name.split(' ').next().unwrap_or("motion"));
        // The plot shows the default ratio (all of them would crowd it); the table has both.
        let plotted: Vec<(String, Vec<(f64, f64)>)> = series.iter().zip(&labels).filter(|(_, l)| l.1 == base.ratio).map(|(s, _)| s.clone()).collect();
        out.write(&file, &crate::plot::lines(&format!("PSNR over time, {motion_name}, ratio {}", base.ratio), "iteration", "PSNR dB", &plotted))?;
        let _ = writeln!(out.report, "\n![quality {motion_name}]({file})\n");
    }
    out.write("quality.csv", &quality_csv)?;
    out.json.insert("quality".into(), serde_json::Value::Object(quality_json));
    Ok(())
}

/// Mean, over the pixels that show the volume (framed opacity above 0.05), of the area of the
/// tile holding them: small once the tree has refined the volume, large while the volume sits
/// in tiles made for the background.
fn tile_area_over_volume(tree: &crate::tree::Tree, framed: &[[f32; 4]]) -> f64 {
    let mut area_of_pixel = vec![0u32; (tree.width * tree.height) as usize];
    for &slot in &tree.leaves {
        let b = tree.nodes[slot as usize].bounds;
        let area = (b[2] - b[0]) * (b[3] - b[1]);
        for y in b[1]..b[3] {
            area_of_pixel[(y * tree.width + b[0]) as usize..(y * tree.width + b[2]) as usize].fill(area);
        }
    }
    let (mut sum, mut count) = (0.0, 0u64);
    for (area, colour) in area_of_pixel.iter().zip(framed) {
        if colour[3] > 0.05 {
            sum += *area as f64;
            count += 1;
        }
    }
    if count == 0 {
        0.0
    } else {
        sum / count as f64
    }
}

/// 5.2.2 (Table 5.8): iterations until the tree has adapted after a sudden and a gradual
/// shift, per score. Adapted: the mean tile area over the pixels that show the volume (see
/// `tile_area_over_volume`) is back within 10% of its mean over the 10 iterations before the
/// shift; counted from the end of the movement.
fn adaptation(s: &Setup, out: &mut Output) -> Result<(), Error> {
    let (ctx, plan, tf, base) = (s.ctx, &s.plan, &s.bone, &s.base);
    let (spec, volume) = s.first();
    use crate::tree::ScoreMode;
    // Each score with per-view hit states and the box hit test, the hit-check score with the
    // thesis' sticky states, with the matter test, and with the temporal term.
    let hit_check = ScoreMode::WeightedHit;
    let scores = [
        ("variance", FramelessSettings { score: ScoreMode::Variance, ..base.clone() }),
        ("weighted", FramelessSettings { score: ScoreMode::Weighted, ..base.clone() }),
        ("weighted_hit", FramelessSettings { score: hit_check, ..base.clone() }),
        ("weighted_hit (sticky hit states)", FramelessSettings { score: hit_check, hit_states: HitStates::Sticky, ..base.clone() }),
        ("weighted_hit (matter hit test)", FramelessSettings { score: hit_check, hit_test: HitTest::Matter, ..base.clone() }),
        ("weighted_hit + temporal 32", FramelessSettings { score: hit_check, temporal: 32.0, ..base.clone() }),
    ];
    let duration = 20;
    let motions = [("sudden", Motion::SuddenShift(0.25, 0.0, plan.shift_at), plan.shift_at), ("gradual", Motion::GradualShift(0.25, 0.0, plan.shift_at, duration), plan.shift_at + duration)];
    let _ = writeln!(
        out.report,
        "\n## Tree adaptation after a shift, {spec} (thesis Table 5.8)\n\nThe volume moves by a quarter of its size, suddenly at iteration {} or gradually over {duration} iterations from there. Adapted: the mean tile area over the pixels that show the volume (framed opacity above 0.05) is back within 10% of its mean over the 10 iterations before the shift, counted from the end of the movement; watched for {} iterations.\n\n| shift | score | tile area before | tile area right after | iterations to adapt |\n|---|---|---|---|---|",
        plan.shift_at, plan.observe
    );
    let mut csv = String::from("shift,score,iteration,mean_tile_area_over_volume\n");
    let mut framed = FramedRenderer::new(ctx, volume.clone(), tf, base.raycast.clone(), base.variant)?;
    for (name, motion, end) in motions {
        let mut renderers = Vec::new();
        for (_, settings) in &scores {
            renderers.push(FramelessRenderer::new(ctx, volume.clone(), tf, settings.clone())?);
        }
        let mut areas = vec![Vec::new(); scores.len()];
        // The framed image of the current camera, rendered again only when the camera moves.
        let mut shown = (base_camera(), framed.render(&base_camera())?.colour);
        for i in 0..plan.shift_at + plan.observe {
            let camera = motion.camera(&base_camera(), i);
            if shown.0 != camera {
                shown = (camera, framed.render(&camera)?.colour);
            }
            let info = &shown.1;
            for (k, renderer) in renderers.iter_mut().enumerate() {
                renderer.iterate(&camera)?;
                let area = tile_area_over_volume(&renderer.tree()?, info);
                areas[k].push(area);
                let _ = writeln!(csv, "{name},{},{i},{area:.2}", scores[k].0);
            }
            out.progress.tick();
        }
        for (k, (score, _)) in scores.iter().enumerate() {
            let before = areas[k][(plan.shift_at - 10) as usize..plan.shift_at as usize].iter().sum::<f64>() / 10.0;
            let after = areas[k][end as usize];
            let adapted = (end as usize..areas[k].len()).find(|&i| areas[k][i] <= 1.1 * before).map(|i| (i - end as usize).to_string()).unwrap_or_else(|| format!("not within {}", areas[k].len() - end as usize));
            let _ = writeln!(out.report, "| {name} | {score} | {before:.1} | {after:.1} | {adapted} |");
        }
    }
    out.write("adaptation.csv", &csv)
}

/// Framed against frameless rendering at equal sample budgets, rotating 2°/iteration: a
/// framed renderer with b samples per iteration completes a frame every 1/ratio iterations
/// and shows the last completed one; frameless renderers show their newest reconstruction.
fn equal_budget(s: &Setup, out: &mut Output) -> Result<(), Error> {
    let (ctx, plan, tf, base) = (s.ctx, &s.plan, &s.bone, &s.base);
    let (spec, volume) = s.first();
    let ratios = [0.125, 0.25, 0.5, 1.0];
    let methods: [(&str, Distribution, Reconstruction); 4] = [
        ("frameless random (Bishop), raw", Distribution::Random, Reconstruction { filter: Filter::Raw, hit: false }),
        ("adaptive, raw", Distribution::Coherent, Reconstruction { filter: Filter::Raw, hit: false }),
        ("adaptive, age", Distribution::Coherent, Reconstruction { filter: Filter::Age { k: 5 }, hit: false }),
        ("adaptive, gauss 3x3", Distribution::Coherent, Reconstruction { filter: Filter::Gauss { radius: 1, sigma: 0.75 }, hit: false }),
    ];
    let motion = Motion::Rotate(2.0, glam::DVec3::Y);
    let mut renderers = Vec::new();
    for &ratio in &ratios {
        for (_, distribution, reconstruction) in &methods {
            renderers.push(FramelessRenderer::new(ctx, volume.clone(), tf, FramelessSettings { ratio, distribution: *distribution, reconstruction: *reconstruction, ..base.clone() })?);
        }
    }
    let mut framed = FramedRenderer::new(ctx, volume.clone(), tf, base.raycast.clone(), base.variant)?;
    let frames: Vec<u32> = ratios.iter().map(|r| (1.0 / r).round() as u32).collect();
    let longest = *frames.iter().max().unwrap_or(&1);
    // The oldest frame a framed renderer shows is 2 f - 1 iterations old.
    let mut references = References::new((2 * longest).max(FRINGE_LAG));
    let mut psnr = vec![Vec::new(); ratios.len() * (methods.len() + 1)];
    let mut fringes = vec![Pooled::default(); ratios.len() * (methods.len() + 1)];
    for i in 0..plan.quality_iterations {
        let camera = motion.camera(&base_camera(), i);
        references.push(i, framed.render(&camera)?.colour);
        let reference = references.newest();
        let measured = i >= 2 * longest;
        let fringe = if measured { references.fringe(i) } else { None };
        let mut score = |k: usize, image: &[[f32; 4]]| {
            psnr[k].push(quality::psnr(image, reference));
            if let Some(mask) = &fringe {
                fringes[k].add(image, reference, mask);
            }
        };
        for (b, &f) in frames.iter().enumerate() {
            // The frame started at iteration f * (k - 1) is complete and shown during [f k, f (k + 1)).
            if measured {
                score(b * (methods.len() + 1), references.at((f * (i / f)).saturating_sub(f)));
            }
            for m in 0..methods.len() {
                let renderer = &mut renderers[b * methods.len() + m];
                renderer.iterate(&camera)?;
                if measured {
                    score(b * (methods.len() + 1) + 1 + m, &renderer.image()?);
                }
            }
        }
        out.progress.tick();
    }
    let mut names = vec!["framed (last complete frame)".to_string()];
    names.extend(methods.iter().map(|m| m.0.to_string()));
    let _ = writeln!(
        out.report,
        "\n## Framed against frameless at equal sample budgets, {spec}, rotating 2°/iteration\n\nMean PSNR (dB) against the framed image at the current camera, after {} iterations of warm-up. A framed renderer at ratio r completes a frame every 1/r iterations and shows the last complete one.\n\n| method | {} | lowest ratio reaching framed rendering's PSNR at ratio 1 |\n|---|{}---|",
        2 * longest,
        ratios.iter().map(|r| format!("ratio {r}")).collect::<Vec<_>>().join(" | "),
        "---|".repeat(ratios.len())
    );
    let mean = |v: &Vec<f64>| Summary::of(v).mean;
    let target = mean(&psnr[(ratios.len() - 1) * (methods.len() + 1)]);
    let mut csv = String::from("method,ratio,mean_psnr_db,fringe_psnr_db\n");
    let mut fringe_table = String::new();
    for (m, name) in names.iter().enumerate() {
        let values: Vec<f64> = (0..ratios.len()).map(|b| mean(&psnr[b * (methods.len() + 1) + m])).collect();
        let fringe: Vec<&Pooled> = (0..ratios.len()).map(|b| &fringes[b * (methods.len() + 1) + m]).collect();
        let reaches = ratios.iter().zip(&values).find(|(_, v)| **v >= target).map(|(r, _)| r.to_string()).unwrap_or_else(|| "none measured".into());
        let _ = writeln!(out.report, "| {name} | {} | {reaches} |", values.iter().map(|v| format!("{v:.2}")).collect::<Vec<_>>().join(" | "));
        let _ = writeln!(fringe_table, "| {name} | {} |", fringe.iter().map(|p| p.cell()).collect::<Vec<_>>().join(" | "));
        for ((r, v), p) in ratios.iter().zip(&values).zip(&fringe) {
            let _ = writeln!(csv, "{name},{r},{v:.4},{}", p.psnr().map_or_else(String::new, |p| format!("{p:.4}")));
        }
    }
    let _ = writeln!(
        out.report,
        "\nAt the fringe (PSNR pooled over the pixels whose framed opacity changed by more than 0.1 in the last {FRINGE_LAG} iterations):\n\n| method | {} |\n|---|{}\n{fringe_table}",
        ratios.iter().map(|r| format!("ratio {r}")).collect::<Vec<_>>().join(" | "),
        "---|".repeat(ratios.len())
    );
    out.write("equal_budget.csv", &csv)
}

const PARETO_KNOBS: usize = 13;

/// What accuracy costs in time: GPU time per displayed image against the error of the image
/// (against a framed reference at half the step), rotating 2°/iteration, one knob changed at
/// a time from the default; the Pareto front and its knee (the point farthest from the
/// line through the front's ends, in normalized coordinates).
fn pareto(s: &Setup, out: &mut Output) -> Result<(), Error> {
    let (ctx, plan, tf, base) = (s.ctx, &s.plan, &s.bone, &s.base);
    let (spec, volume) = s.first();
    let with_step = |step: f64| FramelessSettings { raycast: RaycastSettings { step_voxels: step, ..base.raycast.clone() }, ..base.clone() };
    let knobs: [(&str, FramelessSettings); PARETO_KNOBS] = [
        ("default", base.clone()),
        ("step 0.5", with_step(0.5)),
        ("step 2", with_step(2.0)),
        ("ratio 0.25", FramelessSettings { ratio: 0.25, ..base.clone() }),
        ("ratio 0.5", FramelessSettings { ratio: 0.5, ..base.clone() }),
        ("ratio 1.5", FramelessSettings { ratio: 1.5, ..base.clone() }),
        ("depth 4 + dayal", FramelessSettings { depth: 4, reconstruction: Reconstruction { filter: Filter::Dayal { weighting: AgeWeighting::Exp, tube: false }, hit: false }, ..base.clone() }),
        ("age filter", FramelessSettings { reconstruction: Reconstruction { filter: Filter::Age { k: 5 }, hit: false }, ..base.clone() }),
        ("gauss 7x7", FramelessSettings { reconstruction: Reconstruction { filter: Filter::Gauss { radius: 3, sigma: 1.5 }, hit: false }, ..base.clone() }),
        ("jitter 0.5", FramelessSettings { raycast: RaycastSettings { jitter: 0.5, ..base.raycast.clone() }, ..base.clone() }),
        ("a quarter of the leaves", FramelessSettings { leaves: (base.leaves / 4).max(1), ..base.clone() }),
        ("4x the leaves", FramelessSettings { leaves: (base.leaves * 4).min(base.pixels() / 2).max(1), ..base.clone() }),
        ("f16 deep buffer", FramelessSettings { half_colour: true, ..base.clone() }),
    ];
    let motion = Motion::Rotate(2.0, glam::DVec3::Y);
    let mut reference = FramedRenderer::new(ctx, volume.clone(), tf, RaycastSettings { step_voxels: 0.5, ..base.raycast.clone() }, base.variant)?;
    let mut renderers = Vec::new();
    for (_, settings) in &knobs {
        renderers.push(FramelessRenderer::new(ctx, volume.clone(), tf, settings.clone())?);
    }
    let mut time = vec![Vec::new(); knobs.len()];
    let mut error = vec![Vec::new(); knobs.len()];
    for i in 0..plan.quality_iterations {
        let camera = motion.camera(&base_camera(), i);
        let truth = reference.render(&camera)?.colour;
        for (k, renderer) in renderers.iter_mut().enumerate() {
            let times = renderer.iterate(&camera)?;
            if i >= 5 {
                time[k].push(times.scopes.iter().map(|(_, ns)| ns / 1e6).sum::<f64>());
                error[k].push(quality::mse(&renderer.image()?, &truth));
            }
            out.progress.tick();
        }
    }
    let points: Vec<(f64, f64)> = (0..knobs.len()).map(|k| (Summary::of(&time[k]).mean, Summary::of(&error[k]).mean)).collect();
    let front: Vec<usize> = (0..points.len()).filter(|&a| !(0..points.len()).any(|b| b != a && points[b].0 <= points[a].0 && points[b].1 <= points[a].1 && (points[b].0 < points[a].0 || points[b].1 < points[a].1))).collect();
    let mut sorted_front = front.clone();
    sorted_front.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0));
    let knee = knee_of(&sorted_front.iter().map(|&k| points[k]).collect::<Vec<_>>()).map(|i| sorted_front[i]);
    let _ = writeln!(out.report, "\n## What accuracy costs in time, {spec}, rotating 2°/iteration\n\nGPU time of an iteration (one displayed image) against the mean squared error of the image, the reference rendered framed at half the step. One knob changed at a time from the default (coherent, ratio 0.75, {} leaves, raw, step 1).\n\n| configuration | ms per image | MSE | PSNR dB | on the Pareto front |\n|---|---|---|---|---|", base.leaves);
    let mut csv = String::from("configuration,ms_per_image,mse\n");
    for (k, (name, _)) in knobs.iter().enumerate() {
        let mark = if Some(k) == knee { "yes (knee)" } else if front.contains(&k) { "yes" } else { "" };
        let _ = writeln!(out.report, "| {name} | {:.2} | {:.3e} | {:.2} | {mark} |", points[k].0, points[k].1, -10.0 * points[k].1.max(1e-10).log10());
        let _ = writeln!(csv, "{name},{:.4},{:.6e}", points[k].0, points[k].1);
    }
    let series: Vec<(String, Vec<(f64, f64)>)> = vec![
        ("configurations".to_string(), points.iter().map(|p| (p.0, -10.0 * p.1.max(1e-10).log10())).collect()),
        ("Pareto front".to_string(), sorted_front.iter().map(|&k| (points[k].0, -10.0 * points[k].1.max(1e-10).log10())).collect()),
    ];
    out.write("pareto.svg", &crate::plot::scatter("PSNR against time per image", "ms per image", "PSNR dB", &series))?;
    let _ = writeln!(out.report, "\n![pareto](pareto.svg)\n");
    out.write("pareto.csv", &csv)
}

/// Index of the point farthest from the line through the first and last (normalized to the
/// unit square); `None` for fewer than three points.
fn knee_of(front: &[(f64, f64)]) -> Option<usize> {
    if front.len() < 3 {
        return None;
    }
    let (x0, x1) = (front[0].0, front[front.len() - 1].0);
    let (ylo, yhi) = front.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
    let norm = |p: &(f64, f64)| ((p.0 - x0) / (x1 - x0).max(1e-12), (p.1 - ylo) / (yhi - ylo).max(1e-12));
    let (a, b) = (norm(&front[0]), norm(&front[front.len() - 1]));
    let distance = |p: (f64, f64)| ((b.1 - a.1) * p.0 - (b.0 - a.0) * p.1 + b.0 * a.1 - b.1 * a.0).abs();
    (1..front.len() - 1).max_by(|&i, &j| distance(norm(&front[i])).total_cmp(&distance(norm(&front[j]))))
}
