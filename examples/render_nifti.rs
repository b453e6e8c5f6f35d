//! Renders a NIfTI (or any supported) volume to a PNG with the framed ray caster, using the
//! crate as a library: the declared defaults, a scene key or two changed, one render.
//!
//!     cargo run --release --example render_nifti -- tests/data/ch2.nii.gz head.png

use frameless::data::camera::Camera;
use frameless::frameless::FramelessSettings;
use frameless::gpu::{Context, ContextOptions};
use frameless::framed::render::FramedRenderer;
use frameless::scene::SceneSettings;
use frameless::data::settings::Orientation;
use frameless::data::transfer::TransferFunction;
use frameless::data::volume::VolumeSpec;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let input = args.next().unwrap_or_else(|| "tests/data/ch2.nii.gz".into());
    let output = args.next().unwrap_or_else(|| "render_nifti.png".into());

    // Every key at its declared default, then what this render changes.
    let mut scene = SceneSettings::default();
    scene.raycast.shading = true;
    scene.image.width = 640;
    scene.image.height = 480;
    let settings = FramelessSettings::of(&scene);

    let ctx = Context::new(&ContextOptions::from_env())?;
    let volume = VolumeSpec::parse(&input, None)?.load()?.oriented(Orientation::Anatomical);
    let tf = TransferFunction::from_spec("mri")?;
    let mut renderer = FramedRenderer::new(&ctx, volume, &tf, settings.render())?;
    let frame = renderer.render(&Camera::orbit(scene.camera.azimuth, scene.camera.elevation, scene.camera.distance, scene.camera.fov))?;
    frame.write_png(std::path::Path::new(&output))?;
    println!("{input} -> {output}: {:.1} ms of GPU time, {} NaN pixels", frame.times.total_ms(), frame.nan_pixels());
    Ok(())
}
