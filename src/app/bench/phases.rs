//! `phases`: the time of each phase of the loop per data set and motion (thesis Tables
//! 5.1-5.3) with the share of each (Figure 5.1).

use std::fmt::Write as _;

use super::measure::{cell, Run};
use super::report::{csv_of_times, json_of_times, Report};
use super::Setup;
use crate::scene::Motion;
use crate::Error;

/// 5.1.1/5.1.2: phase times per data set and motion (Tables 5.1-5.3), shares (Figure 5.1).
pub(super) fn phases(s: &Setup, out: &mut Report) -> Result<(), Error> {
    // Shifting back and forth (0.002 world units per iteration), so that the volume stays in
    // view over the thesis' 1000 iterations.
    let motions = [("static", Motion::Static), ("rotating", Motion::Rotate(1.0, glam::DVec3::Y)), ("shifting", Motion::Sway(0.1, 0.0, 200))];
    let stage_names = ["sample", "reconstruct", "assess", "sort", "condition", "split_merge"];
    let _ = writeln!(out.report, "## Phase times (thesis Tables 5.1-5.3, Figure 5.1)\n");
    let _ = writeln!(out.report, "| data set | motion | {} | iteration | tree stages / iteration | sort / iteration |", stage_names.join(" | "));
    let _ = writeln!(out.report, "|---|---|{}---|---|---|", "---|".repeat(stage_names.len()));
    let mut all_phases = Vec::new();
    for (spec, volume) in &s.volumes {
        let runs: Vec<Run> = motions.iter().map(|(name, motion)| s.run(format!("{spec} {name}"), volume, s.base.clone(), *motion)).collect();
        let measured = s.measure(&runs, out)?;
        for ((name, _), m) in motions.iter().zip(&measured) {
            let tree: f64 = stage_names[2..].iter().map(|s| m.stage(s).mean).sum();
            let cells: Vec<String> = stage_names.iter().map(|s| cell(m.stage(s))).collect();
            let _ = writeln!(out.report, "| {spec} | {name} | {} | {} | {:.1}% | {:.2}% |", cells.join(" | "), cell(m.iteration), 100.0 * tree / m.iteration.mean, 100.0 * m.stage("sort").mean / m.iteration.mean);
        }
        out.trace("phases", &measured);
        all_phases.extend(measured);
    }
    let shares: Vec<(String, Vec<f64>)> = all_phases.iter().map(|m| (m.label.clone(), stage_names.iter().map(|s| m.stage(s).mean).collect())).collect();
    out.write("phase_shares.svg", &crate::measure::plot::stacked_bars("Share of the iteration per phase", &stage_names, &shares))?;
    let _ = writeln!(out.report, "\n![phase shares](phase_shares.svg)\n");
    out.write_csv("phases.csv", csv_of_times(&all_phases))?;
    out.json("phases", json_of_times(&all_phases));
    Ok(())
}

