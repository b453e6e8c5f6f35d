//! `frameless bench --suite quick` under the validation layer, in two runs side by side (the
//! experiments and equal_time): every file of the report is written and holds what it should.
#![cfg(feature = "apps")]

mod common;

use std::process::{Command, Output};

/// Runs `frameless ARGS` under the validation layer, once: a run that dies fails its test.
/// (Until 2026-12-19 a death inside the Vulkan stack was run again; its cause, a race inside
/// Debian's validation layer over command buffers' debug labels, is now kept out by
/// `Recorder::submit`: docs/findings.md, "Deaths inside the Vulkan stack".)
fn bench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_frameless")).args(args).env("FRAMELESS_VALIDATION", "1").output().expect("run frameless bench")
}

/// A file a report wrote: `name`, or `name.gz` where it was long
/// (`frameless::app::bench::report::COMPRESS_ABOVE`), decompressed.
fn read_written(dir: &std::path::Path, name: &str) -> String {
    use std::io::Read as _;
    if let Ok(text) = std::fs::read_to_string(dir.join(name)) {
        return text;
    }
    let bytes = std::fs::read(dir.join(format!("{name}.gz"))).unwrap_or_else(|e| panic!("neither {name} nor {name}.gz: {e}"));
    let mut text = String::new();
    flate2::read::GzDecoder::new(&bytes[..]).read_to_string(&mut text).unwrap_or_else(|e| panic!("{name}.gz: {e}"));
    text
}

/// The device's driver name, from `frameless info --json`.
fn info_driver() -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_frameless")).args(["info", "--json"]).output().expect("run frameless info");
    let info: serde_json::Value = serde_json::from_slice(&output.stdout).expect("frameless info --json");
    info["driver_name"].as_str().unwrap_or("").to_string()
}

/// Runs the quick suite's experiments `only` (comma-separated) with `extra` arguments into a
/// folder of its own, under the validation layer: the folder, the report and results.json.
fn quick(name: &str, only: &str, extra: &[&str]) -> (std::path::PathBuf, String, serde_json::Value) {
    let out = std::env::temp_dir().join(format!("frameless-bench-{name}-{}", std::process::id()));
    let mut args = vec!["bench", "--suite", "quick", "--only", only, "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let output = bench(&args);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success() && !stderr.contains("validation:"), "{stderr}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let results = serde_json::from_str(&read_written(&out, "results.json")).unwrap();
    (out, report, results)
}

/// The quick suite in two runs side by side (equal_time, the longest, in
/// `the_quick_suite_s_equal_time_scores_every_method_at_the_display`; on two cores the two take
/// about the time of the longer): every experiment's report, plots, data and trace.
#[test]
fn the_quick_suite_writes_its_report_data_plots_and_trace() {
    use frameless::app::bench::Experiment;
    let only: Vec<&str> = Experiment::ALL.iter().filter(|e| **e != Experiment::EqualTime).map(|e| e.name()).collect();
    let (out, report, results) = quick("suite", &only.join(","), &[]);
    for heading in ["## Phase times", "## Samples against sampling time", "## Sampling distributions and SIMD utilisation", "## Workgroup and subgroup sizes", "## Sampling distributions at every subgroup width", "## Effects on and off", "## Filter times", "## Image quality over time", "## Tree adaptation after a shift", "## Framed against frameless at equal sample budgets", "## What accuracy costs in time", "## Motion: the thesis' loop against predictive tiling and reprojection", "## Classification: post against pre-integrated", "## The ceiling: the ray march as a plain Rust CPU kernel", "## Defaults: each way of reading the table and the volume", "## Equal error: the time to reach a peer's error", "## Sort-last over N devices, predicted from parts rendered here", "## Sort-first over N devices, predicted from shares run here"] {
        assert!(report.contains(heading), "report.md lacks '{heading}'");
    }
    for plot in ["phase_shares.svg", "utilisation.svg", "quality_rotating.svg", "quality_shifting.svg", "quality_jumping.svg", "pareto.svg", "motion_jet_64_rotating.svg", "motion_chameleon_64_jumping.svg"] {
        assert!(report.contains(plot), "report.md does not embed {plot}");
        let svg = std::fs::read_to_string(out.join(plot)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{plot} is not an SVG");
    }
    for csv in ["phases.csv", "ratios.csv", "distributions.csv", "effects.csv", "filters.csv", "quality.csv", "workgroups.csv", "subgroups.csv", "adaptation.csv", "equal_budget.csv", "pareto.csv", "motion.csv", "budget.csv", "classification.csv", "ceiling.csv", "defaults.csv", "equal_error.csv", "sort_last.csv", "sort_first.csv"] {
        let text = read_written(&out, csv);
        assert!(text.lines().count() > 2, "{csv} holds no rows");
        assert!(!text.contains("NaN") && !text.contains("inf"), "{csv} has a non-finite value");
    }

    // Every experiment writes its JSON.
    let written: Vec<&String> = results["experiments"].as_object().unwrap().keys().collect();
    for experiment in &only {
        assert!(written.iter().any(|w| w == experiment), "{experiment} wrote no JSON");
    }
    // Post against pre-integrated, fixed and adaptive steps: ten configurations a data set, each timed and scored; the
    // summary's comparison of pre-integrated at step 2 with post-classified at step 1 per data set
    // and transfer function.
    let classification = &results["experiments"]["classification"];
    let rows = classification["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3 * 2 * 10, "3 volumes x 2 transfer functions x 10 configurations");
    for r in rows {
        let ms = &r["ms"];
        assert!(ms["min"].as_f64().is_some_and(|m| m > 0.0) && ms["min"].as_f64() <= ms["mean"].as_f64() && r["psnr_db"].as_f64().is_some_and(f64::is_finite), "{r}");
        assert_eq!(r["table_ms"].is_null(), r["classification"] == "post", "a table built exactly where pre-integrated: {r}");
        assert!(r["adaptive"].as_f64().is_some_and(|a| (0.0..=1.0).contains(&a)) && r["front"].is_boolean(), "{r}");
    }
    // The fastest and the most accurate configuration of each data set and transfer function lie on the front.
    for set in rows.chunks(10) {
        let fastest = set.iter().min_by(|a, b| a["ms"]["mean"].as_f64().unwrap().total_cmp(&b["ms"]["mean"].as_f64().unwrap())).unwrap();
        assert_eq!(fastest["front"], true, "{fastest}");
        assert!(set.iter().filter(|r| r["front"] == true).count() >= 1);
    }
    // Each adaptive configuration against the same with fixed steps.
    let adaptive = classification["adaptive"].as_array().unwrap();
    assert_eq!(adaptive.len(), 3 * 2 * 4);
    for a in adaptive {
        assert!(["db_change", "time_ratio", "time_ratio_min"].iter().all(|k| a[*k].as_f64().is_some_and(f64::is_finite)) && a["adaptive"].as_f64() > Some(0.0), "{a}");
    }
    let summary = classification["summary"].as_array().unwrap();
    assert_eq!(summary.len(), 3 * 2);
    for v in summary {
        assert!(["pre2_vs_post1_db", "pre2_over_post1_time", "pre2_over_post1_time_min", "reference_spread_db"].iter().all(|k| v[*k].as_f64().is_some_and(f64::is_finite)) && v["met"].is_boolean(), "{v}");
    }
    // The ceiling: the CPU kernel takes the kernel's samples (within 0.5%: a lattice point at a
    // cell's face may fall either side), each timed.
    let ceiling = results["experiments"]["ceiling"].as_array().unwrap();
    assert_eq!(ceiling.len(), 3);
    for c in ceiling {
        let (gpu, cpu) = (c["gpu_steps"].as_u64().unwrap(), c["cpu_steps"].as_u64().unwrap());
        assert!(gpu > 0 && gpu.abs_diff(cpu) * 200 <= gpu, "{c}");
        assert!(["gpu_ns_per_step", "cpu_ns_per_step", "gpu_over_cpu", "gpu_over_cpu_min"].iter().all(|k| c[*k].as_f64().is_some_and(|v| v.is_finite() && v > 0.0)), "{c}");
    }
    // Defaults: every table and every memory the volume allows (floats in neither neighbours nor
    // bricks), each timed; per data set a verdict on the table and the memory, and bricks against
    // the defaults where the volume may be bricked.
    let defaults = &results["experiments"]["defaults"];
    let rows = defaults["rows"].as_array().unwrap();
    assert!(rows.len() >= 3 * 5, "{}", rows.len());
    assert!(rows.iter().all(|r| r["ms"]["min"].as_f64().is_some_and(|m| m > 0.0) && r["resolved"].as_str().is_some_and(|s| s.contains(", "))), "{rows:?}");
    let verdicts = defaults["verdicts"].as_array().unwrap();
    for setting in ["lut", "volume_memory"] {
        assert_eq!(verdicts.iter().filter(|v| v["setting"] == setting).count(), 3, "{setting}");
    }
    assert!(verdicts.iter().filter(|v| v["setting"] == "lut").all(|v| v["auto"] == "f32" || v["auto"] == "half"), "{verdicts:?}");
    // Equal error, our default the peer: per data set the grid (each configuration timed and
    // scored, a front), and a configuration at least as accurate as the default, no slower
    // than it by more than the noise of two identical configurations.
    let equal = &results["experiments"]["equal_error"];
    let grid = equal["grid"].as_array().unwrap();
    assert_eq!(grid.len(), 3 * 32);
    assert!(grid.iter().all(|g| g["ms"]["min"].as_f64().is_some_and(|m| m > 0.0) && g["psnr_db"].as_f64().is_some_and(f64::is_finite)), "{grid:?}");
    for volume in ["bucky", "jet@64", "chameleon@64"] {
        assert!(grid.iter().any(|g| g["case"] == volume && g["front"] == true), "{volume}: no front");
    }
    let rows = equal["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    for r in rows {
        let (ours, peer) = (r["ours_psnr_db"].as_f64().unwrap(), r["peer_psnr_db"].as_f64().unwrap());
        assert!(ours >= peer && r["step"].as_f64().is_some_and(|s| s > 0.0) && r["speedup"].as_f64().is_some_and(|v| v.is_finite() && v > 0.5), "{r}");
        assert_eq!(r["candidates"].as_array().unwrap().len(), 4, "every way of stepping reaches the default's error: {r}");
    }
    let phases = results["experiments"]["phases"].as_array().unwrap();
    assert_eq!(phases.len(), 9, "3 volumes x 3 motions");
    for p in phases {
        let sample = &p["stage_ms"]["sample"];
        assert_eq!(sample["runs"], 15);
        assert!(sample["min"].as_f64().unwrap() > 0.0 && sample["min"].as_f64() <= sample["mean"].as_f64());
    }
    let distributions = results["experiments"]["distributions"].as_array().unwrap();
    let utilisation = |i: usize| distributions[i]["simd_utilisation"].as_f64().unwrap();
    for i in 0..3 {
        assert!(utilisation(i) > 0.0 && utilisation(i) <= 1.0);
    }
    // Coherent sampling (one tile per subgroup) keeps lanes together better than random.
    assert!(utilisation(0) > utilisation(2), "coherent {} vs random {}", utilisation(0), utilisation(2));
    // In the strata order a run's lanes sit on neighbouring strata of their tile: closer
    // together than a permutation of the tile puts them.
    assert_eq!(distributions[3]["configuration"], "coherent, strata order");
    let spread = |i: usize| distributions[i]["spread_pixels_per_lane"].as_f64().unwrap();
    assert!(utilisation(3) > 0.0 && utilisation(3) <= 1.0 && spread(3) < spread(0), "strata: spread {} against permuted {}", spread(3), spread(0));
    // The subgroup sweep: on lavapipe 4, 8 and 16 lanes, 32 and 64 skipped as not delivered;
    // every data set and distribution at each, with utilisation in (0, 1].
    let sweep = &results["experiments"]["subgroups"];
    let (modelled, rows): (Vec<&serde_json::Value>, Vec<&serde_json::Value>) = sweep["rows"].as_array().unwrap().iter().partition(|r| r["modelled"] == true);
    let mut lanes: Vec<u64> = rows.iter().map(|r| r["subgroup_size"].as_u64().unwrap()).collect();
    lanes.dedup();
    if info_driver() == "llvmpipe" {
        assert_eq!(lanes, [4, 8, 16], "the widths lavapipe delivers");
        assert_eq!(sweep["skipped"].as_array().unwrap().len(), 2, "32 and 64 advertised, not delivered: {sweep}");
    }
    assert_eq!(rows.len(), lanes.len() * 3 * 3 * 2, "3 data sets x 3 distributions x 2 ratios a width");
    for r in &rows {
        let u = r["simd_utilisation"].as_f64().unwrap();
        assert!(u > 0.0 && u <= 1.0 && r["spread_pixels_per_lane"].as_f64().unwrap() >= 0.0, "{r}");
        // Each run also models its warps at the delivered width (the same counts) and their lines.
        assert!(r["warp_iterations"].as_u64().is_some() && r["lines_per_iteration"].as_f64().is_some_and(|l| l > 0.0), "{r}");
    }
    // The cost model: fitted to every native run, tested on the runs and widths left out,
    // its prediction at every modelled width marked modelled, finite.
    let model = &sweep["cost_model"];
    assert!(model["fitted"] == true && model["points"].as_u64() == Some(rows.len() as u64), "{model}");
    for held in ["leave_one_out", "leave_one_width_out"] {
        assert!(model[held]["r2"].as_f64().is_some_and(f64::is_finite) && model[held]["max_relative_error"].as_f64().is_some_and(|e| e.is_finite() && e >= 0.0), "{held}: {model}");
    }
    let predictions = model["predictions"].as_array().unwrap();
    assert_eq!(predictions.len(), 5 * 3 * 3, "a prediction for every modelled row");
    assert!(predictions.iter().all(|p| p["modelled"] == true && p["predicted_sample_ms"].as_f64().is_some_and(f64::is_finite)), "{model}");
    // Modelled warps at 4 to 64 lanes, every data set and distribution; where a width was
    // measured natively, its steps and lane slots exactly.
    assert_eq!(modelled.len(), 5 * 3 * 3, "5 widths x 3 data sets x 3 distributions");
    for m in &modelled {
        let (u, lanes) = (m["simd_utilisation"].as_f64().unwrap(), m["subgroup_size"].as_u64().unwrap());
        assert!(u > 0.0 && u <= 1.0 && m["warp_iterations"].as_u64().unwrap() * lanes == m["slots"].as_u64().unwrap(), "{m}");
        if let Some(native) = rows.iter().find(|n| n["volume"] == m["volume"] && n["distribution"] == m["distribution"] && n["subgroup_size"] == m["subgroup_size"] && n["ratio"] == m["ratio"]) {
            assert_eq!((&native["steps"], &native["slots"]), (&m["steps"], &m["slots"]), "modelled against native: {m}");
        }
    }
    // The workgroup sizes at modelled 32 and 64 lanes: a workgroup of 48 ends in a partial
    // 32-lane warp that costs a whole one.
    let workgroups = results["experiments"]["workgroups"].as_array().unwrap();
    let modelled_sizes: Vec<&serde_json::Value> = workgroups.iter().filter(|w| w["modelled_warps"]["modelled"] == true).collect();
    assert_eq!(modelled_sizes.len(), 2 * (5 + 3), "coherent and tiles x (5 workgroups at 32 lanes, 3 at 64)");
    let at = |label: &str| modelled_sizes.iter().find(|w| w["configuration"] == label).map(|w| w["modelled_warps"]["simd_utilisation"].as_f64().unwrap()).unwrap();
    assert!(at("coherent 48/32 modelled") < at("coherent 64/32 modelled"), "partial warps of 48 at 32 lanes");
    assert!(report.contains("| bucky | 1.62 (7.73 / 4.78) |") && report.contains("Modelled 32 lanes beside the thesis"), "the thesis comparison");
    assert!(report.contains("### A cost model of the sampling kernel") && report.contains("Predicted random / coherent sampling time at 32 lanes (modelled): bucky"), "the cost model's section");
    // Motion: every variant of every motion at both ratios on every data set's close-up, scored.
    let motion = results["experiments"]["motion"].as_array().unwrap();
    assert_eq!(motion.len(), 3 * 3 * 2 * 7, "3 volumes x 3 motions x 2 ratios x 7 variants");
    for r in motion {
        assert!(["thesis", "predictive", "reprojection", "both", "reprojection_every_2", "reprojection_every_3", "reprojection_holes_first"].contains(&r["variant"].as_str().unwrap()), "{r}");
        assert!(r["psnr_db"].as_f64().unwrap().is_finite() && r["ms_per_iteration"].as_f64().unwrap() > 0.0, "{r}");
        // Adaptation and recovery are counted after the jump only.
        if !r["motion"].as_str().unwrap().starts_with("jumping") {
            assert!(r["adapt_iterations"].is_null() && r["recovery_iterations"].is_null(), "{r}");
        }
    }
    // Budget: every data set static and rotating at both budgets, timed; a budget four times
    // larger buys more samples (what the controller is for; how close it holds is the record's).
    let budget = results["experiments"]["budget"].as_array().unwrap();
    assert_eq!(budget.len(), 3 * 2 * 2, "3 volumes x 2 motions x 2 budgets");
    for r in budget {
        assert!(r["budget_ms"].as_f64().unwrap() > 0.0 && r["ms_per_iteration"].as_f64().unwrap() > 0.0, "{r}");
        assert!(r["mean_over_budget"].as_f64().unwrap().is_finite() && (0.0..=1.0).contains(&r["share_within_tolerance"].as_f64().unwrap()), "{r}");
        assert!(r["samples_mean"].as_f64().unwrap() >= 1.0, "{r}");
    }
    for pair in budget.chunks(2) {
        assert!(pair[1]["budget_ms"].as_f64().unwrap() > pair[0]["budget_ms"].as_f64().unwrap(), "{pair:?}");
        assert!(pair[1]["samples_mean"].as_f64().unwrap() > pair[0]["samples_mean"].as_f64().unwrap(), "the larger budget takes more samples: {pair:?}");
    }
    let quality = results["experiments"]["quality"].as_object().unwrap();
    assert_eq!(quality.len(), 60, "3 motions x 10 configurations x 2 sample ratios");
    for (name, q) in quality {
        for v in q["psnr_db"].as_array().unwrap().iter().chain(q["ssim"].as_array().unwrap()).chain(q["flip"].as_array().unwrap()) {
            assert!(v.as_f64().is_some_and(f64::is_finite), "{name}: {v}");
        }
    }

    // The fringe (the band the silhouette swept over) is measured in both quality tables.
    assert!(report.contains("| fringe PSNR dB |") && report.contains("At the fringe (PSNR pooled"), "no fringe error in the report");
    for (name, q) in quality {
        assert!(q["fringe_psnr_db"].as_f64().is_some_and(f64::is_finite), "{name}: fringe PSNR {}", q["fringe_psnr_db"]);
    }

    // The Pareto table marks a front and its knee.
    assert!(report.contains("yes (knee)"), "no knee marked on the Pareto front");

    let trace: serde_json::Value = serde_json::from_str(&read_written(&out, "trace.json")).unwrap();
    let events = trace["traceEvents"].as_array().unwrap();
    let kernels: Vec<&serde_json::Value> = events.iter().filter(|e| e["ph"] == "X").collect();
    assert!(kernels.len() > 100);
    assert!(kernels.iter().all(|e| e["dur"].as_f64().is_some_and(|d| d >= 0.0) && e["name"].is_string()));
    assert!(kernels.iter().any(|e| e["name"] == "sort") && kernels.iter().any(|e| e["name"] == "sample"));
}

/// equal_time of the quick suite from the close-ups only (each view costs the same world time of
/// 28 methods under the validation layer, about 19 minutes here a view of two data sets; the
/// default view's camera is `View::camera`'s unit test, its rows the same code's): every method
/// of every camera path scored at every display instant, finite, and the summary's keys.
#[test]
fn the_quick_suite_s_equal_time_scores_every_method_at_the_display() {
    let (out, report, results) = quick("equal-time", "equal_time", &["--views", "close-up"]);
    assert!(report.contains("## Frameless against framed at equal GPU time"), "report.md lacks equal_time's section");
    for csv in ["equal_time.csv", "equal_time_times.csv"] {
        let text = read_written(&out, csv);
        assert!(text.lines().count() > 2, "{csv} holds no rows");
        assert!(!text.contains("NaN") && !text.contains("inf"), "{csv} has a non-finite value");
    }
    // Equal time: every method of every motion scored at every display instant, finite.
    let equal = &results["experiments"]["equal_time"];
    let rows = equal["rows"].as_array().unwrap();
    // Scenes: jet and chameleon close up (`--views close-up`).
    let scenes = 2;
    assert_eq!(rows.len(), scenes * 5 * 28, "jet and chameleon close up x 5 camera paths (2 of them stopping) x 28 methods (the auto strategy among them)");
    assert!(rows.iter().all(|r| r["view"] == "close-up"), "every row names its view, the one asked for");
    // The auto strategy: a row a scene naming what it chose by and how often it chose what;
    // once the camera stops it makes the whole frame (the built-in table's still method).
    let auto: Vec<&serde_json::Value> = rows.iter().filter(|r| r["method"] == "auto").collect();
    assert_eq!(auto.len(), scenes * 5);
    for r in &auto {
        assert!(r["calibration"].as_str().is_some_and(|c| c.starts_with("built in")) && r["choices"].as_object().is_some_and(|c| !c.is_empty()), "{r}");
        if r["stop_s"].is_number() {
            assert!(r["after_stop"]["exact_ms"].as_f64().is_some_and(|ms| ms >= 0.0), "auto after the stop: {r}");
        }
    }
    // This run's calibration table, for the device it ran on: one the renderer reads back.
    let table = frameless::strategy::Calibration::parse(&std::fs::read_to_string(out.join("calibration.json")).unwrap()).unwrap();
    assert!(!table.moving.is_empty() && table.moving.iter().all(|e| e.screen_motion > 0.0 && e.frames_per_display > 0.0), "{table:?}");
    let frameless_rows = |r: &&serde_json::Value| r["method"] == "frameless";
    assert_eq!(rows.iter().filter(frameless_rows).filter(|r| r["image_sample_distance"].as_f64().is_some_and(|d| d > 1.0)).count(), scenes * 5 * 2, "2 frameless methods making the image smaller");
    // The framed baselines: the whole frame, 4 smaller images upscaled, VTK's policy at 2 times.
    let framed: Vec<&serde_json::Value> = rows.iter().filter(|r| r["method"] == "framed").collect();
    assert_eq!(framed.len(), scenes * 5 * 7, "7 framed methods");
    assert_eq!(framed.iter().filter(|r| r["policy"] == "vtk").count(), scenes * 5 * 2, "VTK's policy at 1/4 and 1/8 of a frame");
    assert!(framed.iter().all(|r| r["image_sample_distance"].as_f64().is_some_and(|d| (1.0..=10.0).contains(&d))), "every framed row names its image sample distance");
    assert_eq!(rows.iter().filter(|r| r["reproject"] == true).count(), scenes * 5 * 5, "5 reprojected methods");
    assert_eq!(rows.iter().filter(|r| r["allocation"] == "score").count(), scenes * 5 * 4, "4 methods allocating by score");
    // Every frameless method ran at a time budget: a fraction of a framed frame's time (its
    // samples an image the mean over the images it made while the camera moved).
    assert!(rows.iter().filter(|r| r["method"] == "frameless").all(|r| r["budget_ms"].as_f64().is_some_and(|b| b > 0.0) && r["samples_per_image"].as_f64().is_some_and(|n| n >= 1.0)), "every frameless method's mean samples an image, at least 1");
    for r in rows {
        assert!(r["images_per_second"].as_f64().unwrap() > 0.0 && r["psnr_db"].as_f64().unwrap().is_finite(), "{r}");
        // 60 Hz over the scored window: from 0.25 s to 1 s (46 instants, both ends included)
        // unless a framed frame takes so long that it holds fewer than 5 of them.
        let (from, to) = (r["scored_from_s"].as_f64().unwrap(), r["duration_s"].as_f64().unwrap());
        assert!(from >= 0.25 && to >= 1.0 && to >= 4.0 * from, "{from} .. {to}");
        let instants = (1..=(to * 60.0).round() as u32).filter(|&j| j as f64 / 60.0 >= from).count();
        assert_eq!(r["psnr_series_db"].as_array().unwrap().len(), instants, "60 Hz from {from} s to {to} s, both included");
        // A path that stops: the PSNR 100, 250 and 500 ms after the stop, and each framed
        // method's still render (the whole frame, made once the camera has stopped) shows the
        // exact image before the end.
        match r["stop_s"].as_f64() {
            Some(stop) => {
                let after = &r["after_stop"];
                assert!(stop < to - 0.5 && after["psnr_db"].as_array().unwrap().iter().all(|p| p["psnr_db"].as_f64().is_some_and(f64::is_finite)), "{after}");
                if r["method"] == "framed" {
                    assert!(after["exact_ms"].as_f64().is_some_and(|ms| ms >= 0.0), "the still render: {after}");
                }
            }
            None => assert!(r["after_stop"].is_null(), "{r}"),
        }
    }
    assert_eq!(equal["headline"].as_array().unwrap().len(), scenes * 5);
    let summary = results["experiments"]["equal_time_summary"].as_array().unwrap();
    assert_eq!(summary.len(), scenes * 5);
    assert_eq!(summary.iter().filter(|scene| scene["after_stop"].is_object()).count(), scenes * 2, "two stopping paths a scene");
    for scene in summary {
        assert!(scene["view"] == "close-up" && scene["coverage"].as_f64().is_some_and(|c| (0.8..=1.0).contains(&c)), "the close-up shows the box in at least 80% of the pixels: {scene}");
        for key in ["time_ratio_vs_full_framed", "time_ratio_vs_best_framed"] {
            assert!(scene[key].is_null() || scene[key].as_f64().unwrap() > 0.0, "{key}: {scene}");
        }
        assert!(scene["best_framed"].as_str().is_some_and(|b| b.starts_with("framed")), "{scene}");
        assert!(scene.get("gain_db_vs_best_framed").is_some() && (scene["gain_db_vs_best_framed"].is_null() || scene["gain_db_vs_best_framed"].as_f64().unwrap().is_finite()), "{scene}");
        assert!(report.contains(scene["sentence"].as_str().unwrap()), "the report states each scene's answer");
        assert!(scene["auto"]["psnr_db"].as_f64().is_some_and(f64::is_finite) && scene["auto"]["vs_best_single_db"].as_f64().is_some_and(f64::is_finite), "the auto strategy beside the best single method: {scene}");
    }
}

#[test]
fn a_real_volume_goes_through_the_same_experiments() {
    let mri = common::data_file("KmeansTest_T1UCharRaw.nii.gz");
    let out = std::env::temp_dir().join(format!("frameless-bench-mri-{}", std::process::id()));
    // Every experiment but equal_time, whose camera paths run in world time (7 s of GPU time a
    // method, whatever the image's size: minutes here); the quick suite runs it, and
    // docs/equal-time records a real scan (tests/data/ch2.nii.gz) through it.
    let only = "phases,ratios,distributions,workgroups,subgroups,effects,filters,quality,adaptation,equal_budget,pareto,budget,motion,scaling";
    let output = bench(&["bench", "--volumes", mri.to_str().unwrap(), "--size", "64x48", "--iterations", "2", "--only", only, "--out", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success() && !stderr.contains("validation:"), "{} ({})", stderr.lines().filter(|l| !l.starts_with("frameless bench: ")).collect::<Vec<_>>().join("\n"), output.status);
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("KmeansTest_T1UCharRaw"), "the report does not name the MRI");
}

#[test]
fn bad_bench_arguments_are_refused() {
    for (args, problem) in [(vec!["--suite", "huge"], "suite"), (vec!["--size", "0x10"], "--size"), (vec!["--volumes", "teapot"], "unknown volume"), (vec!["--iterations", "0"], "iterations")] {
        let mut full = vec!["bench", "--out", "/tmp/frameless-bench-never"];
        full.extend(&args);
        let output = Command::new(env!("CARGO_BIN_EXE_frameless")).args(&full).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && stderr.contains(problem) && !stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

/// A peer file as `scripts/peer-vtk --equal-error` writes it: bucky from an explicit camera,
/// a peer that the reference's step reaches and one that no step does.
#[test]
fn equal_error_matches_a_peer_file_s_errors() {
    let dir = std::env::temp_dir().join(format!("frameless-bench-peer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("bucky.toml"), "[volume]\nspec = \"bucky\"\n\n[image]\nwidth = 64\nheight = 48\n\n[camera]\neye = [1.2, 0.6, 1.5]\ntarget = [0.0, 0.0, 0.0]\nfov = 30.0\n\n[raycast]\nert = 0.99\n").unwrap();
    let peers = r#"{"cases": [{"label": "bucky, 64x48", "scene": "bucky.toml", "peers": [
        {"peer": "a peer", "ms": 10.0, "psnr_db": 30.0, "ratio_at_default": 2.0, "goal": 3.0},
        {"peer": "a perfect peer", "ms": 10.0, "psnr_db": 100.5, "goal": 3.0}]}]}"#;
    std::fs::write(dir.join("peers.json"), peers).unwrap();
    let out = dir.join("out");
    let output = bench(&["bench", "--only", "equal_error", "--peer", dir.join("peers.json").to_str().unwrap(), "--iterations", "2", "--out", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success() && !stderr.contains("validation:"), "{stderr}");
    let results: serde_json::Value = serde_json::from_str(&read_written(&out, "results.json")).unwrap();
    let rows = results["experiments"]["equal_error"]["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2, "{rows:?}");
    let (reached, perfect) = (&rows[0], &rows[1]);
    // The step found reaches the peer's error, and its speed-up is the peer's ratio at the
    // default times our default's time over the chosen one's.
    let psnr = reached["ours_psnr_db"].as_f64().unwrap();
    assert!(psnr >= 30.0 && reached["step"].as_f64().unwrap() > 1.0, "a step longer than 1 reaches 30 dB on bucky: {reached}");
    let (default, chosen) = (reached["default_ms"]["mean"].as_f64().unwrap(), reached["ours_ms"].as_f64().unwrap());
    assert!((reached["speedup"].as_f64().unwrap() - 2.0 * default / chosen).abs() < 1e-9, "{reached}");
    assert!(reached["met"].is_boolean());
    // No configuration reaches 100.5 dB (identical images count as 100).
    assert!(perfect["ours_ms"].is_null() && perfect["met"] == false, "{perfect}");
    // A peer file the run has no use for, one that is not there, a scene with a bad key and a
    // peer's time that is not positive are refused, naming the problem.
    std::fs::write(dir.join("bad.toml"), "[raycast]\nstep = -1\n").unwrap();
    std::fs::write(dir.join("bad.json"), r#"{"cases": [{"label": "bad", "scene": "bad.toml", "peers": []}]}"#).unwrap();
    std::fs::write(dir.join("negative.json"), r#"{"cases": [{"label": "bucky", "scene": "bucky.toml", "peers": [{"peer": "p", "ms": -1.0, "psnr_db": 30.0}]}]}"#).unwrap();
    for (args, problem) in [(vec!["--only", "ratios", "--peer", "peers.json"], "equal_error"), (vec!["--only", "equal_error", "--peer", "missing.json"], "missing.json"), (vec!["--only", "equal_error", "--peer", "bad.json"], "raycast.step"), (vec!["--only", "equal_error", "--peer", "negative.json"], "must be positive")] {
        let mut full = vec!["bench", "--out", "/tmp/frameless-bench-never", "--volumes", "bucky"];
        full.extend(&args);
        let output = Command::new(env!("CARGO_BIN_EXE_frameless")).args(&full).current_dir(&dir).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && stderr.contains(problem) && !stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

/// sort_first over a given link on a host of two cores: every rank's share run here, and the
/// prediction what its rule says of them (rank 0's message, the shares at once or time-shared
/// on the cores, the transfers over the link, rank 0's image).
#[test]
fn sort_first_predicts_from_the_shares_run_here() {
    let out = std::env::temp_dir().join(format!("frameless-bench-sort-first-{}", std::process::id()));
    let output = bench(&["bench", "--only", "sort_first", "--volumes", "bucky", "--size", "64x48", "--iterations", "6", "--link", "2,4", "--host-cores", "2", "--out", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success() && !stderr.contains("validation:"), "{stderr}");
    let results: serde_json::Value = serde_json::from_str(&read_written(&out, "results.json")).unwrap();
    let sort_first = &results["experiments"]["sort_first"];
    assert!(sort_first["link_measured"] == true && sort_first["host_cores"] == 2, "{sort_first}");
    let rows = sort_first["rows"].as_array().unwrap();
    assert_eq!(rows.iter().map(|r| r["devices"].as_u64().unwrap()).collect::<Vec<_>>(), [1, 2, 4]);
    let leaves = frameless::frameless::FramelessSettings::default().sampler.leaves as f64;
    for row in rows {
        let n = row["devices"].as_f64().unwrap();
        let value = |key: &str| row[key].as_f64().unwrap();
        let shares: Vec<f64> = row["share_ms"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(shares.len() as f64, n);
        assert!(shares.iter().all(|&ms| ms > 0.0) && value("display_ms") > 0.0 && value("message_ms") > 0.0, "{row}");
        let owned: f64 = row["leaves"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).sum();
        assert!((owned - leaves).abs() < 1e-6, "the ranks share every leaf: {row}");
        let work = shares.iter().cloned().fold(0.0, f64::max).max(shares.iter().sum::<f64>() / n.min(2.0));
        let predicted = value("predicted_ms");
        assert!((predicted - value("message_ms") - work - value("transfers_ms") - value("display_ms")).abs() < 1e-6 * predicted, "{row}");
        // Over a link of 2 µs: the broadcast and two reductions cross log2 n links, n - 1 ranks send samples.
        assert!(n == 1.0 && value("transfers_ms") == 0.0 || value("transfers_ms") >= (3.0 * n.log2() + n - 1.0) * 2e-3, "{row}");
    }
}

/// sort_last over a given link on a host of two cores: each split's parts rendered here, and
/// the prediction what its rule says of them (the parts at once, or time-shared on the cores,
/// then binary swap and the gather over the link).
#[test]
fn sort_last_predicts_from_the_parts_rendered_here() {
    let out = std::env::temp_dir().join(format!("frameless-bench-sort-last-{}", std::process::id()));
    let output = bench(&["bench", "--only", "sort_last", "--volumes", "bucky", "--size", "64x48", "--link", "2,4", "--host-cores", "2", "--out", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success() && !stderr.contains("validation:"), "{stderr}");
    let results: serde_json::Value = serde_json::from_str(&read_written(&out, "results.json")).unwrap();
    let sort_last = &results["experiments"]["sort_last"];
    assert!(sort_last["link_measured"] == true && sort_last["link"]["latency_us"] == 2.0 && sort_last["host_cores"] == 2, "{sort_last}");
    let rows = sort_last["rows"].as_array().unwrap();
    assert_eq!(rows.iter().map(|r| r["devices"].as_u64().unwrap()).collect::<Vec<_>>(), [1, 2, 4]);
    for row in rows {
        let n = row["devices"].as_f64().unwrap();
        let parts: Vec<f64> = row["part_ms"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(parts.len() as f64, n);
        assert!(parts.iter().all(|&ms| ms > 0.0), "{row}");
        let (slowest, sum) = (parts.iter().cloned().fold(0.0, f64::max), parts.iter().sum::<f64>());
        let work = slowest.max(sum / n.min(2.0));
        let predicted = row["predicted_ms"].as_f64().unwrap();
        let exchange = row["compositing_ms"].as_f64().unwrap() + row["gather_ms"].as_f64().unwrap();
        assert!((predicted - work - exchange).abs() < 1e-6 * predicted, "{row}");
        assert!(row["part_gpu_ms"].as_array().unwrap().iter().zip(&parts).all(|(gpu, &host)| gpu.as_f64().unwrap() > 0.0 && gpu.as_f64().unwrap() <= host), "a part's host time holds its GPU time: {row}");
        // Over a link of 2 µs, each message costs at least that.
        assert!(n == 1.0 && exchange == 0.0 || exchange >= (n.log2() + n - 1.0) * 2e-3, "{row}");
        // The parts hold the volume, each at most its box and a halo.
        let voxels: u64 = row["part_voxels"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).sum();
        assert!(voxels >= 32 * 32 * 32, "{row}");
    }
    for (args, problem) in [(vec!["--only", "ratios", "--link", "1,2"], "sort_last"), (vec!["--only", "sort_last", "--link", "1"], "--link"), (vec!["--only", "sort_last", "--link", "1,0"], "--link")] {
        let mut full = vec!["bench", "--out", "/tmp/frameless-bench-never", "--volumes", "bucky"];
        full.extend(&args);
        let output = Command::new(env!("CARGO_BIN_EXE_frameless")).args(&full).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && stderr.contains(problem) && !stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

#[test]
fn only_runs_the_named_experiments() {
    let out = std::env::temp_dir().join(format!("frameless-bench-only-{}", std::process::id()));
    let output = bench(&["bench", "--only", "ratios,adaptation", "--volumes", "bucky", "--size", "64x48", "--iterations", "2", "--out", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success() && !stderr.contains("validation:"), "{stderr}");
    // stderr is not a terminal: the progress is a line a percent, ending at 100%.
    assert!(stderr.lines().any(|l| l.starts_with("frameless bench: 100% (")), "{stderr}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("Experiments: ratios, adaptation."), "the report does not say which experiments ran");
    assert!(report.contains("## Samples against sampling time") && report.contains("## Tree adaptation after a shift"));
    for absent in ["## Phase times", "## Sampling distributions", "## Effects on and off", "## What accuracy costs in time"] {
        assert!(!report.contains(absent), "'{absent}' ran though not asked for");
    }
    assert!(out.join("ratios.csv").exists() && out.join("adaptation.csv").exists());
    assert!(!out.join("phases.csv").exists() && !out.join("pareto.csv").exists());
    let results: serde_json::Value = serde_json::from_str(&read_written(&out, "results.json")).unwrap();
    let experiments: Vec<&String> = results["experiments"].as_object().unwrap().keys().collect();
    assert_eq!(experiments, ["adaptation", "ratios"]);
}

#[test]
fn a_bench_cut_short_keeps_its_finished_experiments_and_resumes() {
    let out = std::env::temp_dir().join(format!("frameless-bench-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let args = ["bench", "--only", "ratios,adaptation", "--volumes", "bucky", "--size", "64x48", "--iterations", "2", "--out", out.to_str().unwrap()];
    let mut child = Command::new(env!("CARGO_BIN_EXE_frameless")).args(args).env("FRAMELESS_VALIDATION", "1").stderr(std::process::Stdio::null()).spawn().unwrap();
    // Killed (as by Ctrl-C or a kill) once the first experiment is done.
    let checkpoint = out.join(".checkpoints/ratios.json");
    let start = std::time::Instant::now();
    while !checkpoint.exists() {
        assert!(child.try_wait().unwrap().is_none(), "the bench ended before it could be cut short");
        assert!(start.elapsed().as_secs() < 600, "no checkpoint of the first experiment after 10 minutes");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(out.join("ratios.csv").is_file(), "the finished experiment's files are kept");
    assert!(!out.join("report.md").exists() && !out.join("results.json").exists(), "a run cut short writes no report");
    // Taken up: the finished experiment is not run again, and the report is whole.
    let mut resumed = args.to_vec();
    resumed.push("--resume");
    let output = bench(&resumed);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success() && !stderr.contains("validation:"), "{stderr}");
    assert!(stderr.contains("ratios taken up from its checkpoint") && !stderr.contains("adaptation taken up"), "{stderr}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("## Samples against sampling time") && report.contains("## Tree adaptation after a shift"), "{report}");
    let results: serde_json::Value = serde_json::from_str(&read_written(&out, "results.json")).unwrap();
    let experiments: Vec<&String> = results["experiments"].as_object().unwrap().keys().collect();
    assert_eq!(experiments, ["adaptation", "ratios"]);
    assert!(!out.join(".checkpoints").exists(), "a whole run leaves no checkpoints");
    let _ = std::fs::remove_dir_all(&out);
}
