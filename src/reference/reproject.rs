//! Reference of the `reproject` stage (`glsl/reproject.comp`), in f64: where each deep-buffer
//! sample lands in the new view, and which sample wins each pixel. The integer decisions
//! (target pixel, winner) follow from float positions and distances, so the GPU agrees
//! exactly except where f32 rounding can decide otherwise: a landing point within a small
//! distance of a pixel edge, or two candidates of the same age whose distances differ by less
//! than f32 precision (`Landing::near_edge`, `ties`); the tests state those tolerances.

use glam::DVec3;

use crate::types::RaycastParams;

/// Bit 31 of a meta word: the sample is valid.
const VALID: u32 = crate::shaders::interface::SAMPLE_VALID;

/// Ages above this all order alike (the kernel's AGE_KEY_MAX).
pub const AGE_KEY_MAX: u32 = 255;

/// Where one sample lands in the new view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Landing {
    /// Pixel index in the new view.
    pub target: u32,
    /// Image position (pixels from the top-left corner) in the new view.
    pub position: [f64; 2],
    /// Distance from the new eye, world units (negative: the ray met no matter).
    pub distance: f64,
    /// The kernel's landing key: capped age in the top 8 bits, then the distance's top 24 bits.
    pub key: u32,
}

impl Landing {
    /// How far (pixels) the landing point lies from the nearest edge of its pixel.
    pub fn edge_distance(&self) -> f64 {
        let f = |v: f64| {
            let fraction = v - v.floor();
            fraction.min(1.0 - fraction)
        };
        f(self.position[0]).min(f(self.position[1]))
    }
}

fn v3(v: [f32; 4]) -> DVec3 {
    DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

/// The sub-pixel offset packed in a meta word (`unpack_offset`).
pub fn unpack_offset(packed: u32) -> [f64; 2] {
    [(packed & 0x7FFF) as f64 / 32767.0, ((packed >> 15) & 0x7FFF) as f64 / 32767.0]
}

/// The kernel's `landing_key` for a sample of `age` iterations at `distance`.
pub fn landing_key(age: u32, distance: f64) -> u32 {
    let near = if distance < 0.0 { 0xFF_FFFF } else { (distance as f32).to_bits() >> 7 };
    (age.min(AGE_KEY_MAX) << 24) | near
}

/// Where sample `index` (layer * pixels + pixel) with `meta` and `distance` lands when the
/// view changes from `previous` to `current` at `iteration`; `None` for an empty sample and
/// one landing behind the eye or outside the image (`warp` in the kernel).
pub fn warp(previous: &RaycastParams, current: &RaycastParams, iteration: u32, index: u32, meta: [u32; 2], distance: f32) -> Option<Landing> {
    if meta[1] & VALID == 0 {
        return None;
    }
    let (width, height) = (current.image[0], current.image[1]);
    let pixel = index % (width * height);
    let offset = unpack_offset(meta[1]);
    let position = [(pixel % width) as f64 + offset[0], (pixel / width) as f64 + offset[1]];
    let ndc = [2.0 * position[0] / width as f64 - 1.0, 1.0 - 2.0 * position[1] / height as f64];
    let dir = (v3(previous.forward) + ndc[0] * v3(previous.right) + ndc[1] * v3(previous.up)).normalize();
    let d = distance as f64;
    let v = if d < 0.0 { dir } else { (v3(previous.eye_voxel) - v3(current.eye_voxel)) / v3(current.world_to_voxel) + d * dir };
    let z = v.dot(v3(current.forward));
    if !(z > 0.0) {
        return None;
    }
    let (right, up) = (v3(current.right), v3(current.up));
    let landed = [v.dot(right) / (z * right.length_squared()), v.dot(up) / (z * up.length_squared())];
    let p = [(landed[0] + 1.0) * 0.5 * width as f64, (1.0 - landed[1]) * 0.5 * height as f64];
    if !(p[0] >= 0.0 && p[0] < width as f64 && p[1] >= 0.0 && p[1] < height as f64) {
        return None;
    }
    let q = [(p[0] as u32).min(width - 1), (p[1] as u32).min(height - 1)];
    let distance = if d < 0.0 { -1.0 } else { v.length() };
    let age = iteration.wrapping_sub(meta[0]);
    Some(Landing { target: q[1] * width + q[0], position: p, distance, key: landing_key(age, distance) })
}

/// Every sample's landing, by sample index (`depth` layers of `pixels`).
pub fn landings(previous: &RaycastParams, current: &RaycastParams, iteration: u32, meta: &[[u32; 2]], distance: &[f32]) -> Vec<Option<Landing>> {
    (0..meta.len()).map(|i| warp(previous, current, iteration, i as u32, meta[i], distance[i])).collect()
}

/// Per pixel of the new view, the sample that wins it: the smallest key, of equal keys the
/// lowest index; `None` for a hole.
pub fn winners(landings: &[Option<Landing>], pixels: u32) -> Vec<Option<u32>> {
    let mut best: Vec<Option<(u32, u32)>> = vec![None; pixels as usize];
    for (index, landing) in landings.iter().enumerate() {
        let Some(l) = landing else { continue };
        let candidate = (l.key, index as u32);
        let slot = &mut best[l.target as usize];
        if slot.is_none_or(|held| candidate < held) {
            *slot = Some(candidate);
        }
    }
    best.into_iter().map(|b| b.map(|(_, i)| i)).collect()
}

/// Pixels (of an image `width` wide) whose winner f32 rounding may decide otherwise than this
/// reference: one a candidate lands on, or may land on, within `edge` pixels of a pixel edge,
/// or one where a candidate of the winner's age has a distance within `relative` of the
/// winner's (their 24-bit distance keys may order either way).
pub fn ambiguous(landings: &[Option<Landing>], winners: &[Option<u32>], width: u32, edge: f64, relative: f64) -> Vec<bool> {
    let mut out = vec![false; winners.len()];
    let height = winners.len() as u32 / width.max(1);
    for l in landings.iter().flatten() {
        if l.edge_distance() >= edge {
            continue;
        }
        // Every pixel within `edge` of the landing point.
        for dy in [-edge, 0.0, edge] {
            for dx in [-edge, 0.0, edge] {
                let (x, y) = (l.position[0] + dx, l.position[1] + dy);
                if x >= 0.0 && y >= 0.0 && (x as u32) < width && (y as u32) < height {
                    out[(y as u32 * width + x as u32) as usize] = true;
                }
            }
        }
    }
    for (index, landing) in landings.iter().enumerate() {
        let Some(l) = landing else { continue };
        let t = l.target as usize;
        let Some(w) = winners[t].and_then(|w| landings[w as usize]) else { continue };
        if winners[t] == Some(index as u32) || w.key >> 24 != l.key >> 24 {
            continue;
        }
        let close = match (w.distance < 0.0, l.distance < 0.0) {
            // Both met no matter: equal keys, the index decides, exactly.
            (false, false) => (l.distance - w.distance).abs() <= relative * w.distance.max(l.distance),
            _ => false,
        };
        out[t] |= close;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;
    use crate::raycast::RaycastSettings;

    fn view(camera: &Camera) -> RaycastParams {
        let settings = RaycastSettings { width: 32, height: 24, ..RaycastSettings::default() };
        crate::raycast::params(&crate::volume::procedural("bucky", Some(8)).unwrap(), camera, &settings, 16).unwrap()
    }

    #[test]
    fn an_unchanged_view_lands_every_sample_on_its_pixel_and_a_turned_back_none() {
        let camera = Camera::orbit(30.0, 20.0, 2.2, 40.0);
        let params = view(&camera);
        let back = view(&Camera { target: camera.eye * 2.0, ..camera });
        for (i, distance) in [0.0f32, 0.5, 2.2, 7.0, -1.0].into_iter().enumerate() {
            // Offsets away from the pixel's edges.
            let meta = [100, VALID | 16000 | (9000 << 15)];
            let index = 37 + 101 * i as u32;
            let landing = warp(&params, &params, 105, index, meta, distance);
            if distance == 0.0 {
                // At the eye itself: nowhere to project it.
                assert!(landing.is_none());
                continue;
            }
            let landing = landing.unwrap();
            assert_eq!(landing.target, index, "distance {distance}");
            // The views are f32: their axes are orthogonal to about 1e-7.
            let dx = landing.position[0] - (index % 32) as f64 - 16000.0 / 32767.0;
            assert!(dx.abs() < 1e-4, "distance {distance}: lands {dx} px off");
            assert!((landing.distance - distance as f64).abs() < 1e-6 * (distance.abs() as f64).max(1.0) || (distance < 0.0 && landing.distance < 0.0));
            assert_eq!(landing.key >> 24, 5, "the age orders first");
            assert!(warp(&params, &back, 105, index, meta, distance).is_none(), "behind the eye");
        }
        assert!(warp(&params, &params, 105, 3, [100, 0], 1.0).is_none(), "an empty sample lands nowhere");
    }

    #[test]
    fn the_newest_then_nearest_then_lowest_index_wins() {
        let at = |target, key| Some(Landing { target, position: [0.5, 0.5], distance: 1.0, key });
        let landings = [at(0, landing_key(3, 1.0)), at(0, landing_key(2, 5.0)), at(0, landing_key(2, 4.0)), at(1, landing_key(0, 1.0)), at(1, landing_key(0, 1.0)), None];
        assert_eq!(winners(&landings, 3), [Some(2), Some(3), None]);
        assert!(landing_key(0, -1.0) > landing_key(0, 1e30), "no matter is farthest");
        assert!(landing_key(1000, 0.0) == landing_key(AGE_KEY_MAX, 0.0), "ages are capped");
    }
}
