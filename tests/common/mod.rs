//! Test support: one validated Vulkan context per test binary, and image comparison.
#![allow(dead_code)]

use std::sync::{Mutex, MutexGuard, OnceLock};

use frameless::gpu::{Context, ContextOptions};

static CONTEXT: OnceLock<Context> = OnceLock::new();
static SERIAL: Mutex<()> = Mutex::new(());

/// The shared context, always with the Khronos validation layer on. GPU tests hold the
/// returned guard so that a validation message is attributed to the test that caused it.
pub fn gpu() -> (MutexGuard<'static, ()>, &'static Context) {
    let guard = SERIAL.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let ctx = CONTEXT.get_or_init(|| {
        Context::new(&ContextOptions { validation: true, device: std::env::var("FRAMELESS_DEVICE").ok(), display: None })
            .expect("a Vulkan device with the validation layer (run the README's test command, which installs both)")
    });
    (guard, ctx)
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
