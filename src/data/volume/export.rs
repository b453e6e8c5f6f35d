//! A volume written as NIfTI-1 (`.nii`, or `.nii.gz` compressed): its voxels as stored (8-bit,
//! 16-bit or 32-bit float, little-endian), the spacing in `pixdim`, the source units through
//! `scl_slope`/`scl_inter` and the stated orientation as an `sform`, so that the loader reads
//! back the same volume. An uncompressed file is mapped and streamed by the loader: `frameless
//! export` is how a procedural volume (the thesis-size chameleon) reaches the out-of-core path
//! through a file.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::{Volume, VolumeError, VoxelData};

// The voxels are written as they lie in memory, which is little-endian on every machine this
// program builds for; a big-endian host would have to swap them.
#[cfg(target_endian = "big")]
compile_error!("write_nifti writes the voxels as they lie in memory: little-endian hosts only");

/// The bytes written between progress calls.
const CHUNK: usize = 64 << 20;

/// The NIfTI-1 header (348 bytes) and the 4 extension bytes of `volume`, little-endian.
fn nifti_header(volume: &Volume) -> [u8; 352] {
    let mut h = [0u8; 352];
    let put = |h: &mut [u8; 352], at: usize, bytes: &[u8]| h[at..at + bytes.len()].copy_from_slice(bytes);
    put(&mut h, 0, &348i32.to_le_bytes()); // sizeof_hdr
    let [x, y, z] = volume.dims;
    for (k, d) in [3, x, y, z, 1, 1, 1, 1].into_iter().enumerate() {
        // dim[0] is the rank; dims beyond i16 are refused by `write_nifti` before this.
        put(&mut h, 40 + 2 * k, &(d as i16).to_le_bytes());
    }
    let (datatype, bitpix, largest): (i16, i16, f64) = match volume.data {
        VoxelData::U8(_) => (2, 8, 255.0),
        VoxelData::U16(_) => (512, 16, 65535.0),
        VoxelData::F32(_) => (16, 32, 1.0),
    };
    put(&mut h, 70, &datatype.to_le_bytes());
    put(&mut h, 72, &bitpix.to_le_bytes());
    let qfac = 1.0f32;
    put(&mut h, 76, &qfac.to_le_bytes()); // pixdim[0]
    for (k, s) in volume.spacing.iter().enumerate() {
        put(&mut h, 80 + 4 * k, &(*s as f32).to_le_bytes());
    }
    put(&mut h, 108, &352.0f32.to_le_bytes()); // vox_offset
    // The source units: the stored range (as the loader reads it, over `largest`) maps onto
    // the source range linearly.
    let (lo, hi) = (volume.value_range.0 * largest, volume.value_range.1 * largest);
    let (source_lo, source_hi) = volume.source_range;
    let slope = if hi > lo { (source_hi - source_lo) / (hi - lo) } else { 1.0 };
    let inter = source_lo - slope * lo;
    put(&mut h, 112, &(slope as f32).to_le_bytes()); // scl_slope
    put(&mut h, 116, &(inter as f32).to_le_bytes()); // scl_inter
    put(&mut h, 123, &[10]); // xyzt_units: mm and s
    if let Some(d) = volume.directions {
        put(&mut h, 254, &2i16.to_le_bytes()); // sform_code: aligned to an anatomical space
        // srow_x, srow_y, srow_z: the directions of the voxel axes (made unit: an sform's are
        // read with their lengths) times their spacing.
        let column = |i: usize| {
            let length = d[i].iter().map(|c| c * c).sum::<f64>().sqrt();
            d[i].map(|c| if length > 0.0 { c / length * volume.spacing[i] } else { c })
        };
        for (row, at) in [(0, 280), (1, 296), (2, 312)] {
            for i in 0..3 {
                put(&mut h, at + 4 * i, &(column(i)[row] as f32).to_le_bytes());
            }
        }
    }
    put(&mut h, 344, b"n+1\0");
    h
}

/// Writes `volume` to `path` (`.nii`, or `.nii.gz` compressed), calling `progress` with the
/// voxel bytes written so far. The file appears whole or not at all: it is written beside
/// itself (`NAME.partial`) and renamed when complete.
pub fn write_nifti(volume: &Volume, path: &Path, mut progress: impl FnMut(u64)) -> Result<(), VolumeError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let compressed = name.ends_with(".nii.gz");
    if !(compressed || name.ends_with(".nii")) {
        return Err(VolumeError::Invalid(format!("{}: a NIfTI-1 file is written as NAME.nii or NAME.nii.gz", path.display())));
    }
    if let Some(d) = volume.dims.iter().find(|&&d| d > i16::MAX as u32) {
        return Err(VolumeError::Invalid(format!("volume {}: a side of {d} voxels is more than NIfTI-1 holds ({})", volume.name, i16::MAX)));
    }
    let partial = PathBuf::from(format!("{}.partial", path.display()));
    let mut body = |out: &mut dyn Write| -> std::io::Result<()> {
        out.write_all(&nifti_header(volume))?;
        let bytes: &[u8] = match &volume.data {
            VoxelData::U8(v) => &v[..],
            VoxelData::U16(v) => bytemuck::cast_slice(&v[..]),
            VoxelData::F32(v) => bytemuck::cast_slice(&v[..]),
        };
        let mut done = 0u64;
        for chunk in bytes.chunks(CHUNK) {
            out.write_all(chunk)?;
            done += chunk.len() as u64;
            progress(done);
        }
        Ok(())
    };
    let written = (|| -> std::io::Result<()> {
        let mut file = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&partial)?);
        if compressed {
            let mut gz = flate2::write::GzEncoder::new(file, flate2::Compression::fast());
            body(&mut gz)?;
            file = gz.finish()?;
        } else {
            body(&mut file)?;
        }
        file.into_inner().map_err(|e| e.into_error())?.sync_all()
    })();
    let finished = written.and_then(|()| std::fs::rename(&partial, path));
    if let Err(e) = finished {
        let _ = std::fs::remove_file(&partial);
        return Err(VolumeError::io(path, e));
    }
    Ok(())
}
