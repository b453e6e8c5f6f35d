//! frameless: adaptive frameless ray casting of volume data on a hand-written Vulkan
//! compute engine.
//!
//! Layers, bottom up (a module imports only those below it, or beside it in one layer):
//! - [`gpu`]: the engine, the only code that speaks `ash`;
//! - [`data`]: plain data, no GPU: volumes and their readers, the camera and its paths,
//!   transfer functions, and the settings, each scene key declared once;
//! - [`framed`]: the framed ray caster (the `raycast` stage, the volume on the device and its
//!   streaming, `FramedRenderer`);
//! - [`frameless`]: the frameless loop, `FramelessRenderer::iterate` top to bottom, one module
//!   a stage (`sample`, `reconstruct`, `assess`, `sort`, `condition`, `split_merge`, ...) and
//!   what they share (the deep buffer, the tree, the sample budget);
//! - [`distributed`]: past one device: sort-last framed rendering, a volume split among
//!   renderers and their images composited by binary swap (over MPI with the feature `mpi`);
//! - [`reference`](mod@reference): the CPU reference of each stage, which the tests hold the GPU to;
//! - [`measure`]: the subgroup probe, image quality metrics, statistics and plots;
//! - [`scene`]: a scene file and the command line's flags resolved into a renderer's settings;
//! - [`strategy`]: which method makes each displayed frame (`--strategy auto`: by a calibration
//!   table of the device);
//! - [`app`]: what sits on top and owns no algorithm: the viewer, the evaluation suite, the soak.

// `!(x > limit)` is deliberate throughout: it is also true for NaN, which these checks reject.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Every public item is documented; a new one without its documentation is warned about.
#![warn(missing_docs)]

#[cfg(feature = "apps")]
pub mod app;
pub mod data;
pub mod distributed;
pub mod framed;
pub mod frameless;
pub mod gpu;
pub mod measure;
pub mod reference;
pub mod scene;
pub mod strategy;
pub mod types;

/// SPIR-V of every `glsl/*.comp`, compiled by `build.rs`.
pub mod shaders {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
}

/// A setting that cannot be used: the scene key that holds it (`section.name`, also what the
/// command-line flag of the same name sets) and what is wrong with it.
#[derive(Debug, thiserror::Error)]
#[error("`{key}`: {message}")]
pub struct SettingError {
    /// The key, `section.name`.
    pub key: &'static str,
    /// What is wrong with its value.
    pub message: String,
}

impl SettingError {
    /// The error of `key` (`section.name`) with `message`.
    pub fn new(key: &'static str, message: impl std::fmt::Display) -> SettingError {
        SettingError { key, message: message.to_string() }
    }
}

/// Everything the library reports to its callers.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The device refused or failed (the engine's error).
    #[error(transparent)]
    Gpu(#[from] gpu::GpuError),
    /// A volume file that cannot be read or used.
    #[error(transparent)]
    Volume(#[from] data::volume::VolumeError),
    /// A transfer function that cannot be read or used.
    #[error(transparent)]
    Transfer(#[from] data::transfer::TransferError),
    /// Settings the renderer cannot run (the message names the key).
    #[error("{0}")]
    Settings(String),
    /// An output that cannot be written.
    #[error("cannot write output: {0}")]
    Output(String),
    /// An image that cannot be read.
    #[error("cannot read image: {0}")]
    Input(String),
    /// The `check` stage found the 2-d tree broken after this iteration.
    #[error("iteration {iteration}: the 2-d tree is broken: {problem}")]
    BrokenTree {
        /// The iteration after which the check ran.
        iteration: u32,
        /// The broken invariant, in words.
        problem: String,
    },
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
