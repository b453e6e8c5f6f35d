//! frameless: adaptive frameless ray casting of volume data on a hand-written Vulkan
//! compute engine.
//!
//! Layers, bottom up: [`gpu`] (the only code that speaks `ash`), plain data ([`volume`],
//! [`transfer`], [`camera`], [`scene`]), the GPU stages with their CPU references
//! ([`reference`](mod@reference)): the framed [`raycast`], and the frameless loop's [`sample`],
//! [`gradients`], [`leaf_map`], [`reconstruct`], [`assess`], [`sort`], [`condition`],
//! [`split_merge`] over the [`deep_buffer`] and the [`tree`], whose invariants [`check`]
//! verifies on the device when asked, and [`upscale`] where the loop's image is made smaller
//! than it is shown; the renderers ([`render`],
//! [`frameless`]); and what sits on them: the viewer ([`view`], [`display`]) and the
//! evaluation ([`bench`], one file per experiment, with [`quality`] and [`plot`]); the
//! settings every command reads are one module, [`settings`], free of the GPU.

// `!(x > limit)` is deliberate throughout: it is also true for NaN, which these checks reject.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod allocate;
pub mod assess;
pub mod budget;
pub mod camera;
pub mod check;
pub mod condition;
pub mod deep_buffer;
pub mod display;
pub mod bench;
pub mod frameless;
pub mod gpu;
pub mod gradients;
pub mod leaf_map;
pub mod plot;
pub mod quality;
pub mod raycast;
pub mod reconstruct;
pub mod reference;
pub mod render;
pub mod reproject;
pub mod sample;
pub mod scene;
pub mod settings;
pub mod soak;
pub mod sort;
pub mod split_merge;
pub mod stats;
pub mod stream;
pub mod subgroups;
pub mod transfer;
pub mod tree;
pub mod types;
pub mod upscale;
pub mod view;
pub mod volume;

/// SPIR-V of every `glsl/*.comp`, compiled by `build.rs`.
pub mod shaders {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
}

/// A setting that cannot be used: the scene key that holds it (`section.name`, also what the
/// command-line flag of the same name sets) and what is wrong with it.
#[derive(Debug, thiserror::Error)]
#[error("`{key}`: {message}")]
pub struct SettingError {
    pub key: &'static str,
    pub message: String,
}

impl SettingError {
    pub fn new(key: &'static str, message: impl std::fmt::Display) -> SettingError {
        SettingError { key, message: message.to_string() }
    }
}

/// Everything the library reports to its callers.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Gpu(#[from] gpu::GpuError),
    #[error(transparent)]
    Volume(#[from] volume::VolumeError),
    #[error(transparent)]
    Transfer(#[from] transfer::TransferError),
    #[error("{0}")]
    Settings(String),
    #[error("cannot write output: {0}")]
    Output(String),
    #[error("cannot read image: {0}")]
    Input(String),
    /// The `check` stage found the 2-d tree broken after this iteration.
    #[error("iteration {iteration}: the 2-d tree is broken: {problem}")]
    BrokenTree { iteration: u32, problem: String },
}

/// Writes `bytes` to `path` whole or not at all: a failure (a full disk, say) leaves what was
/// there before and no partial file.
pub fn write_whole(path: &std::path::Path, bytes: &[u8]) -> Result<(), Error> {
    let failed = |e: std::io::Error| Error::Output(format!("{}: {e}", path.display()));
    let mut partial = path.as_os_str().to_owned();
    partial.push(".partial");
    let partial = std::path::PathBuf::from(partial);
    if let Err(e) = std::fs::write(&partial, bytes) {
        let _ = std::fs::remove_file(&partial);
        return Err(failed(e));
    }
    std::fs::rename(&partial, path).map_err(|e| {
        let _ = std::fs::remove_file(&partial);
        failed(e)
    })
}
