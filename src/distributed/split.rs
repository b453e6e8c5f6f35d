//! The k-d split of a volume's voxels among N renderers (N a power of two) and the visibility
//! order of its parts from an eye: no GPU.
//!
//! The split halves the box of the voxels in its longest side at its middle voxel and recurses
//! into both halves until there are N parts: each part's volume is bricked from its own origin
//! (`framed::part`), so its bricks are its share of the whole's, whatever the whole's grid. Part i is the i-th leaf
//! from the left: at the split of depth d the bit (levels - 1 - d) of i says which half (0 the
//! low side). Binary swap pairs the parts that differ in bit j in its round j, the halves of
//! the split at depth levels - 1 - j, so every round composites two boxes that are neighbours
//! across one plane; the one on the eye's side of the plane is in front.

use crate::framed::part::Part;

/// One split plane: voxels below `at` along `axis` go to the low half.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Plane {
    /// 0 x, 1 y, 2 z.
    pub axis: usize,
    /// The plane's coordinate in voxels (the low half's `max`, the high half's `min`).
    pub at: u32,
}

/// A volume of `dims` voxels split into `parts` boxes by a k-d tree.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Split {
    /// The whole volume's voxels.
    pub dims: [u32; 3],
    /// Each part's box [min, max], in leaf order (part i is renderer i's).
    pub boxes: Vec<([u32; 3], [u32; 3])>,
    /// The tree's planes in heap order: node 1 the root, node n's halves 2n and 2n + 1, leaf i
    /// node parts + i; index 0 unused.
    pub planes: Vec<Plane>,
}

impl Split {
    /// The split of a volume of `dims` voxels into `parts` boxes (a power of two, at most the
    /// voxels along the axes allow).
    pub fn new(dims: [u32; 3], parts: u32) -> Result<Split, String> {
        if parts == 0 || !parts.is_power_of_two() {
            return Err(format!("{parts} parts: sort-last's binary swap takes a power of two (1, 2, 4, 8, ...)"));
        }
        if dims.contains(&0) {
            return Err(format!("a volume of {dims:?} voxels cannot be split"));
        }
        let mut planes = vec![Plane { axis: 0, at: 0 }; parts as usize];
        let mut boxes = vec![([0u32; 3], dims)];
        for node_level in 0..parts.trailing_zeros() {
            let mut next = Vec::with_capacity(boxes.len() * 2);
            for (i, (min, max)) in boxes.into_iter().enumerate() {
                let node = (1usize << node_level) + i;
                let extent = [0, 1, 2].map(|a| max[a] - min[a]);
                let axis = (0..3).rev().max_by_key(|&a| extent[a]).unwrap_or(0);
                if extent[axis] < 2 {
                    return Err(format!("a volume of {dims:?} voxels has too few voxels for {parts} parts"));
                }
                let at = min[axis] + extent[axis] / 2;
                planes[node] = Plane { axis, at };
                let (mut low_max, mut high_min) = (max, min);
                low_max[axis] = at;
                high_min[axis] = at;
                next.push((min, low_max));
                next.push((high_min, max));
            }
            boxes = next;
        }
        Ok(Split { dims, boxes, planes })
    }

    /// How many parts.
    pub fn parts(&self) -> u32 {
        self.boxes.len() as u32
    }

    /// Binary swap's rounds: log2 of the parts.
    pub fn rounds(&self) -> u32 {
        self.parts().trailing_zeros()
    }

    /// Part `index` as its renderer holds it: its box and `halo` voxels around it.
    pub fn part(&self, index: u32, halo: u32) -> Result<Part, String> {
        let (min, max) = *self.boxes.get(index as usize).ok_or_else(|| format!("part {index} of {}", self.parts()))?;
        Part::new(self.dims, min, max, halo)
    }

    /// In round `round` of binary swap, whether part `index`'s side of the plane between it and
    /// its partner (`index ^ 1 << round`) is the eye's (`eye_voxel`, whole-volume voxels): its
    /// image goes in front. An eye on the plane puts the low side in front.
    pub fn in_front(&self, index: u32, round: u32, eye_voxel: [f64; 3]) -> bool {
        let node = (self.parts() as usize + index as usize) >> (round + 1);
        let plane = self.planes[node];
        let low = index >> round & 1 == 0;
        let eye_low = eye_voxel[plane.axis] <= plane.at as f64;
        low == eye_low
    }

    /// The parts front to back from `eye_voxel` (the order a single compositor would take
    /// them in: what binary swap's rounds give, the reference of `composite`).
    pub fn visibility_order(&self, eye_voxel: [f64; 3]) -> Vec<u32> {
        let mut order: Vec<u32> = (0..self.parts()).collect();
        // A part is before another where, at the deepest split that separates them (the
        // highest bit they differ in), its side is the eye's.
        order.sort_by(|&a, &b| {
            if a == b {
                return std::cmp::Ordering::Equal;
            }
            let round = 31 - (a ^ b).leading_zeros();
            if self.in_front(a, round, eye_voxel) { std::cmp::Ordering::Less } else { std::cmp::Ordering::Greater }
        });
        order
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_boxes_halve_the_longest_side_and_tile_the_volume() {
        let dims = [100, 64, 71];
        let split = Split::new(dims, 4).unwrap();
        // x (100) at 50, then each half's z (71) at 35.
        assert_eq!(split.boxes, vec![([0, 0, 0], [50, 64, 35]), ([0, 0, 35], [50, 64, 71]), ([50, 0, 0], [100, 64, 35]), ([50, 0, 35], [100, 64, 71])]);
        // Each voxel in one box.
        let volume: u64 = split.boxes.iter().map(|(min, max)| (0..3).map(|a| (max[a] - min[a]) as u64).product::<u64>()).sum();
        assert_eq!(volume, 100 * 64 * 71);
        assert_eq!(Split::new(dims, 1).unwrap().boxes, vec![([0; 3], dims)]);
        assert!(Split::new(dims, 3).is_err());
        assert!(Split::new([1, 1, 1], 2).is_err());
    }

    #[test]
    fn the_visibility_order_puts_the_eye_s_side_first() {
        let split = Split::new([64, 64, 64], 4).unwrap();
        // Root splits x at 32, then y at 32: parts 0 (x low, y low), 1 (x low, y high), 2, 3.
        assert_eq!(split.visibility_order([-10.0, -10.0, 32.0]), vec![0, 1, 2, 3]);
        assert_eq!(split.visibility_order([100.0, 50.0, 32.0]), vec![3, 2, 1, 0]);
        assert_eq!(split.visibility_order([10.0, 50.0, 32.0]), vec![1, 0, 3, 2]);
        assert!(split.in_front(2, 1, [100.0, 0.0, 0.0]) && !split.in_front(0, 1, [100.0, 0.0, 0.0]));
    }
}
