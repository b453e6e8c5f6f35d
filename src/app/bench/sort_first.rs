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

/// The device counts whose ranks all run here, and those predicted beyond them from a fit of
/// the measured shares (every rank's renderer on one device: 64 of them would not fit).
fn devices(s: &Setup) -> (&'static [u32], &'static [u32]) {
    match s.suite {
        Suite::Quick => (&[1, 2, 4], &[]),
        Suite::Thesis => (&[1, 2, 4, 8], &[16, 32, 64]),
    }
}

/// Progress ticks: one a measured device count of each data set.
pub(super) fn ticks(s: &Setup) -> u64 {
    (s.volumes.len() * devices(s).0.len()) as u64
}

/// The least-squares line `a + b / n` through the mean shares measured at device counts `n`:
/// (a, b), the part of a share that does not shrink with more devices and the part that does.
pub fn fit_shares(points: &[(u32, f64)]) -> (f64, f64) {
    let k = points.len() as f64;
    if points.len() < 2 {
        return (0.0, points.first().map_or(0.0, |p| p.1 * p.0 as f64));
    }
    let xs: Vec<f64> = points.iter().map(|p| 1.0 / p.0 as f64).collect();
    let (mx, my) = (xs.iter().sum::<f64>() / k, points.iter().map(|p| p.1).sum::<f64>() / k);
    let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    let sxy: f64 = xs.iter().zip(points).map(|(x, p)| (x - mx) * (p.1 - my)).sum();
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (my - b * mx, b)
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
        "\n## Sort-first over N devices, predicted from shares run here\n\nEvery rank's share of {iterations} iterations run on this device (the suite's camera, the cuts moved every {DEFAULT_BALANCE_EVERY} iterations; the means of the iterations after the first, host times); the shares at once ({cores_text}), rank 0's message broadcast and the samples and the leaves' feedback sent to it over the link ({link_text}); rank 0 gathers the samples and runs the image stages for the whole image. Beyond the device counts run here (`shares`: fitted), a share is the line a + b / N fitted to the measured mean shares times the largest measured imbalance, rank 0's message and image the measured means, its samples an N-th of the measured. Speed-up against one device; efficiency = speed-up / devices; imbalance = slowest share / mean share.\n\n| data set | devices | shares | rank 0's message ms | slowest share ms | shares' sum ms | transfers ms | rank 0's image ms | predicted ms | speed-up | efficiency | imbalance |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut csv = Csv::new(&["volume", "devices", "shares", "message_ms", "slowest_share_ms", "shares_sum_ms", "transfers_ms", "display_ms", "predicted_ms", "speedup", "efficiency", "imbalance"]);
    let mut rows = Vec::new();
    let camera = base_camera();
    let settings = s.base.clone();
    for (spec, volume) in &s.volumes {
        let mut one_device = None;
        let (run_here, fitted) = devices(s);
        // What the fit beyond them takes: (devices, mean share), and the last measured row's.
        let (mut means, mut last) = (Vec::new(), None);
        for &n in run_here {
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
            means.push((n, share_ms.iter().sum::<f64>() / n as f64));
            let mut row = Row { n, measured: true, message_ms, message_bytes, share_ms, listed_bytes, display_ms, json: serde_json::Value::Null };
            let json = serde_json::json!({"sample_gpu_ms": sample_gpu_ms, "leaves": leaves});
            let (values, line) = row.predict(spec, &link, s.host_cores, settings.sampler.leaves, &mut one_device, json);
            let _ = writeln!(out.report, "{line}");
            csv.row(&values);
            rows.push(row.json.clone());
            last = Some(row);
            out.progress.tick();
        }
        let Some(last) = last else { continue };
        let (a, b) = fit_shares(&means);
        let measured_mean = last.share_ms.iter().sum::<f64>() / last.n as f64;
        let imbalance = last.share_ms.iter().copied().fold(0.0, f64::max) / measured_mean.max(f64::MIN_POSITIVE);
        let listed_total: f64 = last.listed_bytes.iter().sum();
        for &n in fitted {
            let mean = (a + b / n as f64).max(0.0);
            // The slowest at the largest measured imbalance, the others at the mean.
            let share_ms: Vec<f64> = (0..n).map(|r| if r == 0 { mean * imbalance } else { mean }).collect();
            let mut row = Row { n, measured: false, message_ms: last.message_ms, message_bytes: last.message_bytes, share_ms, listed_bytes: vec![listed_total / n as f64; n as usize], display_ms: last.display_ms, json: serde_json::Value::Null };
            let (values, line) = row.predict(spec, &link, s.host_cores, settings.sampler.leaves, &mut one_device, serde_json::json!({"fit_ms": [a, b]}));
            let _ = writeln!(out.report, "{line}");
            csv.row(&values);
            rows.push(row.json);
        }
    }
    out.json("sort_first", serde_json::json!({"link": link, "link_measured": s.link.is_some(), "host_cores": s.host_cores, "iterations": iterations, "balance_every": DEFAULT_BALANCE_EVERY, "rows": rows}));
    out.write_csv("sort_first.csv", csv)
}

/// One device count's costs, measured here or fitted, and what they predict.
struct Row {
    n: u32,
    measured: bool,
    message_ms: f64,
    message_bytes: f64,
    share_ms: Vec<f64>,
    listed_bytes: Vec<f64>,
    display_ms: f64,
    json: serde_json::Value,
}

impl Row {
    /// The prediction: the CSV row and the report's line; the row's JSON (with `extra`) kept.
    fn predict(&mut self, spec: &str, link: &Link, host_cores: Option<u32>, leaves: u32, one_device: &mut Option<f64>, extra: serde_json::Value) -> (Vec<String>, String) {
        let n = self.n;
        let (predicted, _, transfers) = predicted_ms(self.message_ms, self.message_bytes, &self.share_ms, &self.listed_bytes, leaves, self.display_ms, link, host_cores);
        let slowest = self.share_ms.iter().copied().fold(0.0, f64::max);
        let sum: f64 = self.share_ms.iter().sum();
        let single = *one_device.get_or_insert(predicted);
        let (speedup, imbalance) = (single / predicted, slowest / (sum / n as f64).max(f64::MIN_POSITIVE));
        let efficiency = speedup / n as f64;
        let shares = if self.measured { "run here" } else { "fitted" };
        let (message_ms, display_ms) = (self.message_ms, self.display_ms);
        let line = format!("| {spec} | {n} | {shares} | {message_ms:.2} | {slowest:.2} | {sum:.2} | {transfers:.3} | {display_ms:.2} | {predicted:.2} | {speedup:.2} | {:.0}% | {imbalance:.2} |", 100.0 * efficiency);
        let values = [spec.to_string(), n.to_string(), shares.to_string(), format!("{message_ms:.4}"), format!("{slowest:.4}"), format!("{sum:.4}"), format!("{transfers:.4}"), format!("{display_ms:.4}"), format!("{predicted:.4}"), format!("{speedup:.4}"), format!("{efficiency:.4}"), format!("{imbalance:.4}")].to_vec();
        let mut json = serde_json::json!({
            "volume": spec, "devices": n, "shares": shares, "message_ms": message_ms, "message_bytes": self.message_bytes, "share_ms": self.share_ms,
            "listed_bytes": self.listed_bytes, "display_ms": display_ms, "transfers_ms": transfers, "predicted_ms": predicted, "speedup": speedup, "efficiency": efficiency, "imbalance": imbalance,
        });
        if let (Some(json), Some(extra)) = (json.as_object_mut(), extra.as_object()) {
            json.extend(extra.clone());
        }
        self.json = json;
        (values, line)
    }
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

    #[test]
    fn the_fit_finds_the_fixed_and_the_shrinking_part_of_a_share() {
        let points: Vec<(u32, f64)> = [1, 2, 4, 8].iter().map(|&n| (n, 3.0 + 40.0 / n as f64)).collect();
        let (a, b) = fit_shares(&points);
        assert!((a - 3.0).abs() < 1e-9 && (b - 40.0).abs() < 1e-9, "{a} {b}");
        assert_eq!(fit_shares(&[(2, 5.0)]), (0.0, 10.0));
        assert_eq!(fit_shares(&[]), (0.0, 0.0));
    }
}
