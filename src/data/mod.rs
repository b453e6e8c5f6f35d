//! Plain data, no GPU: volumes and their readers, the camera and its paths, transfer
//! functions, and every setting (each scene key declared once in `settings::sections`).

pub mod camera;
pub mod settings;
pub mod transfer;
pub mod volume;
