//! The cost model of `subgroups`: the sampling kernel's GPU time at the widths this device
//! delivers, fitted as a linear function of what its warps did (warp iterations, lane slots,
//! distinct lines read, rays), tested on runs left out of the fit (each run, and each width
//! in turn), then applied to the modelled warps of 4 to 64 lanes. Every figure it predicts
//! is marked modelled: it is this device's cost structure at a width it does not run, not a
//! measurement, and it cannot see what a GPU adds (latency hidden by other warps in flight,
//! its caches' sizes and lines).

use std::fmt::Write as _;

use crate::measure::fit::{held_out, HeldOut, LinearFit};

/// The model's terms: vector instructions (warp iterations times the vector instructions a
/// warp iteration takes at the device's native width), a lane slot of each data set (what a
/// lane's step does differs with the data set: shading, the transfer function, skipping), the
/// lines read, rays and a fixed cost.
struct Terms {
    /// The width the device runs without being asked (lavapipe: its vector of 256 bits, 8
    /// lanes; a wider subgroup takes W / native instructions a step).
    native: f64,
    volumes: Vec<String>,
    /// Whether the vector instructions are a term: at one width they are a multiple of the
    /// lane slots.
    instructions: bool,
}

impl Terms {
    /// The terms' names with the unit each coefficient is printed in, and that unit in ms.
    fn names(&self) -> Vec<(String, String, f64)> {
        let mut names = Vec::new();
        if self.instructions {
            names.push(("vector_instructions".to_string(), "ns a vector instruction".to_string(), 1e-6));
        }
        names.extend(self.volumes.iter().map(|v| (format!("lane_slots_{v}"), format!("ns a lane slot of {v}"), 1e-6)));
        names.extend([("lines".to_string(), "ns a line read".to_string(), 1e-6), ("rays".to_string(), "ns a ray".to_string(), 1e-6), ("fixed".to_string(), "ms an iteration".to_string(), 1.0)]);
        names
    }

    /// A row's terms per iteration; `None` where the row lacks a count (no lines modelled, say)
    /// or is of another data set.
    fn of(&self, r: &serde_json::Value) -> Option<Vec<f64>> {
        let n = r["iterations"].as_f64().filter(|&n| n > 0.0)?;
        let lanes = r["subgroup_size"].as_f64()?;
        let slots = r["slots"].as_f64()? / n;
        let volume = self.volumes.iter().position(|v| r["volume"].as_str() == Some(v))?;
        let mut terms = Vec::new();
        if self.instructions {
            terms.push(r["warp_iterations"].as_f64()? / n * (lanes / self.native).max(1.0));
        }
        terms.extend((0..self.volumes.len()).map(|k| if k == volume { slots } else { 0.0 }));
        terms.extend([r["lines_per_iteration"].as_f64()?, r["rays"].as_f64()?, 1.0]);
        Some(terms)
    }
}

/// The largest relative error on held-out runs the model is meant to stay within.
pub const HELD_OUT_GOAL: f64 = 0.15;

/// The time fitted: the sample stage's fastest iteration of the run, the one least disturbed
/// by what else the shared CPU did (the counts are the run's means; its scene is static, so
/// each iteration does about the same work).
fn sample_time(r: &serde_json::Value) -> Option<f64> {
    r["sample_ms"]["min"].as_f64().filter(|&t| t > 0.0)
}

/// A row as the report names it.
fn name(r: &serde_json::Value) -> String {
    format!("{} {} lanes ratio {} {}", r["volume"].as_str().unwrap_or(""), r["subgroup_size"], r["ratio"], r["distribution"].as_str().unwrap_or(""))
}

/// Held-out figures as JSON and as a report's words.
fn held_json(h: &HeldOut, points: &[&serde_json::Value]) -> serde_json::Value {
    serde_json::json!({"r2": h.r2, "max_relative_error": h.max_relative_error, "worst": name(points[h.worst]), "within_goal": h.max_relative_error <= HELD_OUT_GOAL})
}

fn held_words(h: &HeldOut, points: &[&serde_json::Value]) -> String {
    format!("R² {:.3}, the largest relative error {:.1}% ({})", h.r2, 100.0 * h.max_relative_error, name(points[h.worst]))
}

/// Fits the natively timed rows of `rows`, writes the model's section to `report` and returns
/// its JSON (`subgroups.cost_model`).
pub(super) fn cost_model(rows: &[serde_json::Value], native: u32, report: &mut String) -> serde_json::Value {
    let is_modelled = |r: &serde_json::Value| r["modelled"] == true;
    let timed: Vec<&serde_json::Value> = rows.iter().filter(|r| !is_modelled(r) && sample_time(r).is_some()).collect();
    let mut widths: Vec<u64> = timed.iter().filter_map(|r| r["subgroup_size"].as_u64()).collect();
    widths.sort_unstable();
    widths.dedup();
    let volumes: Vec<String> = timed.iter().filter_map(|r| r["volume"].as_str().map(String::from)).fold(Vec::new(), |mut all, v| {
        if !all.contains(&v) {
            all.push(v);
        }
        all
    });
    let terms = Terms { native: native.max(1) as f64, volumes, instructions: widths.len() > 1 };
    let points: Vec<&serde_json::Value> = timed.into_iter().filter(|r| terms.of(r).is_some()).collect();
    let x: Vec<Vec<f64>> = points.iter().filter_map(|r| terms.of(r)).collect();
    let y: Vec<f64> = points.iter().filter_map(|r| sample_time(r)).collect();
    let _ = writeln!(
        report,
        "\n### A cost model of the sampling kernel, and its prediction at 32 and 64 lanes (modelled)\n\nThe `sample` stage's GPU time an iteration in each run above (its fastest iteration, the least disturbed by the shared CPU), fitted by least squares of the relative errors (each run's within a share of its time) as a x vector instructions + b_v x lane slots of data set v + c x lines read + d x rays + e, the counts an iteration at the width the run delivered (`model_warps` and `model_lines` of the same run, lines over the iterations it replayed). A vector instruction: a warp iteration (one step of the slowest lane of a warp) takes W / {native} of them where W is wider than the {native} lanes this device runs without being asked (its native vector; at one width this term is left out, a multiple of the lane slots); a lane slot: one lane of a warp iteration, whose cost differs with what a step does on the data set; a line: a distinct 64-byte line a warp's read touched."
    );
    let Some(fit) = LinearFit::relative(&x, &y) else {
        let _ = writeln!(report, "\nNot fitted: {} runs with every count, too few or too alike to determine the {} terms.", points.len(), terms.names().len());
        return serde_json::json!({"fitted": false, "points": points.len()});
    };
    let each = held_out(&x, &y, &(0..y.len()).collect::<Vec<_>>(), LinearFit::relative);
    let width_of: Vec<usize> = points.iter().map(|r| widths.iter().position(|&w| r["subgroup_size"].as_u64() == Some(w)).unwrap_or(0)).collect();
    let by_width = (widths.len() > 1).then(|| held_out(&x, &y, &width_of, LinearFit::relative)).flatten();
    let names = terms.names();
    let printed: Vec<String> = names.iter().zip(&fit.coefficients).map(|((_, unit, ms), c)| format!("{:.4} {unit}", c / ms)).collect();
    let _ = writeln!(report, "\nFitted to {} runs at {:?} lanes: {}; R² {:.3} on the runs it was fitted to.", y.len(), widths, printed.join(", "), fit.r2);
    if let Some(h) = &each {
        let _ = writeln!(report, "Each run predicted from a fit to all the others: {}.", held_words(h, &points));
    }
    if let Some(h) = &by_width {
        let per_width: Vec<String> = widths
            .iter()
            .enumerate()
            .map(|(k, w)| {
                let errors: Vec<f64> = (0..y.len()).filter(|&i| width_of[i] == k).filter_map(|i| h.predictions[i].map(|p| (p - y[i]).abs() / y[i])).collect();
                match errors.iter().copied().reduce(f64::max) {
                    Some(worst) => format!("{w} lanes from the others within {:.1}%", 100.0 * worst),
                    None => format!("{w} lanes not determined by the others (their terms cannot be told apart without it)"),
                }
            })
            .collect();
        let _ = writeln!(report, "Each width predicted from a fit to the other widths only (the test closest to predicting a width not run): {}; {}.", held_words(h, &points), per_width.join(", "));
    }
    let goal = match (&each, &by_width) {
        (Some(e), b) if e.max_relative_error <= HELD_OUT_GOAL && b.as_ref().map_or(true, |b| b.max_relative_error <= HELD_OUT_GOAL) => format!("Held-out runs are predicted within {:.0}%.", 100.0 * HELD_OUT_GOAL),
        (Some(e), b) => format!(
            "The model misses the {:.0}% goal on held-out runs (worst {:.1}%{}). Why, as far as the runs show: their own spread (sigma over mean up to {:.0}%, the shared CPU's noise), and costs the linear terms do not hold: a coefficient below zero is a term standing in for another.",
            100.0 * HELD_OUT_GOAL,
            100.0 * e.max_relative_error,
            b.as_ref().map_or(String::new(), |b| format!(", {:.1}% by width", 100.0 * b.max_relative_error)),
            100.0 * points.iter().filter_map(|r| Some(r["sample_ms"]["sigma"].as_f64()? / r["sample_ms"]["mean"].as_f64().filter(|&m| m > 0.0)?)).fold(0.0, f64::max)
        ),
        (None, _) => "No held-out figure: a fit without some run is not determined.".to_string(),
    };
    let _ = writeln!(report, "{goal}");
    // The prediction at every modelled width, beside this device's measured time where it
    // delivers that width (the same data set, distribution and ratio).
    let _ = writeln!(
        report,
        "\nPredicted (modelled, not measured): this device's fitted costs applied to the warps a W-lane device would form. What the model cannot see: a GPU hides a line's latency behind other warps in flight, and its caches differ in size and line from this CPU's; the prediction is lavapipe's cost structure at a width lavapipe does not run.\n\n| data set | lanes | distribution | predicted sample ms (modelled) | predicted / coherent | measured here at this width (min) |\n|---|---|---|---|---|---|"
    );
    let mut predictions = Vec::new();
    for r in rows.iter().filter(|r| is_modelled(r)) {
        let Some(predicted) = terms.of(r).map(|f| fit.predict(&f)) else { continue };
        let coherent = rows.iter().find(|o| is_modelled(o) && o["volume"] == r["volume"] && o["subgroup_size"] == r["subgroup_size"] && o["distribution"] == "coherent").and_then(|o| terms.of(o)).map(|f| fit.predict(&f));
        let measured = rows.iter().find(|n| !is_modelled(n) && n["volume"] == r["volume"] && n["distribution"] == r["distribution"] && n["subgroup_size"] == r["subgroup_size"] && n["ratio"] == r["ratio"]).and_then(sample_time);
        let over = coherent.map(|c| predicted / c);
        let _ = writeln!(
            report,
            "| {} | {} | {} | {predicted:.2} | {} | {} |",
            r["volume"].as_str().unwrap_or(""),
            r["subgroup_size"],
            r["distribution"].as_str().unwrap_or(""),
            over.map_or("-".to_string(), |o| format!("{o:.2}")),
            measured.map_or("-".to_string(), |m| format!("{m:.2}"))
        );
        predictions.push(serde_json::json!({
            "volume": r["volume"], "distribution": r["distribution"], "subgroup_size": r["subgroup_size"], "ratio": r["ratio"],
            "modelled": true, "predicted_sample_ms": predicted, "predicted_over_coherent": over, "measured_sample_min_ms": measured,
        }));
    }
    let coefficients: serde_json::Map<String, serde_json::Value> = names.iter().zip(&fit.coefficients).map(|((term, _, _), c)| (format!("{term}_ms"), serde_json::json!(c))).collect();
    // Each run: its time, the fit's value and what the fits without it (and without its width) predict.
    let runs: Vec<serde_json::Value> = (0..y.len())
        .map(|i| serde_json::json!({"run": name(points[i]), "sample_min_ms": y[i], "fitted_ms": fit.predict(&x[i]), "held_out_ms": each.as_ref().map(|h| h.predictions[i]), "width_held_out_ms": by_width.as_ref().map(|h| h.predictions[i])}))
        .collect();
    serde_json::json!({
        "fitted": true,
        "points": y.len(),
        "runs": runs,
        "widths": widths,
        "coefficients": coefficients,
        "r2": fit.r2,
        "leave_one_out": each.as_ref().map(|h| held_json(h, &points)),
        "leave_one_width_out": by_width.as_ref().map(|h| held_json(h, &points)),
        "held_out_goal": HELD_OUT_GOAL,
        "native_lanes": native,
        "fitted_time": "sample stage, fastest iteration of each run (ms)",
        "predictions": predictions,
    })
}
