//! The `raycast` stage: framed ray casting, one ray per pixel. Owns the kernel, its
//! bindings and dispatch size, and prepares the parameters and the macro-cell map that
//! the CPU reference (`reference::raycast`) consumes too.

use glam::DVec3;

use crate::data::camera::Camera;
use crate::gpu::{Binding, BindingKind, Buffer, Context, GpuError, Kernel, KernelDesc, Recorder, SpecConstant};
use crate::shaders;
use crate::types::RaycastParams;
use crate::data::settings::{Classification, ImageSettings, LutPrecision, RaycastSettings, SamplerSettings, VolumeMemory};
use crate::framed::gpu_volume::{cell_edge, with_volume_bindings, GpuVolume, VolumeBindings};
use crate::data::volume::Volume;
use crate::framed::part::Part;

/// Entries of the transfer-function lookup table.
pub const LUT_ENTRIES: usize = crate::shaders::interface::LUT_ENTRIES as usize;

/// The table the march classifies by, as the kernels read it (and the CPU reference).
#[derive(Clone, Copy, Debug)]
pub enum Table<'a> {
    /// Each sample's value through the 1-D table, linear between entries.
    Post(&'a [[f32; 4]]),
    /// Each step's segment through the pre-integrated table (`preintegrate`): N x N entries,
    /// front-major, colour premultiplied, bilinear between entries.
    Preintegrated(&'a [[f32; 4]]),
}

impl Table<'_> {
    /// The entries a side: the 1-D table's length, the pre-integrated table's side.
    pub fn side(&self) -> usize {
        match self {
            Table::Post(lut) => lut.len(),
            Table::Preintegrated(table) => (table.len() as f64).sqrt().round() as usize,
        }
    }
}

/// How long the march's steps are, as the kernels take them (and the CPU reference).
#[derive(Clone, Copy, Debug)]
pub enum Steps<'a> {
    /// Every step `raycast.step` long.
    Fixed,
    /// Adaptive steps (`raycast.adaptive`): each macro cell's word, x fastest, whose bits from
    /// CELL_STRIDE_SHIFT up hold the log2 of the most steps a step from the cell may span
    /// (`MacroCells::strides`).
    Adaptive(&'a [u32]),
}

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
    /// Each step's segment classified by the pre-integrated table (PREINTEGRATED,
    /// `preintegrate`), not each sample by the 1-D table.
    pub preintegrated: bool,
    /// Steps lengthened where the macro cell allows (ADAPTIVE, `raycast.adaptive` above 0;
    /// `MacroCells::strides`).
    pub adaptive: bool,
    /// The march clipped to a part of the volume (CLIPPED, sort-last: `RenderSettings::part`).
    pub clipped: bool,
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
            preintegrated: raycast.classification == Classification::Preintegrated,
            adaptive: raycast.adaptive > 0.0,
            clipped: false,
        }
    }

    /// Whether the table is kept in half pairs on this device (LUT_HALF, `table_texels`; the
    /// pre-integrated table too, its pairs along a row).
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
    /// The scene's `[image]` keys.
    pub image: ImageSettings,
    /// The scene's `[raycast]` keys.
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
    /// The part of the volume these rays are cast through, where the volume rendered is one
    /// part of a whole (sort-last, `distributed`): not a scene key.
    pub part: Option<Part>,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings { image: ImageSettings::default(), raycast: RaycastSettings::default(), seed: SamplerSettings::default().seed, aspect: None, brick_steps: false, part: None }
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
        RaycastVariant { clipped: self.part.is_some(), ..RaycastVariant::of(&self.raycast, self.brick_steps) }
    }

    /// Image width and height in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.image.width, self.image.height)
    }
}

/// Longest ray we allow, in loop iterations; a finer step over a larger volume is refused.
pub const MAX_STEPS: u32 = 1 << 24;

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
    if !(0.0..=1.0).contains(&r.adaptive) {
        return Err(format!("adaptive steps' error {} must lie in 0 (off) ..= 1", r.adaptive));
    }
    if r.adaptive > 0.0 && !r.empty_space_skipping {
        return Err("adaptive steps read the macro cells of empty-space skipping: turn it on (raycast.empty_space_skipping = true) or the adaptive steps off (raycast.adaptive = 0)".into());
    }
    // A part (sort-last) lies in the whole volume's world box, its voxels as the whole's.
    let whole_dims = settings.part.map_or(volume.dims, |part| part.whole_dims);
    if let Some(part) = settings.part {
        if part.dims != volume.dims {
            return Err(format!("a part of {:?} voxels given a volume of {:?}", part.dims, volume.dims));
        }
        if r.classification == Classification::Preintegrated || r.adaptive > 0.0 {
            return Err("a part of a volume (sort-last) is rendered post-classified with fixed steps: its steps at the faces between parts would differ from the whole volume's".into());
        }
    }
    let as_dvec = |d: [u32; 3]| DVec3::new(d[0] as f64, d[1] as f64, d[2] as f64);
    let size = DVec3::from_array(crate::data::volume::world_size(whole_dims, volume.spacing));
    let dims = as_dvec(whole_dims);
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
    let origin = settings.part.map_or(DVec3::ZERO, |part| as_dvec(part.origin));
    let local_dims = as_dvec(volume.dims);
    let (value_offset, value_scale) = value_mapping(volume);
    let v4 = |v: DVec3| [v.x as f32, v.y as f32, v.z as f32, 0.0];
    let bg = settings.image.background.0;
    Ok(RaycastParams {
        eye_voxel: v4(eye_voxel - origin),
        forward: v4(basis.forward),
        right: v4(basis.right * tan * aspect),
        up: v4(basis.up * tan),
        world_to_voxel: v4(world_to_voxel),
        dims: v4(local_dims),
        skip_box_min: [0.0; 4],
        skip_box_max: v4(local_dims),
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
        part_eye: match settings.part {
            Some(_) => [eye_voxel.x as f32, eye_voxel.y as f32, eye_voxel.z as f32, 1.0],
            None => [0.0; 4],
        },
        part_min: settings.part.map_or([0.0; 4], |part| v4(as_dvec(part.min))),
        // w: the axes whose high face the part shares with another (bit a for axis a).
        part_max: settings.part.map_or([0.0; 4], |part| {
            let shared = (0..3).filter(|&a| part.max[a] < part.whole_dims[a]).map(|a| 1 << a).sum::<u32>();
            [part.max[0] as f32, part.max[1] as f32, part.max[2] as f32, shared as f32]
        }),
    })
}

/// The transfer-function table as the kernels keep it: with `half` each value rounded to f16
/// (what LUT_HALF unpacks, so the CPU reference reads the same floats), else as given.
pub fn lut_as_kept(lut: Vec<[f32; 4]>, half: bool) -> Vec<[f32; 4]> {
    use crate::frameless::deep_buffer::{f16_to_f32, f32_to_f16};
    if !half {
        return lut;
    }
    lut.into_iter().map(|entry| entry.map(|v| f16_to_f32(f32_to_f16(v)))).collect()
}

/// The 1-D table's texels (`lut.glsl`): `table_texels` of one row.
pub fn lut_texels(lut: &[[f32; 4]], half: bool) -> Vec<u32> {
    table_texels(lut, lut.len().max(1), half)
}

/// A table's texels (`lut.glsl`), its entries in rows of `side`: four f32 words an entry; with
/// `half`, each entry beside the next of its row (the last beside itself) as eight halves, x y
/// of one word the low and high half.
pub fn table_texels(table: &[[f32; 4]], side: usize, half: bool) -> Vec<u32> {
    use crate::frameless::deep_buffer::f32_to_f16;
    if !half {
        return table.iter().flatten().map(|v| v.to_bits()).collect();
    }
    let pack = |a: f32, b: f32| f32_to_f16(a) as u32 | (f32_to_f16(b) as u32) << 16;
    (0..table.len())
        .flat_map(|i| {
            let next = if (i + 1) % side == 0 || i + 1 == table.len() { i } else { i + 1 };
            let (a, b) = (table[i], table[next]);
            [pack(a[0], a[1]), pack(a[2], a[3]), pack(b[0], b[1]), pack(b[2], b[3])]
        })
        .collect()
}

/// What `raycast` binds, slot by slot: the volume's group, then the image, the rays' record,
/// the brick steps and the pending rays.
pub const BINDINGS: [BindingKind; 14] = with_volume_bindings([BindingKind::StorageBuffer; 4]);

/// The compiled `raycast` kernel of one variant.
pub struct Raycast {
    kernel: Kernel,
    /// The variant it was compiled for.
    pub variant: RaycastVariant,
}

/// Buffers one dispatch reads and writes.
pub struct RaycastBindings<'a> {
    /// The volume's binding group.
    pub volume: VolumeBindings<'a>,
    /// The image written, four f32 a pixel.
    pub colour: &'a Buffer,
    /// Each ray's hit bit and samples taken.
    pub ray_info: &'a Buffer,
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
                    SpecConstant::bool("PREINTEGRATED", variant.preintegrated),
                    SpecConstant::bool("ADAPTIVE", variant.adaptive),
                    SpecConstant::bool("CLIPPED", variant.clipped),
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
                bindings.volume.list().as_slice(),
                &[Binding::Buffer(bindings.colour), Binding::Buffer(bindings.ray_info), Binding::Buffer(bindings.brick_steps), Binding::Buffer(bindings.ray_pending)],
            ]
            .concat(),
            &(),
            [width, height, 1],
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::framed::bricks::*;
    use crate::framed::gpu_volume::*;

    /// In half pairs, texel i holds entries i and i + 1 (the last entry twice at the end),
    /// each value as the f16 that `lut_as_kept` rounds it to; f32 texels are the bits.
    #[test]
    fn the_table_texels_hold_each_entry_beside_the_next() {
        use crate::frameless::deep_buffer::f16_to_f32;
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
        // A table of rows (the pre-integrated one): each entry beside the next of its row, the
        // row's last beside itself.
        let square: Vec<[f32; 4]> = (0..9).map(|i| [i as f32, 0.0, 0.0, 0.5]).collect();
        let texels = table_texels(&square, 3, true);
        let pairs: Vec<(f32, f32)> = (0..9).map(|i| (f16_to_f32(texels[4 * i] as u16), f16_to_f32(texels[4 * i + 2] as u16))).collect();
        assert_eq!(pairs, [(0.0, 1.0), (1.0, 2.0), (2.0, 2.0), (3.0, 4.0), (4.0, 5.0), (5.0, 5.0), (6.0, 7.0), (7.0, 8.0), (8.0, 8.0)]);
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
