//! The repository stays light: no file over 1 MB outside `tests/data` (the real volumes the
//! tests read). Recorded runs keep their JSON, reports, plots and small images; a long CSV or
//! trace is written gzip-compressed (`bench::report::COMPRESS_ABOVE`), and `scripts/record`
//! leaves out what is over 1 MB even so.

use std::path::{Path, PathBuf};

const MOST_BYTES: u64 = 1_000_000;

/// The files of the repository: those git tracks where this is a checkout (untracked ones
/// too, unless ignored), otherwise every file below the root but `target/` and `.git/`.
fn files(root: &Path) -> Vec<PathBuf> {
    let listed = std::process::Command::new("git").args(["ls-files", "-z", "--cached", "--others", "--exclude-standard"]).current_dir(root).output();
    if let Some(output) = listed.ok().filter(|o| o.status.success()) {
        return output.stdout.split(|&b| b == 0).filter(|p| !p.is_empty()).map(|p| root.join(String::from_utf8_lossy(p).as_ref())).collect();
    }
    let mut found = Vec::new();
    let mut dirs = vec![root.to_path_buf()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap().flatten() {
            let path = entry.path();
            let name = entry.file_name();
            if path.is_dir() {
                if name != "target" && name != ".git" {
                    dirs.push(path);
                }
            } else {
                found.push(path);
            }
        }
    }
    found
}

#[test]
fn no_file_over_a_megabyte_outside_the_test_volumes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let volumes = root.join("tests/data");
    let files = files(root);
    assert!(files.iter().any(|f| f.ends_with("Cargo.toml")), "the repository's files were not found");
    let heavy: Vec<String> = files
        .iter()
        .filter(|f| !f.starts_with(&volumes))
        .filter_map(|f| std::fs::metadata(f).ok().map(|m| (f, m.len())))
        .filter(|(_, bytes)| *bytes > MOST_BYTES)
        .map(|(f, bytes)| format!("{} ({bytes} bytes)", f.strip_prefix(root).unwrap_or(f).display()))
        .collect();
    assert!(heavy.is_empty(), "files over 1 MB outside tests/data: {heavy:?}");
}
