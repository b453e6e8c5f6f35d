//! Anatomy the right way up. A medical file states in which patient directions its voxel
//! axes run (NIfTI `sform`/`qform`, NRRD `space` and `space directions`); the renderer's world
//! has x to the right of the default view, y up and z toward the viewer. `Volume::oriented`
//! permutes and flips the voxel axes (the closest such turn of the stated directions; no
//! resampling) so that x runs to the patient's left, y to superior and z to anterior: the
//! default camera then shows a head upright, from the front and a little to the side, as
//! ParaView and 3D Slicer show it.

use super::{Volume, VoxelData};

/// The patient direction (RAS: x right, y anterior, z superior) of each voxel axis, as the
/// file states it: column i is the direction in which voxel index i grows.
pub type Directions = [[f64; 3]; 3];

/// Whether a file's stated orientation is honoured.
pub use crate::data::settings::Orientation;

/// The directions of a NIfTI-1 `sform` (rows `srow_x`, `srow_y`, `srow_z`, the fourth entry
/// an offset).
pub fn from_sform(srow: [[f32; 4]; 3]) -> Directions {
    [0, 1, 2].map(|i| [srow[0][i] as f64, srow[1][i] as f64, srow[2][i] as f64])
}

/// The directions of a NIfTI-1 `qform`: the quaternion (b, c, d) with a = sqrt(1 - b² - c² -
/// d²), the third axis negated when qfac (`pixdim[0]`) is -1.
pub fn from_qform(b: f32, c: f32, d: f32, qfac: f32) -> Directions {
    let (b, c, d) = (b as f64, c as f64, d as f64);
    let a = (1.0 - b * b - c * c - d * d).max(0.0).sqrt();
    let r = [
        [a * a + b * b - c * c - d * d, 2.0 * (b * c - a * d), 2.0 * (b * d + a * c)],
        [2.0 * (b * c + a * d), a * a + c * c - b * b - d * d, 2.0 * (c * d - a * b)],
        [2.0 * (b * d - a * c), 2.0 * (c * d + a * b), a * a + d * d - c * c - b * b],
    ];
    let q = if qfac < 0.0 { -1.0 } else { 1.0 };
    [[r[0][0], r[1][0], r[2][0]], [r[0][1], r[1][1], r[2][1]], [q * r[0][2], q * r[1][2], q * r[2][2]]]
}

/// The directions of NRRD `space directions` vectors in a named `space`, turned into RAS.
pub fn from_nrrd(space: &str, vectors: &[[f64; 3]]) -> Option<Directions> {
    let signs = match space {
        "right-anterior-superior" | "RAS" => [1.0, 1.0, 1.0],
        "left-anterior-superior" | "LAS" => [-1.0, 1.0, 1.0],
        "left-posterior-superior" | "LPS" => [-1.0, -1.0, 1.0],
        _ => return None,
    };
    match vectors {
        [a, b, c] => Some([*a, *b, *c].map(|v| [v[0] * signs[0], v[1] * signs[1], v[2] * signs[2]])),
        _ => None,
    }
}

/// For each world axis (x: left, y: superior, z: anterior), the voxel axis that runs closest
/// to it and whether it runs the other way; `None` when two voxel axes point the same way.
pub fn closest_turn(directions: &Directions) -> Option<([usize; 3], [bool; 3])> {
    // World axis t lies along RAS axis k with sign s: left = -R, superior = +S, anterior = +A.
    let world = [(0usize, -1.0), (2, 1.0), (1, 1.0)];
    let mut voxel_axis = [usize::MAX; 3];
    let mut flip = [false; 3];
    for (i, d) in directions.iter().enumerate() {
        let (k, _) = d.iter().enumerate().map(|(k, v)| (k, v.abs())).max_by(|a, b| a.1.total_cmp(&b.1))?;
        if !(d[k].abs() > 0.0) {
            return None;
        }
        let t = world.iter().position(|&(axis, _)| axis == k)?;
        if voxel_axis[t] != usize::MAX {
            return None;
        }
        voxel_axis[t] = i;
        flip[t] = d[k] * world[t].1 < 0.0;
    }
    Some((voxel_axis, flip))
}

impl Volume {
    /// The volume turned anatomically (see the module) when `orientation` asks for it and the
    /// file stated its directions; as stored otherwise. A warning says what was done.
    pub fn oriented(self, orientation: Orientation) -> Volume {
        let Some(directions) = self.directions else { return self };
        if orientation == Orientation::AsStored {
            return self;
        }
        let Some((axis, flip)) = closest_turn(&directions) else {
            let mut volume = self;
            volume.warnings.push(format!("{}: the stated orientation has two axes in one direction; shown as stored", volume.name));
            return volume;
        };
        if axis == [0, 1, 2] && flip == [false; 3] {
            return self;
        }
        let dims = axis.map(|i| self.dims[i]);
        let spacing = axis.map(|i| self.spacing[i]);
        let source = self.dims;
        // The source index of output voxel u: coordinate u[t] along source axis axis[t].
        let index_of = |u: [u32; 3]| {
            let mut s = [0u32; 3];
            for t in 0..3 {
                s[axis[t]] = if flip[t] { dims[t] - 1 - u[t] } else { u[t] };
            }
            (s[2] as usize * source[1] as usize + s[1] as usize) * source[0] as usize + s[0] as usize
        };
        fn turn<T: Copy>(values: &[T], dims: [u32; 3], index_of: impl Fn([u32; 3]) -> usize) -> Vec<T> {
            let mut out = Vec::with_capacity(values.len());
            for z in 0..dims[2] {
                for y in 0..dims[1] {
                    for x in 0..dims[0] {
                        out.push(values[index_of([x, y, z])]);
                    }
                }
            }
            out
        }
        let data = match &self.data {
            VoxelData::U8(v) => VoxelData::U8(turn(&v[..], dims, index_of).into()),
            VoxelData::U16(v) => VoxelData::U16(turn(&v[..], dims, index_of).into()),
            VoxelData::F32(v) => VoxelData::F32(turn(v, dims, index_of)),
        };
        let names = ["x", "y", "z"];
        let described: Vec<String> = (0..3).map(|t| format!("{}{}", if flip[t] { "-" } else { "" }, names[axis[t]])).collect();
        let mut warnings = self.warnings;
        warnings.push(format!("{}: turned to the anatomical view (left, superior, anterior = stored {}); --orientation as-stored shows it as stored", self.name, described.join(", ")));
        Volume { dims, spacing, data, directions: Some(canonical()), warnings, ..self }
    }
}

/// The directions of a volume turned anatomically: x left, y superior, z anterior, in RAS.
fn canonical() -> Directions {
    [[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn volume(dims: [u32; 3], directions: Directions) -> Volume {
        let n = (dims[0] * dims[1] * dims[2]) as usize;
        let mut v = Volume::new("t", dims, [1.0, 2.0, 3.0], VoxelData::U16((0..n as u16).collect()), |x| x).unwrap();
        v.directions = Some(directions);
        v
    }

    #[test]
    fn a_ras_volume_is_turned_to_left_superior_anterior() {
        // Stored x right, y anterior, z superior (an MNI template): x is flipped, y and z swap.
        let v = volume([2, 3, 4], [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).oriented(Orientation::Anatomical);
        assert_eq!(v.dims, [2, 4, 3]);
        assert_eq!(v.spacing, [1.0, 3.0, 2.0]);
        // Output (x, y, z) is source (1 - x, z, y): output (0, 0, 0) is source (1, 0, 0) = 1.
        let value = |x: u32, y: u32, z: u32| match &v.data {
            VoxelData::U16(d) => d[((z * 4 + y) * 2 + x) as usize],
            _ => unreachable!(),
        };
        assert_eq!(value(0, 0, 0), 1);
        // Output (0, 3, 2) is source (1, 2, 3) = (3 * 3 + 2) * 2 + 1.
        assert_eq!(value(0, 3, 2), 23);
        assert_eq!(v.directions, Some(canonical()));
        assert!(v.warnings.iter().any(|w| w.contains("anatomical")));
    }

    #[test]
    fn a_volume_stored_anatomically_or_asked_as_stored_is_unchanged() {
        let stored = volume([2, 3, 4], canonical());
        assert_eq!(stored.clone().oriented(Orientation::Anatomical).data, stored.data);
        let ras = volume([2, 3, 4], [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        let kept = ras.clone().oriented(Orientation::AsStored);
        assert_eq!((kept.dims, kept.data), (ras.dims, ras.data));
        // Two axes one way: shown as stored, with a warning.
        let odd = volume([2, 3, 4], [[1.0, 0.0, 0.0], [1.0, 0.1, 0.0], [0.0, 0.0, 1.0]]).oriented(Orientation::Anatomical);
        assert_eq!(odd.dims, [2, 3, 4]);
        assert!(odd.warnings.iter().any(|w| w.contains("as stored")));
    }

    #[test]
    fn qform_and_sform_agree_on_a_real_header() {
        // KmeansTest_T1UCharRaw.nii.gz: qform (b, c, d) = (0, 0.7071, 0.7071), qfac 1; sform
        // columns (-2, 0, 0), (0, 0, 2), (0, 3, 0).
        let q = from_qform(0.0, std::f32::consts::FRAC_1_SQRT_2, std::f32::consts::FRAC_1_SQRT_2, 1.0);
        let s = from_sform([[-2.0, 0.0, 0.0, 0.0], [0.0, 0.0, 3.0, -254.0], [0.0, 2.0, 0.0, 0.0]]);
        for i in 0..3 {
            let norm = s[i].iter().map(|v| v * v).sum::<f64>().sqrt();
            for k in 0..3 {
                // (0.7071 in f32: a = sqrt(1 - b² - c² - d²) is about 3e-4, not 0.)
                assert!((q[i][k] - s[i][k] / norm).abs() < 1e-3, "axis {i}: {:?} against {:?}", q[i], s[i]);
            }
        }
        assert_eq!(closest_turn(&s), Some(([0, 1, 2], [false; 3])), "already left, superior, anterior");
        // LPS (ITK, Slicer) into RAS.
        assert_eq!(from_nrrd("left-posterior-superior", &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).unwrap()[0], [-1.0, 0.0, 0.0]);
    }
}
