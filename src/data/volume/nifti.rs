//! NIfTI-1 (`.nii`, `.nii.gz`): the header through the `nifti` crate, the voxels read here
//! so truncation, byte order, scl_slope/scl_inter and 4-D files are handled explicitly.

use std::io::Read;
use std::path::Path;

use ::nifti::{NiftiHeader, NiftiType};

use super::raw::{self, decode, DataType, Endian};
use super::{orientation, ReadOptions, Volume, VolumeError};

/// Loads a `.nii` or `.nii.gz`. An uncompressed file's header is read first; its 8-bit and
/// little-endian 16-bit voxels are then mapped where they lie (`raw::mapped`, the first volume
/// of a 4-D file), other files read whole.
pub(crate) fn load(path: &Path) -> Result<Volume, VolumeError> {
    let mut file = std::fs::File::open(path).map_err(|e| VolumeError::io(path, e))?;
    let length = file.metadata().map_err(|e| VolumeError::io(path, e))?.len();
    let mut head = Vec::new();
    file.by_ref().take(348).read_to_end(&mut head).map_err(|e| VolumeError::io(path, e))?;
    // A gzip file's header is inflated first, then (once the header says how much that is and
    // it fits in memory) the rest whole; a plain one is read whole only where it is not mapped.
    let corrupt = |e: std::io::Error| VolumeError::format(path, format!("gzip data is corrupt: {e}"));
    let mut decoder = None;
    if head.starts_with(&[0x1f, 0x8b]) {
        let mut compressed = head.clone();
        file.read_to_end(&mut compressed).map_err(|e| VolumeError::io(path, e))?;
        let mut inflating = flate2::read::MultiGzDecoder::new(std::io::Cursor::new(compressed));
        head.clear();
        inflating.by_ref().take(348).read_to_end(&mut head).map_err(corrupt)?;
        decoder = Some(inflating);
    }
    let bytes = &head;
    if bytes.len() < 348 {
        return Err(VolumeError::format(path, format!("{} bytes is too short for a NIfTI-1 header (348)", bytes.len())));
    }
    // What the NIfTI-1 standard (nifti1.h) requires of a single-file .nii, field by field;
    // sizeof_hdr (348 in the file's byte order, which it tells) and magic before the `nifti`
    // crate, which refuses both without naming them.
    let bad = |field: &str, problem: String| Err(VolumeError::format(path, format!("NIfTI header field {field}: {problem}")));
    let sizeof_hdr = [bytes[0], bytes[1], bytes[2], bytes[3]];
    if i32::from_le_bytes(sizeof_hdr) != 348 && i32::from_be_bytes(sizeof_hdr) != 348 {
        return bad("sizeof_hdr", format!("{} (must be 348)", i32::from_le_bytes(sizeof_hdr)));
    }
    match &bytes[344..348] {
        b"n+1\0" => {}
        b"ni1\0" => return bad("magic", "\"ni1\": the voxels are in a separate .img file, which is not read; convert it to a single .nii".into()),
        other => return bad("magic", format!("{:?} (a .nii has \"n+1\")", String::from_utf8_lossy(other))),
    }
    let header = NiftiHeader::from_reader(&bytes[..348])
        .map_err(|e| VolumeError::format(path, format!("malformed NIfTI-1 header: {e}")))?;
    let dim = header.dim;
    let rank = dim[0] as usize;
    if !(1..=7).contains(&rank) {
        return bad("dim[0]", format!("{} is not 1..7", dim[0] as i16));
    }
    // The `nifti` crate reads the signed sizes as u16: a negative one would be 65,000-odd voxels.
    if let Some(i) = (1..=rank).find(|&i| (dim[i] as i16) <= 0) {
        let problem = if (dim[i] as i16) < 0 { "is negative" } else { "is zero: every used dimension has at least 1 voxel" };
        return bad(&format!("dim[{i}]"), format!("{} {problem}", dim[i] as i16));
    }
    for (field, code) in [("qform_code", header.qform_code), ("sform_code", header.sform_code)] {
        if !(0..=4).contains(&code) {
            return bad(field, format!("{code} is not one of the NIFTI_XFORM codes 0..4"));
        }
    }
    let size = |i: usize| if i <= rank { dim[i] as u32 } else { 1 };
    let dims = [size(1), size(2), size(3)];
    let mut warnings = Vec::new();
    let extra: u64 = (4..=rank).map(|i| size(i) as u64).product();
    if extra > 1 {
        warnings.push(format!("{}: a {rank}-D file with {extra} volumes; the first is shown", path.display()));
    }
    let (dtype, bits) = match header.data_type() {
        Ok(NiftiType::Uint8) => (DataType::U8, 8),
        Ok(NiftiType::Int8) => (DataType::I8, 8),
        Ok(NiftiType::Uint16) => (DataType::U16, 16),
        Ok(NiftiType::Int16) => (DataType::I16, 16),
        Ok(NiftiType::Uint32) => (DataType::U32, 32),
        Ok(NiftiType::Int32) => (DataType::I32, 32),
        Ok(NiftiType::Float32) => (DataType::F32, 32),
        Ok(NiftiType::Float64) => (DataType::F64, 64),
        other => return bad("datatype", format!("{} ({other:?}) is not a scalar type this loader reads", header.datatype)),
    };
    if header.bitpix != bits {
        return bad("bitpix", format!("{} does not match datatype {} ({bits} bits)", header.bitpix, header.datatype));
    }
    let endian = match header.endianness {
        ::nifti::Endianness::Big => Endian::Big,
        ::nifti::Endianness::Little => Endian::Little,
    };
    let offset = header.vox_offset;
    // A .nii keeps its voxels after the header and its 4 extension bytes: at least 352.
    if !(offset.is_finite() && offset >= 352.0 && offset.fract() == 0.0) {
        return bad("vox_offset", format!("{offset} (a .nii's voxels start at a whole byte offset of at least 352)"));
    }
    let start = offset as u64;
    // A compressed file: the rest inflated, every volume of it (refused first where more than
    // the memory free).
    let whole = match decoder {
        Some(mut inflating) => {
            let voxels: u64 = (1..=rank).map(|i| size(i) as u64).product();
            super::check_inflated_fits(path, start.saturating_add(voxels.saturating_mul(bits as u64 / 8)))?;
            let mut out = head.clone();
            inflating.read_to_end(&mut out).map_err(corrupt)?;
            Some(out)
        }
        None => None,
    };
    let data_length = whole.as_ref().map_or(length, |w| w.len() as u64);
    if start > data_length {
        return Err(VolumeError::format(path, format!("vox_offset {start} is past the end of the file ({data_length} bytes)")));
    }
    let (slope, inter) = match (header.scl_slope as f64, header.scl_inter as f64) {
        (s, i) if s.is_finite() && s != 0.0 && i.is_finite() => (s, i),
        _ => (1.0, 0.0),
    };
    // Spacing of the used spatial dimensions: positive (the sign lives in qfac, pixdim[0]).
    if let Some(i) = (1..=rank.min(3)).find(|&i| !(header.pixdim[i].is_finite() && header.pixdim[i] > 0.0)) {
        return bad(&format!("pixdim[{i}]"), format!("{} (a voxel spacing is a positive number)", header.pixdim[i]));
    }
    let spacing = [1, 2, 3].map(|i| if i <= rank { header.pixdim[i] as f64 } else { 1.0 });
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    // The extra volumes of a 4-D file follow the first: trailing by design.
    let mapped = match whole {
        Some(_) => None,
        None => raw::mapped(path, start, dims, dtype, endian, &ReadOptions { allow_trailing: true, ..ReadOptions::default() })?,
    };
    let mut decoded = match (mapped, whole) {
        (Some(mut m), _) => {
            (m.scale, m.offset) = (m.scale * slope, inter);
            m
        }
        (None, Some(w)) => decode(&name, &w[start as usize..], dims, dtype, endian, slope, inter).map_err(|e| VolumeError::format(path, e.to_string()))?,
        (None, None) => {
            let all = std::fs::read(path).map_err(|e| VolumeError::io(path, e))?;
            let from = (start as usize).min(all.len());
            decode(&name, &all[from..], dims, dtype, endian, slope, inter).map_err(|e| VolumeError::format(path, e.to_string()))?
        }
    };
    decoded.warnings.extend(warnings);
    let mut volume = decoded.into_volume(&name, dims, spacing)?;
    // The stated orientation: the sform where its code says it is set, else the qform.
    volume.directions = if header.sform_code > 0 {
        Some(orientation::from_sform([header.srow_x, header.srow_y, header.srow_z]))
    } else if header.qform_code > 0 {
        Some(orientation::from_qform(header.quatern_b, header.quatern_c, header.quatern_d, header.pixdim[0]))
    } else {
        None
    };
    Ok(volume)
}
