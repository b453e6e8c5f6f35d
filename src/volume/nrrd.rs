//! NRRD (`.nrrd` attached, `.nhdr` detached) with raw and gzip encodings.

use std::io::Read;
use std::path::Path;

use super::raw::{decode, DataType, Endian};
use super::{Volume, VolumeError};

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

/// Spacing from `space directions: (a,b,c) (d,e,f) (g,h,i)`: the length of each vector.
fn spacing_from_directions(text: &str) -> Option<Vec<f64>> {
    let mut out = Vec::new();
    for vector in text.split(')').map(str::trim).filter(|s| !s.is_empty()) {
        let inner = vector.trim_start_matches('(');
        if inner.trim() == "none" {
            continue;
        }
        let components: Option<Vec<f64>> = inner.split(',').map(|c| c.trim().parse::<f64>().ok()).collect();
        let c = components?;
        out.push(c.iter().map(|x| x * x).sum::<f64>().sqrt());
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
    let mut dtype = None;
    let mut sizes: Vec<u32> = Vec::new();
    let mut dimension = 0usize;
    let mut encoding = String::from("raw");
    let mut endian = Endian::Little;
    let mut spacing: Option<Vec<f64>> = None;
    let mut data_file: Option<String> = None;
    for line in header.lines().skip(1) {
        let line = line.trim_end_matches('\r');
        if line.starts_with('#') || line.trim().is_empty() || line.contains(":=") {
            continue;
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(VolumeError::format(path, format!("malformed NRRD header line '{line}'")));
        };
        let value = value.trim();
        match key.trim() {
            "type" => {
                dtype = Some(data_type(value).ok_or_else(|| VolumeError::format(path, format!("unsupported NRRD type '{value}'")))?)
            }
            "dimension" => {
                dimension = value.parse().map_err(|_| VolumeError::format(path, format!("bad NRRD dimension '{value}'")))?
            }
            "sizes" => {
                sizes = value
                    .split_whitespace()
                    .map(|s| s.parse::<u32>().ok().filter(|&v| v > 0))
                    .collect::<Option<Vec<u32>>>()
                    .ok_or_else(|| VolumeError::format(path, format!("bad NRRD sizes '{value}'")))?
            }
            "encoding" => encoding = value.to_string(),
            "endian" => {
                endian = value.parse::<Endian>().map_err(|_| VolumeError::format(path, format!("bad NRRD endian '{value}'")))?
            }
            "spacings" => {
                spacing = Some(value.split_whitespace().filter_map(|s| s.parse::<f64>().ok()).filter(|s| s.is_finite()).collect())
            }
            "space directions" => spacing = spacing_from_directions(value),
            "data file" | "datafile" => data_file = Some(value.to_string()),
            _ => {}
        }
    }
    let dtype = dtype.ok_or_else(|| VolumeError::format(path, "NRRD header has no type field"))?;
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
    decode(&name, &payload, dims, dtype, endian, 1.0, 0.0)
        .map_err(|e| VolumeError::format(path, e.to_string()))?
        .into_volume(&name, dims, spacing)
}
