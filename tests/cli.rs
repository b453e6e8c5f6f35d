//! The command line: a render that works, and bad input that exits non-zero with a
//! one-line message naming the problem, never a panic.
#![cfg(feature = "apps")]

mod common;

use std::path::PathBuf;
use std::process::Command;

fn frameless(args: &[&str]) -> (bool, String, String) {
    frameless_with(args, &[])
}

/// `frameless` with more environment variables set.
fn frameless_with(args: &[&str], env: &[(&str, &str)]) -> (bool, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_frameless"))
        .args(args)
        .env("FRAMELESS_VALIDATION", "1")
        .envs(env.iter().copied())
        .output()
        .expect("run frameless");
    (
        output.status.success(),
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// The command fails with one line on stderr that names `problem` (case-insensitive), and
/// does not panic.
fn assert_fails_naming(args: &[&str], problem: &str) {
    let (ok, _, stderr) = frameless(args);
    assert!(!ok, "{args:?} succeeded");
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.starts_with("WARNING: lavapipe")).collect();
    assert_eq!(lines.len(), 1, "{args:?}: expected one line, got {stderr}");
    assert!(lines[0].to_lowercase().contains(&problem.to_lowercase()), "{args:?}: '{}' does not name '{problem}'", lines[0]);
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("frameless-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn render_writes_a_png_and_reports_json() {
    let out = scratch("bucky.png");
    let (ok, stdout, stderr) = frameless(&["render", "--volume", "bucky", "--width", "64", "--height", "48", "--shading", "--out", out.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    assert!(!stderr.contains("validation:"), "validation messages: {stderr}");
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
    assert_eq!(report["width"], 64);
    assert_eq!(report["height"], 48);
    assert_eq!(report["nan_pixels"], 0);
    assert_eq!(report["validation_messages"], 0);
    assert!(report["stage_ms"]["raycast"].as_f64().unwrap() > 0.0);
    assert!(report["device"].as_str().is_some_and(|d| !d.is_empty()));
    let decoder = png::Decoder::new(std::fs::File::open(&out).unwrap());
    let reader = decoder.read_info().unwrap();
    assert_eq!((reader.info().width, reader.info().height), (64, 48));
}

/// `render --classification preintegrated --tf shell`: the pre-integrated table's build timed
/// (`preintegrate_ms`), none where samples are post-classified.
#[test]
fn render_preintegrated_reports_the_table_s_build() {
    let out = scratch("bucky-preintegrated.png");
    for (classification, built) in [("preintegrated", true), ("post", false)] {
        let (ok, stdout, stderr) = frameless(&["render", "--volume", "bucky", "--tf", "shell", "--width", "48", "--height", "40", "--classification", classification, "--out", out.to_str().unwrap(), "--json"]);
        assert!(ok && !stderr.contains("validation:"), "{stderr}");
        let report: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
        assert_eq!(report["nan_pixels"], 0);
        assert_eq!(report["preintegrate_ms"].as_f64().is_some_and(|ms| ms > 0.0), built, "{classification}: {}", report["preintegrate_ms"]);
    }
}

/// `render --image-sample-distance 2`: the rays of a 32x24 image, shown at 64x48 upscaled
/// (the `upscale` stage in the times).
#[test]
fn render_made_smaller_writes_the_shown_size() {
    let out = scratch("bucky-upscaled.png");
    let (ok, stdout, stderr) = frameless(&["render", "--volume", "bucky", "--width", "64", "--height", "48", "--image-sample-distance", "2", "--repeat", "2", "--out", out.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
    assert_eq!((report["width"].as_u64(), report["height"].as_u64(), report["rays"].as_u64()), (Some(64), Some(48), Some(32 * 24)));
    assert_eq!(report["image_sample_distance"], 2.0);
    assert_eq!(report["validation_messages"], 0);
    assert!(report["stage_ms_repeat"]["upscale"]["median"].as_f64().unwrap() > 0.0);
    let decoder = png::Decoder::new(std::fs::File::open(&out).unwrap());
    let reader = decoder.read_info().unwrap();
    assert_eq!((reader.info().width, reader.info().height), (64, 48));
}

/// `--save-volume` writes the volume as the renderer holds it, and what it says (dims, type,
/// spacing) reads it back as a raw file: the same image, bit for bit.
#[test]
fn a_saved_volume_reads_back_as_the_same_image() {
    let (raw, first, second) = (scratch("saved.raw"), scratch("saved-first.png"), scratch("saved-second.png"));
    let (ok, stdout, stderr) = frameless(&["render", "--volume", "chameleon@40", "--width", "48", "--height", "40", "--save-volume", raw.to_str().unwrap(), "--out", first.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    let saved = &serde_json::from_str::<serde_json::Value>(stdout.trim()).unwrap()["saved_volume"];
    let dims: Vec<u64> = saved["dims"].as_array().unwrap().iter().map(|d| d.as_u64().unwrap()).collect();
    assert_eq!(saved["dtype"], "u16");
    assert_eq!(std::fs::metadata(&raw).unwrap().len(), 2 * dims.iter().product::<u64>());
    let dims_arg = format!("{}x{}x{}", dims[0], dims[1], dims[2]);
    let spacing: Vec<String> = saved["spacing"].as_array().unwrap().iter().map(|v| v.to_string()).collect();
    let (ok, _, stderr) = frameless(&["render", "--volume", raw.to_str().unwrap(), "--dims", &dims_arg, "--dtype", "u16", "--spacing", &spacing.join(","), "--width", "48", "--height", "40", "--out", second.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    assert!(std::fs::read(&first).unwrap() == std::fs::read(&second).unwrap(), "the saved volume renders differently");
    // The same voxels through a MetaImage header (.mhd beside the raw file): the same image.
    let size = dims.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(" ");
    let header = format!("ObjectType = Image\nNDims = 3\nDimSize = {size}\nElementSpacing = {}\nElementType = MET_USHORT\nElementDataFile = saved.raw\n", spacing.join(" "));
    let (mhd, third) = (scratch("saved.mhd"), scratch("saved-third.png"));
    std::fs::write(&mhd, header).unwrap();
    let render = |volume: &std::path::Path, extra: &[&str]| {
        let mut args = vec!["render", "--volume", volume.to_str().unwrap(), "--width", "48", "--height", "40", "--out", third.to_str().unwrap()];
        args.extend(extra);
        frameless(&args)
    };
    let (ok, _, stderr) = render(&mhd, &[]);
    assert!(ok, "{stderr}");
    assert!(std::fs::read(&first).unwrap() == std::fs::read(&third).unwrap(), "the MetaImage renders differently");
    // The volume exported as NIfTI (mapped when read): the same image.
    let nii = scratch("saved-export.nii");
    let (ok, stdout, stderr) = frameless(&["export", "--volume", "chameleon@40", "--out", nii.to_str().unwrap()]);
    assert!(ok && stdout.contains("wrote"), "{stderr}");
    let (ok, _, stderr) = render(&nii, &[]);
    assert!(ok, "{stderr}");
    assert!(std::fs::read(&first).unwrap() == std::fs::read(&third).unwrap(), "the exported NIfTI renders differently");
    // Two bytes more than the header describes: refused with the sizes, read with --allow-trailing.
    let mut longer = std::fs::read(&raw).unwrap();
    longer.extend_from_slice(&[0, 0]);
    std::fs::write(&raw, longer).unwrap();
    let (ok, _, stderr) = render(&mhd, &[]);
    assert!(!ok && stderr.contains("DimSize") && stderr.contains("--allow-trailing") && !stderr.contains("panicked"), "{stderr}");
    let (ok, _, stderr) = render(&mhd, &["--allow-trailing"]);
    assert!(ok, "{stderr}");
    assert!(std::fs::read(&first).unwrap() == std::fs::read(&third).unwrap(), "the longer file renders differently");
}

/// The same volume saved by other tools (scripts/same-volume-fixtures: SimpleITK's MetaImage
/// and DICOM writers, VTK's image data writer) renders as the NIfTI does, bit for bit,
/// turned by its stated orientation (VTK image data states none: compared as stored).
#[test]
fn the_same_volume_in_every_format_renders_as_its_nifti() {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let render = |volume: &std::path::Path, orientation: &str, out: &std::path::Path| {
        let (ok, _, stderr) = frameless(&["render", "--volume", volume.to_str().unwrap(), "--orientation", orientation, "--tf", "mri", "--width", "48", "--height", "40", "--out", out.to_str().unwrap()]);
        assert!(ok && !stderr.contains("validation:"), "{}: {stderr}", volume.display());
        std::fs::read(out).unwrap()
    };
    let nifti = data.join("anatomical.nii");
    let turned = render(&nifti, "anatomical", &scratch("anatomical-nii.png"));
    for other in ["anatomical/anatomical.mha", "anatomical/anatomical.mhd", "anatomical/dicom"] {
        let out = scratch(&format!("anatomical-{}.png", other.replace('/', "-")));
        assert!(render(&data.join(other), "anatomical", &out) == turned, "{other} renders otherwise than anatomical.nii");
    }
    let stored = render(&nifti, "as-stored", &scratch("anatomical-nii-stored.png"));
    assert!(render(&data.join("anatomical/anatomical.vti"), "as-stored", &scratch("anatomical-vti.png")) == stored, "anatomical.vti renders otherwise than anatomical.nii as stored");
}

/// `compare` scores one PNG against another as the evaluation does: PSNR equal to the one
/// computed here from the bytes, identical images at 100 dB and no FLIP error, and a clear
/// error for images of different sizes or a file that is not there.
#[test]
fn compare_scores_an_image_against_a_reference() {
    let (a, b, small) = (scratch("compare-a.png"), scratch("compare-b.png"), scratch("compare-small.png"));
    for (path, azimuth, width) in [(&a, "30", "48"), (&b, "40", "48"), (&small, "30", "32")] {
        let (ok, _, stderr) = frameless(&["render", "--volume", "bucky", "--width", width, "--height", "40", "--azimuth", azimuth, "--out", path.to_str().unwrap()]);
        assert!(ok, "{stderr}");
    }
    let score = |image: &PathBuf, reference: &PathBuf| -> serde_json::Value {
        let (ok, stdout, stderr) = frameless(&["compare", image.to_str().unwrap(), reference.to_str().unwrap(), "--json"]);
        assert!(ok, "{stderr}");
        serde_json::from_str(stdout.trim()).expect("one JSON object")
    };
    let same = score(&a, &a);
    assert_eq!((same["psnr_db"].as_f64(), same["flip"].as_f64(), same["max_abs_diff"].as_f64()), (Some(100.0), Some(0.0), Some(0.0)));
    let rgb = |path: &PathBuf| {
        let mut reader = png::Decoder::new(std::fs::File::open(path).unwrap()).read_info().unwrap();
        let mut bytes = vec![0; reader.output_buffer_size()];
        reader.next_frame(&mut bytes).unwrap();
        bytes
    };
    let (x, y) = (rgb(&a), rgb(&b));
    let mse = x.iter().zip(&y).map(|(&p, &q)| ((p as f64 - q as f64) / 255.0).powi(2)).sum::<f64>() / x.len() as f64;
    let differ = score(&a, &b);
    let psnr = differ["psnr_db"].as_f64().unwrap();
    assert!(mse > 0.0 && (psnr + 10.0 * mse.log10()).abs() < 1e-4, "PSNR {psnr} against {} from the bytes", -10.0 * mse.log10());
    assert!(differ["flip"].as_f64().unwrap() > 0.0 && differ["max_abs_diff"].as_f64().unwrap() > 0.0);
    assert_fails_naming(&["compare", a.to_str().unwrap(), small.to_str().unwrap()], "one size");
    assert_fails_naming(&["compare", a.to_str().unwrap(), "/nonexistent/reference.png"], "/nonexistent/reference.png");
}

#[test]
fn info_prints_device_properties() {
    let (ok, stdout, stderr) = frameless(&["info", "--json"]);
    assert!(ok, "{stderr}");
    let info: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in ["name", "driver_name", "api_version", "subgroup_size", "subgroup_operations", "timestamp_period_ns", "timestamp_valid_bits", "max_image_dimension_3d"] {
        assert!(!info[key].is_null(), "missing {key}");
    }
}

#[test]
fn output_to_a_closed_pipe_or_a_full_disk_ends_without_a_panic() {
    use std::process::Stdio;
    // The reader goes away before anything is written (`frameless info | true`; the device
    // takes far longer to open than the pipe to close): a quiet success.
    let mut child = Command::new(env!("CARGO_BIN_EXE_frameless")).arg("info").stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success() && !stderr.contains("panicked"), "{:?}: {stderr}", output.status);
    // A full disk: one line naming the problem.
    if let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") {
        let output = Command::new(env!("CARGO_BIN_EXE_frameless")).arg("info").stdout(full).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && stderr.starts_with("error: ") && stderr.contains("No space left") && !stderr.contains("panicked"), "{stderr}");
    }
}

#[test]
fn bad_input_fails_with_one_line_that_names_the_problem() {
    let raw = scratch("vol_8x8x8_uint8.raw");
    std::fs::write(&raw, [0u8; 100]).unwrap();
    let headerless = scratch("headerless.bin");
    std::fs::write(&headerless, [0u8; 64]).unwrap();
    let nrrd = scratch("bad.nrrd");
    std::fs::write(&nrrd, b"NRRD0004\ntype: uchar\nno colon here\n\n").unwrap();
    let json = scratch("bad.json");
    std::fs::write(&json, b"{\"RGBPoints\": [0, 1]}").unwrap();
    let out = scratch("never.png");
    let out = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--volume", "/no/such/file.nii"], "no such file"),
        (vec!["--volume", raw.to_str().unwrap()], "bytes"),
        (vec!["--volume", headerless.to_str().unwrap(), "--dims", "4x4x4", "--dtype", "u16"], "128 bytes"),
        (vec!["--volume", headerless.to_str().unwrap(), "--dims", "4x4x4", "--dtype", "u12"], "--dtype"),
        (vec!["--volume", headerless.to_str().unwrap(), "--dims", "4x4", "--dtype", "u8"], "dimensions"),
        (vec!["--volume", nrrd.to_str().unwrap()], "malformed"),
        (vec!["--tf", "rainbow-unicorn"], "transfer function"),
        (vec!["--tf", json.to_str().unwrap()], "RGBPoints"),
        (vec!["--volume", "teapot"], "unknown volume"),
        (vec!["--volume", "chameleon@4096"], "does not fit"),
        (vec!["--step", "0"], "step"),
        (vec!["--step", "0.000001"], "samples per ray"),
        (vec!["--eye", "0,0,0", "--target", "0,0,0"], "coincide"),
        (vec!["--fov", "180"], "field of view"),
        (vec!["--jitter", "0.7"], "jitter"),
        (vec!["--width", "0"], "1x1"),
        (vec!["--width", "100000", "--height", "100000"], "maxStorageBufferRange"),
        (vec!["--volume", "bucky@400", "--volume-memory", "neighbours"], "as packed neighbours"),
        (vec!["--volume", "bucky", "--volume-memory", "bricks", "--hardware-filter"], "hardware filter"),
        (vec!["--adaptive", "1.5"], "raycast.adaptive"),
        (vec!["--adaptive", "0.1", "--empty-space-skipping", "false"], "raycast.empty_space_skipping"),
    ];
    // llvmpipe ends any loop after 65535 iterations: a ray that long is refused there.
    let (_, info, _) = frameless(&["info", "--json"]);
    let mut cases = cases;
    if info.contains("\"driver_name\":\"llvmpipe\"") || info.contains("\"driver_name\": \"llvmpipe\"") {
        cases.push((vec!["--step", "0.0005"], "ends a loop after 65535 iterations"));
    }
    for (args, problem) in cases {
        let mut full = vec!["render", "--out", out];
        full.extend(&args);
        assert_fails_naming(&full, problem);
    }
    // The loop's image made smaller: a distance out of range, and tiles (of the made image)
    // over the shown one, are refused before any iteration.
    let run_out = scratch("refused-run");
    let run_out = run_out.to_str().unwrap();
    assert_fails_naming(&["run", "--image-sample-distance", "0.5", "--out", run_out], "sampler.image_sample_distance");
    assert_fails_naming(&["run", "--image-sample-distance", "2", "--tiles", "--out", run_out], "--tiles");
    // Modelled warps: a power of two, and never wider than the workgroup.
    assert_fails_naming(&["run", "--model-lanes", "12", "--out", run_out], "sampler.model_lanes");
    assert_fails_naming(&["run", "--model-lanes", "128", "--workgroup", "64", "--out", run_out], "sampler.model_lanes");
    assert!(!std::path::Path::new(run_out).exists(), "a run refused by its settings leaves no folder");
    // The shown image of a made-smaller loop must fit one storage buffer as well (57 GB here:
    // on any device).
    assert_fails_naming(&["run", "--width", "60000", "--height", "60000", "--image-sample-distance", "8", "--out", run_out], "maxStorageBufferRange");
    assert!(!std::path::Path::new(run_out).exists(), "a run refused by a device limit, after its folder was made, leaves no folder");
    // render takes the distance too: refused before any GPU work, nothing written.
    let png = scratch("refused-render.png");
    let png = png.to_str().unwrap();
    assert_fails_naming(&["render", "--image-sample-distance", "0.5", "--out", png], "image_sample_distance");
    assert!(!std::path::Path::new(png).exists());
}

#[test]
fn run_writes_frames_stage_times_and_a_summary() {
    let out = scratch("run");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/scenes/rotating-bucky-age.toml");
    let (ok, stdout, stderr) = frameless(&["run", "--scene", scene, "--iterations", "6", "--every", "3", "--width", "48", "--height", "32", "--leaves", "16", "--out", out.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
    assert_eq!(summary["iterations"], 6);
    assert_eq!(summary["filter"], "age+hit");
    assert_eq!(summary["tile_order"], "strata", "auto resolved for the age filter");
    assert_eq!(summary["leaves"], 16);
    assert_eq!(summary["validation_messages"], 0);
    for key in ["nan_pixels", "nan_samples", "nan_gradients", "nan_scores"] {
        assert_eq!(summary[key], 0, "{key}");
    }
    for stage in ["sample", "leaf_map", "reconstruct", "hit", "assess", "sort", "condition", "split_merge"] {
        let s = &summary["stage_ms"][stage];
        assert_eq!(s["runs"], 5, "{stage}: the warm-up iteration is left out");
        assert!(s["mean"].as_f64().unwrap() > 0.0 && s["min"].as_f64().unwrap() <= s["mean"].as_f64().unwrap(), "{stage}: {s}");
    }
    let csv = std::fs::read_to_string(out.join("stages.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "iteration,sample_ms,leaf_map_ms,reconstruct_ms,hit_ms,assess_ms,sort_ms,condition_ms,split_merge_ms");
    assert_eq!(lines.len(), 7);
    // The Chrome trace holds every kernel of every iteration: 8 stages x 6 iterations.
    let trace: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("trace.json")).unwrap()).unwrap();
    let kernels = trace["traceEvents"].as_array().unwrap().iter().filter(|e| e["ph"] == "X").count();
    assert!(kernels >= 8 * 6, "{kernels} kernel events in the trace");
    for frame in ["frame_000003.png", "frame_000006.png"] {
        let decoder = png::Decoder::new(std::fs::File::open(out.join(frame)).unwrap());
        assert_eq!(decoder.read_info().unwrap().info().width, 48);
    }
    // --count-steps reports rays and ray-marching steps per iteration, and ns per step.
    let (ok, stdout, stderr) = frameless(&["run", "--count-steps", "--iterations", "3", "--width", "32", "--height", "32", "--leaves", "16", "--out", out.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(summary["rays"]["mean"], 768.0, "0.75 of 32x32");
    assert!(summary["steps"]["mean"].as_f64().unwrap() > 0.0 && summary["sample_ns_per_step"].as_f64().unwrap() > 0.0, "{summary}");
    let csv = std::fs::read_to_string(out.join("stages.csv")).unwrap();
    assert!(csv.lines().next().unwrap().ends_with(",rays,steps"));
    // The ns per step are the sample stage's, also where another stage comes first.
    let (ok, stdout, stderr) = frameless(&["run", "--count-steps", "--allocation", "score", "--iterations", "3", "--width", "32", "--height", "32", "--leaves", "16", "--out", out.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let sample = &summary["stage_ms"]["sample"];
    let expected = sample["mean"].as_f64().unwrap() * sample["runs"].as_f64().unwrap() * 1e6 / (summary["steps"]["mean"].as_f64().unwrap() * summary["steps"]["runs"].as_f64().unwrap());
    let reported = summary["sample_ns_per_step"].as_f64().unwrap();
    assert!((reported - expected).abs() <= 1e-6 * expected, "ns per step {reported}, the sample stage's {expected}: {summary}");
    // --model-lanes: the model_warps stage timed, its figures per iteration in stages.csv and
    // summed in the summary, marked as modelled.
    let (ok, stdout, stderr) = frameless(&["run", "--model-lanes", "32", "--distribution", "coherent", "--iterations", "3", "--width", "32", "--height", "32", "--leaves", "16", "--out", out.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let modelled = &summary["modelled_warps"];
    assert_eq!((modelled["modelled"].as_bool(), modelled["lanes"].as_u64()), (Some(true), Some(32)), "{summary}");
    let u = modelled["simd_utilisation"].as_f64().unwrap();
    assert!(u > 0.0 && u <= 1.0 && modelled["warp_iterations_per_iteration"].as_f64().unwrap() > 0.0, "{modelled}");
    assert_eq!(summary["stage_ms"]["model_warps"]["runs"], 2, "{summary}");
    let csv = std::fs::read_to_string(out.join("stages.csv")).unwrap();
    assert!(csv.lines().next().unwrap().ends_with(",warp_iterations_32,simd_utilisation_32"), "{csv}");
    // With the native counter too, at the width the device delivers: the two are the same.
    let (_, info, _) = frameless(&["info", "--json"]);
    let info: serde_json::Value = serde_json::from_str(&info).unwrap();
    let delivered = info["subgroup_size_delivered"].to_string();
    let (ok, stdout, stderr) = frameless(&["run", "--count-steps", "--model-lanes", &delivered, "--iterations", "3", "--width", "32", "--height", "32", "--leaves", "16", "--out", out.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    if info["subgroup_size"] == info["subgroup_size_delivered"] {
        assert_eq!(summary["modelled_warps"]["native_equal"], true, "{summary}");
    }
    // Random sampling dispatches no tree stage.
    let (ok, stdout, stderr) = frameless(&["run", "--distribution", "random", "--iterations", "2", "--width", "32", "--height", "32", "--out", out.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert!(summary["stage_ms"]["assess"].is_null());
    // A budget below what the stages that do not shrink with the samples cost: the run still
    // succeeds, says so on stderr, and its summary names the floor.
    let (ok, stdout, stderr) = frameless(&["run", "--budget-ms", "0.001", "--iterations", "4", "--width", "32", "--height", "32", "--leaves", "16", "--out", out.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    assert!(stderr.contains("the budget of 0.001 ms was not held") && stderr.contains("32x32"), "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let budget = &summary["budget"];
    assert_eq!(budget["held"], false, "{budget}");
    assert_eq!(budget["judged_iterations"], 3, "the warm-up iteration is left out: {budget}");
    let (floor, median) = (budget["floor_ms"].as_f64().unwrap(), budget["median_ms"].as_f64().unwrap());
    assert!(floor > 0.001 && floor <= median, "{budget}");
    // --tiles: the frame the display stage draws, the leaves' tile edges in their state's
    // colour over the same image.
    let rgb = |dir: &PathBuf| {
        let mut reader = png::Decoder::new(std::fs::File::open(dir.join("frame_000003.png")).unwrap()).read_info().unwrap();
        let mut bytes = vec![0; reader.output_buffer_size()];
        reader.next_frame(&mut bytes).unwrap();
        bytes.chunks_exact(3).map(|p| u32::from(p[0]) << 16 | u32::from(p[1]) << 8 | u32::from(p[2])).collect::<Vec<u32>>()
    };
    let tiles = scratch("run-tiles");
    let plain: Vec<&str> = ["run", "--iterations", "3", "--width", "32", "--height", "32", "--leaves", "16", "--json", "--out"].into();
    let (ok, _, stderr) = frameless(&[plain.as_slice(), &[out.to_str().unwrap()]].concat());
    assert!(ok, "{stderr}");
    let (ok, _, stderr) = frameless(&[plain.as_slice(), &[tiles.to_str().unwrap(), "--tiles"]].concat());
    assert!(ok, "{stderr}");
    let (image, drawn) = (rgb(&out), rgb(&tiles));
    use frameless::shaders::interface::{TILE_HIT_RGB, TILE_MISS_RGB, TILE_UNDEFINED_RGB};
    let edge = |p: u32| [TILE_HIT_RGB, TILE_MISS_RGB, TILE_UNDEFINED_RGB].contains(&p);
    assert!(edge(drawn[0]), "the first tile's corner is drawn: {:#08x}", drawn[0]);
    let changed: Vec<usize> = (0..image.len()).filter(|&i| image[i] != drawn[i]).collect();
    assert!(changed.len() >= 16 * 4, "16 tiles' edges drawn: {} pixels", changed.len());
    assert!(changed.iter().all(|&i| edge(drawn[i])), "only tile edges differ from the plain frame");
}

#[test]
fn bad_run_settings_and_scene_files_name_the_key() {
    let dir = scratch("scenes");
    std::fs::create_dir_all(&dir).unwrap();
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let unknown_key = write("unknown.toml", "[sampler]\nratoi = 0.5\n");
    let wrong_type = write("type.toml", "[sampler]\nleaves = \"many\"\n");
    let bad_value = write("value.toml", "[filter]\nname = \"bilateral\"\n");
    let bad_motion = write("motion.toml", "[camera]\nmotion = \"spin\"\n");
    let not_toml = write("broken.toml", "[sampler\n");
    let out = scratch("never-run");
    let out = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--scene", "/no/such/scene.toml"], "cannot read scene"),
        (vec!["--scene", &unknown_key], "ratoi"),
        (vec!["--scene", &wrong_type], "leaves"),
        (vec!["--scene", &bad_value], "filter.name"),
        (vec!["--scene", &bad_motion], "camera.motion"),
        (vec!["--scene", &not_toml], "broken.toml"),
        (vec!["--distribution", "blue-noise"], "'blue-noise' for '--distribution"),
        (vec!["--motion", "rotate:fast"], "--motion"),
        (vec!["--motion", "rotate:1@0,0,0"], "axis"),
        (vec!["--depth", "9"], "sampler.depth"),
        (vec!["--ratio", "0"], "sampler.ratio"),
        (vec!["--leaves", "0"], "sampler.leaves"),
        (vec!["--score", "best"], "--score"),
        (vec!["--hit-test", "alpha"], "--hit-test"),
        (vec!["--temporal=-1"], "sampler.temporal"),
        (vec!["--temporal", "nan"], "sampler.temporal"),
        (vec!["--filter", "gauss", "--gauss-radius", "5"], "filter.gauss_radius"),
        (vec!["--filter", "age", "--age-k", "9"], "filter.age_k"),
        (vec!["--filter", "dayal", "--dayal-weighting", "linear"], "--dayal-weighting"),
        (vec!["--filter", "raw+blur"], "subsequent"),
        (vec!["--filter", "adaptive_gauss", "--distribution", "random"], "random sampling"),
        (vec!["--iterations", "0"], "run.iterations"),
        (vec!["--jitter-pattern", "spiral"], "--jitter-pattern"),
        (vec!["--workgroup", "100"], "sampler.workgroup"),
        (vec!["--subgroup-size", "12"], "sampler.subgroup_size"),
        (vec!["--subgroup-size", "4096", "--leaves", "16"], "subgroups of 4096 lanes"),
    ];
    for (args, problem) in cases {
        let mut full = vec!["run", "--width", "16", "--height", "16", "--out", out];
        full.extend(&args);
        assert_fails_naming(&full, problem);
    }
    // An image larger than any device's storage buffers, refused before anything is allocated.
    assert_fails_naming(&["run", "--width", "16384", "--height", "16384", "--depth", "8", "--out", out], "maxStorageBufferRange");
    assert_fails_naming(&["run", "--width", "65536", "--height", "65536", "--out", out], "at most");
}

#[test]
fn bad_bench_options_name_the_problem() {
    let out = scratch("bench-never");
    let out = out.to_str().unwrap();
    let cases: [(&[&str], &str); 5] = [
        (&["--only", "ratios,teapot"], "'teapot' for '--only"),
        (&["--suite", "huge"], "'huge' for '--suite"),
        (&["--size", "0x48"], "--size"),
        (&["--size", "64"], "WxH"),
        (&["--iterations", "0"], "--iterations"),
    ];
    for (args, problem) in cases {
        let mut full = vec!["bench", "--out", out];
        full.extend(args);
        assert_fails_naming(&full, problem);
    }
    assert!(!std::path::Path::new(out).exists(), "a refused bench wrote its output folder");
}

#[test]
fn soak_reports_checks_memory_and_the_counter_wrap() {
    let (ok, stdout, stderr) = frameless(&["soak", "--iterations", "300", "--check-every", "100", "--width", "24", "--height", "24", "--leaves", "16", "--json"]);
    assert!(ok, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
    assert_eq!(report["iterations"], 300);
    assert_eq!((report["checks"].as_u64(), report["checks_failed"].as_u64()), (Some(3), Some(0)));
    assert_eq!(report["validation_messages"], 0);
    assert_eq!(report["passed"], true);
    assert!(report["first_iteration"].as_u64().unwrap() > u32::MAX as u64 - 300, "the counter starts near 2^32");
    for key in ["rss_mb_start", "rss_mb_end", "device_mb_start", "device_mb_end"] {
        assert!(report[key].as_f64().is_some_and(|v| v > 0.0), "{key}: {}", report[key]);
    }
    assert_fails_naming(&["soak", "--every", "5"], "--every");
    assert_fails_naming(&["soak", "--distribution", "random", "--iterations", "2"], "check_every");
}

#[test]
fn output_that_cannot_be_written_is_refused_early_and_nothing_is_left_half_written() {
    // A place no one can write: refused before the GPU is touched, naming the place.
    assert_fails_naming(&["run", "--iterations", "2", "--width", "16", "--height", "16", "--out", "/proc/frameless-cannot-write"], "/proc/frameless-cannot-write");
    // A frame that cannot be written mid-run (its name is taken by a folder): the run stops
    // with a message, stages.csv holds the iterations done, and no partial file is left.
    let out = scratch("blocked-run");
    std::fs::create_dir_all(out.join("frame_000004.png")).unwrap();
    let (ok, _, stderr) = frameless(&["run", "--iterations", "8", "--every", "2", "--width", "24", "--height", "24", "--leaves", "16", "--out", out.to_str().unwrap()]);
    assert!(!ok, "the run went on past a frame it could not write");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains("frame_000004.png") && stderr.contains("stages.csv holds the 4 iterations"), "{stderr}");
    let csv = std::fs::read_to_string(out.join("stages.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4, "{csv}");
    assert!(out.join("frame_000002.png").is_file());
    let partial: Vec<_> = std::fs::read_dir(&out).unwrap().filter_map(|e| e.ok()).filter(|e| e.file_name().to_string_lossy().ends_with(".partial")).collect();
    assert!(partial.is_empty(), "partial files left: {partial:?}");
}

#[test]
fn counters_hold_the_baseline_and_name_what_moved() {
    let baseline = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/counters/baseline.json");
    let (ok, stdout, stderr) = frameless(&["counters", "--baseline", baseline]);
    assert!(ok, "{stdout}{stderr}");
    assert!(stdout.contains("every count within the tolerance"), "{stdout}");
    // A baseline whose coherent bucky took fewer steps: the gate names the scene and count.
    let mut tampered: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(baseline).unwrap()).unwrap();
    let steps = tampered["scenes"]["bucky coherent"]["steps"].as_u64().unwrap();
    tampered["scenes"]["bucky coherent"]["steps"] = serde_json::json!(steps / 2);
    let path = scratch("counters-baseline.json");
    std::fs::write(&path, tampered.to_string()).unwrap();
    let (ok, stdout, stderr) = frameless(&["counters", "--baseline", path.to_str().unwrap()]);
    assert!(!ok && stdout.contains("moved: bucky coherent: steps") && stderr.contains("--record"), "{stdout}{stderr}");
    // --record writes this device's counts, and they hold.
    let (ok, _, stderr) = frameless(&["counters", "--baseline", path.to_str().unwrap(), "--record"]);
    assert!(ok, "{stderr}");
    let (ok, _, stderr) = frameless(&["counters", "--baseline", path.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    assert_fails_naming(&["counters", "--baseline", "/nonexistent/baseline.json"], "--record writes one");
}

/// The hard cases through `frameless run`, as a user would meet them, for every filter with
/// and without the hit filter: a float volume with NaN and infinite voxels seen from inside
/// while the camera turns, and one spanning 1e-30 .. 1e30 seen along a face plane, the tree
/// checked on the device every iteration, under the validation layer; nothing NaN or infinite
/// in the image, the deep buffer, the gradients or the scores.
#[test]
fn hard_cases_through_run_for_every_filter_with_and_without_hit() {
    let count = 12 * 12 * 12;
    let broken: Vec<f32> = (0..count).map(|i| match i % 7 { 0 => f32::NAN, 3 => f32::INFINITY, 5 => f32::NEG_INFINITY, _ => (i % 50) as f32 }).collect();
    let extreme: Vec<f32> = (0..count).map(|i| 10f64.powf(-30.0 + 60.0 * i as f64 / (count - 1) as f64) as f32).collect();
    let cases = [("nan_and_inf_12x12x12_float32.raw", broken, ["--eye", "0.1,0.05,0", "--target", "1,0.3,0.2", "--motion", "rotate:23"]), ("extreme_12x12x12_float32.raw", extreme, ["--eye", "0.5,0,2", "--target", "0.5,0,0", "--motion", "shift:0.01,0"])];
    for (name, values, camera) in cases {
        let volume = scratch(name);
        std::fs::write(&volume, values.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>()).unwrap();
        for filter in ["raw", "gauss", "adaptive_gauss", "dayal", "age", "pull_push"] {
            for hit in ["", "+hit"] {
                let filter = format!("{filter}{hit}");
                let out = scratch(&format!("hard-{name}-{filter}"));
                let mut args = vec!["run", "--volume", volume.to_str().unwrap(), "--tf", "grayscale", "--filter", &filter, "--depth", "4", "--check-every", "1", "--iterations", "8", "--width", "33", "--height", "33", "--leaves", "16", "--out", out.to_str().unwrap(), "--json"];
                args.extend(camera);
                let (ok, stdout, stderr) = frameless(&args);
                assert!(ok && !stderr.contains("panicked"), "{name}, {filter}: {stderr}");
                let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{name}, {filter}: {e}: {stdout}"));
                assert_eq!(summary["validation_messages"], 0, "{name}, {filter}");
                assert_eq!(summary["filter"], filter.as_str());
                for key in ["nan_pixels", "nan_samples", "nan_gradients", "nan_scores"] {
                    assert_eq!(summary[key], 0, "{name}, {filter}: {key}");
                }
                std::fs::remove_dir_all(&out).ok();
            }
        }
    }
}

/// Device memory running out at an allocation (made to, by a limit of 1 MiB on what the
/// context allocates): one line naming the buffer and its size, no panic, no image and no
/// half-written file left.
#[test]
fn out_of_device_memory_names_the_buffer_and_leaves_nothing_half_written() {
    let limit = [("FRAMELESS_MEMORY_LIMIT_MB", "1")];
    let png = scratch("oom.png");
    let (ok, _, stderr) = frameless_with(&["render", "--volume", "bucky", "--width", "512", "--height", "512", "--out", png.to_str().unwrap()], &limit);
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.starts_with("WARNING: lavapipe")).collect();
    assert!(!ok && !stderr.contains("panicked") && lines.len() == 1, "{stderr}");
    assert!(lines[0].contains("out of device memory allocating") && lines[0].contains(" bytes)"), "{stderr}");
    assert!(!png.exists(), "an image was written");
    let out = scratch("oom-run");
    let (ok, _, stderr) = frameless_with(&["run", "--volume", "bucky", "--width", "512", "--height", "512", "--iterations", "3", "--out", out.to_str().unwrap()], &limit);
    assert!(!ok && !stderr.contains("panicked") && stderr.contains("out of device memory allocating"), "{stderr}");
    let left: Vec<_> = std::fs::read_dir(&out).into_iter().flatten().filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
    assert!(left.is_empty(), "files left by a run that could not start: {left:?}");
    // The same commands with room enough succeed.
    let (ok, _, stderr) = frameless_with(&["render", "--volume", "bucky", "--width", "512", "--height", "512", "--out", png.to_str().unwrap()], &[("FRAMELESS_MEMORY_LIMIT_MB", "512")]);
    assert!(ok && png.is_file(), "{stderr}");
}

/// `run --strategy auto` makes each image by the method its table names (the built-in one, or
/// a file): the whole frame once where the camera stands still, then nothing until it moves;
/// a frameless loop of the table while it moves. `--strategy framed` makes the framed image
/// made smaller. What does not apply is refused by name.
#[test]
fn run_with_a_strategy_makes_each_image_by_its_method() {
    let small = ["--volume", "chameleon@40", "--width", "48", "--height", "40", "--json"];
    let run = |out: &str, extra: &[&str]| {
        let out = scratch(out);
        let mut args = vec!["run", "--out", out.to_str().unwrap()];
        args.extend(small);
        args.extend(extra);
        let (ok, stdout, stderr) = frameless(&args);
        assert!(ok, "{extra:?}: {stderr}");
        let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        assert_eq!(summary["validation_messages"], 0, "{summary}");
        assert!(out.join("frame_000004.png").is_file() && out.join("images.csv").is_file(), "{extra:?}");
        summary
    };
    let count = |summary: &serde_json::Value, prefix: &str| summary["methods"].as_object().unwrap().iter().filter(|(k, _)| k.starts_with(prefix)).map(|(_, v)| v.as_u64().unwrap()).sum::<u64>();
    // The camera still: the still render, then three iterations at rest.
    let still = run("strategy-still", &["--strategy", "auto", "--iterations", "4"]);
    assert!(still["calibration"].as_str().unwrap().starts_with("built in"), "{still}");
    assert_eq!((count(&still, "framed still render"), count(&still, "rest"), still["images_made"].as_u64()), (1, 3, Some(1)), "{still}");
    // A hand-made table of one frameless entry: every image after the first (at the first
    // camera, not moved yet: the still render) is that loop's.
    let table = scratch("strategy-table.json");
    let entry = serde_json::json!({"scene": "hand-made", "screen_motion": 0.01, "frames_per_display": 1.0, "method": {"kind": "frameless", "distribution": "coherent", "filter": "age", "reproject": false, "allocation": "equal", "image_sample_distance": 1.0, "frame_fraction": 0.25}, "label": "frameless", "psnr_db": 30.0, "lead_db": 1.0});
    let mut json = serde_json::json!({"format": 1, "device": "test", "source": "hand-made", "display_hz": 60.0, "moving": [entry], "still": {"kind": "still"}});
    std::fs::write(&table, json.to_string()).unwrap();
    let moving = run("strategy-moving", &["--strategy", "auto", "--calibration", table.to_str().unwrap(), "--motion", "rotate:5", "--iterations", "4"]);
    assert_eq!((count(&moving, "framed still render"), count(&moving, "frameless coherent, age"), moving["images_made"].as_u64()), (1, 3, Some(4)), "{moving}");
    assert_eq!(moving["calibration"], "hand-made");
    let framed = run("strategy-framed", &["--strategy", "framed", "--image-sample-distance", "2", "--iterations", "4"]);
    assert_eq!(count(&framed, "framed at image sample distance 2"), 4, "{framed}");
    // Refused, naming the problem: a table's bad field, a table without auto, the loop's tiles.
    json["moving"][0]["screen_motion"] = serde_json::json!(-1.0);
    std::fs::write(&table, json.to_string()).unwrap();
    let out = scratch("strategy-refused");
    for (extra, problem) in [
        (vec!["--strategy", "auto", "--calibration", table.to_str().unwrap()], "moving[0].screen_motion"),
        (vec!["--calibration", table.to_str().unwrap()], "--strategy auto"),
        (vec!["--strategy", "framed", "--tiles"], "--tiles"),
    ] {
        let mut args = vec!["run", "--out", out.to_str().unwrap(), "--iterations", "2"];
        args.extend(small);
        args.extend(extra);
        assert_fails_naming(&args, problem);
    }
}
