//! Volumes as plain data: voxel grids with spacing, loaded from raw, NRRD, NIfTI-1,
//! MetaImage, VTK image data and DICOM files (a series in a folder, or multi-frame) or generated procedurally, and checked against a device before upload.

mod detached;
mod export;
mod dicom;
mod metaimage;
mod nifti;
mod nrrd;
pub mod orientation;
mod map_guard;
mod procedural;
mod raw;
mod voxels;
mod vti;

pub use export::write_nifti;
pub use procedural::{procedural, procedural_box, procedural_layout, PROCEDURAL_NAMES};
pub use raw::{DataType, Endian, RawLayout, RawType};
pub use voxels::Voxels;

use std::path::{Path, PathBuf};

/// What a user can get wrong about a volume.
#[derive(Debug, thiserror::Error)]
pub enum VolumeError {
    /// A file that cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why it cannot be read.
        source: std::io::Error,
    },
    /// A file that is not what its format says.
    #[error("{path}: {problem}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// Neither a file nor a procedural volume.
    #[error("unknown volume '{0}': give a file (.raw, .nrrd, .nhdr, .nii, .nii.gz, .mha, .mhd, .vti, DICOM) or a DICOM folder or one of bucky, jet, chameleon (optionally NAME@N)")]
    Unknown(String),
    /// A voxel type no loader takes.
    #[error("unknown data type '{0}': use u8, u16, i16 or f32")]
    DataType(String),
    /// Dimensions that are not WxHxD of positive integers.
    #[error("bad dimensions '{0}': use WxHxD with positive integers, for example 256x256x128")]
    Dims(String),
    /// Anything else about the volume (the message says what).
    #[error("{0}")]
    Invalid(String),
    /// A volume the device cannot hold.
    #[error("volume {name} does not fit the device: {problem}")]
    TooLarge {
        /// The volume.
        name: String,
        /// Which limit it passes, and what fits.
        problem: String,
    },
}

impl VolumeError {
    pub(crate) fn format(path: &Path, problem: impl Into<String>) -> Self {
        VolumeError::Format { path: path.to_path_buf(), problem: problem.into() }
    }
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        VolumeError::Io { path: path.to_path_buf(), source }
    }
}

/// How strictly a file is read: every reader checks the data its header describes against
/// the data the file holds, and refuses a difference with the field that says otherwise.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReadOptions {
    /// Data longer than the header's grid needs is read from its start (the rest ignored)
    /// instead of refused (`volume.allow_trailing`).
    pub allow_trailing: bool,
    /// The point-data array of a VTK image data file (`volume.array`; None: its active
    /// scalars, else its first scalar array).
    pub array: Option<String>,
    /// The series of a DICOM folder by its Series Instance UID (`volume.series`; None: the
    /// folder's one series, or the series of the file given).
    pub series: Option<String>,
}

impl ReadOptions {
    /// `data` cut to the `needed` bytes the header describes: longer data is refused (unless
    /// allowed), naming the file, the fields that give the size (`what`) and both sizes.
    /// Shorter data is left to `decode`, which says it is truncated.
    pub(crate) fn exact<'a>(&self, path: &Path, what: &str, data: &'a [u8], needed: usize) -> Result<&'a [u8], VolumeError> {
        if data.len() > needed && !self.allow_trailing {
            return Err(VolumeError::format(
                path,
                format!(
                    "{what} need {needed} bytes but the data holds {} ({} more): the header does not describe this file (to read its first {needed} bytes anyway: --allow-trailing)",
                    data.len(),
                    data.len() - needed
                ),
            ));
        }
        Ok(&data[..needed.min(data.len())])
    }

    /// Appends the `needed` bytes of one data file's `data` to `payload`: shorter data is
    /// refused as truncated (a `format` file), longer as `exact` says.
    pub(crate) fn take(&self, file: &Path, format: &str, what: &str, data: &[u8], needed: usize, payload: &mut Vec<u8>) -> Result<(), VolumeError> {
        if data.len() < needed {
            return Err(VolumeError::format(file, format!("{format} data is truncated: {what} need {needed} bytes here, the data has {}", data.len())));
        }
        payload.extend_from_slice(self.exact(file, what, data, needed)?);
        Ok(())
    }
}

/// Voxel values as they are stored on the GPU: unsigned normalised integers or floats.
/// Every loader maps its source type onto one of these without loss (u8, u16, i16 + 32768)
/// or, for floats, normalises to [0, 1] in f64.
#[derive(Clone, Debug, PartialEq)]
pub enum VoxelData {
    /// 8-bit voxels.
    U8(Voxels<u8>),
    /// 16-bit voxels (signed sources offset by 32768).
    U16(Voxels<u16>),
    /// Floats, normalised to [0, 1].
    F32(Vec<f32>),
}

impl VoxelData {
    /// Whether the voxels are read lazily from a mapped file (`Voxels`).
    pub fn is_mapped(&self) -> bool {
        match self {
            VoxelData::U8(v) => v.is_mapped(),
            VoxelData::U16(v) => v.is_mapped(),
            VoxelData::F32(_) => false,
        }
    }

    /// How many voxels.
    pub fn len(&self) -> usize {
        match self {
            VoxelData::U8(v) => v.len(),
            VoxelData::U16(v) => v.len(),
            VoxelData::F32(v) => v.len(),
        }
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The stored value at `index` as the GPU reads it (unorm / float), in f64.
    #[inline]
    pub fn value(&self, index: usize) -> f64 {
        match self {
            VoxelData::U8(v) => v[index] as f64 / 255.0,
            VoxelData::U16(v) => v[index] as f64 / 65535.0,
            VoxelData::F32(v) => v[index] as f64,
        }
    }
    /// Bytes of one voxel as stored.
    pub fn bytes_per_voxel(&self) -> u64 {
        match self {
            VoxelData::U8(_) => 1,
            VoxelData::U16(_) => 2,
            VoxelData::F32(_) => 4,
        }
    }
    /// The voxels as bytes, x fastest, little-endian.
    pub fn as_bytes(&self) -> &[u8] {
        match self {
            VoxelData::U8(v) => v,
            VoxelData::U16(v) => bytemuck::cast_slice(&v[..]),
            VoxelData::F32(v) => bytemuck::cast_slice(v),
        }
    }
    /// `uint8`, `uint16` or `float32`.
    pub fn type_name(&self) -> &'static str {
        match self {
            VoxelData::U8(_) => "uint8",
            VoxelData::U16(_) => "uint16",
            VoxelData::F32(_) => "float32",
        }
    }
}

/// A voxel grid: `dims` voxels of `spacing` (any unit, only ratios matter) each.
#[derive(Clone, Debug)]
pub struct Volume {
    /// Its name (the file's, or the procedural one's).
    pub name: String,
    /// Voxels along x, y, z.
    pub dims: [u32; 3],
    /// A voxel's size along each axis.
    pub spacing: [f64; 3],
    /// The voxels, x fastest.
    pub data: VoxelData,
    /// Smallest and largest stored value (as `VoxelData::value` reads them); the
    /// transfer function's [0, 1] domain spans this range.
    pub value_range: (f64, f64),
    /// The same range in the source's units (after scl_slope/scl_inter), for ParaView maps.
    pub source_range: (f64, f64),
    /// Things the loader fixed and the user should know (NaN voxels, 4-D files).
    pub warnings: Vec<String>,
    /// The patient directions of the voxel axes, where the file states them (`orientation`).
    pub directions: Option<orientation::Directions>,
}

impl Volume {
    /// Builds a volume and computes its value range; `source_of` maps a stored value back to source units.
    pub fn new(name: &str, dims: [u32; 3], spacing: [f64; 3], data: VoxelData, source_of: impl Fn(f64) -> f64) -> Result<Volume, VolumeError> {
        let count = dims.iter().map(|&d| d as u128).product::<u128>();
        if dims.contains(&0) {
            return Err(VolumeError::Invalid(format!("volume {name} has a zero dimension {}x{}x{}", dims[0], dims[1], dims[2])));
        }
        if count != data.len() as u128 {
            return Err(VolumeError::Invalid(format!("volume {name}: {count} voxels expected, {} given", data.len())));
        }
        if spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(VolumeError::Invalid(format!(
                "volume {name}: voxel spacing {:?} must be positive and finite",
                spacing
            )));
        }
        let (lo, hi) = value_range(&data);
        Ok(Volume {
            name: name.into(),
            dims,
            spacing,
            data,
            value_range: (lo, hi),
            source_range: (source_of(lo), source_of(hi)),
            warnings: Vec::new(),
            directions: None,
        })
    }

    /// Voxels in all.
    pub fn voxel_count(&self) -> u64 {
        self.dims.iter().map(|&d| d as u64).product()
    }

    /// Bytes of the voxels as stored.
    pub fn bytes(&self) -> u64 {
        self.voxel_count() * self.data.bytes_per_voxel()
    }

    /// Linear index of voxel (x, y, z), x fastest.
    #[inline]
    pub fn index(&self, x: u32, y: u32, z: u32) -> usize {
        (z as usize * self.dims[1] as usize + y as usize) * self.dims[0] as usize + x as usize
    }

    /// Size of the volume's box in world units: proportional to dims x spacing, longest side 1.
    pub fn world_size(&self) -> [f64; 3] {
        world_size(self.dims, self.spacing)
    }

    /// Refuses a volume the device cannot hold, naming the limit and a way out (`streamable`:
    /// see `check_fits`).
    pub fn check_fits(&self, max_dimension_3d: u32, heap_bytes: u64, streamable: bool) -> Result<(), VolumeError> {
        if streamable && self.data.is_mapped() {
            // Read from its file as bricks are needed: host memory does not bound it.
            return Ok(());
        }
        check_fits(&self.name, self.dims, self.data.bytes_per_voxel(), self.data.type_name(), max_dimension_3d, heap_bytes, streamable)
    }
}

/// Size in world units of the box of a volume of `dims` voxels of `spacing`: proportional to
/// dims x spacing, longest side 1 (`Volume::world_size`; a part's renderer places its voxels
/// in the whole volume's box by it).
pub fn world_size(dims: [u32; 3], spacing: [f64; 3]) -> [f64; 3] {
    let extent = [0, 1, 2].map(|i| dims[i] as f64 * spacing[i]);
    let longest = extent.iter().cloned().fold(0.0, f64::max);
    extent.map(|e| e / longest)
}

/// Refuses a grid of `dims` voxels of `bytes_per_voxel` that the device cannot hold (checked
/// before a procedural volume is generated, too). With `streamable` (the scene lets the
/// volume be streamed in bricks: `raycast.volume_memory` auto or bricks, no hardware filter),
/// 8- and 16-bit voxels are bounded by host memory only: a streamed volume is held there
/// whole (at most half of it).
pub fn check_fits(name: &str, dims: [u32; 3], bytes_per_voxel: u64, type_name: &str, max_dimension_3d: u32, heap_bytes: u64, streamable: bool) -> Result<(), VolumeError> {
    let longest = *dims.iter().max().unwrap_or(&1);
    let too_large = |problem: String| VolumeError::TooLarge { name: name.into(), problem };
    if streamable && bytes_per_voxel <= 2 {
        let bytes = dims.iter().fold(bytes_per_voxel, |b, &d| b.saturating_mul(d as u64));
        let host = host_memory_bytes();
        if bytes > host / 2 {
            return Err(too_large(format!(
                "{}x{}x{} {type_name} is {:.0} MiB, and a volume streamed in bricks is held in host memory ({:.0} MiB, of which half is allowed); use a smaller volume",
                dims[0],
                dims[1],
                dims[2],
                bytes as f64 / 1048576.0,
                host as f64 / 1048576.0
            )));
        }
        return Ok(());
    }
    if longest > max_dimension_3d {
        return Err(too_large(format!(
            "{}x{}x{} exceeds maxImageDimension3D = {max_dimension_3d}; resample it (for procedural volumes: NAME@{max_dimension_3d})",
            dims[0], dims[1], dims[2]
        )));
    }
    let bytes = dims.iter().fold(bytes_per_voxel, |b, &d| b.saturating_mul(d as u64));
    // The image plus its staging copy, with headroom for the other buffers.
    let needed = bytes.saturating_mul(2).saturating_add(64 << 20);
    if needed > heap_bytes {
        let scale = ((heap_bytes as f64 / needed as f64).cbrt() * longest as f64 * 0.9) as u32;
        return Err(too_large(format!(
            "{}x{}x{} {type_name} needs {:.0} MiB (image + staging) but the device heap has {:.0} MiB; use a smaller volume, for procedural ones NAME@{}",
            dims[0],
            dims[1],
            dims[2],
            needed as f64 / 1048576.0,
            heap_bytes as f64 / 1048576.0,
            scale.max(1)
        )));
    }
    Ok(())
}

/// The host's memory (MemTotal of /proc/meminfo; 8 GiB where it cannot be read).
fn host_memory_bytes() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| text.lines().find(|l| l.starts_with("MemTotal:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok()))
        .map_or(8 << 30, |kib| kib * 1024)
}

/// The host memory free now, bytes (`MemAvailable` of /proc/meminfo; none where the system
/// does not say).
fn memory_available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    line.split_whitespace().nth(1)?.parse::<u64>().ok().map(|kib| kib * 1024)
}

/// A compressed file's data is decompressed into host memory whole (it cannot be mapped and
/// streamed from the file as an uncompressed one is): refused before any of it is inflated
/// where the `bytes` its header claims are more than the host has free, with what to do.
pub(crate) fn check_inflated_fits(path: &Path, bytes: u64) -> Result<(), VolumeError> {
    match memory_available() {
        Some(free) if bytes > free => Err(VolumeError::format(
            path,
            format!(
                "its compressed data inflates to {bytes} bytes, more than the {free} bytes of memory free: a compressed file is held in memory whole; \
                 write it uncompressed (gunzip for a .nii.gz, or save it without compression) to have it mapped and streamed from the file"
            ),
        )),
        _ => Ok(()),
    }
}

fn value_range(data: &VoxelData) -> (f64, f64) {
    let (lo, hi) = match data {
        VoxelData::U8(v) => v.iter().fold((u8::MAX, 0), |(a, b), &x| (a.min(x), b.max(x))),
        VoxelData::U16(v) => {
            let (a, b) = v.iter().fold((u16::MAX, 0), |(a, b), &x| (a.min(x), b.max(x)));
            return (a as f64 / 65535.0, b as f64 / 65535.0);
        }
        VoxelData::F32(v) => {
            let (a, b) = v.iter().fold((f32::MAX, f32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
            return (a as f64, b as f64);
        }
    };
    (lo as f64 / 255.0, hi as f64 / 255.0)
}

/// Converts source values (already in physical units) to stored f32 in [0, 1]; NaN and
/// Inf voxels become the minimum and are counted in a warning.
pub(crate) fn normalise_floats(name: &str, values: Vec<f64>) -> Result<(VoxelData, Vec<String>, (f64, f64)), VolumeError> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    let mut bad = 0usize;
    for &v in &values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        } else {
            bad += 1;
        }
    }
    if bad == values.len() {
        return Err(VolumeError::Invalid(format!("volume {name}: every voxel is NaN or infinite")));
    }
    let span = hi - lo;
    let data: Vec<f32> = values
        .iter()
        .map(|&v| if v.is_finite() && span > 0.0 { ((v - lo) / span) as f32 } else { 0.0 })
        .collect();
    let warnings = if bad > 0 {
        vec![format!("volume {name}: {bad} NaN or infinite voxel(s) replaced by the minimum value {lo}")]
    } else {
        vec![]
    };
    Ok((VoxelData::F32(data), warnings, (lo, hi)))
}

/// Where a volume comes from, as given on the command line or in a scene.
#[derive(Clone, Debug, PartialEq)]
pub enum VolumeSpec {
    /// `bucky`, `jet`, `chameleon`, optionally `@N` (longest side N voxels).
    Procedural {
        /// Its name.
        name: String,
        /// Its longest side in voxels, where scaled.
        longest_side: Option<u32>,
    },
    /// A file, with the layout of a headerless one.
    File {
        /// The file.
        path: PathBuf,
        /// The layout of a headerless file.
        raw: Option<RawLayout>,
        /// How strictly it is read.
        options: ReadOptions,
    },
}

impl VolumeSpec {
    /// Parses `NAME[@N]` or a path; `raw` gives the layout of a headerless file.
    pub fn parse(text: &str, raw: Option<RawLayout>) -> Result<VolumeSpec, VolumeError> {
        let (name, size) = match text.split_once('@') {
            Some((n, s)) => (n, Some(s)),
            None => (text, None),
        };
        if PROCEDURAL_NAMES.contains(&name) {
            let longest_side = match size {
                Some(s) => Some(
                    s.parse::<u32>()
                        .ok()
                        .filter(|&n| (1..=16384).contains(&n))
                        .ok_or_else(|| VolumeError::Invalid(format!("'{text}': N in NAME@N must be an integer from 1 to 16384")))?,
                ),
                None => None,
            };
            return Ok(VolumeSpec::Procedural { name: name.into(), longest_side });
        }
        let path = PathBuf::from(text);
        if !path.exists() {
            if path.extension().is_none() && !text.contains('/') {
                return Err(VolumeError::Unknown(text.into()));
            }
            return Err(VolumeError::io(&path, std::io::Error::new(std::io::ErrorKind::NotFound, "no such file")));
        }
        Ok(VolumeSpec::File { path, raw, options: ReadOptions::default() })
    }

    /// The same volume, a file read with `options`.
    pub fn reading(self, options: ReadOptions) -> VolumeSpec {
        match self {
            VolumeSpec::File { path, raw, .. } => VolumeSpec::File { path, raw, options },
            procedural => procedural,
        }
    }

    /// Refuses a procedural volume the device cannot hold before generating it.
    pub fn check_fits_before_load(&self, max_dimension_3d: u32, heap_bytes: u64, streamable: bool) -> Result<(), VolumeError> {
        match self {
            VolumeSpec::Procedural { name, longest_side } => {
                let (dims, bytes) = procedural_layout(name, *longest_side)?;
                let label = longest_side.map(|n| format!("{name}@{n}")).unwrap_or_else(|| name.clone());
                let type_name = if bytes == 1 { "uint8" } else { "uint16" };
                check_fits(&label, dims, bytes, type_name, max_dimension_3d, heap_bytes, streamable)
            }
            VolumeSpec::File { .. } => Ok(()),
        }
    }

    /// Loads `spec`, or `fallback` when `spec` does not fit the device (benchmarks, which
    /// say so on stderr). Returns the volume and the message when the fallback was taken.
    pub fn load_fitting(spec: &str, fallback: &str, max_dimension_3d: u32, heap_bytes: u64) -> Result<(Volume, Option<String>), VolumeError> {
        let parsed = VolumeSpec::parse(spec, None)?;
        match parsed.check_fits_before_load(max_dimension_3d, heap_bytes, false) {
            Ok(()) => Ok((parsed.load()?, None)),
            Err(e) => Ok((VolumeSpec::parse(fallback, None)?.load()?, Some(format!("{spec} does not fit this device ({e}); measuring {fallback} instead")))),
        }
    }

    /// Loads or generates the volume.
    pub fn load(&self) -> Result<Volume, VolumeError> {
        match self {
            VolumeSpec::Procedural { name, longest_side } => procedural(name, *longest_side),
            VolumeSpec::File { path, raw, options } => load_file_with(path, raw.as_ref(), options),
        }
    }
}

/// Loads a file by its name (or a DICOM folder): DICOM, NIfTI-1, NRRD, MetaImage, VTK image data, or raw (with a layout or an Open
/// SciVis name), read strictly (`ReadOptions::default`).
pub fn load_file(path: &Path, raw_layout: Option<&RawLayout>) -> Result<Volume, VolumeError> {
    load_file_with(path, raw_layout, &ReadOptions::default())
}

/// `load_file` with `options`.
pub fn load_file_with(path: &Path, raw_layout: Option<&RawLayout>, options: &ReadOptions) -> Result<Volume, VolumeError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let lower = name.to_lowercase();
    if path.is_dir() || lower.ends_with(".dcm") {
        return dicom::load(path, options);
    }
    if lower.ends_with(".nii") || lower.ends_with(".nii.gz") {
        return nifti::load(path);
    }
    if lower.ends_with(".nrrd") || lower.ends_with(".nhdr") {
        return nrrd::load(path, options);
    }
    if lower.ends_with(".mha") || lower.ends_with(".mhd") {
        return metaimage::load(path, options);
    }
    if lower.ends_with(".vti") {
        return vti::load(path, options);
    }
    // DICOM files often have no extension (IM0001): known by their DICM preamble.
    if dicom::is_dicom(path) {
        return dicom::load(path, options);
    }
    let layout = match raw_layout {
        Some(layout) => layout.clone(),
        None => RawLayout::from_scivis_name(&name).ok_or_else(|| {
            VolumeError::format(
                path,
                "unknown format: a raw file needs --dims WxHxD --dtype u8|u16|i16|f32, or an Open SciVis name like name_256x256x256_uint8.raw",
            )
        })?,
    };
    raw::load(path, &layout, options)
}
