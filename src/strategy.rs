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
//! (a whole framed frame's time over the display's interval), `method`, `label`, `psnr_db`,
//! `lead_db` (over the best method of the other kind)) and `still` (the method once the camera
//! stands still). A method is `{"kind": "framed", "image_sample_distance": D}`, `{"kind":
//! "still"}` (the whole framed frame once, then nothing until the camera moves: VTK's still
//! render) or `{"kind": "frameless", "distribution", "filter", "reproject", "allocation",
//! "image_sample_distance", "frame_fraction"}` (its time budget a fraction of a whole framed
//! frame's).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::data::settings::{choice, Allocation, FilterKind, FilterName};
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
}

impl Calibration {
    /// The table format this build reads and writes.
    pub const FORMAT: u32 = 1;

    /// The table for devices that have none: the choices of docs/equal-time (lavapipe, commit
    /// b35a43e, 256x256 close-ups of chameleon@256, jet@256 and ch2) with their moves rounded
    /// (a rotation of 45°/s moves a close-up by about a hundredth of the image a display frame,
    /// a jump by a fifth of the view by a fifth) and a framed frame of about 2.5 display
    /// intervals: while the camera rotates or shifts, the image made smaller (framed at image
    /// sample distance 2); after a jump, frameless reprojected; once still, the whole frame
    /// (exact after one frame, which no frameless method reached within a second). A table
    /// measured on the device (`calibration.json` of `bench --only equal_time`) replaces it.
    pub fn builtin() -> Calibration {
        let entry = |scene: &str, screen_motion: f64, method: Method, label: &str| Entry { scene: scene.into(), screen_motion, frames_per_display: 2.5, method, label: label.into(), psnr_db: 0.0, lead_db: 0.0 };
        let reprojected = Method::Frameless { distribution: Distribution::Coherent, filter: FilterName { kind: FilterKind::Raw, hit: false }, reproject: true, allocation: Allocation::Equal, image_sample_distance: 1.0, frame_fraction: 0.25 };
        Calibration {
            format: Calibration::FORMAT,
            device: "any".into(),
            source: "built in (docs/equal-time, lavapipe, b35a43e)".into(),
            display_hz: 60.0,
            moving: vec![
                entry("rotating 45°/s", 0.01, Method::Framed { image_sample_distance: 2.0 }, "framed, image sample distance 2"),
                entry("shifting 0.2/s", 0.005, Method::Framed { image_sample_distance: 2.0 }, "framed, image sample distance 2"),
                entry("jumping by a fifth", 0.2, reprojected, "frameless coherent, raw, reprojected, 1/4 of a frame"),
            ],
            still: Method::Still,
        }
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
            e.method.check().map_err(|m| format!("moving[{k}].method: {m}"))?;
        }
        table.still.check().map_err(|m| format!("still: {m}"))?;
        Ok(table)
    }

    /// The table as the file holds it.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// The method for `now`: `still` where the camera has not moved; else the entry nearest
    /// in screen motion and in frame cost, both compared as ratios (the sum of the absolute
    /// logarithms), with the entry chosen.
    pub fn choose(&self, now: &Situation) -> (Method, Option<&Entry>) {
        if !(now.screen_motion > 0.0) {
            return (self.still, None);
        }
        // An infinite move (a point behind the other eye) compares as the fastest entry.
        let motion = now.screen_motion.min(1e6);
        let distance = |e: &Entry| (motion / e.screen_motion).ln().abs() + (now.frames_per_display.max(1e-9) / e.frames_per_display).ln().abs();
        match self.moving.iter().min_by(|a, b| distance(a).total_cmp(&distance(b))) {
            Some(e) => (e.method, Some(e)),
            None => (self.still, None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made table: slow motion framed smaller, fast motion frameless, still the whole
    /// frame; at two frame costs for the slow motion.
    fn table() -> Calibration {
        let frameless = Method::Frameless { distribution: Distribution::Coherent, filter: "age".parse().unwrap(), reproject: true, allocation: Allocation::Equal, image_sample_distance: 1.0, frame_fraction: 0.25 };
        let entry = |screen_motion: f64, frames_per_display: f64, method: Method| Entry { scene: "hand-made".into(), screen_motion, frames_per_display, method, label: method.describe(), psnr_db: 30.0, lead_db: 1.0 };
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
        let at = |screen_motion: f64, frames_per_display: f64| t.choose(&Situation { screen_motion, frames_per_display }).0;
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
    fn the_table_round_trips_and_bad_fields_are_named() {
        let t = table();
        assert_eq!(Calibration::parse(&t.to_json()).unwrap(), t);
        assert_eq!(Calibration::parse(&Calibration::builtin().to_json()).unwrap(), Calibration::builtin());
        let broken = |edit: &dyn Fn(&mut Calibration)| {
            let mut b = table();
            edit(&mut b);
            Calibration::parse(&b.to_json()).unwrap_err()
        };
        assert!(broken(&|b| b.format = 2).contains("format 2"));
        assert!(broken(&|b| b.moving.clear()).contains("moving: no entries"));
        assert!(broken(&|b| b.moving[1].screen_motion = 0.0).contains("moving[1].screen_motion"));
        assert!(broken(&|b| b.moving[0].method = Method::Framed { image_sample_distance: 0.5 }).contains("moving[0].method: image_sample_distance"));
        assert!(Calibration::parse("{\"format\": 1}").unwrap_err().contains("not a calibration table"));
    }
}
