//! `distributions`: the three sampling distributions with their SIMD utilisation counted
//! exactly by the sampling kernel (thesis Table 5.5), and coherent sampling with its samples
//! in strata of their tile instead of a permutation of it (`sampler.tile_order`).

use std::fmt::Write as _;

use super::measure::{cell, Run};
use super::report::{csv_of_times, json_of_times, Report};
use super::Setup;
use crate::scene::Motion;
use crate::Error;
use crate::frameless::sample::{Distribution, UTILISATION_BINS};
use crate::data::settings::TileOrder;

/// 5.1.3: the sampling distributions with their exact SIMD utilisation (Table 5.5).
pub(super) fn distributions(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let (spec, volume) = s.first();
    // The thesis' three distributions (coherent runs in the permuted order), then coherent
    // runs in strata.
    let configurations = [
        (Distribution::Coherent.name(), Distribution::Coherent, TileOrder::Permuted),
        (Distribution::Tiles.name(), Distribution::Tiles, TileOrder::Permuted),
        (Distribution::Random.name(), Distribution::Random, TileOrder::Permuted),
        ("coherent, strata order", Distribution::Coherent, TileOrder::Strata),
    ];
    let runs: Vec<Run> = configurations.iter().map(|&(label, distribution, tile_order)| s.run(label.into(), volume, s.base.with(|c| { c.sampler.distribution = distribution; c.sampler.tile_order = tile_order; c.sampler.count_steps = true; }), Motion::Static)).collect();
    let measured = s.measure(&runs, out)?;
    let _ = writeln!(
        out.report,
        "\n## Sampling distributions and SIMD utilisation, {spec} (thesis Table 5.5)\n\nUtilisation is counted by the sampling kernel, not inferred from time: the sum of all lanes' ray steps over the sum, per subgroup of {} lanes, of its slowest lane's steps times the subgroup size. Spread: the mean L1 distance in pixels of a subgroup's rays from their centroid (neighbouring rays read neighbouring voxels). Coherent sampling places a run's samples in a permutation of its tile's pixels (`--tile-order permuted`), in the last row in strata of the tile (`--tile-order strata`; `auto`, the default, takes it with the pull_push and age filters).\n\n| distribution | sample | sample / coherent | SIMD utilisation | subgroups below 50% | spread (px) |\n|---|---|---|---|---|---|",
        s.ctx.info().subgroup_size
    );
    let coherent_ms = measured[0].stage("sample").mean;
    let mut histograms = Vec::new();
    for m in &measured {
        let c = m.coherence.unwrap_or_default();
        let below: u32 = c.histogram[..UTILISATION_BINS / 2].iter().sum();
        let _ = writeln!(out.report, "| {} | {} | {:.2} | {:.3} | {:.1}% | {:.1} |", m.label, cell(m.stage("sample")), m.stage("sample").mean / coherent_ms, c.utilisation(), 100.0 * below as f64 / c.subgroups.max(1) as f64, c.spread_per_lane());
        let total = c.subgroups.max(1) as f64;
        histograms.push((m.label.clone(), c.histogram.iter().enumerate().map(|(k, &v)| ((k as f64 + 0.5) / UTILISATION_BINS as f64, v as f64 / total)).collect::<Vec<_>>()));
    }
    out.write("utilisation.svg", &crate::measure::plot::lines("Subgroups by SIMD utilisation", "utilisation", "share of subgroups", &histograms))?;
    let _ = writeln!(out.report, "\n![utilisation histogram](utilisation.svg)\n");
    out.write_csv("distributions.csv", csv_of_times(&measured))?;
    out.json("distributions", json_of_times(&measured));
    out.trace("distributions", &measured);
    Ok(())
}

