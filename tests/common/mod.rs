//! Test support: one validated Vulkan context per test binary, and image comparison.
#![allow(dead_code)]

use std::sync::{Mutex, MutexGuard, OnceLock};

use frameless::data::camera::Camera;
use frameless::gpu::{Context, ContextOptions};
use frameless::data::volume::{Volume, VoxelData};
use glam::DVec3;

static CONTEXT: OnceLock<Context> = OnceLock::new();
static SERIAL: Mutex<()> = Mutex::new(());

/// The shared context, always with the Khronos validation layer on. GPU tests hold the
/// returned guard so that a validation message is attributed to the test that caused it.
pub fn gpu() -> (MutexGuard<'static, ()>, &'static Context) {
    let guard = SERIAL.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let ctx = CONTEXT.get_or_init(|| {
        Context::new(&options()).expect("a Vulkan device with the validation layer (run the README's test command, which installs both)")
    });
    (guard, ctx)
}

/// The tests' context options: validation on, `FRAMELESS_DEVICE`'s device.
fn options() -> ContextOptions {
    ContextOptions { validation: true, device: std::env::var("FRAMELESS_DEVICE").ok(), display: None, memory_limit: None }
}

/// A seeded stream of 32-bit hashes (the kernels' PCG hash, stepped by the golden ratio),
/// for synthetic test inputs that are the same on every run.
pub fn seeded(seed: u32) -> impl FnMut() -> u32 {
    let mut state = seed;
    move || {
        state = frameless::reference::pcg_hash(state.wrapping_add(0x9E37_79B9));
        state
    }
}

/// A hash's top 24 bits as a float in [0, 1).
pub fn unit(v: u32) -> f32 {
    (v >> 8) as f32 / 16_777_216.0
}

/// Uploads deep-buffer colours, as f16 where the buffer keeps halves.
pub fn upload_colours(ctx: &Context, colour: &frameless::gpu::Buffer, values: &[[f32; 4]], half: bool) {
    if half {
        let halves: Vec<u16> = values.iter().flat_map(|c| c.map(frameless::frameless::deep_buffer::f32_to_f16)).collect();
        colour.upload(ctx, bytemuck::cast_slice(&halves)).unwrap();
    } else {
        colour.upload(ctx, bytemuck::cast_slice(values)).unwrap();
    }
}

/// Fails if the validation layer said anything since the context was made.
pub fn assert_validation_clean(ctx: &Context) {
    let messages = ctx.validation_messages();
    assert!(messages.is_empty(), "validation layer reported {} message(s):\n{}", messages.len(), messages.join("\n"));
}

/// Per-channel mean and max absolute difference over RGB and alpha.
pub fn image_difference(gpu: &[[f32; 4]], reference: &[[f64; 4]]) -> (f64, f64) {
    assert_eq!(gpu.len(), reference.len());
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    for (g, r) in gpu.iter().zip(reference) {
        for c in 0..4 {
            let d = (g[c] as f64 - r[c]).abs();
            assert!(d.is_finite(), "non-finite pixel: gpu {g:?} reference {r:?}");
            sum += d;
            max = max.max(d);
        }
    }
    (sum / (4 * gpu.len().max(1)) as f64, max)
}

/// The agreement bound between a GPU image and the f64 reference: per channel,
/// mean |diff| < 1/255 and max |diff| < 8/255.
pub const MEAN_BOUND: f64 = 1.0 / 255.0;
pub const MAX_BOUND: f64 = 8.0 / 255.0;

/// Where the real volumes live: `tests/data` in the repository, or `FRAMELESS_DATA`.
pub fn data_dir() -> std::path::PathBuf {
    std::env::var_os("FRAMELESS_DATA")
        .map(Into::into)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data"))
}

/// A real volume by file name; panics with a clear message when the data folder is missing.
pub fn data_file(name: &str) -> std::path::PathBuf {
    let path = data_dir().join(name);
    assert!(path.exists(), "{} is missing: set FRAMELESS_DATA to the folder with the test volumes", path.display());
    path
}

/// Three ordinary orbits, one of them nearly from the pole.
pub fn orbit_cameras() -> Vec<Camera> {
    vec![
        Camera::orbit(30.0, 20.0, 2.2, 40.0),
        Camera::orbit(-120.0, -35.0, 1.8, 50.0),
        Camera::orbit(90.0, 89.0, 2.5, 30.0),
    ]
}

/// A u8 volume of `dims` voxels of `spacing`, voxel (x, y, z) = f(x, y, z).
pub fn synthetic(dims: [u32; 3], spacing: [f64; 3], f: impl Fn(u32, u32, u32) -> u8) -> Volume {
    let mut data = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                data.push(f(x, y, z));
            }
        }
    }
    Volume::new("synthetic", dims, spacing, VoxelData::U8(data.into()), |v| v).expect("volume")
}

/// A soft ball filling the middle of a `dims` grid.
pub fn ball(dims: [u32; 3]) -> Volume {
    synthetic(dims, [1.0; 3], |x, y, z| {
        let c = [x, y, z].iter().zip(dims).map(|(&v, d)| ((v as f64 + 0.5) / d as f64 - 0.5).powi(2)).sum::<f64>();
        (255.0 * (1.0 - 2.5 * c.sqrt()).clamp(0.0, 1.0)) as u8
    })
}

/// A camera at `eye` looking at `target` whose centre pixel (odd image size) has the exact
/// direction target - eye, so axis-aligned views produce direction components exactly 0.
pub fn look(eye: [f64; 3], target: [f64; 3]) -> Camera {
    Camera { eye: DVec3::from_array(eye), target: DVec3::from_array(target), up: DVec3::Y, fov_y_degrees: 40.0 }
}
