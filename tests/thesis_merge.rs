//! `scripts/thesis-suite` run a data set at a time (tiny sizes, the real pipeline and report
//! format), then `scripts/thesis-merge` joining the parts: every table row, CSV row, JSON entry
//! and trace thread of the parts is in the merged folder, once, in the parts' order; what cannot
//! be merged is refused with a message.

use std::path::{Path, PathBuf};
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn script(name: &str) -> Command {
    let mut c = Command::new(Path::new(ROOT).join("scripts").join(name));
    c.current_dir(ROOT);
    c
}

/// One part: the phases and filters experiments for `volume`, 32x24, 2 iterations.
fn part(dir: &Path, volume: &str) -> PathBuf {
    let out = dir.join(volume);
    let run = script("thesis-suite")
        .args([out.to_str().unwrap(), "--volumes", volume, "--size", "32x24", "--iterations", "2"])
        .env("FRAMELESS_BIN", env!("CARGO_BIN_EXE_frameless"))
        .env("THESIS_ONLY", "phases filters")
        .env("FRAMELESS_VALIDATION", "1")
        .output()
        .expect("run scripts/thesis-suite");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "thesis-suite {volume}: {stderr}");
    for experiment in ["phases", "filters"] {
        let progress = out.join(format!("{experiment}.partial"));
        assert!(!progress.exists(), "{} left behind", progress.display());
        assert!(out.join(experiment).join("report.md").exists());
    }
    out
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The body rows of the report's tables.
fn rows(report: &str) -> Vec<&str> {
    report.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| data set")).collect()
}

#[test]
fn parts_run_a_data_set_at_a_time_merge_into_one_experiment() {
    let dir = std::env::temp_dir().join(format!("frameless-thesis-merge-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let parts = [part(&dir, "bucky"), part(&dir, "jet@32")];
    let filters: Vec<PathBuf> = parts.iter().map(|p| p.join("filters")).collect();
    let merged = dir.join("merged");
    let merge = |out: &Path, parts: &[PathBuf]| script("thesis-merge").arg(out).args(parts).output().expect("run scripts/thesis-merge");

    let done = merge(&merged, &filters);
    assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));
    let report = read(&merged.join("report.md"));
    let expected: Vec<String> = filters.iter().flat_map(|p| rows(&read(&p.join("report.md"))).into_iter().map(String::from).collect::<Vec<_>>()).collect();
    assert_eq!(rows(&report), expected, "the merged table is the parts' rows in order");
    assert_eq!(expected.len(), 10, "5 filters for each of 2 data sets");
    assert!(expected[0].starts_with("| bucky |") && expected[5].starts_with("| jet@32 |"));

    let csv = read(&merged.join("filters.csv"));
    let part_rows: usize = filters.iter().map(|p| read(&p.join("filters.csv")).lines().count() - 1).sum();
    assert_eq!(csv.lines().count() - 1, part_rows);
    let json: serde_json::Value = serde_json::from_str(&read(&merged.join("results.json"))).unwrap();
    let entries = json["experiments"]["filters"].as_array().unwrap();
    assert_eq!(entries.len(), 20, "static and rotating for 5 filters and 2 data sets");
    assert!(entries[0]["configuration"].as_str().unwrap().starts_with("bucky ") && entries[19]["configuration"].as_str().unwrap().starts_with("jet@32 "));

    let run = read(&merged.join("run.txt"));
    assert!(run.contains("command: frameless bench --suite thesis --only filters --volumes V --size 32x24 --iterations 2\n"), "{run}");
    assert!(run.contains("parts: one run per data set V, in turn: bucky, jet@32\n"), "{run}");
    let durations: Vec<u64> = filters.iter().map(|p| read(&p.join("run.txt")).lines().find_map(|l| l.strip_prefix("duration: ")).unwrap().trim_end_matches(" s").parse().unwrap()).collect();
    assert!(run.contains(&format!("duration: {} s", durations.iter().sum::<u64>())), "{run}");

    // Refused: a folder that already holds a merge, parts with plots, a single data set's
    // experiments of different kinds.
    let again = merge(&merged, &filters);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("already holds"));
    assert_eq!(read(&merged.join("report.md")), report, "a refused merge leaves the folder as it was");
    let phases: Vec<PathBuf> = parts.iter().map(|p| p.join("phases")).collect();
    let plots = merge(&dir.join("phases"), &phases);
    assert!(!plots.status.success() && String::from_utf8_lossy(&plots.stderr).contains("plots"), "{}", String::from_utf8_lossy(&plots.stderr));
    let mixed = merge(&dir.join("mixed"), &[filters[0].clone(), phases[1].clone()]);
    assert!(!mixed.status.success() && String::from_utf8_lossy(&mixed.stderr).contains("thesis-merge:"));
    for refused in ["phases", "mixed"] {
        assert!(!dir.join(refused).exists() && !dir.join(format!("{refused}.merging")).exists(), "a refused merge wrote {refused}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
