//! The `raycast` stage: framed ray casting, one ray per pixel. Owns the kernel, its
//! bindings and dispatch size, and prepares the parameters and the macro-cell map that
//! the CPU reference (`reference::raycast`) consumes too.

use glam::DVec3;

use crate::camera::Camera;
use crate::gpu::{Binding, BindingKind, Buffer, Context, GpuError, Image, Kernel, KernelDesc, Recorder, SpecConstant, TexelFormat};
use crate::shaders;
use crate::types::RaycastParams;
use crate::settings::{ImageSettings, LutPrecision, RaycastSettings, SamplerSettings, VolumeMemory};
use crate::stream::{self, BrickStream};
use crate::volume::{Volume, VoxelData};

/// Edge of a brick of a bricked volume in voxels, and the words of its slot.
pub use crate::shaders::interface::{BRICK_EDGE, BRICK_WORDS};
const _: () = assert!(1 << crate::shaders::interface::BRICK_SHIFT == BRICK_EDGE && crate::shaders::interface::BRICK_APRON_EDGE == BRICK_EDGE + 1, "BRICK_SHIFT is log2 of BRICK_EDGE, the apron one voxel");

/// Edge of a macro cell in voxels: FINE_CELL_EDGE where the volume has at most FINE_CELLS of
/// them, CELL_EDGE otherwise (`cell_edge`). Finer cells skip more of the transparent samples
/// (blobs 256^3: 25% fewer) for 8x the cells; a power of two (the kernels find a cell by a shift).
pub const CELL_EDGE: u32 = 8;
pub const FINE_CELL_EDGE: u32 = 4;
pub const FINE_CELLS: u64 = 1 << 22;

/// The macro-cell edge of a volume of `dims` voxels (see CELL_EDGE).
pub fn cell_edge(dims: [u32; 3]) -> u32 {
    let cells = dims.iter().map(|&d| d.div_ceil(FINE_CELL_EDGE) as u64).product::<u64>();
    if cells <= FINE_CELLS { FINE_CELL_EDGE } else { CELL_EDGE }
}

/// Entries of the transfer-function lookup table.
pub const LUT_ENTRIES: usize = crate::shaders::interface::LUT_ENTRIES as usize;

/// Effects compiled into the kernel (specialization constants), derived from the scene's
/// `[raycast]` keys by `of`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RaycastVariant {
    /// Gradient (central difference) Blinn-Phong shading with a headlight.
    pub shading: bool,
    /// Skip macro cells whose values all map to zero opacity.
    pub empty_space_skipping: bool,
    /// Trilinear interpolation by the texture unit instead of eight texelFetch: faster,
    /// but the device's filter precision decides the accuracy.
    pub hardware_filter: bool,
    /// Where the volume is read from (resolved by `GpuVolume::upload`).
    pub volume_memory: VolumeMemory,
    /// Largest brick atlas in MiB for a volume in bricks (0: what a storage buffer holds); a
    /// volume with more bricks than the atlas holds is streamed (`stream`).
    pub atlas_mb: u32,
    /// MiB of bricks a streamed volume uploads at most per step (at least one brick).
    pub upload_mb: u32,
    /// Count the samples each brick serves (BRICK_STEPS, a bricked volume; `Frame::brick_steps`):
    /// a measurement, never on by default.
    pub brick_steps: bool,
    /// How the transfer-function table is kept (LUT_HALF; resolved by `lut_half`).
    pub lut: LutPrecision,
}

impl RaycastVariant {
    /// The effects `[raycast]` asks for, with BRICK_STEPS where `brick_steps` (a measurement).
    pub fn of(raycast: &RaycastSettings, brick_steps: bool) -> RaycastVariant {
        RaycastVariant {
            shading: raycast.shading,
            empty_space_skipping: raycast.empty_space_skipping,
            hardware_filter: raycast.hardware_filter,
            volume_memory: raycast.volume_memory,
            atlas_mb: raycast.atlas_mb,
            upload_mb: raycast.upload_mb,
            brick_steps,
            lut: raycast.lut,
        }
    }

    /// Whether the table is kept in half pairs on this device (LUT_HALF, `lut_texels`).
    pub fn lut_half(&self, info: &crate::gpu::DeviceInfo) -> bool {
        match self.lut {
            LutPrecision::Auto => info.kind == crate::gpu::DeviceKind::Cpu,
            LutPrecision::F32 => false,
            LutPrecision::Half => true,
        }
    }
}

/// Whether a volume too large for the device may be streamed in bricks (`stream`): the volume
/// memory `raycast` asks for lets it be bricked, and no hardware filter reads an image.
pub fn streamable(raycast: &RaycastSettings) -> bool {
    matches!(raycast.volume_memory, VolumeMemory::Auto | VolumeMemory::Bricks) && !raycast.hardware_filter
}

/// What one framed render draws: the scene's `[image]` and `[raycast]` keys as they are
/// (`settings::sections` declares them), the jitter's seed (`sampler.seed`), the shape of the
/// image the rays span and a measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub image: ImageSettings,
    pub raycast: RaycastSettings,
    /// Seed of the sub-pixel jitter's hash.
    pub seed: u32,
    /// The shape (width / height) of the image the rays span, where it is not this one's:
    /// an image made smaller than it is shown (`sampler.image_sample_distance`) keeps the
    /// shown image's field of view although its rounded sides may differ a little in shape.
    /// `None`: width / height.
    pub aspect: Option<f64>,
    /// Count the samples each brick serves (`RaycastVariant::brick_steps`): a measurement of
    /// `bench --only scaling`, not a scene key.
    pub brick_steps: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings { image: ImageSettings::default(), raycast: RaycastSettings::default(), seed: SamplerSettings::default().seed, aspect: None, brick_steps: false }
    }
}

impl RenderSettings {
    /// The defaults at another image size.
    pub fn sized(width: u32, height: u32) -> RenderSettings {
        RenderSettings::default().with(|s| {
            s.image.width = width;
            s.image.height = height;
        })
    }

    /// These settings with `change` made to them.
    pub fn with(&self, change: impl FnOnce(&mut RenderSettings)) -> RenderSettings {
        let mut changed = self.clone();
        change(&mut changed);
        changed
    }

    /// The kernel variant these settings compile.
    pub fn variant(&self) -> RaycastVariant {
        RaycastVariant::of(&self.raycast, self.brick_steps)
    }

    /// Image width and height in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.image.width, self.image.height)
    }
}

/// Longest ray we allow, in loop iterations; a finer step over a larger volume is refused.
pub const MAX_STEPS: u32 = 1 << 24;

/// Per-cell value bounds of a volume, including the one-voxel apron that trilinear
/// interpolation reads, so a cell's bounds hold every value sampled inside it.
pub struct MacroCells {
    pub dims: [u32; 3],
    /// Edge of a cell in voxels (`cell_edge`).
    pub edge: u32,
    pub bounds: Vec<(f64, f64)>,
}

impl MacroCells {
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

/// Transfer-function coordinate mapping: x = (value - offset) * scale spans the value range.
pub fn value_mapping(volume: &Volume) -> (f64, f64) {
    let (lo, hi) = volume.value_range;
    if hi > lo {
        (lo, 1.0 / (hi - lo))
    } else {
        (lo, 1.0)
    }
}

/// Builds the kernel's parameters for `camera`; the CPU reference reads the same struct.
pub fn params(volume: &Volume, camera: &Camera, settings: &RenderSettings, lut_entries: usize) -> Result<RaycastParams, String> {
    camera.validate()?;
    let (width, height) = settings.size();
    if width == 0 || height == 0 {
        return Err("the image must be at least 1x1 pixels".into());
    }
    let r = &settings.raycast;
    if !(r.step.is_finite() && r.step > 0.0) {
        return Err(format!("step {} must be a positive number of voxels", r.step));
    }
    if !(0.0..=0.5).contains(&r.jitter) {
        return Err(format!("jitter {} must lie in 0 .. 0.5 pixels", r.jitter));
    }
    if !(r.ert > 0.0 && r.ert <= 1.0) {
        return Err(format!("early-termination threshold {} must lie in (0, 1]", r.ert));
    }
    let size = DVec3::from_array(volume.world_size());
    let dims = DVec3::new(volume.dims[0] as f64, volume.dims[1] as f64, volume.dims[2] as f64);
    let world_to_voxel = dims / size;
    let voxel_world = (size / dims).min_element();
    let step_world = r.step * voxel_world;
    let diagonal = size.length();
    let lattice = (diagonal / step_world).ceil() + 4.0;
    if lattice > MAX_STEPS as f64 {
        return Err(format!(
            "step {} voxels gives {lattice:.0} samples per ray, more than the {MAX_STEPS} allowed; use a larger step",
            r.step
        ));
    }
    let basis = camera.basis();
    let tan = (camera.fov_y_degrees.to_radians() / 2.0).tan();
    let aspect = settings.aspect.unwrap_or(width as f64 / height as f64);
    let eye_voxel = (camera.eye + size / 2.0) * world_to_voxel;
    let (value_offset, value_scale) = value_mapping(volume);
    let v4 = |v: DVec3| [v.x as f32, v.y as f32, v.z as f32, 0.0];
    let bg = settings.image.background.0;
    Ok(RaycastParams {
        eye_voxel: v4(eye_voxel),
        forward: v4(basis.forward),
        right: v4(basis.right * tan * aspect),
        up: v4(basis.up * tan),
        world_to_voxel: v4(world_to_voxel),
        dims: v4(dims),
        skip_box_min: [0.0; 4],
        skip_box_max: v4(dims),
        background: [bg[0] as f32, bg[1] as f32, bg[2] as f32, 1.0],
        cell_dims: [1, 1, 1, cell_edge(volume.dims)],
        image: [width, height, lut_entries as u32, 0],
        step_world: step_world as f32,
        ert_threshold: r.ert as f32,
        value_offset: value_offset as f32,
        value_scale: value_scale as f32,
        jitter: r.jitter as f32,
        jitter_seed: settings.seed,
        max_steps: lattice as u32,
        pad0: 0,
    })
}

/// The volume as the kernels read it: a 3-D image, or a storage buffer (`VolumeMemory`);
/// the other binding holds a placeholder.
pub struct GpuVolume {
    pub image: Image,
    pub words: Buffer,
    /// Whether the kernels read `words` (VOLUME_BUFFER), whether it holds packed neighbours
    /// (VOLUME_NEIGHBOURS), whether in bricks (BRICKED), and the bytes of a voxel.
    pub in_buffer: bool,
    pub neighbours: bool,
    pub bricked: bool,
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
    pub atlas_pages: u32,
    pub page_slots: u32,
    pub cells: MacroCells,
}

/// Pages (storage buffers) a streamed atlas may span: one storage buffer's range each.
pub const MAX_ATLAS_PAGES: u64 = 4;

impl GpuVolume {
    /// Uploads the volume where `memory` says, `Auto` resolved for this device: a buffer on a
    /// CPU device where it fits and the hardware filter is not asked for, an image otherwise.
    /// A bricked volume with more bricks than the atlas holds (`variant.atlas_mb`, or a storage
    /// buffer), or one that fits no image (`Auto`), is streamed.
    pub fn upload(ctx: &Context, volume: &Volume, variant: &RaycastVariant) -> Result<GpuVolume, GpuError> {
        let (memory, hardware_filter) = (variant.volume_memory, variant.hardware_filter);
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
        let asked = if variant.atlas_mb > 0 { (variant.atlas_mb as u64 * 1048576 / slot_bytes).max(1) } else { u64::MAX };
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
            let stream = BrickStream::new(ctx, volume, stream_slots as u32, page_slots as u32, variant.upload_mb as f64, &brick_marks)?;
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

/// The transfer-function table as the kernels keep it: with `half` each value rounded to f16
/// (what LUT_HALF unpacks, so the CPU reference reads the same floats), else as given.
pub fn lut_as_kept(lut: Vec<[f32; 4]>, half: bool) -> Vec<[f32; 4]> {
    use crate::deep_buffer::{f16_to_f32, f32_to_f16};
    if !half {
        return lut;
    }
    lut.into_iter().map(|entry| entry.map(|v| f16_to_f32(f32_to_f16(v)))).collect()
}

/// The table's texels (`lut.glsl`): four f32 words an entry; with `half`, entry i beside
/// entry min(i + 1, last) as eight halves, x y of one word the low and high half.
pub fn lut_texels(lut: &[[f32; 4]], half: bool) -> Vec<u32> {
    use crate::deep_buffer::f32_to_f16;
    if !half {
        return lut.iter().flatten().map(|v| v.to_bits()).collect();
    }
    let pack = |a: f32, b: f32| f32_to_f16(a) as u32 | (f32_to_f16(b) as u32) << 16;
    (0..lut.len())
        .flat_map(|i| {
            let (a, b) = (lut[i], lut[(i + 1).min(lut.len() - 1)]);
            [pack(a[0], a[1]), pack(a[2], a[3]), pack(b[0], b[1]), pack(b[2], b[3])]
        })
        .collect()
}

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

/// What `raycast` binds, slot by slot.
pub const BINDINGS: [BindingKind; 14] = [
    BindingKind::UniformBuffer, // params
    BindingKind::SampledImage,  // volume
    BindingKind::TexelBuffer4, // lut
    BindingKind::TexelBuffer,   // cell_empty
    BindingKind::StorageBuffer, // colour
    BindingKind::StorageBuffer, // ray_info
    BindingKind::TexelBuffer,   // volume words
    BindingKind::TexelBuffer,   // brick slots
    BindingKind::StorageBuffer, // brick marks
    BindingKind::TexelBuffer,   // atlas page 1
    BindingKind::TexelBuffer,   // atlas page 2
    BindingKind::TexelBuffer,   // atlas page 3
    BindingKind::StorageBuffer, // brick steps
    BindingKind::StorageBuffer, // ray pending
];

/// The compiled `raycast` kernel of one variant.
pub struct Raycast {
    kernel: Kernel,
    pub variant: RaycastVariant,
}

/// Buffers one dispatch reads and writes.
pub struct RaycastBindings<'a> {
    pub params: &'a Buffer,
    pub volume: &'a Image,
    pub lut: &'a Buffer,
    pub cell_empty: &'a Buffer,
    pub colour: &'a Buffer,
    pub ray_info: &'a Buffer,
    /// The volume's storage buffer (a placeholder when it is an image).
    pub words: &'a Buffer,
    /// The slot of each brick (a placeholder unless bricked).
    pub brick_slots: &'a Buffer,
    /// The bricks read and missed (a placeholder unless streamed).
    pub brick_marks: &'a Buffer,
    /// Pages 1 to 3 of a streamed atlas (placeholders where it has fewer).
    pub pages: &'a [Buffer; 3],
    /// The samples of each brick (with `brick_steps`; a placeholder otherwise).
    pub brick_steps: &'a Buffer,
    /// Per pixel, whether the ray took a missing brick's mean (streamed; a placeholder otherwise).
    pub ray_pending: &'a Buffer,
}

impl Raycast {
    /// The kernel of `variant`, with sub-pixel jitter compiled in when `jitter`.
    pub fn new(ctx: &Context, variant: RaycastVariant, jitter: bool, volume: &GpuVolume) -> Result<Raycast, GpuError> {
        let kernel = Kernel::new(
            ctx,
            &KernelDesc {
                name: "raycast",
                spirv: shaders::RAYCAST,
                bindings: &BINDINGS,
                push: &[],
                spec_constants: &[
                    SpecConstant::bool("SHADING", variant.shading),
                    SpecConstant::bool("EMPTY_SPACE_SKIPPING", variant.empty_space_skipping),
                    SpecConstant::bool("HARDWARE_FILTER", variant.hardware_filter),
                    SpecConstant::bool("JITTER", jitter),
                    SpecConstant::bool("VOLUME_BUFFER", volume.in_buffer),
                    SpecConstant::new("VOXEL_BYTES", volume.voxel_bytes),
                    SpecConstant::bool("VOLUME_NEIGHBOURS", volume.neighbours),
                    SpecConstant::bool("BRICKED", volume.bricked),
                    SpecConstant::bool("STREAMED", volume.streamed()),
                    SpecConstant::new("ATLAS_PAGES", volume.atlas_pages),
                    SpecConstant::new("ATLAS_PAGE_SLOTS", volume.page_slots),
                    SpecConstant::bool("BRICK_STEPS", variant.brick_steps && volume.bricked),
                    SpecConstant::bool("LUT_HALF", variant.lut_half(ctx.info())),
                ],
            },
        )?;
        Ok(Raycast { kernel, variant })
    }

    /// Records one ray per pixel of a `width` x `height` image.
    pub fn record<'a>(&'a self, recorder: &mut Recorder<'a>, bindings: &RaycastBindings<'a>, width: u32, height: u32) {
        recorder.dispatch(
            &self.kernel,
            &[
                Binding::Buffer(bindings.params),
                Binding::Image(bindings.volume),
                Binding::Buffer(bindings.lut),
                Binding::Buffer(bindings.cell_empty),
                Binding::Buffer(bindings.colour),
                Binding::Buffer(bindings.ray_info),
                Binding::Buffer(bindings.words),
                Binding::Buffer(bindings.brick_slots),
                Binding::Buffer(bindings.brick_marks),
                Binding::Buffer(&bindings.pages[0]),
                Binding::Buffer(&bindings.pages[1]),
                Binding::Buffer(&bindings.pages[2]),
                Binding::Buffer(bindings.brick_steps),
                Binding::Buffer(bindings.ray_pending),
            ],
            &(),
            [width, height, 1],
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In half pairs, texel i holds entries i and i + 1 (the last entry twice at the end),
    /// each value as the f16 that `lut_as_kept` rounds it to; f32 texels are the bits.
    #[test]
    fn the_table_texels_hold_each_entry_beside_the_next() {
        use crate::deep_buffer::f16_to_f32;
        let lut: Vec<[f32; 4]> = (0..5).map(|i| [i as f32 / 7.0, 0.1, 1.0 - i as f32 / 9.0, 1e-5 * i as f32]).collect();
        let kept = lut_as_kept(lut.clone(), true);
        let texels = lut_texels(&kept, true);
        assert_eq!(texels.len(), 4 * lut.len());
        let halves = |w: u32| [f16_to_f32(w as u16), f16_to_f32((w >> 16) as u16)];
        for i in 0..lut.len() {
            let t = &texels[4 * i..4 * i + 4];
            let (a, b) = ([halves(t[0]), halves(t[1])].concat(), [halves(t[2]), halves(t[3])].concat());
            assert_eq!(a, kept[i].to_vec(), "entry {i}");
            assert_eq!(b, kept[(i + 1).min(lut.len() - 1)].to_vec(), "entry after {i}");
            for c in 0..4 {
                assert!((kept[i][c] - lut[i][c]).abs() <= lut[i][c].abs() / 2048.0 + 6e-8, "entry {i} channel {c}: {} rounded to {}", lut[i][c], kept[i][c]);
            }
        }
        assert_eq!(lut_texels(&lut, false), lut.iter().flatten().map(|v| v.to_bits()).collect::<Vec<u32>>());
        assert_eq!(lut_as_kept(lut.clone(), false), lut);
    }

    /// Every word a sample of voxel (x, y, z) reads unbricked, itself and its neighbours one
    /// row and one slice on (clamped at the far faces), lies at the offsets `sample_trilinear`
    /// computes for the tiled layout (the same integer steps, written out here).
    #[test]
    fn the_tiled_words_hold_every_voxel_where_the_kernel_reads_it() {
        for dims in [[1, 1, 1], [70, 33, 65], [4, 4, 4], [5, 1, 3], [1, 9, 2], [17, 18, 19]] {
            let [w, h, d] = dims.map(|n| n as usize);
            let packed: Vec<u32> = (0..(w * h * d) as u32).map(|i| i.wrapping_mul(2_654_435_761)).collect();
            let tiled = tile_words(dims, &packed);
            assert_eq!(tiled.len() as u64, tiled_words(dims));
            let tiles_x = (dims[0] + 3) >> 2;
            let slice = (tiles_x * ((dims[1] + 3) >> 2)) << 4;
            let at = |x: u32, y: u32| (((y >> 2) * tiles_x) << 4) + ((y & 3) << 2) + (((x >> 2) << 4) | (x & 3));
            for z in 0..dims[2] {
                for y in 0..dims[1] {
                    for x in 0..dims[0] {
                        let (y1, z1) = ((y + 1).min(dims[1] - 1), (z + 1).min(dims[2] - 1));
                        let first = z * slice + at(x, y);
                        let (row, next_slice) = (at(x, y1) - at(x, y), (z1 - z) * slice);
                        let global = |y: u32, z: u32| packed[((z * dims[1] + y) * dims[0] + x) as usize];
                        let word = |i: u32| tiled[i as usize];
                        assert_eq!(
                            [word(first), word(first + row), word(first + next_slice), word(first + next_slice + row)],
                            [global(y, z), global(y1, z), global(y, z1), global(y1, z1)],
                            "{dims:?} at ({x}, {y}, {z})"
                        );
                    }
                }
            }
        }
    }

    /// The reach of an empty cell is its Chebyshev distance to the nearest non-empty cell
    /// (brute force), so the cube of reach - 1 cells around it holds only empty cells, and at
    /// least one cell at distance reach is not empty unless the cap or the grid ends it.
    #[test]
    fn the_reach_of_an_empty_cell_is_its_chessboard_distance_to_a_visible_one() {
        let mut state = 12345u32;
        for (dims, density) in [([7, 5, 6], 20u32), ([16, 3, 9], 3), ([1, 1, 1], 100), ([4, 4, 4], 0), ([9, 9, 1], 1)] {
            let [w, h, d] = dims.map(|n| n as usize);
            let empty: Vec<u32> = (0..w * h * d)
                .map(|_| {
                    state = crate::reference::pcg_hash(state);
                    (state % 100 >= density) as u32
                })
                .collect();
            let reach = chessboard_reach(dims, &empty);
            let visible: Vec<[i64; 3]> = (0..w * h * d).filter(|&i| empty[i] == 0).map(|i| [(i % w) as i64, (i / w % h) as i64, (i / (w * h)) as i64]).collect();
            for i in 0..w * h * d {
                let c = [(i % w) as i64, (i / w % h) as i64, (i / (w * h)) as i64];
                let nearest = visible.iter().map(|v| (0..3).map(|a| (v[a] - c[a]).abs()).max().unwrap_or(0)).min();
                let expected = match nearest {
                    Some(n) => n as u32,
                    None => MAX_REACH,
                };
                assert_eq!(reach[i], expected, "{dims:?} cell {c:?}");
            }
        }
    }

    /// Every word a sample of voxel (x, y, z) reads, itself and its neighbours one row and one
    /// slice on (clamped at the volume's far faces), lies in the slot of the voxel's brick at
    /// the offsets `sample_trilinear` takes with BRICKED.
    #[test]
    fn the_brick_atlas_holds_every_voxel_with_its_apron() {
        for dims in [[1, 1, 1], [70, 33, 65], [32, 32, 32], [33, 1, 64], [5, 40, 2]] {
            let [w, h, d] = dims.map(|n| n as usize);
            let packed: Vec<u32> = (0..(w * h * d) as u32).map(|i| i.wrapping_mul(2_654_435_761)).collect();
            let atlas = brick_atlas(dims, &packed);
            let bricks = bricks_of(dims);
            assert_eq!(atlas.len(), bricks.iter().product::<u32>() as usize * BRICK_WORDS as usize);
            let edge = BRICK_EDGE as usize;
            let (row, slice) = (edge, edge * (edge + 1));
            for z in 0..d {
                for y in 0..h {
                    for x in 0..w {
                        let brick = ((z / edge) * bricks[1] as usize + y / edge) * bricks[0] as usize + x / edge;
                        let first = brick * BRICK_WORDS as usize + (z % edge) * slice + (y % edge) * row + x % edge;
                        let (y1, z1) = ((y + 1).min(h - 1), (z + 1).min(d - 1));
                        let global = |y: usize, z: usize| packed[(z * h + y) * w + x];
                        let (dy, dz) = ((y1 - y) * row, (z1 - z) * slice);
                        assert_eq!(
                            [atlas[first], atlas[first + dy], atlas[first + dz], atlas[first + dy + dz]],
                            [global(y, z), global(y1, z), global(y, z1), global(y1, z1)],
                            "{dims:?} at ({x}, {y}, {z})"
                        );
                    }
                }
            }
        }
    }
}
