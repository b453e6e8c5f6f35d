//! The cost model of `subgroups`: the sampling kernel's GPU time at the widths this device
//! delivers, fitted as a linear function of what its warps did (warp iterations, lane slots,
//! distinct lines read, rays), tested on runs left out of the fit (each run, and each width
//! in turn), then applied to the modelled warps of 4 to 64 lanes. Every figure it predicts
//! is marked modelled: it is this device's cost structure at a width it does not run, not a
//! measurement, and it cannot see what a GPU adds (latency hidden by other warps in flight,
//! its caches' sizes and lines).

use std::fmt::Write as _;

use crate::measure::fit::{held_out, HeldOut, LinearFit};

/// The model's terms, in the order of `features`, with the unit its coefficient is printed in
/// and that unit in ms.
const TERMS: [(&str, &str, f64); 5] = [("warp_iterations", "ns a warp iteration", 1e-6), ("lane_slots", "ns a lane slot", 1e-6), ("lines", "ns a line read", 1e-6), ("rays", "ns a ray", 1e-6), ("fixed", "ms an iteration", 1.0)];

/// The largest relative error on held-out runs the model is meant to stay within.
pub const HELD_OUT_GOAL: f64 = 0.15;

/// A row's terms per iteration: its warps' iterations and lane slots, the lines they read,
/// its rays, and 1; `None` where the row lacks a count (no lines modelled, say).
fn features(r: &serde_json::Value) -> Option<Vec<f64>> {
    let n = r["iterations"].as_f64().filter(|&n| n > 0.0)?;
    Some(vec![r["warp_iterations"].as_f64()? / n, r["slots"].as_f64()? / n, r["lines_per_iteration"].as_f64()?, r["rays"].as_f64()?, 1.0])
}

fn sample_mean(r: &serde_json::Value) -> Option<f64> {
    r["sample_ms"]["mean"].as_f64().filter(|&t| t > 0.0)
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
pub(super) fn cost_model(rows: &[serde_json::Value], report: &mut String) -> serde_json::Value {
    let is_modelled = |r: &serde_json::Value| r["modelled"] == true;
    let points: Vec<&serde_json::Value> = rows.iter().filter(|r| !is_modelled(r) && features(r).is_some() && sample_mean(r).is_some()).collect();
    let mut widths: Vec<u64> = points.iter().filter_map(|r| r["subgroup_size"].as_u64()).collect();
    widths.sort_unstable();
    widths.dedup();
    // At one width lane slots are that width times warp iterations: one term of the two.
    let used: Vec<usize> = (0..TERMS.len()).filter(|&k| widths.len() > 1 || TERMS[k].0 != "lane_slots").collect();
    let terms_of = |r: &serde_json::Value| features(r).map(|f| used.iter().map(|&k| f[k]).collect::<Vec<f64>>());
    let x: Vec<Vec<f64>> = points.iter().filter_map(|r| terms_of(r)).collect();
    let y: Vec<f64> = points.iter().filter_map(|r| sample_mean(r)).collect();
    let _ = writeln!(
        report,
        "\n### A cost model of the sampling kernel, and its prediction at 32 and 64 lanes (modelled)\n\nThe `sample` stage's mean GPU time an iteration in each run above, fitted by least squares of the relative errors (each run's within a share of its time) as a x warp iterations + b x lane slots + c x lines read + d x rays + e (the counts an iteration, at the width the run delivered: `model_warps` and `model_lines` of the same run, lines over the iterations it replayed). A warp iteration is one instruction stream's step whatever its width, a lane slot one lane of it (W slots a warp iteration), a line a distinct 64-byte line a warp's read touched (at one width lane slots are warp iterations times the width: one term)."
    );
    let Some(fit) = LinearFit::relative(&x, &y) else {
        let _ = writeln!(report, "\nNot fitted: {} runs with every count, too few or too alike to determine the {} terms.", points.len(), used.len());
        return serde_json::json!({"fitted": false, "points": points.len()});
    };
    let each = held_out(&x, &y, &(0..y.len()).collect::<Vec<_>>(), LinearFit::relative);
    let width_of: Vec<usize> = points.iter().map(|r| widths.iter().position(|&w| r["subgroup_size"].as_u64() == Some(w)).unwrap_or(0)).collect();
    let by_width = (widths.len() > 1).then(|| held_out(&x, &y, &width_of, LinearFit::relative)).flatten();
    let terms: Vec<String> = used.iter().zip(&fit.coefficients).map(|(&k, c)| format!("{:.4} {}", c / TERMS[k].2, TERMS[k].1)).collect();
    let _ = writeln!(report, "\nFitted to {} runs at {:?} lanes: {}; R² {:.3} on the runs it was fitted to.", y.len(), widths, terms.join(", "), fit.r2);
    if let Some(h) = &each {
        let _ = writeln!(report, "Each run predicted from a fit to all the others: {}.", held_words(h, &points));
    }
    if let Some(h) = &by_width {
        let per_width: Vec<String> = widths
            .iter()
            .enumerate()
            .map(|(k, w)| {
                let worst = (0..y.len()).filter(|&i| width_of[i] == k).map(|i| (h.predictions[i] - y[i]).abs() / y[i]).fold(0.0, f64::max);
                format!("{w} lanes from the others within {:.1}%", 100.0 * worst)
            })
            .collect();
        let _ = writeln!(report, "Each width predicted from a fit to the other widths only (the test closest to predicting a width not run): {}; {}.", held_words(h, &points), per_width.join(", "));
    }
    let goal = match (&each, &by_width) {
        (Some(e), b) if e.max_relative_error <= HELD_OUT_GOAL && b.as_ref().map_or(true, |b| b.max_relative_error <= HELD_OUT_GOAL) => format!("Held-out runs are predicted within {:.0}%.", 100.0 * HELD_OUT_GOAL),
        (Some(e), b) => format!(
            "The model misses the {:.0}% goal on held-out runs (worst {:.1}%{}): lavapipe's times carry the machine's noise (each point's sigma is in the table above) and a width's cost per lane is not linear in its vector width (128-bit vectors run 4 lanes an instruction, 256-bit 8, 512-bit two instructions of 8).",
            100.0 * HELD_OUT_GOAL,
            100.0 * e.max_relative_error,
            b.as_ref().map_or(String::new(), |b| format!(", {:.1}% by width", 100.0 * b.max_relative_error))
        ),
        (None, _) => "No held-out figure: a fit without some run is not determined.".to_string(),
    };
    let _ = writeln!(report, "{goal}");
    // The prediction at every modelled width, beside this device's measured time where it
    // delivers that width (the same data set, distribution and ratio).
    let _ = writeln!(
        report,
        "\nPredicted (modelled, not measured): this device's fitted costs applied to the warps a W-lane device would form. What the model cannot see: a GPU hides a line's latency behind other warps in flight, and its caches differ in size and line from this CPU's; the prediction is lavapipe's cost structure at a width lavapipe does not run.\n\n| data set | lanes | distribution | predicted sample ms (modelled) | predicted / coherent | measured here at this width |\n|---|---|---|---|---|---|"
    );
    let mut predictions = Vec::new();
    for r in rows.iter().filter(|r| is_modelled(r)) {
        let Some(predicted) = terms_of(r).map(|f| fit.predict(&f)) else { continue };
        let coherent = rows.iter().find(|o| is_modelled(o) && o["volume"] == r["volume"] && o["subgroup_size"] == r["subgroup_size"] && o["distribution"] == "coherent").and_then(terms_of).map(|f| fit.predict(&f));
        let measured = rows.iter().find(|n| !is_modelled(n) && n["volume"] == r["volume"] && n["distribution"] == r["distribution"] && n["subgroup_size"] == r["subgroup_size"] && n["ratio"] == r["ratio"]).and_then(sample_mean);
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
            "modelled": true, "predicted_sample_ms": predicted, "predicted_over_coherent": over, "measured_sample_ms": measured,
        }));
    }
    let coefficients: serde_json::Map<String, serde_json::Value> = used.iter().zip(&fit.coefficients).map(|(&k, c)| (format!("{}_ms", TERMS[k].0), serde_json::json!(c))).collect();
    // Each run: its time, the fit's value and what the fits without it (and without its width) predict.
    let runs: Vec<serde_json::Value> = (0..y.len())
        .map(|i| serde_json::json!({"run": name(points[i]), "sample_ms": y[i], "fitted_ms": fit.predict(&x[i]), "held_out_ms": each.as_ref().map(|h| h.predictions[i]), "width_held_out_ms": by_width.as_ref().map(|h| h.predictions[i])}))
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
        "predictions": predictions,
    })
}
