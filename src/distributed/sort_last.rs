//! Sort-last framed rendering on one device per part: where a part's voxels come from, the
//! settings of its renderer, its image, and all parts rendered in one process and composited by
//! binary swap (what the MPI run is held to, and the single-device image it must equal).

use crate::data::camera::Camera;
use crate::data::settings::Orientation;
use crate::data::transfer::TransferFunction;
use crate::data::volume::{procedural_box, procedural_layout, Volume, VolumeSpec};
use crate::framed::part::Part;
use crate::framed::raycast::RenderSettings;
use crate::framed::render::FramedRenderer;
use crate::gpu::Context;
use crate::Error;

use super::composite;
use super::split::Split;

/// Where the parts' voxels come from: a procedural volume, each part generated alone; or a
/// file, read once (mapped where its format stores raw voxels: a part's cut then reads only the
/// pages it lies in; a compressed file is decompressed whole first).
pub struct PartSource {
    spec: VolumeSpec,
    whole: Option<Volume>,
    dims: [u32; 3],
    name: String,
}

impl PartSource {
    /// Opens `spec` (turned by `orientation` where its file states one) without generating a
    /// procedural volume.
    pub fn open(spec: &VolumeSpec, orientation: Orientation) -> Result<PartSource, Error> {
        match spec {
            VolumeSpec::Procedural { name, longest_side } => {
                let label = longest_side.map_or_else(|| name.clone(), |n| format!("{name}@{n}"));
                Ok(PartSource { spec: spec.clone(), whole: None, dims: procedural_layout(name, *longest_side)?.0, name: label })
            }
            VolumeSpec::File { .. } => {
                let whole = spec.load()?.oriented(orientation);
                Ok(PartSource { spec: spec.clone(), dims: whole.dims, name: whole.name.clone(), whole: Some(whole) })
            }
        }
    }

    /// A volume already in memory (tests, a caller that made it), its parts cut from it.
    pub fn whole(volume: Volume) -> PartSource {
        let spec = VolumeSpec::File { path: volume.name.clone().into(), raw: None, options: Default::default() };
        PartSource { spec, dims: volume.dims, name: volume.name.clone(), whole: Some(volume) }
    }

    /// The whole volume's voxels along x, y, z.
    pub fn dims(&self) -> [u32; 3] {
        self.dims
    }

    /// The whole volume's name (the file's, or the procedural one's).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The voxels of `part` (its box and halo). A procedural part's value range is its own
    /// (the whole's is the union of the parts': `with_ranges`), a file's part has the file's.
    pub fn volume(&self, part: &Part) -> Result<Volume, Error> {
        match (&self.spec, &self.whole) {
            (_, Some(whole)) => part.cut(whole).map_err(Error::Settings),
            (VolumeSpec::Procedural { name, longest_side }, None) => Ok(procedural_box(name, *longest_side, part.origin, part.dims)?),
            (VolumeSpec::File { .. }, None) => Err(Error::Settings("a file's parts are cut from the file once it is opened".into())),
        }
    }
}

/// The value ranges (stored, and in source units) of a volume whose parts have `ranges`: the
/// smallest low and largest high of each.
pub fn union_of_ranges(ranges: &[((f64, f64), (f64, f64))]) -> ((f64, f64), (f64, f64)) {
    let union = |pick: fn(&((f64, f64), (f64, f64))) -> (f64, f64)| ranges.iter().map(pick).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (l, h)| (lo.min(l), hi.max(h)));
    (union(|r| r.0), union(|r| r.1))
}

/// The settings of part `part`'s renderer: `settings` with the march clipped to the part and
/// a black background, so its image is premultiplied colour and opacity, composited over the
/// background only once all parts are (`composite::over_background`).
pub fn part_settings(settings: &RenderSettings, part: Part) -> RenderSettings {
    settings.with(|s| {
        s.part = Some(part);
        s.image.background.0 = [0.0; 3];
    })
}

/// The whole volume's eye in its voxels for `camera`, as every part's renderer computes it:
/// what orders the parts front to back.
pub fn eye_voxel(renderer: &FramedRenderer, camera: &Camera) -> Result<[f64; 3], Error> {
    let params = renderer.params(camera)?;
    Ok([0, 1, 2].map(|a| params.part_eye[a] as f64))
}

/// One part's image and what it cost.
pub struct PartImage {
    /// Premultiplied colour and opacity, row by row.
    pub image: Vec<[f32; 4]>,
    /// The whole volume's eye in its voxels (`eye_voxel`).
    pub eye_voxel: [f64; 3],
    /// The `raycast` stage's GPU time, ms.
    pub raycast_ms: f64,
    /// The GPU time of the whole render (raycast and the image's readback, and a streamed
    /// volume's uploads), ms.
    pub gpu_ms: f64,
    /// Host time of the render, from its submission to its image in host memory (the GPU work,
    /// the driver's and the readback's), ms: what a part costs its device and process.
    pub host_ms: f64,
    /// Voxels the part's volume holds (its box and halo).
    pub voxels: u64,
    /// The samples its rays took.
    pub samples: u64,
}

/// The renderer of part `part` (`volume`, as `PartSource::volume` gives it) through `tf` on
/// `ctx`, its volume given the whole's value ranges `ranges` (`union_of_ranges`).
pub fn part_renderer(ctx: &Context, mut volume: Volume, part: Part, ranges: ((f64, f64), (f64, f64)), tf: &TransferFunction, settings: &RenderSettings) -> Result<FramedRenderer, Error> {
    (volume.value_range, volume.source_range) = ranges;
    FramedRenderer::new(ctx, volume, tf, part_settings(settings, part))
}

/// A part's image from `camera` by its renderer (`part_renderer`).
pub fn render_part(renderer: &mut FramedRenderer, camera: &Camera) -> Result<PartImage, Error> {
    let started = std::time::Instant::now();
    let frame = renderer.render(camera)?;
    let host_ms = started.elapsed().as_secs_f64() * 1e3;
    Ok(PartImage { eye_voxel: eye_voxel(renderer, camera)?, raycast_ms: frame.times.ms("raycast"), gpu_ms: frame.times.total_ms(), host_ms, voxels: renderer.volume().voxel_count(), samples: frame.samples(), image: frame.colour })
}

/// Every part of a split on one device, rendered in turn and composited by binary swap in
/// memory: the image sort-last makes (what the MPI run is held to), without MPI.
pub struct InProcess {
    split: Split,
    renderers: Vec<FramedRenderer>,
    background: [f32; 3],
}

impl InProcess {
    /// The renderers of the split of `source` into `parts` on `ctx`, through `tf` with `settings`.
    pub fn new(ctx: &Context, source: &PartSource, parts: u32, tf: &TransferFunction, settings: &RenderSettings) -> Result<InProcess, Error> {
        let split = Split::new(source.dims(), parts).map_err(Error::Settings)?;
        let halo = Part::halo(settings.raycast.shading);
        let boxes: Vec<Part> = (0..parts).map(|i| split.part(i, halo)).collect::<Result<_, _>>().map_err(Error::Settings)?;
        // Each part's volume made once: its range first, then its renderer.
        let volumes: Vec<Volume> = boxes.iter().map(|part| source.volume(part)).collect::<Result<_, _>>()?;
        let ranges = union_of_ranges(&volumes.iter().map(|v| (v.value_range, v.source_range)).collect::<Vec<_>>());
        let renderers = volumes.into_iter().zip(&boxes).map(|(volume, &part)| part_renderer(ctx, volume, part, ranges, tf, settings)).collect::<Result<_, _>>()?;
        Ok(InProcess { split, renderers, background: settings.image.background.0.map(|c| c as f32) })
    }

    /// The image from `camera` over the background, and each part's.
    pub fn render(&mut self, camera: &Camera) -> Result<(Vec<[f32; 4]>, Vec<PartImage>), Error> {
        let images: Vec<PartImage> = self.renderers.iter_mut().map(|r| render_part(r, camera)).collect::<Result<_, _>>()?;
        let eye = images.first().map_or([0.0; 3], |p| p.eye_voxel);
        let composited = composite::binary_swap(&self.split, images.iter().map(|p| p.image.clone()).collect(), eye);
        Ok((composite::over_background(&composited, self.background), images))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_union_of_ranges_spans_every_part_s() {
        let ranges = [((2.0, 5.0), (20.0, 50.0)), ((0.0, 3.0), (0.0, 30.0)), ((1.0, 9.0), (10.0, 90.0))];
        assert_eq!(union_of_ranges(&ranges), ((0.0, 9.0), (0.0, 90.0)));
    }
}
