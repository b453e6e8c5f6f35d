//! What the evaluation measures with: the subgroup probe (how a device lays out its
//! subgroups), image quality (PSNR, SSIM, FLIP), statistics and SVG plots.

#[cfg(feature = "apps")]
pub mod plot;
pub mod quality;
pub mod stats;
pub mod subgroups;
