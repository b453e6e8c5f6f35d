//! The applications on top of the renderers, owning no algorithm: the viewer (`view`), the
//! evaluation suite (`bench`, one file an experiment), the counter gate and the soak.

pub mod bench;
pub mod counters;
pub mod soak;
pub mod strategy;
pub mod view;
