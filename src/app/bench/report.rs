//! The one report writer of `frameless bench` and `frameless run`: Markdown (`report.md`),
//! CSV (the `csv` crate, which quotes a label holding a comma or a quote), JSON
//! (`results.json`, one entry per experiment) and a Chrome trace of every measured kernel
//! (`trace.json`, for Perfetto or chrome://tracing).

use std::path::{Path, PathBuf};

use super::measure::Measured;
use super::progress::Progress;
use crate::Error;

/// Everything a run wrote.
pub struct Written {
    /// The report's Markdown.
    pub report: PathBuf,
    /// Every file written.
    pub files: Vec<PathBuf>,
}

/// Rows of a CSV file, quoted as the format needs.
pub struct Csv {
    writer: csv::Writer<Vec<u8>>,
}

impl Csv {
    /// A CSV with this header row.
    pub fn new(header: &[&str]) -> Csv {
        let mut csv = Csv { writer: csv::Writer::from_writer(Vec::new()) };
        csv.row(header);
        csv
    }

    /// Adds a row (as many fields as the header).
    pub fn row<S: AsRef<str>>(&mut self, fields: &[S]) {
        // Writing into memory cannot fail; a record of another length is a programmer error.
        let written = self.writer.write_record(fields.iter().map(|f| f.as_ref()));
        debug_assert!(written.is_ok(), "CSV record: {written:?}");
    }

    fn into_text(self) -> String {
        let bytes = self.writer.into_inner().unwrap_or_default();
        String::from_utf8(bytes).unwrap_or_default()
    }
}

/// The longest text a report writes as it is (1 MB); a longer one is written as `NAME.gz`.
pub const COMPRESS_ABOVE: usize = 1_000_000;

/// The folder (inside a report's) of the finished experiments of a run not yet whole.
pub const CHECKPOINTS: &str = ".checkpoints";

/// Where an experiment's part of a report starts.
pub struct Mark {
    report: usize,
    files: usize,
    trace: usize,
}

/// What an experiment or a run writes into its folder.
pub struct Report {
    dir: PathBuf,
    /// The Markdown of `report.md`, written by the experiments in order.
    pub report: String,
    json: serde_json::Map<String, serde_json::Value>,
    files: Vec<PathBuf>,
    trace: Vec<serde_json::Value>,
    trace_threads: usize,
    /// The progress shown while the report is made.
    pub progress: Progress,
    /// Whether `new` made the folder: then it goes again if it is still empty when the
    /// report is dropped (a run refused after the probe, by a device limit, leaves nothing).
    created: bool,
}

impl Drop for Report {
    fn drop(&mut self) {
        if self.created {
            // Fails, as it should, where anything was written into it.
            let _ = std::fs::remove_dir(&self.dir);
        }
    }
}

impl Report {
    /// A report into `dir`, created if missing; refused at once (before any GPU work) where
    /// nothing can be written there.
    pub fn new(dir: &Path, progress: Progress) -> Result<Report, Error> {
        let refused = |e: std::io::Error| Error::Output(format!("{}: {e}", dir.display()));
        let created = !dir.exists();
        std::fs::create_dir_all(dir).map_err(refused)?;
        let probe = dir.join(".frameless-write-probe");
        std::fs::write(&probe, b"frameless").map_err(refused)?;
        std::fs::remove_file(&probe).map_err(refused)?;
        Ok(Report { dir: dir.to_path_buf(), report: String::new(), json: serde_json::Map::new(), files: Vec::new(), trace: Vec::new(), trace_threads: 0, progress, created })
    }

    /// Writes `name` whole or not at all: into a temporary file, then renamed over it.
    pub fn write(&mut self, name: &str, text: &str) -> Result<(), Error> {
        self.write_bytes(self.dir.join(name), text.as_bytes())
    }

    fn write_bytes(&mut self, path: PathBuf, bytes: &[u8]) -> Result<(), Error> {
        crate::write_whole(&path, bytes)?;
        self.files.push(path);
        Ok(())
    }

    /// `write`, except that a text over `COMPRESS_ABOVE` bytes (a per-iteration CSV, a long
    /// trace) is written gzip-compressed as `name.gz` instead, so that a recorded run stays small.
    pub fn write_compressible(&mut self, name: &str, text: &str) -> Result<(), Error> {
        if text.len() <= COMPRESS_ABOVE {
            return self.write(name, text);
        }
        use std::io::Write as _;
        let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        let compressed = encoder.write_all(text.as_bytes()).and_then(|_| encoder.finish()).map_err(|e| Error::Output(format!("{name}: {e}")))?;
        self.write_bytes(self.dir.join(format!("{name}.gz")), &compressed)
    }

    /// A CSV file (`write_compressible`: `name.gz` where it is long).
    pub fn write_csv(&mut self, name: &str, csv: Csv) -> Result<(), Error> {
        self.write_compressible(name, &csv.into_text())
    }

    /// The entry of `results.json` for `experiment`.
    pub fn json(&mut self, experiment: &str, value: serde_json::Value) {
        self.json.insert(experiment.into(), value);
    }

    /// Adds the measured iterations of each configuration to the Chrome trace, one thread a
    /// configuration, the kernels' GPU times laid end to end.
    pub fn trace(&mut self, experiment: &str, measured: &[Measured]) {
        for m in measured {
            self.trace_timeline(&format!("{experiment}: {}", m.label), experiment, &m.timeline);
        }
    }

    /// One thread of the trace named `thread`: (stage, GPU ns) per iteration.
    pub fn trace_timeline(&mut self, thread: &str, category: &str, timeline: &[Vec<(String, f64)>]) {
        let tid = self.trace_threads;
        self.trace_threads += 1;
        self.trace.push(serde_json::json!({"name": "thread_name", "ph": "M", "pid": 1, "tid": tid, "args": {"name": thread}}));
        let mut t = 0.0;
        for (i, iteration) in timeline.iter().enumerate() {
            for (stage, ns) in iteration {
                self.trace.push(serde_json::json!({"name": stage, "cat": category, "ph": "X", "pid": 1, "tid": tid, "ts": t / 1e3, "dur": ns / 1e3, "args": {"iteration": i}}));
                t += ns;
            }
        }
    }

    /// Where an experiment's part of the report starts (`checkpoint`).
    pub fn mark(&self) -> Mark {
        Mark { report: self.report.len(), files: self.files.len(), trace: self.trace.len() }
    }

    /// Writes what the experiment `name` added since `mark` (its Markdown, its JSON entry, its
    /// trace events and the names of its files, which are already written) to
    /// `.checkpoints/NAME.json`, tagged with `key` (what the run measures), so that a run cut
    /// short keeps every finished experiment and `resume` can take it up.
    pub fn checkpoint(&mut self, name: &str, key: &serde_json::Value, mark: &Mark) -> Result<(), Error> {
        let files: Vec<String> = self.files[mark.files..].iter().filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned())).collect();
        let checkpoint = serde_json::json!({
            "key": key,
            "report": &self.report[mark.report..],
            "json": self.json.get(name),
            "trace": &self.trace[mark.trace..],
            "files": files,
        });
        let dir = self.dir.join(CHECKPOINTS);
        std::fs::create_dir_all(&dir).map_err(|e| Error::Output(format!("{}: {e}", dir.display())))?;
        crate::write_whole(&dir.join(format!("{name}.json")), checkpoint.to_string().as_bytes())
    }

    /// Takes up the experiment `name` from its checkpoint, if one was written for `key` and
    /// all its files are still there; true when it did (the experiment need not run again).
    pub fn resume(&mut self, name: &str, key: &serde_json::Value) -> bool {
        let path = self.dir.join(CHECKPOINTS).join(format!("{name}.json"));
        let Some(checkpoint) = std::fs::read_to_string(&path).ok().and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok()) else { return false };
        let files: Vec<PathBuf> = checkpoint["files"].as_array().into_iter().flatten().filter_map(|f| f.as_str()).map(|f| self.dir.join(f)).collect();
        if checkpoint["key"] != *key || !files.iter().all(|f| f.is_file()) {
            return false;
        }
        self.report.push_str(checkpoint["report"].as_str().unwrap_or_default());
        if !checkpoint["json"].is_null() {
            self.json.insert(name.into(), checkpoint["json"].clone());
        }
        // Its trace threads get numbers after those already in the trace.
        let offset = self.trace_threads;
        let mut threads = 0;
        for mut event in checkpoint["trace"].as_array().cloned().unwrap_or_default() {
            if let Some(tid) = event["tid"].as_u64() {
                event["tid"] = serde_json::json!(tid as usize + offset);
                threads = threads.max(tid as usize + 1);
            }
            self.trace.push(event);
        }
        self.trace_threads = offset + threads;
        self.files.extend(files);
        true
    }

    /// Writes `trace.json`, `results.json` (with a `header`: the header's fields and the
    /// experiments' entries under `experiments`) and `report.md` when it has text.
    pub fn finish(mut self, header: Option<serde_json::Value>) -> Result<Written, Error> {
        self.progress.finish();
        let trace = serde_json::json!({"traceEvents": self.trace, "displayTimeUnit": "ms", "otherData": {"note": "GPU time of each kernel, laid end to end per configuration"}});
        let text = serde_json::to_string(&trace).map_err(|e| Error::Output(e.to_string()))?;
        self.write_compressible("trace.json", &text)?;
        if let Some(mut header) = header {
            header["experiments"] = serde_json::Value::Object(std::mem::take(&mut self.json));
            // Indented where that keeps it within COMPRESS_ABOVE, on one line otherwise (the
            // indentation is most of a long run's file); compressed where even that is longer.
            let pretty = serde_json::to_string_pretty(&header).map_err(|e| Error::Output(e.to_string()))?;
            let text = if pretty.len() <= COMPRESS_ABOVE { pretty } else { serde_json::to_string(&header).map_err(|e| Error::Output(e.to_string()))? };
            self.write_compressible("results.json", &text)?;
        }
        let report = self.dir.join("report.md");
        if !self.report.is_empty() {
            let text = std::mem::take(&mut self.report);
            self.write("report.md", &text)?;
        }
        // The run is whole: its checkpoints have served.
        let _ = std::fs::remove_dir_all(self.dir.join(CHECKPOINTS));
        Ok(Written { report, files: std::mem::take(&mut self.files) })
    }
}

/// Per-stage times of several configurations.
pub fn csv_of_times(measured: &[Measured]) -> Csv {
    let mut csv = Csv::new(&["configuration", "stage", "mean_ms", "sigma_ms", "min_ms", "max_ms", "runs"]);
    for m in measured {
        for (stage, s) in m.stages.iter().map(|s| s.to_string()).zip(m.times.iter().copied()).chain(std::iter::once(("iteration".to_string(), m.iteration))) {
            csv.row(&[m.label.clone(), stage, format!("{:.4}", s.mean), format!("{:.4}", s.sigma), format!("{:.4}", s.min), format!("{:.4}", s.max), s.runs.to_string()]);
        }
    }
    csv
}

/// Each configuration's stage times as results.json holds them.
pub fn json_of_times(measured: &[Measured]) -> serde_json::Value {
    serde_json::Value::Array(
        measured
            .iter()
            .map(|m| {
                let stages: serde_json::Map<String, serde_json::Value> = m.stages.iter().zip(&m.times).map(|(s, t)| (s.to_string(), serde_json::to_value(t).unwrap_or_default())).collect();
                let mut entry = serde_json::json!({"configuration": m.label, "stage_ms": stages, "iteration_ms": m.iteration});
                if let Some(c) = &m.coherence {
                    entry["simd_utilisation"] = serde_json::json!(c.utilisation());
                    entry["utilisation_histogram"] = serde_json::json!(c.histogram);
                    entry["subgroups"] = serde_json::json!(c.subgroups);
                    entry["spread_pixels_per_lane"] = serde_json::json!(c.spread_per_lane());
                }
                if let Some(c) = &m.modelled {
                    // Counted for warps the device need not have: modelled, never measured.
                    entry["modelled_warps"] = serde_json::json!({
                        "modelled": true,
                        "lanes": m.model_lanes,
                        "simd_utilisation": c.utilisation(),
                        "below_half": c.below_half(),
                        "warp_iterations": c.warp_iterations(m.model_lanes),
                        "steps": c.lane_steps,
                        "spread_pixels_per_lane": c.spread_per_lane(),
                    });
                }
                entry
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quotes_labels_that_hold_a_comma_or_a_quote() {
        let mut csv = Csv::new(&["configuration", "ms"]);
        csv.row(&["raw, temporal score 32", "1.5"]);
        csv.row(&["the \"age\" filter", "2"]);
        assert_eq!(csv.into_text(), "configuration,ms\n\"raw, temporal score 32\",1.5\n\"the \"\"age\"\" filter\",2\n");
    }

    #[test]
    fn a_long_csv_is_written_compressed_and_reads_back_whole() {
        use std::io::Read as _;
        let dir = std::env::temp_dir().join(format!("frameless-report-{}", std::process::id()));
        let mut report = Report::new(&dir, Progress::new(super::super::progress::ProgressStyle::Off, "report", 1)).unwrap();
        let mut short = Csv::new(&["iteration", "ms"]);
        short.row(&["0", "1.5"]);
        report.write_csv("short.csv", short).unwrap();
        let mut long = Csv::new(&["iteration", "ms"]);
        for i in 0..200_000 {
            long.row(&[i.to_string(), format!("{:.4}", i as f64 * 0.001)]);
        }
        let text = {
            let mut copy = Csv::new(&["iteration", "ms"]);
            for i in 0..200_000 {
                copy.row(&[i.to_string(), format!("{:.4}", i as f64 * 0.001)]);
            }
            copy.into_text()
        };
        assert!(text.len() > COMPRESS_ABOVE);
        report.write_csv("long.csv", long).unwrap();
        assert!(dir.join("short.csv").is_file() && !dir.join("long.csv").exists());
        let compressed = std::fs::read(dir.join("long.csv.gz")).unwrap();
        assert!(compressed.len() < COMPRESS_ABOVE);
        let mut read = String::new();
        flate2::read::GzDecoder::new(&compressed[..]).read_to_string(&mut read).unwrap();
        assert_eq!(read, text);
        drop(report);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
