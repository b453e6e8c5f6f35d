//! Deterministic stand-ins for the thesis' three data sets, generated at any size:
//! `bucky` (a C60-like density), `jet` (a turbulent plume) and `chameleon` (a large
//! CT-like body with thin dense shells, a permeable interior and fine detail).

use super::{Volume, VolumeError, VoxelData};

/// The procedural volumes' names.
pub const PROCEDURAL_NAMES: [&str; 3] = ["bucky", "jet", "chameleon"];

/// Generates `name` at its native size, or with its longest side scaled to `longest_side`.
pub fn procedural(name: &str, longest_side: Option<u32>) -> Result<Volume, VolumeError> {
    let (dims, _) = procedural_layout(name, longest_side)?;
    procedural_box(name, longest_side, [0; 3], dims)
}

/// The box of `dims` voxels from voxel `origin` of `name` (as `procedural` makes it), generated
/// alone: what one part of a volume split among renderers holds (sort-last). Its value range
/// is the box's own.
pub fn procedural_box(name: &str, longest_side: Option<u32>, origin: [u32; 3], dims: [u32; 3]) -> Result<Volume, VolumeError> {
    let (whole, _) = procedural_layout(name, longest_side)?;
    if (0..3).any(|a| dims[a] == 0 || origin[a] as u64 + dims[a] as u64 > whole[a] as u64) {
        return Err(VolumeError::Invalid(format!("box {dims:?} at {origin:?} leaves {name}'s {whole:?} voxels")));
    }
    let label = match longest_side {
        Some(n) => format!("{name}@{n}"),
        None => name.to_string(),
    };
    let data = match name {
        "bucky" => VoxelData::U8(generate(whole, origin, dims, bucky_density(), |v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).into()),
        "jet" => VoxelData::U8(generate(whole, origin, dims, jet_density, |v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).into()),
        _ => VoxelData::U16(generate(whole, origin, dims, chameleon_density, |v| (v.clamp(0.0, 1.0) * 4095.0).round() as u16).into()),
    };
    Volume::new(&label, dims, [1.0; 3], data, |v| v)
}

/// Grid size and bytes per voxel of a procedural volume, known before it is generated.
pub fn procedural_layout(name: &str, longest_side: Option<u32>) -> Result<([u32; 3], u64), VolumeError> {
    let (native, bytes): ([u32; 3], u64) = match name {
        "bucky" => ([32, 32, 32], 1),
        "jet" => ([720, 320, 320], 1),
        "chameleon" => ([1024, 1024, 1080], 2),
        _ => return Err(VolumeError::Unknown(name.into())),
    };
    let dims = match longest_side {
        None => native,
        Some(n) => {
            let longest = *native.iter().max().unwrap_or(&1) as f64;
            native.map(|d| ((d as f64 * n as f64 / longest).round() as u32).max(1))
        }
    };
    Ok((dims, bytes))
}

/// Evaluates `density` at every voxel centre of the box of `dims` voxels from `origin` in a
/// volume of `whole` voxels, in the whole's coordinates normalised to [-1, 1] per axis, on all
/// cores (z slabs per thread). Large volumes show a progress bar on a terminal.
fn generate<T: Copy + Default + Send>(whole: [u32; 3], origin: [u32; 3], dims: [u32; 3], density: impl Fn([f64; 3]) -> f64 + Sync, store: impl Fn(f64) -> T + Sync) -> Vec<T> {
    use std::io::IsTerminal;
    use std::sync::atomic::{AtomicUsize, Ordering};

    let [w, h, d] = dims.map(|v| v as usize);
    let [ww, wh, wd] = whole.map(|v| v as f64);
    let [ox, oy, oz] = origin.map(|v| v as usize);
    let mut out = vec![T::default(); w * h * d];
    let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1).min(d.max(1));
    let slab = d.div_ceil(threads) * w * h;
    let slices_done = AtomicUsize::new(0);
    let show_progress = w * h * d >= 8 << 20 && std::io::stderr().is_terminal();
    std::thread::scope(|scope| {
        for (chunk_index, chunk) in out.chunks_mut(slab.max(1)).enumerate() {
            let density = &density;
            let store = &store;
            let slices_done = &slices_done;
            scope.spawn(move || {
                let z0 = chunk_index * slab / (w * h);
                for (slice, plane) in chunk.chunks_mut(w * h).enumerate() {
                    let z = z0 + slice;
                    for (i, voxel) in plane.iter_mut().enumerate() {
                        let (x, y) = (i % w, i / w);
                        let p = [
                            2.0 * ((x + ox) as f64 + 0.5) / ww - 1.0,
                            2.0 * ((y + oy) as f64 + 0.5) / wh - 1.0,
                            2.0 * ((z + oz) as f64 + 0.5) / wd - 1.0,
                        ];
                        *voxel = store(density(p));
                    }
                    slices_done.fetch_add(1, Ordering::Relaxed);
                }
            });
        }
        if show_progress {
            scope.spawn(|| loop {
                let done = slices_done.load(Ordering::Relaxed);
                let filled = done * 40 / d;
                eprint!("\rgenerating {w}x{h}x{d} [{}{}] {:3}%", "#".repeat(filled), " ".repeat(40 - filled), done * 100 / d);
                if done >= d {
                    eprintln!();
                    break;
                }
                std::thread::sleep(std::time::Duration::from_millis(200));
            });
        }
    });
    out
}

/// The 60 vertices of a truncated icosahedron: even permutations of (0, ±1, ±3φ),
/// (±1, ±(2+φ), ±2φ), (±φ, ±2, ±(2φ+1)).
fn buckyball_vertices() -> Vec<[f64; 3]> {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let bases = [[0.0, 1.0, 3.0 * phi], [1.0, 2.0 + phi, 2.0 * phi], [phi, 2.0, 2.0 * phi + 1.0]];
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    for base in bases {
        for signs in 0..8 {
            let v = [0, 1, 2].map(|i| if signs & (1 << i) != 0 { -base[i] } else { base[i] });
            for shift in 0..3 {
                let p = [v[shift % 3], v[(shift + 1) % 3], v[(shift + 2) % 3]];
                if !vertices.iter().any(|q| (0..3).all(|i| (q[i] - p[i]).abs() < 1e-9)) {
                    vertices.push(p);
                }
            }
        }
    }
    vertices
}

fn bucky_density() -> impl Fn([f64; 3]) -> f64 + Sync {
    let vertices = buckyball_vertices();
    let radius = (9.0 * ((1.0 + 5f64.sqrt()) / 2.0).powi(2) + 1.0).sqrt();
    let scale = 0.72 / radius;
    let atoms: Vec<[f64; 3]> = vertices.iter().map(|v| v.map(|c| c * scale)).collect();
    let sigma2 = 2.0 * 0.055f64.powi(2);
    move |p| {
        let mut sum = 0.0;
        for a in &atoms {
            let r2 = (p[0] - a[0]).powi(2) + (p[1] - a[1]).powi(2) + (p[2] - a[2]).powi(2);
            if r2 < 9.0 * sigma2 {
                sum += (-r2 / sigma2).exp();
            }
        }
        // A faint electron cloud on the cage's sphere.
        let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        sum + 0.15 * (-((r - 0.72) / 0.05).powi(2)).exp()
    }
}

/// Integer hash to [0, 1).
fn hash3(x: i64, y: i64, z: i64, seed: u32) -> f64 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343) ^ (y as u32).wrapping_mul(0xd816_3841) ^ (z as u32).wrapping_mul(0xcb1a_b31f) ^ seed;
    h ^= h >> 16;
    h = h.wrapping_mul(0x7feb_352d);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846c_a68b);
    h ^= h >> 16;
    h as f64 / 4_294_967_296.0
}

/// Smooth value noise in [0, 1) on a unit lattice.
fn value_noise(p: [f64; 3], seed: u32) -> f64 {
    let base = p.map(f64::floor);
    let f = [0, 1, 2].map(|i| {
        let t = p[i] - base[i];
        t * t * (3.0 - 2.0 * t)
    });
    let b = base.map(|v| v as i64);
    let mut sum = 0.0;
    for corner in 0..8 {
        let o = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
        let weight: f64 = (0..3).map(|i| if o[i] == 1 { f[i] } else { 1.0 - f[i] }).product();
        sum += weight * hash3(b[0] + o[0] as i64, b[1] + o[1] as i64, b[2] + o[2] as i64, seed);
    }
    sum
}

/// Fractal sum of `octaves` noise layers, in [0, 1).
fn fbm(p: [f64; 3], octaves: u32, seed: u32) -> f64 {
    let (mut sum, mut amplitude, mut norm, mut frequency) = (0.0, 1.0, 0.0, 1.0);
    for octave in 0..octaves {
        sum += amplitude * value_noise(p.map(|c| c * frequency), seed.wrapping_add(octave * 7919));
        norm += amplitude;
        amplitude *= 0.5;
        frequency *= 2.03;
    }
    sum / norm
}

/// A plume entering at x = -1 and widening downstream, with turbulent density.
fn jet_density(p: [f64; 3]) -> f64 {
    let along = (p[0] + 1.0) / 2.0;
    let width = 0.08 + 0.55 * along.powf(0.8);
    let wobble = 0.15 * along * (6.0 * along + 1.0).sin();
    let r = ((p[1] - wobble).powi(2) + p[2].powi(2)).sqrt();
    let core = (-(r / width).powi(2) * 2.0).exp();
    if core < 1e-3 {
        return 0.0;
    }
    let turbulence = fbm([p[0] * 6.0 - along * 3.0, p[1] * 6.0, p[2] * 6.0], 4, 17);
    let eddies = (turbulence - 0.35).max(0.0) * 1.6;
    (core * (0.25 + eddies) * (1.0 - 0.5 * along)).min(1.0)
}

/// A lizard-like body: an ellipsoid trunk with a thin dense skin of scales, a spine of
/// vertebrae and ribs as thin bright shells, and a curled tail; the interior is soft tissue
/// with pores (permeable to rays), values in CT-like proportions on a 12-bit range.
fn chameleon_density(p: [f64; 3]) -> f64 {
    let [x, y, z] = p;
    // Trunk: ellipsoid centred slightly up; z is the long axis.
    let trunk = ((x / 0.42).powi(2) + ((y - 0.05) / 0.5).powi(2) + (z / 0.75).powi(2)).sqrt();
    // Tail: a curl in the y-z plane below the trunk's end.
    let tail_centre = [0.0, -0.45, 0.55];
    let dy = y - tail_centre[1];
    let dz = z - tail_centre[2];
    let tail_radius = (dy * dy + dz * dz).sqrt();
    let tail = ((tail_radius - 0.28).powi(2) + x * x).sqrt() / (0.09 * (0.4 + 0.6 * (tail_radius / 0.4).min(1.0)));
    let body = trunk.min(tail);
    if body > 1.08 {
        return 0.0;
    }
    let detail = fbm([x * 40.0, y * 40.0, z * 40.0], 2, 5);
    let mut value = 0.0;
    // Skin: a thin dense shell with scale bumps.
    let scales = 0.02 * ((x * 90.0).sin() * (z * 90.0).sin());
    let skin = (-((body - 1.0 + scales) / 0.025).powi(2)).exp();
    value += 0.55 * skin;
    if body < 1.0 {
        // Soft tissue with pores.
        let pores = fbm([x * 12.0, y * 12.0, z * 12.0], 3, 11);
        value += if pores > 0.58 { 0.02 } else { 0.18 + 0.05 * detail };
        // Spine: vertebrae along z, each a thin shell.
        let spine_y = 0.3 - 0.1 * z * z;
        let dist = (x * x + (y - spine_y).powi(2)).sqrt();
        let segment = (z * 18.0).fract().abs() - 0.5;
        let vertebra = ((dist / 0.06).powi(2) + (segment / 0.35).powi(2)).sqrt();
        value += 0.9 * (-((vertebra - 1.0) / 0.18).powi(2)).exp();
        // Ribs: thin arcs around the trunk at regular z.
        let rib_phase = (z * 10.0).fract().abs();
        if trunk < 0.93 && rib_phase < 0.08 && trunk > 0.78 {
            value += 0.8;
        }
    }
    (value + 0.03 * detail * (body < 1.0) as u8 as f64).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckyball_has_sixty_vertices() {
        assert_eq!(buckyball_vertices().len(), 60);
    }

    #[test]
    fn generation_is_deterministic() {
        let a = procedural("jet", Some(40)).unwrap();
        let b = procedural("jet", Some(40)).unwrap();
        assert_eq!(a.data, b.data);
        assert_eq!(a.dims, [40, 18, 18]);
    }
}
