//! Reference of the `raycast` stage, in f64, fed the same inputs as the kernel.
//! `raycast` mirrors `glsl/raycast.comp` without empty-space skipping (which must not
//! change the image), so agreement also checks that the skipping is exact; with adaptive steps
//! it takes the steps the macro cells' words allow, as the kernel does.

use crate::data::camera::slab_test;
use glam::DVec3;

use crate::framed::raycast::{Steps, Table};
use crate::types::RaycastParams;
use crate::data::volume::Volume;

/// The kernel's PCG hash, bit for bit.
pub fn pcg_hash(v: u32) -> u32 {
    let state = v.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

fn hash_unit(v: u32) -> f64 {
    (pcg_hash(v) >> 8) as f64 / 16_777_216.0
}


/// Trilinear value at voxel-space `p`, clamp-to-edge, voxel centres at i + 0.5.
pub fn sample_trilinear(volume: &Volume, p: DVec3) -> f64 {
    let q = p - DVec3::splat(0.5);
    let base = q.floor();
    let f = q - base;
    let dims = volume.dims.map(|d| d as i64);
    let clamp = |v: f64, axis: usize| (v as i64).clamp(0, dims[axis] - 1) as u32;
    let i0 = [clamp(base.x, 0), clamp(base.y, 1), clamp(base.z, 2)];
    let i1 = [clamp(base.x + 1.0, 0), clamp(base.y + 1.0, 1), clamp(base.z + 1.0, 2)];
    let at = |x: u32, y: u32, z: u32| volume.data.value(volume.index(x, y, z));
    let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
    let c00 = lerp(at(i0[0], i0[1], i0[2]), at(i1[0], i0[1], i0[2]), f.x);
    let c10 = lerp(at(i0[0], i1[1], i0[2]), at(i1[0], i1[1], i0[2]), f.x);
    let c01 = lerp(at(i0[0], i0[1], i1[2]), at(i1[0], i0[1], i1[2]), f.x);
    let c11 = lerp(at(i0[0], i1[1], i1[2]), at(i1[0], i1[1], i1[2]), f.x);
    lerp(lerp(c00, c10, f.y), lerp(c01, c11, f.y), f.z)
}

/// The table position of `value` (in [0, last]), and the entry below it and the one after.
fn position(params: &RaycastParams, value: f64, last: usize) -> (f64, usize, usize) {
    let x = ((value - params.value_offset as f64) * params.value_scale as f64).clamp(0.0, 1.0);
    let position = x * last as f64;
    let i0 = (position as usize).min(last);
    (position, i0, (i0 + 1).min(last))
}

fn transfer(params: &RaycastParams, lut: &[[f32; 4]], value: f64) -> [f64; 4] {
    let (position, i0, i1) = self::position(params, value, lut.len() - 1);
    let t = position - i0 as f64;
    std::array::from_fn(|c| lut[i0][c] as f64 + (lut[i1][c] as f64 - lut[i0][c] as f64) * t)
}

/// The pre-integrated table's entry for a step from `front` to `back` (colour premultiplied),
/// bilinear between entries as `lut_segment` (glsl/shared/lut.glsl).
fn transfer_segment(params: &RaycastParams, table: &[[f32; 4]], side: usize, front: f64, back: f64) -> [f64; 4] {
    let (f, f0, f1) = position(params, front, side - 1);
    let (b, b0, b1) = position(params, back, side - 1);
    let (s, t) = (f - f0 as f64, b - b0 as f64);
    let at = |i: usize, j: usize, c: usize| table[i * side + j][c] as f64;
    std::array::from_fn(|c| {
        let near = at(f0, b0, c) + (at(f0, b1, c) - at(f0, b0, c)) * t;
        let far = at(f1, b0, c) + (at(f1, b1, c) - at(f1, b0, c)) * t;
        near + (far - near) * s
    })
}

fn shade(params: &RaycastParams, volume: &Volume, rgb: DVec3, p: DVec3, view: DVec3) -> DVec3 {
    let axis = [DVec3::X, DVec3::Y, DVec3::Z];
    let g = DVec3::from_array(axis.map(|a| sample_trilinear(volume, p + a) - sample_trilinear(volume, p - a)));
    let w2v = DVec3::new(params.world_to_voxel[0] as f64, params.world_to_voxel[1] as f64, params.world_to_voxel[2] as f64);
    let g_world = 0.5 * g * w2v;
    let len = g_world.length();
    if !(len > 1e-6) {
        return rgb;
    }
    let lambert = (g_world / len).dot(view).abs();
    (rgb * (0.3 + 0.7 * lambert) + DVec3::splat(0.2 * lambert.powf(20.0))).clamp(DVec3::ZERO, DVec3::ONE)
}

/// One pixel's result: composited RGBA, whether the ray hit the box, and the opacity-weighted
/// distance of its matter from the eye (world units; negative where it met none).
#[derive(Clone, Copy, Debug)]
pub struct ReferencePixel {
    /// Composited RGBA.
    pub colour: [f64; 4],
    /// Whether the ray hit the volume's box.
    pub hit: bool,
    /// The opacity-weighted distance of its matter from the eye (negative: none).
    pub distance: f64,
}

/// Ray casts every pixel of `params.image` in f64 (pixel centres plus the kernel's jitter).
pub fn raycast(params: &RaycastParams, volume: &Volume, lut: Table<'_>, steps: Steps<'_>, shading: bool) -> Vec<ReferencePixel> {
    let (width, height) = (params.image[0], params.image[1]);
    let mut out = Vec::with_capacity((width * height) as usize);
    for y in 0..height {
        for x in 0..width {
            let index = y * width + x;
            let mut offset = [0.5, 0.5];
            if params.jitter > 0.0 {
                let h = index.wrapping_mul(2).wrapping_add(params.jitter_seed.wrapping_mul(0x9E37_79B9));
                offset[0] += params.jitter as f64 * (2.0 * hash_unit(h) - 1.0);
                offset[1] += params.jitter as f64 * (2.0 * hash_unit(h.wrapping_add(1)) - 1.0);
            }
            out.push(ray(params, volume, lut, steps, shading, [x as f64 + offset[0], y as f64 + offset[1]]));
        }
    }
    out
}

/// One ray through image position `position` (pixels from the top-left corner), as
/// `march_ray` in glsl/shared/march.glsl: each sample classified through the 1-D table, or
/// (pre-integrated) each step from the sample before, the first step from where the ray enters
/// the box (the kernel reads the front a step back after a skip: the sample this march takes
/// there). With adaptive steps each step from a sample in a non-empty macro cell spans a power
/// of two up to the cell's stride, ending at the first lattice point past the cell at the
/// latest (`next_sample`); a
/// post-classified sample stands for its step on (opacity 1 - (1 - a)^span), a pre-integrated
/// step for the segment from the sample before.
pub fn ray(params: &RaycastParams, volume: &Volume, lut: Table<'_>, steps: Steps<'_>, shading: bool, position: [f64; 2]) -> ReferencePixel {
    let v3 = |v: [f32; 4]| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
    let (width, height) = (params.image[0], params.image[1]);
    let dims = v3(params.dims);
    let w2v = v3(params.world_to_voxel);
    let origin = v3(params.eye_voxel);
    let background = v3(params.background);
    let dt = params.step_world as f64;
    let ndc_x = 2.0 * position[0] / width as f64 - 1.0;
    let ndc_y = 1.0 - 2.0 * position[1] / height as f64;
    let dir_world = (v3(params.forward) + ndc_x * v3(params.right) + ndc_y * v3(params.up)).normalize();
    let dir = dir_world * w2v;
    let mut rgb = DVec3::ZERO;
    let mut alpha = 0.0;
    let mut t_sum = 0.0;
    let hit = match slab_test(origin, dir, DVec3::ZERO, dims) {
        Some((near, far)) if far >= 0.0 => {
            // A part of a volume (sort-last, `part_eye.w` 1): only the lattice points in its
            // box, its t from the whole volume's eye; its first index past the box ends it.
            let (t_begin, k_stop) = if params.part_eye[3] != 0.0 {
                let (eye, max, shared) = (v3(params.part_eye), v3(params.part_max), params.part_max[3] as u32);
                // A ray in the plane of a face shared with the part beyond is that part's.
                let in_face = (0..3).any(|a| dir[a] == 0.0 && eye[a] >= max[a] && shared >> a & 1 == 1);
                match slab_test(eye, dir, v3(params.part_min), max) {
                    Some((part_near, part_far)) if part_far >= 0.0 && !in_face => (part_near.max(0.0), (part_far / dt - 0.5).ceil()),
                    _ => (0.0, 0.0),
                }
            } else {
                (near.max(0.0), f64::INFINITY)
            };
            let mut k = (t_begin / dt - 0.5).ceil().max(0.0);
            // The last sample's value and lattice index (pre-integrated: the next step's front).
            let mut front_value: Option<(f64, f64)> = None;
            let side = lut.side();
            for _ in 0..params.max_steps {
                let t = (k + 0.5) * dt;
                if t > far || k >= k_stop {
                    break;
                }
                let p = origin + t * dir;
                let k_next = next_sample(params, steps, origin, dir, p, k);
                let value = sample_trilinear(volume, p);
                let s = match lut {
                    Table::Post(lut) => {
                        let s = transfer(params, lut, value);
                        let span = k_next - k;
                        [s[0], s[1], s[2], if span != 1.0 { 1.0 - (1.0 - s[3]).max(0.0).powf(span) } else { s[3] }]
                    }
                    Table::Preintegrated(table) => {
                        // The first step begins where the ray enters the box, a shorter step
                        // whose opacity is 1 - (1 - a)^(length / step), as a longer one's.
                        let t_front = (t - dt).max(t_begin);
                        let (front, share) = match front_value {
                            Some((front, k_last)) => (front, k - k_last),
                            None => (sample_trilinear(volume, origin + t_front * dir), if t_front > t - dt { (t - t_front) / dt } else { 1.0 }),
                        };
                        front_value = Some((value, k));
                        let s = transfer_segment(params, table, side, front, value);
                        let colour = if s[3] > 0.0 { [s[0] / s[3], s[1] / s[3], s[2] / s[3]] } else { [0.0; 3] };
                        [colour[0], colour[1], colour[2], 1.0 - (1.0 - s[3]).powf(share)]
                    }
                };
                if s[3] > 0.0 {
                    let mut colour = DVec3::new(s[0], s[1], s[2]);
                    if shading {
                        colour = shade(params, volume, colour, p, -dir_world);
                    }
                    let weight = (1.0 - alpha) * s[3];
                    rgb += weight * colour;
                    alpha += weight;
                    t_sum += weight * t;
                    if alpha >= params.ert_threshold as f64 {
                        break;
                    }
                }
                k = k_next;
            }
            true
        }
        _ => false,
    };
    let c = rgb + (1.0 - alpha) * background;
    let distance = if alpha > 0.0 { t_sum / alpha } else { -1.0 };
    ReferencePixel { colour: [c.x, c.y, c.z, alpha], hit, distance }
}

/// The lattice index of the sample after the one at index `k`, at `p`: the next, or with
/// adaptive steps in a non-empty macro cell a power of two on: the cell's stride, or the longest
/// that does not pass the first lattice point beyond the cell (`k_next` in
/// glsl/shared/march.glsl, the cell's exit exact here).
fn next_sample(params: &RaycastParams, steps: Steps<'_>, origin: DVec3, dir: DVec3, p: DVec3, k: f64) -> f64 {
    use crate::shaders::interface::{CELL_REACH_MASK, CELL_STRIDE_SHIFT};
    let Steps::Adaptive(words) = steps else { return k + 1.0 };
    let edge = params.cell_dims[3] as f64;
    let cell: [f64; 3] = std::array::from_fn(|i| ((p[i].max(0.0).floor() / edge).floor()).min(params.cell_dims[i] as f64 - 1.0));
    let index = ((cell[2] as usize * params.cell_dims[1] as usize) + cell[1] as usize) * params.cell_dims[0] as usize + cell[0] as usize;
    let word = words[index];
    if word & CELL_REACH_MASK != 0 {
        return k + 1.0;
    }
    let exit = (0..3)
        .map(|i| match dir[i] {
            d if d > 0.0 => ((cell[i] + 1.0) * edge - origin[i]) / d,
            d if d < 0.0 => (cell[i] * edge - origin[i]) / d,
            _ => f64::INFINITY,
        })
        .fold(f64::INFINITY, f64::min);
    let to_exit = ((exit / params.step_world as f64 - 0.5).ceil() - k).max(1.0) as u32;
    k + (1u32 << (word >> CELL_STRIDE_SHIFT).min(to_exit.ilog2())) as f64
}
