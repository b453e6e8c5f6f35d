//! `scaling`: a plan past one GPU (issue 20, item 5, `docs/scaling.md`), simulated from costs
//! measured on this device. Nothing here runs on several devices: the measured per-leaf and
//! per-brick costs are shared among N simulated devices, and what the result would be is
//! predicted.
//!
//! - **Sort-first, frameless**: each device owns a subtree of the 2-d tree (a run of leaves in
//!   depth-first order, so its tiles are neighbours) and samples, reconstructs, assesses and
//!   adapts only those; the runs are cut where the measured per-leaf costs balance. A leaf's
//!   cost: its share of the measured `sample` time by its samples (equal shares, the thesis'
//!   allocation) times the steps its rays take (the framed render's per-pixel step counter
//!   over its tile), its share of `reconstruct` and `assess` by its pixels, and of the tree
//!   update by its count. The display device then gathers the other devices' tiles.
//! - **Sort-last, framed**: each device holds a box of bricks (recursive bisection of the brick
//!   grid at the cost median) and casts every ray through its box; the images are composited
//!   by binary swap (IceT's scheme). A brick's cost: the samples it served with early ray
//!   termination off (`BRICK_STEPS`: a device cannot know how opaque the boxes in front of it
//!   are), at the ray caster's measured time per sample (with termination on, one device).
//!
//! The link between devices is `--link`'s, as `render --distributed sort-last --measure-link`
//! measures it between two ranks, or `LINK_GB_PER_S` without latency, a stated assumption; the
//! compositing time follows from it and the bytes moved. (Both schemes now run over MPI:
//! `sort_first` and `sort_last` predict them as built, from shares and parts run here.)

use std::fmt::Write as _;

use super::report::{Csv, Report};
use super::{base_camera, Setup};
use crate::frameless::{FramelessRenderer, FramelessSettings};
use crate::framed::raycast::RenderSettings;
use crate::framed::bricks::bricks_of;
use crate::framed::render::FramedRenderer;
use crate::data::settings::VolumeMemory;
use crate::distributed::composite::Link;
use crate::frameless::tree::{Tree, NONE};
use crate::Error;

/// Assumed bandwidth between devices, GB/s (PCIe 4.0 x16, about what one direction delivers).
pub const LINK_GB_PER_S: f64 = 25.0;
/// Bytes a pixel of the composited image takes on the link (RGBA, f32).
const PIXEL_BYTES: f64 = 16.0;
/// Device counts predicted (the 2, 4, 8 and 64, and those between, to see where
/// scaling stops).
pub const DEVICES: [u32; 7] = [1, 2, 4, 8, 16, 32, 64];

/// One leaf's measured cost in ms, by the stages that share it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LeafCost {
    pub pixels: u32,
    pub ms: f64,
}

/// What N devices would take for one iteration or frame, and what bounds it.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Prediction {
    pub devices: u32,
    /// The busiest device's work and the compositing after it, ms.
    pub critical_ms: f64,
    pub compositing_ms: f64,
    pub speedup: f64,
    /// The busiest device's work over the mean device's.
    pub imbalance: f64,
}


/// Sort-first: `leaves` in depth-first order cut into `n` runs of balanced cost (a leaf goes
/// to the device whose share its middle falls in); every device also pays `fixed_ms` (what a
/// dispatch costs whatever its size), and the display device gathers the others' pixels.
pub fn sort_first(leaves: &[LeafCost], fixed_ms: f64, n: u32, link: &Link) -> Prediction {
    let total: f64 = leaves.iter().map(|l| l.ms).sum();
    let pixels: u32 = leaves.iter().map(|l| l.pixels).sum();
    let mut loads = vec![(0.0f64, 0u32); n as usize];
    let mut prefix = 0.0;
    for leaf in leaves {
        // The device whose share the leaf's middle falls in.
        let device = (((prefix + leaf.ms / 2.0) / total.max(f64::MIN_POSITIVE)) * n as f64).floor().clamp(0.0, n as f64 - 1.0) as usize;
        loads[device].0 += leaf.ms;
        loads[device].1 += leaf.pixels;
        prefix += leaf.ms;
    }
    let busiest = loads.iter().map(|l| l.0).fold(0.0, f64::max);
    let own = loads[0].1;
    let compositing = if n > 1 { link.ms((pixels - own) as f64 * PIXEL_BYTES) } else { 0.0 };
    let critical = busiest + fixed_ms + compositing;
    Prediction { devices: n, critical_ms: critical, compositing_ms: compositing, speedup: (total + fixed_ms) / critical, imbalance: busiest / (total / n as f64) }
}

/// Sort-last: the brick grid `grid` (x fastest) split by recursive bisection along its
/// longest axis at the cost median into `n` (a power of two) boxes, each box's device
/// costing what its bricks cost (`costs`, ms); `single_ms` what one device takes with early
/// termination; binary-swap compositing of `pixels` then the gather at the display.
pub fn sort_last(grid: [u32; 3], costs: &[f64], n: u32, single_ms: f64, pixels: u32, link: &Link) -> Prediction {
    let mut boxes = vec![([0u32; 3], grid)];
    while boxes.len() < n as usize {
        let mut next = Vec::new();
        for (lo, hi) in boxes {
            let axis = (0..3).max_by_key(|&a| hi[a] - lo[a]).unwrap_or(0);
            if hi[axis] - lo[axis] < 2 {
                // Too thin to split: it stays whole, and a device has nothing.
                next.push((lo, hi));
                next.push((lo, lo));
                continue;
            }
            // The cost of each slab of the box across `axis`.
            let mut slabs = vec![0.0; (hi[axis] - lo[axis]) as usize];
            for_each_brick(lo, hi, |at| slabs[(at[axis] - lo[axis]) as usize] += costs[((at[2] * grid[1] + at[1]) * grid[0] + at[0]) as usize]);
            let half = slabs.iter().sum::<f64>() / 2.0;
            let mut cut = lo[axis] + 1;
            let mut acc = slabs[0];
            while cut + 1 < hi[axis] && acc + slabs[(cut - lo[axis]) as usize] <= half {
                acc += slabs[(cut - lo[axis]) as usize];
                cut += 1;
            }
            let (mut left_hi, mut right_lo) = (hi, lo);
            left_hi[axis] = cut;
            right_lo[axis] = cut;
            next.push((lo, left_hi));
            next.push((right_lo, hi));
        }
        boxes = next;
    }
    let load = |&(lo, hi): &([u32; 3], [u32; 3])| -> f64 {
        let mut c = 0.0;
        for_each_brick(lo, hi, |at| c += costs[((at[2] * grid[1] + at[1]) * grid[0] + at[0]) as usize]);
        c
    };
    let loads: Vec<f64> = boxes.iter().map(load).collect();
    let busiest = loads.iter().cloned().fold(0.0, f64::max);
    let mean = loads.iter().sum::<f64>() / n as f64;
    // Binary swap sends half the current image each of log2 n rounds (1 - 1/n of it in all);
    // the display gathers the other n - 1 pieces.
    let share = 1.0 - 1.0 / n as f64;
    let compositing = if n > 1 { 2.0 * link.ms(pixels as f64 * PIXEL_BYTES * share) } else { 0.0 };
    let critical = if n > 1 { busiest + compositing } else { single_ms };
    Prediction { devices: n, critical_ms: critical, compositing_ms: compositing, speedup: single_ms / critical, imbalance: busiest / mean.max(f64::MIN_POSITIVE) }
}

/// Calls `f` with every brick of the box [lo, hi), x fastest.
fn for_each_brick(lo: [u32; 3], hi: [u32; 3], mut f: impl FnMut([u32; 3])) {
    for z in lo[2]..hi[2] {
        for y in lo[1]..hi[1] {
            for x in lo[0]..hi[0] {
                f([x, y, z]);
            }
        }
    }
}

/// The leaf positions of `tree` in depth-first order (neighbouring tiles next to each other).
fn depth_first(tree: &Tree) -> Vec<u32> {
    let mut order = Vec::with_capacity(tree.leaves.len());
    let mut stack = vec![tree.root];
    while let Some(slot) = stack.pop() {
        let node = tree.nodes[slot as usize];
        if node.child0 == NONE {
            order.push(node.leaf_pos);
        } else {
            stack.push(node.child1);
            stack.push(node.child0);
        }
    }
    order
}

pub(super) fn scaling(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let link = s.link.unwrap_or(super::sort_last::ASSUMED_LINK);
    let link_text = match s.link {
        Some(l) => format!("as measured: {:.2} µs one way, {:.2} GB/s", l.latency_us, l.gb_per_s),
        None => format!("assumed at {LINK_GB_PER_S} GB/s (not measured; `--link` takes a measured one)"),
    };
    let _ = writeln!(
        out.report,
        "\n## Scaling past one device, simulated from measured costs\n\nSort-first (frameless, each device a subtree of the 2-d tree, cut by measured per-leaf cost) and sort-last (framed, each device a box of bricks, binary-swap compositing); costs from this device's GPU timestamps and step counters, the link between devices {link_text}. Speed-up against one device; efficiency = speed-up / devices; imbalance = busiest device / mean device.\n\n| data set | scheme | devices | ms | of which compositing | speed-up | efficiency | imbalance |\n|---|---|---|---|---|---|---|---|"
    );
    let mut csv = Csv::new(&["volume", "scheme", "devices", "critical_ms", "compositing_ms", "speedup", "efficiency", "imbalance"]);
    let mut rows = Vec::new();
    let mut stops = Vec::new();
    let camera = base_camera();
    for (spec, volume) in &s.volumes {
        // The frameless loop: stage times and the tree it adapted; and the loop at a sixteenth
        // of the samples, whose sampling time tells what a dispatch costs whatever its size.
        let settings = s.base.with(|c| c.sampler.count_steps = true);
        let stages = settings.stages();
        let mean_times = |settings: &FramelessSettings, out: &mut Report| -> Result<(Vec<f64>, Tree), Error> {
            let mut renderer = FramelessRenderer::new(s.ctx, volume.clone(), &s.bone, settings.clone())?;
            let mut stage_ms = vec![0.0; stages.len()];
            for i in 0..s.plan.warmup + s.plan.iterations {
                let times = renderer.iterate(&camera)?;
                if i >= s.plan.warmup {
                    for (acc, stage) in stage_ms.iter_mut().zip(&stages) {
                        *acc += times.ms(stage) / s.plan.iterations as f64;
                    }
                }
                out.progress.tick();
            }
            Ok((stage_ms, renderer.tree()?))
        };
        let (stage_ms, tree) = mean_times(&settings, out)?;
        let (small_ms, _) = mean_times(&settings.with(|c| c.sampler.ratio = settings.sampler.ratio / 16.0), out)?;
        let ms = |name: &str| stages.iter().position(|s| *s == name).map_or(0.0, |i| stage_ms[i]);
        let sample_at = |times: &[f64]| stages.iter().position(|s| *s == "sample").map_or(0.0, |i| times[i]);
        // sample = fixed + per-sample x samples, at 1 and 1/16 of the samples.
        let variable = ((sample_at(&stage_ms) - sample_at(&small_ms)) * 16.0 / 15.0).clamp(0.0, sample_at(&stage_ms));
        let fixed_ms = sample_at(&stage_ms) - variable;

        // The framed render in bricks: per-pixel steps (termination on) and per-brick
        // samples (termination off); each rendered once first (the first render of a
        // pipeline is slower).
        let raycast = RenderSettings::sized(s.plan.width, s.plan.height).with(|r| {
            r.raycast.volume_memory = VolumeMemory::Bricks;
            r.brick_steps = true;
        });
        let warm = |settings: RenderSettings| -> Result<crate::framed::render::Frame, Error> {
            let mut renderer = FramedRenderer::new(s.ctx, volume.clone(), &s.bone, settings)?;
            renderer.render(&camera)?;
            renderer.render(&camera)
        };
        let frame = warm(raycast.clone())?;
        let unterminated = warm(raycast.with(|r| r.raycast.ert = 1.0))?;
        let framed_ms = frame.times.ms("raycast");
        let ns_per_step = framed_ms * 1e6 / frame.samples().max(1) as f64;

        // Sort-first: each leaf's share of each stage.
        let width = s.plan.width;
        let steps = |b: [u32; 4]| -> f64 {
            let mut sum = 0u64;
            for y in b[1]..b[3] {
                for x in b[0]..b[2] {
                    sum += (frame.ray_info[(y * width + x) as usize] & 0x7FFF_FFFF) as u64;
                }
            }
            sum as f64 / crate::frameless::tree::area(b).max(1) as f64
        };
        let bounds: Vec<[u32; 4]> = tree.leaves.iter().map(|&slot| tree.nodes[slot as usize].bounds).collect();
        let weights: Vec<f64> = bounds.iter().map(|&b| steps(b)).collect();
        let weight_sum: f64 = weights.iter().sum::<f64>().max(f64::MIN_POSITIVE);
        let pixels_total = (s.plan.width * s.plan.height) as f64;
        let leaves_n = tree.leaves.len() as f64;
        let assessed: Vec<f64> = bounds.iter().map(|&b| crate::frameless::tree::area(b).min(settings.sampler.assess_budget.max(1)) as f64).collect();
        let assessed_sum: f64 = assessed.iter().sum();
        let tree_ms = ms("sort") + ms("condition") + ms("split_merge");
        let other_ms: f64 = stage_ms.iter().sum::<f64>() - ms("sample") - ms("reconstruct") - ms("assess") - tree_ms;
        let leaf_costs: Vec<LeafCost> = depth_first(&tree)
            .into_iter()
            .map(|p| {
                let p = p as usize;
                let area = crate::frameless::tree::area(bounds[p]);
                let ms = variable * weights[p] / weight_sum
                    + ms("reconstruct") * area as f64 / pixels_total
                    + ms("assess") * assessed[p] / assessed_sum.max(1.0)
                    + (tree_ms + other_ms) / leaves_n;
                LeafCost { pixels: area, ms }
            })
            .collect();

        // Sort-last: each brick's samples without termination, at the framed time per sample.
        let grid = bricks_of(volume.dims);
        let brick_costs: Vec<f64> = unterminated.brick_steps.clone().unwrap_or_default().iter().map(|&n| n as f64 * ns_per_step / 1e6).collect();
        for (scheme, predict) in [
            ("sort-first, frameless", &(|n: u32| sort_first(&leaf_costs, fixed_ms, n, &link)) as &dyn Fn(u32) -> Prediction),
            ("sort-last, framed", &|n: u32| sort_last(grid, &brick_costs, n, framed_ms, s.plan.width * s.plan.height, &link)),
        ] {
            let mut stop = None;
            for n in DEVICES {
                let p = predict(n);
                let efficiency = p.speedup / n as f64;
                if stop.is_none() && efficiency < 0.5 {
                    stop = Some(n);
                }
                let _ = writeln!(out.report, "| {spec} | {scheme} | {n} | {:.2} | {:.2} | {:.2} | {:.0}% | {:.2} |", p.critical_ms, p.compositing_ms, p.speedup, 100.0 * efficiency, p.imbalance);
                csv.row(&[spec.clone(), scheme.into(), n.to_string(), format!("{:.4}", p.critical_ms), format!("{:.4}", p.compositing_ms), format!("{:.4}", p.speedup), format!("{:.4}", efficiency), format!("{:.4}", p.imbalance)]);
                rows.push(serde_json::json!({"volume": spec, "scheme": scheme, "devices": n, "critical_ms": p.critical_ms, "compositing_ms": p.compositing_ms, "speedup": p.speedup, "efficiency": efficiency, "imbalance": p.imbalance}));
            }
            stops.push(format!("{spec}, {scheme}: {}", stop.map_or("efficiency stays at or above 50% up to 64 devices".to_string(), |n| format!("efficiency falls below 50% at {n} devices"))));
        }
        rows.push(serde_json::json!({
            "volume": spec, "measured": {
                "stage_ms": stages.iter().zip(&stage_ms).map(|(s, m)| (s.to_string(), *m)).collect::<std::collections::BTreeMap<_, _>>(),
                "leaves": tree.leaves.len(), "framed_ms": framed_ms, "framed_samples": frame.samples(), "unterminated_samples": unterminated.samples(),
                "bricks": grid, "ns_per_framed_step": ns_per_step, "sample_fixed_ms": fixed_ms, "sample_ms_at_a_sixteenth": sample_at(&small_ms),
            }
        }));
        out.progress.tick();
    }
    let _ = writeln!(out.report, "\nWhere scaling stops: {}.", stops.join("; "));
    out.json("scaling", serde_json::json!({"link": link, "link_measured": s.link.is_some(), "link_gb_per_s": link.gb_per_s, "rows": rows, "stops": stops}));
    out.write_csv("scaling.csv", csv)
}

#[cfg(test)]
mod tests {
    use super::*;
    const ASSUMED: Link = crate::app::bench::sort_last::ASSUMED_LINK;

    /// Four equal leaves of 100 pixels, 1 ms each: two devices take two each, and the display
    /// device gathers the other's 200 pixels (3200 bytes at 25 GB/s: 1.28e-4 ms).
    #[test]
    fn sort_first_splits_by_cost_and_pays_the_gather() {
        let leaves = [LeafCost { pixels: 100, ms: 1.0 }; 4];
        let p = sort_first(&leaves, 0.0, 2, &ASSUMED);
        assert!((p.compositing_ms - 200.0 * 16.0 / 25e9 * 1e3).abs() < 1e-12);
        assert!((p.critical_ms - (2.0 + p.compositing_ms)).abs() < 1e-12);
        assert!((p.speedup - 4.0 / p.critical_ms).abs() < 1e-12 && (p.imbalance - 1.0).abs() < 1e-12);
        // A fixed cost every device pays: (4 + 1) / (2 + 1 + gather).
        let fixed = sort_first(&leaves, 1.0, 2, &ASSUMED);
        assert!((fixed.speedup - 5.0 / (3.0 + fixed.compositing_ms)).abs() < 1e-12);
        // One leaf as dear as the rest together: it alone bounds two devices.
        let uneven = [LeafCost { pixels: 1, ms: 3.0 }, LeafCost { pixels: 1, ms: 1.0 }, LeafCost { pixels: 1, ms: 1.0 }, LeafCost { pixels: 1, ms: 1.0 }];
        let p = sort_first(&uneven, 0.0, 2, &ASSUMED);
        assert!(p.critical_ms - 3.0 < 1e-5 && p.critical_ms >= 3.0, "{p:?}");
        assert_eq!(sort_first(&leaves, 0.5, 1, &ASSUMED).speedup, 1.0);
    }

    /// A 4x1x1 grid of bricks costing 1, 1, 1, 5: two devices cut it at the median (the
    /// first three against the fourth), four take one brick each; binary swap moves the
    /// image twice, 1 - 1/n of it.
    #[test]
    fn sort_last_bisects_at_the_cost_median() {
        let costs = [1.0, 1.0, 1.0, 5.0];
        let two = sort_last([4, 1, 1], &costs, 2, 8.0, 1000, &ASSUMED);
        let link = |share: f64| 2.0 * 1000.0 * 16.0 * share / 25e9 * 1e3;
        assert!((two.critical_ms - (5.0 + link(0.5))).abs() < 1e-12, "{two:?}");
        let four = sort_last([4, 1, 1], &costs, 4, 8.0, 1000, &ASSUMED);
        assert!((four.critical_ms - (5.0 + link(0.75))).abs() < 1e-12, "{four:?}");
        assert!((four.imbalance - 2.5).abs() < 1e-12);
        assert_eq!(sort_last([4, 1, 1], &costs, 1, 8.0, 1000, &ASSUMED).speedup, 1.0);
    }
}
