//! `equal_time`: what the user sees, at equal GPU time. The camera moves in world time; every
//! method works back to back, each image starting where the last one ended and costing its
//! measured GPU time (the timestamps), so a slow method sees the camera move further while it
//! works. A framed frame uses the camera at its start and is shown from its completion until
//! the next one completes; a frameless iteration likewise (`Timeline`). The display, 60 Hz,
//! shows at each instant the newest image completed by then, scored against the exact framed
//! image at that instant's camera: PSNR, FLIP, and PSNR at the fringe (the band the
//! silhouette swept over). The scene is one where the question is not trivial: the volume
//! fills the view and the frameless budgets are well below the pixel count. Every image's
//! start and GPU time are written to `equal_time_times.csv`, so a run can be replayed.

use std::fmt::Write as _;

use super::report::{Csv, Report};
use super::Setup;
use crate::data::camera::Camera;
use crate::frameless::FramelessRenderer;
use crate::measure::quality;
use crate::frameless::reconstruct::{Filter, Reconstruction};
use crate::data::settings::Allocation;
use crate::framed::render::FramedRenderer;
use crate::frameless::sample::Distribution;
use crate::scene::Motion;
use crate::measure::stats::Summary;
use crate::Error;

/// Display refresh rate, Hz.
pub const DISPLAY_HZ: f64 = 60.0;

/// The fringe compares a display instant's reference with the one this many instants before.
const FRINGE_LAG: usize = 4;

/// The scored window holds at least this many framed frames (measured at the first camera),
/// and scoring starts no earlier than the first framed image can be on screen: on a slow
/// device the suite's seconds would otherwise score one or two framed images.
const FRAMED_FRAMES: f64 = 5.0;

/// When each image of one method is on screen: images run back to back, image k from
/// `starts[k]` to `ends[k]` (seconds), its camera the one at `starts[k]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timeline {
    /// When each image starts, s.
    pub starts: Vec<f64>,
    /// When each image is complete, s.
    pub ends: Vec<f64>,
}

impl Timeline {
    /// Images that take `durations` seconds each, the first starting at 0.
    pub fn back_to_back(durations: &[f64]) -> Timeline {
        let mut timeline = Timeline::default();
        let mut t = 0.0;
        for &d in durations {
            timeline.starts.push(t);
            t += d;
            timeline.ends.push(t);
        }
        timeline
    }

    /// The image on screen at `t`: the newest completed at or before it (none before the first).
    pub fn shown(&self, t: f64) -> Option<usize> {
        self.ends.iter().rposition(|&end| end <= t)
    }
}

/// One method's renderer.
enum Renderer {
    Framed(Box<FramedRenderer>),
    /// Framed with VTK's interactive policy: the image sample distance of each frame chosen
    /// from the last frame's time to hold a desired time (`VtkPolicy`).
    FramedVtk(Box<FramedRenderer>, VtkPolicy),
    Frameless(Box<FramelessRenderer>),
}

/// VTK's rule for the image sample distance of an interactive render, as
/// `vtkFixedPointVolumeRayCastMapper` applies it with `AutoAdjustSampleDistances` on
/// (`ComputeRequiredImageSampleDistance`, `StoreRenderTime`): with no frame timed yet, half the
/// maximum distance where the desired time is at most 10 s, the minimum otherwise; after a frame
/// of time t made at distance d, d x sqrt(t / desired), clamped to [minimum, maximum] (VTK's
/// defaults 1 and 10). (VTK stores t x d^2 and divides d^2 out again when it computes; the
/// sample distance along the ray stays the same here, so its 0.66 correction is 1.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VtkPolicy {
    /// The desired time of a frame, ms.
    pub desired_ms: f64,
    /// The distance of the next frame.
    pub distance: f64,
    /// The last frame's time, ms (none before the first).
    pub last_ms: Option<f64>,
}

impl VtkPolicy {
    /// VTK's MinimumImageSampleDistance and MaximumImageSampleDistance defaults.
    pub const RANGE: (f64, f64) = (1.0, 10.0);

    /// A policy holding `desired_ms`, no frame timed yet.
    pub fn new(desired_ms: f64) -> VtkPolicy {
        let (min, max) = Self::RANGE;
        let distance = if desired_ms / 1e3 > 10.0 { min } else { max / 2.0 };
        VtkPolicy { desired_ms, distance, last_ms: None }
    }

    /// After a frame at `self.distance` took `ms`: the distance of the next.
    pub fn after_frame(&mut self, ms: f64) {
        let (min, max) = Self::RANGE;
        if ms > 0.0 && self.desired_ms > 0.0 {
            self.distance = (self.distance * (ms / self.desired_ms).sqrt()).clamp(min, max);
        }
        self.last_ms = Some(ms);
    }
}

/// A frameless method: its time budget as a fraction of a framed frame, distribution, filter,
/// reprojection, allocation and image sample distance.
type FramelessMethod = (f64, Distribution, Reconstruction, bool, Allocation, f64);

/// What a lane runs.
#[derive(Clone, Copy, Debug)]
enum Method {
    /// Framed at an image sample distance (1: the whole frame; above: made smaller and upscaled).
    Framed(f64),
    /// Framed with VTK's policy holding this fraction of a whole framed frame's time.
    FramedVtk(f64),
    Frameless(FramelessMethod),
}

impl Method {
    fn frameless(&self) -> Option<&FramelessMethod> {
        match self {
            Method::Frameless(m) => Some(m),
            _ => None,
        }
    }
}

/// One method running on its own clock.
struct Lane {
    label: String,
    renderer: Renderer,
    /// When its images were made and are shown.
    timeline: Timeline,
    /// The images that may still be shown, by index.
    images: std::collections::VecDeque<(usize, Vec<[f32; 4]>)>,
    psnr: Vec<f64>,
    flip: Vec<f64>,
    fringe: super::fringe::Pooled,
    /// The image sample distance of each image (VTK's policy).
    distances: Vec<f64>,
}

impl Lane {
    /// Makes the next image, starting when the last one ended.
    fn make_next(&mut self, motion: &Motion, base: &Camera) -> Result<(), Error> {
        let start = self.timeline.ends.last().copied().unwrap_or(0.0);
        let index = self.timeline.starts.len();
        let camera = motion.camera_at(base, index as u32, start);
        let (seconds, image) = match &mut self.renderer {
            // The frame's ray casting (not the copy of the image to the host, which a display
            // would not make).
            Renderer::Framed(r) => {
                let frame = r.render(&camera)?;
                ((frame.times.ms("raycast") + frame.times.ms("upscale")) / 1e3, frame.colour)
            }
            Renderer::FramedVtk(r, policy) => {
                r.set_image_sample_distance(policy.distance)?;
                self.distances.push(policy.distance);
                let frame = r.render(&camera)?;
                let ms = frame.times.ms("raycast") + frame.times.ms("upscale");
                policy.after_frame(ms);
                (ms / 1e3, frame.colour)
            }
            Renderer::Frameless(r) => {
                // Its time budget sets the sample count of the next image.
                let times = r.iterate(&camera)?;
                (times.total_ms() / 1e3, r.image()?)
            }
        };
        self.timeline.starts.push(start);
        self.timeline.ends.push(start + seconds);
        self.images.push_back((index, image));
        Ok(())
    }

    /// Brings the lane to display instant `t`: makes images until one ends after `t` (so that
    /// the newest completed by then is known) and drops those no longer shown, so that the
    /// front of `images` is the one on screen (`Timeline::shown`), if any.
    fn advance_to(&mut self, t: f64, motion: &Motion, base: &Camera) -> Result<bool, Error> {
        while self.timeline.ends.last().is_none_or(|&end| end <= t) {
            self.make_next(motion, base)?;
        }
        let Some(shown) = self.timeline.shown(t) else { return Ok(false) };
        while self.images.front().is_some_and(|(index, _)| *index < shown) {
            self.images.pop_front();
        }
        Ok(true)
    }
}

/// The seconds of simulated time per motion, and from when the display is scored.
fn durations(s: &Setup) -> (f64, f64) {
    match s.suite {
        crate::data::settings::Suite::Quick => (1.0, 0.25),
        crate::data::settings::Suite::Thesis => (4.0, 0.5),
    }
}

pub(super) fn ticks(s: &Setup) -> u64 {
    let (duration, _) = durations(s);
    3 * scenes(s).len() as u64 * (duration * DISPLAY_HZ) as u64
}

/// The data sets whose close-up fills the view (the CT-like chameleon, the jet), else the first.
pub(super) fn scenes<'s>(s: &'s Setup) -> Vec<(&'s str, &'s crate::data::volume::Volume)> {
    let chosen: Vec<_> = s.volumes.iter().filter(|(spec, _)| spec.starts_with("chameleon") || spec.starts_with("jet")).map(|(a, b)| (a.as_str(), b)).collect();
    if chosen.is_empty() {
        vec![s.first()]
    } else {
        chosen
    }
}

/// The default orbit, close enough that the volume fills the image.
pub(super) fn close_up() -> Camera {
    let (azimuth, elevation, _, fov) = Camera::default_orbit();
    Camera::orbit(azimuth, elevation, 1.1, fov)
}

pub(super) fn equal_time(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let base = close_up();
    let (duration, settle) = durations(s);
    let raw = Reconstruction { filter: Filter::Raw, hit: false };
    let age = Reconstruction { filter: Filter::Age { k: 5 }, hit: false };
    let dayal = Reconstruction { filter: Filter::Dayal { weighting: crate::frameless::reconstruct::AgeWeighting::Exp, tube: false }, hit: false };
    let pull_push = Reconstruction { filter: Filter::PullPush, hit: false };
    // Frameless methods at a time budget: a fraction of a framed frame's measured time,
    // whether samples are reprojected when the camera moves, how they are shared among the
    // leaves, and the image sample distance (the loop's image made that much smaller and
    // upscaled: VTK's answer to interaction).
    let (equal, by_score) = (Allocation::Equal, Allocation::Score);
    let methods: Vec<(String, Method)> = vec![
        ("framed (a whole frame an image)".into(), Method::Framed(1.0)),
        // The strongest framed baselines: a smaller image upscaled, as VTK and ParaView show
        // while the user drags, at fixed distances and by VTK's own policy.
        ("framed, image sample distance 1.5".into(), Method::Framed(1.5)),
        ("framed, image sample distance 2".into(), Method::Framed(2.0)),
        ("framed, image sample distance 3".into(), Method::Framed(3.0)),
        ("framed, image sample distance 4".into(), Method::Framed(4.0)),
        ("framed, VTK's policy, 1/4 of a frame".into(), Method::FramedVtk(0.25)),
        ("framed, VTK's policy, 1/8 of a frame".into(), Method::FramedVtk(0.125)),
        ("frameless coherent, raw, 1/2 of a frame".into(), Method::Frameless((0.5, Distribution::Coherent, raw, false, equal, 1.0))),
        ("frameless coherent, raw, 1/4 of a frame".into(), Method::Frameless((0.25, Distribution::Coherent, raw, false, equal, 1.0))),
        ("frameless coherent, raw, 1/8 of a frame".into(), Method::Frameless((0.125, Distribution::Coherent, raw, false, equal, 1.0))),
        ("frameless coherent, raw, 1/16 of a frame".into(), Method::Frameless((0.0625, Distribution::Coherent, raw, false, equal, 1.0))),
        ("frameless coherent, raw, reprojected, 1/4 of a frame".into(), Method::Frameless((0.25, Distribution::Coherent, raw, true, equal, 1.0))),
        ("frameless coherent, raw, reprojected, 1/8 of a frame".into(), Method::Frameless((0.125, Distribution::Coherent, raw, true, equal, 1.0))),
        ("frameless coherent, raw, reprojected, 1/16 of a frame".into(), Method::Frameless((0.0625, Distribution::Coherent, raw, true, equal, 1.0))),
        ("frameless coherent by score, raw, 1/2 of a frame".into(), Method::Frameless((0.5, Distribution::Coherent, raw, false, by_score, 1.0))),
        ("frameless coherent by score, raw, 1/4 of a frame".into(), Method::Frameless((0.25, Distribution::Coherent, raw, false, by_score, 1.0))),
        ("frameless coherent by score, raw, reprojected, 1/4 of a frame".into(), Method::Frameless((0.25, Distribution::Coherent, raw, true, by_score, 1.0))),
        ("frameless coherent by score, raw, reprojected, 1/8 of a frame".into(), Method::Frameless((0.125, Distribution::Coherent, raw, true, by_score, 1.0))),
        ("frameless coherent, age, 1/4 of a frame".into(), Method::Frameless((0.25, Distribution::Coherent, age, false, equal, 1.0))),
        ("frameless coherent, age, 1/8 of a frame".into(), Method::Frameless((0.125, Distribution::Coherent, age, false, equal, 1.0))),
        ("frameless coherent, pull_push, 1/4 of a frame".into(), Method::Frameless((0.25, Distribution::Coherent, pull_push, false, equal, 1.0))),
        ("frameless coherent, pull_push, 1/8 of a frame".into(), Method::Frameless((0.125, Distribution::Coherent, pull_push, false, equal, 1.0))),
        ("frameless coherent, pull_push, 1/16 of a frame".into(), Method::Frameless((0.0625, Distribution::Coherent, pull_push, false, equal, 1.0))),
        ("frameless coherent, dayal (depth 4), 1/4 of a frame".into(), Method::Frameless((0.25, Distribution::Coherent, dayal, false, equal, 1.0))),
        ("frameless random (Bishop), raw, 1/8 of a frame".into(), Method::Frameless((0.125, Distribution::Random, raw, false, equal, 1.0))),
        ("frameless coherent, age, image sample distance 2, 1/4 of a frame".into(), Method::Frameless((0.25, Distribution::Coherent, age, false, equal, 2.0))),
        ("frameless coherent, pull_push, image sample distance 2, 1/4 of a frame".into(), Method::Frameless((0.25, Distribution::Coherent, pull_push, false, equal, 2.0))),
    ];
    let motions = |duration: f64| [("rotating 45°/s", Motion::RotateRate(45.0, glam::DVec3::Y)), ("shifting 0.2/s", Motion::ShiftRate(0.2, 0.1)), ("jumping by a fifth", Motion::Jump(0.2, 0.1, duration / 2.0))];
    let (width, height) = (s.base.image.width, s.base.image.height);
    let names: Vec<&str> = scenes(s).iter().map(|(spec, _)| *spec).collect();
    let _ = writeln!(
        out.report,
        "\n## Frameless against framed at equal GPU time, {}, the volume filling the view\n\nThe camera moves in world time; each method makes images back to back, each costing its measured GPU time, and the {DISPLAY_HZ:.0} Hz display shows the newest image completed at each instant, scored against the exact framed image of that instant's camera (PSNR of the mean error, FLIP, and PSNR at the fringe: the pixels whose framed opacity changed by more than 0.1 in the last {FRINGE_LAG} instants), from {settle} s to {duration} s, or where a framed frame takes longer, from one framed frame's time to {FRAMED_FRAMES} framed frames' (each table says its window). A framed frame uses the camera at its start. Until a method's first image completes, the screen shows the exact image of the first camera (what was on it before the motion began). {width}x{height} pixels. A frameless method's time budget is a fraction of a framed frame's GPU time measured at the first camera; its sample count follows the measured time of each iteration (`budget::SampleBudget`), tuned on 30 iterations of the first camera before the clock starts. Two frameless methods make the loop's image at image sample distance 2 (half the width and height) and upscale it bilinearly to the shown size, the `upscale` stage in their time (`sampler.image_sample_distance`, VTK's answer to interaction). The framed methods are the strongest baselines a viewer fields: the whole frame, the image made smaller at image sample distance 1.5, 2, 3 and 4 and upscaled (the `upscale` stage in their time), and VTK's own policy holding 1/4 and 1/8 of a whole frame's time (vtkFixedPointVolumeRayCastMapper with AutoAdjustSampleDistances: the first frame at half the maximum distance, then each at the last one's distance times the square root of its time over the desired time, within VTK's default 1 to 10). Time ratios: a framed method's GPU time per image over the smallest of a frameless method that shows an error no worse than its (none when no frameless method reaches it), against the whole frame and against the best framed method; at equal time: the largest lead of a frameless method over the best framed method within 10% of its GPU time per image.\n",
        names.join(", ")
    );
    let mut csv_times = Csv::new(&["volume", "motion", "method", "image", "start_s", "gpu_ms"]);
    let mut csv = Csv::new(&["volume", "motion", "method", "images_per_s", "ms_per_image", "psnr_db", "min_psnr_db", "flip", "fringe_psnr_db"]);
    let mut json = Vec::new();
    let mut summary = Vec::new();
    let mut headline = Vec::new();
    for (spec, volume) in scenes(s) {
        let mut truth = FramedRenderer::new(s.ctx, volume.clone(), &s.bone, s.base.render())?;
        // A framed frame's GPU time at the first camera (the median of 5), which the budgets divide.
        let frame_ms = Summary::of(&(0..5).map(|_| truth.render(&base).map(|f| f.times.ms("raycast"))).collect::<Result<Vec<_>, _>>()?).median;
        let frameless = |fraction: f64, distribution: Distribution, reconstruction: Reconstruction, reproject: bool, allocation: Allocation, image_sample_distance: f64| {
            // The sample count starts where a sample costs 1.5 framed rays (of the made image,
            // which has 1/distance^2 of the pixels: the ratio grows by distance^2); the budget
            // tunes it.
            let ratio = (fraction / 1.5 * image_sample_distance * image_sample_distance).clamp(0.005, 1.0);
            let depth = if matches!(reconstruction.filter, Filter::Dayal { .. }) { 4 } else { 1 };
            let settings = s.base.with(|c| { c.sampler.ratio = ratio; c.sampler.distribution = distribution; c.reconstruction = reconstruction; c.sampler.budget_ms = fraction * frame_ms; c.sampler.depth = depth; c.sampler.reproject = reproject; c.sampler.allocation = allocation; c.sampler.image_sample_distance = image_sample_distance; });
            // Leaves for the budget: about 64 samples a leaf (8 subgroup runs), at most the suite's.
            let leaves = (settings.made().samples_per_iteration() / 64).next_power_of_two().clamp(16, s.base.sampler.leaves);
            (settings).with(|c| c.sampler.leaves = leaves)
        };
        // At least FRAMED_FRAMES framed frames scored, from the first framed image on.
        let (duration, settle) = (duration.max(FRAMED_FRAMES * frame_ms / 1e3), settle.max(frame_ms / 1e3));
        for (motion_name, motion) in motions(duration) {
            let mut lanes = Vec::new();
            for (label, method) in &methods {
                // A framed image made smaller: its rays span the shown view, upscaled to it.
                let upscaled = |distance: f64| {
                    let shown = s.base.with(|c| c.sampler.image_sample_distance = distance);
                    FramedRenderer::upscaled(s.ctx, volume.clone(), &s.bone, shown.made().render(), shown.size())
                };
                let renderer = match method {
                    Method::Framed(distance) if *distance == 1.0 => Renderer::Framed(Box::new(FramedRenderer::new(s.ctx, volume.clone(), &s.bone, s.base.render())?)),
                    Method::Framed(distance) => Renderer::Framed(Box::new(upscaled(*distance)?)),
                    Method::FramedVtk(fraction) => {
                        let policy = VtkPolicy::new(fraction * frame_ms);
                        Renderer::FramedVtk(Box::new(upscaled(policy.distance)?), policy)
                    }
                    Method::Frameless((fraction, distribution, reconstruction, reproject, allocation, distance)) => {
                        let settings = frameless(*fraction, *distribution, *reconstruction, *reproject, *allocation, *distance);
                        let mut renderer = FramelessRenderer::new(s.ctx, volume.clone(), &s.bone, settings.clone())?;
                        // The budget finds its sample count on 30 iterations of the first camera
                        // before the clock starts.
                        for _ in 0..30 {
                            renderer.iterate(&base)?;
                        }
                        Renderer::Frameless(Box::new(renderer))
                    }
                };
                lanes.push(Lane { label: label.clone(), renderer, timeline: Timeline::default(), images: Default::default(), psnr: Vec::new(), flip: Vec::new(), fringe: Default::default(), distances: Vec::new() });
            }
            let still = truth.render(&base)?.colour;
            let instants = (duration * DISPLAY_HZ).round() as usize;
            // The progress counts the suite's instants (`ticks`), however long the window grew.
            let ticked = (durations(s).0 * DISPLAY_HZ).round() as usize;
            let mut references: std::collections::VecDeque<Vec<[f32; 4]>> = std::collections::VecDeque::new();
            for j in 1..=instants {
                let t = j as f64 / DISPLAY_HZ;
                let reference = truth.render(&motion.camera_at(&base, j as u32, t))?.colour;
                references.push_back(reference);
                if references.len() > FRINGE_LAG + 1 {
                    references.pop_front();
                }
                let scored = t >= settle;
                let fringe = (scored && references.len() == FRINGE_LAG + 1).then(|| quality::fringe(&references[0], &references[FRINGE_LAG]));
                let reference = &references[references.len() - 1];
                for lane in lanes.iter_mut() {
                    let on_screen = lane.advance_to(t, &motion, &base)?;
                    // Until a method's first image completes, the screen still shows what the
                    // user saw before the motion began: the exact image of the first camera.
                    let image = lane.images.front().filter(|_| on_screen).map_or(still.as_slice(), |(_, image)| image.as_slice());
                    if !scored {
                        continue;
                    }
                    let (psnr, flip) = (quality::psnr(image, reference), quality::flip(image, reference, width, height));
                    if let Some(mask) = &fringe {
                        lane.fringe.add(image, reference, mask);
                    }
                    lane.psnr.push(psnr);
                    lane.flip.push(flip);
                }
                if j * ticked / instants > (j - 1) * ticked / instants {
                    out.progress.tick();
                }
            }
            let _ = writeln!(out.report, "Scored from {settle:.2} s to {duration:.2} s (framed frame {frame_ms:.0} ms at the first camera).\n");
            let _ = writeln!(out.report, "| {spec}, {motion_name} | images a second | mean GPU ms an image | PSNR of the mean error dB | min PSNR dB | mean FLIP | fringe PSNR dB |\n|---|---|---|---|---|---|---|");
            let mut scores = Vec::new();
            for lane in &lanes {
                let gpu_ms: Vec<f64> = lane.timeline.starts.iter().zip(&lane.timeline.ends).map(|(a, b)| (b - a) * 1e3).collect();
                for (k, (start, ms)) in lane.timeline.starts.iter().zip(&gpu_ms).enumerate() {
                    csv_times.row(&[spec.to_string(), motion_name.to_string(), lane.label.clone(), k.to_string(), format!("{start:.6}"), format!("{ms:.4}")]);
                }
                let per_second = lane.timeline.ends.iter().filter(|&&end| end <= duration).count() as f64 / duration;
                let gpu = Summary::of(&gpu_ms);
                let pooled = quality::psnr_of_mse(lane.psnr.iter().map(|db| 10f64.powf(-db / 10.0)).sum::<f64>() / lane.psnr.len().max(1) as f64);
                let p = Summary::of(&lane.psnr);
                let f = Summary::of(&lane.flip);
                let _ = writeln!(out.report, "| {} | {per_second:.1} | {:.2} | {pooled:.2} | {:.2} | {:.4} | {} |", lane.label, gpu.mean, p.min, f.mean, lane.fringe.cell());
                csv.row(&[spec.to_string(), motion_name.to_string(), lane.label.clone(), format!("{per_second:.3}"), format!("{:.4}", gpu.mean), format!("{pooled:.4}"), format!("{:.4}", p.min), format!("{:.5}", f.mean), lane.fringe.psnr().map_or_else(String::new, |v| format!("{v:.4}"))]);
                let kind = methods.iter().find(|(label, _)| *label == lane.label).map(|(_, m)| *m);
                let method = kind.as_ref().and_then(Method::frameless);
                // The framed image sample distance (VTK's policy: the mean of its frames').
                let framed_distance = match kind {
                    Some(Method::Framed(d)) => Some(d),
                    Some(Method::FramedVtk(_)) => Some(lane.distances.iter().sum::<f64>() / lane.distances.len().max(1) as f64),
                    _ => None,
                };
                json.push(serde_json::json!({
                    "volume": spec,
                    "motion": motion_name,
                    "method": if method.is_some() { "frameless" } else { "framed" },
                    "policy": matches!(kind, Some(Method::FramedVtk(_))).then_some("vtk"),
                    "label": lane.label,
                    "filter": method.map(|m| m.2.name()),
                    "distribution": method.map(|m| m.1.name()),
                    "reproject": method.map(|m| m.3),
                    "allocation": method.map(|m| m.4.name()),
                    "image_sample_distance": method.map(|m| m.5).or(framed_distance),
                    "duration_s": duration,
                    "scored_from_s": settle,
                    "budget_ms": method.map(|m| m.0 * frame_ms).or(match kind { Some(Method::FramedVtk(f)) => Some(f * frame_ms), _ => None }),
                    "frame_fraction": method.map(|m| m.0).or(match kind { Some(Method::FramedVtk(f)) => Some(f), _ => None }),
                    "samples_per_image": match &lane.renderer { Renderer::Frameless(r) => Some(r.samples()), _ => None },
                    "ms_per_image": gpu.mean,
                    "gpu_ms": gpu,
                    "images_per_second": per_second,
                    "psnr_db": pooled,
                    "min_psnr_db": p.min,
                    "flip": f.mean,
                    "fringe_psnr_db": lane.fringe.psnr(),
                    "psnr_series_db": lane.psnr,
                }));
                scores.push(Score { label: lane.label.clone(), psnr: pooled, ms: gpu.mean, frameless: method.is_some() });
            }
            // The answer for this scene, against the full framed frame and against the
            // strongest framed method (the smaller images included).
            let answer = Answer::of(&scores);
            let sentence = answer.sentence(&format!("On {spec}, {motion_name}"));
            let _ = writeln!(out.report, "\n{sentence}\n");
            summary.push(serde_json::json!({
                "volume": spec,
                "motion": motion_name,
                "time_ratio_vs_full_framed": answer.vs_full,
                "best_framed": answer.best_framed.map(|b| b.label.clone()),
                "best_framed_psnr_db": answer.best_framed.map(|b| b.psnr),
                "best_framed_ms_per_image": answer.best_framed.map(|b| b.ms),
                "time_ratio_vs_best_framed": answer.vs_best,
                "gain_db_vs_best_framed": answer.gain.as_ref().map(|g| g.0),
                "equal_time_pair": answer.gain.as_ref().map(|g| serde_json::json!({"frameless": g.1.label, "frameless_ms": g.1.ms, "framed": g.2.label, "framed_ms": g.2.ms})),
                "sentence": sentence,
            }));
            if let (Some(best), Some(framed)) = (answer.best_frameless, answer.best_framed) {
                headline.push(serde_json::json!({
                    "what": format!("Equal GPU time, {spec} filling the view, {motion_name}, {DISPLAY_HZ:.0} Hz display, {width}x{height}: PSNR of what is shown, the best frameless method against the best framed one (smaller images upscaled and VTK's policy among them)"),
                    "figure": format!("{}: {:.1} dB against {} {:.1} dB ({:+.1} dB); time ratio against it {}, against the full frame {}", best.label, best.psnr, framed.label, framed.psnr, best.psnr - framed.psnr, answer.vs_best.map_or("none (not reached)".into(), |r| format!("{r:.2}")), answer.vs_full.map_or("none (not reached)".into(), |r| format!("{r:.2}"))),
                }));
            }
        }
    }
    out.json("equal_time", serde_json::json!({"rows": json, "headline": headline, "display_hz": DISPLAY_HZ, "duration_s": duration, "scored_from_s": settle}));
    out.json("equal_time_summary", serde_json::Value::Array(summary));
    out.write_csv("equal_time_times.csv", csv_times)?;
    out.write_csv("equal_time.csv", csv)
}

/// One method's score in a scene: the PSNR of what the display showed and its GPU ms an image.
#[derive(Clone, Debug, PartialEq)]
pub struct Score {
    /// The method's label.
    pub label: String,
    /// PSNR of the mean error, dB.
    pub psnr: f64,
    /// Mean GPU ms an image.
    pub ms: f64,
    /// A frameless method (else framed).
    pub frameless: bool,
}

/// Methods within this relative difference of ms an image count as at equal time.
pub const EQUAL_TIME_TOLERANCE: f64 = 0.1;

/// A scene's answer from its methods' scores, the first of which is the whole framed frame.
#[derive(Debug, PartialEq)]
pub struct Answer<'a> {
    /// The whole framed frame's ms an image over the least of a frameless method at least as
    /// good (none when none is).
    pub vs_full: Option<f64>,
    /// The framed method with the highest PSNR (any image sample distance, VTK's policy).
    pub best_framed: Option<&'a Score>,
    /// The frameless method with the highest PSNR.
    pub best_frameless: Option<&'a Score>,
    /// The best framed method's ms an image over the least of a frameless method at least as
    /// good (none when none is).
    pub vs_best: Option<f64>,
    /// At equal time (ms an image within `EQUAL_TIME_TOLERANCE`): the largest lead of a
    /// frameless method over the best framed method of its time, dB, with the two (none where
    /// no framed method runs at a frameless method's time).
    pub gain: Option<(f64, &'a Score, &'a Score)>,
}

impl<'a> Answer<'a> {
    /// The answer of `scores` (the whole framed frame first).
    pub fn of(scores: &'a [Score]) -> Answer<'a> {
        let by_psnr = |a: &&Score, b: &&Score| a.psnr.total_cmp(&b.psnr);
        let framed: Vec<&Score> = scores.iter().filter(|s| !s.frameless).collect();
        let frameless: Vec<&Score> = scores.iter().filter(|s| s.frameless).collect();
        let ratio_against = |target: &Score| frameless.iter().filter(|f| f.psnr >= target.psnr).map(|f| f.ms).min_by(f64::total_cmp).map(|ms| target.ms / ms);
        let best_framed = framed.iter().copied().max_by(by_psnr);
        let equal = |a: &Score, b: &Score| (a.ms - b.ms).abs() <= EQUAL_TIME_TOLERANCE * a.ms.max(b.ms);
        let gain = frameless
            .iter()
            .filter_map(|f| framed.iter().copied().filter(|g| equal(f, g)).max_by(by_psnr).map(|g| (f.psnr - g.psnr, *f, g)))
            .max_by(|a, b| a.0.total_cmp(&b.0));
        Answer {
            vs_full: scores.first().filter(|s| !s.frameless).and_then(ratio_against),
            best_framed,
            best_frameless: frameless.iter().copied().max_by(by_psnr),
            vs_best: best_framed.and_then(ratio_against),
            gain,
        }
    }

    /// The answer in one sentence, after `scene` ("On chameleon@256, rotating").
    pub fn sentence(&self, scene: &str) -> String {
        let (Some(framed), Some(best)) = (self.best_framed, self.best_frameless) else { return format!("{scene}, nothing to compare.") };
        let reach = match self.vs_best {
            Some(r) if r >= 1.0 => format!("frameless rendering reaches the best framed method's error ({}, {:.1} dB) at {r:.2} times less GPU time per displayed image", framed.label, framed.psnr),
            Some(r) => format!("frameless rendering reaches the best framed method's error ({}, {:.1} dB) only at {:.2} times its GPU time per displayed image", framed.label, framed.psnr, 1.0 / r),
            None => format!("no frameless method reaches the best framed method's error ({}, {:.1} dB at {:.2} ms an image): the best, {}, shows {:.1} dB at {:.2} ms", framed.label, framed.psnr, framed.ms, best.label, best.psnr, best.ms),
        };
        let at_equal_time = match &self.gain {
            Some((db, f, g)) => format!("; at equal time the best lead is {db:+.1} dB ({} at {:.2} ms against {} at {:.2} ms)", f.label, f.ms, g.label, g.ms),
            None => String::new(),
        };
        let full = match self.vs_full {
            Some(r) if r >= 1.0 => format!(" (against the whole framed frame: {r:.2} times less)"),
            Some(r) => format!(" (against the whole framed frame: {:.2} times more)", 1.0 / r),
            None => " (no frameless method reaches even the whole framed frame's error)".into(),
        };
        format!("{scene}, {reach}{at_equal_time}{full}.")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_answer_is_against_the_strongest_framed_method() {
        let score = |label: &str, psnr: f64, ms: f64, frameless: bool| Score { label: label.into(), psnr, ms, frameless };
        let scores = [score("full", 30.0, 40.0, false), score("framed 2", 33.0, 10.0, false), score("vtk", 32.0, 5.0, false), score("a", 34.0, 8.0, true), score("b", 31.0, 5.2, true), score("c", 29.0, 2.0, true)];
        let answer = Answer::of(&scores);
        assert_eq!(answer.best_framed.unwrap().label, "framed 2");
        assert_eq!(answer.best_frameless.unwrap().label, "a");
        // Against the full frame (30 dB): a and b reach it, b the faster: 40 / 5.2.
        assert!((answer.vs_full.unwrap() - 40.0 / 5.2).abs() < 1e-12);
        // Against framed 2 (33 dB): only a: 10 / 8.
        assert!((answer.vs_best.unwrap() - 1.25).abs() < 1e-12);
        // At equal time: b (5.2 ms) against vtk (5 ms), -1 dB; a (8 ms) has no framed method within 10%.
        let (db, f, g) = answer.gain.unwrap();
        assert!((db + 1.0).abs() < 1e-12 && f.label == "b" && g.label == "vtk");
        assert!(answer.sentence("On x").contains("1.25 times less"));
        // Reached only at more time: said as such.
        let slower = [score("full", 30.0, 4.0, false), score("a", 31.0, 5.0, true)];
        assert!(Answer::of(&slower).sentence("On x").contains("only at 1.25 times its GPU time"), "{}", Answer::of(&slower).sentence("On x"));
        // None reaching the best framed method: said so.
        let scores = [score("full", 30.0, 40.0, false), score("framed 2", 35.0, 10.0, false), score("a", 34.0, 8.0, true)];
        let answer = Answer::of(&scores);
        assert_eq!(answer.vs_best, None);
        assert!(answer.sentence("On x").contains("no frameless method reaches the best framed method's error"));
    }

    #[test]
    fn vtk_policy_follows_vtk_s_rule() {
        let mut policy = VtkPolicy::new(10.0);
        assert_eq!(policy.distance, 5.0, "no frame timed yet: half the maximum");
        // A frame at 5 that took 2.5 ms against 10 desired: 5 x sqrt(0.25).
        policy.after_frame(2.5);
        assert!((policy.distance - 2.5).abs() < 1e-12);
        // Far too slow: clamped to the maximum; far too fast: to the minimum.
        policy.after_frame(1e6);
        assert_eq!(policy.distance, 10.0);
        policy.after_frame(1e-6);
        assert_eq!(policy.distance, 1.0);
    }

    /// Three frames of 10, 30 and 20 ms, shown on a 60 Hz display (by hand: frame 0 is ready
    /// at 10 ms, frame 1 at 40 ms, frame 2 at 60 ms).
    #[test]
    fn the_display_model_shows_the_newest_completed_image() {
        let timeline = Timeline::back_to_back(&[0.010, 0.030, 0.020]);
        assert_eq!(timeline.starts, vec![0.0, 0.010, 0.040]);
        for (a, b) in timeline.ends.iter().zip([0.010, 0.040, 0.060]) {
            assert!((a - b).abs() < 1e-12);
        }
        let shown: Vec<Option<usize>> = (0..5).map(|j| timeline.shown(j as f64 / DISPLAY_HZ)).collect();
        // 0 ms: nothing yet; 16.7 and 33.3 ms: frame 0; 50 ms: frame 1; 66.7 ms: frame 2.
        assert_eq!(shown, vec![None, Some(0), Some(0), Some(1), Some(2)]);
        // Each image shows the camera of its start: frame 1's at 10 ms, not at 40 ms.
        assert_eq!(timeline.starts[timeline.shown(0.05).unwrap()], 0.010);
    }
}
