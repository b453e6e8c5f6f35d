//! Loaders against the real NIfTI volumes and against files written here: raw, Open
//! SciVis names, NRRD raw/gzip/detached (one file, LIST, numbered) with line and byte skips,
//! MetaImage (.mha, .mhd, zlib, HeaderSize), NaN handling, scaling, 4-D files, trailing
//! bytes and bad input.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};

use frameless::data::volume::{load_file, load_file_with, DataType, Endian, RawLayout, ReadOptions, VolumeError, VolumeSpec, VoxelData};

struct TempDir(PathBuf);

impl TempDir {
    fn new(label: &str) -> TempDir {
        let dir = std::env::temp_dir().join(format!("frameless-{label}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let path = self.0.join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.0).ok();
    }
}

fn zlib(bytes: &[u8]) -> Vec<u8> {
    let mut encoder = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    encoder.write_all(bytes).unwrap();
    encoder.finish().unwrap()
}

const TRAILING: ReadOptions = ReadOptions { allow_trailing: true, array: None, series: None };

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    encoder.write_all(bytes).unwrap();
    encoder.finish().unwrap()
}

fn load(path: &Path) -> frameless::data::volume::Volume {
    load_file(path, None).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn real_nifti_volumes_load_with_their_grids_ranges_and_spacing() {
    let ch2 = load(&common::data_file("ch2.nii.gz"));
    assert_eq!(ch2.dims, [181, 217, 181]);
    assert_eq!(ch2.spacing, [1.0; 3]);
    assert!(matches!(ch2.data, VoxelData::U8(_)));
    assert_eq!(ch2.source_range, (0.0, 254.0));

    let kmeans = load(&common::data_file("KmeansTest_T1UCharRaw.nii.gz"));
    assert_eq!(kmeans.dims, [128, 128, 62]);
    assert_eq!(kmeans.spacing, [2.0, 2.0, 3.0]);
    let (lo, hi) = kmeans.source_range;
    assert!((lo - 0.0).abs() < 1e-9 && (hi - 255.0).abs() < 1e-9, "{lo} {hi}");
    // Anisotropic voxels give the right proportions: 256 x 256 x 186 mm.
    let size = kmeans.world_size();
    assert!((size[2] - 186.0 / 256.0).abs() < 1e-12, "{size:?}");

    let anatomical = load(&common::data_file("anatomical.nii"));
    assert_eq!(anatomical.dims, [33, 41, 25]);
    assert_eq!(anatomical.spacing, [2.0; 3]);
    let (lo, hi) = anatomical.source_range;
    assert!((lo + 610.0).abs() < 1e-9 && (hi - 30393.0).abs() < 1e-9, "big-endian int16 range {lo} {hi}");
}

/// An uncompressed NIfTI of 8-bit voxels is mapped where its voxels lie, not read: the same
/// values, range and scaling as the gzip file it came from, a 4-D file's first volume too.
#[test]
fn uncompressed_nifti_voxels_are_mapped() {
    let dir = TempDir::new("nifti-mapped");
    let gz = std::fs::read(common::data_file("ch2.nii.gz")).unwrap();
    let mut plain = Vec::new();
    std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(gz.as_slice()), &mut plain).unwrap();
    let read = load(&common::data_file("ch2.nii.gz"));
    assert!(!read.data.is_mapped(), "a gzip file is decompressed");
    let mapped = load(&dir.write("ch2.nii", &plain));
    assert!(mapped.data.is_mapped());
    assert_eq!((mapped.dims, &mapped.data, mapped.source_range, mapped.spacing), (read.dims, &read.data, read.source_range, read.spacing));
    // The header's byte order (little) and scaling apply to the map as to a read file.
    let mut scaled = plain.clone();
    scaled[112..116].copy_from_slice(&2.0f32.to_le_bytes()); // scl_slope
    scaled[116..120].copy_from_slice(&10.0f32.to_le_bytes()); // scl_inter
    let scaled_map = load(&dir.write("scaled.nii", &scaled));
    let scaled_read = load(&dir.write("scaled.nii.gz", &gzip(&scaled)));
    assert!(scaled_map.data.is_mapped() && !scaled_read.data.is_mapped());
    assert_eq!(scaled_map.source_range, scaled_read.source_range);
    assert_eq!(scaled_map.source_range, (10.0, 518.0));
    // A 4-D file: its first volume mapped, the rest ignored (with the warning).
    let mut four_d = plain.clone();
    four_d[40..42].copy_from_slice(&4i16.to_le_bytes()); // dim[0]
    four_d[48..50].copy_from_slice(&2i16.to_le_bytes()); // dim[4]
    let voxels = four_d[352..].to_vec();
    four_d.extend(voxels.iter().map(|v| v.wrapping_add(1)));
    let first = load(&dir.write("four_d.nii", &four_d));
    assert!(first.data.is_mapped() && first.data == read.data && first.warnings.iter().any(|w| w.contains("first")));
    // Short of its voxels: refused as truncated, not mapped past the end.
    let error = load_file(&dir.write("short.nii", &plain[..plain.len() - 10]), None).unwrap_err().to_string();
    assert!(error.contains("truncated"), "{error}");
}

/// A copy of anatomical.nii with its header changed by `edit` (offsets of NIfTI-1, big-endian).
fn edited_anatomical(dir: &TempDir, name: &str, edit: impl Fn(&mut Vec<u8>)) -> PathBuf {
    let mut bytes = std::fs::read(common::data_file("anatomical.nii")).unwrap();
    edit(&mut bytes);
    dir.write(name, &bytes)
}

#[test]
fn nifti_scaling_four_dimensional_and_truncated_files() {
    let dir = TempDir::new("nifti");
    let scaled = edited_anatomical(&dir, "scaled.nii", |b| {
        b[112..116].copy_from_slice(&2.0f32.to_be_bytes()); // scl_slope
        b[116..120].copy_from_slice(&10.0f32.to_be_bytes()); // scl_inter
    });
    let volume = load(&scaled);
    let (lo, hi) = volume.source_range;
    assert!((lo - (-1210.0)).abs() < 1e-6 && (hi - 60796.0).abs() < 1e-6, "scaled range {lo} {hi}");

    let four_d = edited_anatomical(&dir, "four_d.nii", |b| {
        b[40..42].copy_from_slice(&4i16.to_be_bytes()); // dim[0]
        b[48..50].copy_from_slice(&2i16.to_be_bytes()); // dim[4]
        let voxels = b[352..].to_vec();
        b.extend(voxels.iter().map(|v| v.wrapping_add(1)));
    });
    let volume = load(&four_d);
    assert_eq!(volume.dims, [33, 41, 25]);
    assert_eq!(volume.data, load(&common::data_file("anatomical.nii")).data, "first volume of the 4-D file");
    assert!(volume.warnings.iter().any(|w| w.contains("first")), "{:?}", volume.warnings);

    let truncated = edited_anatomical(&dir, "truncated.nii", |b| b.truncate(b.len() - 100));
    let error = load_file(&truncated, None).unwrap_err().to_string();
    assert!(error.contains("truncated"), "{error}");

    // A negative size is refused by name, not read as 4 billion voxels.
    let negative = edited_anatomical(&dir, "negative.nii", |b| b[42..44].copy_from_slice(&(-41i16).to_be_bytes())); // dim[1]
    let error = load_file(&negative, None).unwrap_err().to_string();
    assert!(error.contains("dim[1]") && error.contains("-41 is negative"), "{error}");
    // Every field the standard constrains is checked and named, not read as something else.
    for (name, edit, field) in [
        ("sizeof_hdr.nii", (0usize, 350i32.to_be_bytes().to_vec()), "sizeof_hdr"),
        ("pair.nii", (344, b"ni1\0".to_vec()), "magic"),
        ("magic.nii", (344, b"abc\0".to_vec()), "magic"),
        ("zero_dim.nii", (44, 0i16.to_be_bytes().to_vec()), "dim[2]"),
        ("bitpix.nii", (72, 8i16.to_be_bytes().to_vec()), "bitpix"),
        ("pixdim.nii", (80, (-2.0f32).to_be_bytes().to_vec()), "pixdim[1]"),
        ("nan_pixdim.nii", (84, f32::NAN.to_be_bytes().to_vec()), "pixdim[2]"),
        ("offset.nii", (108, 100.0f32.to_be_bytes().to_vec()), "vox_offset"),
        ("qform.nii", (252, 9i16.to_be_bytes().to_vec()), "qform_code"),
        ("sform.nii", (254, (-1i16).to_be_bytes().to_vec()), "sform_code"),
    ] {
        let file = edited_anatomical(&dir, name, |b| b[edit.0..edit.0 + edit.1.len()].copy_from_slice(&edit.1));
        let error = load_file(&file, None).unwrap_err().to_string();
        assert!(error.contains(&format!("field {field}")), "{name}: '{error}' does not name {field}");
    }

    let garbage = dir.write("garbage.nii", &[7u8; 400]);
    assert!(load_file(&garbage, None).is_err());
    let short = dir.write("short.nii", &[0u8; 20]);
    assert!(load_file(&short, None).unwrap_err().to_string().contains("too short"));
}

#[test]
fn raw_files_with_layouts_and_scivis_names() {
    let dir = TempDir::new("raw");
    let values: Vec<u16> = (0..4 * 3 * 2).map(|i| 1000 + i as u16 * 7).collect();
    let big: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
    let path = dir.write("data.bin", &big);
    let layout = RawLayout { dims: [4, 3, 2], dtype: DataType::U16, endian: Endian::Big, spacing: [1.0, 1.0, 2.5] };
    let volume = load_file(&path, Some(&layout)).unwrap();
    assert_eq!(volume.data, VoxelData::U16(values.clone().into()));
    assert_eq!(volume.spacing, [1.0, 1.0, 2.5]);
    assert!(!volume.data.is_mapped(), "big-endian voxels are converted, not mapped");

    // Little-endian 16-bit and 8-bit voxels are mapped, not read: the same values and range.
    let little: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    let named = dir.write("tooth_4x3x2_uint16.raw", &little);
    let mapped = load(&named);
    assert!(mapped.data.is_mapped());
    assert_eq!(mapped.data, VoxelData::U16(values.clone().into()));
    assert_eq!(mapped.value_range, volume.value_range);
    let bytes: Vec<u8> = (0..24).map(|i| (i * 11) as u8).collect();
    let named = dir.write("b_4x3x2_uint8.raw", &bytes);
    let mapped = load(&named);
    assert!(mapped.data.is_mapped());
    assert_eq!(mapped.data, VoxelData::U8(bytes.into()));

    let signed: Vec<u8> = [-32768i16, -1, 0, 32767].iter().flat_map(|v| v.to_le_bytes()).collect();
    let named = dir.write("s_2x2x1_int16.raw", &signed);
    let volume = load(&named);
    assert_eq!(volume.data, VoxelData::U16(vec![0, 32767, 32768, 65535].into()));
    assert_eq!(volume.source_range, (-32768.0, 32767.0));

    // Trailing bytes: refused with both sizes, read from the start where allowed (mapped or not).
    let mut longer = little.clone();
    longer.extend_from_slice(&[9, 9, 9]);
    let named = dir.write("long_4x3x2_uint16.raw", &longer);
    let error = load_file(&named, None).unwrap_err().to_string();
    assert!(error.contains("48 bytes") && error.contains("51") && error.contains("--allow-trailing"), "{error}");
    let allowed = load_file_with(&named, None, &TRAILING).unwrap();
    assert!(allowed.data.is_mapped());
    assert_eq!(allowed.data, VoxelData::U16(values.clone().into()));
    let mut longer = big.clone();
    longer.push(1);
    let path = dir.write("long.bin", &longer);
    assert!(load_file(&path, Some(&layout)).unwrap_err().to_string().contains("49"));
    assert_eq!(load_file_with(&path, Some(&layout), &TRAILING).unwrap().data, VoxelData::U16(values.clone().into()));
    let path = dir.write("data.bin", &big);

    let wrong = dir.write("wrong_4x4x4_uint8.raw", &[0u8; 63]);
    let error = load_file(&wrong, None).unwrap_err().to_string();
    assert!(error.contains("64 bytes") && error.contains("63"), "{error}");
    let unnamed = dir.write("plain.raw", &[0u8; 8]);
    assert!(load_file(&unnamed, None).unwrap_err().to_string().contains("--dims"));
    assert!(matches!(DataType::parse("u12"), Err(VolumeError::DataType(_))));
    assert!(matches!(RawLayout::parse_dims("4x0x2"), Err(VolumeError::Dims(_))));
    let huge = RawLayout { dims: [u32::MAX; 3], dtype: DataType::F32, endian: Endian::Little, spacing: [1.0; 3] };
    let error = load_file(&path, Some(&huge)).unwrap_err().to_string();
    assert!(error.contains("address"), "{error}");
}

#[test]
fn floats_with_nan_and_inf_load_with_a_counted_warning() {
    let dir = TempDir::new("nan");
    let values = [1.0f32, f32::NAN, 3.0, f32::INFINITY, -1.0, 2.0, f32::NEG_INFINITY, 0.5];
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    let volume = load(&dir.write("n_2x2x2_float32.raw", &bytes));
    assert!(volume.warnings.iter().any(|w| w.contains("3 NaN")), "{:?}", volume.warnings);
    let VoxelData::F32(stored) = &volume.data else { panic!("floats stay floats") };
    assert!(stored.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)), "{stored:?}");
    assert_eq!(volume.source_range, (-1.0, 3.0));
}

fn nrrd(header: &str, payload: &[u8]) -> Vec<u8> {
    let mut bytes = header.as_bytes().to_vec();
    bytes.extend_from_slice(payload);
    bytes
}

#[test]
fn nrrd_raw_gzip_detached_and_malformed() {
    let dir = TempDir::new("nrrd");
    let voxels: Vec<u8> = (0..24).collect();
    let header = "NRRD0004\n# comment\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nspacings: 1 2 3\nencoding: raw\n\n";
    let volume = load(&dir.write("a.nrrd", &nrrd(header, &voxels)));
    assert_eq!((volume.dims, volume.spacing), ([4, 3, 2], [1.0, 2.0, 3.0]));
    assert_eq!(volume.data, VoxelData::U8(voxels.clone().into()));

    let shorts: Vec<u8> = (0..24i16).flat_map(|v| (v - 5).to_be_bytes()).collect();
    let header = "NRRD0005\ntype: short\ndimension: 3\nsizes: 4 3 2\nspace directions: (0.5,0,0) (0,0.5,0) (0,0,2)\nendian: big\nencoding: gzip\n\n";
    let volume = load(&dir.write("b.nrrd", &nrrd(header, &gzip(&shorts))));
    assert_eq!(volume.spacing, [0.5, 0.5, 2.0]);
    assert_eq!(volume.source_range, (-5.0, 18.0));

    dir.write("c.raw", &voxels);
    let header = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 3 2\nencoding: raw\ndata file: c.raw\n";
    assert_eq!(load(&dir.write("c.nhdr", header.as_bytes())).data, VoxelData::U8(voxels.clone().into()));

    for (name, header, problem) in [
        ("bad_magic.nrrd", "NOPE\n\n", "magic"),
        ("bad_type.nrrd", "NRRD0004\ntype: complex\ndimension: 3\nsizes: 1 1 1\n\n", "type"),
        ("bad_sizes.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 x 2\n\n", "sizes"),
        ("bad_line.nrrd", "NRRD0004\nthis line has no colon\n\n", "malformed"),
        ("bad_encoding.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nencoding: bzip2\n\n", "encoding"),
        ("no_dimension.nrrd", "NRRD0004\ntype: uchar\nsizes: 4 3 2\nencoding: raw\n\n", "'dimension'"),
        ("no_sizes.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nencoding: raw\n\n", "'sizes'"),
        ("no_encoding.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 2\n\n", "'encoding'"),
        ("no_endian.nrrd", "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nencoding: raw\n\n", "'endian'"),
        ("twice.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\ndimension: 3\nsizes: 4 3 2\nencoding: raw\n\n", "given twice"),
        ("count.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3\nencoding: raw\n\n", "'sizes'"),
        ("spacings.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nspacings: 1 2\nencoding: raw\n\n", "'spacings'"),
        ("short.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 9\nencoding: raw\n\n", "truncated"),
        // 2^96 voxels: the count overflows 64 bits and is refused, not wrapped.
        ("huge.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4294967295 4294967295 4294967295\nencoding: raw\n\n", "address"),
    ] {
        let error = load_file(&dir.write(name, &nrrd(header, &voxels)), None).unwrap_err().to_string();
        assert!(error.contains(problem), "{name}: {error}");
    }
    let corrupt = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nencoding: gzip\n\n";
    let error = load_file(&dir.write("corrupt.nrrd", &nrrd(corrupt, &[0x1f, 0x8b, 8, 0, 1, 2, 3])), None).unwrap_err().to_string();
    assert!(error.contains("gzip"), "{error}");
}

#[test]
fn nrrd_skips_lists_patterns_and_trailing_bytes() {
    let dir = TempDir::new("nrrd-skip");
    let voxels: Vec<u8> = (0..24).collect();
    let base = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nencoding: raw\n";
    let with = |extra: &str| format!("{base}{extra}\n");
    // byte skip, line skip (before the byte skip) and -1 (the last bytes), attached.
    let mut skipped = vec![7u8; 5];
    skipped.extend_from_slice(&voxels);
    assert_eq!(load(&dir.write("bs.nrrd", &nrrd(&with("byte skip: 5\n"), &skipped))).data, VoxelData::U8(voxels.clone().into()));
    let mut lines = b"a text header\nof two lines\n".to_vec();
    lines.extend_from_slice(&[1, 2]);
    lines.extend_from_slice(&voxels);
    assert_eq!(load(&dir.write("ls.nrrd", &nrrd(&with("line skip: 2\nbyte skip: 2\n"), &lines))).data, VoxelData::U8(voxels.clone().into()));
    assert_eq!(load(&dir.write("last.nrrd", &nrrd(&with("byte skip: -1\n"), &skipped))).data, VoxelData::U8(voxels.clone().into()));
    // Data longer than sizes x type: refused with the fields' sizes, unless allowed.
    let error = load_file(&dir.write("long.nrrd", &nrrd(&with(""), &skipped)), None).unwrap_err().to_string();
    assert!(error.contains("sizes 4 3 2") && error.contains("24 bytes") && error.contains("29"), "{error}");
    let allowed = load_file_with(&dir.write("long.nrrd", &nrrd(&with(""), &skipped)), None, &TRAILING).unwrap();
    assert_eq!(allowed.data, VoxelData::U8(skipped[..24].to_vec().into()));
    // gzip: the byte skip counts decompressed bytes; -1 is for raw data only.
    let gz = format!("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nencoding: gzip\nbyte skip: 5\n\n");
    assert_eq!(load(&dir.write("gz.nrrd", &nrrd(&gz, &gzip(&skipped)))).data, VoxelData::U8(voxels.clone().into()));
    let gz_last = gz.replace("byte skip: 5", "byte skip: -1");
    assert!(load_file(&dir.write("gzl.nrrd", &nrrd(&gz_last, &gzip(&skipped))), None).unwrap_err().to_string().contains("only for raw"));
    // Detached: a LIST of files and a numbered pattern, each holding a slice after its skip.
    for (i, slice) in voxels.chunks(12).enumerate() {
        let mut file = vec![0xAA; 3];
        file.extend_from_slice(slice);
        dir.write(&format!("slice{:02}.raw", i + 1), &file);
    }
    // One detached raw file after a byte skip: mapped, as a raw file is (and -1 alike).
    dir.write("one.raw", &[&[0xAA; 3][..], &voxels].concat());
    for skip in ["3", "-1"] {
        let one = load(&dir.write("one.nhdr", format!("{base}byte skip: {skip}\ndata file: one.raw\n").as_bytes()));
        assert!(one.data.is_mapped(), "byte skip {skip}");
        assert_eq!(one.data, VoxelData::U8(voxels.clone().into()));
    }
    let list = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nencoding: raw\nbyte skip: 3\ndata file: LIST\nslice01.raw\nslice02.raw\n";
    assert_eq!(load(&dir.write("list.nhdr", list.as_bytes())).data, VoxelData::U8(voxels.clone().into()));
    let numbered = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nencoding: raw\nbyte skip: -1\ndata file: slice%02d.raw 1 2 1 2\n";
    assert_eq!(load(&dir.write("numbered.nhdr", numbered.as_bytes())).data, VoxelData::U8(voxels.clone().into()));
    let backwards = numbered.replace("1 2 1 2", "2 1 -1 2");
    let mut swapped = voxels[12..].to_vec();
    swapped.extend_from_slice(&voxels[..12]);
    assert_eq!(load(&dir.write("backwards.nhdr", backwards.as_bytes())).data, VoxelData::U8(swapped.into()));
    for (name, header, problem) in [
        ("skip_past.nrrd", with("byte skip: 99\n"), "past the end"),
        ("skip_bad.nrrd", with("byte skip: -3\n"), "'byte skip'"),
        ("lines.nrrd", with("line skip: 5\n"), "line skip 5: the data has only 1 newline"),
        ("empty_list.nhdr", format!("{base}data file: LIST\n"), "LIST names no files"),
        ("five.nhdr", format!("{base}data file: slice%02d.raw 1 5 1\n"), "cannot share"),
        ("pattern.nhdr", format!("{base}data file: slice%02d.raw 1\n"), "min, max and step"),
        ("missing.nhdr", format!("{base}byte skip: 3\ndata file: slice%02d.raw 1 4 3\n"), "slice04.raw"),
    ] {
        let payload = if name.ends_with(".nhdr") { &[][..] } else { &skipped[..] };
        let error = load_file(&dir.write(name, &nrrd(&header, payload)), None).unwrap_err().to_string();
        assert!(error.contains(problem), "{name}: {error}");
    }
    // A slice file longer than its share is refused, not read into the next slice's place.
    dir.write("slice02.raw", &[&[0xAA; 3][..], &voxels[12..], &[5]].concat());
    let error = load_file(&dir.write("list.nhdr", list.as_bytes()), None).unwrap_err().to_string();
    assert!(error.contains("slice02.raw") && error.contains("2 data files"), "{error}");
}

fn mha(header: &str, payload: &[u8]) -> Vec<u8> {
    [header.as_bytes(), payload].concat()
}

#[test]
fn metaimage_local_detached_compressed_and_malformed() {
    use frameless::data::volume::orientation::Orientation;
    let dir = TempDir::new("metaimage");
    let voxels: Vec<u8> = (0..24).map(|i| i * 3).collect();
    let head = "ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementSpacing = 0.5 1 2\nElementType = MET_UCHAR\n";
    let local = format!("{head}ElementDataFile = LOCAL\n");
    let volume = load(&dir.write("a.mha", &mha(&local, &voxels)));
    assert_eq!((volume.dims, volume.spacing), ([4, 3, 2], [0.5, 1.0, 2.0]));
    assert_eq!(volume.data, VoxelData::U8(voxels.clone().into()));
    assert!(volume.directions.is_none());

    // Detached big-endian shorts after a HeaderSize, and as the file's last bytes (-1).
    let shorts: Vec<i16> = (0..24).map(|i| i * 100 - 700).collect();
    let mut file = vec![0u8; 10];
    file.extend(shorts.iter().flat_map(|v| v.to_be_bytes()));
    dir.write("b.raw", &file);
    let detached = "NDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\nBinaryDataByteOrderMSB = True\nHeaderSize = 10\nElementDataFile = b.raw\n";
    let volume = load(&dir.write("b.mhd", detached.as_bytes()));
    assert_eq!(volume.source_range, (-700.0, 1600.0));
    let last = load(&dir.write("c.mhd", detached.replace("HeaderSize = 10", "HeaderSize = -1").as_bytes()));
    assert_eq!(last.data, volume.data);

    // zlib-compressed floats, with and without CompressedDataSize; a LIST of two files.
    let floats: Vec<f32> = (0..24).map(|i| i as f32 * 0.25).collect();
    let packed = zlib(&floats.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>());
    let compressed = format!("NDims = 3\nDimSize = 4 3 2\nElementType = MET_FLOAT\nCompressedData = True\nCompressedDataSize = {}\nElementDataFile = LOCAL\n", packed.len());
    let volume = load(&dir.write("z.mha", &mha(&compressed, &packed)));
    assert_eq!(volume.source_range, (0.0, 5.75));
    let unsized_header = compressed.replace(&format!("CompressedDataSize = {}\n", packed.len()), "");
    assert_eq!(load(&dir.write("z2.mha", &mha(&unsized_header, &packed))).data, volume.data);
    dir.write("part1.raw", &voxels[..12]);
    dir.write("part2.raw", &voxels[12..]);
    let list = format!("{head}ElementDataFile = LIST 2\npart1.raw\npart2.raw\n");
    assert_eq!(load(&dir.write("list.mhd", list.as_bytes())).data, VoxelData::U8(voxels.clone().into()));
    let pattern = format!("{head}ElementDataFile = part%d.raw 1 2 1\n");
    assert_eq!(load(&dir.write("pattern.mhd", pattern.as_bytes())).data, VoxelData::U8(voxels.clone().into()));

    // TransformMatrix in LPS: the identity turns as the NRRD in LPS does (posterior flips to anterior).
    let oriented = format!("{head}TransformMatrix = 1 0 0 0 1 0 0 0 1\nElementDataFile = LOCAL\n");
    let volume = load(&dir.write("lps.mha", &mha(&oriented, &voxels)));
    let turned = volume.clone().oriented(Orientation::Anatomical);
    assert_eq!(turned.dims, [4, 2, 3]);
    assert_eq!(turned.data.value(turned.index(1, 1, 0)), volume.data.value(volume.index(1, 2, 1)));

    // Trailing bytes refused unless allowed; every malformed header names its field.
    let longer = [&voxels[..], &[1, 2]].concat();
    let error = load_file(&dir.write("long.mha", &mha(&local, &longer)), None).unwrap_err().to_string();
    assert!(error.contains("DimSize 4 3 2") && error.contains("26"), "{error}");
    assert_eq!(load_file_with(&dir.write("long.mha", &mha(&local, &longer)), None, &TRAILING).unwrap().data, VoxelData::U8(voxels.clone().into()));
    for (name, header, payload, problem) in [
        ("no_ndims.mha", local.replace("NDims = 3\n", ""), voxels.clone(), "NDims: missing"),
        ("four.mha", local.replace("NDims = 3", "NDims = 4"), voxels.clone(), "NDims: 4"),
        ("sizes.mha", local.replace("DimSize = 4 3 2", "DimSize = 4 3"), voxels.clone(), "DimSize: 2 sizes"),
        ("zero.mha", local.replace("DimSize = 4 3 2", "DimSize = 4 0 2"), voxels.clone(), "DimSize"),
        ("type.mha", local.replace("MET_UCHAR", "MET_UCHAR_ARRAY"), voxels.clone(), "ElementType"),
        ("channels.mha", local.replace("ElementType", "ElementNumberOfChannels = 3\nElementType"), voxels.clone(), "ElementNumberOfChannels"),
        ("ascii.mha", local.replace("ElementType", "BinaryData = False\nElementType"), voxels.clone(), "BinaryData"),
        ("spacing.mha", local.replace("0.5 1 2", "0.5 -1 2"), voxels.clone(), "ElementSpacing"),
        ("object.mha", local.replace("Image", "Mesh"), voxels.clone(), "ObjectType"),
        ("twice.mha", local.replace("NDims = 3\n", "NDims = 3\nNDims = 3\n"), voxels.clone(), "given twice"),
        ("no_data.mha", head.to_string(), voxels.clone(), "ElementDataFile"),
        ("matrix.mha", local.replace("ElementType", "TransformMatrix = 1 0 0 1\nElementType"), voxels.clone(), "TransformMatrix: 4 numbers"),
        ("short.mha", local.clone(), voxels[..20].to_vec(), "truncated"),
        ("header.mhd", detached.replace("HeaderSize = 10", "HeaderSize = -2"), vec![], "HeaderSize"),
        ("gz_last.mha", compressed.replace("ElementDataFile", "HeaderSize = -1\nElementDataFile"), packed.clone(), "HeaderSize"),
        ("csize.mha", compressed.replace(&format!("= {}\n", packed.len()), "= 9999\n"), packed.clone(), "CompressedDataSize"),
        ("corrupt.mha", compressed.clone(), vec![0u8; packed.len()], "zlib"),
        ("missing.mhd", format!("{head}ElementDataFile = nowhere.raw\n"), vec![], "nowhere.raw"),
    ] {
        let error = load_file(&dir.write(name, &mha(&header, &payload)), None).unwrap_err().to_string();
        assert!(error.contains(problem), "{name}: {error}");
    }
}

/// A .vti of one piece holding `arrays` (name, type, format, text inside the DataArray),
/// with `appended` after the XML.
fn vti(extent: &str, root_attributes: &str, scalars: &str, arrays: &[(&str, &str, &str, String)], appended: &[u8]) -> Vec<u8> {
    let mut text = format!("<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" {root_attributes}>\n  <ImageData WholeExtent=\"{extent}\" Origin=\"0 0 0\" Spacing=\"0.5 1 2\">\n    <Piece Extent=\"{extent}\">\n      <PointData Scalars=\"{scalars}\">\n");
    for (name, t, format, inner) in arrays {
        text += &format!("        <DataArray type=\"{t}\" Name=\"{name}\" format=\"{format}\"{}>{}</DataArray>\n", if *format == "appended" { format!(" offset=\"{inner}\"") } else { String::new() }, if *format == "appended" { "" } else { inner });
    }
    text += "      </PointData>\n    </Piece>\n  </ImageData>\n";
    let mut bytes = text.into_bytes();
    if !appended.is_empty() {
        bytes.extend_from_slice(b"  <AppendedData encoding=\"raw\">\n   _");
        bytes.extend_from_slice(appended);
        bytes.extend_from_slice(b"\n  </AppendedData>\n");
    }
    bytes.extend_from_slice(b"</VTKFile>\n");
    bytes
}

fn base64(bytes: &[u8]) -> String {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

#[test]
fn vti_ascii_binary_appended_compressed_and_malformed() {
    let dir = TempDir::new("vti");
    let values: Vec<u16> = (0..24).map(|i| 100 + i * 9).collect();
    let le: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    let expected = VoxelData::U16(values.clone().into());
    let extent = "0 3 0 2 0 1";
    let ascii = values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" ");
    let file = vti(extent, "", "density", &[("other", "Float32", "ascii", "1 2 3".into()), ("density", "UInt16", "ascii", ascii.clone())], &[]);
    let volume = load(&dir.write("ascii.vti", &file));
    assert_eq!((volume.dims, volume.spacing), ([4, 3, 2], [0.5, 1.0, 2.0]));
    assert_eq!(volume.data, expected);

    // Inline base64: the byte count and the data in one stream (UInt32 and UInt64 headers).
    let inline32 = base64(&[&(le.len() as u32).to_le_bytes()[..], &le].concat());
    assert_eq!(load(&dir.write("b32.vti", &vti(extent, "byte_order=\"LittleEndian\"", "density", &[("density", "UInt16", "binary", inline32)], &[]))).data, expected);
    let inline64 = base64(&[&(le.len() as u64).to_le_bytes()[..], &le].concat());
    assert_eq!(load(&dir.write("b64.vti", &vti(extent, "header_type=\"UInt64\"", "density", &[("density", "UInt16", "binary", inline64)], &[]))).data, expected);
    // Big-endian data and header.
    let be: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
    let inline_be = base64(&[&(be.len() as u32).to_be_bytes()[..], &be].concat());
    assert_eq!(load(&dir.write("be.vti", &vti(extent, "byte_order=\"BigEndian\"", "density", &[("density", "UInt16", "binary", inline_be)], &[]))).data, expected);

    // Raw appended data: two arrays, the second chosen by --array.
    let floats: Vec<f32> = (0..24).map(|i| i as f32 / 4.0).collect();
    let fle: Vec<u8> = floats.iter().flat_map(|v| v.to_le_bytes()).collect();
    let appended = [&(le.len() as u32).to_le_bytes()[..], &le, &(fle.len() as u32).to_le_bytes()[..], &fle].concat();
    let arrays = [("density", "UInt16", "appended", "0".to_string()), ("speed", "Float32", "appended", (4 + le.len()).to_string())];
    let file = dir.write("appended.vti", &vti(extent, "", "density", &arrays, &appended));
    assert_eq!(load(&file).data, expected);
    let speed = load_file_with(&file, None, &ReadOptions { allow_trailing: false, series: None, array: Some("speed".into()) }).unwrap();
    assert_eq!(speed.source_range, (0.0, 5.75));
    let error = load_file_with(&file, None, &ReadOptions { allow_trailing: false, series: None, array: Some("pressure".into()) }).unwrap_err().to_string();
    assert!(error.contains("'pressure'") && error.contains("speed"), "{error}");
    // A raw appended array of 8 or 16 bits is mapped where it lies (16 bits where its values
    // start at an even byte), not copied.
    let start = std::fs::read(&file).unwrap().iter().position(|&b| b == b'_').unwrap() + 1 + 4;
    assert_eq!(load(&file).data.is_mapped(), start % 2 == 0);
    let bytes8: Vec<u8> = (0..24).map(|i| i * 7).collect();
    let file8 = dir.write("appended8.vti", &vti(extent, "", "d", &[("d", "UInt8", "appended", "0".into())], &[&24u32.to_le_bytes()[..], &bytes8].concat()));
    let mapped = load(&file8);
    assert!(mapped.data.is_mapped());
    assert_eq!(mapped.data, VoxelData::U8(bytes8.into()));

    // zlib blocks of 20 bytes (the last 8), raw appended and inline base64 (the table apart).
    let blocks: Vec<Vec<u8>> = le.chunks(20).map(zlib).collect();
    let table: Vec<u8> = [blocks.len() as u32, 20, (le.len() % 20) as u32].into_iter().chain(blocks.iter().map(|b| b.len() as u32)).flat_map(|v| v.to_le_bytes()).collect();
    let packed = [table.clone(), blocks.concat()].concat();
    let zlib_root = "compressor=\"vtkZLibDataCompressor\"";
    let file = vti(extent, zlib_root, "density", &[("density", "UInt16", "appended", "0".into())], &packed);
    assert_eq!(load(&dir.write("zlib.vti", &file)).data, expected);
    let inline = format!("{}{}", base64(&table), base64(&blocks.concat()));
    assert_eq!(load(&dir.write("zlib64.vti", &vti(extent, zlib_root, "density", &[("density", "UInt16", "binary", inline)], &[]))).data, expected);

    // Two pieces sharing their boundary plane z = 1 make the whole extent.
    let two = String::from_utf8(vti("0 3 0 2 0 2", "", "d", &[], &[])).unwrap();
    let piece = |e: &str, v: &[u16]| format!("<Piece Extent=\"{e}\"><PointData Scalars=\"d\"><DataArray type=\"UInt16\" Name=\"d\" format=\"ascii\">{}</DataArray></PointData></Piece>", v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" "));
    let all: Vec<u16> = (0..36).collect();
    let two = two.replacen(&two[two.find("<Piece").unwrap()..two.find("</Piece>").unwrap() + 8], &(piece("0 3 0 2 0 1", &all[..24]) + &piece("0 3 0 2 1 2", &all[12..])), 1);
    assert_eq!(load(&dir.write("pieces.vti", two.as_bytes())).data, VoxelData::U16(all.into()));

    let short = base64(&[&(le.len() as u32 - 2).to_le_bytes()[..], &le[..46]].concat());
    let long_ascii = format!("{ascii} 7");
    for (name, file, problem) in [
        ("not_image.vti", String::from_utf8(vti(extent, "", "d", &[], &[])).unwrap().replace("ImageData\" version", "PolyData\" version"), "ImageData expected"),
        ("missing.vti", String::from_utf8(vti(extent, "", "density", &[("other", "UInt8", "ascii", "1".into())], &[])).unwrap(), "no point-data array 'density'"),
        ("vector.vti", String::from_utf8(vti(extent, "", "v", &[("v", "Float32", "ascii", "1".into())], &[])).unwrap().replace("format=\"ascii\"", "NumberOfComponents=\"3\" format=\"ascii\""), "3 components"),
        ("type.vti", String::from_utf8(vti(extent, "", "d", &[("d", "Int64", "ascii", "1".into())], &[])).unwrap(), "type 'Int64'"),
        ("short.vti", String::from_utf8(vti(extent, "", "d", &[("d", "UInt16", "binary", short)], &[])).unwrap(), "needs 48"),
        ("long.vti", String::from_utf8(vti(extent, "", "d", &[("d", "UInt16", "ascii", long_ascii.clone())], &[])).unwrap(), "25 values"),
        ("range.vti", String::from_utf8(vti(extent, "", "d", &[("d", "UInt8", "ascii", ascii.clone())], &[])).unwrap(), "not a U8 value"),
        ("extent.vti", String::from_utf8(vti("0 3 0 2 1 0", "", "d", &[], &[])).unwrap(), "last >= first"),
        ("lz4.vti", String::from_utf8(vti(extent, "compressor=\"vtkLZ4DataCompressor\"", "d", &[], &[])).unwrap(), "vtkLZ4DataCompressor"),
        ("xml.vti", "<VTKFile type=\"ImageData\"><ImageData".to_string(), "malformed XML"),
        ("no_appended.vti", String::from_utf8(vti(extent, "", "d", &[("d", "UInt16", "appended", "0".into())], &[])).unwrap(), "no AppendedData"),
    ] {
        let error = load_file(&dir.write(name, file.as_bytes()), None).unwrap_err().to_string();
        assert!(error.contains(problem), "{name}: {error}");
    }
    let long = dir.write("long.vti", &vti(extent, "", "d", &[("d", "UInt16", "ascii", long_ascii)], &[]));
    assert_eq!(load_file_with(&long, None, &TRAILING).unwrap().data, expected);
    // A corrupt zlib block and a block table longer than the data.
    let mut corrupt = packed.clone();
    let at = table.len() + 3;
    corrupt[at] ^= 0xff;
    let error = load_file(&dir.write("corrupt.vti", &vti(extent, zlib_root, "d", &[("d", "UInt16", "appended", "0".into())], &corrupt)), None).unwrap_err().to_string();
    assert!(error.contains("block 0"), "{error}");
    let error = load_file(&dir.write("table.vti", &vti(extent, zlib_root, "d", &[("d", "UInt16", "appended", "0".into())], &[200, 0, 0, 0, 1])), None).unwrap_err().to_string();
    assert!(error.contains("200 blocks"), "{error}");
}

/// The files VTK's own writers made (scripts/vtk-fixtures): every mode of
/// vtkXMLImageDataWriter and vtkMetaImageWriter reads as the same 5x4x3 grid.
#[test]
fn files_written_by_vtk_read_as_the_grid_it_wrote() {
    let density: Vec<u16> = (0..3u16).flat_map(|k| (0..4u16).flat_map(move |j| (0..5u16).map(move |i| 1000 + 7 * i + 50 * j + 300 * k))).collect();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/vtk");
    let mut read = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let Some(ext) = path.extension().and_then(|e| e.to_str()) else { continue };
        if ext != "vti" && ext != "mhd" {
            continue;
        }
        let volume = load(&path);
        assert_eq!((volume.dims, volume.spacing), ([5, 4, 3], [0.5, 1.0, 2.0]), "{}", path.display());
        assert_eq!(volume.data, VoxelData::U16(density.clone().into()), "{}", path.display());
        assert!(volume.directions.is_none(), "{}: VTK states no anatomy", path.display());
        // An uncompressed MetaImage data file of 16-bit voxels is mapped, as a raw file is, and
        // so is a raw appended array VTK wrote (uncompressed, at an even byte).
        let mapped = ["meta.mhd", "appended-raw.vti", "appended-raw-uint64.vti"].iter().any(|n| path.ends_with(n));
        assert_eq!(volume.data.is_mapped(), mapped, "{}", path.display());
        if ext == "vti" {
            let speed = load_file_with(&path, None, &ReadOptions { allow_trailing: false, series: None, array: Some("speed".into()) }).unwrap();
            assert_eq!(speed.source_range, (0.0, 2.25), "{}", path.display());
            let error = load_file_with(&path, None, &ReadOptions { allow_trailing: false, series: None, array: Some("velocity".into()) }).unwrap_err().to_string();
            assert!(error.contains("3 components"), "{}: {error}", path.display());
        }
        read += 1;
    }
    assert_eq!(read, 12, "10 .vti and 2 .mhd in {}", dir.display());
}

/// DICOM (scripts/dicom-fixtures): pydicom's MR slice in every transfer syntax dicom-rs
/// decodes, a series of slices out of order in three transfer syntaxes, multi-frame RT doses,
/// and the series faults: several series, a missing slice, JPEG 2000 (not decoded here).
#[test]
fn dicom_slices_series_and_multi_frame_files() {
    use frameless::data::volume::orientation::Orientation;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dicom");
    let reference = load(&dir.join("single/MR_small/MR_small.dcm"));
    assert_eq!((reference.dims, reference.spacing.map(|s| (s * 1e4).round() / 1e4)), ([64, 64, 1], [0.3125, 0.3125, 1.0]));
    for name in ["MR_small_implicit.dcm", "MR_small_bigendian.dcm", "MR_small_RLE.dcm"] {
        let other = load(&dir.join("single").join(name.trim_end_matches(".dcm")).join(name));
        assert!((other.dims, &other.data, other.source_range) == (reference.dims, &reference.data, reference.source_range), "{name} reads otherwise than MR_small.dcm");
    }
    // JPEG baseline (lossy) against the same 8-bit slice uncompressed: within a few levels.
    let plain = load(&dir.join("single/MR_small_8bit"));
    let jpeg = load(&dir.join("single/MR_small_8bit_jpeg_baseline"));
    assert_eq!(jpeg.dims, plain.dims);
    let (VoxelData::U8(a), VoxelData::U8(b)) = (&plain.data, &jpeg.data) else { panic!("8-bit slices stay 8-bit") };
    let mse = a.iter().zip(b.iter()).map(|(x, y)| (*x as f64 - *y as f64).powi(2)).sum::<f64>() / a.len() as f64;
    assert!(mse > 0.0 && 10.0 * (255.0f64 * 255.0 / mse).log10() > 30.0, "JPEG baseline decoded with MSE {mse}");
    for (name, syntax) in [("MR_small_jp2klossless", "JPEG 2000"), ("JPGExtended", "JPEG extended")] {
        let error = load_file(&dir.join("single").join(name), None).unwrap_err().to_string();
        assert!(error.contains("cannot be decoded") && error.contains(syntax) && error.contains(name), "{error}");
    }

    // The series: sorted by position along the normal (file names and instance numbers are
    // out of order), 3 mm apart, slice k = the reference + 100 k; the same from any of its
    // files, and in JPEG lossless and RLE.
    let (source_lo, _) = reference.source_range;
    let stored = |v: &frameless::data::volume::Volume, x: u32, y: u32, z: u32| {
        let (lo, hi) = v.source_range;
        let (a, b) = v.value_range;
        lo + (v.data.value(v.index(x, y, z)) - a) / (b - a) * (hi - lo)
    };
    let series = load(&dir.join("series"));
    assert_eq!(series.dims, [64, 64, 5]);
    assert!((series.spacing[2] - 3.0).abs() < 1e-3, "{:?}", series.spacing);
    assert!(series.warnings.iter().any(|w| w.contains("1 file(s) that are not DICOM")), "{:?}", series.warnings);
    for (x, y) in [(0, 0), (10, 40), (63, 63), (32, 20)] {
        let r = stored(&reference, x, y, 0);
        for z in 0..5 {
            assert!((stored(&series, x, y, z) - (r + 100.0 * z as f64)).abs() < 1e-6, "({x}, {y}, {z}): {} against {}", stored(&series, x, y, z), r + 100.0 * z as f64);
        }
    }
    assert!(source_lo.is_finite());
    for other in ["series/IM0002", "series-jpeg-lossless", "series-rle"] {
        let volume = load(&dir.join(other));
        assert!((volume.dims, &volume.data) == (series.dims, &series.data), "{other} reads otherwise than series/");
    }
    assert!(series.directions.is_some(), "DICOM states its patient directions");
    assert_eq!(series.clone().oriented(Orientation::AsStored).dims, series.dims);

    // Several series: refused naming them, chosen by UID; a missing slice refused by its gap.
    let error = load_file(&dir.join("mixed"), None).unwrap_err().to_string();
    assert!(error.contains("2 series") && error.contains("another series") && error.contains("--series"), "{error}");
    let uid = std::fs::read_to_string(dir.join("mixed/SERIES_UID")).unwrap().trim().to_string();
    let chosen = load_file_with(&dir.join("mixed"), None, &ReadOptions { series: Some(uid), ..ReadOptions::default() }).unwrap();
    assert_eq!(chosen.data, series.data);
    let error = load_file_with(&dir.join("mixed"), None, &ReadOptions { series: Some("1.2.3".into()), ..ReadOptions::default() }).unwrap_err().to_string();
    assert!(error.contains("no series 1.2.3"), "{error}");
    let error = load_file(&dir.join("gap"), None).unwrap_err().to_string();
    assert!(error.contains("6.000 mm") && error.contains("3.000 mm apart"), "{error}");
    let error = load_file(&dir.join("../vtk"), None).unwrap_err().to_string();
    assert!(error.contains("no DICOM images"), "{error}");

    // Multi-frame RT doses: frames placed by the Grid Frame Offset Vector, little and big endian.
    let dose = load(&dir.join("multi/rtdose.dcm"));
    assert_eq!((dose.dims, dose.spacing), ([10, 10, 15], [10.0, 10.0, 5.0]));
    assert!((dose.source_range.0 - 0.795).abs() < 1e-9 && (dose.source_range.1 - 1.254).abs() < 1e-9, "Gy: stored x Dose Grid Scaling {:?}", dose.source_range);
    // dicom-rs 0.10 does not decode 32-bit RLE: refused, naming the syntax.
    let error = load_file(&dir.join("multi/rtdose_rle.dcm"), None).unwrap_err().to_string();
    assert!(error.contains("RLE lossless") && error.contains("cannot be decoded"), "{error}");
    for name in ["rtdose_expb.dcm"] {
        let other = load(&dir.join("multi").join(name));
        assert!((other.dims, &other.data, other.spacing) == (dose.dims, &dose.data, dose.spacing), "{name} reads otherwise than rtdose.dcm");
    }
}

#[test]
fn procedural_specs_parse_and_scale() {
    assert_eq!(VolumeSpec::parse("chameleon@512", None).unwrap(), VolumeSpec::Procedural { name: "chameleon".into(), longest_side: Some(512) });
    assert!(VolumeSpec::parse("chameleon@0", None).is_err());
    assert!(VolumeSpec::parse("chameleon@big", None).is_err());
    assert!(matches!(VolumeSpec::parse("teapot", None), Err(VolumeError::Unknown(_))));
    let jet = VolumeSpec::parse("jet@72", None).unwrap().load().unwrap();
    assert_eq!(jet.dims, [72, 32, 32]);
    let bucky = VolumeSpec::parse("bucky", None).unwrap().load().unwrap();
    assert_eq!(bucky.dims, [32, 32, 32]);
    assert!(bucky.value_range.1 > 0.5, "the cage is dense");
}

/// The real volumes turned anatomically (x left, y superior, z anterior) from the orientation
/// their files state, and a NRRD in LPS; as stored when asked.
#[test]
fn stated_orientations_turn_the_volume_head_up_from_the_front() {
    use frameless::data::volume::orientation::Orientation;
    let value = |v: &frameless::data::volume::Volume, x: u32, y: u32, z: u32| v.data.value(v.index(x, y, z));
    // ch2 (MNI, sform identity: x right, y anterior, z superior): x flips, y and z swap.
    let ch2 = load(&common::data_file("ch2.nii.gz"));
    assert_eq!(ch2.dims, [181, 217, 181], "as stored");
    let turned = ch2.clone().oriented(Orientation::Anatomical);
    assert_eq!(turned.dims, [181, 181, 217]);
    for (x, y, z) in [(0, 0, 0), (10, 100, 50), (180, 180, 216), (90, 150, 120)] {
        assert_eq!(value(&turned, x, y, z), value(&ch2, 180 - x, z, y), "ch2 at ({x}, {y}, {z})");
    }
    assert_eq!(ch2.clone().oriented(Orientation::AsStored).dims, ch2.dims);
    // Superior is up: above the top of the skull the MNI box holds only air, while its lowest
    // rows cut through the neck.
    let bright_in_row = |v: &frameless::data::volume::Volume, y: u32| (0..v.dims[0]).any(|x| (0..v.dims[2]).any(|z| value(v, x, y, z) > 0.3));
    assert!(!bright_in_row(&turned, turned.dims[1] - 1), "the top row is air above the head");
    assert!(bright_in_row(&turned, 0), "the bottom row cuts the neck");
    // KmeansTest (sform columns -x, z, y: already left, superior, anterior): unchanged.
    let kmeans = load(&common::data_file("KmeansTest_T1UCharRaw.nii.gz"));
    let same = kmeans.clone().oriented(Orientation::Anatomical);
    assert_eq!((same.dims, &same.data), (kmeans.dims, &kmeans.data));
    // anatomical.nii (sform diag(-2, 2, 2): left, anterior, superior): y and z swap.
    let anatomical = load(&common::data_file("anatomical.nii"));
    let turned = anatomical.clone().oriented(Orientation::Anatomical);
    assert_eq!(turned.dims, [33, 25, 41]);
    assert_eq!(value(&turned, 3, 20, 7), value(&anatomical, 3, 7, 20));
    // A NRRD in LPS with unit directions: left stays, posterior becomes anterior (flipped).
    let dir = TempDir::new("orientation");
    let voxels: Vec<u8> = (0..24).collect();
    let header = "NRRD0005\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nspace: left-posterior-superior\nspace directions: (1,0,0) (0,1,0) (0,0,1)\nencoding: raw\n\n";
    let lps = load(&dir.write("lps.nrrd", &nrrd(header, &voxels)));
    let turned = lps.clone().oriented(Orientation::Anatomical);
    assert_eq!(turned.dims, [4, 2, 3]);
    assert_eq!(value(&turned, 1, 1, 0), value(&lps, 1, 2, 1), "output (x, y, z) is stored (x, 2 - z, y)");
}

/// A mapped file truncated under its map: reading past its new end ends the process with
/// exit status 74 and one line naming the file, not SIGBUS. The reading runs in a child (this
/// test binary again, told by FRAMELESS_TEST_TRUNCATE which file to map and cut).
#[test]
fn a_mapped_file_that_shrinks_ends_with_a_line_naming_it_not_sigbus() {
    let name = "a_mapped_file_that_shrinks_ends_with_a_line_naming_it_not_sigbus";
    if let Ok(path) = std::env::var("FRAMELESS_TEST_TRUNCATE") {
        let path = PathBuf::from(path);
        let volume = load(&path);
        assert!(volume.data.is_mapped());
        std::fs::OpenOptions::new().write(true).open(&path).unwrap().set_len(0).unwrap();
        let VoxelData::U8(voxels) = &volume.data else { panic!("8-bit voxels") };
        let sum: u64 = voxels.iter().map(|&v| v as u64).sum();
        // Not reached: the read above faults.
        println!("read {sum} after the truncation");
        return;
    }
    let dir = TempDir::new("shrinking");
    let path = dir.write("shrinks_64x64x64_uint8.raw", &vec![7u8; 64 * 64 * 64]);
    let output = std::process::Command::new(std::env::current_exe().unwrap()).args(["--exact", name, "--nocapture", "--test-threads", "1"]).env("FRAMELESS_TEST_TRUNCATE", &path).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(74), "status {:?}: {stderr}", output.status);
    assert!(stderr.contains("shrinks_64x64x64_uint8.raw") && stderr.contains("shrank while it was read"), "{stderr}");
    assert!(!String::from_utf8_lossy(&output.stdout).contains("after the truncation"));
    // Untouched, the same file maps and reads whole.
    let path = dir.write("whole_64x64x64_uint8.raw", &vec![7u8; 64 * 64 * 64]);
    let VoxelData::U8(voxels) = load(&path).data else { panic!("8-bit voxels") };
    assert_eq!(voxels.iter().map(|&v| v as u64).sum::<u64>(), 7 * 64 * 64 * 64);
}

/// `write_nifti` (`frameless export`) and the loader agree: a procedural volume of each voxel
/// type and the real head (with its orientation and scaling) read back as the same volume,
/// mapped where uncompressed; a bad name is refused and no partial file is left behind.
#[test]
fn exported_nifti_reads_back_as_the_same_volume() {
    use frameless::data::volume::{procedural, write_nifti};
    let dir = TempDir::new("export");
    let head = load(&common::data_file("ch2.nii.gz"));
    let floats = {
        let mut v = procedural("bucky", Some(24)).unwrap();
        let values: Vec<f32> = (0..v.data.len()).map(|i| v.data.value(i) as f32).collect();
        v.data = VoxelData::F32(values);
        v
    };
    for (label, volume) in [("bucky", procedural("bucky", Some(24)).unwrap()), ("chameleon", procedural("chameleon", Some(24)).unwrap()), ("head", head), ("floats", floats)] {
        for name in [format!("{label}.nii"), format!("{label}.nii.gz")] {
            let path = dir.0.join(&name);
            let mut calls = 0;
            write_nifti(&volume, &path, |_| calls += 1).unwrap();
            assert!(calls >= 1 && !dir.0.join(format!("{name}.partial")).exists(), "{name}");
            let back = load(&path);
            assert_eq!((back.dims, back.data.bytes_per_voxel()), (volume.dims, volume.data.bytes_per_voxel()), "{name}");
            assert!(back.data == volume.data, "{name}: the voxels differ");
            assert_eq!(back.data.is_mapped(), !name.ends_with(".gz") && !matches!(volume.data, VoxelData::F32(_)), "{name}: mapped where uncompressed");
            for (a, b) in back.spacing.iter().zip(volume.spacing) {
                assert!((a - b).abs() <= 1e-6 * b, "{name}: spacing {:?} against {:?}", back.spacing, volume.spacing);
            }
            assert_eq!(back.value_range, volume.value_range, "{name}");
            let (lo, hi) = volume.source_range;
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * (hi - lo).abs().max(1.0);
            assert!(close(back.source_range.0, lo) && close(back.source_range.1, hi), "{name}: source range {:?} against {:?}", back.source_range, volume.source_range);
            match (back.directions, volume.directions) {
                (None, None) => {}
                (Some(a), Some(b)) => {
                    for i in 0..3 {
                        let length = b[i].iter().map(|c| c * c).sum::<f64>().sqrt();
                        let along = back.spacing[i];
                        for r in 0..3 {
                            assert!((a[i][r] - b[i][r] * along / length).abs() < 1e-5 * along.max(1.0), "{name}: directions {a:?} against {b:?}");
                        }
                    }
                }
                (a, b) => panic!("{name}: directions {a:?} against {b:?}"),
            }
        }
    }
    let error = write_nifti(&procedural("bucky", Some(8)).unwrap(), &dir.0.join("bucky.raw"), |_| {}).unwrap_err().to_string();
    assert!(error.contains(".nii"), "{error}");
    // A folder that cannot hold the file: an error naming it, nothing left behind.
    let missing = dir.0.join("no such folder").join("bucky.nii");
    let error = write_nifti(&procedural("bucky", Some(8)).unwrap(), &missing, |_| {}).unwrap_err().to_string();
    assert!(error.contains("no such folder"), "{error}");
}

/// A compressed file is held in memory whole once inflated: one whose header claims more than
/// the memory free is refused before any of it is inflated, saying what to do (NIfTI, NRRD,
/// MetaImage; VTK image data's zlib blocks take the same check).
#[test]
fn compressed_data_larger_than_free_memory_is_refused_before_it_is_inflated() {
    let dir = TempDir::new("inflate");
    let gzip = |bytes: &[u8]| {
        let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        encoder.write_all(bytes).unwrap();
        encoder.finish().unwrap()
    };
    // anatomical.nii (big-endian) claiming 30000^3 voxels of 16 bits: 54 TB.
    let mut nifti = std::fs::read(common::data_file("anatomical.nii")).unwrap();
    for at in [42, 44, 46] {
        nifti[at..at + 2].copy_from_slice(&30000i16.to_be_bytes());
    }
    let huge = dir.write("huge.nii.gz", &gzip(&nifti));
    let nrrd = [b"NRRD0004\ntype: uint16\ndimension: 3\nsizes: 30000 30000 30000\nendian: little\nencoding: gzip\n\n".to_vec(), gzip(&[0u8; 1000])].concat();
    let huge_nrrd = dir.write("huge.nrrd", &nrrd);
    let zlib = {
        let mut encoder = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        encoder.write_all(&[0u8; 1000]).unwrap();
        encoder.finish().unwrap()
    };
    let mha = [b"ObjectType = Image\nNDims = 3\nDimSize = 30000 30000 30000\nElementType = MET_USHORT\nCompressedData = True\nElementDataFile = LOCAL\n".to_vec(), zlib].concat();
    let huge_mha = dir.write("huge.mha", &mha);
    for path in [huge, huge_nrrd, huge_mha] {
        let error = load_file(&path, None).unwrap_err().to_string();
        assert!(error.contains("memory free") && error.contains("uncompressed") && error.contains("inflates to 54000000000"), "{}: {error}", path.display());
    }
    // One that fits is read as before (the real head, compressed).
    assert_eq!(load(&common::data_file("ch2.nii.gz")).dims, [181, 217, 181]);
}
