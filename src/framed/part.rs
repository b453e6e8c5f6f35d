//! A part of a volume that one of several renderers casts its rays through (sort-last,
//! `distributed`): the box of the whole volume's voxels it owns and where its own, smaller
//! volume (the box and a halo) lies in the whole. The march of such a renderer (CLIPPED)
//! takes only the lattice points inside its box, in the whole volume's frame, so the parts'
//! images composited in visibility order are the whole volume's image.

use crate::data::volume::Volume;

/// One part of a whole volume, in the whole volume's voxel coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Part {
    /// The whole volume's voxels along x, y, z.
    pub whole_dims: [u32; 3],
    /// The voxels the part owns: `min` ..= `max` - 1 along each axis (its box is [min, max]).
    pub min: [u32; 3],
    /// See `min`.
    pub max: [u32; 3],
    /// The whole volume's voxel that is the part's volume's voxel (0, 0, 0): `min` less the
    /// halo, at least 0.
    pub origin: [u32; 3],
    /// The part's volume's voxels: the box and the halo on each side, within the whole.
    pub dims: [u32; 3],
}

impl Part {
    /// The part of a volume of `whole_dims` that owns the box [min, max] with `halo` voxels
    /// around it (what trilinear lookups at its faces read: 1, and 2 with gradient shading),
    /// refused where the box is empty or leaves the volume.
    pub fn new(whole_dims: [u32; 3], min: [u32; 3], max: [u32; 3], halo: u32) -> Result<Part, String> {
        if (0..3).any(|a| min[a] >= max[a] || max[a] > whole_dims[a]) {
            return Err(format!("part {min:?}..{max:?} is empty or leaves the volume of {whole_dims:?} voxels"));
        }
        let origin = [0, 1, 2].map(|a| min[a].saturating_sub(halo));
        let dims = [0, 1, 2].map(|a| (max[a] + halo).min(whole_dims[a]) - origin[a]);
        Ok(Part { whole_dims, min, max, origin, dims })
    }

    /// The halo trilinear lookups at the box's faces need: one voxel, two with gradient
    /// shading (central differences one voxel out, each a trilinear lookup).
    pub fn halo(shading: bool) -> u32 {
        if shading { 2 } else { 1 }
    }

    /// Voxels the part's volume holds.
    pub fn voxels(&self) -> u64 {
        self.dims.iter().map(|&d| d as u64).product()
    }

    /// The part's volume cut from `whole` (its voxels copied; a mapped file is read only where
    /// the part lies), with the whole's value ranges, so it classifies its values as the whole
    /// does. `whole` must have the part's `whole_dims`.
    pub fn cut(&self, whole: &Volume) -> Result<Volume, String> {
        if whole.dims != self.whole_dims {
            return Err(format!("part of a volume of {:?} voxels cut from one of {:?}", self.whole_dims, whole.dims));
        }
        let [ox, oy, oz] = self.origin.map(|o| o as usize);
        let [w, h, d] = self.dims.map(|n| n as usize);
        let rows = move || (0..d).flat_map(move |z| (0..h).map(move |y| (z + oz, y + oy))).map(move |(z, y)| whole.index(ox as u32, y as u32, z as u32));
        use crate::data::volume::VoxelData;
        let data = match &whole.data {
            VoxelData::U8(v) => VoxelData::U8(rows().flat_map(|start| v[start..start + w].iter().copied()).collect()),
            VoxelData::U16(v) => VoxelData::U16(rows().flat_map(|start| v[start..start + w].iter().copied()).collect()),
            VoxelData::F32(v) => VoxelData::F32(rows().flat_map(|start| v[start..start + w].iter().copied()).collect()),
        };
        let name = format!("{} [{:?}..{:?}]", whole.name, self.min, self.max);
        let mut part = Volume::new(&name, self.dims, whole.spacing, data, |v| v).map_err(|e| e.to_string())?;
        part.value_range = whole.value_range;
        part.source_range = whole.source_range;
        part.warnings = whole.warnings.clone();
        Ok(part)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::volume::VoxelData;

    #[test]
    fn a_part_holds_its_box_and_the_halo_within_the_volume() {
        let part = Part::new([10, 8, 6], [0, 4, 2], [5, 8, 6], 2).unwrap();
        assert_eq!(part.origin, [0, 2, 0]);
        assert_eq!(part.dims, [7, 6, 6]);
        assert!(Part::new([10, 8, 6], [5, 0, 0], [5, 8, 6], 1).is_err());
        assert!(Part::new([10, 8, 6], [0, 0, 0], [11, 8, 6], 1).is_err());
    }

    #[test]
    fn a_cut_part_has_the_whole_s_voxels_and_ranges() {
        let dims = [6, 5, 4];
        let values: Vec<u16> = (0..6 * 5 * 4).map(|i| (i * 7 % 50) as u16).collect();
        let whole = Volume::new("w", dims, [1.0, 2.0, 1.0], VoxelData::U16(values.clone().into()), |v| v).unwrap();
        let part = Part::new(dims, [3, 0, 1], [6, 3, 4], 1).unwrap();
        let cut = part.cut(&whole).unwrap();
        assert_eq!(cut.dims, [4, 4, 4]);
        assert_eq!((cut.value_range, cut.spacing), (whole.value_range, whole.spacing));
        for (z, y, x) in (0..4).flat_map(|z| (0..4).flat_map(move |y| (0..4).map(move |x| (z, y, x)))) {
            let [wx, wy, wz] = [x + 2, y, z];
            assert_eq!(cut.data.value(cut.index(x, y, z)), whole.data.value(whole.index(wx, wy, wz)));
        }
    }
}
