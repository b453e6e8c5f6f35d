//! The display model of `equal_time`: each method's images back to back on its own clock,
//! and the newest completed one on screen at each display instant.

use super::super::fringe::Pooled;
use crate::data::camera::Camera;
use crate::framed::render::FramedRenderer;
use crate::frameless::FramelessRenderer;
use crate::scene::Motion;
use crate::app::strategy::AutoRenderer;
use crate::Error;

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
pub(super) enum Renderer {
    Framed(Box<FramedRenderer>),
    /// Framed with VTK's interactive policy: the image sample distance of each frame chosen
    /// from the last frame's time to hold a desired time (`VtkPolicy`).
    FramedVtk(Box<FramedRenderer>, VtkPolicy),
    Frameless(Box<FramelessRenderer>),
    /// `--strategy auto`: per image the method its calibration table names.
    Auto(Box<AutoRenderer>),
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
/// A camera path in world time that may stop: the motion until `stop` seconds, then still at
/// the camera it reached (what a user does on letting go of the mouse).
#[derive(Clone, Copy, Debug)]
pub struct Path {
    pub motion: Motion,
    /// When the camera stops, s (none: it moves to the end).
    pub stop: Option<f64>,
}

impl Path {
    /// The camera `seconds` into the run (the motion's `camera_at`, held from the stop on).
    pub fn camera(&self, base: &Camera, index: u32, seconds: f64) -> Camera {
        self.motion.camera_at(base, index, self.stop.map_or(seconds, |stop| seconds.min(stop)))
    }

    /// Whether the camera stands still from `seconds` on.
    pub fn stopped(&self, seconds: f64) -> bool {
        self.stop.is_some_and(|stop| seconds >= stop)
    }
}

/// One method running on its own clock.
pub(super) struct Lane {
    pub label: String,
    pub renderer: Renderer,
    /// When its images were made and are shown.
    pub timeline: Timeline,
    /// The images that may still be shown, by index (the front one on screen after `advance_to`).
    pub images: std::collections::VecDeque<(usize, Vec<[f32; 4]>)>,
    pub psnr: Vec<f64>,
    pub flip: Vec<f64>,
    pub fringe: Pooled,
    /// The image sample distance of each image (VTK's policy).
    pub distances: Vec<f64>,
    /// A framed method after its still render: nothing to draw until the camera moves again.
    idle: bool,
    /// When the next image may start at the earliest, s (the auto strategy resting until the
    /// camera moves: the display instant it saw the move).
    resume_at: f64,
    /// A frameless method: the samples of each image.
    pub samples: Vec<u32>,
    /// The last score: the image index shown (none: the screen before the first) and its PSNR
    /// and FLIP, reused while neither the image nor the reference changes.
    last_score: Option<(Option<usize>, f64, f64)>,
}

/// What scoring one lane at a display instant reads and writes (disjoint from its renderer,
/// so that lanes are scored on several threads).
pub(super) struct Scoring<'a> {
    pub image: Option<(usize, &'a [[f32; 4]])>,
    pub psnr: &'a mut Vec<f64>,
    pub flip: &'a mut Vec<f64>,
    pub fringe: &'a mut Pooled,
    pub last_score: &'a mut Option<(Option<usize>, f64, f64)>,
}

impl Lane {
    pub fn new(label: String, renderer: Renderer) -> Lane {
        Lane { label, renderer, timeline: Timeline::default(), images: Default::default(), psnr: Vec::new(), flip: Vec::new(), fringe: Pooled::default(), distances: Vec::new(), idle: false, resume_at: 0.0, samples: Vec::new(), last_score: None }
    }

    /// Makes the next image, starting when the last one ended. Once the camera has stopped, a
    /// framed method makes the whole frame once with `still` (VTK's still render, which a
    /// viewer draws when the interaction ends) and then rests; a frameless one refines on.
    fn make_next(&mut self, path: &Path, base: &Camera, still: &mut FramedRenderer) -> Result<(), Error> {
        let start = self.timeline.ends.last().copied().unwrap_or(0.0).max(self.resume_at);
        let index = self.timeline.starts.len();
        let camera = path.camera(base, index as u32, start);
        // The frame's ray casting (not the copy of the image to the host, which a display
        // would not make).
        let framed_ms = |frame: &crate::framed::render::Frame| crate::app::strategy::framed_seconds(frame) * 1e3;
        let (seconds, image) = match &mut self.renderer {
            Renderer::Framed(_) | Renderer::FramedVtk(..) if path.stopped(start) => {
                let frame = still.render(&camera)?;
                self.idle = true;
                (framed_ms(&frame) / 1e3, frame.colour)
            }
            Renderer::Framed(r) => {
                let frame = r.render(&camera)?;
                (framed_ms(&frame) / 1e3, frame.colour)
            }
            Renderer::FramedVtk(r, policy) => {
                r.set_image_sample_distance(policy.distance)?;
                self.distances.push(policy.distance);
                let frame = r.render(&camera)?;
                let ms = framed_ms(&frame);
                policy.after_frame(ms);
                (ms / 1e3, frame.colour)
            }
            Renderer::Frameless(r) => {
                // Its time budget sets the sample count of the next image.
                let samples = r.samples();
                let times = r.iterate(&camera)?;
                self.samples.push(samples);
                (times.total_ms() / 1e3, r.image()?)
            }
            Renderer::Auto(auto) => {
                let made = auto.make(start, &camera, path.stopped(start))?;
                self.idle = made.rests;
                (made.seconds, made.image)
            }
        };
        self.timeline.starts.push(start);
        self.timeline.ends.push(start + seconds);
        self.images.push_back((index, image));
        Ok(())
    }

    /// Brings the lane to display instant `t`: makes images until one ends after `t` (so that
    /// the newest completed by then is known; a resting framed method makes none) and drops
    /// those no longer shown, so that the front of `images` is the one on screen
    /// (`Timeline::shown`), if any.
    pub fn advance_to(&mut self, t: f64, path: &Path, base: &Camera, still: &mut FramedRenderer) -> Result<bool, Error> {
        // The auto strategy at rest looks at the camera each display instant and starts again
        // once it has moved.
        if let (true, Renderer::Auto(auto)) = (self.idle, &mut self.renderer) {
            let camera = path.camera(base, self.timeline.starts.len() as u32, t);
            if auto.moved(t, &camera) {
                self.idle = false;
                self.resume_at = t;
            }
        }
        while !self.idle && self.timeline.ends.last().is_none_or(|&end| end <= t) {
            self.make_next(path, base, still)?;
        }
        let Some(shown) = self.timeline.shown(t) else { return Ok(false) };
        while self.images.front().is_some_and(|(index, _)| *index < shown) {
            self.images.pop_front();
        }
        Ok(true)
    }

    /// What scoring reads and writes, the image on screen (after `advance_to`; none before the
    /// first completes).
    pub fn scoring(&mut self, on_screen: bool) -> Scoring<'_> {
        let image = self.images.front().filter(|_| on_screen).map(|(index, image)| (*index, image.as_slice()));
        Scoring { image, psnr: &mut self.psnr, flip: &mut self.flip, fringe: &mut self.fringe, last_score: &mut self.last_score }
    }

    /// The GPU ms of each image that started while the camera moved (every image where the
    /// path does not stop): a framed method's still render is not one of its interactive frames.
    pub fn moving_ms(&self, path: &Path) -> Vec<f64> {
        self.timeline.starts.iter().zip(&self.timeline.ends).filter(|(start, _)| !path.stopped(**start)).map(|(a, b)| (b - a) * 1e3).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use super::super::DISPLAY_HZ;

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
