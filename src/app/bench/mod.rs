//! `frameless bench`: the thesis' chapter-5 experiments and ours, measured with GPU
//! timestamps, written as a Markdown report with SVG plots, CSV and JSON data and a Chrome
//! trace of the kernels (`report`). One file per experiment; `Experiment` lists them in the
//! order a run takes them, and `run` dispatches each by its variant.
//!
//! Configurations that an experiment compares run side by side, an iteration of each in turn
//! (`measure`), so that drift of the machine hits them alike. Every time is mean, sigma, min
//! and the number of iterations after the warm-up.

mod adaptation;
mod budget;
mod cost_model;
mod distributions;
mod effects;
mod equal_budget;
mod equal_error;
mod equal_time;
mod filters;
mod fringe;
pub mod measure;
mod motion;
mod pareto;
mod ceiling;
mod classification;
mod defaults;
mod phases;
pub mod progress;
mod quality;
mod ratios;
mod scaling;
mod sort_first;
mod sort_last;
pub mod report;
mod subgroups;
mod workgroups;

use std::fmt::Write as _;
use std::path::PathBuf;

pub use effects::effects;
pub use equal_error::PeerFile;
pub use equal_time::{Timeline, View, DISPLAY_HZ};
pub use filters::{filter_cells, FILTER_COLUMNS, FILTER_NOTE, TIMED_FILTERS};
pub use measure::{cell, measure, Measured, Run, StageRecord};
pub use progress::{Progress, ProgressStyle};
pub use quality::QUALITY_TEMPORAL;
pub use report::{Report, Written};

use crate::data::camera::Camera;
use crate::frameless::FramelessSettings;
use crate::gpu::Context;

use crate::scene::Motion;
use crate::data::settings::choice;
pub use crate::data::settings::Suite;
use crate::data::transfer::TransferFunction;
use crate::data::volume::{Volume, VolumeSpec};
use crate::Error;

choice! {
    /// The experiments, in the order a run takes them (`--only` picks some).
    Experiment ("experiment") {
        /// Phase times per data set and motion, with their shares (thesis Tables 5.1-5.3, Figure 5.1).
        Phases = "phases",
        /// Samples against sampling time (Table 5.4).
        Ratios = "ratios",
        /// The sampling distributions with their exact SIMD utilisation (Table 5.5).
        Distributions = "distributions",
        /// Workgroup and subgroup sizes of the sampling kernel.
        Workgroups = "workgroups",
        /// The distributions at every subgroup width the device delivers, all data sets.
        Subgroups = "subgroups",
        /// The cost of each effect on and off.
        Effects = "effects",
        /// Filter times, static and rotating (Tables 5.6, 5.7).
        Filters = "filters",
        /// Image quality over time against the framed image, and at the fringe.
        Quality = "quality",
        /// Iterations until the tree has adapted after a shift (Table 5.8).
        Adaptation = "adaptation",
        /// Framed against frameless rendering at equal sample budgets.
        EqualBudget = "equal_budget",
        /// What accuracy costs in time: the Pareto front.
        Pareto = "pareto",
        /// Post-classified against pre-integrated framed images at each step: GPU time and error.
        Classification = "classification",
        /// The ray march beside the same march as a plain Rust CPU kernel: ns a sample.
        Ceiling = "ceiling",
        /// Each way of reading the table and the volume against what `auto` chooses.
        Defaults = "defaults",
        /// The time to reach a peer's error (or our default's), and the front of time against error.
        EqualError = "equal_error",
        /// Frameless against framed at equal GPU time, on a 60 Hz display, in world time.
        EqualTime = "equal_time",
        /// Whether the time budget holds: the iteration time against `--budget-ms`, static and rotating.
        Budget = "budget",
        /// The thesis' loop against predictive tiling and reprojection after the camera moves.
        Motion = "motion",
        /// Sort-first and sort-last over several devices, simulated from measured costs.
        Scaling = "scaling",
        /// Sort-last over N devices predicted from every part rendered here and a measured link.
        SortLast = "sort_last",
        /// Sort-first over N devices predicted from every rank's share run here and a measured link.
        SortFirst = "sort_first",
    }
}

impl Suite {
    /// The volumes the suite runs unless told others.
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
    /// How big the experiments are.
    pub suite: Suite,
    /// The volumes (none: the suite's).
    pub volumes: Vec<String>,
    /// The output folder.
    pub out: PathBuf,
    /// Overrides the suite's image size.
    pub size: Option<(u32, u32)>,
    /// Overrides the suite's measured iterations per configuration.
    pub iterations: Option<u32>,
    /// Only these experiments; all when empty.
    pub only: Vec<Experiment>,
    /// Progress on stderr.
    pub progress: ProgressStyle,
    /// Take up the experiments a run into the same folder with the same options finished
    /// before it was cut short, instead of running them again.
    pub resume: bool,
    /// The calibration tables equal_time's auto strategy chooses by, joined (none: the built-in
    /// one).
    pub calibration: Vec<PathBuf>,
    /// The views equal_time sees each data set from (none: all).
    pub views: Vec<View>,
    /// The peer file equal_error matches (none: our own default is the peer).
    pub peers: Option<PathBuf>,
    /// The link sort_last and sort_first predict over, as `render --distributed sort-last
    /// --measure-link` measured it (none: an assumed one, stated).
    pub link: Option<crate::distributed::composite::Link>,
    /// The cores sort_last's and sort_first's devices share on one host (none: each device its own).
    pub host_cores: Option<u32>,
}

pub(crate) struct Plan {
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) warmup: u32,
    pub(crate) iterations: u32,
    pub(crate) quality_iterations: u32,
    /// SSIM and FLIP (seconds an image on the CPU at the thesis' size) every this many
    /// iterations of a long quality window; PSNR every iteration.
    pub(crate) perceptual_every: u32,
    /// Adaptation: the shift happens here and is watched this long.
    pub(crate) shift_at: u32,
    pub(crate) observe: u32,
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
        let leaves = defaults.sampler.leaves.min((self.width * self.height / 2).max(1));
        (defaults).with(|c| { (c.image.width, c.image.height) = (self.width, self.height); c.sampler.leaves = leaves; })
    }
}


/// The camera every experiment starts from.
pub(crate) fn base_camera() -> Camera {
    let (azimuth, elevation, distance, fov) = Camera::default_orbit();
    Camera::orbit(azimuth, elevation, distance, fov)
}

/// The cameras of the experiments that measure the framed march (`classification`, `ceiling`,
/// `defaults`): the base camera turned about the vertical axis TURN_DEGREES at a time.
pub(crate) const TURNED_CAMERAS: u32 = 4;
/// See TURNED_CAMERAS.
pub(crate) const TURN_DEGREES: f64 = 37.0;

/// The TURNED_CAMERAS cameras.
pub(crate) fn turned_cameras() -> Vec<Camera> {
    (0..TURNED_CAMERAS).map(|i| crate::scene::Motion::Rotate(TURN_DEGREES, glam::DVec3::Y).camera(&base_camera(), i)).collect()
}

/// What every experiment reads.
pub(crate) struct Setup<'a> {
    pub(crate) ctx: &'a Context,
    pub(crate) suite: Suite,
    pub(crate) plan: Plan,
    pub(crate) volumes: Vec<(String, Volume)>,
    pub(crate) bone: TransferFunction,
    pub(crate) base: FramelessSettings,
    /// What equal_time's auto strategy chooses by.
    pub(crate) calibration: crate::strategy::Calibration,
    /// The views equal_time sees each data set from, in `View::ALL`'s order.
    pub(crate) views: Vec<View>,
    /// equal_error's cases from the peer file (none: the run's data sets, our default the peer).
    pub(crate) peers: Option<Vec<equal_error::Case>>,
    /// sort_last's and sort_first's link (none: `sort_last::ASSUMED_LINK`) and the cores their
    /// devices share.
    pub(crate) link: Option<crate::distributed::composite::Link>,
    pub(crate) host_cores: Option<u32>,
}

impl Setup<'_> {
    /// The data set the single-volume experiments use.
    pub(crate) fn first(&self) -> (&str, &Volume) {
        (&self.volumes[0].0, &self.volumes[0].1)
    }

    pub(crate) fn run<'s>(&'s self, label: String, volume: &'s Volume, settings: FramelessSettings, motion: Motion) -> Run<'s> {
        Run { label, volume, tf: &self.bone, settings, motion }
    }

    pub(crate) fn measure(&self, runs: &[Run], out: &mut Report) -> Result<Vec<Measured>, Error> {
        measure(self.ctx, runs, self.plan.warmup, self.plan.iterations, || out.progress.tick())
    }

    /// Progress ticks an experiment takes.
    fn ticks(&self, experiment: Experiment) -> u64 {
        let n = (self.plan.warmup + self.plan.iterations) as u64;
        let volumes = self.volumes.len() as u64;
        let quality = self.plan.quality_iterations as u64;
        match experiment {
            Experiment::Phases | Experiment::Filters => n * volumes,
            Experiment::Ratios | Experiment::Distributions | Experiment::Workgroups | Experiment::Effects => n,
            Experiment::Quality => 3 * quality,
            Experiment::Adaptation => 2 * volumes * (self.plan.shift_at + self.plan.observe) as u64,
            Experiment::EqualBudget => quality,
            Experiment::Pareto => pareto::PARETO_KNOBS as u64 * quality,
            Experiment::Classification => classification::ticks(self),
            Experiment::Ceiling => ceiling::ticks(self),
            Experiment::Defaults => defaults::ticks(self),
            Experiment::EqualError => equal_error::ticks(self),
            Experiment::Subgroups => subgroups::widths(self).len() as u64 + n * volumes,
            Experiment::EqualTime => equal_time::ticks(self),
            Experiment::Budget => budget::ticks(self),
            Experiment::Motion => motion::ticks(self),
            Experiment::Scaling => volumes * (2 * n + 1),
            Experiment::SortLast => sort_last::ticks(self),
            Experiment::SortFirst => sort_first::ticks(self),
        }
    }
}

/// Runs one experiment into the report.
fn run_experiment(experiment: Experiment, setup: &Setup, out: &mut Report) -> Result<(), Error> {
    match experiment {
        Experiment::Phases => phases::phases(setup, out),
        Experiment::Ratios => ratios::ratios(setup, out),
        Experiment::Distributions => distributions::distributions(setup, out),
        Experiment::Workgroups => workgroups::workgroups(setup, out),
        Experiment::Effects => effects::effects_on_and_off(setup, out),
        Experiment::Filters => filters::filter_times(setup, out),
        Experiment::Quality => quality::quality_over_time(setup, out),
        Experiment::Adaptation => adaptation::adaptation(setup, out),
        Experiment::EqualBudget => equal_budget::equal_budget(setup, out),
        Experiment::Pareto => pareto::pareto(setup, out),
        Experiment::Classification => classification::classification(setup, out),
        Experiment::Ceiling => ceiling::ceiling(setup, out),
        Experiment::Defaults => defaults::defaults(setup, out),
        Experiment::EqualError => equal_error::equal_error(setup, out),
        Experiment::Subgroups => subgroups::subgroups(setup, out),
        Experiment::EqualTime => equal_time::equal_time(setup, out),
        Experiment::Budget => budget::budget(setup, out),
        Experiment::Motion => motion::motion(setup, out),
        Experiment::Scaling => scaling::scaling(setup, out),
        Experiment::SortLast => sort_last::sort_last(setup, out),
        Experiment::SortFirst => sort_first::sort_first(setup, out),
    }
}

/// Runs the suite (or the experiments of `options.only`) and writes `report.md`, the plots,
/// `*.csv`, `results.json` and `trace.json` into `options.out`. Each finished experiment is
/// checkpointed there, so that a run cut short (Ctrl-C, killed) keeps it, and
/// `options.resume` takes it up.
pub fn run(ctx: &Context, options: &EvaluationOptions) -> Result<Written, Error> {
    let chosen: Vec<Experiment> = Experiment::ALL.iter().copied().filter(|e| options.only.is_empty() || options.only.contains(e)).collect();
    let plan = Plan::of(options);
    let mut volumes = Vec::new();
    for spec in &options.volumes {
        let parsed = VolumeSpec::parse(spec, None)?;
        parsed.check_fits_before_load(ctx.info().max_image_dimension_3d, ctx.info().device_local_heap_bytes, false)?;
        volumes.push((spec.clone(), parsed.load()?.oriented(crate::data::settings::Orientation::Anatomical)));
    }
    if volumes.is_empty() {
        return Err(Error::Settings("no volume to measure".into()));
    }
    let base = plan.settings();
    let calibration = match options.calibration.as_slice() {
        [] => crate::strategy::Calibration::builtin()?,
        paths => crate::strategy::Calibration::joined(paths.iter().map(|p| crate::strategy::Calibration::load(p)).collect::<Result<_, _>>()?)?,
    };
    let views = if options.views.is_empty() { View::ALL.to_vec() } else { View::ALL.iter().copied().filter(|v| options.views.contains(v)).collect() };
    // The peer file's cases, read only when equal_error runs.
    let peers = match &options.peers {
        Some(path) if chosen.contains(&Experiment::EqualError) => Some(equal_error::cases_of(&PeerFile::load(path)?, ctx)?),
        Some(_) => return Err(Error::Settings("a peer file (--peer) is for the equal_error experiment, which this run does not take".into())),
        None => None,
    };
    if options.link.is_some() && !chosen.iter().any(|e| matches!(e, Experiment::SortLast | Experiment::SortFirst | Experiment::Scaling)) {
        return Err(Error::Settings("a link (--link) is for the sort_last, sort_first and scaling experiments, which this run does not take".into()));
    }
    if options.host_cores.is_some() && !chosen.iter().any(|e| matches!(e, Experiment::SortLast | Experiment::SortFirst)) {
        return Err(Error::Settings("host cores (--host-cores) are for the sort_last and sort_first experiments, which this run does not take".into()));
    }
    let setup = Setup { ctx, suite: options.suite, plan, volumes, bone: TransferFunction::from_spec("bone")?, base, calibration, views, peers, link: options.link, host_cores: options.host_cores };
    // What the results depend on: a checkpoint of another run is never taken up.
    let key = serde_json::json!({
        "suite": options.suite.name(), "volumes": options.volumes, "size": [setup.plan.width, setup.plan.height],
        "iterations": setup.plan.iterations, "device": ctx.info().name, "version": env!("CARGO_PKG_VERSION"), "calibration": setup.calibration.source,
        "views": setup.views.iter().map(|v| v.name()).collect::<Vec<_>>(), "peers": options.peers, "link": options.link, "host_cores": options.host_cores,
    });
    let total = chosen.iter().map(|&e| setup.ticks(e)).sum();
    let mut out = Report::new(&options.out, Progress::new(options.progress, "frameless bench", total))?;
    if !options.resume {
        let _ = std::fs::remove_dir_all(options.out.join(report::CHECKPOINTS));
    }

    let plan = &setup.plan;
    let which = if options.only.is_empty() { String::new() } else { format!(" Experiments: {}.", chosen.iter().map(|e| e.name()).collect::<Vec<_>>().join(", ")) };
    let _ = writeln!(
        out.report,
        "# frameless bench ({} suite)\n\nDevice: {} ({}). Image {}x{}, {} samples per iteration (ratio {}), {} leaves, coherent sampling and raw reconstruction unless a table says otherwise. {} iterations per configuration after {} warm-up; GPU timestamps in ms as mean ± sigma (min, n). Configurations within a table ran side by side.{which}\n",
        options.suite,
        ctx.info().name,
        ctx.info().driver_info,
        plan.width,
        plan.height,
        setup.base.samples_per_iteration(),
        setup.base.sampler.ratio,
        setup.base.sampler.leaves,
        plan.iterations,
        plan.warmup
    );
    for &experiment in &chosen {
        if options.resume && out.resume(experiment.name(), &key) {
            for _ in 0..setup.ticks(experiment) {
                out.progress.tick();
            }
            eprintln!("frameless bench: {} taken up from its checkpoint", experiment.name());
            continue;
        }
        let mark = out.mark();
        run_experiment(experiment, &setup, &mut out)?;
        out.checkpoint(experiment.name(), &key, &mark)?;
    }
    let header = serde_json::json!({"suite": options.suite.name(), "device": ctx.info().name, "width": plan.width, "height": plan.height, "iterations": plan.iterations, "warmup_iterations": plan.warmup});
    out.finish(Some(header))
}
