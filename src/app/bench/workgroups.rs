//! `workgroups`: the sampling kernel's workgroup sizes, and the subgroup sizes the device
//! lets a kernel require, with their SIMD utilisation.

use std::fmt::Write as _;

use super::measure::cell;
use super::report::{csv_of_times, json_of_times, Report};
use super::Setup;
use crate::scene::Motion;
use crate::Error;
use crate::frameless::sample::Distribution;

/// Workgroup sizes (the thesis settled on 48 threads), and the subgroup sizes the device lets
/// a kernel require (VK_EXT_subgroup_size_control, core in Vulkan 1.3).
pub(super) fn workgroups(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let (spec, volume) = s.first();
    let info = s.ctx.info();
    let subgroup_sizes: Vec<Option<u32>> = if info.subgroup_size_control {
        (0..8).map(|k| 1u32 << k).filter(|s| (info.min_subgroup_size..=info.max_subgroup_size).contains(s)).map(Some).collect()
    } else {
        vec![None]
    };
    let mut runs = Vec::new();
    for distribution in [Distribution::Coherent, Distribution::Tiles] {
        for &subgroup_size in &subgroup_sizes {
            for workgroup in crate::frameless::sample::WORKGROUPS {
                let settings = s.base.with(|c| { c.sampler.distribution = distribution; c.sampler.workgroup = workgroup; c.sampler.subgroup_size = subgroup_size.unwrap_or(0); c.sampler.count_steps = true; });
                let label = format!("{} {workgroup}/{}", distribution.name(), subgroup_size.unwrap_or(info.subgroup_size));
                runs.push(s.run(label, volume, settings, Motion::Static));
            }
        }
    }
    let measured = s.measure(&runs, out)?;
    out.trace("workgroups", &measured);
    let choice = if !info.subgroup_size_control {
        " but does not let kernels choose, so only its own choice is measured"
    } else if subgroup_sizes.len() == 1 {
        ", a single size"
    } else {
        ", each of which is measured"
    };
    let _ = writeln!(
        out.report,
        "## Workgroup and subgroup sizes, {spec}\n\nThe device allows subgroups of {} to {} lanes{choice}.\n\n| distribution | workgroup | subgroup | sample | SIMD utilisation |\n|---|---|---|---|---|",
        info.min_subgroup_size, info.max_subgroup_size
    );
    for (run, m) in runs.iter().zip(&measured) {
        let settings = &run.settings;
        let _ = writeln!(out.report, "| {} | {} | {} | {} | {:.3} |", settings.sampler.distribution.name(), settings.sampler.workgroup, settings.subgroup_size().unwrap_or(info.subgroup_size), cell(m.stage("sample")), m.coherence.unwrap_or_default().utilisation());
    }
    out.write_csv("workgroups.csv", csv_of_times(&measured))?;
    out.json("workgroups", json_of_times(&measured));
    Ok(())
}

