//! The command line: a render that works, and bad input that exits non-zero with a
//! one-line message naming the problem, never a panic.

mod common;

use std::path::PathBuf;
use std::process::Command;

fn frameless(args: &[&str]) -> (bool, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_frameless"))
        .args(args)
        .env("FRAMELESS_VALIDATION", "1")
        .output()
        .expect("run frameless");
    (
        output.status.success(),
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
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
        (vec!["--volume", headerless.to_str().unwrap(), "--dims", "4x4x4", "--dtype", "u12"], "data type"),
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
    ];
    for (args, problem) in cases {
        let mut full = vec!["render", "--out", out];
        full.extend(&args);
        let (ok, _, stderr) = frameless(&full);
        assert!(!ok, "{args:?} succeeded");
        assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.starts_with("WARNING: lavapipe")).collect();
        assert_eq!(lines.len(), 1, "{args:?}: expected one line, got {stderr}");
        assert!(lines[0].to_lowercase().contains(&problem.to_lowercase()), "{args:?}: '{}' does not name '{problem}'", lines[0]);
    }
}
