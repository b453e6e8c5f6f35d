//! A scene's answer in `equal_time`: the methods' scores against the whole framed frame and
//! the strongest framed method.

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

/// After a stop the shown image counts as settled from this PSNR against the exact image on:
/// the PSNR of an image against the exact one has no top (ours reports 100 dB for no error),
/// so "within 1 dB of the exact image" is read two ways: settled, at least this (an RMS error
/// of 2.5 levels of 255), and exact, within 1 dB of the 100 dB that no error reports.
pub const SETTLED_DB: f64 = 40.0;

/// The PSNR from which the shown image counts as the exact one (within 1 dB of no error's 100).
pub const EXACT_DB: f64 = 99.0;

/// The delays after the stop at which the shown image's PSNR is reported, ms.
pub const AFTER_STOP_MS: [u32; 3] = [100, 250, 500];

/// How one method did after the camera stopped, from its PSNR at the display instants.
#[derive(Clone, Debug, PartialEq)]
pub struct AfterStop {
    /// Time from the stop until the shown image is settled (`SETTLED_DB`) and stays so to the
    /// end, ms (none if it is not by the end).
    pub settled_ms: Option<f64>,
    /// The same for the exact image (`EXACT_DB`).
    pub exact_ms: Option<f64>,
    /// The PSNR shown `AFTER_STOP_MS` after the stop (the first instant at or after it; none
    /// past the end).
    pub psnr_db: [Option<f64>; 3],
}

impl AfterStop {
    /// From display instants `times` (s) and the PSNR shown at each, the camera still from
    /// `stop` (s) on.
    pub fn of(times: &[f64], psnr: &[f64], stop: f64) -> AfterStop {
        let after: Vec<(f64, f64)> = times.iter().zip(psnr).filter(|(t, _)| **t >= stop).map(|(t, p)| (*t, *p)).collect();
        // The first instant from which every later one is at least `db`.
        let from = |db: f64| {
            let below = after.iter().rposition(|(_, p)| *p < db);
            let first = below.map_or(0, |k| k + 1);
            after.get(first).map(|(t, _)| (t - stop) * 1e3)
        };
        let at = |ms: u32| after.iter().find(|(t, _)| *t >= stop + ms as f64 / 1e3 - 1e-9).map(|(_, p)| *p);
        AfterStop { settled_ms: from(SETTLED_DB), exact_ms: from(EXACT_DB), psnr_db: AFTER_STOP_MS.map(at) }
    }

    /// The table cells: settled, exact, then the PSNR at each delay.
    pub fn cells(&self) -> String {
        let ms = |v: Option<f64>| v.map_or("not by the end".into(), |v| format!("{v:.0}"));
        let db = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.1}"));
        format!("{} | {} | {}", ms(self.settled_ms), ms(self.exact_ms), self.psnr_db.map(db).join(" | "))
    }
}

/// Of the frameless (or framed) methods in `stops` (label, frameless, `AfterStop`), the one
/// whose figure `pick` is the least after the stop: (ms, label); none where none has it.
pub fn earliest_after_stop(stops: &[(String, bool, AfterStop)], frameless: bool, pick: fn(&AfterStop) -> Option<f64>) -> Option<(f64, &str)> {
    stops.iter().filter(|s| s.1 == frameless).filter_map(|s| pick(&s.2).map(|ms| (ms, s.0.as_str()))).min_by(|a, b| a.0.total_cmp(&b.0))
}

/// After the stop, the answer in one sentence: when the framed still render is on screen
/// (the earliest of the framed methods', each of which makes one) against when the first
/// frameless method settles and is exact. `stops` holds each method's label, whether it is
/// frameless, and its `AfterStop`.
pub fn after_stop_sentence(scene: &str, stops: &[(String, bool, AfterStop)]) -> String {
    let earliest = |frameless, pick| earliest_after_stop(stops, frameless, pick);
    let said = |found: Option<(f64, &str)>| found.map_or("not by the end".into(), |(ms, label)| format!("{ms:.0} ms after it ({label})"));
    format!(
        "{scene}, after the stop: the framed still render shows the exact image {}; frameless is settled (at least {SETTLED_DB:.0} dB) {} and exact {} (the first of its methods to be so and stay so).",
        said(earliest(false, |a| a.exact_ms)),
        said(earliest(true, |a| a.settled_ms)),
        said(earliest(true, |a| a.exact_ms))
    )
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
    fn after_the_stop_the_delays_count_from_the_stop() {
        // Instants every 50 ms from 0; the camera stops at 0.2 s.
        let times: Vec<f64> = (0..12).map(|k| k as f64 * 0.05).collect();
        let psnr = [20.0, 20.0, 20.0, 20.0, 30.0, 41.0, 39.0, 45.0, 50.0, 100.0, 100.0, 100.0];
        let a = AfterStop::of(&times, &psnr, 0.2);
        // Settled for good from 0.35 s (the 39 at 0.3 s breaks the first run), exact from 0.45 s.
        assert!((a.settled_ms.unwrap() - 150.0).abs() < 1e-9, "{a:?}");
        assert!((a.exact_ms.unwrap() - 250.0).abs() < 1e-9);
        // 100 ms after: 0.3 s shows 39; 250 ms: 0.45 s, 100; 500 ms: past the end.
        assert_eq!(a.psnr_db, [Some(39.0), Some(100.0), None]);
        // Never settled: said so.
        let b = AfterStop::of(&times, &[20.0; 12], 0.2);
        assert_eq!((b.settled_ms, b.exact_ms), (None, None));
        let sentence = after_stop_sentence("On x", &[("framed".into(), false, a.clone()), ("slow".into(), true, b), ("quick".into(), true, a)]);
        assert!(sentence.contains("exact image 250 ms after it (framed)") && sentence.contains("settled (at least 40 dB) 150 ms after it (quick)"), "{sentence}");
    }
}
