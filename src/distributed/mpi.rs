//! Sort-last and sort-first over MPI (the cargo feature `mpi`, the `mpi` crate over the
//! system's MPI): one renderer a process (rank), each with its own Vulkan device. Sort-last:
//! each renders its part of the k-d split, the ranks composite by binary swap (one exchange
//! with a partner a round), and rank 0 gathers the shares and writes the image; no rank holds
//! more than its part and halo. Sort-first (`run_sort_first`): rank 0 sends its tree and cuts,
//! each rank samples its run of leaves, rank 0 gathers the samples and makes the image.

use std::time::Instant;

use mpi::collective::SystemOperation;
use mpi::point_to_point::send_receive_into;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

use crate::data::camera::Camera;
use crate::data::transfer::TransferFunction;
use crate::framed::part::Part;
use crate::framed::raycast::RenderSettings;
use crate::data::volume::Volume;
use crate::frameless::gather::ListedSample;
use crate::frameless::{FramelessRenderer, FramelessSettings};
use crate::gpu::{Context, StageTimes};
use crate::Error;

use super::composite::{self, Link};
use super::sort_first::{display_rank, message, sample_rank, Balance, Message};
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

/// What one rank did in a sort-first run: means over the iterations after the first.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SortFirstRank {
    /// The rank.
    pub rank: u32,
    /// Leaves it sampled, mean over the iterations.
    pub leaves: f64,
    /// Samples it stored an iteration.
    pub samples: f64,
    /// Its `sample` stage's GPU time, ms.
    pub sample_ms: f64,
    /// Host time of an iteration's messages here: rank 0's tree and cuts, the samples and the
    /// leaves' feedback to rank 0 (waiting for a slower rank included), ms.
    pub exchange_ms: f64,
    /// Bytes it sent over MPI an iteration: rank 0 its camera and message (the broadcast's
    /// payload once), the others their samples, leaves' feedback and sample time.
    pub bytes_sent: f64,
    /// Messages its device's validation layer gave (where it runs under validation).
    pub validation_messages: u64,
}

/// A sort-first run as rank 0 saw it.
pub struct SortFirstRun {
    /// Rank 0's renderer after the last iteration (its image is the displayed one).
    pub display: FramelessRenderer,
    /// Every rank's means, by rank.
    pub ranks: Vec<SortFirstRank>,
    /// Rank 0's image stages (`gather` to `split_merge`) per iteration, GPU ms: every iteration's.
    pub image_times: Vec<StageTimes>,
    /// Host time of each iteration on rank 0, from its message to its image, ms.
    pub iteration_ms: Vec<f64>,
    /// The cuts after the last iteration.
    pub cuts: Vec<u32>,
}

fn camera_words(c: &Camera) -> [f64; 10] {
    [c.eye.x, c.eye.y, c.eye.z, c.target.x, c.target.y, c.target.z, c.up.x, c.up.y, c.up.z, c.fov_y_degrees]
}

fn camera_of(w: &[f64; 10]) -> Camera {
    Camera { eye: glam::DVec3::new(w[0], w[1], w[2]), target: glam::DVec3::new(w[3], w[4], w[5]), up: glam::DVec3::new(w[6], w[7], w[8]), fov_y_degrees: w[9] }
}

/// Sort-first over the ranks of `world`: every rank renders `volume` (the whole of it) through
/// `tf` with `settings` on `ctx`, `iterations` iterations; rank 0 picks each iteration's camera
/// (`camera_at` of the iteration and the GPU seconds its iterations took, sent to every rank),
/// its tree and cuts go to every rank, each samples its run of leaves, rank 0 gathers the
/// samples and makes the image; the cuts move every `every` iterations. Rank 0 calls `done`
/// after each iteration (a progress bar) and gets the run, the other ranks `None`.
#[allow(clippy::too_many_arguments)]
pub fn run_sort_first(world: &SimpleCommunicator, ctx: &Context, volume: Volume, tf: &TransferFunction, settings: &FramelessSettings, iterations: u32, every: u32, camera_at: &dyn Fn(u32, f64) -> Camera, done: &mut dyn FnMut(u32)) -> Result<Option<SortFirstRun>, Error> {
    let (rank, size) = (world.rank() as u32, world.size() as u32);
    let leaves = settings.sampler.leaves;
    let mut balance = all_ok(world, Balance::new(size, leaves, every).map_err(Error::Settings))?;
    let mut renderer = all_ok(world, FramelessRenderer::new_shared(ctx, volume, tf, settings.clone()))?;
    let root = world.process_at_rank(0);
    let measured = iterations.saturating_sub(1).max(1) as f64;
    let (mut leaves_sum, mut samples_sum, mut sample_ms_sum, mut exchange_ms_sum, mut bytes_sum) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut image_times, mut iteration_ms) = (Vec::new(), Vec::new());
    let mut seconds = 0.0;
    for i in 0..iterations {
        let started = Instant::now();
        // Rank 0's camera, cuts and tree to every rank.
        let mut words = [0.0f64; 10];
        let mut bytes = vec![0u8; Message::bytes_for(size, leaves)];
        let made = if rank == 0 {
            words = camera_words(&camera_at(i, seconds));
            message(&renderer, &balance).map(|m| bytes = m.to_bytes())
        } else {
            Ok(())
        };
        all_ok(world, made)?;
        root.broadcast_into(&mut words[..]);
        root.broadcast_into(&mut bytes[..]);
        let mut exchange_ms = started.elapsed().as_secs_f64() * 1e3;
        let camera = camera_of(&words);
        let taken = Message::from_bytes(&bytes, size, leaves).map_err(Error::Settings).and_then(|m| {
            let leaves_here = (m.cuts[rank as usize + 1] - m.cuts[rank as usize]) as f64;
            sample_rank(&mut renderer, &balance, &m, rank, &camera).map(|t| (t, leaves_here))
        });
        let (taken, leaves_here) = all_ok(world, taken)?;

        // The samples, the leaves' feedback and the sample times to rank 0.
        let exchanged = Instant::now();
        let listed: &[u32] = bytemuck::cast_slice(&taken.listed);
        let count = listed.len() as i32;
        let sample_ms = taken.times.ms("sample");
        let mut sent = (listed.len() + 2 * taken.leaf_state.len()) * 4 + 4 + 8;
        let image = if rank == 0 {
            let mut counts = vec![0i32; size as usize];
            root.gather_into_root(&count, &mut counts[..]);
            let displs: Vec<i32> = counts.iter().scan(0, |at, &c| { let d = *at; *at += c; Some(d) }).collect();
            let mut all = vec![0u32; counts.iter().map(|&c| c as usize).sum()];
            root.gather_varcount_into_root(listed, &mut mpi::datatype::PartitionMut::new(&mut all[..], &counts[..], &displs[..]));
            let (mut state, mut samples) = (vec![0u32; leaves as usize], vec![0u32; leaves as usize]);
            root.reduce_into_root(&taken.leaf_state[..], &mut state[..], SystemOperation::max());
            root.reduce_into_root(&taken.leaf_samples[..], &mut samples[..], SystemOperation::sum());
            let mut times_ms = vec![0.0f64; size as usize];
            root.gather_into_root(&sample_ms, &mut times_ms[..]);
            // Rank 0 sends its camera and message (the broadcast's payload, counted once).
            sent = bytes.len() + std::mem::size_of_val(&words);
            exchange_ms += exchanged.elapsed().as_secs_f64() * 1e3;
            // Rank 0's own samples are in its deep buffer already: the others' after them.
            let others: Vec<ListedSample> = bytemuck::pod_collect_to_vec(bytemuck::cast_slice::<u32, u8>(&all[counts[0] as usize..]));
            let times = display_rank(&mut renderer, &others, &[&state], &[&samples]);
            balance.measured(&times_ms);
            times
        } else {
            root.gather_into(&count);
            root.gather_varcount_into(listed);
            root.reduce_into(&taken.leaf_state[..], SystemOperation::max());
            root.reduce_into(&taken.leaf_samples[..], SystemOperation::sum());
            root.gather_into(&sample_ms);
            exchange_ms += exchanged.elapsed().as_secs_f64() * 1e3;
            renderer.skip_image().map(|_| StageTimes::default())
        };
        let image = all_ok(world, image)?;
        if rank == 0 {
            seconds += (taken.times.total_ms() + image.total_ms()) / 1e3;
            iteration_ms.push(started.elapsed().as_secs_f64() * 1e3);
            image_times.push(image);
            done(i);
        }
        if iterations == 1 || i > 0 {
            leaves_sum += leaves_here;
            samples_sum += taken.listed.len() as f64;
            sample_ms_sum += sample_ms;
            exchange_ms_sum += exchange_ms;
            bytes_sum += sent as f64;
        }
    }
    let numbers = [leaves_sum / measured, samples_sum / measured, sample_ms_sum / measured, exchange_ms_sum / measured, bytes_sum / measured, ctx.validation_messages().len() as f64];
    if rank != 0 {
        root.gather_into(&numbers[..]);
        return Ok(None);
    }
    let mut all = vec![0.0f64; numbers.len() * size as usize];
    root.gather_into_root(&numbers[..], &mut all[..]);
    let ranks = all
        .chunks_exact(numbers.len())
        .enumerate()
        .map(|(r, n)| SortFirstRank { rank: r as u32, leaves: n[0], samples: n[1], sample_ms: n[2], exchange_ms: n[3], bytes_sent: n[4], validation_messages: n[5] as u64 })
        .collect();
    Ok(Some(SortFirstRun { display: renderer, ranks, image_times, iteration_ms, cuts: balance.cuts().to_vec() }))
}
