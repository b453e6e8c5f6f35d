//! `sort_first`: sort-first frameless rendering over N devices (`distributed::sort_first`)
//! predicted from this device. The N ranks' renderers all run here, one after another
//! (`sort_first::InProcess`), on the suite's camera for `iterations` iterations: each rank's
//! share timed on the host from rank 0's tree taken to its samples in host memory, rank 0's
//! message (its tree read back) and its end of the iteration (the others' samples in, the
//! image stages run) likewise: measured, not modelled. An iteration over N devices is then
//! taken to be rank 0's message, its broadcast over the link (a binomial tree), the shares at
//! once (with `--host-cores C`: time-shared on C cores, as lavapipe devices of one thread
//! each are in `scripts/sort-first`), every other rank's samples and the leaves' feedback to
//! rank 0 over the link, and rank 0's end. The link is `--link`'s, as `render --distributed
//! sort-last --measure-link` measures it, or the assumed one (stated).

use std::fmt::Write as _;

use super::report::{Csv, Report};
use super::sort_last::ASSUMED_LINK;
use super::{base_camera, Setup, Suite};
use crate::distributed::composite::Link;
use crate::distributed::sort_first::{InProcess, DEFAULT_BALANCE_EVERY};
use crate::frameless::gather::LISTED_BYTES;
use crate::Error;

/// The device counts predicted.
fn devices(s: &Setup) -> &'static [u32] {
    match s.suite {
        Suite::Quick => &[1, 2, 4],
        Suite::Thesis => &super::scaling::DEVICES,
    }
}

/// Progress ticks: one a device count of each data set.
pub(super) fn ticks(s: &Setup) -> u64 {
    (s.volumes.len() * devices(s).len()) as u64
}

/// What an iteration over `n` devices costs, ms, from what the ranks' shares cost here: rank
/// 0's message and its broadcast, the shares (at once, or time-shared on `host_cores`), the
/// samples and the leaves' feedback to rank 0, rank 0's end. Returns (predicted, shares'
/// phase, transfers).
pub fn predicted_ms(message_ms: f64, message_bytes: f64, share_ms: &[f64], listed_bytes: &[f64], leaves: u32, display_ms: f64, link: &Link, host_cores: Option<u32>) -> (f64, f64, f64) {
    let n = share_ms.len().max(1) as u32;
    let slowest = share_ms.iter().copied().fold(0.0, f64::max);
    let sum: f64 = share_ms.iter().sum();
    let shares = host_cores.map_or(slowest, |cores| slowest.max(sum / cores.clamp(1, n) as f64));
    if n < 2 {
        return (message_ms + shares + display_ms, shares, 0.0);
    }
    // A binomial tree: the message crosses ceil(log2 n) links one after another; so do the
    // two reductions of the leaves' words; the samples come in one rank after another.
    let depth = (32 - (n - 1).leading_zeros()) as f64;
    let broadcast = depth * link.ms(message_bytes);
    let samples: f64 = listed_bytes.iter().skip(1).map(|&b| link.ms(b)).sum();
    let reductions = 2.0 * depth * link.ms(leaves as f64 * 4.0);
    let transfers = broadcast + samples + reductions;
    (message_ms + shares + transfers + display_ms, shares, transfers)
}

pub(super) fn sort_first(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let link = s.link.unwrap_or(ASSUMED_LINK);
    let link_text = if s.link.is_some() {
        format!("as measured: {:.2} µs one way, {:.2} GB/s", link.latency_us, link.gb_per_s)
    } else {
        format!("assumed: {} GB/s, no latency (not measured; `--link` takes one `render --distributed sort-last --measure-link` measured)", link.gb_per_s)
    };
    let cores_text = s.host_cores.map_or("each device its own".to_string(), |c| format!("the devices share {c} cores of one host"));
    let iterations = s.plan.iterations;
    let _ = writeln!(
        out.report,
        "\n## Sort-first over N devices, predicted from shares run here\n\nEvery rank's share of {iterations} iterations run on this device (the suite's camera, the cuts moved every {DEFAULT_BALANCE_EVERY} iterations; the means of the iterations after the first, host times); the shares at once ({cores_text}), rank 0's message broadcast and the samples and the leaves' feedback sent to it over the link ({link_text}); rank 0 gathers the samples and runs the image stages for the whole image. Speed-up against one device; efficiency = speed-up / devices; imbalance = slowest share / mean share.\n\n| data set | devices | rank 0's message ms | slowest share ms | shares' sum ms | transfers ms | rank 0's image ms | predicted ms | speed-up | efficiency | imbalance |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut csv = Csv::new(&["volume", "devices", "message_ms", "slowest_share_ms", "shares_sum_ms", "transfers_ms", "display_ms", "predicted_ms", "speedup", "efficiency", "imbalance"]);
    let mut rows = Vec::new();
    let camera = base_camera();
    let settings = s.base.clone();
    for (spec, volume) in &s.volumes {
        let mut one_device = None;
        for &n in devices(s) {
            let mut run = InProcess::new(s.ctx, volume, &s.bone, &settings, n, DEFAULT_BALANCE_EVERY)?;
            let (mut message_ms, mut display_ms, mut message_bytes) = (0.0, 0.0, 0.0);
            let (mut share_ms, mut listed_bytes, mut sample_gpu_ms, mut leaves) = (vec![0.0; n as usize], vec![0.0; n as usize], vec![0.0; n as usize], vec![0.0; n as usize]);
            let measured = (iterations - 1).max(1) as f64;
            for i in 0..iterations {
                let done = run.iterate(&camera)?;
                if i == 0 {
                    continue;
                }
                message_ms += done.message_ms / measured;
                display_ms += done.display_ms / measured;
                message_bytes = done.message_bytes as f64;
                for (r, rank) in done.ranks.iter().enumerate() {
                    share_ms[r] += rank.host_ms / measured;
                    listed_bytes[r] += (rank.samples as usize * LISTED_BYTES) as f64 / measured;
                    sample_gpu_ms[r] += rank.sample_ms / measured;
                    leaves[r] += rank.leaves as f64 / measured;
                }
            }
            let (predicted, _, transfers) = predicted_ms(message_ms, message_bytes, &share_ms, &listed_bytes, settings.sampler.leaves, display_ms, &link, s.host_cores);
            let slowest = share_ms.iter().copied().fold(0.0, f64::max);
            let sum: f64 = share_ms.iter().sum();
            let single = *one_device.get_or_insert(predicted);
            let (speedup, imbalance) = (single / predicted, slowest / (sum / n as f64).max(f64::MIN_POSITIVE));
            let efficiency = speedup / n as f64;
            let _ = writeln!(out.report, "| {spec} | {n} | {message_ms:.2} | {slowest:.2} | {sum:.2} | {transfers:.3} | {display_ms:.2} | {predicted:.2} | {speedup:.2} | {:.0}% | {imbalance:.2} |", 100.0 * efficiency);
            csv.row(&[spec.clone(), n.to_string(), format!("{message_ms:.4}"), format!("{slowest:.4}"), format!("{sum:.4}"), format!("{transfers:.4}"), format!("{display_ms:.4}"), format!("{predicted:.4}"), format!("{speedup:.4}"), format!("{efficiency:.4}"), format!("{imbalance:.4}")]);
            rows.push(serde_json::json!({
                "volume": spec, "devices": n, "message_ms": message_ms, "message_bytes": message_bytes, "share_ms": share_ms, "sample_gpu_ms": sample_gpu_ms, "leaves": leaves,
                "listed_bytes": listed_bytes, "display_ms": display_ms, "transfers_ms": transfers, "predicted_ms": predicted, "speedup": speedup, "efficiency": efficiency, "imbalance": imbalance,
            }));
            out.progress.tick();
        }
    }
    out.json("sort_first", serde_json::json!({"link": link, "link_measured": s.link.is_some(), "host_cores": s.host_cores, "iterations": iterations, "balance_every": DEFAULT_BALANCE_EVERY, "rows": rows}));
    out.write_csv("sort_first.csv", csv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_prediction_adds_the_phases_and_time_shares_the_cores() {
        let link = Link { latency_us: 1000.0, gb_per_s: 1.0, bytes: 0 };
        // One device: no transfers.
        assert_eq!(predicted_ms(1.0, 100.0, &[4.0], &[0.0], 16, 2.0, &link, None), (7.0, 4.0, 0.0));
        // Two: one link crossed by the message (1 ms + 1e-3 ms) and by each reduction, rank 1's samples.
        let (p, shares, transfers) = predicted_ms(1.0, 1e3, &[4.0, 3.0], &[0.0, 1e6], 16, 2.0, &link, None);
        assert_eq!(shares, 4.0);
        assert!((transfers - (1.001 + 2.0 + 2.0 * 1.000064)).abs() < 1e-9, "{transfers}");
        assert!((p - (7.0 + transfers)).abs() < 1e-12);
        // Four shares on two cores: their sum over two, not the slowest alone.
        assert_eq!(predicted_ms(0.0, 0.0, &[2.0, 2.0, 2.0, 2.0], &[0.0; 4], 16, 0.0, &Link { latency_us: 0.0, gb_per_s: 1.0, bytes: 0 }, Some(2)).1, 4.0);
    }
}
