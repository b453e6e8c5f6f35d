//! `equal_error`: what our framed ray caster needs to reach a peer's error, and the front of
//! time against error over step, classification and adaptive steps jointly.
//!
//! The error of an image is against its own renderer's converged image of the same camera:
//! ours against a framed image at step 1/8, pre-integrated (`classification`'s reference; the
//! report states how far the post-classified image at 1/8 lies from it), a peer's against the
//! peer's own image at step 1/8 (`scripts/peer-vtk --equal-error` measures it). Each then
//! counts the error of its step alone, not the ways two renderers differ by construction
//! (interpolation, fixed-point arithmetic), which the peer script reports beside as the
//! images' difference.
//!
//! The peers come from a peer file (`bench --peer FILE`: each case a scene file, the peer's
//! ms per image and PSNR, and the ratio of its time to ours at the default configuration taken
//! in turns). Without one, each data set of the run is a case through the default transfer
//! function from the turned cameras, and the peer is our own default (post-classified, step 1,
//! fixed steps): the cheapest configuration as accurate as the default.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::classification::{self, front_of, ADAPTIVE, REFERENCE_STEP};
use super::measure::cell;
use super::report::{Csv, Report};
use super::{turned_cameras, Setup};
use crate::data::camera::Camera;
use crate::data::settings::Classification;
use crate::data::transfer::TransferFunction;
use crate::data::volume::Volume;
use crate::framed::raycast::RenderSettings;
use crate::framed::render::FramedRenderer;
use crate::measure::quality;
use crate::measure::stats::Summary;
use crate::Error;

/// The steps searched, voxels.
const STEPS: [f64; 8] = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0];

/// The configurations searched: each classification at each step, with fixed and adaptive
/// steps (`raycast.adaptive`; 0 off).
fn configurations() -> Vec<(Classification, f64, f64)> {
    [Classification::Post, Classification::Preintegrated].into_iter().flat_map(|c| STEPS.into_iter().flat_map(move |step| [(c, step, 0.0), (c, step, ADAPTIVE)])).collect()
}

/// The default configuration, against which the peer's time was taken in turns.
const DEFAULT: (Classification, f64, f64) = (Classification::Post, 1.0, 0.0);

/// The ways of stepping searched at a peer's error: each classification with fixed and with
/// adaptive steps (the adaptive steps' error; 0 off).
const MODES: [(Classification, f64); 4] = [(Classification::Post, 0.0), (Classification::Post, ADAPTIVE), (Classification::Preintegrated, 0.0), (Classification::Preintegrated, ADAPTIVE)];

/// The longest step searched for, voxels; the shortest is the reference's.
const LONGEST_STEP: f64 = 8.0;

/// Bisection rounds on the step's logarithm: the step found lies within 2^(6/2^7), 3%, of the
/// longest that reaches the error (the error falls as the step grows on every grid measured).
const SEARCH_ROUNDS: u32 = 7;

/// A peer file: the cases `scripts/peer-vtk --equal-error` measured.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeerFile {
    /// Each case: a scene and the peers measured on it.
    pub cases: Vec<PeerCase>,
}

/// One volume, image and camera (a scene file) and the peers measured there.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeerCase {
    /// What the tables call it (`chameleon@256, 512x512`).
    pub label: String,
    /// The scene file: volume, transfer function, image, explicit camera, early termination;
    /// relative to the peer file.
    pub scene: PathBuf,
    /// The peers measured on it.
    pub peers: Vec<Peer>,
}

/// A peer's measurement at its default step.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Peer {
    /// Its name (`vtkFixedPointVolumeRayCastMapper`).
    pub peer: String,
    /// Its ms per image.
    pub ms: f64,
    /// Its PSNR against its own converged image.
    pub psnr_db: f64,
    /// Its time over ours at the default configuration, taken in turns (none: its ms over
    /// ours as measured here).
    #[serde(default)]
    pub ratio_at_default: Option<f64>,
    /// The speed-up the goal asks for at equal error (none: no goal).
    #[serde(default)]
    pub goal: Option<f64>,
}

impl PeerFile {
    /// Reads a peer file; its scenes' paths become relative to the working folder.
    pub fn load(path: &Path) -> Result<PeerFile, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Input(format!("peer file {}: {e}", path.display())))?;
        let mut file: PeerFile = serde_json::from_str(&text).map_err(|e| Error::Settings(format!("peer file {}: {e}", path.display())))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        for case in &mut file.cases {
            if case.scene.is_relative() {
                case.scene = dir.join(&case.scene);
            }
        }
        if file.cases.is_empty() {
            return Err(Error::Settings(format!("peer file {}: no cases", path.display())));
        }
        for case in &file.cases {
            for peer in &case.peers {
                let positive = |v: f64| v.is_finite() && v > 0.0;
                if !positive(peer.ms) || !peer.psnr_db.is_finite() || !peer.ratio_at_default.map_or(true, positive) || !peer.goal.map_or(true, positive) {
                    return Err(Error::Settings(format!("peer file {}: case {:?}, peer {:?}: ms, ratio_at_default and goal must be positive and psnr_db finite", path.display(), case.label, peer.peer)));
                }
            }
        }
        Ok(file)
    }
}

/// A case made ready: its volume, transfer function, settings and cameras.
pub(crate) struct Case {
    label: String,
    volume: Volume,
    tf: TransferFunction,
    settings: RenderSettings,
    cameras: Vec<Camera>,
    /// None: our own default is the peer.
    peers: Option<Vec<Peer>>,
}

/// Loads each case of a peer file: the scene resolved, its volume and transfer function read.
pub(crate) fn cases_of(file: &PeerFile, s: &crate::gpu::Context) -> Result<Vec<Case>, Error> {
    file.cases
        .iter()
        .map(|case| {
            let scene = crate::scene::Scene::load(&case.scene).map_err(Error::Settings)?.resolve().map_err(|e| Error::Settings(format!("scene {}: {e}", case.scene.display())))?;
            let settings = scene.settings.render();
            scene.volume.check_fits_before_load(s.info().max_image_dimension_3d, s.info().device_local_heap_bytes, crate::framed::raycast::streamable(&settings.raycast))?;
            let volume = scene.volume.load()?.oriented(scene.orientation);
            let tf = TransferFunction::from_spec(&scene.tf)?;
            Ok(Case { label: case.label.clone(), volume, tf, settings, cameras: vec![scene.camera], peers: Some(case.peers.clone()) })
        })
        .collect()
}

/// The cases of a run without a peer file: each data set from the turned cameras.
fn own_cases(s: &Setup) -> Vec<Case> {
    s.volumes.iter().map(|(spec, volume)| Case { label: spec.clone(), volume: volume.clone(), tf: s.bone.clone(), settings: s.base.render(), cameras: turned_cameras(), peers: None }).collect()
}

/// Progress ticks: each configuration of the grid at each camera of each case, then per peer
/// each search's rounds and the candidates' timing.
pub(super) fn ticks(s: &Setup) -> u64 {
    let (cameras, peers): (usize, usize) = match &s.peers {
        Some(cases) => (cases.iter().map(|c| c.cameras.len()).sum(), cases.iter().map(|c| c.peers.as_ref().map_or(1, |p| p.len())).sum()),
        None => (s.volumes.len() * turned_cameras().len(), s.volumes.len()),
    };
    (cameras * configurations().len() + peers * (MODES.len() * (SEARCH_ROUNDS as usize + 1) + 1)) as u64
}

/// The error of one configuration on a case: the PSNR of the mean squared error over its
/// cameras against `truth`.
fn psnr_of(s: &Setup, case: &Case, truth: &[Vec<[f32; 4]>], settings: RenderSettings) -> Result<f64, Error> {
    let mut renderer = FramedRenderer::new(s.ctx, case.volume.clone(), &case.tf, settings)?;
    let errors: Vec<f64> = case.cameras.iter().zip(truth).map(|(c, t)| renderer.render(c).map(|f| quality::mse(&f.colour, t))).collect::<Result<_, _>>()?;
    Ok(mean_psnr(&errors))
}

/// The longest step, to within SEARCH_ROUNDS of bisection on its logarithm between the
/// reference's step and LONGEST_STEP, at which `settings_at(step)` is at least `target` dB:
/// (step, its PSNR), or none where the shortest is not.
fn longest_step(s: &Setup, case: &Case, truth: &[Vec<[f32; 4]>], target: f64, settings_at: impl Fn(f64) -> RenderSettings, tick: &mut dyn FnMut()) -> Result<Option<(f64, f64)>, Error> {
    let (mut low, mut high) = (REFERENCE_STEP.log2(), LONGEST_STEP.log2());
    let mut reached = psnr_of(s, case, truth, settings_at(REFERENCE_STEP))?;
    tick();
    if reached < target {
        (0..SEARCH_ROUNDS).for_each(|_| tick());
        return Ok(None);
    }
    for _ in 0..SEARCH_ROUNDS {
        let middle = 0.5 * (low + high);
        // A step of four decimals, as a setting is written.
        let step = (middle.exp2() * 1e4).round() / 1e4;
        let psnr = psnr_of(s, case, truth, settings_at(step))?;
        if psnr >= target {
            (low, reached) = (step.log2(), psnr);
        } else {
            high = middle;
        }
        tick();
    }
    Ok(Some((low.exp2(), reached)))
}

/// One configuration measured on a case.
struct Point {
    classification: Classification,
    step: f64,
    adaptive: f64,
    time: Summary,
    psnr_db: f64,
}

/// Per case, the reference at each camera, then every configuration `s.plan.iterations` times
/// at each camera, interleaved (timed: the `raycast` stage; the first image scored); writes the
/// grid with its front, the rows at each peer's error, `equal_error.csv` and the JSON.
pub(super) fn equal_error(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let own;
    let cases: &[Case] = match &s.peers {
        Some(cases) => cases,
        None => {
            own = own_cases(s);
            &own
        }
    };
    let configurations = configurations();
    let mut csv = Csv::new(&["case", "classification", "step", "adaptive", "ms_mean", "ms_sigma", "ms_min", "psnr_db", "front"]);
    let mut grid_json = Vec::new();
    let mut rows_json = Vec::new();
    let _ = writeln!(
        out.report,
        "\n## Equal error: the time to reach a peer's error\n\nThe framed ray caster, {} images at each configuration and camera (GPU time of the `raycast` stage: mean ± sigma, min, n), the configurations' renders interleaved: post-classified and pre-integrated, fixed and adaptive steps (`raycast.adaptive = {ADAPTIVE}`), at steps {}. The error: PSNR of the mean squared error over the cameras against our framed image at step {REFERENCE_STEP}, pre-integrated; a peer's against its own image at step {REFERENCE_STEP}. `on the front`: no other configuration as fast (by the mean) and as accurate, and better in one. At each peer's error, for each way of stepping (post-classified or pre-integrated, fixed or adaptive steps) the longest step at least as accurate, found by bisection ({SEARCH_ROUNDS} rounds on the step's logarithm between {REFERENCE_STEP} and {LONGEST_STEP}, images scored, not timed); those and the default (post, step 1) then timed side by side, the fastest by the mean chosen; its speed-up is the peer's time over ours at the default (taken in turns by the peer script, or measured here) times our default's time over the chosen one's.\n",
        s.plan.iterations,
        STEPS.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(", ")
    );
    for case in cases {
        let with = |(classification, step, adaptive): (Classification, f64, f64)| -> RenderSettings { case.settings.with(|r| { r.raycast.classification = classification; r.raycast.step = step; r.raycast.adaptive = adaptive; }) };
        let (truth, spread_db) = classification::converged(s.ctx, &case.volume, &case.tf, &case.cameras, |c| with((c, REFERENCE_STEP, 0.0)))?;
        let (times, errors) = interleaved(s, case, &configurations.iter().map(|&c| with(c)).collect::<Vec<_>>(), &truth, &mut || (0..configurations.len()).for_each(|_| out.progress.tick()))?;
        let points: Vec<Point> = configurations.iter().enumerate().map(|(i, &(classification, step, adaptive))| Point { classification, step, adaptive, time: times[i], psnr_db: mean_psnr(&errors[i]) }).collect();
        let front = front_of(&points.iter().map(|p| (p.time.mean, p.psnr_db)).collect::<Vec<_>>());
        let _ = writeln!(
            out.report,
            "### {}\n\n{}x{}, {} camera(s); post-classified at step {REFERENCE_STEP} shows {spread_db:.1} dB against the reference.\n\n| classification | step | adaptive | GPU ms (raycast) | PSNR dB | on the front |\n|---|---|---|---|---|---|",
            case.label,
            case.settings.image.width,
            case.settings.image.height,
            case.cameras.len()
        );
        for (p, &on) in points.iter().zip(&front) {
            let _ = writeln!(out.report, "| {} | {} | {} | {} | {:.2} | {} |", p.classification.name(), p.step, adaptive_cell(p.adaptive), cell(p.time), p.psnr_db, if on { "yes" } else { "" });
            csv.row(&[case.label.clone(), p.classification.name().to_string(), p.step.to_string(), p.adaptive.to_string(), format!("{:.4}", p.time.mean), format!("{:.4}", p.time.sigma), format!("{:.4}", p.time.min), format!("{:.4}", p.psnr_db), on.to_string()]);
            grid_json.push(serde_json::json!({ "case": case.label, "classification": p.classification.name(), "step": p.step, "adaptive": p.adaptive, "ms": { "mean": p.time.mean, "sigma": p.time.sigma, "min": p.time.min, "runs": p.time.runs }, "psnr_db": p.psnr_db, "front": on }));
        }
        let default = points.iter().find(|p| (p.classification, p.step, p.adaptive) == DEFAULT).ok_or_else(|| Error::Settings("equal_error: the default configuration is not searched".into()))?;
        let peers = case.peers.clone().unwrap_or_else(|| vec![Peer { peer: "frameless default (post, step 1)".into(), ms: default.time.mean, psnr_db: default.psnr_db, ratio_at_default: Some(1.0), goal: None }]);
        let _ = writeln!(out.report, "\n| {} | peer ms | peer PSNR dB | ours ms | ours PSNR dB | step | classification | adaptive | speed-up (means; minima) | goal | the other ways of stepping at that error |\n|---|---|---|---|---|---|---|---|---|---|---|", case.label);
        for peer in &peers {
            // Per way of stepping, the longest step at least as accurate as the peer; then those
            // and the default timed side by side.
            let mut found = Vec::new();
            for &(classification, adaptive) in &MODES {
                if let Some((step, psnr)) = longest_step(s, case, &truth, peer.psnr_db, |step| with((classification, step, adaptive)), &mut || out.progress.tick())? {
                    found.push(((classification, step, adaptive), psnr));
                }
            }
            // The default first, each configuration once (a search may end at the default).
            let mut timed: Vec<(Classification, f64, f64)> = vec![DEFAULT];
            for f in &found {
                if !timed.contains(&f.0) {
                    timed.push(f.0);
                }
            }
            let (times, _) = interleaved(s, case, &timed.iter().map(|&c| with(c)).collect::<Vec<_>>(), &truth, &mut || ())?;
            out.progress.tick();
            let default_time = times[0];
            let candidates: Vec<Summary> = found.iter().map(|f| times[timed.iter().position(|&c| c == f.0).unwrap_or(0)]).collect();
            let candidates = &candidates[..];
            let at_default = peer.ratio_at_default.unwrap_or(peer.ms / default_time.mean);
            let goal_of = |speedup: f64, speedup_min: f64| peer.goal.map(|g| speedup >= g && speedup_min >= g);
            let chosen = found.iter().zip(candidates).min_by(|a, b| a.1.mean.total_cmp(&b.1.mean));
            let others: Vec<serde_json::Value> = found.iter().zip(candidates).map(|(((c, step, adaptive), psnr), t)| serde_json::json!({ "classification": c.name(), "step": step, "adaptive": adaptive, "psnr_db": psnr, "ms": { "mean": t.mean, "sigma": t.sigma, "min": t.min, "runs": t.runs } })).collect();
            let others_cell = found.iter().zip(candidates).map(|(((c, step, adaptive), psnr), t)| format!("{} {step:.3}{}: {:.2} ms, {psnr:.2} dB", c.name(), if *adaptive > 0.0 { " adaptive" } else { "" }, t.mean)).collect::<Vec<_>>().join("; ");
            match chosen {
                Some((&((classification, step, adaptive), psnr), &time)) => {
                    let (speedup, speedup_min) = (at_default * default_time.mean / time.mean, at_default * default_time.min / time.min);
                    let goal = peer.goal.map_or(String::new(), |g| format!("{g}x: {}", if goal_of(speedup, speedup_min) == Some(true) { "met" } else { "not met" }));
                    let _ = writeln!(out.report, "| {} | {:.1} | {:.2} | {} | {psnr:.2} | {step:.3} | {} | {} | {speedup:.2}x; {speedup_min:.2}x | {goal} | {others_cell} |", peer.peer, peer.ms, peer.psnr_db, cell(time), classification.name(), adaptive_cell(adaptive));
                    rows_json.push(serde_json::json!({ "volume": case.label, "peer": peer.peer, "peer_ms": peer.ms, "peer_psnr_db": peer.psnr_db, "ours_ms": time.mean, "ours_ms_min": time.min, "ours_ms_sigma": time.sigma, "ours_psnr_db": psnr, "step": step, "classification": classification.name(), "adaptive": adaptive, "default_ms": { "mean": default_time.mean, "min": default_time.min }, "ratio_at_default": at_default, "speedup": speedup, "speedup_min": speedup_min, "goal": peer.goal, "met": goal_of(speedup, speedup_min), "candidates": others }));
                }
                None => {
                    let best = points.iter().map(|p| p.psnr_db).fold(f64::NEG_INFINITY, f64::max);
                    let _ = writeln!(out.report, "| {} | {:.1} | {:.2} | (not reached: at most {best:.2} dB on the grid) | | | | | | {} | |", peer.peer, peer.ms, peer.psnr_db, peer.goal.map_or(String::new(), |g| format!("{g}x: not met")));
                    rows_json.push(serde_json::json!({ "volume": case.label, "peer": peer.peer, "peer_ms": peer.ms, "peer_psnr_db": peer.psnr_db, "ours_ms": null, "ours_psnr_db": best, "step": null, "classification": null, "adaptive": null, "ratio_at_default": at_default, "speedup": null, "speedup_min": null, "goal": peer.goal, "met": peer.goal.map(|_| false), "candidates": others }));
                }
            }
        }
        let _ = writeln!(out.report);
    }
    out.write_csv("equal_error.csv", csv)?;
    out.json("equal_error", serde_json::json!({ "reference": format!("framed, pre-integrated, step {REFERENCE_STEP}"), "peers": if s.peers.is_some() { "peer file" } else { "our default" }, "grid": grid_json, "rows": rows_json }));
    Ok(())
}

/// Each of `settings` timed and scored on the case (`classification::interleaved`).
fn interleaved(s: &Setup, case: &Case, settings: &[RenderSettings], truth: &[Vec<[f32; 4]>], tick: &mut dyn FnMut()) -> Result<(Vec<Summary>, Vec<Vec<f64>>), Error> {
    let mut renderers: Vec<FramedRenderer> = settings.iter().map(|c| FramedRenderer::new(s.ctx, case.volume.clone(), &case.tf, c.clone())).collect::<Result<_, _>>()?;
    classification::interleaved(&mut renderers, &case.cameras, truth, s.plan.iterations, tick)
}

/// PSNR of the mean of mean squared errors.
fn mean_psnr(errors: &[f64]) -> f64 {
    quality::psnr_of_mse(errors.iter().sum::<f64>() / errors.len().max(1) as f64)
}

fn adaptive_cell(adaptive: f64) -> String {
    if adaptive > 0.0 { adaptive.to_string() } else { "off".to_string() }
}
