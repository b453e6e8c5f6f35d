//! VTK image data (`.vti`, VTK's XML format, as ParaView and VTK-based simulations save it):
//! the point-data array by name (`volume.array`, default the active scalars, else the first
//! scalar array) of every piece, placed in the whole extent. Data arrays `ascii`, `binary`
//! (base64 inline) and `appended` (raw or base64), uncompressed or in zlib blocks
//! (`vtkZLibDataCompressor`: a header of block count, block size, last block size and the
//! compressed sizes, then the blocks), headers of `UInt32` or `UInt64`, either byte order.
//! The XML through `roxmltree`, zlib through `flate2`, base64 through `base64`; raw appended
//! bytes are not XML, so the document is cut before them.

use std::io::Read;
use std::path::Path;

use base64::Engine;

use super::raw::{decode, DataType, Endian};
use super::{ReadOptions, Volume, VolumeError};

fn array_type(text: &str) -> Option<DataType> {
    Some(match text {
        "UInt8" => DataType::U8,
        "Int8" => DataType::I8,
        "UInt16" => DataType::U16,
        "Int16" => DataType::I16,
        "UInt32" => DataType::U32,
        "Int32" => DataType::I32,
        "Float32" => DataType::F32,
        "Float64" => DataType::F64,
        _ => return None,
    })
}

/// What the whole file shares: byte order, header width, compression and the appended data.
struct Layout<'a> {
    endian: Endian,
    header_bytes: usize,
    compressed: bool,
    appended: Appended<'a>,
}

/// The `AppendedData` section after its underscore.
enum Appended<'a> {
    None,
    Raw(&'a [u8]),
    Base64(&'a [u8]),
}

pub(crate) fn load(path: &Path, options: &ReadOptions) -> Result<Volume, VolumeError> {
    // The file mapped, not read: only the XML before any appended data is scanned and parsed,
    // and a raw appended array that can be mapped itself is never copied.
    let file = std::fs::File::open(path).map_err(|e| VolumeError::io(path, e))?;
    // SAFETY: the map is only read; a file that shrinks while it is read ends the process with
    // a line naming it (`map_guard`), not SIGBUS.
    let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| VolumeError::io(path, e))?;
    let _guard = super::map_guard::guard(&map, path);
    let bytes: &[u8] = &map;
    let bad = |problem: String| VolumeError::format(path, format!("VTK image data: {problem}"));
    // Raw appended bytes are not XML: parse what comes before them, closed.
    let (xml, appended) = match find(&bytes, b"<AppendedData") {
        Some(start) => {
            let tag_end = bytes[start..].iter().position(|&b| b == b'>').map(|p| start + p).ok_or_else(|| bad("the AppendedData tag is not closed".into()))?;
            let tag = std::str::from_utf8(&bytes[start..tag_end]).map_err(|_| bad("the AppendedData tag is not text".into()))?;
            let encoding = attribute_of_tag(tag, "encoding").unwrap_or_default();
            let underscore = bytes[tag_end..].iter().position(|&b| b == b'_').map(|p| tag_end + p + 1).ok_or_else(|| bad("AppendedData does not begin with '_'".into()))?;
            let data = &bytes[underscore..];
            let xml = [&bytes[..start], b"</VTKFile>"].concat();
            let appended = match encoding.as_str() {
                "raw" => Appended::Raw(data),
                "base64" => {
                    let end = find(data, b"</AppendedData>").unwrap_or(data.len());
                    Appended::Base64(&data[..end])
                }
                other => return Err(bad(format!("AppendedData encoding '{other}': raw or base64"))),
            };
            (xml, appended)
        }
        None => (bytes.to_vec(), Appended::None),
    };
    let text = std::str::from_utf8(&xml).map_err(|_| bad("the XML is not UTF-8".into()))?;
    let document = roxmltree::Document::parse(text).map_err(|e| bad(format!("malformed XML: {e}")))?;
    let root = document.root_element();
    if root.tag_name().name() != "VTKFile" || root.attribute("type") != Some("ImageData") {
        return Err(bad(format!("a VTKFile of type ImageData expected, found <{} type={:?}>", root.tag_name().name(), root.attribute("type").unwrap_or(""))));
    }
    let endian = match root.attribute("byte_order").unwrap_or("LittleEndian") {
        "LittleEndian" => Endian::Little,
        "BigEndian" => Endian::Big,
        other => return Err(bad(format!("byte_order '{other}': LittleEndian or BigEndian"))),
    };
    let header_bytes = match root.attribute("header_type").unwrap_or("UInt32") {
        "UInt32" => 4,
        "UInt64" => 8,
        other => return Err(bad(format!("header_type '{other}': UInt32 or UInt64"))),
    };
    let compressed = match root.attribute("compressor") {
        None => false,
        Some("vtkZLibDataCompressor") => true,
        Some(other) => return Err(bad(format!("compressor '{other}' is not read: save with vtkZLibDataCompressor or none"))),
    };
    let layout = Layout { endian, header_bytes, compressed, appended };
    let image = root.children().find(|n| n.has_tag_name("ImageData")).ok_or_else(|| bad("no ImageData element".into()))?;
    let whole = extent(image.attribute("WholeExtent")).map_err(|e| bad(format!("ImageData WholeExtent: {e}")))?;
    let dims = [0, 1, 2].map(|a| (whole[2 * a + 1] - whole[2 * a] + 1) as u32);
    let spacing = match image.attribute("Spacing") {
        Some(text) => {
            let s = floats(text).filter(|s| s.len() == 3 && s.iter().all(|v| *v > 0.0)).ok_or_else(|| bad(format!("ImageData Spacing '{text}': three positive numbers")))?;
            [s[0], s[1], s[2]]
        }
        None => [1.0; 3],
    };
    let mut warnings = Vec::new();
    if let Some(text) = image.attribute("Direction") {
        let d = floats(text).filter(|d| d.len() == 9).ok_or_else(|| bad(format!("ImageData Direction '{text}': nine numbers")))?;
        if d != [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] {
            warnings.push(format!("{}: ImageData Direction {text} is not applied: the volume is shown with its index axes along x, y, z", path.display()));
        }
    }
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let pieces: Vec<roxmltree::Node> = image.children().filter(|n| n.has_tag_name("Piece")).collect();
    if pieces.is_empty() {
        return Err(bad("ImageData has no Piece".into()));
    }
    // Every piece's array, placed in the whole extent (pieces may share their boundary points).
    let mut dtype = None;
    let mut chosen = String::new();
    let mut whole_bytes = Vec::new();
    let mut covered = Vec::new();
    for (p, piece) in pieces.iter().enumerate() {
        let piece_extent = extent(piece.attribute("Extent")).map_err(|e| bad(format!("Piece {p} Extent: {e}")))?;
        if (0..3).any(|a| piece_extent[2 * a] < whole[2 * a] || piece_extent[2 * a + 1] > whole[2 * a + 1]) {
            return Err(bad(format!("Piece {p} Extent {piece_extent:?} lies outside WholeExtent {whole:?}")));
        }
        let point_data = piece.children().find(|n| n.has_tag_name("PointData"));
        let arrays: Vec<roxmltree::Node> = point_data.iter().flat_map(|d| d.children().filter(|n| n.has_tag_name("DataArray"))).collect();
        let names: Vec<&str> = arrays.iter().map(|a| a.attribute("Name").unwrap_or("")).collect();
        let wanted = options.array.as_deref().or_else(|| point_data.and_then(|d| d.attribute("Scalars")));
        let array = match wanted {
            Some(w) => arrays.iter().find(|a| a.attribute("Name") == Some(w)).ok_or_else(|| bad(format!("Piece {p} has no point-data array '{w}' (it has {names:?}; choose one with --array NAME)")))?,
            None => arrays
                .iter()
                .find(|a| a.attribute("NumberOfComponents").unwrap_or("1") == "1")
                .ok_or_else(|| bad(format!("Piece {p} has no scalar point-data array (it has {names:?})")))?,
        };
        let array_name = array.attribute("Name").unwrap_or("").to_string();
        let what = format!("DataArray '{array_name}'");
        let components = array.attribute("NumberOfComponents").unwrap_or("1");
        if components != "1" {
            return Err(bad(format!("{what} has {components} components: only scalar arrays are volumes (choose another with --array NAME)")));
        }
        let type_text = array.attribute("type").unwrap_or("");
        let t = array_type(type_text).ok_or_else(|| bad(format!("{what} type '{type_text}': one of UInt8, Int8, UInt16, Int16, UInt32, Int32, Float32, Float64")))?;
        if dtype.is_some_and(|d| d != t) {
            return Err(bad(format!("{what} is {type_text} in Piece {p} but another type in an earlier piece")));
        }
        dtype = Some(t);
        chosen = array_name;
        let piece_dims = [0, 1, 2].map(|a| (piece_extent[2 * a + 1] - piece_extent[2 * a] + 1) as usize);
        let points = piece_dims.iter().product::<usize>();
        let needed = points * t.bytes();
        // One piece of the whole extent in raw appended data, 8-bit or little-endian 16-bit:
        // mapped where it lies (streamable), not copied.
        if pieces.len() == 1 && piece_extent == whole {
            if let Some(decoded) = mapped_array(path, bytes, *array, &layout, dims, t, needed, options)? {
                let mut volume = decoded.into_volume(&name, dims, spacing)?;
                volume.warnings.extend(warnings);
                volume.warnings.push(format!("{}: point-data array '{chosen}'", path.display()));
                return Ok(volume);
            }
        }
        let values = array_values(path, *array, &layout, t, &what, needed, options)?;
        if whole_bytes.is_empty() {
            let (count, size) = super::raw::data_size(&name, dims, t)?;
            whole_bytes = vec![0u8; size];
            covered = vec![false; count];
        }
        // Rows of x into the whole grid.
        let row = piece_dims[0] * t.bytes();
        for z in 0..piece_dims[2] {
            for y in 0..piece_dims[1] {
                let (gx, gy, gz) = ((piece_extent[0] - whole[0]) as usize, (piece_extent[2] - whole[2]) as usize + y, (piece_extent[4] - whole[4]) as usize + z);
                let at = (gz * dims[1] as usize + gy) * dims[0] as usize + gx;
                let from = (z * piece_dims[1] + y) * row;
                whole_bytes[at * t.bytes()..at * t.bytes() + row].copy_from_slice(&values[from..from + row]);
                covered[at..at + piece_dims[0]].iter_mut().for_each(|c| *c = true);
            }
        }
    }
    if let Some(missing) = covered.iter().position(|c| !c) {
        return Err(bad(format!("the pieces do not cover WholeExtent {whole:?}: point {missing} (x fastest) is in none")));
    }
    let dtype = dtype.unwrap_or(DataType::U8);
    let mut decoded = decode(&name, &whole_bytes, dims, dtype, Endian::Little, 1.0, 0.0).map_err(|e| VolumeError::format(path, e.to_string()))?;
    decoded.warnings.extend(warnings);
    let mut volume = decoded.into_volume(&name, dims, spacing)?;
    volume.warnings.push(format!("{}: point-data array '{chosen}'", path.display()));
    Ok(volume)
}

/// A raw appended array (uncompressed, little-endian, 8- or 16-bit) mapped where it lies in
/// the file (`bytes`, the file's map): none where it is of another kind or its byte count is
/// not `needed` (`array_values` then reads it, or names what is wrong).
#[allow(clippy::too_many_arguments)]
fn mapped_array(path: &Path, bytes: &[u8], array: roxmltree::Node, layout: &Layout, dims: [u32; 3], dtype: DataType, needed: usize, options: &ReadOptions) -> Result<Option<super::raw::Decoded>, VolumeError> {
    let Appended::Raw(data) = layout.appended else { return Ok(None) };
    if layout.compressed || layout.endian != Endian::Little || !matches!(dtype, DataType::U8 | DataType::U16) || array.attribute("format") != Some("appended") {
        return Ok(None);
    }
    let Some(offset) = array.attribute("offset").and_then(|o| o.trim().parse::<usize>().ok()) else { return Ok(None) };
    let Some(count) = data.get(offset..).and_then(|d| header_value(layout, d, 0)) else { return Ok(None) };
    if !(count == needed || (options.allow_trailing && count > needed)) {
        return Ok(None);
    }
    // Where the array's values begin in the file: after the appended data's underscore, the
    // array's offset and its byte count.
    let start = (data.as_ptr() as usize - bytes.as_ptr() as usize) + offset + layout.header_bytes;
    if start + needed > bytes.len() {
        return Ok(None);
    }
    super::raw::mapped(path, start as u64, dims, dtype, Endian::Little, &ReadOptions { allow_trailing: true, ..ReadOptions::default() })
}

/// The `needed` bytes of one data array, little-endian.
fn array_values(path: &Path, array: roxmltree::Node, layout: &Layout, dtype: DataType, what: &str, needed: usize, options: &ReadOptions) -> Result<Vec<u8>, VolumeError> {
    let bad = |problem: String| VolumeError::format(path, format!("VTK image data: {what}: {problem}"));
    let format = array.attribute("format").unwrap_or("ascii");
    if layout.compressed && format != "ascii" {
        super::check_inflated_fits(path, needed as u64)?;
    }
    let mut bytes = match format {
        "ascii" => return ascii_values(array.text().unwrap_or(""), dtype, needed / dtype.bytes(), options).map_err(bad),
        "binary" => base64_array(array.text().unwrap_or("").as_bytes(), layout).map_err(bad)?,
        "appended" => {
            let offset: usize = array.attribute("offset").and_then(|o| o.trim().parse().ok()).ok_or_else(|| bad("an appended array needs an offset".into()))?;
            match layout.appended {
                Appended::None => return Err(bad("format appended, but the file has no AppendedData".into())),
                Appended::Raw(data) => {
                    let data = data.get(offset..).ok_or_else(|| bad(format!("offset {offset} is past the appended data ({} bytes)", data.len())))?;
                    binary_array(data, layout).map_err(bad)?
                }
                Appended::Base64(text) => {
                    let text = text.get(offset..).ok_or_else(|| bad(format!("offset {offset} is past the appended data ({} characters)", text.len())))?;
                    // This array's characters end where the next array's begin.
                    let next = array
                        .document()
                        .descendants()
                        .filter(|n| n.has_tag_name("DataArray") && n.attribute("format") == Some("appended"))
                        .filter_map(|n| n.attribute("offset")?.trim().parse::<usize>().ok())
                        .filter(|&o| o > offset)
                        .min();
                    let text = next.map_or(text, |n| &text[..(n - offset).min(text.len())]);
                    base64_array(text, layout).map_err(bad)?
                }
            }
        }
        other => return Err(bad(format!("format '{other}': ascii, binary or appended"))),
    };
    if bytes.len() < needed {
        return Err(bad(format!("holds {} bytes, its piece's Extent of {dtype:?} needs {needed}", bytes.len())));
    }
    if bytes.len() > needed && !options.allow_trailing {
        return Err(bad(format!("holds {} bytes, its piece's Extent of {dtype:?} needs {needed} (to read its first {needed} bytes anyway: --allow-trailing)", bytes.len())));
    }
    bytes.truncate(needed);
    if layout.endian == Endian::Big {
        bytes.chunks_exact_mut(dtype.bytes()).for_each(|c| c.reverse());
    }
    Ok(bytes)
}

/// An array's header integer at `index` (UInt32 or UInt64, in the file's byte order).
fn header_value(layout: &Layout, bytes: &[u8], index: usize) -> Option<usize> {
    let w = layout.header_bytes;
    let chunk = bytes.get(index * w..(index + 1) * w)?;
    let mut word = [0u8; 8];
    match layout.endian {
        Endian::Little => word[..w].copy_from_slice(chunk),
        Endian::Big => chunk.iter().rev().enumerate().for_each(|(i, b)| word[i] = *b),
    }
    usize::try_from(u64::from_le_bytes(word)).ok()
}

/// Raw binary: a header (the byte count, or the block table when compressed), then the data.
fn binary_array(data: &[u8], layout: &Layout) -> Result<Vec<u8>, String> {
    let h = layout.header_bytes;
    if !layout.compressed {
        let n = header_value(layout, data, 0).ok_or("the data ends inside its header")?;
        return data.get(h..h + n).map(<[u8]>::to_vec).ok_or_else(|| format!("its header gives {n} bytes, the data holds {}", data.len().saturating_sub(h)));
    }
    let blocks = header_value(layout, data, 0).ok_or("the data ends inside its header")?;
    let table = (3 + blocks).checked_mul(h).filter(|&t| t <= data.len()).ok_or_else(|| format!("a header of {blocks} blocks is longer than the data"))?;
    inflate_blocks(&data[..table], &data[table..], layout)
}

/// Base64 text (whitespace allowed): uncompressed, the header and data in one stream (or
/// two, as some writers make it); compressed, the block table encoded apart from the blocks.
fn base64_array(text: &[u8], layout: &Layout) -> Result<Vec<u8>, String> {
    let text: Vec<u8> = text.iter().copied().filter(|b| !b.is_ascii_whitespace()).collect();
    let engine = base64::engine::general_purpose::STANDARD;
    let h = layout.header_bytes;
    let chars = |bytes: usize| bytes.div_ceil(3) * 4;
    if !layout.compressed {
        let decoded = match engine.decode(&text) {
            Ok(d) => d,
            Err(_) if text.len() > chars(h) => {
                let mut header = engine.decode(&text[..chars(h)]).map_err(|e| format!("base64: {e}"))?;
                header.truncate(h);
                header.extend(engine.decode(&text[chars(h)..]).map_err(|e| format!("base64: {e}"))?);
                header
            }
            Err(e) => return Err(format!("base64: {e}")),
        };
        return binary_array(&decoded, layout);
    }
    let first = engine.decode(text.get(..chars(h)).ok_or("the data ends inside its header")?).map_err(|e| format!("base64: {e}"))?;
    let blocks = header_value(layout, &first, 0).ok_or("the data ends inside its header")?;
    let table_chars = (3 + blocks).checked_mul(h).map(chars).filter(|&c| c <= text.len()).ok_or_else(|| format!("a header of {blocks} blocks is longer than the data"))?;
    let table = engine.decode(&text[..table_chars]).map_err(|e| format!("base64: {e}"))?;
    let data = engine.decode(&text[table_chars..]).map_err(|e| format!("base64: {e}"))?;
    inflate_blocks(&table, &data, layout)
}

/// zlib blocks after their table: block count, block size, last block's size (0: full), sizes.
fn inflate_blocks(table: &[u8], data: &[u8], layout: &Layout) -> Result<Vec<u8>, String> {
    let value = |i| header_value(layout, table, i).ok_or_else(|| "the data ends inside its header".to_string());
    let (blocks, block, last) = (value(0)?, value(1)?, value(2)?);
    let mut out = Vec::new();
    let mut at = 0usize;
    for b in 0..blocks {
        let size = value(3 + b)?;
        let stream = data.get(at..at + size).ok_or_else(|| format!("block {b} of {size} bytes runs past the data ({} bytes)", data.len()))?;
        at += size;
        let expected = if b + 1 == blocks && last != 0 { last } else { block };
        let mut inflated = Vec::with_capacity(expected);
        flate2::read::ZlibDecoder::new(stream).read_to_end(&mut inflated).map_err(|e| format!("block {b}: the zlib data is corrupt: {e}"))?;
        if inflated.len() != expected {
            return Err(format!("block {b} inflates to {} bytes, its header says {expected}", inflated.len()));
        }
        out.extend(inflated);
    }
    Ok(out)
}

/// ASCII values as little-endian bytes of `dtype`, each checked against its range.
fn ascii_values(text: &str, dtype: DataType, count: usize, options: &ReadOptions) -> Result<Vec<u8>, String> {
    let words: Vec<&str> = text.split_whitespace().collect();
    if words.len() < count || (words.len() > count && !options.allow_trailing) {
        return Err(format!("holds {} values, its piece's Extent needs {count}", words.len()));
    }
    let mut out = Vec::with_capacity(count * dtype.bytes());
    for word in &words[..count] {
        let wrong = || format!("'{word}' is not a {dtype:?} value");
        let integer = |lo: i64, hi: i64| word.parse::<i64>().ok().filter(|v| (lo..=hi).contains(v)).ok_or_else(wrong);
        match dtype {
            DataType::U8 => out.push(integer(0, 255)? as u8),
            DataType::I8 => out.push(integer(-128, 127)? as i8 as u8),
            DataType::U16 => out.extend((integer(0, 65535)? as u16).to_le_bytes()),
            DataType::I16 => out.extend((integer(-32768, 32767)? as i16).to_le_bytes()),
            DataType::U32 => out.extend((integer(0, u32::MAX as i64)? as u32).to_le_bytes()),
            DataType::I32 => out.extend((integer(i32::MIN as i64, i32::MAX as i64)? as i32).to_le_bytes()),
            DataType::F32 => out.extend(word.parse::<f32>().map_err(|_| wrong())?.to_le_bytes()),
            DataType::F64 => out.extend(word.parse::<f64>().map_err(|_| wrong())?.to_le_bytes()),
        }
    }
    Ok(out)
}

/// `x0 x1 y0 y1 z0 z1`, each range non-empty.
fn extent(text: Option<&str>) -> Result<[i64; 6], String> {
    let text = text.ok_or("missing")?;
    let e: Vec<i64> = text.split_whitespace().map(|w| w.parse::<i64>().ok()).collect::<Option<_>>().ok_or_else(|| format!("'{text}' is not six integers"))?;
    let e: [i64; 6] = e.try_into().map_err(|_| format!("'{text}' is not six integers"))?;
    if (0..3).any(|a| e[2 * a + 1] < e[2 * a] || e[2 * a + 1] - e[2 * a] >= u32::MAX as i64) {
        return Err(format!("'{text}': each axis runs from a first to a last point, last >= first"));
    }
    Ok(e)
}

fn floats(text: &str) -> Option<Vec<f64>> {
    text.split_whitespace().map(|w| w.parse::<f64>().ok().filter(|v| v.is_finite())).collect()
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

/// An attribute of one start tag's text (`<AppendedData encoding="raw"`).
fn attribute_of_tag(tag: &str, name: &str) -> Option<String> {
    let closed = format!("{}/>", tag.trim_end_matches('/'));
    let document = roxmltree::Document::parse(&closed).ok()?;
    document.root_element().attribute(name).map(str::to_string)
}
