//! Streamed bricks (`stream`): a bricked volume with more bricks than its atlas holds, under
//! validation. A framed render repeats until its bricks are in and then equals the render
//! with every brick resident bit for bit; an atlas too small for what a view needs ends
//! with bricks missing and no NaN; the frameless loop brings the bricks in as it samples and
//! then comes to the image of a run with every brick resident.

mod common;

use common::{assert_validation_clean, ball, gpu, orbit_cameras};
use frameless::frameless::{FramelessRenderer, FramelessSettings};
use frameless::framed::raycast::RenderSettings;
use frameless::framed::bricks::bricks_of;
use frameless::data::settings::RaycastSettings;
use frameless::framed::render::FramedRenderer;
use frameless::data::settings::VolumeMemory;
use frameless::data::transfer::TransferFunction;
use frameless::data::volume::{load_file, procedural, DataType, Endian, RawLayout, Volume};

fn bricks(volume_memory: VolumeMemory, atlas_mb: u32, upload_mb: u32) -> RaycastSettings {
    RaycastSettings::default().with(|r| { r.volume_memory = volume_memory; r.atlas_mb = atlas_mb; r.upload_mb = upload_mb; })
}

fn bits(colour: &[[f32; 4]]) -> Vec<u32> {
    colour.iter().flatten().map(|c| c.to_bits()).collect()
}

/// Volumes of several bricks along each axis, none a multiple of the brick edge (bricks at
/// the border), 8- and 16-bit.
fn volumes() -> Vec<(Volume, &'static str)> {
    vec![(ball([130, 100, 70]), "bone"), (procedural("chameleon", Some(120)).unwrap(), "bone")]
}

#[test]
fn a_streamed_framed_render_completes_and_equals_the_resident_bricks() {
    let (_guard, ctx) = gpu();
    let settings = RenderSettings::sized(96, 80);
    for (volume, tf) in volumes() {
        let tf = TransferFunction::preset(tf).unwrap();
        let count = bricks_of(volume.dims).iter().product::<u32>();
        let mut resident = FramedRenderer::new(ctx, volume.clone(), &tf, settings.clone().with(|s| s.raycast = bricks(VolumeMemory::Bricks, 0, 16))).unwrap();
        // 6 MiB: 45 slots, fewer than the bricks (60, 64); 1 MiB a pass: 7 bricks.
        let mut streamed = FramedRenderer::new(ctx, volume.clone(), &tf, settings.clone().with(|s| s.raycast = bricks(VolumeMemory::Bricks, 6, 1))).unwrap();
        for (i, camera) in orbit_cameras().iter().enumerate() {
            let expected = resident.render(camera).unwrap();
            assert!(expected.stream.is_none(), "{}: every brick fits, nothing is streamed", volume.name);
            let frame = streamed.render(camera).unwrap();
            let report = frame.stream.clone().expect("streamed");
            assert!(report.atlas_slots < count, "{}: {} slots for {count} bricks", volume.name, report.atlas_slots);
            assert_eq!(report.atlas_pages, 4, "45 slots in four pages of 12");
            assert_eq!(report.missing, 0, "{} camera {i}: complete ({report:?})", volume.name);
            if i == 0 {
                assert!(report.passes > 2 && report.uploaded > report.upload_bricks as u64, "{}: several passes of at most {} bricks ({report:?})", volume.name, report.upload_bricks);
            }
            assert_eq!(frame.nan_pixels(), 0);
            assert!(bits(&frame.colour) == bits(&expected.colour), "{} camera {i}: the streamed image differs from the resident one", volume.name);
            // Once in, a second render needs no more bricks.
            let again = streamed.render(camera).unwrap();
            assert_eq!(again.stream.map(|s| (s.passes, s.missing)), Some((1, 0)), "{} camera {i}", volume.name);
        }
    }
    assert_validation_clean(ctx);
}

#[test]
fn an_atlas_too_small_for_the_view_ends_with_bricks_missing_and_no_nan() {
    let (_guard, ctx) = gpu();
    let settings = RenderSettings::sized(64, 48);
    let tf = TransferFunction::preset("bone").unwrap();
    // 1 MiB: 7 slots, for a view that needs far more.
    let mut renderer = FramedRenderer::new(ctx, ball([130, 100, 70]), &tf, settings.with(|s| s.raycast = bricks(VolumeMemory::Bricks, 1, 1))).unwrap();
    let frame = renderer.render(&orbit_cameras()[0]).unwrap();
    let report = frame.stream.clone().unwrap();
    assert_eq!(report.atlas_slots, 7);
    assert!(report.missing > 0 && report.resident == 7, "{report:?}");
    assert_eq!(frame.nan_pixels(), 0);
    assert!(frame.hit_pixels() > 0);
    assert_validation_clean(ctx);
}

#[test]
fn the_frameless_loop_brings_its_bricks_in() {
    let (_guard, ctx) = gpu();
    let tf = TransferFunction::preset("bone").unwrap();
    let camera = orbit_cameras()[0];
    let settings = FramelessSettings::default().with(|c| { (c.image.width, c.image.height) = (96, 80); c.raycast = bricks(VolumeMemory::Bricks, 6, 1); c.sampler.leaves = 64; c.sampler.ratio = 0.25; });
    let mut renderer = FramelessRenderer::new(ctx, ball([130, 100, 70]), &tf, settings).unwrap();
    let mut steps = Vec::new();
    for _ in 0..40 {
        renderer.iterate(&camera).unwrap();
        steps.push(renderer.stream_step().expect("streamed"));
    }
    assert!(steps[0].missing > 0 && steps[0].uploaded > 0, "the first iteration finds no brick in: {:?}", steps[0]);
    let last = steps.last().unwrap();
    assert_eq!(last.missing, 0, "after 40 iterations every brick the view needs is in: {steps:?}");
    let image = renderer.image().unwrap();
    assert!(image.iter().flatten().all(|c| c.is_finite()));
    // Every sample that took a mean is sampled again: 40 iterations on, the image is the
    // one a run with every brick resident shows (a static camera without jitter gives each
    // pixel one colour, whenever it is sampled).
    let mut resident = FramelessRenderer::new(ctx, ball([130, 100, 70]), &tf, renderer.settings().with(|c| c.raycast = bricks(VolumeMemory::Bricks, 0, 16))).unwrap();
    for _ in 0..40 {
        renderer.iterate(&camera).unwrap();
        resident.iterate(&camera).unwrap();
    }
    assert!(bits(&renderer.image().unwrap()) == bits(&resident.image().unwrap()), "the streamed frameless image has not come to the resident one");
    assert_validation_clean(ctx);
}

/// Views from opposite sides of an opaque volume need different bricks, more than the atlas
/// holds together: the least recently read make room, and every view still completes to the
/// resident image bit for bit.
#[test]
fn bricks_read_longest_ago_make_room_for_a_new_view() {
    let (_guard, ctx) = gpu();
    let settings = RenderSettings::sized(96, 80);
    let tf = TransferFunction::preset("opaque").unwrap();
    let volume = procedural("chameleon", Some(120)).unwrap();
    let mut resident = FramedRenderer::new(ctx, volume.clone(), &tf, settings.clone().with(|s| s.raycast = bricks(VolumeMemory::Bricks, 0, 16))).unwrap();
    // 3 MiB: 22 slots.
    let mut streamed = FramedRenderer::new(ctx, volume, &tf, settings.with(|s| s.raycast = bricks(VolumeMemory::Bricks, 3, 1))).unwrap();
    let mut uploaded = 0;
    for azimuth in [0.0, 180.0, 0.0, 90.0] {
        let camera = frameless::data::camera::Camera::orbit(azimuth, 10.0, 2.2, 40.0);
        let frame = streamed.render(&camera).unwrap();
        let report = frame.stream.clone().unwrap();
        assert_eq!(report.missing, 0, "azimuth {azimuth}: {report:?}");
        assert!(bits(&frame.colour) == bits(&resident.render(&camera).unwrap().colour), "azimuth {azimuth}: the streamed image differs from the resident one");
        uploaded += report.uploaded;
    }
    assert!(uploaded > 22 + 8, "{uploaded} bricks uploaded into 22 slots: bricks were evicted and some brought back");
    assert_validation_clean(ctx);
}

/// A raw file (and an uncompressed NIfTI) is mapped, not read, and a streamed render of it reads its bricks from the map:
/// the same image as the volume in memory with every brick resident.
#[test]
fn a_mapped_raw_file_streams_to_the_same_image() {
    let (_guard, ctx) = gpu();
    let volume = procedural("chameleon", Some(120)).unwrap();
    let dir = std::env::temp_dir().join(format!("frameless-stream-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("chameleon.raw");
    std::fs::write(&path, volume.data.as_bytes()).unwrap();
    let layout = RawLayout { dims: volume.dims, dtype: DataType::U16, endian: Endian::Little, spacing: volume.spacing };
    let mapped = load_file(&path, Some(&layout)).unwrap();
    assert!(mapped.data.is_mapped());
    let settings = RenderSettings::sized(96, 80);
    let tf = TransferFunction::preset("bone").unwrap();
    let camera = orbit_cameras()[0];
    let expected = FramedRenderer::new(ctx, volume, &tf, settings.clone().with(|s| s.raycast = bricks(VolumeMemory::Bricks, 0, 16))).unwrap().render(&camera).unwrap();
    let frame = FramedRenderer::new(ctx, mapped, &tf, settings.with(|s| s.raycast = bricks(VolumeMemory::Bricks, 6, 1))).unwrap().render(&camera).unwrap();
    assert_eq!(frame.stream.as_ref().map(|s| s.missing), Some(0));
    assert!(bits(&frame.colour) == bits(&expected.colour), "the mapped, streamed image differs from the resident one");
    // The same voxels in an uncompressed NIfTI: mapped after its header, streamed alike.
    let path = dir.join("chameleon.nii");
    std::fs::write(&path, [nifti_header(layout.dims, layout.spacing).as_slice(), &std::fs::read(dir.join("chameleon.raw")).unwrap()].concat()).unwrap();
    let mapped = load_file(&path, None).unwrap();
    assert!(mapped.data.is_mapped());
    let frame = FramedRenderer::new(ctx, mapped, &tf, RenderSettings::sized(96, 80).with(|s| s.raycast = bricks(VolumeMemory::Bricks, 6, 1))).unwrap().render(&camera).unwrap();
    assert_eq!(frame.stream.as_ref().map(|s| s.missing), Some(0));
    assert!(bits(&frame.colour) == bits(&expected.colour), "the mapped NIfTI, streamed, differs from the resident volume");
    std::fs::remove_dir_all(&dir).ok();
    assert_validation_clean(ctx);
}

/// A NIfTI-1 header (little-endian, 352 bytes with the extension flag) for unsigned 16-bit
/// voxels of `dims` and `spacing` right after it, no orientation stated.
fn nifti_header(dims: [u32; 3], spacing: [f64; 3]) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    for (i, d) in [3, dims[0] as i16, dims[1] as i16, dims[2] as i16, 1, 1, 1, 1].into_iter().enumerate() {
        h[40 + 2 * i..42 + 2 * i].copy_from_slice(&(d as i16).to_le_bytes());
    }
    h[70..72].copy_from_slice(&512i16.to_le_bytes()); // datatype: NIFTI_TYPE_UINT16
    h[72..74].copy_from_slice(&16i16.to_le_bytes()); // bitpix
    for (i, p) in [1.0, spacing[0], spacing[1], spacing[2]].into_iter().enumerate() {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&(p as f32).to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes()); // vox_offset
    h[344..348].copy_from_slice(b"n+1\0");
    h
}
