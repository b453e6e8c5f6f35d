//! `--strategy auto` on the renderers: per image the method `strategy::Calibration` names for
//! the camera's move on screen (framed at some image sample distance, a frameless loop of the
//! table, or the whole framed frame once the camera stands still, which is then not made again
//! until the camera moves), with the preview before a still render
//! (`strategy::preview_before_still`). `frameless run --strategy auto`, `frameless view
//! --strategy auto` and equal_time's auto lane make their images here; the frameless renderers keep their deep buffers while
//! another method runs, and one taking over from a framed image is seeded from it first.

use crate::data::camera::Camera;
use crate::data::settings::Allocation;
use crate::data::transfer::TransferFunction;
use crate::data::volume::Volume;
use crate::framed::render::{Frame, FramedRenderer};
use crate::frameless::reconstruct::{Filter, Reconstruction};
use crate::frameless::sample::Distribution;
use crate::frameless::{FramelessRenderer, FramelessSettings};
use crate::gpu::Context;
use crate::measure::stats::Summary;
use crate::strategy::{Calibration, Method, Situation, PREVIEW_DISTANCES};
use crate::Error;

/// The display's rate the move on screen is measured per frame of, Hz (the table's moves are
/// per display frame of this rate).
pub const DISPLAY_HZ: f64 = 60.0;

/// A frameless method's settings over `base`: its time budget `fraction` of a framed frame's
/// `frame_ms`, the sample count to start from where a sample costs 1.5 framed rays (of the
/// made image, which has 1/distance^2 of the pixels), depth 4 for Dayal's filter, and about 64
/// samples a leaf (at most `base`'s leaves).
pub fn frameless_settings(base: &FramelessSettings, frame_ms: f64, fraction: f64, distribution: Distribution, reconstruction: Reconstruction, reproject: bool, allocation: Allocation, image_sample_distance: f64) -> FramelessSettings {
    let ratio = (fraction / 1.5 * image_sample_distance * image_sample_distance).clamp(0.005, 1.0);
    let depth = if matches!(reconstruction.filter, Filter::Dayal { .. }) { 4 } else { 1 };
    let settings = base.with(|c| {
        c.sampler.ratio = ratio;
        c.sampler.distribution = distribution;
        c.reconstruction = reconstruction;
        c.sampler.budget_ms = fraction * frame_ms;
        c.sampler.depth = depth;
        c.sampler.reproject = reproject;
        c.sampler.allocation = allocation;
        c.sampler.image_sample_distance = image_sample_distance;
    });
    let leaves = (settings.made().samples_per_iteration() / 64).next_power_of_two().clamp(16, base.sampler.leaves);
    settings.with(|c| c.sampler.leaves = leaves)
}

/// The GPU time of a framed image: its ray casting and upscaling (not the copy to the host,
/// which a display would not make), s.
pub fn framed_seconds(frame: &Frame) -> f64 {
    (frame.times.ms("raycast") + frame.times.ms("upscale")) / 1e3
}

/// A whole framed frame's GPU time at `camera`, ms: the median of 5 renders (the frame cost
/// the calibration table is looked up by, and what its frameless methods' budgets divide).
pub fn frame_ms(renderer: &mut FramedRenderer, camera: &Camera) -> Result<f64, Error> {
    let ms = (0..5).map(|_| renderer.render(camera).map(|f| framed_seconds(&f) * 1e3)).collect::<Result<Vec<_>, _>>()?;
    Ok(Summary::of(&ms).median)
}

/// One image the auto strategy made.
pub struct Made {
    /// The method that made it.
    pub method: Method,
    /// Its GPU time, s.
    pub seconds: f64,
    /// The image at the shown size.
    pub image: Vec<[f32; 4]>,
    /// Whether it was the still render: nothing more to make until the camera moves.
    pub rests: bool,
}

/// Where the last image lies on the device, for a display to draw it.
pub enum Shown<'a> {
    /// A framed image at the shown size (f32 RGBA), and that size.
    Framed(&'a crate::gpu::Buffer, (u32, u32)),
    /// A frameless renderer's image (`FramelessRenderer::display_inputs`).
    Frameless(&'a FramelessRenderer),
}

/// The cameras the auto strategy looked at and when (s), the oldest first: from the newest one
/// at least a display interval old to the last.
pub struct Looks(std::collections::VecDeque<(f64, Camera)>);

impl Looks {
    /// The first camera, looked at at 0 s.
    pub fn new(first: Camera) -> Looks {
        Looks(std::collections::VecDeque::from([(0.0, first)]))
    }

    /// Whether `camera` differs from the one last looked at; where it does not, it is looked at
    /// again at `t`.
    pub fn moved(&mut self, t: f64, camera: &Camera) -> bool {
        if self.0.back().is_some_and(|(_, c)| c == camera) {
            self.remember(t, camera);
            return false;
        }
        true
    }

    /// Keeps `camera` as looked at at `t` (`forget`ting first).
    fn remember(&mut self, t: f64, camera: &Camera) {
        self.forget(t);
        self.0.push_back((t, *camera));
    }

    /// Of the looks before `t`, keeps those from the newest one at least a display interval
    /// before it on.
    fn forget(&mut self, t: f64) {
        while self.0.len() > 1 && t - self.0[1].0 >= 1.0 / DISPLAY_HZ - 1e-9 {
            self.0.pop_front();
        }
    }

    /// Looks at `camera` at `t` for a box centred at the origin with half sides `half`, shown
    /// in an image of `size`: the move on screen per display frame, as a share of the image's
    /// height (0 where the camera is the last one's), measured from the newest camera looked at
    /// at least a display interval before (the oldest where none is: the table's moves are
    /// between display frames, and images made faster than the display would see a fraction of
    /// them); and the share of the pixels that show the box (on a grid of at most 64 rows).
    pub fn look(&mut self, t: f64, camera: &Camera, half: glam::DVec3, size: (u32, u32)) -> (f64, f64) {
        let (width, height) = size;
        self.forget(t);
        let moved = match (self.0.back(), self.0.front()) {
            (Some((_, last)), _) if last == camera => 0.0,
            (_, Some(&(t0, c0))) => c0.screen_motion(camera, half, width, height) / height.max(1) as f64 / ((t - t0) * DISPLAY_HZ).max(1.0),
            _ => 0.0,
        };
        self.remember(t, camera);
        let rows = height.clamp(1, 64);
        let columns = ((width as u64 * rows as u64) / height.max(1) as u64).max(1) as u32;
        (moved, camera.box_coverage(half, columns, rows))
    }
}

/// The auto strategy's renderers and what it has seen.
pub struct AutoRenderer {
    /// Whether `make` reads each image back to the host (`Made::image`; `set_readback`).
    readback: bool,
    /// The method of the last image made (none before the first).
    last: Option<Method>,
    /// The table it chooses by.
    pub table: Calibration,
    /// The framed image made smaller (upscaled to the shown size).
    framed: Box<FramedRenderer>,
    /// The whole framed frame (the still render).
    whole: Box<FramedRenderer>,
    /// Where the last image was framed: whether by `whole`, and its camera (what a frameless
    /// renderer taking over is seeded from).
    last_framed: Option<(bool, Camera)>,
    /// A renderer for each frameless method of the table.
    frameless: Vec<(Method, FramelessRenderer)>,
    /// A whole framed frame's GPU time at the first camera, ms (`frame_ms`, or as given).
    pub frame_ms: f64,
    /// The volume box's half sides and the shown image's size, for the move on screen.
    half: glam::DVec3,
    size: (u32, u32),
    /// The cameras looked at.
    seen: Looks,
    /// The method of each image (`Method::describe`).
    pub chosen: Vec<String>,
    /// The GPU time of the last whole frame, s (at first a framed frame's time at the first
    /// camera).
    still_s: f64,
    /// The GPU time of the last framed image made smaller at each distance, s (at first the
    /// median of 3 at the first camera), for the preview before a still render.
    framed_s: Vec<(f64, f64)>,
    /// The whole frame's GPU time over the framed image's at each distance at the first camera:
    /// what scales a smaller image's time at the current view to the whole frame's there.
    whole_over: Vec<(f64, f64)>,
}

/// The whole frame after a preview is taken to cost this much more than its estimate
/// (`strategy::preview_before_still`'s margin): a view's cost is only known once it is
/// rendered, and a preview that pushes the exact image past its display instant costs a
/// display frame.
const STILL_MARGIN: f64 = 1.15;

impl AutoRenderer {
    /// The renderers of `table` for `volume` shown as `base` says (its size, its settings
    /// under each frameless method's), a whole framed frame taking `frame_ms` at `first` (the
    /// first camera; none: measured here, `frame_ms`): each frameless renderer is tuned on
    /// `tune` iterations of it, the preview distances timed there (the median of 3).
    pub fn new(ctx: &Context, volume: &Volume, tf: &TransferFunction, base: &FramelessSettings, table: Calibration, first: &Camera, frame_ms: Option<f64>, tune: u32) -> Result<AutoRenderer, Error> {
        let mut whole = FramedRenderer::new(ctx, volume.clone(), tf, base.render())?;
        let frame_ms = match frame_ms {
            Some(ms) => ms,
            None => self::frame_ms(&mut whole, first)?,
        };
        let mut frameless: Vec<(Method, FramelessRenderer)> = Vec::new();
        for entry in &table.moving {
            if let Method::Frameless { distribution, filter, reproject, allocation, image_sample_distance, frame_fraction } = entry.method {
                if frameless.iter().any(|(m, _)| *m == entry.method) {
                    continue;
                }
                let reconstruction = Reconstruction { filter: Filter::default_of(filter.kind), hit: filter.hit };
                let settings = frameless_settings(base, frame_ms, frame_fraction, distribution, reconstruction, reproject, allocation, image_sample_distance);
                let mut renderer = FramelessRenderer::new(ctx, volume.clone(), tf, settings)?;
                for _ in 0..tune {
                    renderer.iterate(first)?;
                }
                frameless.push((entry.method, renderer));
            }
        }
        let shown = base.with(|c| c.sampler.image_sample_distance = 2.0);
        let mut framed = FramedRenderer::upscaled(ctx, volume.clone(), tf, shown.made().render(), shown.size())?;
        let mut framed_s = Vec::new();
        for d in PREVIEW_DISTANCES {
            framed.set_image_sample_distance(d)?;
            let seconds = (0..3).map(|_| framed.render(first).map(|f| framed_seconds(&f))).collect::<Result<Vec<_>, _>>()?;
            framed_s.push((d, Summary::of(&seconds).median));
        }
        let whole_over = framed_s.iter().map(|&(d, s)| (d, frame_ms / 1e3 / s.max(1e-9))).collect();
        let half = glam::DVec3::from_array(volume.world_size()) / 2.0;
        Ok(AutoRenderer { readback: true, last: None, table, framed: Box::new(framed), whole: Box::new(whole), last_framed: None, frameless, frame_ms, half, size: base.size(), seen: Looks::new(*first), chosen: Vec::new(), still_s: frame_ms / 1e3, framed_s, whole_over })
    }

    /// Whether `make` reads each image back to the host (on at first); off, `Made::image` is
    /// empty and the image stays on the device for a display to draw (`shown`).
    pub fn set_readback(&mut self, on: bool) {
        self.readback = on;
        self.framed.set_readback(on);
        self.whole.set_readback(on);
    }

    /// Whether it rests: the last image was the still render, and nothing is made again until
    /// the camera moves.
    pub fn resting(&self) -> bool {
        self.last == Some(Method::Still)
    }

    /// The method of the last image made (none before the first).
    pub fn last(&self) -> Option<Method> {
        self.last
    }

    /// The next image of an interactive caller (`run`, `view`) at `t` s: none where it rests
    /// and the camera has not moved, else the image `make` makes (the camera's stop is seen
    /// one look later, as no move).
    pub fn next(&mut self, t: f64, camera: &Camera) -> Result<Option<Made>, Error> {
        if self.resting() && !self.moved(t, camera) {
            return Ok(None);
        }
        self.make(t, camera, false).map(Some)
    }

    /// Whether `camera` differs from the one last looked at; where it does not, it is looked at
    /// again at `t` (the auto strategy at rest looks at the camera each display instant).
    pub fn moved(&mut self, t: f64, camera: &Camera) -> bool {
        self.seen.moved(t, camera)
    }

    /// What the table is looked up by at `t` with `camera` (`Looks::look`), which becomes the
    /// last camera looked at.
    fn look(&mut self, t: f64, camera: &Camera) -> Situation {
        let (screen_motion, coverage) = self.seen.look(t, camera, self.half, self.size);
        Situation { screen_motion, frames_per_display: self.frame_ms * DISPLAY_HZ / 1e3, coverage }
    }

    /// The last GPU time of the framed image made smaller at `distance`, s.
    fn framed_time(&self, distance: f64) -> Option<f64> {
        self.framed_s.iter().find(|(d, _)| *d == distance).map(|(_, s)| *s)
    }

    /// The whole frame's GPU time at the camera of the last image, s, as far as it is known: the
    /// last whole frame's, or more where the last image was framed smaller and its time, scaled
    /// by the two's ratio at the first camera, says the view has grown dearer since.
    fn still_estimate(&self) -> f64 {
        let scaled = match self.last {
            Some(Method::Framed { image_sample_distance: d }) if d > 1.0 => self.framed_time(d).zip(self.whole_over.iter().find(|(e, _)| *e == d).map(|(_, r)| *r)).map(|(s, r)| s * r),
            _ => None,
        };
        scaled.map_or(self.still_s, |s| s.max(self.still_s))
    }

    /// Keeps `seconds` as the last GPU time at `distance`.
    fn timed(&mut self, distance: f64, seconds: f64) {
        match self.framed_s.iter_mut().find(|(d, _)| *d == distance) {
            Some(entry) => entry.1 = seconds,
            None => self.framed_s.push((distance, seconds)),
        }
    }

    /// Makes the image that starts at `start` s with `camera`, `stopped` where the camera
    /// stands still from then on (the end of an interaction, an event a viewer receives, as
    /// VTK's EndInteraction). Where the screen does not show the stopped view yet, a framed
    /// image made smaller comes first if it fits before the whole frame's display instant.
    /// A frameless renderer taking over from a framed image is first seeded from it (the
    /// `seed` stage, in the image's time; not one that reprojects, whose samples need
    /// distances), so that the switch does not flash back to its older samples.
    pub fn make(&mut self, start: f64, camera: &Camera, stopped: bool) -> Result<Made, Error> {
        let mut situation = self.look(start, camera);
        let mut method = None;
        if stopped {
            if situation.screen_motion > 0.0 && self.table.still == Method::Still {
                method = crate::strategy::preview_before_still(start, self.still_estimate(), STILL_MARGIN, DISPLAY_HZ, |d| self.framed_time(d)).map(|d| Method::Framed { image_sample_distance: d });
            }
            situation.screen_motion = 0.0;
        }
        let method = method.unwrap_or_else(|| self.table.choose(&situation).0);
        self.chosen.push(method.describe());
        let (seconds, image, rests) = match method {
            Method::Framed { image_sample_distance } if image_sample_distance > 1.0 => {
                self.framed.set_image_sample_distance(image_sample_distance)?;
                let frame = self.framed.render(camera)?;
                let seconds = framed_seconds(&frame);
                self.timed(image_sample_distance, seconds);
                self.last_framed = Some((false, *camera));
                (seconds, frame.colour, false)
            }
            // The still render, or framed at distance 1: the whole frame.
            Method::Still | Method::Framed { .. } => {
                let frame = self.whole.render(camera)?;
                self.still_s = framed_seconds(&frame);
                self.last_framed = Some((true, *camera));
                (self.still_s, frame.colour, method == Method::Still)
            }
            Method::Frameless { .. } => {
                let Some((_, r)) = self.frameless.iter_mut().find(|(m, _)| *m == method) else {
                    return Err(Error::Settings(format!("the auto strategy chose {}, which it has no renderer for", method.describe())));
                };
                let mut seconds = 0.0;
                if let Some((whole, seen)) = self.last_framed.take() {
                    if !r.settings().wants_warp() {
                        let (image, shown) = if whole { self.whole.shown_image() } else { self.framed.shown_image() };
                        seconds += r.seed(&seen, image, shown)?.total_ms() / 1e3;
                    }
                }
                let times = r.iterate(camera)?;
                let image = if self.readback { r.image()? } else { Vec::new() };
                (seconds + times.total_ms() / 1e3, image, false)
            }
        };
        self.last = Some(method);
        Ok(Made { method, seconds, image, rests })
    }

    /// The last image made, where it lies on the device (none before the first).
    pub fn shown(&self) -> Option<Shown<'_>> {
        let method = self.last?;
        Some(match method {
            Method::Framed { image_sample_distance } if image_sample_distance > 1.0 => {
                let (buffer, size) = self.framed.shown_image();
                Shown::Framed(buffer, size)
            }
            Method::Still | Method::Framed { .. } => {
                let (buffer, size) = self.whole.shown_image();
                Shown::Framed(buffer, size)
            }
            Method::Frameless { .. } => Shown::Frameless(&self.frameless.iter().find(|(m, _)| *m == method)?.1),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::camera::Motion;

    #[test]
    fn the_move_is_per_display_frame_however_fast_the_images() {
        let half = glam::DVec3::splat(0.5);
        let size = (128, 64);
        let first = crate::app::bench::base_camera();
        let path = Motion::ShiftRate(0.3, 0.0);
        let at = |t: f64| path.camera_at(&first, 0, t);
        // The move of one display frame, measured directly.
        let frame = first.screen_motion(&at(1.0 / DISPLAY_HZ), half, size.0, size.1) / size.1 as f64;
        assert!(frame > 0.0);
        // Images every 4 ms (four a display frame) and every 25 ms (1.5 display frames): from
        // the second display frame on, each look reports one display frame's move, to a few
        // per cent (the shift moves the box's points at its depth evenly).
        for step in [0.004, 0.025] {
            let mut looks = Looks::new(first);
            let mut t = 0.0;
            let mut seen = Vec::new();
            while t < 0.2 {
                t += step;
                let (moved, coverage) = looks.look(t, &at(t), half, size);
                assert!((0.0..=1.0).contains(&coverage), "{coverage}");
                if t > 2.0 / DISPLAY_HZ {
                    seen.push(moved);
                }
            }
            for moved in seen {
                assert!((moved / frame - 1.0).abs() < 0.05, "images every {step} s: {moved} against {frame} a display frame");
            }
        }
        // The camera unchanged since the last look: no move; a jump is measured from the newest
        // look a display frame old (at 0.01 s: 1.2 display frames before 0.03 s).
        let mut looks = Looks::new(first);
        assert_eq!(looks.look(0.01, &first, half, size).0, 0.0);
        assert!(!looks.moved(0.02, &first));
        let jumped = Motion::Jump(0.2, 0.0, 0.0).camera_at(&first, 0, 1.0);
        let jump = first.screen_motion(&jumped, half, size.0, size.1) / size.1 as f64;
        assert!(looks.moved(0.03, &jumped));
        assert!((looks.look(0.03, &jumped, half, size).0 - jump / 1.2).abs() < 1e-9);
    }
}
