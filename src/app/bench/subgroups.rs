//! `subgroups`: the three sampling distributions with their exact SIMD utilisation, and how
//! far apart a subgroup's rays start (memory divergence, which utilisation does not count),
//! at every subgroup width the device delivers, for every data set (thesis Table 5.5 at
//! other widths). A process has one width on lavapipe (`LP_NATIVE_VECTOR_WIDTH`, read when the
//! Vulkan instance is made), so the experiment runs one child process per width and gathers
//! their rows; on a device with subgroup size control each child requires one size. A width
//! the device advertises but does not deliver (lavapipe at 1024 and 2048 launches 16 lanes)
//! is skipped with a line saying so.

use std::fmt::Write as _;
use std::process::Command;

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
    write_table(s, out, &rows, &skipped)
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
    let mut rows = Vec::new();
    for (spec, volume) in &s.volumes {
        let runs: Vec<_> = distributions
            .iter()
            .map(|&distribution| s.run(distribution.name().into(), volume, s.base.with(|c| { c.sampler.distribution = distribution; c.sampler.count_steps = true; c.sampler.subgroup_size = required.unwrap_or(0); }), Motion::Static))
            .collect();
        let measured = s.measure(&runs, out)?;
        for m in &measured {
            let c = m.coherence.unwrap_or_default();
            rows.push(serde_json::json!({
                "volume": spec,
                "distribution": m.label,
                "subgroup_size": layout.delivered(),
                "sample_ms": m.stage("sample"),
                "simd_utilisation": c.utilisation(),
                "below_half": c.below_half(),
                "steps": c.lane_steps,
                "spread_pixels_per_lane": c.spread_per_lane(),
            }));
        }
        out.trace(&format!("subgroups {} lanes", layout.delivered()), &measured);
    }
    out.json("subgroups", serde_json::json!({"layout": layout.describe(), "rows": rows}));
    Ok(())
}

/// The gathered rows as the report's table, CSV and JSON.
fn write_table(s: &Setup, out: &mut Report, rows: &[serde_json::Value], skipped: &[String]) -> Result<(), Error> {
    let _ = writeln!(
        out.report,
        "\n## Sampling distributions at every subgroup width (thesis Table 5.5)\n\nOne child process per width ({}); utilisation counted by the sampling kernel as in Table 5.5; spread: the mean L1 distance in pixels from a lane's pixel to its subgroup's centroid, how far apart the rays a subgroup marches together start (texel-cache divergence, which utilisation does not count).\n\n| data set | lanes | distribution | sample | sample / coherent | SIMD utilisation | subgroups below 50% | spread px |\n|---|---|---|---|---|---|---|---|",
        if s.ctx.info().driver_name == "llvmpipe" { "`LP_NATIVE_VECTOR_WIDTH`" } else { "a required subgroup size each" }
    );
    let mut csv = Csv::new(&["volume", "subgroup_size", "distribution", "sample_mean_ms", "sample_min_ms", "simd_utilisation", "below_half", "steps", "spread_pixels_per_lane"]);
    for r in rows {
        let sample: crate::measure::stats::Summary = serde_json::from_value(r["sample_ms"].clone()).unwrap_or_default();
        let coherent = rows
            .iter()
            .find(|o| o["volume"] == r["volume"] && o["subgroup_size"] == r["subgroup_size"] && o["distribution"] == "coherent")
            .and_then(|o| o["sample_ms"]["mean"].as_f64())
            .unwrap_or(f64::NAN);
        let f = |key: &str| r[key].as_f64().unwrap_or(f64::NAN);
        let _ = writeln!(
            out.report,
            "| {} | {} | {} | {} | {:.2} | {:.3} | {:.1}% | {:.2} |",
            r["volume"].as_str().unwrap_or(""),
            r["subgroup_size"],
            r["distribution"].as_str().unwrap_or(""),
            cell(sample),
            sample.mean / coherent,
            f("simd_utilisation"),
            100.0 * f("below_half"),
            f("spread_pixels_per_lane")
        );
        csv.row(&[
            r["volume"].as_str().unwrap_or("").to_string(),
            r["subgroup_size"].to_string(),
            r["distribution"].as_str().unwrap_or("").to_string(),
            format!("{:.4}", sample.mean),
            format!("{:.4}", sample.min),
            format!("{:.5}", f("simd_utilisation")),
            format!("{:.5}", f("below_half")),
            r["steps"].to_string(),
            format!("{:.4}", f("spread_pixels_per_lane")),
        ]);
    }
    for line in skipped {
        let _ = writeln!(out.report, "\nNot measured: {line}");
    }
    out.json("subgroups", serde_json::json!({"rows": rows, "skipped": skipped}));
    out.write_csv("subgroups.csv", csv)
}
