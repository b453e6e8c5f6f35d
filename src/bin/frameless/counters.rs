//! `frameless counters`: the counter gate's scenes counted on this device against the
//! checked-in baseline, what moved printed; `--record` writes the baseline again.

use std::path::PathBuf;

use anyhow::{bail, Context as _};
use clap::Args;

use frameless::app::counters::{self, Baseline};

use crate::common::*;

#[derive(Args)]
pub(crate) struct CountersArgs {
    /// The baseline file.
    #[arg(long, default_value = "tests/counters/baseline.json")]
    baseline: PathBuf,
    /// Write this device's counts as the new baseline (after printing what changed).
    #[arg(long)]
    record: bool,
}

pub(crate) fn counters(args: &CountersArgs) -> anyhow::Result<()> {
    let ctx = open_context()?;
    let then: Option<Baseline> = match std::fs::read_to_string(&args.baseline) {
        Ok(text) => Some(serde_json::from_str(&text).with_context(|| format!("{}: not a counter baseline", args.baseline.display()))?),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && args.record => None,
        Err(e) => return Err(anyhow::Error::new(e).context(format!("{} (--record writes one)", args.baseline.display()))),
    };
    let now = counters::record(&ctx)?;
    let tolerance = then.as_ref().map_or(0.0, |b| counters::tolerance(b, &ctx));
    let mut moved = Vec::new();
    say!("{:<24} {:>12} {:>16} {:>8} {:>10} {:>10} {:>10}  ({} iterations, {}-lane modelled warps, on {})", "scene", "steps", "warp iterations", "warps", "spread", "lines", "requests", now.iterations, now.lanes, now.device);
    for (name, counts) in &now.scenes {
        say!("{name:<24} {:>12} {:>16} {:>8} {:>10} {:>10} {:>10}", counts.steps, counts.warp_iterations, counts.warps, counts.spread, counts.lines, counts.requests);
        match then.as_ref().and_then(|b| b.scenes.get(name)) {
            Some(before) => moved.extend(counters::moved(name, before, counts, tolerance)),
            None => moved.push(format!("{name}: not in the baseline")),
        }
    }
    if let Some(then) = &then {
        for name in then.scenes.keys().filter(|n| !now.scenes.contains_key(*n)) {
            moved.push(format!("{name}: in the baseline, no longer counted"));
        }
        if (then.lanes, then.iterations) != (now.lanes, now.iterations) {
            moved.push(format!("the gate changed: {} lanes x {} iterations, the baseline {} x {}", now.lanes, now.iterations, then.lanes, then.iterations));
        }
    }
    for line in &moved {
        say!("moved: {line}");
    }
    if args.record {
        if let Some(parent) = args.baseline.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(&args.baseline, serde_json::to_string_pretty(&now)? + "\n").with_context(|| format!("writing {}", args.baseline.display()))?;
        say!("recorded {}", args.baseline.display());
        return Ok(());
    }
    if !moved.is_empty() {
        bail!("{} count(s) moved past the tolerance ({}) against {}: a change in the sampler's work; `frameless counters --record` accepts it", moved.len(), if tolerance == 0.0 { "exact on the baseline's device".to_string() } else { format!("{:.0}% on another device", tolerance * 100.0) }, args.baseline.display());
    }
    say!("every count within the tolerance of {}", args.baseline.display());
    Ok(())
}
