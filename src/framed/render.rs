//! Framed rendering: everything one `frameless render` needs on the GPU, and the frame
//! it returns. The frame is recorded top to bottom in `FramedRenderer::render`: `raycast`,
//! then (an image made smaller than it is shown, `FramedRenderer::upscaled`) `upscale`.

use std::path::Path;

use crate::data::camera::Camera;
use crate::gpu::{Buffer, BufferUsage, Context, Recorder, StageTimes};
use crate::framed::raycast::{self, Raycast, RaycastBindings, RenderSettings, Steps, Table, LUT_ENTRIES};
use crate::framed::gpu_volume::{GpuVolume, VolumeBindings};
use crate::data::transfer::TransferFunction;
use crate::types::RaycastParams;
use crate::framed::preintegrate::{self, PREINTEGRATED_ENTRIES};
use crate::framed::upscale::Upscale;
use crate::data::volume::Volume;
use crate::Error;

/// One rendered image with its per-pixel ray statistics and GPU stage times.
pub struct Frame {
    /// The shown image's size (`colour`'s); the rays cast (`ray_info`) are of the made one.
    pub width: u32,
    /// See `width`.
    pub height: u32,
    /// Composited over the background; alpha is the accumulated opacity.
    pub colour: Vec<[f32; 4]>,
    /// Bit 31: the ray hit the volume box; bits 0..30: samples taken.
    pub ray_info: Vec<u32>,
    /// The scopes of every pass (a streamed volume renders until its bricks are in).
    pub times: StageTimes,
    /// How a streamed volume's bricks came in (none unless streamed).
    pub stream: Option<FramedStream>,
    /// The trilinear samples each brick served, x fastest (`RaycastVariant::brick_steps`, a
    /// bricked volume; the last pass).
    pub brick_steps: Option<Vec<u32>>,
}

/// The passes of a framed render of a streamed volume: each uploads what the one before it
/// found missing, until nothing is (or nothing more can be placed).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct FramedStream {
    /// Passes rendered.
    pub passes: u32,
    /// GPU time of the first pass (the first image, with brick means where bricks were
    /// missing) and of all passes (the complete one).
    pub first_ms: f64,
    /// See `first_ms`.
    pub total_ms: f64,
    /// Bricks missing in the last pass: 0 when the image is complete.
    pub missing: u32,
    /// Bricks uploaded over all passes.
    pub uploaded: u64,
    /// Bricks resident after the last pass.
    pub resident: u32,
    /// Slots the atlas holds.
    pub atlas_slots: u32,
    /// The storage buffers the atlas spans.
    pub atlas_pages: u32,
    /// The most bricks a pass uploads.
    pub upload_bricks: u32,
}

impl Frame {
    /// Pixels with a NaN or infinite channel.
    pub fn nan_pixels(&self) -> usize {
        self.colour.iter().filter(|p| p.iter().any(|c| !c.is_finite())).count()
    }

    /// Rays that hit the volume box.
    pub fn hit_pixels(&self) -> usize {
        self.ray_info.iter().filter(|&&r| r & 0x8000_0000 != 0).count()
    }

    /// Samples taken over all rays.
    pub fn samples(&self) -> u64 {
        self.ray_info.iter().map(|&r| (r & 0x7FFF_FFFF) as u64).sum()
    }

    /// 8-bit sRGB-agnostic RGB (values clamped to [0, 1] and rounded).
    pub fn rgb8(&self) -> Vec<u8> {
        self.colour
            .iter()
            .flat_map(|p| [p[0], p[1], p[2]].map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8))
            .collect()
    }

    /// Writes the image as an 8-bit RGB PNG, whole or not at all.
    pub fn write_png(&self, path: &Path) -> Result<(), Error> {
        write_png(path, self.width, self.height, &self.rgb8())
    }
}

/// Writes an 8-bit RGB PNG (whole or not at all).
pub fn write_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), Error> {
    let failed = |e: png::EncodingError| Error::Output(format!("{}: {e}", path.display()));
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(failed)?;
    writer.write_image_data(rgb).map_err(failed)?;
    writer.finish().map_err(failed)?;
    // Whole or not at all: a frame cut short by a full disk is never left behind.
    crate::write_whole(path, &bytes)
}

/// Reads an 8-bit PNG (grey, grey+alpha, RGB or RGBA; alpha ignored) as colours in [0, 1]:
/// (width, height, pixels, x fastest, top row first).
pub fn read_png(path: &Path) -> Result<(u32, u32, Vec<[f32; 4]>), Error> {
    let failed = |e: String| Error::Input(format!("{}: {e}", path.display()));
    let file = std::fs::File::open(path).map_err(|e| failed(e.to_string()))?;
    let mut decoder = png::Decoder::new(file);
    // Palette images become RGB, 16-bit samples 8-bit.
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().map_err(|e| failed(e.to_string()))?;
    let mut bytes = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut bytes).map_err(|e| failed(e.to_string()))?;
    let channels = match info.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => return Err(failed(format!("colour type {other:?} is not read"))),
    };
    let pixels = bytes[..info.buffer_size()]
        .chunks_exact(channels)
        .map(|p| {
            let c = |i: usize| p[if channels < 3 { 0 } else { i }] as f32 / 255.0;
            [c(0), c(1), c(2), 1.0]
        })
        .collect();
    Ok((info.width, info.height, pixels))
}

/// A volume on the GPU with its transfer function, macro-cell map and ray parameters:
/// what every ray-marching stage (`raycast`, `sample`) binds.
pub struct RayInputs {
    /// The volume on the device.
    pub volume_gpu: GpuVolume,
    /// The transfer-function table as the kernels keep it (what the reference reads): the 1-D
    /// table, or the pre-integrated one read back from the device (`preintegrated`).
    pub lut: Vec<[f32; 4]>,
    /// Whether `lut` is the pre-integrated table (`raycast.classification`), and the GPU time
    /// its `preintegrate` stage took, ms.
    pub preintegrated: Option<f64>,
    /// The table on the device.
    pub lut_buffer: Buffer,
    /// Each macro cell's word on the device: its reach, and with adaptive steps its stride.
    pub cell_empty: Buffer,
    /// The macro cells' words as uploaded (what the CPU reference reads adaptive steps' strides
    /// from, and `cpu_march` the reach).
    pub cell_words: Vec<u32>,
    /// The `RaycastParams` of the current camera.
    pub params_buffer: Buffer,
    skip_box: ([f32; 3], [f32; 3]),
    cell_dims: [u32; 4],
    /// The settings the rays are cast with.
    pub settings: RenderSettings,
    /// The volume on the host.
    pub volume: Volume,
}

impl RayInputs {
    /// Uploads `volume` and the table of `tf` for `settings`, refused before anything is uploaded where the settings or the device do not allow it.
    pub fn new(ctx: &Context, volume: Volume, tf: &TransferFunction, settings: RenderSettings) -> Result<RayInputs, Error> {
        let info = ctx.info();
        let variant = settings.variant();
        volume.check_fits(info.max_image_dimension_3d, info.device_local_heap_bytes, raycast::streamable(&settings.raycast))?;
        // Fail on bad settings before anything is uploaded.
        let probe = raycast::params(&volume, &Camera::orbit(0.0, 0.0, 2.5, 40.0), &settings, LUT_ENTRIES).map_err(Error::Settings)?;
        if let Some(limit) = info.loop_limit().filter(|&limit| probe.max_steps > limit) {
            return Err(Error::Settings(format!(
                "step {} voxels gives up to {} samples per ray, and {} ends a loop after {limit} iterations: use a step of at least {:.3} voxels",
                settings.raycast.step,
                probe.max_steps,
                info.driver_name,
                settings.raycast.step * probe.max_steps as f64 / limit as f64
            )));
        }
        let lut_half = variant.lut_half(info);
        // The table the march reads, on the device and as kept, and the 1-D table whose
        // transparent entries make the empty macro cells (the pre-integrated table's own: a
        // step between values the 1-D table makes transparent is transparent).
        let (lut, lut_buffer, transparent, preintegrated) = if variant.preintegrated {
            let tf1d = tf.lut(PREINTEGRATED_ENTRIES, 1.0, volume.source_range);
            let (table, times) = preintegrate::preintegrate(ctx, &tf1d, settings.raycast.step)?;
            let ms = Some(times.ms("preintegrate"));
            let kept = raycast::lut_as_kept(preintegrate::read_table(ctx, &table)?, lut_half);
            if lut_half {
                // In half pairs along each row, from the table read back.
                let texels = raycast::table_texels(&kept, PREINTEGRATED_ENTRIES, true);
                (kept, Buffer::with_data(ctx, "raycast.lut", bytemuck::cast_slice(&texels))?, tf1d, ms)
            } else {
                (kept, table, tf1d, ms)
            }
        } else {
            let lut = raycast::lut_as_kept(tf.lut(LUT_ENTRIES, settings.raycast.step, volume.source_range), lut_half);
            let buffer = Buffer::with_data(ctx, "raycast.lut", bytemuck::cast_slice(&raycast::lut_texels(&lut, lut_half)))?;
            (lut.clone(), buffer, lut, None)
        };
        let volume_gpu = GpuVolume::upload(ctx, &volume, &settings.raycast)?;
        let (offset, scale) = raycast::value_mapping(&volume);
        let (mut flags, mut box_min, mut box_max) = volume_gpu.cells.empty_reach(&transparent, offset, scale, volume.dims);
        if !variant.empty_space_skipping {
            flags.iter_mut().for_each(|f| *f = 0);
            box_min = [0.0; 3];
            box_max = volume.dims.map(|d| d as f32);
        } else if box_min[0] > box_max[0] {
            // Nothing is visible: a box outside the volume gives every ray an empty interval.
            box_min = [-2.0; 3];
            box_max = [-1.0; 3];
        }
        if variant.adaptive {
            // The 1-D table at the step (the pre-integrated one's 1-D table is per voxel).
            let per_step = tf.lut(LUT_ENTRIES, settings.raycast.step, volume.source_range);
            let strides = volume_gpu.cells.strides(&per_step, offset, scale, settings.raycast.adaptive);
            for (word, stride) in flags.iter_mut().zip(strides) {
                if *word == 0 {
                    *word = stride << crate::shaders::interface::CELL_STRIDE_SHIFT;
                }
            }
        }
        let cell_empty = Buffer::with_data(ctx, "raycast.cell_empty", bytemuck::cast_slice(&flags))?;
        let cell_words = flags;
        let params_buffer = Buffer::new(ctx, "raycast.params", std::mem::size_of::<RaycastParams>() as u64, BufferUsage::HostStorage)?;
        let cells = &volume_gpu.cells;
        let cell_dims = [cells.dims[0], cells.dims[1], cells.dims[2], cells.edge];
        Ok(RayInputs { volume_gpu, lut, preintegrated, lut_buffer, cell_empty, cell_words, params_buffer, skip_box: (box_min, box_max), cell_dims, settings, volume })
    }

    /// The table the march classifies by, as the CPU reference reads it.
    pub fn table(&self) -> Table<'_> {
        match self.preintegrated {
            Some(_) => Table::Preintegrated(&self.lut),
            None => Table::Post(&self.lut),
        }
    }

    /// How long the march's steps are, as the CPU reference reads them.
    pub fn steps(&self) -> Steps<'_> {
        if self.settings.variant().adaptive { Steps::Adaptive(&self.cell_words) } else { Steps::Fixed }
    }

    /// The volume's binding group of the kernels that march these rays.
    pub fn volume_bindings(&self) -> VolumeBindings<'_> {
        VolumeBindings { params: &self.params_buffer, lut: &self.lut_buffer, cell_empty: &self.cell_empty, volume: &self.volume_gpu }
    }

    /// The parameters the kernels get for `camera` (what the CPU reference is fed too).
    pub fn params(&self, camera: &Camera) -> Result<RaycastParams, Error> {
        let mut params = raycast::params(&self.volume, camera, &self.settings, self.table().side()).map_err(Error::Settings)?;
        params.skip_box_min = [self.skip_box.0[0], self.skip_box.0[1], self.skip_box.0[2], 0.0];
        params.skip_box_max = [self.skip_box.1[0], self.skip_box.1[1], self.skip_box.1[2], 0.0];
        params.cell_dims = self.cell_dims;
        Ok(params)
    }

    /// Writes the parameters for `camera` into the buffer the kernels read.
    pub fn set_camera(&mut self, camera: &Camera) -> Result<RaycastParams, Error> {
        let params = self.params(camera)?;
        self.params_buffer.write(0, bytemuck::bytes_of(&params))?;
        Ok(params)
    }
}

/// A volume on the GPU with its transfer function, ready to render framed images.
pub struct FramedRenderer {
    ctx: Context,
    raycast: Raycast,
    inputs: RayInputs,
    colour: Buffer,
    ray_info: Buffer,
    /// The shown image's readback: of `colour`, or of the upscaled image.
    colour_readback: Buffer,
    ray_info_readback: Buffer,
    /// The samples of each brick and their readback (a placeholder and none unless counted).
    brick_steps: Buffer,
    brick_steps_readback: Option<Buffer>,
    /// Per pixel, whether its ray took a missing brick's mean in the last pass (streamed;
    /// a placeholder otherwise).
    ray_pending: Buffer,
    /// An image made smaller than it is shown: the `upscale` stage.
    upscale: Option<Upscale>,
    /// Whether `render` copies the image and the ray info to the host (`Frame::colour`,
    /// `Frame::ray_info`); a viewer that draws the image on the device (`shown_image`) needs
    /// neither (`set_readback`).
    readback: bool,
}

impl FramedRenderer {
    /// A renderer of `volume` through `tf` with `settings`.
    pub fn new(ctx: &Context, volume: Volume, tf: &TransferFunction, settings: RenderSettings) -> Result<FramedRenderer, Error> {
        FramedRenderer::build(ctx, volume, tf, settings, None)
    }

    /// A renderer whose rays make the image of `settings` (made smaller: its rays span the
    /// field of view of `settings.aspect`, the shown shape) and whose frames are that image
    /// interpolated bilinearly to `shown` on the GPU (`upscale`, timed as its own stage), as
    /// VTK's interactive mode shows its coarse images.
    pub fn upscaled(ctx: &Context, volume: Volume, tf: &TransferFunction, settings: RenderSettings, shown: (u32, u32)) -> Result<FramedRenderer, Error> {
        FramedRenderer::build(ctx, volume, tf, settings, Some(shown))
    }

    fn build(ctx: &Context, volume: Volume, tf: &TransferFunction, settings: RenderSettings, shown: Option<(u32, u32)>) -> Result<FramedRenderer, Error> {
        let pixels = settings.image.width as u64 * settings.image.height as u64;
        let settings_jitter = settings.raycast.jitter > 0.0;
        let variant = settings.variant();
        let inputs = RayInputs::new(ctx, volume, tf, settings)?;
        let raycast = Raycast::new(ctx, variant, settings_jitter, &inputs.volume_gpu)?;
        let colour = Buffer::new(ctx, "raycast.colour", pixels * 16, BufferUsage::Storage)?;
        let ray_info = Buffer::new(ctx, "raycast.ray_info", pixels * 4, BufferUsage::Storage)?;
        let ray_info_readback = Buffer::new(ctx, "raycast.ray_info.readback", pixels * 4, BufferUsage::Readback)?;
        let counted = variant.brick_steps && inputs.volume_gpu.bricked;
        let bricks = if counted { crate::framed::bricks::bricks_of(inputs.volume.dims).iter().map(|&b| b as u64).product::<u64>() } else { 1 };
        let brick_steps = Buffer::new(ctx, "raycast.brick_steps", bricks * 4, BufferUsage::Storage)?;
        let brick_steps_readback = if counted { Some(Buffer::new(ctx, "raycast.brick_steps.readback", bricks * 4, BufferUsage::Readback)?) } else { None };
        let ray_pending = Buffer::new(ctx, "raycast.ray_pending", if inputs.volume_gpu.streamed() { pixels * 4 } else { 4 }, BufferUsage::Storage)?;
        let made = inputs.settings.size();
        let upscale = shown.map(|shown| Upscale::new(ctx, &colour, made, shown)).transpose()?;
        let colour_readback = match &upscale {
            Some(upscale) => Buffer::new(ctx, "upscale.shown.readback", upscale.shown.size(), BufferUsage::Readback)?,
            None => Buffer::new(ctx, "raycast.colour.readback", colour.size(), BufferUsage::Readback)?,
        };
        Ok(FramedRenderer { ctx: ctx.clone(), raycast, inputs, colour, ray_info, colour_readback, ray_info_readback, brick_steps, brick_steps_readback, ray_pending, upscale, readback: true })
    }

    /// The last image at the shown size on the device (f32 RGBA, row by row), and that size:
    /// the upscaled image where the renderer upscales.
    pub fn shown_image(&self) -> (&Buffer, (u32, u32)) {
        match &self.upscale {
            Some(upscale) => (&upscale.shown, upscale.shown_size()),
            None => (&self.colour, self.inputs.settings.size()),
        }
    }

    /// Whether `render` copies its image and ray info to the host (on at first); off, its
    /// `Frame` has them empty and the image stays on the device (`shown_image`).
    pub fn set_readback(&mut self, on: bool) {
        self.readback = on;
    }

    /// An upscaled renderer's image made at image sample distance `distance` from now on (the
    /// made size `upscale::made_size` of the shown one): its image buffers made again at that
    /// size, the volume kept. What VTK's interactive render changes from frame to frame
    /// (`bench --only equal_time`'s VTK policy). A renderer that does not upscale is refused.
    pub fn set_image_sample_distance(&mut self, distance: f64) -> Result<(), Error> {
        let Some(shown) = self.upscale.as_ref().map(Upscale::shown_size) else {
            return Err(Error::Settings("the image sample distance changes only on an upscaled renderer (FramedRenderer::upscaled)".into()));
        };
        if !(distance.is_finite() && distance >= 1.0) {
            return Err(Error::Settings(format!("image sample distance {distance}: at least 1")));
        }
        let made = crate::framed::upscale::made_size(shown, distance);
        if made == self.inputs.settings.size() {
            return Ok(());
        }
        let ctx = &self.ctx;
        let pixels = made.0 as u64 * made.1 as u64;
        // The stage that reads the old image goes first.
        self.upscale = None;
        (self.inputs.settings.image.width, self.inputs.settings.image.height) = made;
        self.colour = Buffer::new(ctx, "raycast.colour", pixels * 16, BufferUsage::Storage)?;
        self.ray_info = Buffer::new(ctx, "raycast.ray_info", pixels * 4, BufferUsage::Storage)?;
        self.ray_info_readback = Buffer::new(ctx, "raycast.ray_info.readback", pixels * 4, BufferUsage::Readback)?;
        if self.inputs.volume_gpu.streamed() {
            self.ray_pending = Buffer::new(ctx, "raycast.ray_pending", pixels * 4, BufferUsage::Storage)?;
        }
        self.upscale = Some(Upscale::new(ctx, &self.colour, made, shown)?);
        Ok(())
    }

    /// The parameters the kernel gets for `camera` (what the CPU reference is fed too).
    pub fn params(&self, camera: &Camera) -> Result<RaycastParams, Error> {
        self.inputs.params(camera)
    }

    /// The table the kernel classifies by, as the CPU reference reads it.
    pub fn table(&self) -> Table<'_> {
        self.inputs.table()
    }

    /// How long the kernel's steps are, as the CPU reference reads them.
    pub fn steps(&self) -> Steps<'_> {
        self.inputs.steps()
    }

    /// The macro cells' words as the kernel reads them (`RayInputs::cell_words`).
    pub fn cell_words(&self) -> &[u32] {
        &self.inputs.cell_words
    }

    /// The GPU time the `preintegrate` stage took to build the pre-integrated table, ms (none
    /// where samples are post-classified).
    pub fn preintegrate_ms(&self) -> Option<f64> {
        self.inputs.preintegrated
    }

    /// The volume on the device: where the kernels read it from, as resolved.
    pub fn gpu_volume(&self) -> &GpuVolume {
        &self.inputs.volume_gpu
    }

    /// The volume as uploaded.
    pub fn volume(&self) -> &Volume {
        &self.inputs.volume
    }

    /// The settings it renders with.
    pub fn settings(&self) -> &RenderSettings {
        &self.inputs.settings
    }

    /// Renders one framed image: raycast, then copy the results back; a streamed volume
    /// again while the pass before found bricks missing and could bring some in.
    pub fn render(&mut self, camera: &Camera) -> Result<Frame, Error> {
        self.inputs.set_camera(camera)?;
        let mut times = StageTimes::default();
        let mut report = FramedStream::default();
        let mut first = true;
        loop {
            let pass = self.pass(first)?;
            first = false;
            report.passes += 1;
            let ms = pass.total_ms();
            if report.passes == 1 {
                report.first_ms = ms;
            }
            report.total_ms += ms;
            times.scopes.extend(pass.scopes);
            times.dispatches.extend(pass.dispatches);
            report.atlas_pages = self.inputs.volume_gpu.atlas_pages;
            let Some(stream) = &mut self.inputs.volume_gpu.stream else { break };
            let step = stream.step(&self.inputs.volume)?;
            (report.missing, report.resident, report.atlas_slots, report.upload_bricks) = (step.missing, step.resident, stream.residency.slots(), stream.budget);
            report.uploaded += step.uploaded as u64;
            // Stop when complete, when nothing more can be placed, or (a safeguard against
            // bricks that evict each other) after twice the passes all bricks would need.
            let bricks = stream.residency.entries.len() as u32;
            if step.missing == 0 || step.uploaded == 0 || report.passes > 2 * bricks.div_ceil(stream.budget) + 2 {
                break;
            }
        }
        let pixels = (self.inputs.settings.image.width * self.inputs.settings.image.height) as usize;
        let (width, height) = self.upscale.as_ref().map_or(self.inputs.settings.size(), Upscale::shown_size);
        let (colour, ray_info): (Vec<[f32; 4]>, Vec<u32>) = if self.readback {
            (bytemuck::pod_collect_to_vec(&self.colour_readback.read()?[..(width * height) as usize * 16]), bytemuck::pod_collect_to_vec(&self.ray_info_readback.read()?[..pixels * 4]))
        } else {
            (Vec::new(), Vec::new())
        };
        let stream = self.inputs.volume_gpu.stream.as_ref().map(|_| report);
        let brick_steps = match &self.brick_steps_readback {
            Some(readback) => Some(bytemuck::pod_collect_to_vec(readback.read()?)),
            None => None,
        };
        Ok(Frame { width, height, colour, ray_info, times, stream, brick_steps })
    }

    /// One pass: the bricks the last pass asked for (streamed), raycast (of every ray in the
    /// `first` pass, later of the rays that took a mean), the marks (streamed), the results
    /// copied back.
    fn pass(&self, first: bool) -> Result<StageTimes, Error> {
        let (width, height) = self.inputs.settings.size();
        let inputs = &self.inputs;
        let bindings = RaycastBindings { volume: inputs.volume_bindings(), colour: &self.colour, ray_info: &self.ray_info, brick_steps: &self.brick_steps, ray_pending: &self.ray_pending };
        let mut recorder = Recorder::new(&self.ctx, "framed render")?;
        let stream = inputs.volume_gpu.stream.as_ref();
        if let Some(stream) = stream {
            stream.record_upload(&mut recorder, inputs.volume_gpu.atlas());
        }
        if self.brick_steps_readback.is_some() {
            recorder.fill_buffer(&self.brick_steps, 0);
        }
        if first && stream.is_some() {
            recorder.fill_buffer(&self.ray_pending, 1);
        }
        recorder.scope("raycast", |r| self.raycast.record(r, &bindings, width, height));
        if let Some(stream) = stream {
            stream.record_marks(&mut recorder, &inputs.volume_gpu.brick_marks);
        }
        if let Some(upscale) = &self.upscale {
            recorder.barrier_compute_to_compute();
            recorder.scope("upscale", |r| upscale.record(r, &self.colour));
        }
        let counted = self.brick_steps_readback.as_ref();
        if self.readback || counted.is_some() {
            recorder.barrier_compute_to_transfer();
            recorder.scope("readback", |r| {
                if self.readback {
                    let shown = self.upscale.as_ref().map_or(&self.colour, |u| &u.shown);
                    r.copy_buffer(shown, &self.colour_readback, shown.size());
                    r.copy_buffer(&self.ray_info, &self.ray_info_readback, self.ray_info.size());
                }
                if let Some(readback) = counted {
                    r.copy_buffer(&self.brick_steps, readback, self.brick_steps.size());
                }
            });
        }
        Ok(recorder.submit()?)
    }
}
