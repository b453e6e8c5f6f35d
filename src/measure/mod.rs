//! What the evaluation measures with: the subgroup probe (how a device lays out its
//! subgroups), image quality (PSNR, SSIM, FLIP), statistics, linear fits and SVG plots.

pub mod fit;
#[cfg(feature = "apps")]
pub mod plot;
pub mod quality;
pub mod stats;
pub mod subgroups;
