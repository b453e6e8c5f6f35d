//! The volume on the device: its voxels where the kernels read them (`GpuVolume::upload`:
//! a 3-D image, a buffer of plain, packed or bricked words, a streamed atlas of bricks), and
//! its macro cells (value bounds per cell, the empty cells' reach) for empty-space skipping.

use crate::data::settings::{RaycastSettings, VolumeMemory};
use crate::data::volume::{Volume, VoxelData};
use crate::framed::bricks::{brick_atlas, bricks_of, pack_neighbours, tile_words, tiled_words, BRICK_WORDS};
use crate::framed::stream::{self, BrickStream};
use crate::gpu::{Binding, BindingKind, Buffer, Context, GpuError, Image, TexelFormat};

/// Edge of a macro cell in voxels: FINE_CELL_EDGE where the volume has at most FINE_CELLS of
/// them, CELL_EDGE otherwise (`cell_edge`). Finer cells skip more of the transparent samples
/// (blobs 256^3: 25% fewer) for 8x the cells; a power of two (the kernels find a cell by a shift).
pub const CELL_EDGE: u32 = 8;
/// The finer cell edge, for volumes of at most FINE_CELLS such cells.
pub const FINE_CELL_EDGE: u32 = 4;
/// The most fine cells a volume may have.
pub const FINE_CELLS: u64 = 1 << 22;

/// The macro-cell edge of a volume of `dims` voxels (see CELL_EDGE).
pub fn cell_edge(dims: [u32; 3]) -> u32 {
    let cells = dims.iter().map(|&d| d.div_ceil(FINE_CELL_EDGE) as u64).product::<u64>();
    if cells <= FINE_CELLS { FINE_CELL_EDGE } else { CELL_EDGE }
}

/// Per-cell value bounds of a volume, including the one-voxel apron that trilinear
/// interpolation reads, so a cell's bounds hold every value sampled inside it.
pub struct MacroCells {
    /// The grid of cells.
    pub dims: [u32; 3],
    /// Edge of a cell in voxels (`cell_edge`).
    pub edge: u32,
    /// (min, max) of each cell, x fastest.
    pub bounds: Vec<(f64, f64)>,
}

impl MacroCells {
    /// The cells of `volume`.
    pub fn build(volume: &Volume) -> MacroCells {
        let edge = cell_edge(volume.dims);
        let dims = volume.dims.map(|d| d.div_ceil(edge));
        let mut bounds = Vec::with_capacity(dims.iter().map(|&d| d as usize).product());
        let last = volume.dims.map(|d| d - 1);
        for cz in 0..dims[2] {
            for cy in 0..dims[1] {
                for cx in 0..dims[0] {
                    let c = [cx, cy, cz];
                    let lo = c.map(|v| (v * edge).saturating_sub(1));
                    let hi: [u32; 3] = std::array::from_fn(|i| ((c[i] + 1) * edge).min(last[i]));
                    let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
                    for z in lo[2]..=hi[2] {
                        for y in lo[1]..=hi[1] {
                            let row = volume.index(0, y, z);
                            for x in lo[0]..=hi[0] {
                                let v = volume.data.value(row + x as usize);
                                min = min.min(v);
                                max = max.max(v);
                            }
                        }
                    }
                    bounds.push((min, max));
                }
            }
        }
        MacroCells { dims, edge, bounds }
    }

    /// For each cell, how far around it every possible sample maps to opacity exactly 0 (what
    /// `cell_reach` in glsl/shared/march.glsl reads): 0 for a cell with a visible sample, else
    /// r + 1 where every cell within Chebyshev distance r (cells; outside the grid included)
    /// is empty, so a ray may skip the cube of 2r + 1 cells around it at once. And the
    /// voxel-space box around the non-empty cells (empty box: min > max).
    pub fn empty_reach(&self, lut: &[[f32; 4]], value_offset: f64, value_scale: f64, volume_dims: [u32; 3]) -> (Vec<u32>, [f32; 3], [f32; 3]) {
        let (flags, box_min, box_max) = self.empty_cells(lut, value_offset, value_scale, volume_dims);
        (chessboard_reach(self.dims, &flags), box_min, box_max)
    }

    /// Flags each cell whose every possible sample maps to opacity exactly 0, and returns
    /// the voxel-space box around the other cells (empty box: min > max).
    pub fn empty_cells(&self, lut: &[[f32; 4]], value_offset: f64, value_scale: f64, volume_dims: [u32; 3]) -> (Vec<u32>, [f32; 3], [f32; 3]) {
        let last = lut.len() - 1;
        let position = |v: f64| ((v - value_offset) * value_scale).clamp(0.0, 1.0) * last as f64;
        let mut box_min = [f32::MAX; 3];
        let mut box_max = [f32::MIN; 3];
        let mut flags = Vec::with_capacity(self.bounds.len());
        for (i, &(lo, hi)) in self.bounds.iter().enumerate() {
            // One entry of margin each side absorbs f32 rounding in the kernel's lookup.
            let first = (position(lo).floor() as usize).saturating_sub(1);
            let end = ((position(hi).ceil() as usize) + 1).min(last);
            let empty = lut[first..=end].iter().all(|e| e[3] == 0.0);
            flags.push(empty as u32);
            if !empty {
                let cx = i as u32 % self.dims[0];
                let cy = (i as u32 / self.dims[0]) % self.dims[1];
                let cz = i as u32 / (self.dims[0] * self.dims[1]);
                for (axis, c) in [cx, cy, cz].into_iter().enumerate() {
                    box_min[axis] = box_min[axis].min((c * self.edge) as f32);
                    box_max[axis] = box_max[axis].max((((c + 1) * self.edge).min(volume_dims[axis])) as f32);
                }
            }
        }
        (flags, box_min, box_max)
    }

    /// For each cell, the log2 of the most steps one step may span in it with adaptive steps
    /// (`raycast.adaptive`; `CELL_STRIDE_SHIFT` in glsl/shared/interface.glsl): `lut` is the
    /// 1-D table with each entry's opacity that of one step. Over the entries a cell's values
    /// reach (one of margin each side, as `empty_cells`), `most` is the largest opacity and
    /// `spread` the largest range of a premultiplied channel or the opacity; a step spanning S
    /// steps changes what the cell shows by at most S min(most, spread) (nearly transparent:
    /// S steps' opacity at most S most; nearly uniform: each step's contribution within
    /// `spread` of the first's, and a uniform cell's long step is exact, its opacity
    /// 1 - (1 - a)^S), and the stride is the largest power of two up to 2^MAX_STRIDE_LOG2
    /// that keeps it within `tolerance`. The rule covers every value sampled in the cell (the
    /// bounds hold its apron), so a thin feature of any value the cell holds keeps the cell at
    /// one step; the march takes a long step only as far as the first lattice point past the
    /// cell (the longest power of two up to the stride that does not pass it: march.glsl), so a
    /// step spans no more than one step of a cell of a shorter stride. Shading is not in the bound (a
    /// uniform cell may hold varying normals).
    pub fn strides(&self, lut: &[[f32; 4]], value_offset: f64, value_scale: f64, tolerance: f64) -> Vec<u32> {
        use crate::shaders::interface::MAX_STRIDE_LOG2;
        let last = lut.len() - 1;
        let position = |v: f64| ((v - value_offset) * value_scale).clamp(0.0, 1.0) * last as f64;
        self.bounds
            .iter()
            .map(|&(lo, hi)| {
                let first = (position(lo).floor() as usize).saturating_sub(1);
                let end = ((position(hi).ceil() as usize) + 1).min(last);
                let premultiplied = |e: &[f32; 4]| [e[0] as f64 * e[3] as f64, e[1] as f64 * e[3] as f64, e[2] as f64 * e[3] as f64, e[3] as f64];
                let mut low = [f64::INFINITY; 4];
                let mut high = [f64::NEG_INFINITY; 4];
                for entry in &lut[first..=end] {
                    let q = premultiplied(entry);
                    for c in 0..4 {
                        low[c] = low[c].min(q[c]);
                        high[c] = high[c].max(q[c]);
                    }
                }
                let spread = (0..4).map(|c| high[c] - low[c]).fold(0.0, f64::max);
                let change = high[3].min(spread);
                (0..=MAX_STRIDE_LOG2).rev().find(|&s| (1u32 << s) as f64 * change <= tolerance).unwrap_or(0)
            })
            .collect()
    }
}

/// The largest reach `chessboard_reach` gives: a cube of 2 MAX_REACH - 1 cells, far beyond
/// any volume, whose edge in voxels stays exact in f32 and u32.
pub const MAX_REACH: u32 = 1 << 16;

/// The reach of each empty cell of a grid of `dims` cells (`empty`: non-zero where empty, x
/// fastest): 0 where not empty, else its Chebyshev distance (in cells) to the nearest non-empty
/// cell, at most MAX_REACH (also where there is none); cells outside the grid count as empty. A
/// breadth-first search from the non-empty cells over the 26 neighbours, which is exact for
/// the Chebyshev distance.
pub fn chessboard_reach(dims: [u32; 3], empty: &[u32]) -> Vec<u32> {
    let [w, h, d] = dims.map(|n| n as usize);
    let mut reach: Vec<u32> = empty.iter().map(|&e| if e == 0 { 0 } else { MAX_REACH }).collect();
    let mut frontier: Vec<usize> = (0..reach.len()).filter(|&i| reach[i] == 0).collect();
    let mut distance = 0;
    while !frontier.is_empty() && distance < MAX_REACH {
        distance += 1;
        let mut next = Vec::new();
        for &i in &frontier {
            let (x, y, z) = (i % w, i / w % h, i / (w * h));
            for nz in z.saturating_sub(1)..(z + 2).min(d) {
                for ny in y.saturating_sub(1)..(y + 2).min(h) {
                    for nx in x.saturating_sub(1)..(x + 2).min(w) {
                        let n = (nz * h + ny) * w + nx;
                        if reach[n] == MAX_REACH {
                            reach[n] = distance;
                            next.push(n);
                        }
                    }
                }
            }
        }
        frontier = next;
    }
    reach
}

/// The volume as the kernels read it: a 3-D image, or a storage buffer (`VolumeMemory`);
/// the other binding holds a placeholder.
pub struct GpuVolume {
    /// The volume as a 3-D image (a placeholder where the kernels read `words`).
    pub image: Image,
    /// The volume's words: plain, packed neighbours or bricks (a placeholder where the kernels read `image`).
    pub words: Buffer,
    /// Whether the kernels read `words` (VOLUME_BUFFER), whether it holds packed neighbours
    /// (VOLUME_NEIGHBOURS), whether in bricks (BRICKED), and the bytes of a voxel.
    pub in_buffer: bool,
    /// Whether `words` holds packed neighbours.
    pub neighbours: bool,
    /// Whether in bricks.
    pub bricked: bool,
    /// Bytes of a voxel as stored.
    pub voxel_bytes: u32,
    /// The atlas slot of each brick, x fastest (a placeholder unless bricked).
    pub brick_slots: Buffer,
    /// The bricks the kernels read and missed (`stream::mark_words`; a placeholder unless
    /// streamed).
    pub brick_marks: Buffer,
    /// The bricks coming in as samples need them: a bricked volume larger than its atlas.
    pub stream: Option<BrickStream>,
    /// A streamed atlas in `atlas_pages` pages of `page_slots` slots: page 0 is `words`,
    /// pages 1 to 3 these (placeholders where there are fewer pages).
    pub pages: [Buffer; 3],
    /// How many pages the atlas spans.
    pub atlas_pages: u32,
    /// Slots of each page.
    pub page_slots: u32,
    /// The macro cells (value bounds) for empty-space skipping.
    pub cells: MacroCells,
}

/// Pages (storage buffers) a streamed atlas may span: one storage buffer's range each.
pub const MAX_ATLAS_PAGES: u64 = 4;

impl GpuVolume {
    /// The buffers a streamed atlas is uploaded into: its pages (the first is `words`) and the
    /// table of brick slots.
    pub fn atlas(&self) -> ([&Buffer; 4], &Buffer) {
        ([&self.words, &self.pages[0], &self.pages[1], &self.pages[2]], &self.brick_slots)
    }

    /// Uploads the volume where `memory` says, `Auto` resolved for this device: a buffer on a
    /// CPU device where it fits and the hardware filter is not asked for, an image otherwise.
    /// A bricked volume with more bricks than the atlas holds (`raycast.atlas_mb`, or a storage
    /// buffer), or one that fits no image (`Auto`), is streamed.
    pub fn upload(ctx: &Context, volume: &Volume, raycast: &RaycastSettings) -> Result<GpuVolume, GpuError> {
        let (memory, hardware_filter) = (raycast.volume_memory, raycast.hardware_filter);
        let (format, voxel_bytes) = match volume.data {
            VoxelData::U8(_) => (TexelFormat::R8Unorm, 1),
            VoxelData::U16(_) => (TexelFormat::R16Unorm, 2),
            VoxelData::F32(_) => (TexelFormat::R32Float, 4),
        };
        let bytes = volume.data.as_bytes();
        let range = ctx.info().max_storage_buffer_range as u64;
        let fits = (bytes.len() as u64).next_multiple_of(4) <= range;
        let packable = voxel_bytes <= 2;
        // Packed neighbours: one 32-bit word a voxel (slices padded to whole tiles), 8- and 16-bit.
        let neighbours_fit = packable && tiled_words(volume.dims) * 4 <= range;
        let refused = |what: &str, bytes: u64| GpuError::Unsupported(format!("a volume of {bytes} bytes {what} (maxStorageBufferRange is {range}): use raycast.volume_memory = \"image\""));
        let bricks = bricks_of(volume.dims).iter().map(|&b| b as u64).product::<u64>();
        let slot_bytes = BRICK_WORDS as u64 * 4;
        let info = ctx.info();
        // One storage buffer's slots; a streamed atlas spans up to MAX_ATLAS_PAGES of them, within
        // a quarter of the device's heap; `atlas_mb` bounds both.
        let page_limit = (range / slot_bytes).min(info.max_texel_buffer_elements as u64 / BRICK_WORDS as u64);
        let asked = if raycast.atlas_mb > 0 { (raycast.atlas_mb as u64 * 1048576 / slot_bytes).max(1) } else { u64::MAX };
        let atlas_slots = page_limit.min(asked);
        let stream_slots = (MAX_ATLAS_PAGES * page_limit).min(info.device_local_heap_bytes / 4 / slot_bytes).min(asked).max(1);
        let image_fits = volume.check_fits(info.max_image_dimension_3d, info.device_local_heap_bytes, false).is_ok();
        let streamed = packable && !hardware_filter && bricks > atlas_slots && (memory == VolumeMemory::Bricks || (memory == VolumeMemory::Auto && !image_fits));
        let memory = if streamed { VolumeMemory::Bricks } else { memory };
        let bricks_fit = packable && bricks <= atlas_slots;
        let bricked = memory == VolumeMemory::Bricks;
        let (in_buffer, neighbours) = match memory {
            VolumeMemory::Image => (false, false),
            VolumeMemory::Buffer | VolumeMemory::Neighbours | VolumeMemory::Bricks if hardware_filter => {
                return Err(GpuError::Unsupported(format!("the hardware filter with the volume in a storage buffer (raycast.volume_memory = \"{memory}\"): the filter reads an image")))
            }
            VolumeMemory::Buffer if !fits => return Err(refused("in one storage buffer", bytes.len() as u64)),
            VolumeMemory::Buffer => (true, false),
            VolumeMemory::Neighbours if !packable => return Err(GpuError::Unsupported("packed neighbours (raycast.volume_memory = \"neighbours\") hold 8- and 16-bit voxels, not floats: use buffer".into())),
            VolumeMemory::Neighbours if !neighbours_fit => return Err(refused("as packed neighbours", tiled_words(volume.dims) * 4)),
            VolumeMemory::Neighbours => (true, true),
            VolumeMemory::Bricks if !packable => return Err(GpuError::Unsupported("bricks (raycast.volume_memory = \"bricks\") hold packed neighbours of 8- and 16-bit voxels, not floats: use buffer or image".into())),
            VolumeMemory::Bricks if !bricks_fit && !streamed => return Err(refused("in 32^3 bricks", bricks * slot_bytes)),
            VolumeMemory::Bricks => (true, true),
            VolumeMemory::Auto => {
                let buffer = !hardware_filter && fits && ctx.info().kind == crate::gpu::DeviceKind::Cpu;
                (buffer, buffer && neighbours_fit)
            }
        };
        let name = format!("volume {}", volume.name);
        // The pages of a streamed atlas: as many as hold `stream_slots`, of equal size.
        let (atlas_pages, page_slots) = if streamed {
            let page_slots = stream_slots.div_ceil(MAX_ATLAS_PAGES.min(stream_slots));
            (stream_slots.div_ceil(page_slots), page_slots)
        } else {
            (1, atlas_slots)
        };
        let page = |i: u64| -> Result<Buffer, GpuError> {
            // Filled brick by brick as samples ask (`stream`); never read where not filled.
            let bytes = if streamed && i < atlas_pages { page_slots * slot_bytes } else { 4 };
            Buffer::new(ctx, &format!("volume {} atlas page {i}", volume.name), bytes, crate::gpu::BufferUsage::Storage)
        };
        let pages = [page(1)?, page(2)?, page(3)?];
        let (image, words) = if in_buffer && streamed {
            let placeholder = vec![0u8; voxel_bytes as usize];
            (Image::new_3d(ctx, &format!("volume {} (unused)", volume.name), [1, 1, 1], format, &placeholder)?, page(0)?)
        } else if in_buffer {
            let words = if bricked {
                bytemuck::cast_slice(&brick_atlas(volume.dims, &pack_neighbours(volume))).to_vec()
            } else if neighbours {
                bytemuck::cast_slice(&tile_words(volume.dims, &pack_neighbours(volume))).to_vec()
            } else {
                let mut padded = bytes.to_vec();
                padded.resize(bytes.len().next_multiple_of(4), 0);
                padded
            };
            let placeholder = vec![0u8; voxel_bytes as usize];
            (Image::new_3d(ctx, &format!("{name} (unused)"), [1, 1, 1], format, &placeholder)?, Buffer::with_data(ctx, &name, &words)?)
        } else {
            (Image::new_3d(ctx, &name, volume.dims, format, bytes)?, Buffer::new(ctx, &format!("{name} (unused)"), 4, crate::gpu::BufferUsage::Storage)?)
        };
        if !words.has_texel_view() {
            let limit = ctx.info().max_texel_buffer_elements;
            return Err(GpuError::Unsupported(format!("a volume of {} words in a buffer (maxTexelBufferElements is {limit}): use raycast.volume_memory = \"image\"", words.size() / 4)));
        }
        let marks_words = if streamed { stream::mark_words(bricks as u32) } else { 1 };
        let brick_marks = Buffer::with_data(ctx, &format!("{name} brick marks"), &vec![0u8; marks_words as usize * 4])?;
        let (slots, stream) = if streamed {
            let stream = BrickStream::new(ctx, volume, stream_slots as u32, page_slots as u32, raycast.upload_mb as f64, &brick_marks)?;
            (stream.residency.entries.clone(), Some(stream))
        } else if bricked {
            // Every brick resident, in its own slot.
            ((0..bricks as u32).collect(), None)
        } else {
            (vec![0], None)
        };
        let brick_slots = Buffer::with_data(ctx, &format!("{name} brick slots"), bytemuck::cast_slice(&slots))?;
        Ok(GpuVolume {
            image,
            words,
            in_buffer,
            neighbours,
            bricked,
            voxel_bytes,
            brick_slots,
            brick_marks,
            stream,
            pages,
            atlas_pages: atlas_pages as u32,
            page_slots: page_slots as u32,
            cells: MacroCells::build(volume),
        })
    }

    /// Whether bricks are streamed in (STREAMED).
    pub fn streamed(&self) -> bool {
        self.stream.is_some()
    }
}

/// Slots of the volume's binding group (`glsl/shared/volume_bindings.glsl`), the first of every
/// kernel that marches rays; a kernel's own bindings follow.
pub const VOLUME_BINDING_COUNT: usize = crate::shaders::interface::VOLUME_BINDINGS as usize;

/// The volume's binding group, slot by slot, as `volume_bindings.glsl` declares it.
pub const VOLUME_BINDINGS: [BindingKind; VOLUME_BINDING_COUNT] = [
    BindingKind::UniformBuffer, // params
    BindingKind::SampledImage,  // volume
    BindingKind::TexelBuffer4,  // lut_quads
    BindingKind::TexelBuffer,   // cell_empty
    BindingKind::TexelBuffer,   // volume_words
    BindingKind::TexelBuffer,   // brick_slots
    BindingKind::StorageBuffer, // brick_marks
    BindingKind::TexelBuffer,   // atlas_page_1
    BindingKind::TexelBuffer,   // atlas_page_2
    BindingKind::TexelBuffer,   // atlas_page_3
];

/// `VOLUME_BINDINGS` followed by a kernel's own bindings `own`: its whole list.
pub const fn with_volume_bindings<const N: usize, const ALL: usize>(own: [BindingKind; N]) -> [BindingKind; ALL] {
    assert!(ALL == VOLUME_BINDING_COUNT + N, "a kernel's bindings are the volume's and its own");
    let mut all = [BindingKind::StorageBuffer; ALL];
    let mut i = 0;
    while i < ALL {
        all[i] = if i < VOLUME_BINDING_COUNT { VOLUME_BINDINGS[i] } else { own[i - VOLUME_BINDING_COUNT] };
        i += 1;
    }
    all
}

/// What the volume's binding group binds (`RayInputs::volume_bindings`).
#[derive(Clone, Copy)]
pub struct VolumeBindings<'a> {
    /// The `RaycastParams` block.
    pub params: &'a Buffer,
    /// The transfer-function table.
    pub lut: &'a Buffer,
    /// Each macro cell's reach (0: not empty).
    pub cell_empty: &'a Buffer,
    /// The volume on the device.
    pub volume: &'a GpuVolume,
}

impl<'a> VolumeBindings<'a> {
    /// The group's bindings in slot order (`VOLUME_BINDINGS`).
    pub fn list(&self) -> [Binding<'a>; VOLUME_BINDING_COUNT] {
        let v = self.volume;
        [
            Binding::Buffer(self.params),
            Binding::Image(&v.image),
            Binding::Buffer(self.lut),
            Binding::Buffer(self.cell_empty),
            Binding::Buffer(&v.words),
            Binding::Buffer(&v.brick_slots),
            Binding::Buffer(&v.brick_marks),
            Binding::Buffer(&v.pages[0]),
            Binding::Buffer(&v.pages[1]),
            Binding::Buffer(&v.pages[2]),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::MacroCells;
    use crate::data::transfer::{Domain, TransferFunction};
    use crate::shaders::interface::MAX_STRIDE_LOG2;

    /// A faint haze with a thin, nearly opaque shell at the middle value: a cell in the haze
    /// takes the longest step, one whose values reach the shell one step, however little of the
    /// shell it holds, and a cell of one value any stride.
    #[test]
    fn a_cell_that_reaches_the_shell_keeps_the_finest_step() {
        let haze = TransferFunction {
            name: "haze".into(),
            colour: vec![(0.0, [0.9, 0.8, 0.7])],
            opacity: vec![(0.0, 0.01), (0.47, 0.01), (0.5, 0.8), (0.53, 0.01), (1.0, 0.01)],
            domain: Domain::Normalised,
        };
        let lut = haze.lut(256, 1.0, (0.0, 1.0));
        let cells = MacroCells { dims: [4, 1, 1], edge: 4, bounds: vec![(0.1, 0.4), (0.3, 0.48), (0.6, 0.9), (0.75, 0.75)] };
        assert_eq!(cells.strides(&lut, 0.0, 1.0, 0.02), vec![MAX_STRIDE_LOG2, 0, MAX_STRIDE_LOG2, MAX_STRIDE_LOG2]);
        // No tolerance: only a cell whose every value looks the same takes a longer step.
        assert_eq!(cells.strides(&lut, 0.0, 1.0, 0.0), vec![MAX_STRIDE_LOG2, 0, MAX_STRIDE_LOG2, MAX_STRIDE_LOG2]);
        // A cell that spans a ramp of opacity from 0.01 to 0.5: 0.49 per step, no longer step
        // within 0.02, two within 1.
        let ramp = TransferFunction { opacity: vec![(0.0, 0.01), (1.0, 0.5)], ..haze };
        let lut = ramp.lut(256, 1.0, (0.0, 1.0));
        let cells = MacroCells { dims: [1, 1, 1], edge: 4, bounds: vec![(0.0, 1.0)] };
        assert_eq!(cells.strides(&lut, 0.0, 1.0, 0.02), vec![0]);
        assert_eq!(cells.strides(&lut, 0.0, 1.0, 1.0), vec![1]);
    }
}
