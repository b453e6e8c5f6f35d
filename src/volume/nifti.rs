//! NIfTI-1 (`.nii`, `.nii.gz`): the header through the `nifti` crate, the voxels read here
//! so truncation, byte order, scl_slope/scl_inter and 4-D files are handled explicitly.

use std::io::Read;
use std::path::Path;

use ::nifti::{NiftiHeader, NiftiType};

use super::raw::{decode, DataType, Endian};
use super::{Volume, VolumeError};

pub(crate) fn load(path: &Path) -> Result<Volume, VolumeError> {
    let file = std::fs::read(path).map_err(|e| VolumeError::io(path, e))?;
    let bytes = if file.starts_with(&[0x1f, 0x8b]) {
        let mut out = Vec::new();
        flate2::read::MultiGzDecoder::new(file.as_slice())
            .read_to_end(&mut out)
            .map_err(|e| VolumeError::format(path, format!("gzip data is corrupt: {e}")))?;
        out
    } else {
        file
    };
    if bytes.len() < 348 {
        return Err(VolumeError::format(path, format!("{} bytes is too short for a NIfTI-1 header (348)", bytes.len())));
    }
    let header = NiftiHeader::from_reader(&bytes[..348])
        .map_err(|e| VolumeError::format(path, format!("malformed NIfTI-1 header: {e}")))?;
    let dim = header.dim;
    let rank = dim[0] as usize;
    if !(1..=7).contains(&rank) {
        return Err(VolumeError::format(path, format!("NIfTI dim[0] = {} is not 1..7", dim[0])));
    }
    // The `nifti` crate reads the signed sizes as u16: a negative one would be 65,000-odd voxels.
    if let Some(i) = (1..=rank).find(|&i| (dim[i] as i16) < 0) {
        return Err(VolumeError::format(path, format!("NIfTI dim[{i}] = {} is negative", dim[i] as i16)));
    }
    let size = |i: usize| if i <= rank { (dim[i] as u32).max(1) } else { 1 };
    let dims = [size(1), size(2), size(3)];
    let mut warnings = Vec::new();
    let extra: u64 = (4..=rank).map(|i| size(i) as u64).product();
    if extra > 1 {
        warnings.push(format!("{}: a {rank}-D file with {extra} volumes; the first is shown", path.display()));
    }
    let dtype = match header.data_type() {
        Ok(NiftiType::Uint8) => DataType::U8,
        Ok(NiftiType::Int8) => DataType::I8,
        Ok(NiftiType::Uint16) => DataType::U16,
        Ok(NiftiType::Int16) => DataType::I16,
        Ok(NiftiType::Uint32) => DataType::U32,
        Ok(NiftiType::Int32) => DataType::I32,
        Ok(NiftiType::Float32) => DataType::F32,
        Ok(NiftiType::Float64) => DataType::F64,
        other => {
            return Err(VolumeError::format(path, format!("unsupported NIfTI datatype {} ({other:?})", header.datatype)))
        }
    };
    let endian = match header.endianness {
        ::nifti::Endianness::Big => Endian::Big,
        ::nifti::Endianness::Little => Endian::Little,
    };
    let offset = header.vox_offset;
    if !(offset.is_finite() && offset >= 0.0) {
        return Err(VolumeError::format(path, format!("bad vox_offset {offset}")));
    }
    // A .nii keeps its voxels after the header; vox_offset is at least 352 there.
    let start = (offset as usize).max(352);
    if start > bytes.len() {
        return Err(VolumeError::format(path, format!("vox_offset {start} is past the end of the file ({} bytes)", bytes.len())));
    }
    let (slope, inter) = match (header.scl_slope as f64, header.scl_inter as f64) {
        (s, i) if s.is_finite() && s != 0.0 && i.is_finite() => (s, i),
        _ => (1.0, 0.0),
    };
    let spacing = [1, 2, 3].map(|i| {
        let s = header.pixdim[i].abs() as f64;
        if s.is_finite() && s > 0.0 { s } else { 1.0 }
    });
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut decoded = decode(&name, &bytes[start..], dims, dtype, endian, slope, inter)
        .map_err(|e| VolumeError::format(path, e.to_string()))?;
    decoded.warnings.extend(warnings);
    decoded.into_volume(&name, dims, spacing)
}
