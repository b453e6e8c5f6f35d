//! Which method renders each displayed frame (plain data, no Vulkan): `frameless` (the
//! project's loop), `framed`, or `auto`, which chooses per frame from the camera's measured
//! screen motion, a whole framed frame's time against the display's interval, and whether the
//! camera is still, by a calibration table (`Calibration`). `frameless bench --only
//! equal_time` writes the table of the device it ran on (`calibration.json`: each scene's
//! motion with the method that showed the smallest error at the display); `Calibration::
//! builtin` is the one for devices that have none.
//!
//! The table's format (JSON, `format` 1): `device`, `source` (what made it), `display_hz`,
//! `moving` (entries: `scene`, `screen_motion` (the largest move on screen between display
//! frames, as a share of the image's height, while the camera moved), `frames_per_display`
//! (a whole framed frame's time over the display's interval), optionally `coverage` (the share
//! of the pixels that show the volume's box at the scene's first camera; tables without it are
//! matched without it), `method`, `label`, `psnr_db`, `lead_db` (over the best method of the
//! other kind)) and `still` (the method once the camera
//! stands still). A method is `{"kind": "framed", "image_sample_distance": D}`, `{"kind":
//! "still"}` (the whole framed frame once, then nothing until the camera moves: VTK's still
//! render) or `{"kind": "frameless", "distribution", "filter", "reproject", "allocation",
//! "image_sample_distance", "frame_fraction"}` (its time budget a fraction of a whole framed
//! frame's).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::data::settings::{choice, Allocation, FilterName};
use crate::frameless::sample::Distribution;
use crate::Error;

choice! {
    /// How each displayed frame is made.
    Strategy ("strategy") {
        /// Frameless rendering, always (the default).
        Frameless = "frameless",
        /// Framed rendering, always.
        Framed = "framed",
        /// Per frame, the method a calibration table names for the camera's motion.
        Auto = "auto",
    }
}

/// A method `auto` may choose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Method {
    /// Framed, upscaled to the shown size.
    Framed {
        /// The image sample distance (1: the whole frame).
        image_sample_distance: f64,
    },
    /// The whole framed frame once, then nothing until the camera moves again.
    Still,
    /// The frameless loop with these settings (`sampler.*`, `filter.name`).
    Frameless {
        /// `sampler.distribution`.
        distribution: Distribution,
        /// `filter.name`.
        filter: FilterName,
        /// `sampler.reproject`.
        reproject: bool,
        /// `sampler.allocation`.
        allocation: Allocation,
        /// `sampler.image_sample_distance`.
        image_sample_distance: f64,
        /// Its time budget (`sampler.budget_ms`) as a fraction of a whole framed frame's time.
        frame_fraction: f64,
    },
}

impl Method {
    /// Checks the numbers; the message names the field.
    fn check(&self) -> Result<(), String> {
        match *self {
            Method::Framed { image_sample_distance: d } | Method::Frameless { image_sample_distance: d, .. } if !(d.is_finite() && d >= 1.0) => Err(format!("image_sample_distance {d}: at least 1")),
            Method::Frameless { frame_fraction: f, .. } if !(f.is_finite() && f > 0.0 && f <= 4.0) => Err(format!("frame_fraction {f}: in (0, 4]")),
            _ => Ok(()),
        }
    }

    /// A short name for reports and the viewer's overlay.
    pub fn describe(&self) -> String {
        match self {
            Method::Framed { image_sample_distance } if *image_sample_distance == 1.0 => "framed".into(),
            Method::Framed { image_sample_distance } => format!("framed at image sample distance {image_sample_distance}"),
            Method::Still => "framed still render".into(),
            Method::Frameless { distribution, filter, reproject, image_sample_distance, frame_fraction, .. } => format!(
                "frameless {}, {filter}{}{}, {frame_fraction} of a frame",
                distribution.name(),
                if *reproject { ", reprojected" } else { "" },
                if *image_sample_distance > 1.0 { format!(", image sample distance {image_sample_distance}") } else { String::new() }
            ),
        }
    }
}

/// One scene's motion and its best method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    /// The scene it was measured on (data set and camera path).
    pub scene: String,
    /// The largest move on screen between display frames while the camera moved, as a share
    /// of the image's height (the median over the display frames it moved in).
    pub screen_motion: f64,
    /// A whole framed frame's GPU time over the display's interval.
    pub frames_per_display: f64,
    /// The share of the pixels that show the volume's box at the scene's first camera (none in
    /// tables written before it was measured: such an entry is matched by the other two).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coverage: Option<f64>,
    /// The method that showed the smallest error at the display there.
    pub method: Method,
    /// That method as the bench named it.
    pub label: String,
    /// Its PSNR at the display, dB.
    pub psnr_db: f64,
    /// Its lead over the best method of the other kind (framed or frameless), dB.
    pub lead_db: f64,
}

/// What `auto` chooses by.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// `Calibration::FORMAT`.
    pub format: u32,
    /// The device it was measured on.
    pub device: String,
    /// What made it (the command and commit, or "built in").
    pub source: String,
    /// The display's rate it was measured at, Hz.
    pub display_hz: f64,
    /// The moving scenes' entries.
    pub moving: Vec<Entry>,
    /// The method once the camera stands still.
    pub still: Method,
}

/// What `auto` sees when a frame starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Situation {
    /// The move on screen since the camera of the image shown, per display frame, as a share of
    /// the image's height (0: the camera has not moved).
    pub screen_motion: f64,
    /// A whole framed frame's GPU time over the display's interval.
    pub frames_per_display: f64,
    /// The share of the pixels that show the volume's box.
    pub coverage: f64,
}

/// Shares of the image below this compare as this (a box out of view is no logarithm).
const LEAST_COVERAGE: f64 = 1e-3;

impl Calibration {
    /// The table format this build reads and writes.
    pub const FORMAT: u32 = 1;

    /// The table for devices that have none: the one the newest docs/equal-time run wrote
    /// (lavapipe, 256x256 close-ups of chameleon@256, jet@256 and ch2; its `source` says what
    /// made it), compiled in. A table measured on the device (`calibration.json` of `bench
    /// --only equal_time`) replaces it.
    pub fn builtin() -> Result<Calibration, Error> {
        let table = Calibration::parse(include_str!("../docs/equal-time/calibration.json")).map_err(|e| Error::Settings(format!("the built-in calibration table (docs/equal-time/calibration.json): {e}")))?;
        Ok(Calibration { source: format!("built in (docs/equal-time/calibration.json: {})", table.source), ..table })
    }

    /// Reads a table; refuses another format, an empty or non-finite one, naming the field.
    pub fn load(path: &Path) -> Result<Calibration, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Settings(format!("calibration table {}: {e}", path.display())))?;
        Calibration::parse(&text).map_err(|e| Error::Settings(format!("calibration table {}: {e}", path.display())))
    }

    /// A table from its JSON text, checked as `load` checks it.
    pub fn parse(text: &str) -> Result<Calibration, String> {
        let table: Calibration = serde_json::from_str(text).map_err(|e| format!("not a calibration table: {e}"))?;
        if table.format != Calibration::FORMAT {
            return Err(format!("format {}: this build reads format {}", table.format, Calibration::FORMAT));
        }
        if table.moving.is_empty() {
            return Err("moving: no entries".into());
        }
        if !(table.display_hz.is_finite() && table.display_hz > 0.0) {
            return Err(format!("display_hz {}: a positive rate", table.display_hz));
        }
        for (k, e) in table.moving.iter().enumerate() {
            if !(e.screen_motion.is_finite() && e.screen_motion > 0.0) {
                return Err(format!("moving[{k}].screen_motion {}: a positive share of the image", e.screen_motion));
            }
            if !(e.frames_per_display.is_finite() && e.frames_per_display > 0.0) {
                return Err(format!("moving[{k}].frames_per_display {}: positive", e.frames_per_display));
            }
            if let Some(c) = e.coverage.filter(|c| !(c.is_finite() && (0.0..=1.0).contains(c))) {
                return Err(format!("moving[{k}].coverage {c}: a share of the image, in [0, 1]"));
            }
            e.method.check().map_err(|m| format!("moving[{k}].method: {m}"))?;
        }
        table.still.check().map_err(|m| format!("still: {m}"))?;
        Ok(table)
    }

    /// Several tables of one device and display rate as one (the runs of different scenes: their
    /// entries together; the still method the first's), its source naming each; refuses tables
    /// of different devices or rates, naming both.
    pub fn joined(tables: Vec<Calibration>) -> Result<Calibration, Error> {
        let mut tables = tables.into_iter();
        let Some(mut joined) = tables.next() else { return Err(Error::Settings("no calibration table to join".into())) };
        for table in tables {
            if table.device != joined.device || table.display_hz != joined.display_hz {
                return Err(Error::Settings(format!("calibration tables of {} at {} Hz and {} at {} Hz: join only one device's tables at one rate", joined.device, joined.display_hz, table.device, table.display_hz)));
            }
            joined.source = format!("{} + {}", joined.source, table.source);
            joined.moving.extend(table.moving);
        }
        Ok(joined)
    }

    /// The table as the file holds it.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// The method for `now`: `still` where the camera has not moved; else the entry nearest
    /// in screen motion, in frame cost and in the box's share of the image (where the entry
    /// has one), each compared as a ratio (the sum of the absolute logarithms), with the entry
    /// chosen.
    pub fn choose(&self, now: &Situation) -> (Method, Option<&Entry>) {
        if !(now.screen_motion > 0.0) {
            return (self.still, None);
        }
        // An infinite move (a point behind the other eye) compares as the fastest entry.
        let motion = now.screen_motion.min(1e6);
        let ratio = |a: f64, b: f64| (a / b).ln().abs();
        let covered = |c: f64| if c.is_finite() { c.max(LEAST_COVERAGE) } else { 1.0 };
        let distance = |e: &Entry| ratio(motion, e.screen_motion) + ratio(now.frames_per_display.max(1e-9), e.frames_per_display) + e.coverage.map_or(0.0, |c| ratio(covered(now.coverage), covered(c)));
        match self.moving.iter().min_by(|a, b| distance(a).total_cmp(&distance(b))) {
            Some(e) => (e.method, Some(e)),
            None => (self.still, None),
        }
    }
}

/// The first display instant (of a display at `display_hz` whose instants are the multiples of
/// its interval) that shows an image completed at `t` s: the newest image completed at or
/// before an instant is on screen.
fn shown_at(t: f64, display_hz: f64) -> f64 {
    // An image completed on an instant, to a rounding error, is shown at it.
    (t * display_hz - 1e-9).ceil()
}

/// The image sample distances a preview may use, cheapest first: those of the table's framed
/// methods and, coarser, 6 and 8 (within VTK's 1 to 10), which fit before the whole frame's
/// display instant where the finer ones do not (after a jump the screen shows the old view
/// until then: a coarse image of the new one is nearer).
pub const PREVIEW_DISTANCES: [f64; 6] = [8.0, 6.0, 4.0, 3.0, 2.0, 1.5];

/// Once the camera has stopped at a view the screen does not show yet, the whole frame takes
/// about `still_s` s and would be shown at the display instant after it: the framed image made
/// smaller to show first, if any. A preview at distance d takes `preview_s(d)` s (the time it
/// took last, none where unknown); it is made only where it completes at an earlier instant
/// than the whole frame would alone and the whole frame after it, taking `margin` times
/// `still_s` (at least 1: the view's cost is known only once rendered), still shows at that same
/// instant: a preview never delays the exact image, even where the whole frame alone took
/// `still_s` and after the preview `margin` times as long. Of those that fit, the nearest to the
/// whole frame (the smallest distance), all images starting at `start_s`.
pub fn preview_before_still(start_s: f64, still_s: f64, margin: f64, display_hz: f64, preview_s: impl Fn(f64) -> Option<f64>) -> Option<f64> {
    if !(start_s.is_finite() && still_s.is_finite() && margin.is_finite() && display_hz > 0.0) {
        return None;
    }
    let alone = shown_at(start_s + still_s, display_hz);
    let after = still_s * margin.max(1.0);
    PREVIEW_DISTANCES
        .iter()
        .rev()
        .copied()
        .find(|&d| preview_s(d).is_some_and(|p| p.is_finite() && p >= 0.0 && shown_at(start_s + p, display_hz) < alone && shown_at(start_s + p + after, display_hz) <= alone))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made table: slow motion framed smaller, fast motion frameless, still the whole
    /// frame; at two frame costs for the slow motion.
    fn table() -> Calibration {
        let frameless = Method::Frameless { distribution: Distribution::Coherent, filter: "age".parse().unwrap(), reproject: true, allocation: Allocation::Equal, image_sample_distance: 1.0, frame_fraction: 0.25 };
        let entry = |screen_motion: f64, frames_per_display: f64, method: Method| Entry { scene: "hand-made".into(), screen_motion, frames_per_display, coverage: None, method, label: method.describe(), psnr_db: 30.0, lead_db: 1.0 };
        Calibration {
            format: 1,
            device: "test".into(),
            source: "hand-made".into(),
            display_hz: 60.0,
            moving: vec![entry(0.01, 1.0, Method::Framed { image_sample_distance: 2.0 }), entry(0.01, 8.0, Method::Framed { image_sample_distance: 4.0 }), entry(0.2, 2.0, frameless)],
            still: Method::Still,
        }
    }

    #[test]
    fn auto_follows_the_table() {
        let t = table();
        let at = |screen_motion: f64, frames_per_display: f64| t.choose(&Situation { screen_motion, frames_per_display, coverage: 1.0 }).0;
        // Still: the whole frame; a slow rotation on a fast device: framed at 2; the same
        // rotation where a frame costs 6 display intervals: framed at 4; a jump: frameless.
        assert_eq!(at(0.0, 1.0), Method::Still);
        assert_eq!(at(0.012, 1.2), Method::Framed { image_sample_distance: 2.0 });
        assert_eq!(at(0.012, 6.0), Method::Framed { image_sample_distance: 4.0 });
        assert!(matches!(at(0.3, 2.0), Method::Frameless { reproject: true, .. }));
        // A camera behind the eye moves infinitely far on screen: the fastest entry, no NaN.
        assert!(matches!(at(f64::INFINITY, 2.0), Method::Frameless { .. }));
        assert_eq!(at(f64::NAN, 2.0), Method::Still, "no motion measured: treated as still");
    }

    #[test]
    fn the_box_share_tells_apart_scenes_alike_in_motion_and_cost() {
        // Two data sets that move and cost alike: a close-up (the box in every pixel) best at
        // distance 3, a view from afar (the box in a fifth of them) best at 1.5.
        let mut t = table();
        let entry = |coverage: f64, d: f64| Entry { coverage: Some(coverage), method: Method::Framed { image_sample_distance: d }, ..t.moving[0].clone() };
        t.moving = vec![entry(1.0, 3.0), entry(0.2, 1.5)];
        let at = |coverage: f64| t.choose(&Situation { screen_motion: 0.01, frames_per_display: 1.0, coverage }).0;
        assert_eq!(at(0.9), Method::Framed { image_sample_distance: 3.0 });
        assert_eq!(at(0.25), Method::Framed { image_sample_distance: 1.5 });
        // ln(1 / 0.45) = 0.80 against ln(0.45 / 0.2) = 0.81: still the close-up's.
        assert_eq!(at(0.45), Method::Framed { image_sample_distance: 3.0 });
        // The box out of view, or a broken share: no NaN, one of the two.
        assert_eq!(at(0.0), Method::Framed { image_sample_distance: 1.5 });
        assert!(matches!(at(f64::NAN), Method::Framed { .. }));
        // A table without shares (format 1 as written before them) matches by the other two:
        // the motion decides against a nearer share.
        let mut old = table();
        old.moving[0].coverage = None;
        old.moving[2].coverage = Some(0.2);
        let now = Situation { screen_motion: 0.012, frames_per_display: 1.2, coverage: 0.2 };
        assert_eq!(old.choose(&now).0, Method::Framed { image_sample_distance: 2.0 });
        assert!(!old.to_json().contains("\"coverage\": null"), "an unknown share is left out of the file");
    }

    #[test]
    fn a_preview_shows_first_and_never_delays_the_whole_frame() {
        let hz = 60.0;
        let ms = |v: f64| v / 1e3;
        // A whole frame of 24 ms from an instant is shown 2 instants on (33.3 ms): a preview of
        // up to 9.3 ms fits before it; the nearest to the whole frame that does is chosen.
        let times = |d: f64| Some(ms(24.0 / (d * d) + 1.0));
        assert_eq!(preview_before_still(0.0, ms(24.0), 1.0, hz, times), Some(2.0), "1.5: 11.7 ms does not fit, 2: 7 ms does");
        // With a margin of 1.15 the whole frame after a preview is taken to cost 27.6 ms: 5.7 ms
        // are left, and at 3 (3.7 ms) a preview still fits.
        assert_eq!(preview_before_still(0.0, ms(24.0), 1.15, hz, times), Some(3.0));
        // A whole frame of 31 ms leaves 2.3 ms: at 4 a preview takes 2.5, at 6 1.7 and fits.
        assert_eq!(preview_before_still(0.0, ms(31.0), 1.0, hz, times), Some(6.0));
        // A whole frame of 32 ms leaves 1.3 ms: none fits (at 8 it takes 1.4).
        assert_eq!(preview_before_still(0.0, ms(32.0), 1.0, hz, times), None);
        // A whole frame shown at the next instant leaves no earlier instant for a preview, and
        // the margin does not make one: 14 ms alone shows at 16.7, with the margin (16.1 ms) it
        // would not, but the exact image is not put off for a preview (a run of 75de0b3 did so).
        assert_eq!(preview_before_still(0.0, ms(10.0), 1.0, hz, times), None);
        assert_eq!(preview_before_still(ms(0.5), ms(14.0), 1.15, hz, times), None);
        // Starting between instants: 42.6 ms from 5 ms completes at 47.6, shown at 50 ms; a
        // preview may take at most 2.4 ms (at 3: 2.2 ms; at 2: 5 ms).
        assert_eq!(preview_before_still(ms(5.0), ms(42.6), 1.0, hz, |d| Some(ms(20.0 / (d * d)))), Some(3.0));
        // Unknown times (a distance never run) and broken numbers: no preview.
        assert_eq!(preview_before_still(0.0, ms(24.0), 1.0, hz, |_| None), None);
        assert_eq!(preview_before_still(0.0, ms(24.0), 1.0, hz, |_| Some(f64::NAN)), None);
        assert_eq!(preview_before_still(f64::NAN, ms(24.0), 1.0, hz, times), None);
        assert_eq!(preview_before_still(0.0, ms(24.0), f64::NAN, hz, times), None);
        // An image completing exactly on an instant is shown at it.
        assert_eq!(shown_at(2.0 / hz, hz), 2.0);
    }

    #[test]
    fn the_table_round_trips_and_bad_fields_are_named() {
        let t = table();
        assert_eq!(Calibration::parse(&t.to_json()).unwrap(), t);
        let builtin = Calibration::builtin().unwrap();
        assert_eq!(Calibration::parse(&builtin.to_json()).unwrap(), builtin);
        assert!(builtin.source.starts_with("built in"), "{}", builtin.source);
        let broken = |edit: &dyn Fn(&mut Calibration)| {
            let mut b = table();
            edit(&mut b);
            Calibration::parse(&b.to_json()).unwrap_err()
        };
        assert!(broken(&|b| b.format = 2).contains("format 2"));
        assert!(broken(&|b| b.moving.clear()).contains("moving: no entries"));
        assert!(broken(&|b| b.moving[1].screen_motion = 0.0).contains("moving[1].screen_motion"));
        assert!(broken(&|b| b.moving[2].coverage = Some(1.5)).contains("moving[2].coverage 1.5"));
        assert!(broken(&|b| b.moving[0].method = Method::Framed { image_sample_distance: 0.5 }).contains("moving[0].method: image_sample_distance"));
        assert!(Calibration::parse("{\"format\": 1}").unwrap_err().contains("not a calibration table"));
        // Two runs' tables of one device join; another device's is refused.
        let joined = Calibration::joined(vec![t.clone(), Calibration { source: "other".into(), ..t.clone() }]).unwrap();
        assert_eq!((joined.moving.len(), joined.source.as_str(), joined.still), (2 * t.moving.len(), "hand-made + other", t.still));
        assert!(Calibration::joined(vec![t.clone(), Calibration { device: "gpu".into(), ..t.clone() }]).unwrap_err().to_string().contains("one device's tables"));
    }
}
