//! `cpu_march`: the framed ray caster's march as a plain Rust CPU kernel, the ceiling that the
//! code lavapipe generates from glsl/shared/march.glsl is measured against (`frameless bench
//! --only ceiling`). The same rays as `raycast` (pixel centres, no jitter), the same lattice of
//! samples anchored at the eye, the same skip past empty macro cells (their words, as the
//! kernel reads them), the same 1-D table and early termination, in f32; the threads of the host
//! take bands of rows in turn, eight neighbouring rays of a row in lock step (`packet_body`,
//! compiled for AVX2 and FMA where the CPU has them, as lavapipe's code is), written lane by
//! lane for the compiler to vectorize. Written for the CPU rather than as the kernel is: the
//! voxels as stored (8, 16 or 32 bits) mapped to the transfer-function coordinate after the
//! trilinear mix (the mix is linear), the cell looked up every step.
//! Post-classified, unshaded, fixed steps only (what `CpuMarch::new` accepts).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use crate::framed::raycast::Table;
use crate::framed::render::FramedRenderer;
use crate::data::volume::VoxelData;
use crate::types::RaycastParams;

/// Rows a thread takes at a time.
const BAND_ROWS: usize = 8;
/// Rays marched in lock step: a row's eight neighbours, lavapipe's 8 lanes.
const LANES: usize = 8;

/// The march's inputs on the host, made once per renderer.
pub struct CpuMarch {
    dims: [usize; 3],
    /// The voxels as stored, x fastest.
    voxels: Stored,
    /// A stored voxel's transfer-function coordinate is `voxel x map[0] + map[1]`.
    map: [f32; 2],
    lut: Vec<[f32; 4]>,
    words: Vec<u32>,
}

/// One image the CPU kernel made.
pub struct CpuImage {
    /// Composited over the background; alpha the accumulated opacity.
    pub colour: Vec<[f32; 4]>,
    /// Samples taken, all rays.
    pub steps: u64,
}

impl CpuMarch {
    /// The march of `renderer`'s volume, table and macro cells; refused (naming the setting)
    /// for what the CPU kernel does not do.
    pub fn new(renderer: &FramedRenderer) -> Result<CpuMarch, String> {
        let settings = &renderer.settings().raycast;
        let variant = renderer.settings().variant();
        let refused = [
            (variant.shading, "raycast.shading"),
            (variant.preintegrated, "raycast.classification = preintegrated"),
            (variant.adaptive, "raycast.adaptive"),
            (settings.jitter > 0.0, "raycast.jitter"),
            (!variant.empty_space_skipping, "raycast.empty_space_skipping = false"),
        ];
        if let Some((_, what)) = refused.iter().find(|r| r.0) {
            return Err(format!("the CPU kernel marches post-classified, unshaded rays at fixed steps with empty-space skipping, without jitter: not {what}"));
        }
        let Table::Post(lut) = renderer.table() else { return Err("the CPU kernel classifies by the 1-D table".into()) };
        let volume = renderer.volume();
        let (offset, scale) = crate::framed::raycast::value_mapping(volume);
        let count = volume.dims.iter().map(|&d| d as usize).product::<usize>();
        let (voxels, unit) = match &volume.data {
            VoxelData::U8(v) => (Stored::U8((0..count).map(|i| v[i]).collect()), 1.0 / 255.0),
            VoxelData::U16(v) => (Stored::U16((0..count).map(|i| v[i]).collect()), 1.0 / 65535.0),
            VoxelData::F32(v) => (Stored::F32(v.clone()), 1.0),
        };
        let map = [(unit * scale) as f32, (-offset * scale) as f32];
        Ok(CpuMarch { dims: volume.dims.map(|d| d as usize), voxels, map, lut: lut.to_vec(), words: renderer.cell_words().to_vec() })
    }

    /// Marches every pixel of `params.image` on `threads` threads (at least one).
    pub fn image(&self, params: &RaycastParams, threads: usize) -> CpuImage {
        let (width, height) = (params.image[0] as usize, params.image[1] as usize);
        let mut colour = vec![[0.0f32; 4]; width * height];
        let steps = AtomicU64::new(0);
        let bands = Mutex::new(colour.chunks_mut(width * BAND_ROWS).enumerate());
        std::thread::scope(|scope| {
            for _ in 0..threads.max(1) {
                scope.spawn(|| {
                    let mut taken = 0u64;
                    loop {
                        let next = bands.lock().map(|mut b| b.next()).unwrap_or(None);
                        let Some((band, pixels)) = next else { break };
                        for (row, pixels) in pixels.chunks_mut(width).enumerate() {
                            let y = band * BAND_ROWS + row;
                            for (packet, out) in pixels.chunks_mut(LANES).enumerate() {
                                taken += self.packet(params, packet * LANES, y, out);
                            }
                        }
                    }
                    steps.fetch_add(taken, Ordering::Relaxed);
                });
            }
        });
        CpuImage { colour, steps: steps.into_inner() }
    }

    /// Eight rays of row `y` from column `x0` (`out`: up to eight pixels) in lock step, as a SIMD
    /// device runs them: each iteration every lane still marching takes its skip or its sample,
    /// the arithmetic written lane by lane over arrays for the compiler to vectorize (the loads
    /// are gathers). The samples taken, all lanes.
    #[inline(always)]
    fn packet_body<T: Copy + Into<f32>>(&self, voxels: &[T], params: &RaycastParams, x0: usize, y: usize, out: &mut [[f32; 4]]) -> u64 {
        let v3 = |v: [f32; 4]| [v[0], v[1], v[2]];
        let (width, height) = (params.image[0] as f32, params.image[1] as f32);
        let [f, r, u] = [v3(params.forward), v3(params.right), v3(params.up)];
        let origin = v3(params.eye_voxel);
        let dt = params.step_world;
        let inverse_dt = 1.0 / dt;
        let [cw, ch, cd, edge] = params.cell_dims.map(|c| c as usize);
        let cells = [cw, ch, cd];
        let edge_f = edge as f32;
        let last = self.lut.len() - 1;
        let last_f = last as f32;
        let (w, h) = (self.dims[0], self.dims[1]);
        let limits = self.dims.map(|d| d as i32 - 1);
        let mut dir = [[0.0f32; LANES]; 3];
        let mut inverse = [[0.0f32; LANES]; 3];
        let mut k = [0.0f32; LANES];
        let mut t_end = [0.0f32; LANES];
        let mut active = [false; LANES];
        for l in 0..LANES {
            let x = x0 + l.min(out.len() - 1);
            let ndc = [2.0 * (x as f32 + 0.5) / width - 1.0, 1.0 - 2.0 * (y as f32 + 0.5) / height];
            let d: [f32; 3] = std::array::from_fn(|a| f[a] + ndc[0] * r[a] + ndc[1] * u[a]);
            let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            for a in 0..3 {
                dir[a][l] = d[a] / length * params.world_to_voxel[a];
                inverse[a][l] = 1.0 / dir[a][l];
            }
            let ray = [dir[0][l], dir[1][l], dir[2][l]];
            let entered = slab(origin, ray, [0.0; 3], v3(params.dims)).filter(|&(_, far)| far >= 0.0);
            let skip = slab(origin, ray, v3(params.skip_box_min), v3(params.skip_box_max));
            if let (Some((near, far)), Some((skip_near, skip_far))) = (entered, skip) {
                k[l] = (near.max(skip_near).max(0.0) / dt - 0.5).ceil().max(0.0);
                t_end[l] = far.min(skip_far);
                active[l] = true;
            }
        }
        let mut rgb = [[0.0f32; LANES]; 3];
        let mut alpha = [0.0f32; LANES];
        let mut steps = [0u32; LANES];
        for _ in 0..params.max_steps {
            let mut t = [0.0f32; LANES];
            for l in 0..LANES {
                t[l] = (k[l] + 0.5) * dt;
                active[l] &= t[l] <= t_end[l];
            }
            if !active.iter().any(|&a| a) {
                break;
            }
            let mut p = [[0.0f32; LANES]; 3];
            let mut cell = [[0usize; LANES]; 3];
            for a in 0..3 {
                for l in 0..LANES {
                    p[a][l] = origin[a] + t[l] * dir[a][l];
                    cell[a][l] = ((p[a][l].max(0.0) as usize) / edge).min(cells[a] - 1);
                }
            }
            let mut reach = [0u32; LANES];
            for l in 0..LANES {
                reach[l] = if active[l] { self.words[(cell[2][l] * ch + cell[1][l]) * cw + cell[0][l]] } else { 0 };
            }
            // Lanes in an empty cell skip past the cube of 2 (reach - 1) + 1 cells around it,
            // its exit taken 2^-21 short as the kernel takes it.
            let mut sampling = [false; LANES];
            for l in 0..LANES {
                sampling[l] = active[l] && reach[l] == 0;
                if active[l] && reach[l] != 0 {
                    let radius = (reach[l] - 1) as f32;
                    let mut exit = f32::INFINITY;
                    for a in 0..3 {
                        let v = dir[a][l];
                        let face = if v > 0.0 { cell[a][l] as f32 + radius + 1.0 } else { cell[a][l] as f32 - radius };
                        if v != 0.0 {
                            exit = exit.min((face * edge_f - origin[a]) * inverse[a][l]);
                        }
                    }
                    k[l] = (k[l] + 1.0).max((exit * (1.0 - 1.0 / 2_097_152.0) * inverse_dt - 0.5).ceil());
                }
            }
            // The sampling lanes' trilinear coordinate, clamp-to-edge, voxel centres at i + 0.5.
            let mut i0 = [[0usize; LANES]; 3];
            let mut i1 = [[0usize; LANES]; 3];
            let mut fr = [[0.0f32; LANES]; 3];
            for a in 0..3 {
                for l in 0..LANES {
                    let q = p[a][l] - 0.5;
                    let base = q.floor();
                    fr[a][l] = q - base;
                    i0[a][l] = (base as i32).clamp(0, limits[a]) as usize;
                    i1[a][l] = (base as i32 + 1).clamp(0, limits[a]) as usize;
                }
            }
            let mut value = [0.0f32; LANES];
            for l in 0..LANES {
                if !sampling[l] {
                    continue;
                }
                let at = |x: usize, y: usize, z: usize| -> f32 { voxels[(z * h + y) * w + x].into() };
                let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
                let (x0, x1, y0, y1, z0, z1) = (i0[0][l], i1[0][l], i0[1][l], i1[1][l], i0[2][l], i1[2][l]);
                let c00 = lerp(at(x0, y0, z0), at(x1, y0, z0), fr[0][l]);
                let c10 = lerp(at(x0, y1, z0), at(x1, y1, z0), fr[0][l]);
                let c01 = lerp(at(x0, y0, z1), at(x1, y0, z1), fr[0][l]);
                let c11 = lerp(at(x0, y1, z1), at(x1, y1, z1), fr[0][l]);
                value[l] = lerp(lerp(c00, c10, fr[1][l]), lerp(c01, c11, fr[1][l]), fr[2][l]) * self.map[0] + self.map[1];
            }
            for l in 0..LANES {
                if !sampling[l] {
                    continue;
                }
                steps[l] += 1;
                let position = value[l].clamp(0.0, 1.0) * last_f;
                let e0 = (position as usize).min(last);
                let (a, b) = (self.lut[e0], self.lut[(e0 + 1).min(last)]);
                let s = position - e0 as f32;
                let opacity = a[3] + (b[3] - a[3]) * s;
                if opacity > 0.0 {
                    let weight = (1.0 - alpha[l]) * opacity;
                    for c in 0..3 {
                        rgb[c][l] += weight * (a[c] + (b[c] - a[c]) * s);
                    }
                    alpha[l] += weight;
                    if alpha[l] >= params.ert_threshold {
                        active[l] = false;
                    }
                }
                k[l] += 1.0;
            }
        }
        let background = v3(params.background);
        for (l, pixel) in out.iter_mut().enumerate() {
            *pixel = [rgb[0][l] + (1.0 - alpha[l]) * background[0], rgb[1][l] + (1.0 - alpha[l]) * background[1], rgb[2][l] + (1.0 - alpha[l]) * background[2], alpha[l]];
        }
        steps[..out.len()].iter().map(|&s| s as u64).sum()
    }

    /// `packet_body` compiled for AVX2 and FMA (what lavapipe's code runs on such a CPU).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn packet_avx2<T: Copy + Into<f32>>(&self, voxels: &[T], params: &RaycastParams, x0: usize, y: usize, out: &mut [[f32; 4]]) -> u64 {
        self.packet_body(voxels, params, x0, y, out)
    }

    /// Eight rays in lock step (`packet_body`), with AVX2 and FMA where the CPU has them.
    fn packet(&self, params: &RaycastParams, x0: usize, y: usize, out: &mut [[f32; 4]]) -> u64 {
        match &self.voxels {
            Stored::U8(v) => self.packet_of(v, params, x0, y, out),
            Stored::U16(v) => self.packet_of(v, params, x0, y, out),
            Stored::F32(v) => self.packet_of(v, params, x0, y, out),
        }
    }

    fn packet_of<T: Copy + Into<f32>>(&self, voxels: &[T], params: &RaycastParams, x0: usize, y: usize, out: &mut [[f32; 4]]) -> u64 {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features `packet_avx2` is compiled for (checked above).
            return unsafe { self.packet_avx2(voxels, params, x0, y, out) };
        }
        self.packet_body(voxels, params, x0, y, out)
    }
}

/// The voxels as the volume stores them (a third or a quarter of f32's memory and cache).
enum Stored {
    U8(Vec<u8>),
    U16(Vec<u16>),
    F32(Vec<f32>),
}

/// The ray's interval in the box [lo, hi] (`slab_test` in glsl/shared/raycast_common.glsl).
fn slab(origin: [f32; 3], dir: [f32; 3], lo: [f32; 3], hi: [f32; 3]) -> Option<(f32, f32)> {
    let (mut near, mut far) = (-3.0e38f32, 3.0e38f32);
    for a in 0..3 {
        if dir[a] == 0.0 {
            if origin[a] < lo[a] || origin[a] > hi[a] {
                return None;
            }
        } else {
            let (t0, t1) = ((lo[a] - origin[a]) / dir[a], (hi[a] - origin[a]) / dir[a]);
            near = near.max(t0.min(t1));
            far = far.min(t0.max(t1));
        }
    }
    (near <= far).then_some((near, far))
}
