//! MetaImage (ITK's MetaIO): `.mha` with the voxels after the header (`ElementDataFile =
//! LOCAL`) and `.mhd` with them in a data file, a `LIST` of files or a numbered pattern.
//! Read: `NDims` 3, `DimSize`, `ElementType` (MET_CHAR to MET_DOUBLE, one channel),
//! `ElementSpacing` (or `ElementSize`), `BinaryDataByteOrderMSB` (or `ElementByteOrderMSB`),
//! `CompressedData` (zlib) with `CompressedDataSize`, `HeaderSize` (the bytes before the
//! voxels in each data file; -1: they are its last bytes) and `TransformMatrix` (the
//! directions of the voxel axes, three at a time, in ITK's LPS space; not where
//! `AnatomicalOrientation` is `???`, as VTK writes it). `ElementDataFile` ends the header, as
//! MetaIO requires.

use std::io::Read;
use std::path::{Path, PathBuf};

use super::detached::{self, Skip, Source};
use super::raw::{decode, DataType, Endian};
use super::{orientation, ReadOptions, Volume, VolumeError};

fn element_type(text: &str) -> Option<DataType> {
    Some(match text {
        "MET_UCHAR" => DataType::U8,
        "MET_CHAR" => DataType::I8,
        "MET_USHORT" => DataType::U16,
        "MET_SHORT" => DataType::I16,
        "MET_UINT" => DataType::U32,
        "MET_INT" => DataType::I32,
        "MET_FLOAT" => DataType::F32,
        "MET_DOUBLE" => DataType::F64,
        _ => return None,
    })
}

/// Where the voxels are.
enum DataFile {
    /// After the header, in the same file.
    Local,
    /// In these files, in order.
    Files(Vec<PathBuf>),
}

pub(crate) fn load(path: &Path, options: &ReadOptions) -> Result<Volume, VolumeError> {
    let bytes = std::fs::read(path).map_err(|e| VolumeError::io(path, e))?;
    let bad = |field: &str, problem: String| VolumeError::format(path, format!("MetaImage field {field}: {problem}"));
    let numbers = |field: &str, value: &str| -> Result<Vec<f64>, VolumeError> {
        value
            .split_whitespace()
            .map(|w| w.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<f64>>>()
            .ok_or_else(|| bad(field, format!("'{value}' is not a list of numbers")))
    };
    let boolean = |field: &str, value: &str| match value.to_ascii_lowercase().as_str() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => Err(bad(field, format!("'{value}': True or False"))),
    };
    let mut fields: Vec<(String, String)> = Vec::new();
    let mut data_file = None;
    let mut data_start = 0;
    let mut offset = 0;
    // Header lines `Key = Value` up to ElementDataFile; a LIST's file names follow it.
    while offset < bytes.len() {
        let end = bytes[offset..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |p| offset + p);
        let line = String::from_utf8_lossy(&bytes[offset..end]).trim_end_matches('\r').to_string();
        offset = (end + 1).min(bytes.len());
        if line.trim().is_empty() {
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            let shown: String = line.chars().take(40).collect();
            return Err(VolumeError::format(path, format!("not a MetaImage header: line '{}' is not Key = Value (ElementDataFile, which ends the header, not found before it)", shown.escape_debug())));
        };
        let (key, value) = (key.trim().to_string(), value.trim().to_string());
        if fields.iter().any(|(k, _)| *k == key) {
            return Err(bad(&key, "given twice".into()));
        }
        if key == "ElementDataFile" {
            let words: Vec<&str> = value.split_whitespace().collect();
            data_file = Some(match words.as_slice() {
                ["LOCAL"] => DataFile::Local,
                ["LIST", ..] => {
                    let rest = String::from_utf8_lossy(&bytes[offset..]).into_owned();
                    let files: Vec<PathBuf> = rest.lines().map(str::trim).filter(|l| !l.is_empty()).map(|l| detached::beside(path, l)).collect();
                    if files.is_empty() {
                        return Err(bad("ElementDataFile", "LIST names no files on the lines after it".into()));
                    }
                    DataFile::Files(files)
                }
                [pattern, min, max, step, ..] if pattern.contains('%') => {
                    let number = |w: &str| w.parse::<i64>().map_err(|_| bad("ElementDataFile", format!("'{value}': {w} is not an integer (pattern min max step)")));
                    let names = detached::numbered(pattern, number(min)?, number(max)?, number(step)?).map_err(|e| bad("ElementDataFile", e))?;
                    DataFile::Files(names.iter().map(|n| detached::beside(path, n)).collect())
                }
                [] => return Err(bad("ElementDataFile", "empty".into())),
                _ => DataFile::Files(vec![detached::beside(path, &value)]),
            });
            data_start = offset;
            break;
        }
        fields.push((key, value));
    }
    let field = |name: &str| fields.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str());
    let either = |a: &'static str, b: &'static str| field(a).map(|v| (a, v)).or_else(|| field(b).map(|v| (b, v)));
    let data_file = data_file.ok_or_else(|| bad("ElementDataFile", "missing: the header must end with it (LOCAL or the data file)".into()))?;
    if let Some(kind) = field("ObjectType") {
        if kind != "Image" {
            return Err(bad("ObjectType", format!("'{kind}': only Image holds voxels")));
        }
    }
    let ndims = field("NDims").ok_or_else(|| bad("NDims", "missing".into()))?;
    if ndims != "3" {
        return Err(bad("NDims", format!("{ndims}: only 3-D volumes are read")));
    }
    let dim_size = field("DimSize").ok_or_else(|| bad("DimSize", "missing".into()))?;
    let dims: Vec<u32> = dim_size.split_whitespace().map(|w| w.parse::<u32>().ok().filter(|&d| d > 0)).collect::<Option<_>>().ok_or_else(|| bad("DimSize", format!("'{dim_size}' is not three positive integers")))?;
    let dims: [u32; 3] = dims.try_into().map_err(|d: Vec<u32>| bad("DimSize", format!("{} sizes for NDims 3", d.len())))?;
    let type_text = field("ElementType").ok_or_else(|| bad("ElementType", "missing".into()))?;
    let dtype = element_type(type_text).ok_or_else(|| bad("ElementType", format!("'{type_text}': one of MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, MET_UINT, MET_INT, MET_FLOAT, MET_DOUBLE")))?;
    if let Some(channels) = field("ElementNumberOfChannels") {
        if channels != "1" {
            return Err(bad("ElementNumberOfChannels", format!("{channels}: only scalar volumes (1 channel) are read")));
        }
    }
    let spacing = match either("ElementSpacing", "ElementSize") {
        Some((name, value)) => {
            let s = numbers(name, value)?;
            if s.len() != 3 || s.iter().any(|v| *v <= 0.0) {
                return Err(bad(name, format!("'{value}': three positive spacings")));
            }
            [s[0], s[1], s[2]]
        }
        None => [1.0; 3],
    };
    if let Some(binary) = field("BinaryData") {
        if !boolean("BinaryData", binary)? {
            return Err(bad("BinaryData", "False: ASCII voxels are not read; write the file with binary data".into()));
        }
    }
    let endian = match either("BinaryDataByteOrderMSB", "ElementByteOrderMSB") {
        Some((name, value)) if boolean(name, value)? => Endian::Big,
        _ => Endian::Little,
    };
    let compressed = field("CompressedData").map(|v| boolean("CompressedData", v)).transpose()?.unwrap_or(false);
    let compressed_size = match field("CompressedDataSize") {
        Some(v) => Some(v.parse::<usize>().map_err(|_| bad("CompressedDataSize", format!("'{v}' is not a count of bytes")))?),
        None => None,
    };
    let skip = match field("HeaderSize") {
        Some(v) => Skip::parse(v, "HeaderSize").map_err(|e| bad("HeaderSize", e))?,
        None => Skip::Bytes(0),
    };
    if compressed && skip == Skip::Last {
        return Err(bad("HeaderSize", "-1 (the data is the file's last bytes) needs uncompressed data".into()));
    }
    // An AnatomicalOrientation of `???` (VTK writes it) says the axes have no anatomy.
    let anatomy_unknown = field("AnatomicalOrientation").is_some_and(|o| o.contains('?'));
    let directions = match either("TransformMatrix", "Rotation").or_else(|| field("Orientation").map(|v| ("Orientation", v))) {
        Some(_) if anatomy_unknown => None,
        Some((name, value)) => {
            let m = numbers(name, value)?;
            if m.len() != 9 {
                return Err(bad(name, format!("{} numbers: a 3-D image has 9", m.len())));
            }
            // Each index axis' direction, three numbers at a time, in LPS (ITK's space).
            orientation::from_nrrd("LPS", &[[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]])
        }
        None => None,
    };

    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (_, needed) = super::raw::data_size(&name, dims, dtype)?;
    // HeaderSize is for data files; a .mha's voxels follow its header.
    let source = match data_file {
        DataFile::Local => Source::Attached(&bytes[data_start..]),
        DataFile::Files(files) => Source::Files(files),
    };
    let local = matches!(source, Source::Attached(_));
    if compressed && source.len() > 1 {
        return Err(bad("CompressedData", format!("True with {} data files: compressed voxels are read from one file", source.len())));
    }
    let what = format!("DimSize {} {} {} of {type_text}", dims[0], dims[1], dims[2]);
    // One uncompressed data file: its 8- and 16-bit voxels are mapped, as a raw file's.
    let mapped = if compressed { None } else { source.mapped(skip, dims, dtype, endian, options)? };
    let decoded = match mapped {
        Some(decoded) => decoded,
        None => {
            if compressed {
                super::check_inflated_fits(path, needed as u64)?;
            }
            let mut payload = Vec::with_capacity(needed);
            source.each(path, "ElementDataFile", needed, |file, data, share| {
                let data = if local { data } else { skip.apply(file, "HeaderSize", data, share)? };
                let inflated;
                let data = if compressed {
                    let stream = match compressed_size {
                        Some(n) if n > data.len() => return Err(bad("CompressedDataSize", format!("{n} bytes, but the file holds {} after the header", data.len()))),
                        Some(n) => options.exact(file, &format!("CompressedDataSize {n}"), data, n)?,
                        None => data,
                    };
                    let mut out = Vec::new();
                    flate2::read::ZlibDecoder::new(stream)
                        .read_to_end(&mut out)
                        .map_err(|e| bad("CompressedData", format!("the zlib data is corrupt: {e}")))?;
                    inflated = out;
                    &inflated[..]
                } else {
                    data
                };
                options.take(file, "MetaImage", &what, data, share, &mut payload)
            })?;
            decode(&name, &payload, dims, dtype, endian, 1.0, 0.0).map_err(|e| VolumeError::format(path, e.to_string()))?
        }
    };
    let mut volume = decoded.into_volume(&name, dims, spacing)?;
    volume.directions = directions;
    Ok(volume)
}
