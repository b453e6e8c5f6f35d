//! Rendering past one device. Sort-last, framed: a volume's voxels are split among N
//! renderers by a k-d tree (`split`), each casts its rays through its own part only (the
//! march clipped to the part's box, `framed::part`), and the partial images are composited in
//! visibility order by binary swap (`composite`); `sort_last` renders a part and, for tests and
//! for one machine, every part in one process. Sort-first, frameless (`sort_first`): the ranks
//! share the 2-d tree's leaves, each samples its own, rank 0 gathers the samples and shows the
//! image. `mpi` (the cargo feature `mpi`) runs one renderer a process over MPI, its own Vulkan
//! device each.

pub mod composite;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod sort_first;
pub mod sort_last;
pub mod split;
