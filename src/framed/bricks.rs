//! The layout of a volume's words on the device, no GPU: voxels packed with their neighbours
//! (one word a voxel), those words in tiles of a cache line, or in bricks of BRICK_EDGE^3 voxels
//! with a one-voxel apron, as the kernels' `sample_trilinear` reads them.

use crate::data::volume::{Volume, VoxelData};

/// Edge of a brick of a bricked volume in voxels, and the words of its slot.
pub use crate::shaders::interface::{BRICK_EDGE, BRICK_WORDS};
const _: () = assert!(1 << crate::shaders::interface::BRICK_SHIFT == BRICK_EDGE && crate::shaders::interface::BRICK_APRON_EDGE == BRICK_EDGE + 1, "BRICK_SHIFT is log2 of BRICK_EDGE, the apron one voxel");

/// Bricks of a volume of `dims` voxels along each axis.
pub fn bricks_of(dims: [u32; 3]) -> [u32; 3] {
    dims.map(|d| d.div_ceil(BRICK_EDGE))
}

/// The packed-neighbour words of a volume of `dims` (`pack_neighbours`) as bricks, brick b
/// (x fastest) in slot b: each slot BRICK_EDGE x (BRICK_EDGE + 1) x (BRICK_EDGE + 1) words,
/// x fastest, the last row and slice the apron (the next brick's first, or the volume's last
/// clamped), what `sample_trilinear` reads with BRICKED.
pub fn brick_atlas(dims: [u32; 3], packed: &[u32]) -> Vec<u32> {
    let [w, h, _] = dims.map(|n| n as usize);
    let bricks = bricks_of(dims).iter().product::<u32>();
    (0..bricks).flat_map(|brick| brick_slot(dims, brick, |x, y, z| packed[(z * h + y) * w + x])).collect()
}

/// The words of brick `brick` (x fastest) of a volume of `dims` in its slot's order:
/// BRICK_EDGE x (BRICK_EDGE + 1) x (BRICK_EDGE + 1), x fastest, coordinates clamped at the
/// volume's far faces; `word(x, y, z)` is the packed word of voxel (x, y, z).
pub fn brick_slot(dims: [u32; 3], brick: u32, mut word: impl FnMut(usize, usize, usize) -> u32) -> Vec<u32> {
    let [bx, by, _] = bricks_of(dims);
    let origin = [brick % bx, brick / bx % by, brick / (bx * by)].map(|b| (b * BRICK_EDGE) as usize);
    let [w, h, d] = dims.map(|n| n as usize);
    let edge = BRICK_EDGE as usize;
    let mut words = Vec::with_capacity(BRICK_WORDS as usize);
    for lz in 0..=edge {
        let z = (origin[2] + lz).min(d - 1);
        for ly in 0..=edge {
            let y = (origin[1] + ly).min(h - 1);
            for lx in 0..edge {
                words.push(word((origin[0] + lx).min(w - 1), y, z));
            }
        }
    }
    words
}

/// Edge of the square tiles (in words) of `tile_words`: 4x4 words of 4 bytes, a cache line.
pub const WORD_TILE_EDGE: u32 = 4;

/// Words of a volume of `dims` voxels once tiled (`tile_words`): each slice padded to whole
/// tiles in x and y.
pub fn tiled_words(dims: [u32; 3]) -> u64 {
    let tiles = |n: u32| n.div_ceil(WORD_TILE_EDGE) as u64 * WORD_TILE_EDGE as u64;
    tiles(dims[0]) * tiles(dims[1]) * dims[2] as u64
}

/// The packed-neighbour words of a volume of `dims` (`pack_neighbours`, x fastest) in the
/// order the unbricked kernels read them: each slice in tiles of WORD_TILE_EDGE^2 words, tiles
/// x fastest, words x fastest within a tile; the padding of the last tiles repeats the words
/// at the far edges (never read: samples clamp to the volume).
pub fn tile_words(dims: [u32; 3], packed: &[u32]) -> Vec<u32> {
    let [w, h, d] = dims.map(|n| n as usize);
    let edge = WORD_TILE_EDGE as usize;
    let (tiles_x, tiles_y) = (w.div_ceil(edge), h.div_ceil(edge));
    let mut words = Vec::with_capacity(tiled_words(dims) as usize);
    for z in 0..d {
        for ty in 0..tiles_y {
            for tx in 0..tiles_x {
                for ly in 0..edge {
                    let y = (ty * edge + ly).min(h - 1);
                    for lx in 0..edge {
                        words.push(packed[(z * h + y) * w + (tx * edge + lx).min(w - 1)]);
                    }
                }
            }
        }
    }
    words
}

/// The volume as packed neighbours, one word a voxel (x fastest), its neighbours clamped at
/// the far edges: 8-bit voxels as the bytes (x, y), (x+1, y), (x, y+1), (x+1, y+1); 16-bit
/// voxels as the halves (x, y), (x+1, y). What `sample_trilinear` reads with
/// VOLUME_NEIGHBOURS. Float volumes have no packed form (an empty list).
pub fn pack_neighbours(volume: &Volume) -> Vec<u32> {
    let [w, h, d] = volume.dims.map(|n| n as usize);
    let mut words = Vec::with_capacity(w * h * d);
    match &volume.data {
        VoxelData::U8(v) => {
            for z in 0..d {
                for y in 0..h {
                    let (row, next) = ((z * h + y) * w, (z * h + (y + 1).min(h - 1)) * w);
                    for x in 0..w {
                        let x1 = (x + 1).min(w - 1);
                        words.push(u32::from_le_bytes([v[row + x], v[row + x1], v[next + x], v[next + x1]]));
                    }
                }
            }
        }
        VoxelData::U16(v) => {
            for r in 0..d * h {
                let row = r * w;
                for x in 0..w {
                    words.push(v[row + x] as u32 | (v[row + (x + 1).min(w - 1)] as u32) << 16);
                }
            }
        }
        VoxelData::F32(_) => {}
    }
    words
}
