//! NRRD (`.nrrd` attached, `.nhdr` detached) with raw and gzip encodings; detached data in
//! one file, a `LIST` of them or a numbered pattern, after `line skip` lines and `byte skip`
//! bytes (-1: the data is the file's last bytes; with gzip the bytes are skipped after
//! decompression, as teem does).

use std::io::Read;
use std::path::{Path, PathBuf};

use super::detached::{self, Skip, Source};
use super::raw::{decode, DataType, Endian};
use super::{orientation, ReadOptions, Volume, VolumeError};

fn data_type(text: &str) -> Option<DataType> {
    Some(match text {
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => DataType::U8,
        "signed char" | "int8" | "int8_t" => DataType::I8,
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => DataType::U16,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => DataType::I16,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => DataType::U32,
        "int" | "signed int" | "int32" | "int32_t" => DataType::I32,
        "float" => DataType::F32,
        "double" => DataType::F64,
        _ => return None,
    })
}

/// The vectors of `space directions: (a,b,c) (d,e,f) (g,h,i)` (an axis of `none` skipped).
fn direction_vectors(text: &str) -> Option<Vec<Vec<f64>>> {
    let mut out = Vec::new();
    for vector in text.split(')').map(str::trim).filter(|s| !s.is_empty()) {
        let inner = vector.trim_start_matches('(');
        if inner.trim() == "none" {
            continue;
        }
        let components: Option<Vec<f64>> = inner.split(',').map(|c| c.trim().parse::<f64>().ok()).collect();
        out.push(components?);
    }
    Some(out)
}

pub(crate) fn load(path: &Path, options: &ReadOptions) -> Result<Volume, VolumeError> {
    let bytes = std::fs::read(path).map_err(|e| VolumeError::io(path, e))?;
    if !bytes.starts_with(b"NRRD000") {
        return Err(VolumeError::format(path, "not a NRRD file (no NRRD000X magic line)"));
    }
    // The header ends at the first empty line.
    let end = bytes
        .windows(2)
        .position(|w| w == b"\n\n")
        .map(|p| (p + 1, p + 2))
        .or_else(|| bytes.windows(4).position(|w| w == b"\r\n\r\n").map(|p| (p + 2, p + 4)));
    let (header_end, data_start) = match end {
        Some(e) => e,
        None if path.extension().is_some_and(|e| e == "nhdr") => (bytes.len(), bytes.len()),
        None => return Err(VolumeError::format(path, "NRRD header has no blank line before the data")),
    };
    let header = String::from_utf8_lossy(&bytes[..header_end]);
    let bad = |field: &str, problem: String| VolumeError::format(path, format!("NRRD field '{field}': {problem}"));
    let mut dtype = None;
    let mut sizes: Vec<u32> = Vec::new();
    let mut dimension: Option<usize> = None;
    let mut encoding: Option<String> = None;
    let mut endian: Option<Endian> = None;
    let mut spacing: Option<Vec<f64>> = None;
    let mut spacings_given = 0usize;
    let mut data_files: Option<Vec<PathBuf>> = None;
    let mut listing = false;
    let mut line_skip = 0usize;
    let mut byte_skip = Skip::Bytes(0);
    let mut seen: Vec<String> = Vec::new();
    let mut space: Option<String> = None;
    let mut directions: Option<Vec<Vec<f64>>> = None;
    for line in header.lines().skip(1) {
        let line = line.trim_end_matches('\r');
        // After `data file: LIST` every line names a data file.
        if listing {
            if !line.trim().is_empty() {
                data_files.get_or_insert_with(Vec::new).push(detached::beside(path, line.trim()));
            }
            continue;
        }
        if line.starts_with('#') || line.trim().is_empty() || line.contains(":=") {
            continue;
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(VolumeError::format(path, format!("malformed NRRD header line '{line}'")));
        };
        let value = value.trim();
        // The format allows each field once.
        let field = key.trim().to_string();
        if seen.contains(&field) {
            return Err(bad(&field, "given twice".into()));
        }
        seen.push(field);
        match key.trim() {
            "type" => {
                dtype = Some(data_type(value).ok_or_else(|| VolumeError::format(path, format!("unsupported NRRD type '{value}'")))?)
            }
            "dimension" => dimension = Some(value.parse().ok().filter(|&d: &usize| d >= 1).ok_or_else(|| bad("dimension", format!("'{value}' is not a positive integer")))?),
            "sizes" => {
                sizes = value
                    .split_whitespace()
                    .map(|s| s.parse::<u32>().ok().filter(|&v| v > 0))
                    .collect::<Option<Vec<u32>>>()
                    .ok_or_else(|| VolumeError::format(path, format!("bad NRRD sizes '{value}'")))?
            }
            "encoding" => encoding = Some(value.to_string()),
            "endian" => endian = Some(value.parse::<Endian>().map_err(|_| bad("endian", format!("'{value}': little or big")))?),
            "spacings" => {
                spacings_given = value.split_whitespace().count();
                spacing = Some(value.split_whitespace().filter_map(|s| s.parse::<f64>().ok()).filter(|s| s.is_finite()).collect())
            }
            "space directions" => {
                let vectors = direction_vectors(value).ok_or_else(|| bad("space directions", format!("'{value}': vectors (x,y,z) or none")))?;
                spacing = Some(vectors.iter().map(|c| c.iter().map(|x| x * x).sum::<f64>().sqrt()).collect());
                directions = Some(vectors);
            }
            "space" => space = Some(value.to_string()),
            "data file" | "datafile" => {
                let words: Vec<&str> = value.split_whitespace().collect();
                match words.as_slice() {
                    ["LIST", ..] => listing = true,
                    [pattern, min, max, step, ..] if pattern.contains('%') => {
                        let number = |w: &str| w.parse::<i64>().map_err(|_| bad("data file", format!("'{value}': {w} is not an integer (pattern min max step)")));
                        let names = detached::numbered(pattern, number(min)?, number(max)?, number(step)?).map_err(|e| bad("data file", e))?;
                        data_files = Some(names.iter().map(|n| detached::beside(path, n)).collect());
                    }
                    [pattern, ..] if pattern.contains('%') => return Err(bad("data file", format!("'{value}': a pattern needs min, max and step"))),
                    [] => return Err(bad("data file", "empty".into())),
                    _ => data_files = Some(vec![detached::beside(path, value)]),
                }
            }
            "line skip" | "lineskip" => line_skip = value.parse().map_err(|_| bad("line skip", format!("'{value}' is not a count of lines")))?,
            "byte skip" | "byteskip" => byte_skip = Skip::parse(value, "byte skip").map_err(|e| bad("byte skip", e))?,
            // The remaining fields (content, kinds, space origin, ...) do not change the voxels.
            _ => {}
        }
    }
    let dtype = dtype.ok_or_else(|| VolumeError::format(path, "NRRD header has no type field"))?;
    // The fields the format requires, and their agreement with each other.
    let dimension = dimension.ok_or_else(|| bad("dimension", "missing (a NRRD header must give it)".into()))?;
    if sizes.is_empty() {
        return Err(bad("sizes", "missing (a NRRD header must give it)".into()));
    }
    if sizes.len() != dimension {
        return Err(bad("sizes", format!("{} sizes for dimension {dimension}", sizes.len())));
    }
    if spacings_given != 0 && spacings_given != dimension {
        return Err(bad("spacings", format!("{spacings_given} spacings for dimension {dimension}")));
    }
    let encoding = encoding.ok_or_else(|| bad("encoding", "missing (a NRRD header must give it: raw or gzip)".into()))?;
    let endian = match endian {
        Some(e) => e,
        None if dtype.bytes() == 1 => Endian::Little,
        None => return Err(bad("endian", format!("missing: a {}-byte type needs it", dtype.bytes()))),
    };
    // A leading axis of size 1 (a scalar channel) is allowed.
    if dimension == 4 && sizes.first() == Some(&1) {
        sizes.remove(0);
        if let Some(s) = spacing.as_mut() {
            if s.len() == 4 {
                s.remove(0);
            }
        }
    } else if dimension != 3 {
        return Err(VolumeError::format(path, format!("NRRD dimension {dimension}: only 3-D scalar volumes are supported")));
    }
    if sizes.len() != 3 {
        return Err(VolumeError::format(path, format!("NRRD sizes has {} entries, 3 expected", sizes.len())));
    }
    let dims = [sizes[0], sizes[1], sizes[2]];
    let spacing = match spacing {
        Some(s) if s.len() == 3 && s.iter().all(|v| *v > 0.0) => [s[0], s[1], s[2]],
        _ => [1.0; 3],
    };
    if listing && data_files.is_none() {
        return Err(bad("data file", "LIST names no files on the lines after it".into()));
    }
    let gzip = match encoding.as_str() {
        "raw" => false,
        "gzip" | "gz" => true,
        other => return Err(VolumeError::format(path, format!("unsupported NRRD encoding '{other}': use raw or gzip"))),
    };
    if gzip && byte_skip == Skip::Last {
        return Err(bad("byte skip", "-1 (the data is the file's last bytes) is only for raw encoding, not gzip".into()));
    }
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (_, needed) = super::raw::data_size(&name, [sizes[0], sizes[1], sizes[2]], dtype)?;
    // Each data file (the attached data counts as one) holds an equal share of the voxels.
    let source = match data_files {
        Some(files) => Source::Files(files),
        None => Source::Attached(&bytes[data_start..]),
    };
    let what = format!("sizes {} {} {} of type {dtype:?}", sizes[0], sizes[1], sizes[2]);
    let what = if source.len() > 1 { format!("{what} in {} data files", source.len()) } else { what };
    // One raw data file, no lines to skip: its 8- and 16-bit voxels are mapped, as a raw file's.
    let mapped = if gzip || line_skip > 0 { None } else { source.mapped(byte_skip, dims, dtype, endian, options)? };
    let decoded = match mapped {
        Some(decoded) => decoded,
        None => {
            if gzip {
                super::check_inflated_fits(path, needed as u64)?;
            }
            let mut payload = Vec::with_capacity(needed);
            source.each(path, "data file", needed, |file, data, share| {
                let data = detached::skip_lines(file, "line skip", data, line_skip)?;
                let decompressed;
                let data = if gzip {
                    let mut out = Vec::new();
                    flate2::read::MultiGzDecoder::new(data)
                        .read_to_end(&mut out)
                        .map_err(|e| VolumeError::format(file, format!("gzip data is corrupt: {e}")))?;
                    decompressed = out;
                    &decompressed[..]
                } else {
                    data
                };
                let data = byte_skip.apply(file, "byte skip", data, share)?;
                options.take(file, "NRRD", &what, data, share, &mut payload)
            })?;
            decode(&name, &payload, dims, dtype, endian, 1.0, 0.0).map_err(|e| VolumeError::format(path, e.to_string()))?
        }
    };
    let mut volume = decoded.into_volume(&name, dims, spacing)?;
    // The stated orientation: `space` and three 3-vectors of `space directions`.
    if let (Some(space), Some(vectors)) = (&space, &directions) {
        let vectors: Option<Vec<[f64; 3]>> = vectors.iter().map(|v| <[f64; 3]>::try_from(v.as_slice()).ok()).collect();
        volume.directions = vectors.and_then(|v| orientation::from_nrrd(space, &v));
    }
    Ok(volume)
}
