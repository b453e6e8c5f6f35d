//! The framed renderer: the `raycast` stage, the volume on the device (`gpu_volume`: its
//! voxels where the kernels read them and its macro cells; `bricks`: the words' layout), its
//! streaming (`stream`), the `preintegrate` stage (the pre-integrated table), the `upscale` stage, a part of a volume (`part`, sort-last), `FramedRenderer` (`render`), and the march as a plain CPU kernel
//! (`cpu_march`, what lavapipe's code is measured against).

pub mod bricks;
pub mod cpu_march;
pub mod gpu_volume;
pub mod part;
pub mod preintegrate;
pub mod raycast;
pub mod render;
pub mod stream;
pub mod upscale;
