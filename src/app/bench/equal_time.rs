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
    Frameless(Box<FramelessRenderer>),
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
                (frame.times.ms("raycast") / 1e3, frame.colour)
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
    let methods: Vec<(String, Option<(f64, Distribution, Reconstruction, bool, Allocation, f64)>)> = vec![
        ("framed (a whole frame an image)".into(), None),
        ("frameless coherent, raw, 1/2 of a frame".into(), Some((0.5, Distribution::Coherent, raw, false, equal, 1.0))),
        ("frameless coherent, raw, 1/4 of a frame".into(), Some((0.25, Distribution::Coherent, raw, false, equal, 1.0))),
        ("frameless coherent, raw, 1/8 of a frame".into(), Some((0.125, Distribution::Coherent, raw, false, equal, 1.0))),
        ("frameless coherent, raw, 1/16 of a frame".into(), Some((0.0625, Distribution::Coherent, raw, false, equal, 1.0))),
        ("frameless coherent, raw, reprojected, 1/4 of a frame".into(), Some((0.25, Distribution::Coherent, raw, true, equal, 1.0))),
        ("frameless coherent, raw, reprojected, 1/8 of a frame".into(), Some((0.125, Distribution::Coherent, raw, true, equal, 1.0))),
        ("frameless coherent, raw, reprojected, 1/16 of a frame".into(), Some((0.0625, Distribution::Coherent, raw, true, equal, 1.0))),
        ("frameless coherent by score, raw, 1/2 of a frame".into(), Some((0.5, Distribution::Coherent, raw, false, by_score, 1.0))),
        ("frameless coherent by score, raw, 1/4 of a frame".into(), Some((0.25, Distribution::Coherent, raw, false, by_score, 1.0))),
        ("frameless coherent by score, raw, reprojected, 1/4 of a frame".into(), Some((0.25, Distribution::Coherent, raw, true, by_score, 1.0))),
        ("frameless coherent by score, raw, reprojected, 1/8 of a frame".into(), Some((0.125, Distribution::Coherent, raw, true, by_score, 1.0))),
        ("frameless coherent, age, 1/4 of a frame".into(), Some((0.25, Distribution::Coherent, age, false, equal, 1.0))),
        ("frameless coherent, age, 1/8 of a frame".into(), Some((0.125, Distribution::Coherent, age, false, equal, 1.0))),
        ("frameless coherent, pull_push, 1/4 of a frame".into(), Some((0.25, Distribution::Coherent, pull_push, false, equal, 1.0))),
        ("frameless coherent, pull_push, 1/8 of a frame".into(), Some((0.125, Distribution::Coherent, pull_push, false, equal, 1.0))),
        ("frameless coherent, pull_push, 1/16 of a frame".into(), Some((0.0625, Distribution::Coherent, pull_push, false, equal, 1.0))),
        ("frameless coherent, dayal (depth 4), 1/4 of a frame".into(), Some((0.25, Distribution::Coherent, dayal, false, equal, 1.0))),
        ("frameless random (Bishop), raw, 1/8 of a frame".into(), Some((0.125, Distribution::Random, raw, false, equal, 1.0))),
        ("frameless coherent, age, image sample distance 2, 1/4 of a frame".into(), Some((0.25, Distribution::Coherent, age, false, equal, 2.0))),
        ("frameless coherent, pull_push, image sample distance 2, 1/4 of a frame".into(), Some((0.25, Distribution::Coherent, pull_push, false, equal, 2.0))),
    ];
    let motions = |duration: f64| [("rotating 45°/s", Motion::RotateRate(45.0, glam::DVec3::Y)), ("shifting 0.2/s", Motion::ShiftRate(0.2, 0.1)), ("jumping by a fifth", Motion::Jump(0.2, 0.1, duration / 2.0))];
    let (width, height) = (s.base.image.width, s.base.image.height);
    let names: Vec<&str> = scenes(s).iter().map(|(spec, _)| *spec).collect();
    let _ = writeln!(
        out.report,
        "\n## Frameless against framed at equal GPU time, {}, the volume filling the view\n\nThe camera moves in world time; each method makes images back to back, each costing its measured GPU time, and the {DISPLAY_HZ:.0} Hz display shows the newest image completed at each instant, scored against the exact framed image of that instant's camera (PSNR of the mean error, FLIP, and PSNR at the fringe: the pixels whose framed opacity changed by more than 0.1 in the last {FRINGE_LAG} instants), from {settle} s to {duration} s, or where a framed frame takes longer, from one framed frame's time to {FRAMED_FRAMES} framed frames' (each table says its window). A framed frame uses the camera at its start. Until a method's first image completes, the screen shows the exact image of the first camera (what was on it before the motion began). {width}x{height} pixels. A frameless method's time budget is a fraction of a framed frame's GPU time measured at the first camera; its sample count follows the measured time of each iteration (`budget::SampleBudget`), tuned on 30 iterations of the first camera before the clock starts. Two methods make the loop's image at image sample distance 2 (half the width and height) and upscale it bilinearly to the shown size, the `upscale` stage in their time (`sampler.image_sample_distance`, VTK's answer to interaction). Time ratio: framed rendering's GPU time per image over the smallest of a frameless method that shows an error no worse than framed's (none when no frameless method reaches it).\n",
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
                let renderer = match method {
                    None => Renderer::Framed(Box::new(FramedRenderer::new(s.ctx, volume.clone(), &s.bone, s.base.render())?)),
                    Some((fraction, distribution, reconstruction, reproject, allocation, distance)) => {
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
                lanes.push(Lane { label: label.clone(), renderer, timeline: Timeline::default(), images: Default::default(), psnr: Vec::new(), flip: Vec::new(), fringe: Default::default() });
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
                let method = methods.iter().find(|(label, _)| *label == lane.label).and_then(|(_, m)| m.as_ref());
                json.push(serde_json::json!({
                    "volume": spec,
                    "motion": motion_name,
                    "method": if method.is_some() { "frameless" } else { "framed" },
                    "label": lane.label,
                    "filter": method.map(|m| m.2.name()),
                    "distribution": method.map(|m| m.1.name()),
                    "reproject": method.map(|m| m.3),
                    "allocation": method.map(|m| m.4.name()),
                    "image_sample_distance": method.map(|m| m.5),
                    "duration_s": duration,
                    "scored_from_s": settle,
                    "budget_ms": method.map(|m| m.0 * frame_ms),
                    "frame_fraction": method.map(|m| m.0),
                    "samples_per_image": match &lane.renderer { Renderer::Frameless(r) => Some(r.samples()), Renderer::Framed(_) => None },
                    "ms_per_image": gpu.mean,
                    "gpu_ms": gpu,
                    "images_per_second": per_second,
                    "psnr_db": pooled,
                    "min_psnr_db": p.min,
                    "flip": f.mean,
                    "fringe_psnr_db": lane.fringe.psnr(),
                    "psnr_series_db": lane.psnr,
                }));
                scores.push((lane.label.clone(), pooled, gpu.mean));
            }
            // The answer for this scene: the time ratio, and the best frameless method's error.
            if let (Some(framed), Some(best)) = (scores.first(), scores[1..].iter().max_by(|a, b| a.1.total_cmp(&b.1))) {
                let reaching = scores[1..].iter().filter(|m| m.1 >= framed.1).min_by(|a, b| a.2.total_cmp(&b.2));
                let time_ratio = reaching.map(|m| framed.2 / m.2);
                let sentence = match reaching {
                    Some(m) => format!("On {spec}, {motion_name}, frameless rendering ({}) reaches framed rendering's error at {:.2} times less GPU time per displayed image.", m.0, framed.2 / m.2),
                    None => format!(
                        "On {spec}, {motion_name}, no frameless method reaches framed rendering's error: the best, {}, shows {:.1} dB against {:.1} dB, at {:.2} ms an image against {:.2} ms.",
                        best.0, best.1, framed.1, best.2, framed.2
                    ),
                };
                let _ = writeln!(out.report, "\n{sentence}\n");
                summary.push(serde_json::json!({"volume": spec, "motion": motion_name, "time_ratio": time_ratio, "sentence": sentence}));
                headline.push(serde_json::json!({
                    "what": format!("Equal GPU time, {spec} filling the view, {motion_name}, {DISPLAY_HZ:.0} Hz display, {width}x{height}: PSNR of what is shown, the best frameless method against framed rendering"),
                    "figure": format!("{}: {:.1} dB against {:.1} dB ({:+.1} dB); time ratio {}", best.0, best.1, framed.1, best.1 - framed.1, time_ratio.map_or("none (not reached)".into(), |r| format!("{r:.2}"))),
                }));
            }
        }
    }
    out.json("equal_time", serde_json::json!({"rows": json, "headline": headline, "display_hz": DISPLAY_HZ, "duration_s": duration, "scored_from_s": settle}));
    out.json("equal_time_summary", serde_json::Value::Array(summary));
    out.write_csv("equal_time_times.csv", csv_times)?;
    out.write_csv("equal_time.csv", csv)
}

#[cfg(test)]
mod tests {
    use super::*;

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
