//! `frameless export`: a volume (a procedural one, or any file the loaders read) written as
//! NIfTI-1, which the loader maps and streams where it is uncompressed.

use std::path::PathBuf;

use clap::Args;

use frameless::app::bench::{Progress, ProgressStyle};
use frameless::data::settings::VolumeSection;
use frameless::scene::Scene;

use crate::common::*;

#[derive(Args)]
pub(crate) struct ExportArgs {
    /// A scene file (TOML) whose volume is written; its other keys do not apply.
    #[arg(long)]
    scene: Option<PathBuf>,
    #[command(flatten, next_help_heading = "Volume")]
    volume: VolumeSection,
    /// The file to write: NAME.nii (uncompressed: mapped and streamed when read) or
    /// NAME.nii.gz. It appears whole or not at all.
    #[arg(long)]
    out: PathBuf,
}

pub(crate) fn export(args: &ExportArgs) -> anyhow::Result<()> {
    let scene = scene_of(&args.scene, &Scene { volume: args.volume.clone(), ..Scene::default() })?;
    // The voxels as the file or the generator has them: not turned by a stated orientation,
    // which the file written states again.
    let volume = scene.volume.load()?;
    for warning in &volume.warnings {
        eprintln!("warning: {warning}");
    }
    let bytes = volume.data.len() as u64 * volume.data.bytes_per_voxel();
    // A tick for every 64 MiB written.
    let mut progress = Progress::new(ProgressStyle::for_stderr(), "frameless export", bytes.div_ceil(64 << 20).max(1));
    frameless::data::volume::write_nifti(&volume, &args.out, |_| progress.tick())?;
    progress.finish();
    let [x, y, z] = volume.dims;
    say!("wrote {} ({x}x{y}x{z}, {} bytes of voxels{})", args.out.display(), bytes, if volume.directions.is_some() { ", its orientation stated" } else { "" });
    Ok(())
}
