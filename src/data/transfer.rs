//! Transfer functions: a 1-D RGBA lookup table from named presets or from ParaView's
//! colour-map JSON export, with opacity corrected for the ray step.

use std::path::Path;

/// What a user can get wrong about a transfer function.
#[derive(Debug, thiserror::Error)]
pub enum TransferError {
    /// Neither a preset nor a file.
    #[error("unknown transfer function '{0}': use a preset ({presets}) or a ParaView .json colour map", presets = PRESETS.join(", "))]
    Unknown(String),
    /// A file that cannot be read as a ParaView colour map.
    #[error("{path}: {problem}")]
    File {
        /// The file.
        path: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// Names of the built-in presets.
pub const PRESETS: [&str; 8] = ["grayscale", "bone", "mri", "fire", "cool-warm", "shell", "opaque", "transparent"];

/// Where the control points' x values live.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Domain {
    /// x in [0, 1] across the volume's value range.
    Normalised,
    /// x in the volume's source units (ParaView maps).
    Source,
}

/// Piecewise-linear colour and opacity. Opacity is per voxel length of ray.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    /// Its name (the preset's, or the map's).
    pub name: String,
    /// Colour control points (x, RGB), x ascending.
    pub colour: Vec<(f64, [f64; 3])>,
    /// Opacity control points (x, opacity per voxel length), x ascending.
    pub opacity: Vec<(f64, f64)>,
    /// Where the points' x values live.
    pub domain: Domain,
}

fn piecewise<const N: usize>(points: &[(f64, [f64; N])], x: f64) -> [f64; N] {
    match points {
        [] => [0.0; N],
        [only] => only.1,
        _ => {
            if x <= points[0].0 {
                return points[0].1;
            }
            for pair in points.windows(2) {
                let ((x0, v0), (x1, v1)) = (pair[0], pair[1]);
                if x <= x1 {
                    let t = if x1 > x0 { (x - x0) / (x1 - x0) } else { 1.0 };
                    return std::array::from_fn(|i| v0[i] + t * (v1[i] - v0[i]));
                }
            }
            points[points.len() - 1].1
        }
    }
}

impl TransferFunction {
    /// A preset by name.
    pub fn preset(name: &str) -> Result<TransferFunction, TransferError> {
        let (colour, opacity): (Vec<(f64, [f64; 3])>, Vec<(f64, f64)>) = match name {
            "grayscale" => (vec![(0.0, [0.0; 3]), (1.0, [1.0; 3])], vec![(0.0, 0.0), (0.1, 0.0), (1.0, 0.6)]),
            "bone" => (
                vec![(0.0, [0.0; 3]), (0.3, [0.9, 0.55, 0.4]), (0.6, [1.0, 0.95, 0.85]), (1.0, [1.0; 3])],
                vec![(0.0, 0.0), (0.12, 0.0), (0.2, 0.03), (0.45, 0.05), (0.6, 0.6), (1.0, 0.9)],
            ),
            "mri" => (
                vec![(0.0, [0.0; 3]), (0.25, [0.75, 0.45, 0.35]), (0.55, [0.95, 0.85, 0.75]), (1.0, [1.0; 3])],
                vec![(0.0, 0.0), (0.15, 0.0), (0.3, 0.04), (0.6, 0.25), (1.0, 0.7)],
            ),
            "fire" => (
                vec![(0.0, [0.0; 3]), (0.35, [0.8, 0.1, 0.0]), (0.7, [1.0, 0.75, 0.1]), (1.0, [1.0, 1.0, 0.9])],
                vec![(0.0, 0.0), (0.05, 0.0), (0.5, 0.15), (1.0, 0.8)],
            ),
            "cool-warm" => (
                vec![(0.0, [0.23, 0.3, 0.75]), (0.5, [0.87, 0.87, 0.87]), (1.0, [0.71, 0.02, 0.15])],
                vec![(0.0, 0.0), (0.1, 0.0), (1.0, 0.5)],
            ),
            // A thin shell where the value crosses the middle of its range (an iso-surface's
            // look): the transfer function with the detail between samples that pre-integrated
            // classification is for.
            "shell" => (vec![(0.0, [0.95, 0.8, 0.65])], vec![(0.0, 0.0), (0.47, 0.0), (0.5, 0.6), (0.53, 0.0), (1.0, 0.0)]),
            "opaque" => (vec![(0.0, [1.0; 3])], vec![(0.0, 1.0)]),
            "transparent" => (vec![(0.0, [1.0; 3])], vec![(0.0, 0.0)]),
            _ => return Err(TransferError::Unknown(name.into())),
        };
        Ok(TransferFunction { name: name.into(), colour, opacity, domain: Domain::Normalised })
    }

    /// A preset name, or a path to a ParaView colour-map JSON file.
    pub fn from_spec(spec: &str) -> Result<TransferFunction, TransferError> {
        if PRESETS.contains(&spec) {
            return TransferFunction::preset(spec);
        }
        let path = Path::new(spec);
        if path.extension().is_some_and(|e| e == "json") || path.exists() {
            return TransferFunction::from_paraview(path);
        }
        Err(TransferError::Unknown(spec.into()))
    }

    /// Reads ParaView's "Export colour map" JSON: a list of maps (the first is used) or one
    /// map, with `RGBPoints` (x, r, g, b)* and optional `Points` (x, opacity, mid, sharpness)*.
    pub fn from_paraview(path: &Path) -> Result<TransferFunction, TransferError> {
        let err = |problem: String| TransferError::File { path: path.display().to_string(), problem };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| err(format!("not valid JSON: {e}")))?;
        let map = match &json {
            serde_json::Value::Array(maps) => maps.first().ok_or_else(|| err("the list of colour maps is empty".into()))?,
            other => other,
        };
        let numbers = |key: &str, stride: usize| -> Result<Option<Vec<f64>>, TransferError> {
            let Some(value) = map.get(key) else { return Ok(None) };
            let list = value.as_array().ok_or_else(|| err(format!("{key} must be a list of numbers")))?;
            let values: Option<Vec<f64>> = list.iter().map(|v| v.as_f64().filter(|f| f.is_finite())).collect();
            let values = values.ok_or_else(|| err(format!("{key} must hold only finite numbers")))?;
            if values.is_empty() || values.len() % stride != 0 {
                return Err(err(format!("{key} must hold a multiple of {stride} numbers, it has {}", values.len())));
            }
            Ok(Some(values))
        };
        let rgb = numbers("RGBPoints", 4)?.ok_or_else(|| err("no RGBPoints".into()))?;
        let mut colour: Vec<(f64, [f64; 3])> = rgb.chunks_exact(4).map(|c| (c[0], [c[1], c[2], c[3]].map(|v| v.clamp(0.0, 1.0)))).collect();
        let mut opacity: Vec<(f64, f64)> = match numbers("Points", 4)? {
            Some(points) => points.chunks_exact(4).map(|c| (c[0], c[1].clamp(0.0, 1.0))).collect(),
            // No opacity in the file: a linear ramp over the colour map's range.
            None => vec![(colour[0].0, 0.0), (colour[colour.len() - 1].0, 1.0)],
        };
        colour.sort_by(|a, b| a.0.total_cmp(&b.0));
        opacity.sort_by(|a, b| a.0.total_cmp(&b.0));
        let name = map.get("Name").and_then(|n| n.as_str()).unwrap_or("paraview").to_string();
        Ok(TransferFunction { name, colour, opacity, domain: Domain::Source })
    }

    /// The lookup table over the volume's value range: `entries` RGBA entries, colour not
    /// premultiplied, alpha corrected for a step of `step_voxels`: 1 - (1 - a)^step.
    /// `source_range` maps [0, 1] to source units for ParaView maps.
    pub fn lut(&self, entries: usize, step_voxels: f64, source_range: (f64, f64)) -> Vec<[f32; 4]> {
        let entries = entries.max(2);
        let opacity: Vec<(f64, [f64; 1])> = self.opacity.iter().map(|&(x, a)| (x, [a])).collect();
        (0..entries)
            .map(|i| {
                let u = i as f64 / (entries - 1) as f64;
                let x = match self.domain {
                    Domain::Normalised => u,
                    Domain::Source => source_range.0 + u * (source_range.1 - source_range.0),
                };
                let [r, g, b] = piecewise(&self.colour, x);
                let a = piecewise(&opacity, x)[0].clamp(0.0, 1.0);
                let corrected = if a >= 1.0 { 1.0 } else { 1.0 - (1.0 - a).powf(step_voxels) };
                [r as f32, g as f32, b as f32, corrected as f32]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opacity_correction_composes() {
        // Two half steps must be as opaque as one whole step.
        let tf = TransferFunction::preset("grayscale").unwrap();
        let whole = tf.lut(256, 1.0, (0.0, 1.0));
        let half = tf.lut(256, 0.5, (0.0, 1.0));
        for (w, h) in whole.iter().zip(&half) {
            let two_halves = 1.0 - (1.0 - h[3] as f64).powi(2);
            assert!((two_halves - w[3] as f64).abs() < 1e-6);
        }
    }

    #[test]
    fn every_preset_builds_finite_tables() {
        for name in PRESETS {
            let lut = TransferFunction::preset(name).unwrap().lut(256, 0.01, (0.0, 1.0));
            assert!(lut.iter().flatten().all(|v| v.is_finite() && (0.0..=1.0).contains(v)), "{name}");
        }
    }

    #[test]
    fn paraview_export_maps_data_units_onto_the_value_range() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/paraview-bone.json");
        let tf = TransferFunction::from_spec(path).unwrap();
        assert_eq!(tf.domain, Domain::Source);
        assert_eq!(tf.name, "bone (ParaView export)");
        // Over a 0..255 source range the entry at data value 160 has the file's colour.
        let lut = tf.lut(256, 1.0, (0.0, 255.0));
        assert!((lut[160][0] - 1.0).abs() < 1e-6 && (lut[160][2] - 0.85).abs() < 1e-6);
        assert!((lut[160][3] - 0.6).abs() < 1e-6);
        assert_eq!(lut[30][3], 0.0);
    }
}
