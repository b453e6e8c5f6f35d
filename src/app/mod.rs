//! The applications on top of the renderers, owning no algorithm: the viewer (`view`), the
//! evaluation suite (`bench`, one file an experiment) and the soak.

pub mod bench;
pub mod soak;
pub mod view;
