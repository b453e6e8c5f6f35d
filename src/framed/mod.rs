//! The framed renderer: the `raycast` stage, the volume on the device (`gpu_volume`: its
//! voxels where the kernels read them and its macro cells; `bricks`: the words' layout), its
//! streaming (`stream`), the `preintegrate` stage (the pre-integrated table), the `upscale` stage, and `FramedRenderer` (`render`).

pub mod bricks;
pub mod gpu_volume;
pub mod preintegrate;
pub mod raycast;
pub mod render;
pub mod stream;
pub mod upscale;
