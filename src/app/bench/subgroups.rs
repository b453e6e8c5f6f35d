//! `subgroups`: the three sampling distributions with their exact SIMD utilisation, and how
//! far apart a subgroup's rays start (memory divergence, which utilisation does not count),
//! at every subgroup width the device delivers, for every data set (thesis Table 5.5 at
//! other widths). A process has one width on lavapipe (`LP_NATIVE_VECTOR_WIDTH`, read when the
//! Vulkan instance is made), so the experiment runs one child process per width and gathers
//! their rows; on a device with subgroup size control each child requires one size. A width
//! the device advertises but does not deliver (lavapipe at 1024 and 2048 launches 16 lanes)
//! is skipped with a line saying so. Beside them, modelled rows: warps of 4 to 64 lanes formed
//! from what every sampling invocation did (`sampler.model_lanes`, the `model_warps` stage),
//! the 32-lane ones set beside the thesis' measured Table 5.5 (a GTX 680, 32-lane warps).

use std::fmt::Write as _;
use std::process::Command;

use super::cost_model::cost_model;
use super::measure::cell;
use super::report::{Csv, Report};
use super::Setup;
use crate::frameless::sample::Distribution;
use crate::scene::Motion;
use crate::Error;

/// Set in a child: measure at this process's width and write the rows.
const CHILD: &str = "FRAMELESS_BENCH_SUBGROUPS_CHILD";
/// Set in a child on a device with subgroup size control: the size to require.
const REQUIRE: &str = "FRAMELESS_BENCH_SUBGROUP_SIZE";

/// The warp widths modelled in the parent process, whatever the device delivers (at most the
/// workgroup).
pub const MODELLED_LANES: [u32; 5] = [4, 8, 16, 32, 64];

/// The thesis' Table 5.5 (GTX 680, 32-lane warps): per data set, the sampling ms of random and
/// of spatially close (coherent) sampling, as printed there.
const THESIS_TABLE_5_5: [(&str, f64, f64); 3] = [("bucky", 7.73, 4.78), ("jet", 69.70, 12.34), ("chameleon", 80.83, 53.15)];

/// lavapipe's vector widths in bits and the subgroup size each advertises.
const LAVAPIPE_WIDTHS: [(u32, u32); 5] = [(128, 4), (256, 8), (512, 16), (1024, 32), (2048, 64)];

/// One child each: (what to set in its environment, the lanes asked for).
pub(super) fn widths(s: &Setup) -> Vec<(Vec<(&'static str, String)>, u32)> {
    let info = s.ctx.info();
    if info.driver_name == "llvmpipe" {
        return LAVAPIPE_WIDTHS.iter().map(|&(bits, lanes)| (vec![("LP_NATIVE_VECTOR_WIDTH", bits.to_string())], lanes)).collect();
    }
    if info.subgroup_size_control {
        return (0..8).map(|k| 1u32 << k).filter(|n| (info.min_subgroup_size..=info.max_subgroup_size).contains(n)).map(|n| (vec![(REQUIRE, n.to_string())], n)).collect();
    }
    vec![(Vec::new(), info.subgroup_size)]
}

pub(super) fn subgroups(s: &Setup, out: &mut Report) -> Result<(), Error> {
    if std::env::var_os(CHILD).is_some() {
        return measure_here(s, out);
    }
    let exe = std::env::current_exe().map_err(|e| Error::Output(format!("the frameless executable: {e}")))?;
    let specs: Vec<&str> = s.volumes.iter().map(|(spec, _)| spec.as_str()).collect();
    let mut rows = Vec::new();
    let mut skipped = Vec::new();
    for (env, lanes) in widths(s) {
        let dir = std::env::temp_dir().join(format!("frameless-subgroups-{}-{lanes}", std::process::id()));
        let mut child = Command::new(&exe);
        child
            .args(["bench", "--suite", s.suite.name(), "--size", &format!("{}x{}", s.plan.width, s.plan.height), "--iterations", &s.plan.iterations.to_string()])
            .args(["--volumes", &specs.join(","), "--only", "subgroups", "--out"])
            .arg(&dir)
            .env(CHILD, "1");
        for (key, value) in &env {
            child.env(key, value);
        }
        let output = child.output().map_err(|e| Error::Output(format!("{}: {e}", exe.display())))?;
        let setting = env.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ");
        if !output.status.success() {
            let stderr = String::from_utf8_lossy(&output.stderr);
            let line = stderr.lines().rev().find(|l| l.starts_with("error")).unwrap_or("").to_string();
            // A width the device refuses to make (for example the sort or a kernel at a size
            // it cannot build) is a skipped width, said so; a validation message is a failure.
            if stderr.contains("validation") || !line.contains("Unsupported") && !line.contains("not supported") && !line.contains("does not deliver") && !line.contains("launches only") {
                return Err(Error::Output(format!("the subgroups child at {setting} failed: {stderr}")));
            }
            skipped.push(format!("{setting} ({lanes} lanes): {line}"));
            continue;
        }
        let results: serde_json::Value = std::fs::read_to_string(dir.join("results.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .ok_or_else(|| Error::Output(format!("the subgroups child at {setting} wrote no results.json")))?;
        let entry = &results["experiments"]["subgroups"];
        if let Some(reason) = entry["skipped"].as_str() {
            skipped.push(format!("{setting} ({lanes} lanes): {reason}"));
        } else if let Some(child_rows) = entry["rows"].as_array() {
            rows.extend(child_rows.iter().cloned().map(|mut r| {
                r["setting"] = serde_json::json!(setting);
                r
            }));
        }
        let _ = std::fs::remove_dir_all(&dir);
        out.progress.tick();
    }
    rows.extend(modelled_rows(s, out)?);
    write_table(s, out, &rows, &skipped)
}

/// The experiment's runs replay their rays for lines every this many iterations
/// (`sampler.model_lines_every`): the replay costs some 20 times the sampling, and a layout's
/// lines change slowly as the tree adapts.
const LINES_EVERY: u32 = 5;

/// Whether the modelled rows at `lanes` lanes count lines too (`model_lines`): up to 64 lanes.
fn lines_modelled(lanes: u32) -> bool {
    lanes <= crate::frameless::model_lines::MODEL_GROUP
}

/// Every data set and distribution with warps modelled at each width of `MODELLED_LANES`
/// (coherent runs laid out for that width): rows marked `modelled`, whose figures are counted,
/// not timed; their `sample_ms` is this device's time of that layout.
fn modelled_rows(s: &Setup, out: &mut Report) -> Result<Vec<serde_json::Value>, Error> {
    let distributions = [Distribution::Coherent, Distribution::Tiles, Distribution::Random];
    let lanes: Vec<u32> = MODELLED_LANES.into_iter().filter(|&w| w <= s.base.sampler.workgroup).collect();
    let mut rows = Vec::new();
    for (spec, volume) in &s.volumes {
        let runs: Vec<_> = lanes
            .iter()
            .flat_map(|&w| distributions.iter().map(move |&d| (w, d)))
            .map(|(w, distribution)| s.run(format!("{} {w} modelled", distribution.name()), volume, s.base.with(|c| { c.sampler.distribution = distribution; c.sampler.model_lanes = w; c.sampler.model_lines = lines_modelled(w); c.sampler.model_lines_every = LINES_EVERY; }), Motion::Static))
            .collect();
        let measured = s.measure(&runs, out)?;
        for (run, m) in runs.iter().zip(&measured) {
            let w = run.settings.sampler.model_lanes;
            let c = m.modelled.unwrap_or_default();
            let lines = m.lines.filter(|l| l.mismatches == 0);
            rows.push(serde_json::json!({
                "volume": spec,
                "distribution": run.settings.sampler.distribution.name(),
                "ratio": run.settings.sampler.ratio,
                "rays": run.settings.samples_per_iteration(),
                "iterations": m.stage("sample").runs,
                "subgroup_size": w,
                "modelled": true,
                "sample_ms": m.stage("sample"),
                "simd_utilisation": c.utilisation(),
                "below_half": c.below_half(),
                "warp_iterations": c.warp_iterations(w),
                "steps": c.lane_steps,
                "slots": c.lane_slots,
                "spread_pixels_per_lane": c.spread_per_lane(),
                "lines_per_iteration": lines.map(|l| l.lines as f64 / m.lines_iterations.max(1) as f64),
                "lines_per_request": lines.map(|l| l.lines_per_request()),
                "lines_per_step": lines.map(|l| l.lines_per_step()),
                "cells_per_step": lines.map(|l| l.cells_per_step()),
                "replay_mismatches": m.lines.map(|l| l.mismatches),
            }));
        }
        out.trace(&format!("subgroups modelled, {spec}"), &measured);
    }
    Ok(rows)
}

/// The child's part: every data set and distribution at this process's width.
fn measure_here(s: &Setup, out: &mut Report) -> Result<(), Error> {
    let required = std::env::var(REQUIRE).ok().and_then(|v| v.parse::<u32>().ok());
    let layout = crate::measure::subgroups::probe(s.ctx, s.base.sampler.workgroup, required)?;
    if let Err(refused) = layout.require_delivered() {
        out.json("subgroups", serde_json::json!({"skipped": refused.to_string()}));
        return Ok(());
    }
    let distributions = [Distribution::Coherent, Distribution::Tiles, Distribution::Random];
    // The cost model's points: each run also models its warps at the delivered width (the
    // same warps, counted by `model_warps`) and their lines, at two sample ratios.
    let delivered = layout.delivered();
    let model = delivered.is_power_of_two() && delivered <= s.base.sampler.workgroup;
    let ratios = [s.base.sampler.ratio, s.base.sampler.ratio / 3.0];
    let mut rows = Vec::new();
    for (spec, volume) in &s.volumes {
        let runs: Vec<_> = ratios
            .iter()
            .flat_map(|&ratio| distributions.iter().map(move |&d| (ratio, d)))
            .map(|(ratio, distribution)| {
                let settings = s.base.with(|c| {
                    c.sampler.distribution = distribution;
                    c.sampler.ratio = ratio;
                    c.sampler.count_steps = true;
                    c.sampler.subgroup_size = required.unwrap_or(0);
                    if model {
                        c.sampler.model_lanes = delivered;
                        c.sampler.model_lines = lines_modelled(delivered);
                        c.sampler.model_lines_every = LINES_EVERY;
                    }
                });
                s.run(format!("{} ratio {ratio}", distribution.name()), volume, settings, Motion::Static)
            })
            .collect();
        let measured = s.measure(&runs, out)?;
        for (run, m) in runs.iter().zip(&measured) {
            let c = m.coherence.unwrap_or_default();
            let modelled = m.modelled.filter(|w| w.lane_steps == c.lane_steps && w.lane_slots == c.lane_slots);
            let lines = m.lines.filter(|l| l.mismatches == 0);
            rows.push(serde_json::json!({
                "volume": spec,
                "distribution": run.settings.sampler.distribution.name(),
                "ratio": run.settings.sampler.ratio,
                "rays": run.settings.samples_per_iteration(),
                "iterations": m.stage("sample").runs,
                "subgroup_size": delivered,
                "sample_ms": m.stage("sample"),
                "simd_utilisation": c.utilisation(),
                "below_half": c.below_half(),
                "steps": c.lane_steps,
                "slots": c.lane_slots,
                "warp_iterations": modelled.map(|w| w.warp_iterations(delivered)),
                "lines_per_iteration": lines.map(|l| l.lines as f64 / m.lines_iterations.max(1) as f64),
                "lines_per_request": lines.map(|l| l.lines_per_request()),
                "spread_pixels_per_lane": c.spread_per_lane(),
            }));
        }
        out.trace(&format!("subgroups {} lanes", layout.delivered()), &measured);
    }
    out.json("subgroups", serde_json::json!({"layout": layout.describe(), "rows": rows}));
    Ok(())
}

/// The gathered rows as the report's tables, CSV and JSON: the widths measured, the widths
/// modelled, and the modelled 32 lanes beside the thesis.
fn write_table(s: &Setup, out: &mut Report, rows: &[serde_json::Value], skipped: &[String]) -> Result<(), Error> {
    let is_modelled = |r: &serde_json::Value| r["modelled"] == true;
    // Row `r`'s `key` over that of the coherent row of its data set, width and kind.
    let over_coherent = |r: &serde_json::Value, key: &dyn Fn(&serde_json::Value) -> Option<f64>| {
        let coherent = rows.iter().find(|o| o["volume"] == r["volume"] && o["subgroup_size"] == r["subgroup_size"] && o["ratio"] == r["ratio"] && is_modelled(o) == is_modelled(r) && o["distribution"] == "coherent");
        key(r).zip(coherent.and_then(key)).map_or(f64::NAN, |(a, b)| a / b)
    };
    let sample_mean = |r: &serde_json::Value| r["sample_ms"]["mean"].as_f64();
    let warp_iterations = |r: &serde_json::Value| r["warp_iterations"].as_f64();
    let _ = writeln!(
        out.report,
        "\n## Sampling distributions at every subgroup width (thesis Table 5.5)\n\nOne child process per width ({}), each data set and distribution at two sample ratios; utilisation counted by the sampling kernel as in Table 5.5; spread: the mean L1 distance in pixels from a lane's pixel to its subgroup's centroid, how far apart the rays a subgroup marches together start (texel-cache divergence, which utilisation does not count). Each run also models its warps at the delivered width and counts their lines (the cost model's points, below): its sampling time includes writing each invocation's 16-byte record.\n\n| data set | lanes | ratio | distribution | sample | sample / coherent | SIMD utilisation | subgroups below 50% | spread px | lines a request |\n|---|---|---|---|---|---|---|---|---|---|",
        if s.ctx.info().driver_name == "llvmpipe" { "`LP_NATIVE_VECTOR_WIDTH`" } else { "a required subgroup size each" }
    );
    let mut csv = Csv::new(&["volume", "subgroup_size", "modelled", "ratio", "distribution", "sample_mean_ms", "sample_min_ms", "simd_utilisation", "below_half", "steps", "warp_iterations", "spread_pixels_per_lane", "lines_per_request", "lines_per_step", "cells_per_step"]);
    let f = |r: &serde_json::Value, key: &str| r[key].as_f64().unwrap_or(f64::NAN);
    // A figure not every row has (lines: up to 64 lanes, not of a streamed volume).
    let optional = |r: &serde_json::Value, key: &str| r[key].as_f64().map_or("-".to_string(), |v| format!("{v:.2}"));
    let sample_of = |r: &serde_json::Value| serde_json::from_value::<crate::measure::stats::Summary>(r["sample_ms"].clone()).unwrap_or_default();
    for r in rows.iter().filter(|r| !is_modelled(r)) {
        let sample = sample_of(r);
        let _ = writeln!(
            out.report,
            "| {} | {} | {} | {} | {} | {:.2} | {:.3} | {:.1}% | {:.2} | {} |",
            r["volume"].as_str().unwrap_or(""),
            r["subgroup_size"],
            r["ratio"],
            r["distribution"].as_str().unwrap_or(""),
            cell(sample),
            over_coherent(r, &sample_mean),
            f(r, "simd_utilisation"),
            100.0 * f(r, "below_half"),
            f(r, "spread_pixels_per_lane"),
            optional(r, "lines_per_request")
        );
    }
    for line in skipped {
        let _ = writeln!(out.report, "\nNot measured: {line}");
    }
    let _ = writeln!(
        out.report,
        "\n### Modelled warps, 4 to 64 lanes\n\nCounted, not timed: every sampling invocation writes its ray steps and pixel, and the `model_warps` stage forms warps of W consecutive local invocations as a W-lane device would (coherent runs laid out for W), each costing its slowest lane's steps x W. Warp iterations: the sum over warps of the slowest lane's steps, the march's cost in warp instructions. At the widths this device delivers the modelled figures equal the native counter's (tests/frameless_gpu.rs). Lines: the `model_lines` stage marches the rays again in lock step (every {LINES_EVERY}th iteration), one march iteration a round, and counts per warp and read (the same read instruction in every lane: a request) the distinct 64-byte lines of the volume's memory its active lanes touch, as the volume's layout stores it, and per warp step the distinct macro cells it looks up: memory divergence, which utilisation does not see (the replay takes every lane's recorded steps, or the row has no lines). The last column is this device's sampling time of the layout for W, not a W-lane device's.\n\n| data set | lanes | distribution | SIMD utilisation | warps below 50% | warp iterations | warp iterations / coherent | spread px | lines a request | lines a warp step | macro cells a warp step | sample here |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in rows.iter().filter(|r| is_modelled(r)) {
        let sample = sample_of(r);
        let _ = writeln!(
            out.report,
            "| {} | {} | {} | {:.3} | {:.1}% | {} | {:.2} | {:.2} | {} | {} | {} | {} |",
            r["volume"].as_str().unwrap_or(""),
            r["subgroup_size"],
            r["distribution"].as_str().unwrap_or(""),
            f(r, "simd_utilisation"),
            100.0 * f(r, "below_half"),
            r["warp_iterations"],
            over_coherent(r, &warp_iterations),
            f(r, "spread_pixels_per_lane"),
            optional(r, "lines_per_request"),
            optional(r, "lines_per_step"),
            optional(r, "cells_per_step"),
            cell(sample)
        );
    }
    // Where a width was also measured natively, the counts agree exactly (integers: steps and
    // slots; the utilisation follows from them).
    let native_pairs: Vec<bool> = rows
        .iter()
        .filter(|r| is_modelled(r))
        .filter_map(|m| rows.iter().find(|n| !is_modelled(n) && n["volume"] == m["volume"] && n["distribution"] == m["distribution"] && n["subgroup_size"] == m["subgroup_size"] && n["ratio"] == m["ratio"]).map(|n| n["steps"] == m["steps"] && n["slots"] == m["slots"]))
        .collect();
    if !native_pairs.is_empty() {
        let _ = writeln!(out.report, "\nAt the widths measured natively above, the modelled steps and lane slots equal the native counter's in {} of {} rows.", native_pairs.iter().filter(|&&same| same).count(), native_pairs.len());
    }
    // The modelled 32 lanes beside the thesis' measured ratios.
    let _ = writeln!(
        out.report,
        "\n### Modelled 32 lanes beside the thesis (Table 5.5, GTX 680)\n\nThe thesis measured time; the model counts warp iterations, the SIMD cost alone. What the model does not see is the rest of a GPU's time: memory divergence (random rays start far apart, the spread), the texture cache, latency hiding across warps. Where the thesis' ratio exceeds the modelled one, that rest is the difference. The data sets and image are this run's (the thesis: full-size volumes, 1024x768 pixels).\n\n| data set | thesis random / coherent (ms) | modelled random / coherent | modelled tiles / coherent | utilisation random, coherent | spread random, coherent px | lines a request random, coherent | reading |\n|---|---|---|---|---|---|---|---|"
    );
    for (name, random_ms, close_ms) in THESIS_TABLE_5_5 {
        let of = |distribution: &str| rows.iter().find(|r| is_modelled(r) && r["subgroup_size"] == 32 && r["distribution"] == distribution && r["volume"].as_str().is_some_and(|v| v.split('@').next() == Some(name)));
        let (Some(random), Some(tiles), Some(coherent)) = (of("random"), of("tiles"), of("coherent")) else { continue };
        let thesis = random_ms / close_ms;
        let modelled = over_coherent(random, &warp_iterations);
        let lines = random["lines_per_request"].as_f64().zip(coherent["lines_per_request"].as_f64()).map_or(String::new(), |(r, c)| format!(" (random rays touch {:.1}x the lines a request of coherent ones)", r / c));
        let reading = if modelled >= thesis {
            "the model predicts more than the thesis measured: its time also holds what does not diverge (choosing, deep-buffer writes) and warps overlapping, which dilute the ratio".to_string()
        } else {
            format!("the thesis measured more than the SIMD cost: the rest is memory divergence{lines} and caching")
        };
        let _ = writeln!(
            out.report,
            "| {} | {:.2} ({random_ms} / {close_ms}) | {:.2} | {:.2} | {:.3}, {:.3} | {:.1}, {:.1} | {}, {} | {reading} |",
            coherent["volume"].as_str().unwrap_or(name),
            thesis,
            modelled,
            over_coherent(tiles, &warp_iterations),
            f(random, "simd_utilisation"),
            f(coherent, "simd_utilisation"),
            f(random, "spread_pixels_per_lane"),
            f(coherent, "spread_pixels_per_lane"),
            optional(random, "lines_per_request"),
            optional(coherent, "lines_per_request")
        );
    }
    for r in rows {
        let sample = sample_of(r);
        csv.row(&[
            r["volume"].as_str().unwrap_or("").to_string(),
            r["subgroup_size"].to_string(),
            is_modelled(r).to_string(),
            r["ratio"].to_string(),
            r["distribution"].as_str().unwrap_or("").to_string(),
            format!("{:.4}", sample.mean),
            format!("{:.4}", sample.min),
            format!("{:.5}", f(r, "simd_utilisation")),
            format!("{:.5}", f(r, "below_half")),
            r["steps"].to_string(),
            r["warp_iterations"].as_u64().map_or(String::new(), |w| w.to_string()),
            format!("{:.4}", f(r, "spread_pixels_per_lane")),
            r["lines_per_request"].as_f64().map_or(String::new(), |v| format!("{v:.4}")),
            r["lines_per_step"].as_f64().map_or(String::new(), |v| format!("{v:.4}")),
            r["cells_per_step"].as_f64().map_or(String::new(), |v| format!("{v:.4}")),
        ]);
    }
    let model = cost_model(rows, s.ctx.info().subgroup_size, &mut out.report);
    // The predicted 32-lane random / coherent beside the thesis' measured ratio.
    let predicted = |name: &str, distribution: &str| {
        model["predictions"].as_array().and_then(|p| p.iter().find(|r| r["subgroup_size"] == 32 && r["distribution"] == distribution && r["volume"].as_str().is_some_and(|v| v.split('@').next() == Some(name)))).and_then(|r| r["predicted_over_coherent"].as_f64())
    };
    let beside: Vec<String> = THESIS_TABLE_5_5
        .iter()
        .filter_map(|&(name, random_ms, close_ms)| predicted(name, "random").map(|p| format!("{name} {p:.2} (thesis {:.2}; tiles / coherent {})", random_ms / close_ms, predicted(name, "tiles").map_or("-".to_string(), |t| format!("{t:.2}")))))
        .collect();
    if !beside.is_empty() {
        let _ = writeln!(out.report, "
Predicted random / coherent sampling time at 32 lanes (modelled): {}.", beside.join(", "));
    }
    out.json("subgroups", serde_json::json!({"rows": rows, "skipped": skipped, "cost_model": model}));
    out.write_csv("subgroups.csv", csv)
}
