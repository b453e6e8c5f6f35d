//! Sort-last over MPI (the cargo feature `mpi`, the `mpi` crate over the system's MPI): one
//! renderer a process (rank), each with its own Vulkan device, renders its part of the k-d
//! split, the ranks composite by binary swap (one exchange with a partner a round), and rank 0
//! gathers the shares and writes the image. No rank holds more than its part and halo.

use std::time::Instant;

use mpi::collective::SystemOperation;
use mpi::point_to_point::send_receive_into;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

use crate::data::camera::Camera;
use crate::data::transfer::TransferFunction;
use crate::framed::part::Part;
use crate::framed::raycast::RenderSettings;
use crate::gpu::Context;
use crate::Error;

use super::composite;
use super::sort_last::{part_renderer, render_part, PartSource};
use super::split::Split;

/// What one rank did for one image.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RankReport {
    /// The rank (its part's index).
    pub rank: u32,
    /// Its part's box in the whole volume's voxels, [min, max].
    pub min: [u32; 3],
    /// See `min`.
    pub max: [u32; 3],
    /// Voxels its volume holds (box and halo).
    pub voxels: u64,
    /// The `raycast` stage's GPU time, ms.
    pub raycast_ms: f64,
    /// Samples its rays took.
    pub samples: u64,
    /// Host time of binary swap's rounds (exchange and over), ms.
    pub composite_ms: f64,
    /// Host time of sending its share to rank 0 (rank 0: receiving all), ms.
    pub gather_ms: f64,
    /// Bytes it sent over MPI, in binary swap and the gather.
    pub bytes_sent: u64,
    /// Messages its device's validation layer gave (where it runs under validation).
    pub validation_messages: u64,
}

/// The image sort-last made, on rank 0.
pub struct SortLastImage {
    /// Colour over the background and opacity, row by row.
    pub colour: Vec<[f32; 4]>,
    /// Every rank's report, by rank.
    pub ranks: Vec<RankReport>,
}

/// Whether every rank got here without an error: each rank's own error is returned where it
/// had one, the others learn that some rank failed (no rank waits for a failed one).
fn all_ok<T>(world: &SimpleCommunicator, result: Result<T, Error>) -> Result<T, Error> {
    let failed_here = result.is_err() as u32;
    let mut failed = 0u32;
    world.all_reduce_into(&failed_here, &mut failed, SystemOperation::sum());
    match result {
        Err(e) => Err(e),
        Ok(_) if failed > 0 => Err(Error::Settings(format!("{failed} of {} ranks failed (their errors are on their own output)", world.size()))),
        ok => ok,
    }
}

/// Renders `source` split among the ranks of `world` (a power of two) through `tf` from
/// `camera`, each rank on `ctx`: rank 0 gets the image and every rank's report, the other ranks
/// `None`.
pub fn render_sort_last(world: &SimpleCommunicator, ctx: &Context, source: &PartSource, tf: &TransferFunction, settings: &RenderSettings, camera: &Camera) -> Result<Option<SortLastImage>, Error> {
    let (rank, size) = (world.rank() as u32, world.size() as u32);
    let split = Split::new(source.dims(), size, crate::framed::bricks::BRICK_EDGE).map_err(Error::Settings);
    let split = all_ok(world, split)?;
    let part = all_ok(world, split.part(rank, Part::halo(settings.raycast.shading)).map_err(Error::Settings))?;
    // The whole volume's value ranges: the union of the parts' (one volume generated or cut a rank).
    let volume = all_ok(world, source.volume(&part))?;
    let local = [volume.value_range.0, volume.source_range.0, -volume.value_range.1, -volume.source_range.1];
    drop(volume);
    let mut lowest = [0.0f64; 4];
    world.all_reduce_into(&local[..], &mut lowest[..], SystemOperation::min());
    let ranges = ((lowest[0], -lowest[2]), (lowest[1], -lowest[3]));
    let rendered = all_ok(world, part_renderer(ctx, source, part, ranges, tf, settings).and_then(|mut renderer| render_part(&mut renderer, camera)))?;
    let mut image = rendered.image;
    let pixels = image.len();
    let eye = rendered.eye_voxel;

    let started = Instant::now();
    let mut bytes_sent = 0u64;
    for round in 0..split.rounds() {
        let partner = world.process_at_rank((rank ^ 1 << round) as i32);
        let (keep, send) = composite::swap(rank, round, pixels);
        let mut theirs = vec![[0.0f32; 4]; keep.len()];
        let outgoing: Vec<f32> = bytemuck::cast_slice(&image[send.clone()]).to_vec();
        send_receive_into(&outgoing[..], &partner, bytemuck::cast_slice_mut::<[f32; 4], f32>(&mut theirs[..]), &partner);
        bytes_sent += outgoing.len() as u64 * 4;
        composite::composite_into(&mut image[keep], &theirs, split.in_front(rank, round, eye));
    }
    let composite_ms = started.elapsed().as_secs_f64() * 1e3;

    let started = Instant::now();
    let root = world.process_at_rank(0);
    let held = composite::held_after(rank, split.rounds(), pixels);
    let mut whole = Vec::new();
    if rank == 0 {
        whole = vec![[0.0f32; 4]; pixels];
        whole[held.clone()].copy_from_slice(&image[held]);
        for other in 1..size {
            let range = composite::held_after(other, split.rounds(), pixels);
            world.process_at_rank(other as i32).receive_into(bytemuck::cast_slice_mut::<[f32; 4], f32>(&mut whole[range]));
        }
    } else {
        let share: &[f32] = bytemuck::cast_slice(&image[held]);
        root.send(share);
        bytes_sent += share.len() as u64 * 4;
    }
    let gather_ms = started.elapsed().as_secs_f64() * 1e3;

    // Every rank's report to rank 0, as numbers.
    let mine = [part.min.map(f64::from), part.max.map(f64::from)].concat();
    let numbers: Vec<f64> = [mine, vec![rendered.voxels as f64, rendered.raycast_ms, rendered.samples as f64, composite_ms, gather_ms, bytes_sent as f64, ctx.validation_messages().len() as f64]].concat();
    let width = numbers.len();
    if rank != 0 {
        root.gather_into(&numbers[..]);
        return Ok(None);
    }
    let mut all = vec![0.0f64; width * size as usize];
    root.gather_into_root(&numbers[..], &mut all[..]);
    let ranks = all
        .chunks_exact(width)
        .enumerate()
        .map(|(r, n)| RankReport {
            rank: r as u32,
            min: [n[0], n[1], n[2]].map(|v| v as u32),
            max: [n[3], n[4], n[5]].map(|v| v as u32),
            voxels: n[6] as u64,
            raycast_ms: n[7],
            samples: n[8] as u64,
            composite_ms: n[9],
            gather_ms: n[10],
            bytes_sent: n[11] as u64,
            validation_messages: n[12] as u64,
        })
        .collect();
    let background = settings.image.background.0.map(|c| c as f32);
    Ok(Some(SortLastImage { colour: composite::over_background(&whole, background), ranks }))
}
