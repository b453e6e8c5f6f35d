//! NRRD (`.nrrd` attached, `.nhdr` detached) with raw and gzip encodings.

use std::io::Read;
use std::path::Path;

use super::raw::{decode, DataType, Endian};
use super::{orientation, Volume, VolumeError};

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

pub(crate) fn load(path: &Path) -> Result<Volume, VolumeError> {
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
    let mut data_file: Option<String> = None;
    let mut seen: Vec<String> = Vec::new();
    let mut space: Option<String> = None;
    let mut directions: Option<Vec<Vec<f64>>> = None;
    for line in header.lines().skip(1) {
        let line = line.trim_end_matches('\r');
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
            "data file" | "datafile" => data_file = Some(value.to_string()),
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
    let payload = match data_file {
        Some(file) => {
            let detached = path.parent().unwrap_or(Path::new(".")).join(file);
            std::fs::read(&detached).map_err(|e| VolumeError::io(&detached, e))?
        }
        None => bytes[data_start..].to_vec(),
    };
    let payload = match encoding.as_str() {
        "raw" => payload,
        "gzip" | "gz" => {
            let mut out = Vec::new();
            flate2::read::MultiGzDecoder::new(payload.as_slice())
                .read_to_end(&mut out)
                .map_err(|e| VolumeError::format(path, format!("gzip data is corrupt: {e}")))?;
            out
        }
        other => return Err(VolumeError::format(path, format!("unsupported NRRD encoding '{other}': use raw or gzip"))),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut volume = decode(&name, &payload, dims, dtype, endian, 1.0, 0.0)
        .map_err(|e| VolumeError::format(path, e.to_string()))?
        .into_volume(&name, dims, spacing)?;
    // The stated orientation: `space` and three 3-vectors of `space directions`.
    if let (Some(space), Some(vectors)) = (&space, &directions) {
        let vectors: Option<Vec<[f64; 3]>> = vectors.iter().map(|v| <[f64; 3]>::try_from(v.as_slice()).ok()).collect();
        volume.directions = vectors.and_then(|v| orientation::from_nrrd(space, &v));
    }
    Ok(volume)
}
