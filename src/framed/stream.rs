//! The `stream` stage: a bricked volume larger than the device holds, its bricks brought in
//! as samples need them (issue 20, item 2). The kernels mark each brick they read and each
//! brick they needed and did not find (`brick_marks`, STREAMED in `raycast_common.glsl`);
//! after a submission the host reads the marks, notes when each resident brick was last
//! read, and uploads missing bricks within a budget, into free slots or in place of the
//! least recently read ones (never one read in the step just run). A missing brick's entry
//! in `brick_slots` holds its mean, which samples take until it arrives.
//!
//! The host keeps the whole volume in memory; reading a file lazily is not done yet.

use crate::gpu::{Buffer, BufferUsage, Context, GpuError, Recorder};
use crate::framed::bricks::{brick_slot, bricks_of, BRICK_EDGE, BRICK_WORDS};
use crate::shaders::interface::BRICK_NOT_RESIDENT;
use crate::data::volume::{Volume, VoxelData};

const NO_BRICK: u32 = u32::MAX;

/// The bricks a step needed and missed and the resident bricks it read, one bit a brick
/// (what the kernels leave in `brick_marks`: `missing` words, then `read` words).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Marks {
    /// Bricks needed and not resident.
    pub missing: Vec<u32>,
    /// Resident bricks read.
    pub read: Vec<u32>,
}

impl Marks {
    /// Splits the `2 * words` words of `brick_marks`.
    pub fn of(words: &[u32]) -> Marks {
        let half = words.len() / 2;
        Marks { missing: words[..half].to_vec(), read: words[half..].to_vec() }
    }

    fn bricks(bits: &[u32]) -> impl Iterator<Item = u32> + '_ {
        bits.iter().enumerate().flat_map(|(w, &word)| (0..32).filter(move |b| word >> b & 1 == 1).map(move |b| w as u32 * 32 + b))
    }
}

/// Which brick goes into which slot, and when each slot was last read: the host's side of
/// the stream, free of the GPU (unit-tested on its own).
#[derive(Clone, Debug)]
pub struct Residency {
    /// Per brick: its slot, or BRICK_NOT_RESIDENT with the brick's mean raw value in the
    /// low 16 bits (what `brick_slots` holds).
    pub entries: Vec<u32>,
    means: Vec<u16>,
    /// Per slot: the brick in it, or none.
    slot_brick: Vec<u32>,
    /// Per slot: the step it was last read in (0: never).
    last_read: Vec<u64>,
    step: u64,
}

impl Residency {
    /// No brick resident, `slots` slots free; `means` the mean raw value of each brick.
    pub fn new(means: &[u16], slots: u32) -> Residency {
        Residency {
            entries: means.iter().map(|&m| BRICK_NOT_RESIDENT | m as u32).collect(),
            means: means.to_vec(),
            slot_brick: vec![NO_BRICK; slots as usize],
            last_read: vec![0; slots as usize],
            step: 0,
        }
    }

    /// Slots of the atlas.
    pub fn slots(&self) -> u32 {
        self.slot_brick.len() as u32
    }

    /// Bricks resident now.
    pub fn resident(&self) -> usize {
        self.slot_brick.iter().filter(|&&b| b != NO_BRICK).count()
    }

    /// Takes one step's marks and places up to `budget` of the missing bricks (lowest brick
    /// first): a free slot first, else the slot read longest ago, never one read in this
    /// step. Returns (brick, slot) of each placed brick, in placing order; what could not be
    /// placed stays missing.
    pub fn step(&mut self, marks: &Marks, budget: usize) -> Vec<(u32, u32)> {
        self.step += 1;
        for brick in Marks::bricks(&marks.read) {
            if let Some(&entry) = self.entries.get(brick as usize) {
                if entry & BRICK_NOT_RESIDENT == 0 {
                    self.last_read[entry as usize] = self.step;
                }
            }
        }
        let missing: Vec<u32> = Marks::bricks(&marks.missing).filter(|&b| self.entries.get(b as usize).is_some_and(|e| e & BRICK_NOT_RESIDENT != 0)).collect();
        if missing.is_empty() {
            return Vec::new();
        }
        // Candidate slots: free ones (never read: 0), then by last read, oldest first.
        let mut candidates: Vec<u32> = (0..self.slot_brick.len() as u32).filter(|&s| self.last_read[s as usize] < self.step).collect();
        candidates.sort_by_key(|&s| (self.slot_brick[s as usize] != NO_BRICK, self.last_read[s as usize], s));
        let mut placed = Vec::new();
        for (brick, slot) in missing.into_iter().zip(candidates).take(budget) {
            let evicted = self.slot_brick[slot as usize];
            if evicted != NO_BRICK {
                self.entries[evicted as usize] = BRICK_NOT_RESIDENT | self.means[evicted as usize] as u32;
            }
            self.entries[brick as usize] = slot;
            self.slot_brick[slot as usize] = brick;
            self.last_read[slot as usize] = self.step;
            placed.push((brick, slot));
        }
        placed
    }

}

/// What one step of the stream did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct StreamStep {
    /// Bricks the step needed and did not find.
    pub missing: u32,
    /// Of those, the bricks placed for the next step.
    pub uploaded: u32,
    /// Bricks resident after the upload.
    pub resident: u32,
}

/// The GPU side of a streamed volume: the marks, their readback, and the staging buffer of
/// the next upload.
pub struct BrickStream {
    /// Which brick lies in which slot, and their ages.
    pub residency: Residency,
    /// Slots of each page of the atlas (slot s lies in page s / page_slots).
    pub page_slots: u32,
    /// Bricks uploaded at most per step.
    pub budget: u32,
    marks_readback: Buffer,
    staging: Buffer,
    /// The copies of the next upload into each page: (staging offset, page offset, bytes);
    /// the entries follow the bricks in `staging`.
    pending: [Vec<(u64, u64, u64)>; 4],
    entries_at: u64,
}

impl BrickStream {
    /// A stream of `volume`'s bricks into `slots` slots, `page_slots` a page, `upload_mb` MB
    /// uploaded at most per step (at least one brick); `marks` is the buffer the kernels
    /// mark in.
    pub fn new(ctx: &Context, volume: &Volume, slots: u32, page_slots: u32, upload_mb: f64, marks: &Buffer) -> Result<BrickStream, GpuError> {
        let means = brick_means(volume);
        let brick_bytes = BRICK_WORDS as u64 * 4;
        let budget = ((upload_mb * 1048576.0 / brick_bytes as f64) as u32).clamp(1, slots);
        let entries_at = budget as u64 * brick_bytes;
        let staging = Buffer::new(ctx, &format!("stream {} staging", volume.name), entries_at + means.len() as u64 * 4, BufferUsage::Upload)?;
        let marks_readback = Buffer::new(ctx, "stream.marks.readback", marks.size(), BufferUsage::Readback)?;
        Ok(BrickStream { residency: Residency::new(&means, slots), page_slots, budget, marks_readback, staging, pending: Default::default(), entries_at })
    }

    /// Records the upload the last step planned into the volume's atlas pages and slots
    /// (`GpuVolume::atlas`: bricks, then every entry), if any.
    pub fn record_upload<'a>(&'a self, recorder: &mut Recorder<'a>, (pages, brick_slots): ([&'a Buffer; 4], &'a Buffer)) {
        if self.pending.iter().all(Vec::is_empty) {
            return;
        }
        recorder.scope("stream", |r| {
            for (page, regions) in pages.into_iter().zip(&self.pending) {
                r.copy_buffer_regions(&self.staging, page, regions);
            }
            r.copy_buffer_regions(&self.staging, brick_slots, &[(self.entries_at, 0, self.residency.entries.len() as u64 * 4)]);
        });
    }

    /// Records the readback of the step's marks and clears them for the next step.
    pub fn record_marks<'a>(&'a self, recorder: &mut Recorder<'a>, marks: &'a Buffer) {
        recorder.scope("stream", |r| {
            r.barrier_compute_to_transfer();
            r.copy_buffer(marks, &self.marks_readback, marks.size());
            r.fill_buffer(marks, 0);
        });
    }

    /// After the submission: takes the marks and plans the next upload from `volume`.
    pub fn step(&mut self, volume: &Volume) -> Result<StreamStep, GpuError> {
        let words: Vec<u32> = bytemuck::pod_collect_to_vec(self.marks_readback.read()?);
        let marks = Marks::of(&words[..words.len() / 2 * 2]);
        let missing = marks.missing.iter().map(|w| w.count_ones()).sum();
        let placed = self.residency.step(&marks, self.budget as usize);
        let brick_bytes = BRICK_WORDS as u64 * 4;
        self.pending.iter_mut().for_each(Vec::clear);
        for (i, &(brick, slot)) in placed.iter().enumerate() {
            let at = i as u64 * brick_bytes;
            self.staging.write(at, bytemuck::cast_slice(&brick_words(volume, brick)))?;
            let (page, within) = (slot / self.page_slots, slot % self.page_slots);
            self.pending[page as usize].push((at, within as u64 * brick_bytes, brick_bytes));
        }
        if !placed.is_empty() {
            self.staging.write(self.entries_at, bytemuck::cast_slice(&self.residency.entries))?;
        }
        Ok(StreamStep { missing, uploaded: placed.len() as u32, resident: self.residency.resident() as u32 })
    }
}

/// Words of the marks of a volume of `bricks` bricks: missing, then read.
pub fn mark_words(bricks: u32) -> u32 {
    2 * bricks.div_ceil(32)
}

/// The mean raw value of each brick (x fastest), rounded: what a sample takes for a brick
/// not yet resident.
pub fn brick_means(volume: &Volume) -> Vec<u16> {
    let [bx, by, bz] = bricks_of(volume.dims);
    let [w, h, d] = volume.dims;
    let mut sums = vec![(0u64, 0u64); (bx * by * bz) as usize];
    let value = |i: usize| -> u64 {
        match &volume.data {
            VoxelData::U8(v) => v[i] as u64,
            VoxelData::U16(v) => v[i] as u64,
            VoxelData::F32(_) => 0,
        }
    };
    for z in 0..d {
        for y in 0..h {
            let row = volume.index(0, y, z);
            let brick_row = ((z / BRICK_EDGE) * by + y / BRICK_EDGE) * bx;
            for x in 0..w {
                let sum = &mut sums[(brick_row + x / BRICK_EDGE) as usize];
                sum.0 += value(row + x as usize);
                sum.1 += 1;
            }
        }
    }
    sums.iter().map(|&(s, n)| ((s + n / 2) / n.max(1)) as u16).collect()
}

/// The words of brick `brick` (x fastest) as its atlas slot holds them: BRICK_EDGE x
/// (BRICK_EDGE + 1) x (BRICK_EDGE + 1) packed neighbours (`crate::framed::bricks::pack_neighbours`), x
/// fastest, the last row and slice the apron (the next brick's first, or the volume's last
/// clamped). Float volumes have no packed form (an empty list).
pub fn brick_words(volume: &Volume, brick: u32) -> Vec<u32> {
    let [w, h, _] = volume.dims.map(|n| n as usize);
    let at = |x: usize, y: usize, z: usize| (z * h + y) * w + x;
    match &volume.data {
        VoxelData::U8(v) => brick_slot(volume.dims, brick, |x, y, z| {
            let (x1, y1) = ((x + 1).min(w - 1), (y + 1).min(h - 1));
            u32::from_le_bytes([v[at(x, y, z)], v[at(x1, y, z)], v[at(x, y1, z)], v[at(x1, y1, z)]])
        }),
        VoxelData::U16(v) => brick_slot(volume.dims, brick, |x, y, z| v[at(x, y, z)] as u32 | (v[at((x + 1).min(w - 1), y, z)] as u32) << 16),
        VoxelData::F32(_) => Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn marks(bricks: u32, missing: &[u32], read: &[u32]) -> Marks {
        let words = bricks.div_ceil(32) as usize;
        let bits = |list: &[u32]| {
            let mut w = vec![0u32; words];
            list.iter().for_each(|&b| w[b as usize / 32] |= 1 << (b % 32));
            w
        };
        Marks { missing: bits(missing), read: bits(read) }
    }

    /// Free slots first, then the least recently read; never a slot read in the same step;
    /// the budget holds; an evicted brick takes its mean again.
    #[test]
    fn bricks_go_to_free_slots_then_to_the_least_recently_read() {
        let means: Vec<u16> = (0..40).map(|b| 1000 + b as u16).collect();
        let mut r = Residency::new(&means, 3);
        assert_eq!(r.step(&marks(40, &[5, 7, 33, 39], &[]), 2), vec![(5, 0), (7, 1)]);
        assert_eq!(r.step(&marks(40, &[33, 39], &[5, 7]), 8), vec![(33, 2)], "slots 0 and 1 were read in this step");
        assert_eq!(r.entries[39], BRICK_NOT_RESIDENT | 1039);
        // Step 3 reads 5 and 33: 7 (read in step 2) is the least recently read.
        assert_eq!(r.step(&marks(40, &[39], &[5, 33]), 8), vec![(39, 1)]);
        let entries = &r.entries;
        assert_eq!((entries[5], entries[33], entries[39]), (0, 2, 1));
        assert_eq!(entries[7], BRICK_NOT_RESIDENT | 1007, "the evicted brick is missing again, with its mean");
        assert_eq!(r.resident(), 3);
        // Nothing missing: nothing placed.
        assert!(r.step(&marks(40, &[], &[5, 33, 39]), 8).is_empty());
    }

    /// The slot words of each brick are the packed neighbours the unstreamed atlas holds.
    #[test]
    fn brick_words_are_the_atlas_slots() {
        for (dims, bytes) in [([40, 33, 65], 1), ([33, 70, 2], 2), ([1, 1, 1], 1)] {
            let n = dims.iter().product::<u32>() as usize;
            let data = if bytes == 1 {
                VoxelData::U8((0..n).map(|i| (i * 37 % 251) as u8).collect())
            } else {
                VoxelData::U16((0..n).map(|i| (i * 7919 % 65521) as u16).collect())
            };
            let volume = Volume::new("t", dims, [1.0; 3], data, |v| v).unwrap();
            let atlas = crate::framed::bricks::brick_atlas(dims, &crate::framed::bricks::pack_neighbours(&volume));
            let bricks = bricks_of(dims).iter().product::<u32>();
            for b in 0..bricks {
                let slot = &atlas[(b * BRICK_WORDS) as usize..((b + 1) * BRICK_WORDS) as usize];
                assert!(brick_words(&volume, b) == slot, "{dims:?} brick {b}");
            }
            let means = brick_means(&volume);
            assert_eq!(means.len(), bricks as usize);
        }
    }

    /// A brick's mean is the rounded mean of its own voxels (not the apron's).
    #[test]
    fn brick_means_average_their_own_voxels() {
        let dims = [33, 1, 1];
        let volume = Volume::new("t", dims, [1.0; 3], VoxelData::U16((0..33).map(|x| if x < 32 { 3 } else { 60000 }).collect()), |v| v).unwrap();
        assert_eq!(brick_means(&volume), vec![3, 60000]);
    }
}
