//! `filters`: the reconstruction filters' times on a static and a rotating scene (thesis
//! Tables 5.6, 5.7).

use std::fmt::Write as _;

use super::measure::{cell, Measured};
use super::report::{csv_of_times, json_of_times, Report};
use super::Setup;
use crate::scene::Motion;
use crate::Error;
use crate::frameless::reconstruct::{AgeWeighting, Filter, Reconstruction};
use crate::measure::stats::Summary;

/// The filters whose times the thesis' Tables 5.6 and 5.7 compare (Dayal's over depth 4).
pub const TIMED_FILTERS: [Filter; 5] = [Filter::Raw, Filter::Gauss { radius: 3, sigma: 1.5 }, Filter::AdaptiveGauss, Filter::Age { k: 5 }, Filter::Dayal { weighting: AgeWeighting::Exp, tube: false }];

/// What the filter-time tables say about their columns.
pub const FILTER_NOTE: &str = "The adaptive filters and `hit` also need the `leaf_map` stage (each pixel's leaf); the share counts it.";

/// The columns of a filter-time table after the data set and the filter.
pub const FILTER_COLUMNS: &str = "reconstruct, static | reconstruct, rotating | rotating / static | leaf_map, rotating | share of the rotating iteration";

/// A filter's cells under `FILTER_COLUMNS` from its static and its rotating run, times
/// formatted by `cell`.
pub fn filter_cells(still: &Measured, rotating: &Measured, cell: impl Fn(Summary) -> String) -> String {
    let (a, b, map) = (still.stage("reconstruct"), rotating.stage("reconstruct"), rotating.stage("leaf_map"));
    let map_cell = if map.runs > 0 { cell(map) } else { "not dispatched".into() };
    format!("{} | {} | {:.2} | {map_cell} | {:.1}%", cell(a), cell(b), b.mean / a.mean, 100.0 * (b.mean + map.mean) / rotating.iteration.mean)
}

/// 5.1.4: filter times, static and rotating (Tables 5.6, 5.7).
pub(super) fn filter_times(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let rotate = Motion::Rotate(1.0, glam::DVec3::Y);
    let _ = writeln!(out.report, "\n## Filter times, static and rotating (thesis Tables 5.6, 5.7)\n\n{FILTER_NOTE}\n\n| data set | filter | {FILTER_COLUMNS} |\n|---|---|---|---|---|---|---|");
    let mut all = Vec::new();
    for (spec, volume) in &s.volumes {
        let mut runs = Vec::new();
        for filter in TIMED_FILTERS {
            let settings = s.base.with(|c| { c.reconstruction = Reconstruction { filter, hit: false }; c.sampler.depth = if matches!(filter, Filter::Dayal { .. }) { 4 } else { 1 }; });
            runs.push(s.run(format!("{spec} {} static", filter.name()), volume, settings.clone(), Motion::Static));
            runs.push(s.run(format!("{spec} {} rotating", filter.name()), volume, settings, rotate));
        }
        let measured = s.measure(&runs, out)?;
        out.trace("filters", &measured);
        for (filter, pair) in TIMED_FILTERS.iter().zip(measured.chunks(2)) {
            let _ = writeln!(out.report, "| {spec} | {} | {} |", filter.name(), filter_cells(&pair[0], &pair[1], cell));
        }
        all.extend(measured);
    }
    out.write_csv("filters.csv", csv_of_times(&all))?;
    out.json("filters", json_of_times(&all));
    Ok(())
}

