//! Sort-last and sort-first over MPI (the feature `mpi`): `mpirun -np 2` and `-np 4` of
//! `frameless render --distributed sort-last` against the single-device `frameless render`, and
//! of `frameless run --distributed sort-first` against the single-device `frameless run`, each
//! rank on its own lavapipe device under validation. Skipped, with a line saying so, where
//! `mpirun` is missing.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use frameless::framed::render::read_png;

const BIN: &str = env!("CARGO_BIN_EXE_frameless");

/// `mpirun` and the flags this MPI needs here (Open MPI: more ranks than cores, and root,
/// which CI runs as), or None where there is no MPI.
fn mpirun() -> Option<Command> {
    let version = Command::new("mpirun").arg("--version").output().ok()?;
    let mut command = Command::new("mpirun");
    if String::from_utf8_lossy(&version.stdout).contains("Open MPI") {
        command.arg("--oversubscribe").env("OMPI_ALLOW_RUN_AS_ROOT", "1").env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
    }
    Some(command)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("frameless-mpi-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const SCENE: [&str; 8] = ["--volume", "chameleon@96", "--width", "97", "--height", "97", "--ert", "1"];

fn sort_last(ranks: u32, out: &Path) -> Option<Output> {
    let mut command = mpirun()?;
    command.args(["-np", &ranks.to_string(), BIN, "render", "--distributed", "sort-last", "--json", "--out"]).arg(out).args(SCENE);
    Some(command.output().expect("mpirun runs"))
}

fn levels_apart(a: &Path, b: &Path) -> u8 {
    let (wa, ha, pa) = read_png(a).unwrap();
    let (wb, hb, pb) = read_png(b).unwrap();
    assert_eq!((wa, ha), (wb, hb));
    let level = |v: f32| (v * 255.0).round() as i32;
    pa.iter().zip(&pb).flat_map(|(p, q)| (0..3).map(move |c| (level(p[c]) - level(q[c])).unsigned_abs() as u8)).max().unwrap_or(0)
}

#[test]
fn sort_last_over_two_and_four_ranks_is_the_single_device_image() {
    if mpirun().is_none() {
        println!("mpi: mpirun not found, the two- and four-rank sort-last test is skipped");
        return;
    }
    let dir = scratch("ranks");
    let single = dir.join("single.png");
    let status = Command::new(BIN).args(["render", "--out"]).arg(&single).args(SCENE).output().unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    for ranks in [2u32, 4] {
        let out = dir.join(format!("ranks{ranks}.png"));
        let run = sort_last(ranks, &out).unwrap();
        assert!(run.status.success(), "{ranks} ranks: {}", String::from_utf8_lossy(&run.stderr));
        let report: serde_json::Value = serde_json::from_slice(&run.stdout).expect("rank 0's JSON report, alone on stdout");
        let parts = report["ranks"].as_array().unwrap();
        assert_eq!(parts.len(), ranks as usize);
        let dims: Vec<u64> = report["dims"].as_array().unwrap().iter().map(|d| d.as_u64().unwrap()).collect();
        let whole: u64 = dims.iter().product();
        let mut owned = 0;
        for part in parts {
            let (min, max): (Vec<u64>, Vec<u64>) = (0..3).map(|a| (part["min"][a].as_u64().unwrap(), part["max"][a].as_u64().unwrap())).unzip();
            let its_box: u64 = (0..3).map(|a| max[a] - min[a]).product();
            let with_halo: u64 = (0..3).map(|a| (max[a] + 1).min(dims[a]) - min[a].saturating_sub(1)).product();
            owned += its_box;
            // No rank holds more than its part and the halo.
            assert!(part["voxels"].as_u64().unwrap() <= with_halo, "{ranks} ranks: {part}");
            assert!(part["raycast_ms"].as_f64().unwrap() > 0.0, "{part}");
            assert_eq!(part["validation_messages"].as_u64(), Some(0), "{part}");
        }
        assert_eq!(owned, whole, "{ranks} ranks: the parts tile the volume");
        assert_eq!(report["nan_pixels"].as_u64(), Some(0));
        let apart = levels_apart(&out, &single);
        assert!(apart <= 1, "{ranks} ranks: {apart} levels from the single-device image");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ranks_that_are_not_a_power_of_two_are_refused_by_every_rank() {
    let Some(run) = sort_last(3, &scratch("three").join("three.png")) else {
        println!("mpi: mpirun not found, the refusal test is skipped");
        return;
    };
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("power of two"), "{stderr}");
}

/// A moving camera, then a still one, over a feature-rich volume: the tree splits and merges,
/// the cuts move every 3 iterations.
const RUN_SCENE: [&str; 16] = ["--volume", "bucky@48", "--width", "64", "--height", "48", "--leaves", "128", "--filter", "adaptive_gauss", "--motion", "sudden_shift:0.05,0.02@6", "--iterations", "12", "--distribution", "coherent"];

#[test]
fn sort_first_over_two_and_four_ranks_is_the_single_device_run() {
    let Some(_) = mpirun() else {
        println!("mpi: mpirun not found, the two- and four-rank sort-first test is skipped");
        return;
    };
    let dir = scratch("sort-first");
    let single = dir.join("single");
    let status = Command::new(BIN).args(["run", "--json", "--out"]).arg(&single).args(RUN_SCENE).output().unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let frame = "frame_000012.png";
    let (_, _, expected) = read_png(&single.join(frame)).unwrap();
    for ranks in [2u32, 4] {
        let out = dir.join(format!("ranks{ranks}"));
        let mut command = mpirun().unwrap();
        command.args(["-np", &ranks.to_string(), BIN, "run", "--distributed", "sort-first", "--balance-every", "3", "--json", "--out"]).arg(&out).args(RUN_SCENE);
        let run = command.output().expect("mpirun runs");
        assert!(run.status.success(), "{ranks} ranks: {}", String::from_utf8_lossy(&run.stderr));
        let summary: serde_json::Value = serde_json::from_slice(&run.stdout).expect("rank 0's JSON summary, alone on stdout");
        let per_rank = summary["ranks"].as_array().unwrap();
        assert_eq!(per_rank.len(), ranks as usize);
        for r in per_rank {
            assert!(r["sample_ms"].as_f64().unwrap() > 0.0 && r["samples"].as_f64().unwrap() > 0.0, "{r}");
            assert_eq!(r["validation_messages"].as_u64(), Some(0), "{r}");
        }
        let leaves: f64 = per_rank.iter().map(|r| r["leaves"].as_f64().unwrap()).sum();
        assert!((leaves - 128.0).abs() < 1e-9, "{ranks} ranks share {leaves} leaves");
        assert_eq!(summary["nan_pixels"].as_u64(), Some(0));
        let (_, _, image) = read_png(&out.join(frame)).unwrap();
        let differing = image.iter().zip(&expected).filter(|(a, b)| a != b).count();
        assert_eq!(differing, 0, "{ranks} ranks: {differing} pixels differ from the single device's run");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
