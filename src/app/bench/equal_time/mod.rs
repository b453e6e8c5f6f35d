//! `equal_time`: what the user sees, at equal GPU time. The camera moves in world time; every
//! method works back to back, each image starting where the last one ended and costing its
//! measured GPU time (the timestamps), so a slow method sees the camera move further while it
//! works. A framed frame uses the camera at its start and is shown from its completion until
//! the next one completes; a frameless iteration likewise (`Timeline`). The display, 60 Hz,
//! shows at each instant the newest image completed by then, scored against the exact framed
//! image at that instant's camera: PSNR, FLIP, and PSNR at the fringe (the band the
//! silhouette swept over). Each data set is seen close up, where the question is hardest (the
//! volume fills the view and the frameless budgets are well below the pixel count), and from the
//! thesis' default view (`View`). Every image's
//! start and GPU time are written to `equal_time_times.csv`, so a run can be replayed.

use std::fmt::Write as _;

use super::report::{Csv, Report};
use super::Setup;
use crate::data::camera::Camera;
use crate::data::settings::choice;
use crate::frameless::FramelessRenderer;
use crate::measure::quality;
use crate::frameless::reconstruct::{Filter, Reconstruction};
use crate::data::settings::Allocation;
use crate::framed::render::FramedRenderer;
use crate::frameless::sample::Distribution;
use crate::scene::Motion;
use crate::measure::stats::Summary;
use crate::strategy::{Calibration, Entry, Method as StrategyMethod};
use crate::Error;

mod answer;
mod display;

pub use answer::{after_stop_sentence, earliest_after_stop, AfterStop, Answer, Score, AFTER_STOP_MS, EXACT_DB, SETTLED_DB};
pub use display::{Path, Timeline, VtkPolicy};
use display::{Lane, Renderer};

/// Display refresh rate, Hz.
pub use crate::app::strategy::DISPLAY_HZ;

/// The auto strategy's row.
const AUTO_LABEL: &str = "auto (per image the calibration table's choice)";

/// The fringe compares a display instant's reference with the one this many instants before.
const FRINGE_LAG: usize = 4;

/// The scored window holds at least this many framed frames (measured at the first camera),
/// and scoring starts no earlier than the first framed image can be on screen: on a slow
/// device the suite's seconds would otherwise score one or two framed images.
const FRAMED_FRAMES: f64 = 5.0;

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
    /// `--strategy auto`: per image the method the calibration table names.
    Auto,
}

impl Method {
    fn frameless(&self) -> Option<&FramelessMethod> {
        match self {
            Method::Frameless(m) => Some(m),
            _ => None,
        }
    }
}

/// A pixel counts as changed between display instants where a channel moves by more than this
/// (one level of 255).
const CHANGED_ABOVE: f32 = 1.0 / 255.0;

/// Scores what one lane shows at a display instant against `reference`: its PSNR, FLIP and the
/// fringe's error. Until the lane's first image completes, the screen still shows what the user
/// saw before the motion began, the exact image of the first camera (`still`). Where neither the
/// image nor the reference changed since the last instant, the last PSNR and FLIP stand.
fn score(lane: &mut display::Scoring, still: &[[f32; 4]], reference: &[[f32; 4]], fringe: Option<&[bool]>, same_reference: bool, width: u32, height: u32) {
    let (index, image) = lane.image.map_or((None, still), |(index, image)| (Some(index), image));
    let (psnr, flip) = match *lane.last_score {
        Some((last, psnr, flip)) if same_reference && last == index => (psnr, flip),
        _ => (quality::psnr(image, reference), quality::flip(image, reference, width, height)),
    };
    *lane.last_score = Some((index, psnr, flip));
    if let Some(mask) = fringe {
        lane.fringe.add(image, reference, mask);
    }
    lane.psnr.push(psnr);
    lane.flip.push(flip);
}

/// The PSNR of the mean error over display instants, from each instant's PSNR.
fn pooled_psnr<'a>(psnr: impl Iterator<Item = &'a f64>) -> f64 {
    let (sum, count) = psnr.fold((0.0, 0usize), |(sum, count), db| (sum + 10f64.powf(-db / 10.0), count + 1));
    quality::psnr_of_mse(sum / count.max(1) as f64)
}

/// The seconds of simulated time per motion, and from when the display is scored.
fn durations(s: &Setup) -> (f64, f64) {
    match s.suite {
        crate::data::settings::Suite::Quick => (1.0, 0.25),
        crate::data::settings::Suite::Thesis => (4.0, 0.5),
    }
}

pub(super) fn ticks(s: &Setup) -> u64 {
    let (duration, settle) = durations(s);
    let instants: u64 = paths(duration, settle).iter().map(|(_, _, end)| (end * DISPLAY_HZ).round() as u64).sum();
    (scenes(s).len() * s.views.len()) as u64 * instants
}

/// The camera paths of a scene, each with its name and end (s), for motions of `duration` s
/// scored from `settle` s: rotating, shifting and jumping as long as `duration`, and two that
/// stop, after which the camera stands still for `duration` (rotating until `duration`; a
/// jump when scoring starts, so that all of it is after the stop).
pub fn paths(duration: f64, settle: f64) -> [(&'static str, Path, f64); 5] {
    let moving = |motion| Path { motion, stop: None };
    let rotate = Motion::RotateRate(45.0, glam::DVec3::Y);
    [
        ("rotating 45°/s", moving(rotate), duration),
        ("shifting 0.2/s", moving(Motion::ShiftRate(0.2, 0.1)), duration),
        ("jumping by a fifth", moving(Motion::Jump(0.2, 0.1, duration / 2.0)), duration),
        ("rotating 45°/s, then still", Path { motion: rotate, stop: Some(duration) }, 2.0 * duration),
        ("jumping by a fifth, then still", Path { motion: Motion::Jump(0.2, 0.1, settle), stop: Some(settle) }, settle + duration),
    ]
}

/// The data sets whose close-up fills the view: the CT-like chameleon, the jet and real scans
/// (a file, such as tests/data/ch2.nii.gz), else the first.
pub(super) fn scenes<'s>(s: &'s Setup) -> Vec<(&'s str, &'s crate::data::volume::Volume)> {
    let fills = |spec: &str| spec.starts_with("chameleon") || spec.starts_with("jet") || std::path::Path::new(spec).is_file();
    let chosen: Vec<_> = s.volumes.iter().filter(|(spec, _)| fills(spec)).map(|(a, b)| (a.as_str(), b)).collect();
    if chosen.is_empty() {
        vec![s.first()]
    } else {
        chosen
    }
}

choice! {
    /// Where each data set is seen from (`bench --views`): its close-up (the box in at least
    /// `CLOSE_UP_COVERAGE` of the pixels, where the question is hardest) and the thesis' default
    /// view (`Camera::default_orbit`: the volume about half the image's height, background
    /// around it).
    View ("view") {
        /// Close up, the volume filling the view.
        CloseUp = "close-up",
        /// The thesis' default view.
        Default = "default-view",
    }
}

impl View {
    /// The first camera of `volume` in a `width` x `height` image, with the share of the pixels
    /// that show its box.
    pub fn camera(self, volume: &crate::data::volume::Volume, width: u32, height: u32) -> (Camera, f64) {
        match self {
            View::CloseUp => close_up_of(volume, width, height),
            View::Default => {
                let camera = super::base_camera();
                (camera, camera.box_coverage(glam::DVec3::from_array(volume.world_size()) / 2.0, width, height))
            }
        }
    }
}

/// The share of the image's pixels a close-up must show the volume's box in.
pub const CLOSE_UP_COVERAGE: f64 = 0.8;

/// The close-up of `volume` in a `width` x `height` image: `close_up`, moved nearer (by 5% a
/// step, the eye kept outside the box) until the box covers at least `CLOSE_UP_COVERAGE` of the
/// pixels; with the share it covers.
pub fn close_up_of(volume: &crate::data::volume::Volume, width: u32, height: u32) -> (Camera, f64) {
    let half = glam::DVec3::from_array(volume.world_size()) / 2.0;
    let mut camera = close_up();
    let mut coverage = camera.box_coverage(half, width, height);
    while coverage < CLOSE_UP_COVERAGE {
        let nearer = Camera { eye: camera.target + (camera.eye - camera.target) * 0.95, ..camera };
        if nearer.eye.abs().cmple(half).all() {
            break;
        }
        camera = nearer;
        coverage = camera.box_coverage(half, width, height);
    }
    (camera, coverage)
}

/// The default orbit, close enough that the volume fills the image.
pub(super) fn close_up() -> Camera {
    let (azimuth, elevation, _, fov) = Camera::default_orbit();
    Camera::orbit(azimuth, elevation, 1.1, fov)
}

pub(super) fn equal_time(s: &Setup, out: &mut Report) -> Result<(), Error> {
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
        (AUTO_LABEL.into(), Method::Auto),
    ];
    let (width, height) = (s.base.image.width, s.base.image.height);
    let names: Vec<&str> = scenes(s).iter().map(|(spec, _)| *spec).collect();
    let _ = writeln!(
        out.report,
        "\n## Frameless against framed at equal GPU time, {}, {seen}\n\nThe camera moves in world time; each method makes images back to back, each costing its measured GPU time, and the {DISPLAY_HZ:.0} Hz display shows the newest image completed at each instant, scored against the exact framed image of that instant's camera (PSNR of the mean error, FLIP, and PSNR at the fringe: the pixels whose framed opacity changed by more than 0.1 in the last {FRINGE_LAG} instants), from {settle} s to {duration} s, or where a framed frame takes longer, from one framed frame's time to {FRAMED_FRAMES} framed frames' (each table says its window). A framed frame uses the camera at its start. Two of the camera paths stop: rotating 45°/s for the motion's time, then still for as long; and a jump when scoring starts, then still. Once the camera has stopped, each framed method makes the whole frame once (VTK's still render, which a viewer draws when the interaction ends) and then rests; frameless refines on. Those paths are scored while the camera moves (the PSNR of the table and the answer; the whole window after a jump) and after the stop: the time until the shown image is settled (at least {SETTLED_DB:.0} dB against the exact image, and stays so) and exact (at least {EXACT_DB:.0} dB: within 1 dB of the 100 dB no error reports), and its PSNR {AFTER_STOP_MS:?} ms after the stop. Views: {views}. Until a method's first image completes, the screen shows the exact image of the first camera (what was on it before the motion began). {width}x{height} pixels. A frameless method's time budget is a fraction of a framed frame's GPU time measured at the first camera; its sample count follows the measured time of each iteration (`budget::SampleBudget`), tuned on 30 iterations of the first camera before the clock starts. Two frameless methods make the loop's image at image sample distance 2 (half the width and height) and upscale it bilinearly to the shown size, the `upscale` stage in their time (`sampler.image_sample_distance`, VTK's answer to interaction). The framed methods are the strongest baselines a viewer fields: the whole frame, the image made smaller at image sample distance 1.5, 2, 3 and 4 and upscaled (the `upscale` stage in their time), and VTK's own policy holding 1/4 and 1/8 of a whole frame's time (vtkFixedPointVolumeRayCastMapper with AutoAdjustSampleDistances: the first frame at half the maximum distance, then each at the last one's distance times the square root of its time over the desired time, within VTK's default 1 to 10). Time ratios: a framed method's GPU time per image over the smallest of a frameless method that shows an error no worse than its (none when no frameless method reaches it), against the whole frame and against the best framed method; at equal time: the largest lead of a frameless method over the best framed method within 10% of its GPU time per image.\n",
        names.join(", "),
        seen = s.views.iter().map(|v| match v { View::CloseUp => "close up", View::Default => "from the thesis' default view" }).collect::<Vec<_>>().join(" and "),
        views = s.views.iter().map(|v| match v {
            View::CloseUp => format!("close up, checked to show the volume's box in at least {:.0}% of the pixels (nearer where it does not)", 100.0 * CLOSE_UP_COVERAGE),
            View::Default => "from the thesis' default view (the volume about half the image's height, background around it; the share of the pixels its box covers is stated)".to_string(),
        }).collect::<Vec<_>>().join("; ")
    );
    let mut csv_times = Csv::new(&["volume", "view", "motion", "method", "image", "start_s", "gpu_ms"]);
    let mut csv = Csv::new(&["volume", "view", "motion", "method", "images_per_s", "ms_per_image", "psnr_db", "min_psnr_db", "flip", "fringe_psnr_db"]);
    let mut json = Vec::new();
    let mut summary = Vec::new();
    let mut headline = Vec::new();
    // This run's calibration table: each moving scene's best method, and whether the framed
    // still render reached the exact image after every stop.
    let mut entries = Vec::new();
    let mut still_exact = true;
    // Each data set from each view: `scene` names the two in tables and sentences.
    for ((spec, volume), view) in scenes(s).into_iter().flat_map(|scene| s.views.iter().map(move |&view| (scene, view))) {
        let scene = format!("{spec}, {}", view.name());
        let (base, coverage) = view.camera(volume, width, height);
        let asked = if view == View::CloseUp { format!(" (at least {:.0}% asked for)", 100.0 * CLOSE_UP_COVERAGE) } else { String::new() };
        let _ = writeln!(out.report, "{scene}: the box shows in {:.1}% of the pixels{asked}.\n", 100.0 * coverage);
        let mut truth = FramedRenderer::new(s.ctx, volume.clone(), &s.bone, s.base.render())?;
        // A framed frame's GPU time at the first camera (the median of 5), which the budgets divide.
        let frame_ms = crate::app::strategy::frame_ms(&mut truth, &base)?;
        let frameless = |fraction: f64, distribution: Distribution, reconstruction: Reconstruction, reproject: bool, allocation: Allocation, image_sample_distance: f64| {
            crate::app::strategy::frameless_settings(&s.base, frame_ms, fraction, distribution, reconstruction, reproject, allocation, image_sample_distance)
        };
        // At least FRAMED_FRAMES framed frames scored, from the first framed image on.
        let (duration, settle) = (duration.max(FRAMED_FRAMES * frame_ms / 1e3), settle.max(frame_ms / 1e3));
        // The progress counts the suite's instants (`ticks`), however long the window grew.
        let suite_ends = { let (d, w) = durations(s); paths(d, w).map(|(_, _, end)| end) };
        // The volume box's half sides, for moves on screen.
        let half = glam::DVec3::from_array(volume.world_size()) / 2.0;
        for ((motion_name, path, end), suite_end) in paths(duration, settle).into_iter().zip(suite_ends) {
            let mut lanes = Vec::new();
            // A frameless renderer whose budget found its sample count on 30 iterations of the
            // first camera before the clock starts.
            let tuned = |settings: crate::frameless::FramelessSettings| -> Result<FramelessRenderer, Error> {
                let mut renderer = FramelessRenderer::new(s.ctx, volume.clone(), &s.bone, settings)?;
                for _ in 0..30 {
                    renderer.iterate(&base)?;
                }
                Ok(renderer)
            };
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
                        Renderer::Frameless(Box::new(tuned(settings)?))
                    }
                    // A renderer for each frameless method of the table, tuned as the others.
                    Method::Auto => Renderer::Auto(Box::new(crate::app::strategy::AutoRenderer::new(s.ctx, volume, &s.bone, &s.base, s.calibration.clone(), &base, Some(frame_ms), 30)?)),
                };
                lanes.push(Lane::new(label.clone(), renderer));
            }
            let still = truth.render(&base)?.colour;
            let instants = (end * DISPLAY_HZ).round() as usize;
            let ticked = (suite_end * DISPLAY_HZ).round() as usize;
            // The scored instants, s.
            let mut scored_at = Vec::new();
            let mut changed = Vec::new();
            let mut references: std::collections::VecDeque<Vec<[f32; 4]>> = std::collections::VecDeque::new();
            // The move on screen between display instants while the camera moves (a share of
            // the image's height; where it moved, and finite: a point behind the other eye is
            // no measure): the calibration table's measure.
            let mut moves = Vec::new();
            let mut last_camera = base;
            for j in 1..=instants {
                let t = j as f64 / DISPLAY_HZ;
                let camera = path.camera(&base, j as u32, t);
                if !path.stopped(t) && camera != last_camera {
                    let moved = last_camera.screen_motion(&camera, half, width, height) / height as f64;
                    if moved.is_finite() {
                        moves.push(moved);
                    }
                }
                last_camera = camera;
                let reference = truth.render(&camera)?.colour;
                references.push_back(reference);
                if references.len() > FRINGE_LAG + 1 {
                    references.pop_front();
                }
                let scored = t >= settle;
                let fringe = (scored && references.len() == FRINGE_LAG + 1).then(|| quality::fringe(&references[0], &references[FRINGE_LAG]));
                let reference = &references[references.len() - 1];
                if scored {
                    scored_at.push(t);
                }
                let mut on_screen = Vec::with_capacity(lanes.len());
                for lane in lanes.iter_mut() {
                    on_screen.push(lane.advance_to(t, &path, &base, &mut truth)?);
                }
                if j * ticked / instants > (j - 1) * ticked / instants {
                    out.progress.tick();
                }
                if !scored {
                    continue;
                }
                // While the camera moves: the share of the pixels whose exact image changed
                // since the last display instant.
                if !path.stopped(t) && references.len() > 1 {
                    changed.push(quality::changed_share(&references[references.len() - 2], reference, CHANGED_ABOVE));
                }
                // The reference is the last instant's where the camera stood still for both.
                let same_reference = path.stopped(t - 1.0 / DISPLAY_HZ) && references.len() > 1;
                let scoring: Vec<display::Scoring> = lanes.iter_mut().zip(on_screen).map(|(lane, on)| lane.scoring(on)).collect();
                // PSNR and FLIP on the CPU, the lanes split among its cores.
                let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
                let chunk = scoring.len().div_ceil(threads).max(1);
                let mut scoring = scoring;
                std::thread::scope(|scope| {
                    for part in scoring.chunks_mut(chunk) {
                        let (still, fringe) = (still.as_slice(), fringe.as_deref());
                        scope.spawn(move || {
                            for lane in part {
                                score(lane, still, reference, fringe, same_reference, width, height);
                            }
                        });
                    }
                });
            }
            let stop = path.stop.map_or(String::new(), |stop| format!("; the camera stops at {stop:.2} s, after which each framed method makes the whole frame once (VTK's still render) and frameless refines on"));
            let _ = writeln!(out.report, "Scored from {settle:.2} s to {end:.2} s (framed frame {frame_ms:.0} ms at the first camera{stop}).\n");
            // While the camera moves: the instants before the stop (all where it does not stop).
            let moving: Vec<bool> = scored_at.iter().map(|t| !path.stopped(*t)).collect();
            let mut stops = Vec::new();
            let _ = writeln!(out.report, "| {scene}, {motion_name} | images a second | mean GPU ms an image | PSNR of the mean error dB | min PSNR dB | mean FLIP | fringe PSNR dB |\n|---|---|---|---|---|---|---|");
            let mut scores = Vec::new();
            let mut as_strategy: Vec<(String, StrategyMethod)> = Vec::new();
            let mut auto_score: Option<(f64, f64, Option<AfterStop>)> = None;
            // Each method's GPU ms an image and (frameless) samples an image, for the why.
            let mut costs: Vec<(String, f64, Option<f64>)> = Vec::new();
            for lane in &lanes {
                for (k, (start, finish)) in lane.timeline.starts.iter().zip(&lane.timeline.ends).enumerate() {
                    csv_times.row(&[spec.to_string(), view.name().to_string(), motion_name.to_string(), lane.label.clone(), k.to_string(), format!("{start:.6}"), format!("{:.4}", (finish - start) * 1e3)]);
                }
                // Images a second and GPU ms an image while the camera moves: a framed
                // method's still render is not one of its interactive frames.
                let moved = path.stop.unwrap_or(end).min(end);
                let per_second = if moved > 0.0 { lane.timeline.ends.iter().filter(|&&finish| finish <= moved).count() as f64 / moved } else { 0.0 };
                let gpu = Summary::of(&lane.moving_ms(&path));
                // A frameless method's mean samples an image while the camera moved.
                let mean_samples = (!lane.samples.is_empty()).then(|| {
                    let moving: Vec<f64> = lane.samples.iter().zip(&lane.timeline.starts).filter(|(_, start)| !path.stopped(**start)).map(|(n, _)| *n as f64).collect();
                    if moving.is_empty() { lane.samples.iter().map(|n| *n as f64).sum::<f64>() / lane.samples.len() as f64 } else { moving.iter().sum::<f64>() / moving.len() as f64 }
                });
                costs.push((lane.label.clone(), gpu.mean, mean_samples));
                let pooled = pooled_psnr(lane.psnr.iter());
                let moving_psnr = moving.iter().any(|m| *m).then(|| pooled_psnr(lane.psnr.iter().zip(&moving).filter(|(_, m)| **m).map(|(p, _)| p)));
                let after_stop = path.stop.map(|stop| AfterStop::of(&scored_at, &lane.psnr, stop));
                let p = Summary::of(&lane.psnr);
                let f = Summary::of(&lane.flip);
                let _ = writeln!(out.report, "| {} | {per_second:.1} | {:.2} | {pooled:.2} | {:.2} | {:.4} | {} |", lane.label, gpu.mean, p.min, f.mean, lane.fringe.cell());
                csv.row(&[spec.to_string(), view.name().to_string(), motion_name.to_string(), lane.label.clone(), format!("{per_second:.3}"), format!("{:.4}", gpu.mean), format!("{pooled:.4}"), format!("{:.4}", p.min), format!("{:.5}", f.mean), lane.fringe.psnr().map_or_else(String::new, |v| format!("{v:.4}"))]);
                let kind = methods.iter().find(|(label, _)| *label == lane.label).map(|(_, m)| *m);
                let method = kind.as_ref().and_then(Method::frameless);
                let auto = match &lane.renderer {
                    Renderer::Auto(a) => Some(a),
                    _ => None,
                };
                // The framed image sample distance (VTK's policy: the mean of its frames').
                let framed_distance = match kind {
                    Some(Method::Framed(d)) => Some(d),
                    Some(Method::FramedVtk(_)) => Some(lane.distances.iter().sum::<f64>() / lane.distances.len().max(1) as f64),
                    _ => None,
                };
                // The method as a calibration table names it (VTK's policy: framed at its mean distance).
                if let Some(k) = kind {
                    if let Some(m) = strategy_method(&k, framed_distance) {
                        as_strategy.push((lane.label.clone(), m));
                    }
                }
                json.push(serde_json::json!({
                    "volume": spec,
                    "view": view.name(),
                    "motion": motion_name,
                    "method": if auto.is_some() { "auto" } else if method.is_some() { "frameless" } else { "framed" },
                    "choices": auto.map(|a| choices(&a.chosen)),
                    "calibration": auto.map(|a| a.table.source.clone()),
                    "policy": matches!(kind, Some(Method::FramedVtk(_))).then_some("vtk"),
                    "label": lane.label,
                    "filter": method.map(|m| m.2.name()),
                    "distribution": method.map(|m| m.1.name()),
                    "reproject": method.map(|m| m.3),
                    "allocation": method.map(|m| m.4.name()),
                    "image_sample_distance": method.map(|m| m.5).or(framed_distance),
                    "duration_s": end,
                    "stop_s": path.stop,
                    "scored_from_s": settle,
                    "budget_ms": method.map(|m| m.0 * frame_ms).or(match kind { Some(Method::FramedVtk(f)) => Some(f * frame_ms), _ => None }),
                    "frame_fraction": method.map(|m| m.0).or(match kind { Some(Method::FramedVtk(f)) => Some(f), _ => None }),
                    "samples_per_image": mean_samples,
                    "ms_per_image": gpu.mean,
                    "gpu_ms": gpu,
                    "images_per_second": per_second,
                    "psnr_db": pooled,
                    "moving_psnr_db": moving_psnr,
                    "after_stop": after_stop.as_ref().map(|a| serde_json::json!({"settled_ms": a.settled_ms, "exact_ms": a.exact_ms, "settled_db": SETTLED_DB, "exact_db": EXACT_DB, "psnr_db": AFTER_STOP_MS.iter().zip(a.psnr_db).map(|(ms, db)| serde_json::json!({"after_ms": ms, "psnr_db": db})).collect::<Vec<_>>()})),
                    "min_psnr_db": p.min,
                    "flip": f.mean,
                    "fringe_psnr_db": lane.fringe.psnr(),
                    "psnr_series_db": lane.psnr,
                }));
                // The auto strategy is scored beside the single methods, not among them.
                if auto.is_some() {
                    auto_score = Some((moving_psnr.unwrap_or(pooled), gpu.mean, after_stop));
                    continue;
                }
                // Where the camera moves before it stops, the methods compare while it moves;
                // after the stop they compare by `after_stop`.
                scores.push(Score { label: lane.label.clone(), psnr: moving_psnr.unwrap_or(pooled), ms: gpu.mean, frameless: method.is_some() });
                if let Some(a) = after_stop {
                    stops.push((lane.label.clone(), method.is_some(), a));
                }
            }
            // The answer for this scene, against the full framed frame and against the
            // strongest framed method (the smaller images included).
            let answer = Answer::of(&scores);
            // Where the camera stops, the answer is for the phase before the stop (for a path
            // that stops when scoring starts, the whole window after it).
            let phase = match path.stop {
                Some(_) if moving.iter().any(|m| *m) => ", while the camera moves",
                Some(_) => ", all of it after the stop",
                None => "",
            };
            // Why: what a frameless sample costs against a framed ray (the best frameless
            // method's GPU ms over its samples, the whole frame's over its pixels), and how much
            // of the image changes between display frames while the camera moves.
            let per_ray_ms = costs.first().map(|c| c.1 / (width as f64 * height as f64));
            let per_sample_ms = answer.best_frameless.and_then(|best| costs.iter().find(|c| c.0 == best.label)).and_then(|c| c.2.map(|n| c.1 / n.max(1.0)));
            let changed_share = (!changed.is_empty()).then(|| changed.iter().sum::<f64>() / changed.len() as f64);
            let why = match (per_sample_ms, per_ray_ms) {
                (Some(sample), Some(ray)) => format!(" Why: a sample of the best frameless method costs {:.2} times a framed ray ({:.3} against {:.3} µs of GPU time){}", sample / ray, sample * 1e3, ray * 1e3, changed_share.map_or(".".into(), |c| format!(", and {:.0}% of the pixels change between display frames while the camera moves.", 100.0 * c))),
                _ => String::new(),
            };
            let sentence = answer.sentence(&format!("On {scene}, {motion_name}{phase}")) + &why;
            let _ = writeln!(out.report, "\n{sentence}\n");
            // The auto strategy against the best single method and the best framed one.
            let best_single = answer.best_framed.into_iter().chain(answer.best_frameless).max_by(|a, b| a.psnr.total_cmp(&b.psnr));
            let auto_json = auto_score.as_ref().map(|(psnr, ms, after)| {
                let vs_single = best_single.map(|b| psnr - b.psnr);
                let vs_framed = answer.best_framed.map(|b| psnr - b.psnr);
                let _ = writeln!(
                    out.report,
                    "The auto strategy: {psnr:.2} dB at {ms:.2} GPU ms an image, {} against the best single method{}, {} against the best framed one{}.\n",
                    vs_single.map_or("-".into(), |d| format!("{d:+.2} dB")),
                    best_single.map_or(String::new(), |b| format!(" ({})", b.label)),
                    vs_framed.map_or("-".into(), |d| format!("{d:+.2} dB")),
                    after.as_ref().map_or(String::new(), |a| format!("; after the stop exact after {}", a.exact_ms.map_or("never".into(), |ms| format!("{ms:.0} ms"))))
                );
                serde_json::json!({"psnr_db": psnr, "ms_per_image": ms, "vs_best_single_db": vs_single, "best_single": best_single.map(|b| b.label.clone()), "vs_best_framed_db": vs_framed, "after_stop_exact_ms": after.as_ref().and_then(|a| a.exact_ms), "after_stop_settled_ms": after.as_ref().and_then(|a| a.settled_ms)})
            });
            // This scene's entry of the calibration table: its move and its best method.
            if let (Some(best), false) = (best_single, moves.is_empty()) {
                let other = if best.frameless { answer.best_framed } else { answer.best_frameless };
                if let Some((_, m)) = as_strategy.iter().find(|(label, _)| *label == best.label) {
                    entries.push(Entry { scene: format!("{scene}, {motion_name}"), screen_motion: Summary::of(&moves).median, frames_per_display: frame_ms * DISPLAY_HZ / 1e3, coverage: Some(coverage), method: *m, label: best.label.clone(), psnr_db: best.psnr, lead_db: other.map_or(0.0, |o| best.psnr - o.psnr) });
                }
            }
            if !stops.is_empty() {
                still_exact &= earliest_after_stop(&stops, false, |a| a.exact_ms).is_some();
            }
            let stopped = (!stops.is_empty()).then(|| after_stop_sentence(&format!("On {scene}, {motion_name}"), &stops));
            if let Some(stopped) = &stopped {
                let delays: Vec<String> = AFTER_STOP_MS.iter().map(|ms| format!("PSNR {ms} ms after dB")).collect();
                let _ = writeln!(out.report, "| {scene}, {motion_name}: after the stop | settled (at least {SETTLED_DB:.0} dB) after ms | exact (at least {EXACT_DB:.0} dB) after ms | {} |\n|---|---|---|---|---|---|", delays.join(" | "));
                for (label, _, a) in &stops {
                    let _ = writeln!(out.report, "| {label} | {} |", a.cells());
                }
                let _ = writeln!(out.report, "\n{stopped}\n");
            }
            summary.push(serde_json::json!({
                "volume": spec,
                "view": view.name(),
                "motion": motion_name,
                "coverage": coverage,
                "per_sample_ms": per_sample_ms,
                "per_ray_ms": per_ray_ms,
                "sample_to_ray_cost": per_sample_ms.zip(per_ray_ms).map(|(a, b)| a / b),
                "changed_share": changed_share,
                "time_ratio_vs_full_framed": answer.vs_full,
                "best_framed": answer.best_framed.map(|b| b.label.clone()),
                "best_framed_psnr_db": answer.best_framed.map(|b| b.psnr),
                "best_framed_ms_per_image": answer.best_framed.map(|b| b.ms),
                "time_ratio_vs_best_framed": answer.vs_best,
                "gain_db_vs_best_framed": answer.gain.as_ref().map(|g| g.0),
                "equal_time_pair": answer.gain.as_ref().map(|g| serde_json::json!({"frameless": g.1.label, "frameless_ms": g.1.ms, "framed": g.2.label, "framed_ms": g.2.ms})),
                "sentence": sentence,
                "auto": auto_json,
                "after_stop_sentence": stopped,
                "after_stop": (!stops.is_empty()).then(|| {
                    let earliest = |frameless, pick| earliest_after_stop(&stops, frameless, pick);
                    let named = |found: Option<(f64, &str)>| found.map(|(ms, label)| serde_json::json!({"ms": ms, "label": label}));
                    serde_json::json!({"framed_still_render_exact": named(earliest(false, |a| a.exact_ms)), "frameless_settled": named(earliest(true, |a| a.settled_ms)), "frameless_exact": named(earliest(true, |a| a.exact_ms))})
                }),
            }));
            if let (Some(best), Some(framed)) = (answer.best_frameless, answer.best_framed) {
                headline.push(serde_json::json!({
                    "what": format!("Equal GPU time, {scene}, {motion_name}, {DISPLAY_HZ:.0} Hz display, {width}x{height}: PSNR of what is shown, the best frameless method against the best framed one (smaller images upscaled and VTK's policy among them)"),
                    "figure": format!("{}: {:.1} dB against {} {:.1} dB ({:+.1} dB); time ratio against it {}, against the full frame {}", best.label, best.psnr, framed.label, framed.psnr, best.psnr - framed.psnr, answer.vs_best.map_or("none (not reached)".into(), |r| format!("{r:.2}")), answer.vs_full.map_or("none (not reached)".into(), |r| format!("{r:.2}"))),
                }));
            }
        }
    }
    let table = (!entries.is_empty()).then(|| Calibration {
        format: Calibration::FORMAT,
        device: s.ctx.info().name.clone(),
        source: format!("frameless bench --only equal_time, {} {}x{}, frameless {}", names.join(","), width, height, env!("CARGO_PKG_VERSION")),
        display_hz: DISPLAY_HZ,
        moving: entries,
        still: if still_exact { StrategyMethod::Still } else { StrategyMethod::Framed { image_sample_distance: 1.0 } },
    });
    let _ = writeln!(
        out.report,
        "The auto strategy chose by: {}. This run's table (each moving scene's best method at its move on screen, the whole frame once still) is calibration.json{}.\n",
        s.calibration.source,
        if table.is_some() { "" } else { " (not written: no scene moved)" }
    );
    if let Some(table) = &table {
        out.write("calibration.json", &table.to_json())?;
    }
    out.json("equal_time", serde_json::json!({"rows": json, "headline": headline, "display_hz": DISPLAY_HZ, "duration_s": duration, "scored_from_s": settle, "calibration": table}));
    out.json("equal_time_summary", serde_json::Value::Array(summary));
    out.write_csv("equal_time_times.csv", csv_times)?;
    out.write_csv("equal_time.csv", csv)
}

/// A single method as a calibration table names it (`framed_distance`: a framed method's, VTK's
/// policy's mean); none for the auto strategy itself.
fn strategy_method(method: &Method, framed_distance: Option<f64>) -> Option<StrategyMethod> {
    match *method {
        Method::Framed(_) | Method::FramedVtk(_) => framed_distance.map(|d| StrategyMethod::Framed { image_sample_distance: d.max(1.0) }),
        Method::Frameless((frame_fraction, distribution, reconstruction, reproject, allocation, image_sample_distance)) => {
            Some(StrategyMethod::Frameless { distribution, filter: reconstruction.filter_name(), reproject, allocation, image_sample_distance, frame_fraction })
        }
        Method::Auto => None,
    }
}

/// How often the auto strategy chose each method, by name.
fn choices(chosen: &[String]) -> serde_json::Value {
    let mut counts: std::collections::BTreeMap<&str, u32> = std::collections::BTreeMap::new();
    for c in chosen {
        *counts.entry(c.as_str()).or_default() += 1;
    }
    serde_json::json!(counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::volume::VolumeSpec;

    /// The two views of the quick suite's data sets at the record's and the quick suite's sizes:
    /// the close-up shows the box in at least 80% of the pixels, the default view is the
    /// experiments' base camera and shows it in a smaller share, background around it.
    #[test]
    fn each_view_shows_the_box_as_it_says() {
        for spec in ["chameleon@64", "jet@64"] {
            let volume = VolumeSpec::parse(spec, None).unwrap().load().unwrap();
            for (width, height) in [(256, 256), (192, 144)] {
                let (close, near) = View::CloseUp.camera(&volume, width, height);
                let (default, far) = View::Default.camera(&volume, width, height);
                assert!(near >= CLOSE_UP_COVERAGE && near <= 1.0, "{spec} close up: {near}");
                assert_eq!(default, super::super::base_camera(), "{spec}");
                assert!(far > 0.05 && far < near && far < CLOSE_UP_COVERAGE, "{spec} default view: {far}");
                assert!((close.eye - close.target).length() < (default.eye - default.target).length());
            }
        }
        assert_eq!("default-view".parse::<View>().unwrap(), View::Default);
        assert!("far".parse::<View>().unwrap_err().contains("close-up, default-view"));
    }
}
