//! Headerless raw volumes and the voxel decoding shared by every file loader.

use std::path::Path;

use super::{normalise_floats, ReadOptions, Volume, VolumeError, VoxelData, Voxels};

/// Source voxel types the loaders understand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DataType {
    /// Unsigned 8-bit.
    U8,
    /// Signed 8-bit.
    I8,
    /// Unsigned 16-bit.
    U16,
    /// Signed 16-bit.
    I16,
    /// Unsigned 32-bit.
    U32,
    /// Signed 32-bit.
    I32,
    /// 32-bit float.
    F32,
    /// 64-bit float.
    F64,
}

impl DataType {
    /// Accepts our short names and the usual long ones (`uint8`, `float32`, ...).
    pub fn parse(text: &str) -> Result<DataType, VolumeError> {
        Ok(match text.to_lowercase().as_str() {
            "u8" | "uint8" | "uchar" => DataType::U8,
            "u16" | "uint16" | "ushort" => DataType::U16,
            "i16" | "int16" | "short" => DataType::I16,
            "f32" | "float32" | "float" => DataType::F32,
            _ => return Err(VolumeError::DataType(text.into())),
        })
    }
    /// Bytes of one value.
    pub fn bytes(self) -> usize {
        match self {
            DataType::U8 | DataType::I8 => 1,
            DataType::U16 | DataType::I16 => 2,
            DataType::U32 | DataType::I32 | DataType::F32 => 4,
            DataType::F64 => 8,
        }
    }
}

impl From<RawType> for DataType {
    fn from(t: RawType) -> DataType {
        match t {
            RawType::U8 => DataType::U8,
            RawType::U16 => DataType::U16,
            RawType::I16 => DataType::I16,
            RawType::F32 => DataType::F32,
        }
    }
}

pub use crate::data::settings::{Endian, RawType};

/// Layout of a headerless file.
#[derive(Clone, Debug, PartialEq)]
pub struct RawLayout {
    /// Voxels along x, y, z.
    pub dims: [u32; 3],
    /// The voxel type.
    pub dtype: DataType,
    /// The byte order.
    pub endian: Endian,
    /// A voxel's size along each axis.
    pub spacing: [f64; 3],
}

impl RawLayout {
    /// Parses `WxHxD`.
    pub fn parse_dims(text: &str) -> Result<[u32; 3], VolumeError> {
        let parts: Vec<Option<u32>> = text.split('x').map(|p| p.trim().parse::<u32>().ok().filter(|&v| v > 0)).collect();
        match parts.as_slice() {
            [Some(w), Some(h), Some(d)] => Ok([*w, *h, *d]),
            _ => Err(VolumeError::Dims(text.into())),
        }
    }

    /// Layout from an Open SciVis file name, `name_WxHxD_type.raw` (uint8, uint16, int16, float32).
    pub fn from_scivis_name(file_name: &str) -> Option<RawLayout> {
        let stem = file_name.strip_suffix(".raw")?;
        let mut parts = stem.rsplitn(3, '_');
        let dtype = DataType::parse(parts.next()?).ok()?;
        let dims = RawLayout::parse_dims(parts.next()?).ok()?;
        parts.next()?;
        Some(RawLayout { dims, dtype, endian: Endian::Little, spacing: [1.0; 3] })
    }
}

/// Stored voxels with the map back to source units: source = scale * stored + offset.
pub(crate) struct Decoded {
    pub data: VoxelData,
    pub warnings: Vec<String>,
    pub scale: f64,
    pub offset: f64,
}

impl Decoded {
    pub fn into_volume(self, name: &str, dims: [u32; 3], spacing: [f64; 3]) -> Result<Volume, VolumeError> {
        let (scale, offset) = (self.scale, self.offset);
        let mut volume = Volume::new(name, dims, spacing, self.data, |v| scale * v + offset)?;
        let (a, b) = volume.source_range;
        volume.source_range = (a.min(b), a.max(b));
        volume.warnings = self.warnings;
        Ok(volume)
    }
}

/// The number of voxels of `dims` and the bytes they take as `dtype`; an error naming the
/// grid where that does not fit the address space (a corrupt header, not a real volume).
pub(crate) fn data_size(name: &str, dims: [u32; 3], dtype: DataType) -> Result<(usize, usize), VolumeError> {
    dims.iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d as usize))
        .and_then(|count| Some((count, count.checked_mul(dtype.bytes())?)))
        .ok_or_else(|| {
            VolumeError::Invalid(format!(
                "volume {name}: {}x{}x{} voxels of {} bytes are more than this machine can address",
                dims[0],
                dims[1],
                dims[2],
                dtype.bytes()
            ))
        })
}

/// Decodes the voxels of a `dims` grid of `dtype` from `bytes`, applying `slope * v + inter`
/// (NIfTI's scl_slope/scl_inter; 1 and 0 elsewhere). Integer types of up to 16 bits stay integers;
/// the rest become f32 normalised to [0, 1].
pub(crate) fn decode(name: &str, bytes: &[u8], dims: [u32; 3], dtype: DataType, endian: Endian, slope: f64, inter: f64) -> Result<Decoded, VolumeError> {
    let (count, needed) = data_size(name, dims, dtype)?;
    if bytes.len() < needed {
        return Err(VolumeError::Invalid(format!(
            "volume {name} is truncated: {count} voxels of {} bytes need {needed} bytes, the data has {}",
            dtype.bytes(),
            bytes.len()
        )));
    }
    let bytes = &bytes[..needed];
    let word = |chunk: &[u8]| -> [u8; 8] {
        let mut out = [0u8; 8];
        let n = chunk.len();
        match endian {
            Endian::Little => out[..n].copy_from_slice(chunk),
            Endian::Big => {
                for (i, b) in chunk.iter().rev().enumerate() {
                    out[i] = *b;
                }
            }
        }
        out
    };
    let u16_of = |c: &[u8]| {
        let w = word(c);
        u16::from_le_bytes([w[0], w[1]])
    };
    let integer = |data: VoxelData, unit: f64, shift: f64| Decoded {
        data,
        warnings: vec![],
        scale: unit * slope,
        offset: inter + shift * slope,
    };
    Ok(match dtype {
        DataType::U8 => integer(VoxelData::U8(bytes.to_vec().into()), 255.0, 0.0),
        DataType::U16 => integer(VoxelData::U16(bytes.chunks_exact(2).map(u16_of).collect()), 65535.0, 0.0),
        DataType::I16 => integer(
            VoxelData::U16(bytes.chunks_exact(2).map(|c| (u16_of(c) as i16 as i32 + 32768) as u16).collect()),
            65535.0,
            -32768.0,
        ),
        DataType::I8 => integer(VoxelData::U8(bytes.iter().map(|&b| (b as i8 as i16 + 128) as u8).collect()), 255.0, -128.0),
        DataType::U32 | DataType::I32 | DataType::F32 | DataType::F64 => {
            let values: Vec<f64> = bytes
                .chunks_exact(dtype.bytes())
                .map(|c| {
                    let w = word(c);
                    let v = match dtype {
                        DataType::U32 => u32::from_le_bytes([w[0], w[1], w[2], w[3]]) as f64,
                        DataType::I32 => i32::from_le_bytes([w[0], w[1], w[2], w[3]]) as f64,
                        DataType::F32 => f32::from_le_bytes([w[0], w[1], w[2], w[3]]) as f64,
                        _ => f64::from_le_bytes(w),
                    };
                    slope * v + inter
                })
                .collect();
            let (data, warnings, (lo, hi)) = normalise_floats(name, values)?;
            Decoded { data, warnings, scale: hi - lo, offset: lo }
        }
    })
}

/// The voxels of `path` from byte `offset` on, mapped rather than read (`Voxels`: pages come
/// in as they are touched, so that a volume streamed in bricks may be larger than host
/// memory) where they are stored as the GPU takes them (unsigned 8-bit; unsigned 16-bit
/// little-endian on a little-endian host, at an even offset) and the file holds exactly them
/// after `offset` (or more, where `options` allow trailing bytes). None where they are not:
/// the caller reads them. The file must not change while it is open.
pub(crate) fn mapped(path: &Path, offset: u64, dims: [u32; 3], dtype: DataType, endian: Endian, options: &ReadOptions) -> Result<Option<Decoded>, VolumeError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (count, expected) = data_size(&name, dims, dtype)?;
    let as_stored = dtype == DataType::U8 || (dtype == DataType::U16 && endian == Endian::Little && cfg!(target_endian = "little") && offset % 2 == 0);
    if !as_stored || expected == 0 {
        return Ok(None);
    }
    let file = std::fs::File::open(path).map_err(|e| VolumeError::io(path, e))?;
    let size = file.metadata().map_err(|e| VolumeError::io(path, e))?.len();
    let held = size.saturating_sub(offset);
    if !(held == expected as u64 || (options.allow_trailing && held > expected as u64)) {
        return Ok(None);
    }
    // SAFETY: the map is only read; a file that shrinks while it is open ends the process with
    // a line naming it (`map_guard`), not SIGBUS.
    let map = unsafe { memmap2::MmapOptions::new().offset(offset).len(expected).map(&file) }.map_err(|e| VolumeError::io(path, e))?;
    let data = if dtype == DataType::U8 { Voxels::mapped(map, count, path).map(VoxelData::U8) } else { Voxels::mapped(map, count, path).map(VoxelData::U16) };
    let unit = if dtype == DataType::U8 { 255.0 } else { 65535.0 };
    Ok(data.map(|data| Decoded { data, warnings: vec![], scale: unit, offset: 0.0 }))
}

/// Loads a headerless file; its size must match the layout exactly (a longer file is read
/// from its start where `options` allow trailing bytes); 8- and 16-bit voxels as stored are
/// mapped (`mapped`).
pub(crate) fn load(path: &Path, layout: &RawLayout, options: &ReadOptions) -> Result<Volume, VolumeError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (_, expected) = data_size(&name, layout.dims, layout.dtype)?;
    let what = format!("dims {}x{}x{} of {:?}", layout.dims[0], layout.dims[1], layout.dims[2], layout.dtype);
    if let Some(decoded) = mapped(path, 0, layout.dims, layout.dtype, layout.endian, options)? {
        return decoded.into_volume(&name, layout.dims, layout.spacing);
    }
    let bytes = std::fs::read(path).map_err(|e| VolumeError::io(path, e))?;
    if bytes.len() < expected {
        return Err(VolumeError::format(path, format!("{what} need {expected} bytes but the file has {} bytes", bytes.len())));
    }
    let bytes = options.exact(path, &what, &bytes, expected)?;
    decode(&name, bytes, layout.dims, layout.dtype, layout.endian, 1.0, 0.0)?.into_volume(&name, layout.dims, layout.spacing)
}
