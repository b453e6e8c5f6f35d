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

use super::composite::{self, Link};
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
    /// The GPU time of its whole render (raycast, readback), ms.
    pub gpu_ms: f64,
    /// Host time from the barrier every rank starts a render at to its image's end: after its
    /// share is sent, and on rank 0 after all shares are in (the frame's time), ms.
    pub image_ms: f64,
    /// Samples its rays took.
    pub samples: u64,
    /// Host time of binary swap's rounds (exchange and over; waiting for a slower partner
    /// included), ms.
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

/// The image of one rank's part after binary swap and the gather: the whole image on rank 0
/// (empty elsewhere), and the host ms of the rounds and of the gather, and the bytes sent.
fn exchange(world: &SimpleCommunicator, split: &Split, mut image: Vec<[f32; 4]>, eye: [f64; 3]) -> (Vec<[f32; 4]>, f64, f64, u64) {
    let (rank, size) = (world.rank() as u32, world.size() as u32);
    let pixels = image.len();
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
        world.process_at_rank(0).send(share);
        bytes_sent += share.len() as u64 * 4;
    }
    (whole, composite_ms, started.elapsed().as_secs_f64() * 1e3, bytes_sent)
}

/// Renders `source` split among the ranks of `world` (a power of two) through `tf` from
/// `camera`, each rank on `ctx`, `renders` times (all ranks start each render together; with
/// more than one the first is not measured, the times reported are the means of the others):
/// rank 0 gets the last image and every rank's report, the other ranks `None`.
pub fn render_sort_last(world: &SimpleCommunicator, ctx: &Context, source: &PartSource, tf: &TransferFunction, settings: &RenderSettings, camera: &Camera, renders: u32) -> Result<Option<SortLastImage>, Error> {
    let (rank, size) = (world.rank() as u32, world.size() as u32);
    let split = Split::new(source.dims(), size).map_err(Error::Settings);
    let split = all_ok(world, split)?;
    let part = all_ok(world, split.part(rank, Part::halo(settings.raycast.shading)).map_err(Error::Settings))?;
    // The whole volume's value ranges: the union of the parts' (one volume generated or cut a rank).
    let volume = all_ok(world, source.volume(&part))?;
    let local = [volume.value_range.0, volume.source_range.0, -volume.value_range.1, -volume.source_range.1];
    let mut lowest = [0.0f64; 4];
    world.all_reduce_into(&local[..], &mut lowest[..], SystemOperation::min());
    let ranges = ((lowest[0], -lowest[2]), (lowest[1], -lowest[3]));
    let mut renderer = all_ok(world, part_renderer(ctx, volume, part, ranges, tf, settings))?;
    let renders = renders.max(1);
    let measured = if renders > 1 { renders - 1 } else { 1 };
    let (mut raycast_ms, mut gpu_ms, mut image_ms, mut composite_ms, mut gather_ms, mut bytes_sent) = (0.0, 0.0, 0.0, 0.0, 0.0, 0u64);
    let (mut whole, mut voxels, mut samples) = (Vec::new(), 0, 0);
    for render in 0..renders {
        world.barrier();
        let started = Instant::now();
        let rendered = all_ok(world, render_part(&mut renderer, camera))?;
        (voxels, samples) = (rendered.voxels, rendered.samples);
        let (image, composite, gather, bytes) = exchange(world, &split, rendered.image, rendered.eye_voxel);
        whole = image;
        if renders == 1 || render > 0 {
            image_ms += started.elapsed().as_secs_f64() * 1e3 / measured as f64;
            raycast_ms += rendered.raycast_ms / measured as f64;
            gpu_ms += rendered.gpu_ms / measured as f64;
            composite_ms += composite / measured as f64;
            gather_ms += gather / measured as f64;
            bytes_sent = bytes;
        }
    }
    let root = world.process_at_rank(0);

    // Every rank's report to rank 0, as numbers.
    let mine = [part.min.map(f64::from), part.max.map(f64::from)].concat();
    let numbers: Vec<f64> = [mine, vec![voxels as f64, raycast_ms, samples as f64, composite_ms, gather_ms, bytes_sent as f64, ctx.validation_messages().len() as f64, gpu_ms, image_ms]].concat();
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
            gpu_ms: n[13],
            image_ms: n[14],
        })
        .collect();
    let background = settings.image.background.0.map(|c| c as f32);
    Ok(Some(SortLastImage { colour: composite::over_background(&whole, background), ranks }))
}

/// Round trips of each message size, after one unmeasured.
const SMALL_TRIPS: u32 = 200;
const LARGE_TRIPS: u32 = 10;

/// Measures the link between ranks 0 and 1 of `world` (every rank calls it; the others wait):
/// rank 0 gets it, every other rank and a world of one rank `None`.
pub fn measure_link(world: &SimpleCommunicator, bytes: usize) -> Option<Link> {
    let rank = world.rank();
    let mean_round_trip = |message: &mut [u8], trips: u32| -> f64 {
        let mut started = Instant::now();
        for trip in 0..=trips {
            if trip == 1 {
                started = Instant::now();
            }
            if rank == 0 {
                world.process_at_rank(1).send(&message[..]);
                world.process_at_rank(1).receive_into(&mut message[..]);
            } else {
                world.process_at_rank(0).receive_into(&mut message[..]);
                world.process_at_rank(0).send(&message[..]);
            }
        }
        started.elapsed().as_secs_f64() / trips as f64
    };
    let link = if world.size() >= 2 && rank <= 1 {
        let small = mean_round_trip(&mut [0u8; 8], SMALL_TRIPS);
        let mut large = vec![0u8; bytes.max(8)];
        let trip = mean_round_trip(&mut large, LARGE_TRIPS);
        Some(Link { latency_us: small / 2.0 * 1e6, gb_per_s: large.len() as f64 / (trip / 2.0) / 1e9, bytes: large.len() as u64 })
    } else {
        None
    };
    world.barrier();
    link.filter(|_| rank == 0)
}
