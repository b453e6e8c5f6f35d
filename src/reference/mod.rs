//! CPU references of the GPU stages, fed the same inputs as the kernels. Integer stages
//! match exactly; float stages within the tolerance their tests state.

pub mod allocate;
pub mod check;
pub mod display;
pub mod gather;
pub mod gradients;
pub mod model_lines;
pub mod model_warps;
pub mod preintegrate;
pub mod raycast;
pub mod reconstruct;
pub mod reproject;
pub mod sample;
pub mod seed;
pub mod sort;
pub mod tree;
pub mod upscale;

pub use crate::data::camera::slab_test;
pub use raycast::{pcg_hash, raycast, sample_trilinear, ReferencePixel};
