//! `workgroups`: the sampling kernel's workgroup sizes, and the subgroup sizes the device
//! lets a kernel require, with their SIMD utilisation.

use std::fmt::Write as _;

use super::measure::cell;
use super::report::{csv_of_times, json_of_times, Report};
use super::Setup;
use crate::scene::Motion;
use crate::Error;
use crate::frameless::sample::Distribution;

/// The warp widths the sizes are modelled at (the GPUs' 32 and 64).
const MODELLED_WIDTHS: [u32; 2] = [32, 64];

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
    // The same sizes with warps modelled at 32 and 64 lanes (a warp never spans two
    // workgroups: only the workgroups at least that wide), where the thesis found up to 50%
    // between workgroup sizes on 32-lane warps.
    let native = runs.len();
    for distribution in [Distribution::Coherent, Distribution::Tiles] {
        for lanes in MODELLED_WIDTHS {
            for workgroup in crate::frameless::sample::WORKGROUPS.into_iter().filter(|&w| w >= lanes) {
                let settings = s.base.with(|c| { c.sampler.distribution = distribution; c.sampler.workgroup = workgroup; c.sampler.model_lanes = lanes; });
                runs.push(s.run(format!("{} {workgroup}/{lanes} modelled", distribution.name()), volume, settings, Motion::Static));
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
    for (run, m) in runs.iter().zip(&measured).take(native) {
        let settings = &run.settings;
        let _ = writeln!(out.report, "| {} | {} | {} | {} | {:.3} |", settings.sampler.distribution.name(), settings.sampler.workgroup, settings.subgroup_size().unwrap_or(info.subgroup_size), cell(m.stage("sample")), m.coherence.unwrap_or_default().utilisation());
    }
    let _ = writeln!(
        out.report,
        "\n### Modelled 32 and 64 lanes\n\nCounted, not timed (`model_warps`): the warps a device of that width forms in each workgroup, a workgroup that is not a multiple of the width ending in a partial warp that costs a whole one. Warp iterations relative to the best workgroup of the same distribution and width. Where workgroups are multiples of the width they hold the same warps, so the model sees a workgroup size only through its partial warps; what the thesis found between sizes beyond that (up to 50% on 32-lane warps) is scheduling and occupancy, which it does not model.\n\n| distribution | workgroup | modelled lanes | SIMD utilisation | warps below 50% | warp iterations | / best | sample here |\n|---|---|---|---|---|---|---|---|"
    );
    let modelled: Vec<(&super::measure::Run, &super::Measured)> = runs.iter().zip(&measured).skip(native).collect();
    for (run, m) in &modelled {
        let c = m.modelled.unwrap_or_default();
        let (distribution, lanes) = (run.settings.sampler.distribution, run.settings.sampler.model_lanes);
        let best = modelled.iter().filter(|(o, _)| o.settings.sampler.distribution == distribution && o.settings.sampler.model_lanes == lanes).map(|(_, o)| o.modelled.unwrap_or_default().warp_iterations(lanes)).min().unwrap_or(1).max(1);
        let _ = writeln!(out.report, "| {} | {} | {lanes} | {:.3} | {:.1}% | {} | {:.2} | {} |", distribution.name(), run.settings.sampler.workgroup, c.utilisation(), 100.0 * c.below_half(), c.warp_iterations(lanes), c.warp_iterations(lanes) as f64 / best as f64, cell(m.stage("sample")));
    }
    out.write_csv("workgroups.csv", csv_of_times(&measured))?;
    out.json("workgroups", json_of_times(&measured));
    Ok(())
}

