//! `ratios`: samples against sampling time at ratios 25-100% (thesis Table 5.4).

use std::fmt::Write as _;

use super::measure::{cell, Run};
use super::report::{csv_of_times, json_of_times, Report};
use super::Setup;
use crate::scene::Motion;
use crate::Error;

/// 5.1.3: samples against sampling time at several ratios (Table 5.4).
pub(super) fn ratios(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let (spec, volume) = s.first();
    let ratios = [0.25, 0.5, 0.75, 1.0];
    let runs: Vec<Run> = ratios.iter().map(|&ratio| s.run(format!("ratio {ratio}"), volume, s.base.with(|c| c.sampler.ratio = ratio), Motion::Static)).collect();
    let measured = s.measure(&runs, out)?;
    out.trace("ratios", &measured);
    let _ = writeln!(out.report, "## Samples against sampling time, {spec} (thesis Table 5.4)\n\n| ratio | samples | sample | µs per 1000 samples |\n|---|---|---|---|");
    for (run, m) in runs.iter().zip(&measured) {
        let samples = run.settings.samples_per_iteration();
        let _ = writeln!(out.report, "| {} | {samples} | {} | {:.2} |", run.settings.sampler.ratio, cell(m.stage("sample")), 1e6 * m.stage("sample").mean / samples as f64);
    }
    out.write_csv("ratios.csv", csv_of_times(&measured))?;
    out.json("ratios", json_of_times(&measured));
    Ok(())
}

