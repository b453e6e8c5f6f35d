//! Compositing the parts' images (sort-last): the over operator on premultiplied RGBA, binary
//! swap's schedule (which pixels a part keeps and sends in each round), binary swap run in one
//! process, and its reference, every image composited in visibility order in f64. No GPU, no
//! MPI: the MPI transport (`distributed::mpi`) runs the same rounds between processes.

use std::ops::Range;

use super::split::Split;

/// `front` over `back`, both premultiplied (colour times opacity, opacity): what the march
/// composites sample by sample, here image over image.
pub fn over(front: [f32; 4], back: [f32; 4]) -> [f32; 4] {
    let clear = 1.0 - front[3];
    [0, 1, 2, 3].map(|c| front[c] + clear * back[c])
}

/// Composites `theirs` into `mine` pixel by pixel, `mine` in front where `mine_in_front`.
pub fn composite_into(mine: &mut [[f32; 4]], theirs: &[[f32; 4]], mine_in_front: bool) {
    for (m, t) in mine.iter_mut().zip(theirs) {
        *m = if mine_in_front { over(*m, *t) } else { over(*t, *m) };
    }
}

/// Round `round` of binary swap for part `index` over an image of `pixels` pixels (row by
/// row): the pixels it keeps and composites, and those it sends to its partner `index ^ 1 <<
/// round`, who keeps them. Each round halves what a part holds: the low half to the part whose
/// bit `round` is 0.
pub fn swap(index: u32, round: u32, pixels: usize) -> (Range<usize>, Range<usize>) {
    let held = held_after(index, round, pixels);
    let mid = held.start + held.len() / 2;
    if index >> round & 1 == 0 { (held.start..mid, mid..held.end) } else { (mid..held.end, held.start..mid) }
}

/// The pixels part `index` holds after `rounds` rounds of binary swap (all of them before the
/// first): after the last, its share of the composited image, which it sends to the part that
/// writes the image.
pub fn held_after(index: u32, rounds: u32, pixels: usize) -> Range<usize> {
    let mut held = 0..pixels;
    for round in 0..rounds {
        let mid = held.start + held.len() / 2;
        held = if index >> round & 1 == 0 { held.start..mid } else { mid..held.end };
    }
    held
}

/// The colour of premultiplied `image` over `background` with its opacity kept, as the march's
/// end writes a whole volume's pixel.
pub fn over_background(image: &[[f32; 4]], background: [f32; 3]) -> Vec<[f32; 4]> {
    image.iter().map(|p| [p[0] + (1.0 - p[3]) * background[0], p[1] + (1.0 - p[3]) * background[1], p[2] + (1.0 - p[3]) * background[2], p[3]]).collect()
}

/// A link between two renderers: measured between ranks 0 and 1 by ping-pong
/// (`distributed::mpi::measure_link`: the one-way latency of an 8-byte message, half the mean
/// round trip, and the bandwidth of a message of `bytes`), or given (`bytes` 0).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Link {
    /// One-way latency of an 8-byte message, µs.
    pub latency_us: f64,
    /// One-way bandwidth, GB/s.
    pub gb_per_s: f64,
    /// The message the bandwidth was measured with, bytes (0: assumed).
    pub bytes: u64,
}

impl Link {
    /// ms to send one message of `bytes`.
    pub fn ms(&self, bytes: f64) -> f64 {
        self.latency_us * 1e-3 + bytes / (self.gb_per_s * 1e9) * 1e3
    }
}

/// Bytes a pixel of a part's image takes on the link (premultiplied RGBA, f32).
pub const PIXEL_BYTES: u64 = 16;

/// What binary swap and the gather of an image of `pixels` among `parts` renderers cost over
/// `link`, ms, by the schedule `swap` and `held_after` give (each round one message each way
/// at once, then the over operator at `over_ns` a pixel on what is kept; the gather's messages
/// one after another at the part that writes the image): (compositing, gather).
pub fn predicted_ms(pixels: usize, parts: u32, link: &Link, over_ns: f64) -> (f64, f64) {
    if parts < 2 {
        return (0.0, 0.0);
    }
    let rounds = parts.trailing_zeros();
    let compositing = (0..rounds)
        .map(|round| {
            let (keep, send) = swap(0, round, pixels);
            link.ms((send.len() as u64 * PIXEL_BYTES) as f64) + keep.len() as f64 * over_ns * 1e-6
        })
        .sum();
    let gather = (1..parts).map(|part| link.ms((held_after(part, rounds, pixels).len() as u64 * PIXEL_BYTES) as f64)).sum();
    (compositing, gather)
}

/// Binary swap of the parts' premultiplied images (part i's at `images[i]`) in one process,
/// the exchange in memory: the rounds the MPI transport runs between processes, then the
/// shares gathered. The eye in the whole volume's voxels orders each round's pair.
pub fn binary_swap(split: &Split, mut images: Vec<Vec<[f32; 4]>>, eye_voxel: [f64; 3]) -> Vec<[f32; 4]> {
    let pixels = images.first().map_or(0, Vec::len);
    for round in 0..split.rounds() {
        let before = images.clone();
        for (index, image) in images.iter_mut().enumerate() {
            let index = index as u32;
            let (keep, _) = swap(index, round, pixels);
            let theirs = &before[(index ^ 1 << round) as usize][keep.clone()];
            composite_into(&mut image[keep], theirs, split.in_front(index, round, eye_voxel));
        }
    }
    let mut out = vec![[0.0f32; 4]; pixels];
    for (index, image) in images.iter().enumerate() {
        let held = held_after(index as u32, split.rounds(), pixels);
        out[held.clone()].copy_from_slice(&image[held]);
    }
    out
}

/// The reference of `binary_swap`: every image composited front to back in `order`, in f64.
pub fn in_order(images: &[Vec<[f32; 4]>], order: &[u32]) -> Vec<[f64; 4]> {
    let pixels = images.first().map_or(0, Vec::len);
    let mut out = vec![[0.0f64; 4]; pixels];
    for &part in order {
        for (o, p) in out.iter_mut().zip(&images[part as usize]) {
            let clear = 1.0 - o[3];
            for c in 0..4 {
                o[c] += clear * p[c] as f64;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seeded(seed: u32) -> impl FnMut() -> f32 {
        let mut state = seed;
        move || {
            state = state.wrapping_mul(747796405).wrapping_add(2891336453);
            (state >> 8) as f32 / (1u32 << 24) as f32
        }
    }

    #[test]
    fn the_rounds_hand_each_part_a_share_and_pairs_agree() {
        for (parts, pixels) in [(2u32, 11usize), (4, 37), (8, 64), (16, 5)] {
            let rounds = parts.trailing_zeros();
            let mut covered = vec![0; pixels];
            for index in 0..parts {
                held_after(index, rounds, pixels).for_each(|p| covered[p] += 1);
                for round in 0..rounds {
                    let (keep, send) = swap(index, round, pixels);
                    let (their_keep, their_send) = swap(index ^ 1 << round, round, pixels);
                    assert_eq!((keep.clone(), send.clone()), (their_send, their_keep), "{parts} parts, part {index}, round {round}");
                    assert_eq!(keep.len() + send.len(), held_after(index, round, pixels).len());
                }
            }
            assert!(covered.iter().all(|&c| c == 1), "{parts} parts: every pixel held once after the last round");
        }
    }

    #[test]
    fn the_predicted_exchange_follows_the_schedule() {
        let link = Link { latency_us: 10.0, gb_per_s: 1.0, bytes: 0 };
        // 4 parts, 1000 pixels: rounds send 500 and 250 pixels, the gather three shares of 250.
        let (compositing, gather) = predicted_ms(1000, 4, &link, 2.0);
        let ms = |pixels: f64| 0.01 + pixels * 16.0 / 1e9 * 1e3;
        assert!((compositing - (ms(500.0) + ms(250.0) + (500.0 + 250.0) * 2e-6)).abs() < 1e-12, "{compositing}");
        assert!((gather - 3.0 * ms(250.0)).abs() < 1e-12, "{gather}");
        assert_eq!(predicted_ms(1000, 1, &link, 2.0), (0.0, 0.0));
    }

    #[test]
    fn binary_swap_matches_compositing_in_visibility_order() {
        let split = Split::new([64, 48, 40], 8).unwrap();
        let mut next = seeded(7);
        let images: Vec<Vec<[f32; 4]>> = (0..8)
            .map(|_| {
                (0..50)
                    .map(|_| {
                        let a = next();
                        [next() * a, next() * a, next() * a, a]
                    })
                    .collect()
            })
            .collect();
        for eye in [[-30.0, 20.0, 10.0], [100.0, -5.0, 60.0], [32.0, 24.0, 20.0], [10.0, 40.0, -80.0]] {
            let swapped = binary_swap(&split, images.clone(), eye);
            let reference = in_order(&images, &split.visibility_order(eye));
            for (s, r) in swapped.iter().zip(&reference) {
                for c in 0..4 {
                    assert!((s[c] as f64 - r[c]).abs() < 1e-6, "eye {eye:?}: {s:?} against {r:?}");
                }
            }
        }
    }
}
