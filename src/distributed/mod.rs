//! Rendering past one device: sort-last, framed. A volume's voxels are split among N
//! renderers by a k-d tree (`split`), each casts its rays through its own part only (the
//! march clipped to the part's box, `framed::part`), and the partial images are composited in
//! visibility order by binary swap (`composite`); `sort_last` renders a part and, for tests and
//! for one machine, every part in one process. `mpi` (the cargo feature `mpi`) runs one
//! renderer a process over MPI, its own Vulkan device each.

pub mod composite;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod sort_last;
pub mod split;
