//! DICOM through the dicom-rs crates (`dicom-object` reads the data sets, `dicom-pixeldata`
//! decodes the pixels: uncompressed in every VR and byte order, deflated, RLE lossless, and
//! JPEG baseline, extended and lossless; JPEG 2000 and JPEG-LS are refused by name). A
//! folder, or one slice of it, is a series of single-frame slices: one series
//! (`volume.series` picks it where the folder holds several), sorted along the slice normal
//! (Image Orientation (Patient) crossed) by Image Position (Patient), the slice spacing from
//! those positions, which must be evenly spaced and stacked along the normal. A multi-frame
//! file is a volume of its own (frame positions from its per-frame functional groups, an RT
//! dose's Grid Frame Offset Vector, or Spacing Between Slices). Rescale slope and intercept
//! map stored values to the source's units; the directions (LPS, as DICOM's patient
//! coordinates) turn the volume head up like NIfTI's.

use std::path::{Path, PathBuf};

use dicom_object::{InMemDicomObject, OpenFileOptions, Tag};
use dicom_pixeldata::{ConvertOptions, ModalityLutOption, PixelDecoder};

use super::raw::{decode, DataType, Endian};
use super::{orientation, ReadOptions, Volume, VolumeError};

const SERIES_UID: Tag = Tag(0x0020, 0x000E);
const SERIES_DESCRIPTION: Tag = Tag(0x0008, 0x103E);
const POSITION: Tag = Tag(0x0020, 0x0032);
const ORIENTATION: Tag = Tag(0x0020, 0x0037);
const PIXEL_SPACING: Tag = Tag(0x0028, 0x0030);
const ROWS: Tag = Tag(0x0028, 0x0010);
const COLUMNS: Tag = Tag(0x0028, 0x0011);
const FRAMES: Tag = Tag(0x0028, 0x0008);
const SAMPLES: Tag = Tag(0x0028, 0x0002);
const BITS_ALLOCATED: Tag = Tag(0x0028, 0x0100);
const PIXEL_REPRESENTATION: Tag = Tag(0x0028, 0x0103);
const SLOPE: Tag = Tag(0x0028, 0x1053);
const INTERCEPT: Tag = Tag(0x0028, 0x1052);
const SLICE_THICKNESS: Tag = Tag(0x0018, 0x0050);
const SPACING_BETWEEN_SLICES: Tag = Tag(0x0018, 0x0088);
const GRID_FRAME_OFFSETS: Tag = Tag(0x3004, 0x000C);
const DOSE_GRID_SCALING: Tag = Tag(0x3004, 0x000E);
const SHARED_GROUPS: Tag = Tag(0x5200, 0x9229);
const PER_FRAME_GROUPS: Tag = Tag(0x5200, 0x9230);
const PLANE_POSITION: Tag = Tag(0x0020, 0x9113);
const PLANE_ORIENTATION: Tag = Tag(0x0020, 0x9116);
const PIXEL_MEASURES: Tag = Tag(0x0028, 0x9110);
const PIXEL_DATA: Tag = Tag(0x7FE0, 0x0010);

/// Whether `path` starts as a DICOM Part 10 file does (`DICM` after a 128-byte preamble).
pub(crate) fn is_dicom(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 132];
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut head)).is_ok() && &head[128..] == b"DICM"
}

/// What the header of one file says, before its pixels are decoded.
struct Slice {
    path: PathBuf,
    series: String,
    description: String,
    rows: u32,
    columns: u32,
    frames: u32,
    orientation: Option<[f64; 6]>,
    position: Option<[f64; 3]>,
    pixel_spacing: Option<[f64; 2]>,
    rescale: (f64, f64),
    bits: u16,
    signed: bool,
}

/// A multi-valued number (DS text `a\\b\\c`, also where a writer left it as UN bytes, or
/// binary FD/FL).
fn numbers(object: &InMemDicomObject, tag: Tag) -> Option<Vec<f64>> {
    let element = object.get(tag)?;
    let bytes = element.to_bytes().ok()?;
    let text = std::str::from_utf8(&bytes).ok().and_then(|t| t.trim_end_matches(['\0', ' ']).split('\\').map(|v| v.trim().parse::<f64>().ok()).collect::<Option<Vec<f64>>>());
    text.or_else(|| element.to_multi_float64().ok())
}

/// `tag` in the object or in the first item of `sequence` within `group` (functional groups).
fn in_group(object: &InMemDicomObject, group: Tag, sequence: Tag, tag: Tag) -> Option<Vec<f64>> {
    numbers(object.get(group)?.items()?.first()?.get(sequence)?.items()?.first()?, tag)
}

fn header(path: &Path, object: &InMemDicomObject) -> Result<Slice, VolumeError> {
    let bad = |field: &str, problem: String| VolumeError::format(path, format!("DICOM {field}: {problem}"));
    let integer = |tag: Tag, field: &str| -> Result<u32, VolumeError> {
        object.get(tag).ok_or_else(|| bad(field, "missing".into()))?.to_int::<u32>().map_err(|e| bad(field, e.to_string()))
    };
    let text = |tag: Tag| object.get(tag).and_then(|e| e.to_str().ok()).map(|s| s.trim().to_string()).unwrap_or_default();
    let fixed = |v: Option<Vec<f64>>, n: usize| v.filter(|v| v.len() == n);
    let orientation = fixed(numbers(object, ORIENTATION), 6).or_else(|| fixed(in_group(object, SHARED_GROUPS, PLANE_ORIENTATION, ORIENTATION), 6));
    let pixel_spacing = fixed(numbers(object, PIXEL_SPACING), 2).or_else(|| fixed(in_group(object, SHARED_GROUPS, PIXEL_MEASURES, PIXEL_SPACING), 2));
    let samples = object.get(SAMPLES).and_then(|e| e.to_int::<u32>().ok()).unwrap_or(1);
    if samples != 1 {
        return Err(bad("Samples per Pixel", format!("{samples}: a colour image is not a volume of scalars")));
    }
    // An RT dose's stored values times its Dose Grid Scaling are Gy.
    let dose = object.get(DOSE_GRID_SCALING).and_then(|e| e.to_float64().ok()).filter(|s| s.is_finite() && *s > 0.0).unwrap_or(1.0);
    let slope = dose * object.get(SLOPE).and_then(|e| e.to_float64().ok()).filter(|s| s.is_finite() && *s != 0.0).unwrap_or(1.0);
    let intercept = object.get(INTERCEPT).and_then(|e| e.to_float64().ok()).filter(|s| s.is_finite()).unwrap_or(0.0);
    Ok(Slice {
        path: path.to_path_buf(),
        series: text(SERIES_UID),
        description: text(SERIES_DESCRIPTION),
        rows: integer(ROWS, "Rows")?,
        columns: integer(COLUMNS, "Columns")?,
        frames: object.get(FRAMES).and_then(|e| e.to_int::<u32>().ok()).unwrap_or(1).max(1),
        orientation: orientation.map(|v| [v[0], v[1], v[2], v[3], v[4], v[5]]),
        position: fixed(numbers(object, POSITION), 3).map(|v| [v[0], v[1], v[2]]),
        pixel_spacing: pixel_spacing.map(|v| [v[0], v[1]]),
        rescale: (slope, intercept),
        bits: integer(BITS_ALLOCATED, "Bits Allocated")? as u16,
        signed: integer(PIXEL_REPRESENTATION, "Pixel Representation")? == 1,
    })
}

fn open(path: &Path, until_pixels: bool) -> Result<dicom_object::DefaultDicomObject, VolumeError> {
    let options = OpenFileOptions::new();
    let options = if until_pixels { options.read_until(PIXEL_DATA) } else { options };
    options.open_file(path).map_err(|e| VolumeError::format(path, format!("not a DICOM file dicom-rs reads: {e}")))
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// A folder of slices, or the series one file of it belongs to (a multi-frame file alone).
pub(crate) fn load(path: &Path, options: &ReadOptions) -> Result<Volume, VolumeError> {
    let (folder, series) = if path.is_dir() {
        (path.to_path_buf(), options.series.clone())
    } else {
        let object = open(path, true)?;
        let slice = header(path, &object)?;
        if slice.frames > 1 {
            return multi_frame(path, options);
        }
        (path.parent().unwrap_or(Path::new(".")).to_path_buf(), Some(options.series.clone().unwrap_or(slice.series)))
    };
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&folder).map_err(|e| VolumeError::io(&folder, e))?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect();
    entries.sort();
    let mut slices = Vec::new();
    let mut skipped = 0usize;
    for file in &entries {
        if !is_dicom(file) {
            skipped += 1;
            continue;
        }
        let object = open(file, true)?;
        if object.get(ROWS).is_none() {
            skipped += 1; // DICOMDIR, reports, plans: no image
            continue;
        }
        slices.push(header(file, &object)?);
    }
    if slices.is_empty() {
        return Err(VolumeError::format(&folder, format!("no DICOM images here ({} files, none a DICOM image)", entries.len())));
    }
    let mut uids: Vec<(String, String, usize)> = Vec::new();
    for s in &slices {
        match uids.iter_mut().find(|(u, _, _)| *u == s.series) {
            Some(entry) => entry.2 += 1,
            None => uids.push((s.series.clone(), s.description.clone(), 1)),
        }
    }
    let chosen = match series {
        Some(uid) => {
            if !uids.iter().any(|(u, _, _)| *u == uid) {
                return Err(VolumeError::format(&folder, format!("no series {uid} here; the series: {}", listing(&uids))));
            }
            uid
        }
        None if uids.len() == 1 => uids[0].0.clone(),
        None => return Err(VolumeError::format(&folder, format!("{} series here, choose one with --series UID: {}", uids.len(), listing(&uids)))),
    };
    slices.retain(|s| s.series == chosen);
    if let Some(multi) = slices.iter().find(|s| s.frames > 1) {
        return Err(VolumeError::format(&multi.path, "a multi-frame file in a series of slices: give the file itself as the volume".to_string()));
    }
    let mut volume = series_volume(&folder, slices, options)?;
    if skipped > 0 {
        volume.warnings.push(format!("{}: {skipped} file(s) that are not DICOM images were left out", folder.display()));
    }
    Ok(volume)
}

fn listing(uids: &[(String, String, usize)]) -> String {
    uids.iter().map(|(u, d, n)| format!("{u} ('{d}', {n} images)")).collect::<Vec<_>>().join(", ")
}

/// Slices sorted along their normal, checked to make one evenly spaced volume.
fn series_volume(folder: &Path, mut slices: Vec<Slice>, options: &ReadOptions) -> Result<Volume, VolumeError> {
    let bad = |file: &Path, problem: String| VolumeError::format(file, format!("DICOM series: {problem}"));
    let (rows, columns, bits, signed) = (slices[0].rows, slices[0].columns, slices[0].bits, slices[0].signed);
    // One slice needs no order: without an orientation it is shown as stored.
    let stated = slices[0].orientation;
    if slices.len() == 1 && stated.is_none() {
        slices[0].orientation = Some([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        slices[0].position.get_or_insert([0.0; 3]);
    }
    let orientation = slices[0].orientation.ok_or_else(|| bad(&slices[0].path, "Image Orientation (Patient) missing: the slices cannot be ordered".into()))?;
    let (row, column) = ([orientation[0], orientation[1], orientation[2]], [orientation[3], orientation[4], orientation[5]]);
    let normal = cross(row, column);
    for s in &slices {
        if (s.rows, s.columns) != (rows, columns) {
            return Err(bad(&s.path, format!("{}x{} pixels, the series' first slice has {columns}x{rows}", s.columns, s.rows)));
        }
        if s.orientation.is_none_or(|o| o.iter().zip(&orientation).any(|(a, b)| (a - b).abs() > 1e-4)) {
            return Err(bad(&s.path, "Image Orientation (Patient) differs from the series' first slice".into()));
        }
        if s.position.is_none() {
            return Err(bad(&s.path, "Image Position (Patient) missing: the slice cannot be placed".into()));
        }
        if s.bits != bits || s.signed != signed {
            return Err(bad(&s.path, "Bits Allocated or Pixel Representation differs from the series' first slice".into()));
        }
    }
    let [row_spacing, column_spacing] = pixel_spacing(&slices[0])?;
    let key = |s: &Slice| dot(s.position.unwrap_or_default(), normal);
    slices.sort_by(|a, b| key(a).total_cmp(&key(b)));
    let keys: Vec<f64> = slices.iter().map(key).collect();
    let spacing_z = if slices.len() > 1 {
        let gaps: Vec<f64> = keys.windows(2).map(|w| w[1] - w[0]).collect();
        if let Some(i) = gaps.iter().position(|g| *g < 1e-4) {
            return Err(bad(&slices[i + 1].path, format!("at the same position as {} ({:.3} mm along the normal)", slices[i].path.display(), keys[i])));
        }
        let mut sorted = gaps.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        if let Some(i) = gaps.iter().position(|g| (g - median).abs() > 0.01 * median.max(0.1)) {
            return Err(bad(&slices[i + 1].path, format!("{:.3} mm after the slice before it, while the series' slices are {median:.3} mm apart (a missing or extra slice?)", gaps[i])));
        }
        // Stacked along the normal: a tilted gantry shifts each slice within its plane.
        let p0 = slices[0].position.unwrap_or_default();
        let in_plane = row_spacing.min(column_spacing) * 0.5;
        for (s, k) in slices.iter().zip(&keys) {
            let p = s.position.unwrap_or_default();
            let off = [0, 1, 2].map(|a| p[a] - p0[a] - (k - keys[0]) * normal[a]);
            if dot(off, off).sqrt() > in_plane {
                return Err(bad(&s.path, "not stacked along the slice normal (a tilted gantry?): resample the series first".into()));
            }
        }
        median
    } else {
        1.0
    };
    let dims = [columns, rows, slices.len() as u32];
    let directions = stated.and_then(|_| orientation::from_nrrd("LPS", &[row, column, normal]));
    let name = folder.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let frames: Vec<(PathBuf, u32, (f64, f64))> = slices.iter().map(|s| (s.path.clone(), 0, s.rescale)).collect();
    let mut volume = voxels(&name, &frames, dims, [column_spacing, row_spacing, spacing_z], bits, signed, options)?;
    volume.directions = directions;
    Ok(volume)
}

fn pixel_spacing(slice: &Slice) -> Result<[f64; 2], VolumeError> {
    match slice.pixel_spacing {
        Some(s) if s.iter().all(|v| v.is_finite() && *v > 0.0) => Ok(s),
        Some(s) => Err(VolumeError::format(&slice.path, format!("DICOM Pixel Spacing {s:?}: two positive numbers"))),
        None => Ok([1.0, 1.0]),
    }
}

/// A multi-frame file: its frames are the slices.
fn multi_frame(path: &Path, options: &ReadOptions) -> Result<Volume, VolumeError> {
    let object = open(path, true)?;
    let slice = header(path, &object)?;
    let frames = slice.frames as usize;
    let bad = |field: &str, problem: String| VolumeError::format(path, format!("DICOM {field}: {problem}"));
    let orientation = slice.orientation;
    let normal = orientation.map(|o| cross([o[0], o[1], o[2]], [o[3], o[4], o[5]]));
    let mut warnings = Vec::new();
    // Frame positions along the normal: per-frame plane positions, or an RT dose's offsets.
    let per_frame: Option<Vec<f64>> = (|| {
        let items = object.get(PER_FRAME_GROUPS)?.items()?;
        let n = normal?;
        items.iter().map(|item| numbers(item.get(PLANE_POSITION)?.items()?.first()?, POSITION).filter(|p| p.len() == 3).map(|p| dot([p[0], p[1], p[2]], n))).collect()
    })();
    let offsets = per_frame.or_else(|| numbers(&object, GRID_FRAME_OFFSETS));
    let spacing_z = match offsets {
        Some(o) if o.len() == frames && frames > 1 => {
            let gaps: Vec<f64> = o.windows(2).map(|w| w[1] - w[0]).collect();
            let g = gaps[0];
            if g.abs() < 1e-6 || gaps.iter().any(|x| (x - g).abs() > 0.01 * g.abs().max(0.1)) {
                return Err(bad("frame positions", format!("{o:?} are not evenly spaced")));
            }
            if g < 0.0 {
                warnings.push(format!("{}: frames run against the slice normal; shown in file order", path.display()));
            }
            g.abs()
        }
        Some(o) if o.len() != frames && frames > 1 => return Err(bad("Grid Frame Offset Vector", format!("{} offsets for {frames} frames", o.len()))),
        _ => match numbers(&object, SPACING_BETWEEN_SLICES).or_else(|| numbers(&object, SLICE_THICKNESS)).and_then(|v| v.first().copied()).filter(|s| *s > 0.0) {
            Some(s) => {
                warnings.push(format!("{}: no frame positions; frames {s} mm apart (Spacing Between Slices or Slice Thickness)", path.display()));
                s
            }
            None => {
                warnings.push(format!("{}: no frame positions nor slice spacing; frames 1 unit apart", path.display()));
                1.0
            }
        },
    };
    let [row_spacing, column_spacing] = pixel_spacing(&slice)?;
    let dims = [slice.columns, slice.rows, slice.frames];
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let frame_list: Vec<(PathBuf, u32, (f64, f64))> = (0..slice.frames).map(|f| (path.to_path_buf(), f, slice.rescale)).collect();
    let mut volume = voxels(&name, &frame_list, dims, [column_spacing, row_spacing, spacing_z], slice.bits, slice.signed, options)?;
    volume.warnings.extend(warnings);
    volume.directions = match (orientation, normal) {
        (Some(o), Some(n)) => orientation::from_nrrd("LPS", &[[o[0], o[1], o[2]], [o[3], o[4], o[5]], n]),
        _ => None,
    };
    Ok(volume)
}

/// The frames (file, frame, rescale slope and intercept) decoded in order, each file's pixel
/// data once: stored values kept as 8 or 16 bits where every slice shares one rescale,
/// physical values (f64) otherwise.
fn voxels(name: &str, frames: &[(PathBuf, u32, (f64, f64))], dims: [u32; 3], spacing: [f64; 3], bits: u16, signed: bool, options: &ReadOptions) -> Result<Volume, VolumeError> {
    let per_slice = dims[0] as usize * dims[1] as usize;
    let first_rescale = frames.first().map_or((1.0, 0.0), |f| f.2);
    let shared = frames.iter().all(|f| f.2 == first_rescale);
    let dtype = match (shared, bits, signed) {
        (true, 8, false) => DataType::U8,
        (true, 8, true) => DataType::I8,
        (true, 16, false) => DataType::U16,
        (true, 16, true) => DataType::I16,
        _ => DataType::F64,
    };
    let mut bytes = Vec::with_capacity(per_slice * frames.len() * dtype.bytes());
    let raw = ConvertOptions::new().with_modality_lut(ModalityLutOption::None);
    for of_one_file in frames.chunk_by(|a, b| a.0 == b.0) {
        let file = &of_one_file[0].0;
        let object = open(file, false)?;
        let uid = object.meta().transfer_syntax().trim_end_matches('\0').to_string();
        let pixels = object
            .decode_pixel_data()
            .map_err(|e| VolumeError::format(file, format!("DICOM pixel data cannot be decoded ({}, transfer syntax {uid}): {e}", syntax_name(&uid))))?;
        for (_, frame, (slope, intercept)) in of_one_file {
            // dicom-pixeldata converts 8- and 16-bit samples; 32-bit ones (RT dose) are read here.
            let values: Vec<f64> = if bits == 32 {
                // From explicit VR big endian, dicom-rs hands the pixel data over as 16-bit words
                // in host order (OW): the two halves of each 32-bit sample stay in the file's order.
                let big = uid == "1.2.840.10008.1.2.2";
                let data = pixels.frame_data(*frame).map_err(|e| VolumeError::format(file, format!("DICOM frame {frame}: {e}")))?;
                data.chunks_exact(4)
                    .map(|c| {
                        let word = if big { [c[2], c[3], c[0], c[1]] } else { [c[0], c[1], c[2], c[3]] };
                        if signed { i32::from_le_bytes(word) as f64 } else { u32::from_le_bytes(word) as f64 }
                    })
                    .collect()
            } else {
                pixels.to_vec_frame_with_options(*frame, &raw).map_err(|e| VolumeError::format(file, format!("DICOM pixel data cannot be converted: {e}")))?
            };
            if values.len() < per_slice || (values.len() > per_slice && !options.allow_trailing) {
                return Err(VolumeError::format(file, format!("DICOM frame {frame} holds {} pixels, Rows x Columns is {per_slice}", values.len())));
            }
            for &v in &values[..per_slice] {
                match dtype {
                    DataType::U8 => bytes.push(v as u8),
                    DataType::I8 => bytes.push(v as i8 as u8),
                    DataType::U16 => bytes.extend((v as u16).to_le_bytes()),
                    DataType::I16 => bytes.extend((v as i16).to_le_bytes()),
                    _ => bytes.extend((slope * v + intercept).to_le_bytes()),
                }
            }
        }
    }
    let (slope, intercept) = if dtype == DataType::F64 { (1.0, 0.0) } else { first_rescale };
    decode(name, &bytes, dims, dtype, Endian::Little, slope, intercept)?.into_volume(name, dims, spacing)
}

/// The transfer syntaxes a user meets, by name (dicom-rs decodes those marked).
fn syntax_name(uid: &str) -> &'static str {
    match uid {
        "1.2.840.10008.1.2" => "implicit VR little endian",
        "1.2.840.10008.1.2.1" => "explicit VR little endian",
        "1.2.840.10008.1.2.1.99" => "deflated explicit VR little endian",
        "1.2.840.10008.1.2.2" => "explicit VR big endian",
        "1.2.840.10008.1.2.4.50" => "JPEG baseline",
        "1.2.840.10008.1.2.4.51" => "JPEG extended (12-bit JPEG is not decoded here)",
        "1.2.840.10008.1.2.4.57" | "1.2.840.10008.1.2.4.70" => "JPEG lossless",
        "1.2.840.10008.1.2.4.80" | "1.2.840.10008.1.2.4.81" => "JPEG-LS (not decoded here: convert it, e.g. gdcmconv --raw)",
        "1.2.840.10008.1.2.4.90" | "1.2.840.10008.1.2.4.91" => "JPEG 2000 (not decoded here: convert it, e.g. gdcmconv --raw)",
        "1.2.840.10008.1.2.5" => "RLE lossless",
        _ => "a transfer syntax",
    }
}
