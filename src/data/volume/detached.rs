//! What NRRD and MetaImage headers share about where their voxels lie: data files named one
//! by one, in a list or by a numbered pattern (`slice%03d.raw 1 40 1`), and the bytes or
//! lines before the voxels in each (NRRD `line skip` and `byte skip`, MetaImage
//! `HeaderSize`), where -1 means "the voxels are the file's last bytes".

use std::path::{Path, PathBuf};

use super::raw::{DataType, Decoded, Endian};
use super::{ReadOptions, VolumeError};

/// The most files a numbered pattern may name (a slip in min, max or step, not a volume).
const MAX_FILES: i64 = 1 << 16;

/// The file names of a printf-style pattern with one integer conversion (`%d`, `%03d`,
/// `%5i`; `%%` is a percent sign) for the numbers from `min` to `max` (both included) by
/// `step`, which may count down.
pub(crate) fn numbered(pattern: &str, min: i64, max: i64, step: i64) -> Result<Vec<String>, String> {
    let (before, width, zero, after) = conversion(pattern)?;
    if step == 0 || (max - min).signum() * step.signum() < 0 {
        return Err(format!("step {step} does not lead from {min} to {max}"));
    }
    let count = (max - min) / step + 1;
    if count > MAX_FILES {
        return Err(format!("{min} to {max} by {step} names {count} files, more than {MAX_FILES}"));
    }
    Ok((0..count)
        .map(|i| {
            let n = min + i * step;
            let digits = if zero { format!("{n:0width$}") } else { format!("{n:width$}") };
            format!("{before}{digits}{after}")
        })
        .collect())
}

/// A pattern cut at its one integer conversion: the text before it, its width, whether it
/// pads with zeros, and the text after it.
fn conversion(pattern: &str) -> Result<(String, usize, bool, String), String> {
    let mut before = String::new();
    let mut chars = pattern.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '%' {
            before.push(c);
            continue;
        }
        if chars.peek() == Some(&'%') {
            chars.next();
            before.push('%');
            continue;
        }
        let zero = chars.peek() == Some(&'0');
        let mut width = String::new();
        while let Some(d) = chars.peek().filter(|d| d.is_ascii_digit()) {
            width.push(*d);
            chars.next();
        }
        match chars.next() {
            Some('d' | 'i' | 'u') => {}
            other => return Err(format!("'{pattern}': only an integer conversion (%d, %03d) is understood, not %{width}{}", other.map(String::from).unwrap_or_default())),
        }
        let after: String = chars.collect();
        if after.contains('%') && after.replace("%%", "").contains('%') {
            return Err(format!("'{pattern}' has more than one conversion"));
        }
        let width = width.parse::<usize>().unwrap_or(0);
        return Ok((before, width, zero, after.replace("%%", "%")));
    }
    Err(format!("'{pattern}' has no integer conversion (%d)"))
}

/// Where a data file's voxels begin after its skipped lines.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Skip {
    /// This many bytes first.
    Bytes(usize),
    /// The voxels are the last bytes of the file (-1).
    Last,
}

impl Skip {
    /// `-1` or a count of bytes; `field` names the header field in the error.
    pub(crate) fn parse(text: &str, field: &str) -> Result<Skip, String> {
        match text.trim().parse::<i64>() {
            Ok(-1) => Ok(Skip::Last),
            Ok(n) if n >= 0 => Ok(Skip::Bytes(n as usize)),
            _ => Err(format!("{field} '{text}': a count of bytes, or -1 (the data is the file's last bytes)")),
        }
    }

    /// Where in `file` its `needed` voxel bytes begin (None: the file is shorter, which reading
    /// it reports).
    pub(crate) fn offset(self, file: &Path, needed: usize) -> Result<Option<u64>, VolumeError> {
        let size = std::fs::metadata(file).map_err(|e| VolumeError::io(file, e))?.len();
        Ok(match self {
            Skip::Bytes(n) => Some(n as u64),
            Skip::Last => size.checked_sub(needed as u64),
        })
    }

    /// `data` from where its voxels begin: after `self`'s bytes, or its last `share` bytes.
    pub(crate) fn apply<'a>(self, path: &Path, field: &str, data: &'a [u8], share: usize) -> Result<&'a [u8], VolumeError> {
        match self {
            Skip::Bytes(n) if n <= data.len() => Ok(&data[n..]),
            Skip::Bytes(n) => Err(VolumeError::format(path, format!("{field} {n} is past the end of the data ({} bytes)", data.len()))),
            Skip::Last if share <= data.len() => Ok(&data[data.len() - share..]),
            Skip::Last => Err(VolumeError::format(path, format!("{field} -1: the voxels need {share} bytes, the data has {}", data.len()))),
        }
    }
}

/// `data` after its first `lines` lines (each ended by a newline).
pub(crate) fn skip_lines<'a>(path: &Path, field: &str, data: &'a [u8], lines: usize) -> Result<&'a [u8], VolumeError> {
    let mut rest = data;
    for skipped in 0..lines {
        let Some(end) = rest.iter().position(|&b| b == b'\n') else {
            return Err(VolumeError::format(path, format!("{field} {lines}: the data has only {skipped} newline(s)")));
        };
        rest = &rest[end + 1..];
    }
    Ok(rest)
}

/// A data file a header names, relative to the header's folder unless absolute.
pub(crate) fn beside(header: &Path, name: &str) -> PathBuf {
    let name = Path::new(name);
    if name.is_absolute() {
        name.to_path_buf()
    } else {
        header.parent().unwrap_or(Path::new(".")).join(name)
    }
}

/// Where a header's voxels lie: after it in its own file, or in data files (in order).
pub(crate) enum Source<'a> {
    /// The bytes after the header.
    Attached(&'a [u8]),
    /// Data files, each holding an equal share of the voxels.
    Files(Vec<PathBuf>),
}

impl Source<'_> {
    /// Calls `part` with each part's file and bytes in order, and the share of `needed` bytes
    /// (the header's grid) each part holds; the files are read one at a time.
    pub(crate) fn each(&self, header: &Path, field: &str, needed: usize, mut part: impl FnMut(&Path, &[u8], usize) -> Result<(), VolumeError>) -> Result<(), VolumeError> {
        match self {
            Source::Attached(bytes) => part(header, bytes, needed),
            Source::Files(files) => {
                let share = share(header, field, needed, files.len())?;
                for file in files {
                    let bytes = std::fs::read(file).map_err(|e| VolumeError::io(file, e))?;
                    part(file, &bytes, share)?;
                }
                Ok(())
            }
        }
    }

    /// The voxels of the one data file after `skip`, mapped as a raw file's are where
    /// `raw::mapped` can (None: there are several files, the data is attached, or the voxels
    /// are not stored as the GPU takes them; read them). Uncompressed data only.
    pub(crate) fn mapped(&self, skip: Skip, dims: [u32; 3], dtype: DataType, endian: Endian, options: &ReadOptions) -> Result<Option<Decoded>, VolumeError> {
        let Source::Files(files) = self else { return Ok(None) };
        let [file] = files.as_slice() else { return Ok(None) };
        let (_, needed) = super::raw::data_size(&file.display().to_string(), dims, dtype)?;
        match skip.offset(file, needed)? {
            Some(offset) => super::raw::mapped(file, offset, dims, dtype, endian, options),
            None => Ok(None),
        }
    }

    /// How many parts.
    pub(crate) fn len(&self) -> usize {
        match self {
            Source::Attached(_) => 1,
            Source::Files(files) => files.len(),
        }
    }
}

/// How many voxel bytes each of `files` holds: an equal share of `needed` (the header's grid).
fn share(path: &Path, field: &str, needed: usize, files: usize) -> Result<usize, VolumeError> {
    if files == 0 || needed % files != 0 {
        return Err(VolumeError::format(path, format!("{field}: {files} data files cannot share the grid's {needed} bytes equally")));
    }
    Ok(needed / files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbered_patterns_count_up_and_down_with_padding() {
        assert_eq!(numbered("s%03d.raw", 1, 3, 1).unwrap(), ["s001.raw", "s002.raw", "s003.raw"]);
        assert_eq!(numbered("%d_%%.raw", 10, 6, -2).unwrap(), ["10_%.raw", "8_%.raw", "6_%.raw"]);
        assert_eq!(numbered("a%4i", 7, 7, 1).unwrap(), ["a   7"]);
        assert!(numbered("s%03d.raw", 1, 3, 0).unwrap_err().contains("step"));
        assert!(numbered("s%03d.raw", 3, 1, 1).unwrap_err().contains("step"));
        assert!(numbered("s%s.raw", 1, 3, 1).unwrap_err().contains("integer"));
        assert!(numbered("plain.raw", 1, 3, 1).unwrap_err().contains("no integer"));
        assert!(numbered("%d%d", 1, 3, 1).unwrap_err().contains("more than one"));
        assert!(numbered("%d", 0, 1 << 20, 1).unwrap_err().contains("more than"));
    }

    #[test]
    fn skips_of_bytes_lines_and_the_last_bytes() {
        let path = Path::new("x");
        let data = b"one\ntwo\nVOXELS";
        let rest = skip_lines(path, "line skip", data, 2).unwrap();
        assert_eq!(rest, b"VOXELS");
        assert!(skip_lines(path, "line skip", data, 3).unwrap_err().to_string().contains("only 2 newline"));
        assert_eq!(Skip::parse("2", "byte skip").unwrap().apply(path, "byte skip", rest, 4).unwrap(), b"XELS");
        assert_eq!(Skip::parse("-1", "byte skip").unwrap().apply(path, "byte skip", data, 3).unwrap(), b"ELS");
        assert!(Skip::parse("-2", "byte skip").is_err());
        assert!(Skip::Bytes(99).apply(path, "byte skip", data, 3).unwrap_err().to_string().contains("past the end"));
        assert!(Skip::Last.apply(path, "HeaderSize", data, 99).unwrap_err().to_string().contains("HeaderSize -1"));
        assert_eq!(share(path, "data file", 24, 3).unwrap(), 8);
        assert!(share(path, "data file", 24, 5).is_err());
    }
}
