//! `sort_last`: sort-last framed rendering over N devices (`distributed`) predicted from this
//! device. Every part of the real k-d split (`distributed::split`) is rendered here alone, its
//! march clipped to its box (warm host times of each render, from its submission to its image
//! in host memory: measured, not modelled; the GPU times beside); the N devices are taken to
//! run their parts at once, then binary swap and the gather at the writing device cost what
//! `composite::predicted_ms` says over a link measured by `render --distributed sort-last
//! --measure-link` (`--link`), or over the assumed one (stated). With `--host-cores C` the N
//! devices share C cores of one host (lavapipe devices of one thread each: what
//! `scripts/sort-last` runs to hold the prediction to MPI runs on this machine): the parts'
//! renders and binary swap's rounds, host work both, are shared out among the cores.

use std::fmt::Write as _;

use super::report::{Csv, Report};
use super::{base_camera, Setup, Suite};
use crate::distributed::composite::{self, Link};
use crate::distributed::sort_last::{InProcess, PartSource};
use crate::framed::raycast::RenderSettings;
use crate::Error;

/// The link taken where none was measured: the bandwidth `scaling` assumes, no latency.
pub const ASSUMED_LINK: Link = Link { latency_us: 0.0, gb_per_s: super::scaling::LINK_GB_PER_S, bytes: 0 };
/// Measured renders of each split after one unmeasured.
const RENDERS: usize = 8;

/// The device counts predicted.
fn devices(s: &Setup) -> &'static [u32] {
    match s.suite {
        Suite::Quick => &[1, 2, 4],
        Suite::Thesis => &super::scaling::DEVICES,
    }
}

/// Progress ticks: one a split of each data set.
pub(super) fn ticks(s: &Setup) -> u64 {
    (s.volumes.len() * devices(s).len()) as u64
}

/// ns a pixel the over operator takes on this host (`composite::composite_into`, the best of
/// five passes over an image of `pixels`).
fn over_ns_per_pixel(pixels: usize) -> f64 {
    let front: Vec<[f32; 4]> = (0..pixels).map(|i| [0.1, 0.2, 0.3, (i % 7) as f32 / 8.0]).collect();
    let back = vec![[0.3f32, 0.2, 0.1, 0.5]; pixels];
    (0..5)
        .map(|_| {
            let mut image = front.clone();
            let started = std::time::Instant::now();
            composite::composite_into(&mut image, &back, true);
            std::hint::black_box(&image);
            started.elapsed().as_secs_f64() * 1e9 / pixels.max(1) as f64
        })
        .fold(f64::INFINITY, f64::min)
}

pub(super) fn sort_last(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let link = s.link.unwrap_or(ASSUMED_LINK);
    let pixels = (s.plan.width * s.plan.height) as usize;
    let over_ns = over_ns_per_pixel(pixels);
    let link_text = if s.link.is_some() {
        format!("as measured: {:.2} µs one way, {:.2} GB/s", link.latency_us, link.gb_per_s)
    } else {
        format!("assumed: {} GB/s, no latency (not measured; `--link` takes one `render --distributed sort-last --measure-link` measured)", link.gb_per_s)
    };
    let cores_text = s.host_cores.map_or("each device its own".to_string(), |c| format!("the devices share {c} cores of one host"));
    let _ = writeln!(
        out.report,
        "\n## Sort-last over N devices, predicted from parts rendered here\n\nEach part of the k-d split rendered alone on this device (the march clipped to its box, {RENDERS} warm renders, the mean host time of each from its submission to its image in host memory); the devices render at once ({cores_text}; with more devices than cores the renders and binary swap's rounds time-shared), then binary swap and the gather at the writing device over the link ({link_text}), the over operator at {over_ns:.2} ns a pixel. Speed-up against one device; efficiency = speed-up / devices; imbalance = slowest part / mean part.\n\n| data set | devices | slowest part ms | parts' sum ms | compositing ms | gather ms | predicted ms | speed-up | efficiency | imbalance |\n|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut csv = Csv::new(&["volume", "devices", "slowest_part_ms", "parts_sum_ms", "compositing_ms", "gather_ms", "predicted_ms", "speedup", "efficiency", "imbalance"]);
    let mut rows = Vec::new();
    let camera = base_camera();
    let settings = RenderSettings::sized(s.plan.width, s.plan.height);
    for (spec, volume) in &s.volumes {
        let source = PartSource::whole(volume.clone());
        let mut one_device = None;
        for &n in devices(s) {
            let mut parts = InProcess::new(s.ctx, &source, n, &s.bone, &settings)?;
            parts.render(&camera)?;
            let (mut part_ms, mut part_gpu_ms) = (vec![0.0; n as usize], vec![0.0; n as usize]);
            let mut voxels = Vec::new();
            for _ in 0..RENDERS {
                let (_, images) = parts.render(&camera)?;
                for ((host, gpu), part) in part_ms.iter_mut().zip(part_gpu_ms.iter_mut()).zip(&images) {
                    *host += part.host_ms / RENDERS as f64;
                    *gpu += part.gpu_ms / RENDERS as f64;
                }
                voxels = images.iter().map(|p| p.voxels).collect();
            }
            let slowest = part_ms.iter().cloned().fold(0.0, f64::max);
            let sum: f64 = part_ms.iter().sum();
            // At once on their own devices, or time-shared on the host's cores.
            let work = s.host_cores.map_or(slowest, |cores| slowest.max(sum / cores.min(n) as f64));
            // More devices than cores: each round's exchange and over operator time-shared too.
            let shared = s.host_cores.map_or(1.0, |cores| (n as f64 / cores as f64).max(1.0));
            let (compositing, gather) = composite::predicted_ms(pixels, n, &link, over_ns);
            let compositing = compositing * shared;
            let predicted = work + compositing + gather;
            let single = *one_device.get_or_insert(predicted);
            let (speedup, imbalance) = (single / predicted, slowest / (sum / n as f64).max(f64::MIN_POSITIVE));
            let efficiency = speedup / n as f64;
            let _ = writeln!(out.report, "| {spec} | {n} | {slowest:.2} | {sum:.2} | {compositing:.3} | {gather:.3} | {predicted:.2} | {speedup:.2} | {:.0}% | {imbalance:.2} |", 100.0 * efficiency);
            csv.row(&[spec.clone(), n.to_string(), format!("{slowest:.4}"), format!("{sum:.4}"), format!("{compositing:.4}"), format!("{gather:.4}"), format!("{predicted:.4}"), format!("{speedup:.4}"), format!("{efficiency:.4}"), format!("{imbalance:.4}")]);
            rows.push(serde_json::json!({
                "volume": spec, "devices": n, "part_ms": part_ms, "part_gpu_ms": part_gpu_ms, "part_voxels": voxels, "slowest_part_ms": slowest, "parts_sum_ms": sum,
                "compositing_ms": compositing, "gather_ms": gather, "predicted_ms": predicted, "speedup": speedup, "efficiency": efficiency, "imbalance": imbalance,
            }));
            out.progress.tick();
        }
    }
    out.json("sort_last", serde_json::json!({"link": link, "link_measured": s.link.is_some(), "host_cores": s.host_cores, "over_ns_per_pixel": over_ns, "renders": RENDERS, "rows": rows}));
    out.write_csv("sort_last.csv", csv)
}
