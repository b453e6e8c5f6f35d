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
pub const AGE_KEY_MAX: u32 = 63;

/// Where one sample lands in the new view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Landing {
    /// Image position (pixels from the top-left corner) in the new view.
    pub position: [f64; 2],
    /// Distance from the new eye, world units (negative: the ray met no matter).
    pub distance: f64,
    /// Iterations since the sample was taken.
    pub age: u32,
}

impl Landing {
    /// The pixel the landing point lies in (`landing_pixel`).
    pub fn pixel(&self, width: u32, height: u32) -> [u32; 2] {
        [(self.position[0] as u32).min(width - 1), (self.position[1] as u32).min(height - 1)]
    }

    /// The pixels it covers, with its key at each (`footprint`, `landing_key`): the one it
    /// lies in, then the column and row beside it nearer the landing point.
    pub fn footprint(&self, width: u32, height: u32) -> Vec<(u32, u32)> {
        let own = self.pixel(width, height);
        let side = [0, 1].map(|a| if self.position[a] - (own[a] as f64) < 0.5 { -1i64 } else { 1 });
        (0..4u32)
            .filter_map(|k| {
                let x = own[0] as i64 + if k & 1 != 0 { side[0] } else { 0 };
                let y = own[1] as i64 + if k & 2 != 0 { side[1] } else { 0 };
                (x >= 0 && y >= 0 && x < width as i64 && y < height as i64).then(|| ((y as u32) * width + x as u32, landing_key(self.age, self.distance, k != 0)))
            })
            .collect()
    }

    /// How far (pixels) the landing point lies from the nearest line that decides its
    /// footprint: a pixel edge (which pixel it lies in) or a pixel's middle (which neighbours).
    pub fn decision_distance(&self) -> f64 {
        let f = |v: f64| {
            let half = 2.0 * v - (2.0 * v).floor();
            0.5 * half.min(1.0 - half)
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

/// The kernel's `landing_key` for a sample of `age` iterations at `distance` (negative: its
/// ray met no matter), covering a pixel directly or as a splat: a direct landing first, then
/// matter, then the newest, then the nearest.
pub fn landing_key(age: u32, distance: f64, splat: bool) -> u32 {
    let near = if distance < 0.0 { (1 << 30) | 0xFF_FFFF } else { (distance as f32).to_bits() >> 7 };
    (if splat { 1 << 31 } else { 0 }) | (age.min(AGE_KEY_MAX) << 24) | near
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
    let distance = if d < 0.0 { -1.0 } else { v.length() };
    Some(Landing { position: p, distance, age: iteration.wrapping_sub(meta[0]) })
}

/// Every sample's landing, by sample index (`depth` layers of `pixels`), each warped from the
/// view it is in: `previous[j - 1]` the view of j iterations ago, for the samples of that
/// iteration, the last also for all older ones (`Reproject::set_views`).
pub fn landings(previous: &[RaycastParams], current: &RaycastParams, iteration: u32, meta: &[[u32; 2]], distance: &[f32]) -> Vec<Option<Landing>> {
    (0..meta.len())
        .map(|i| {
            let age = iteration.wrapping_sub(meta[i][0]) as usize;
            warp(&previous[age.clamp(1, previous.len()) - 1], current, iteration, i as u32, meta[i], distance[i])
        })
        .collect()
}

/// Per pixel of the new view (`width` x `height`), the sample that wins it and its key: the
/// smallest key, of equal keys the lowest index; `None` for a hole.
pub fn winners(landings: &[Option<Landing>], width: u32, height: u32) -> Vec<Option<(u32, u32)>> {
    let mut best: Vec<Option<(u32, u32)>> = vec![None; (width * height) as usize];
    for (index, landing) in landings.iter().enumerate() {
        let Some(l) = landing else { continue };
        for (target, key) in l.footprint(width, height) {
            let candidate = (key, index as u32);
            let slot = &mut best[target as usize];
            if slot.is_none_or(|held| candidate < held) {
                *slot = Some(candidate);
            }
        }
    }
    best.into_iter().map(|b| b.map(|(key, i)| (i, key))).collect()
}

/// Pixels (of an image `width` x `height`) whose winner f32 rounding may decide otherwise
/// than this reference: any pixel around a landing point within `edge` pixels of a line that
/// decides its footprint (`Landing::decision_distance`), and one where a candidate of the
/// winner's kind and age has a distance within `relative` of the winner's (their 24-bit
/// distance keys may order either way).
pub fn ambiguous(landings: &[Option<Landing>], won: &[Option<(u32, u32)>], width: u32, height: u32, edge: f64, relative: f64) -> Vec<bool> {
    let mut out = vec![false; won.len()];
    for l in landings.iter().flatten() {
        if l.decision_distance() >= edge {
            continue;
        }
        let own = l.pixel(width, height);
        for y in own[1].saturating_sub(1)..(own[1] + 2).min(height) {
            for x in own[0].saturating_sub(1)..(own[0] + 2).min(width) {
                out[(y * width + x) as usize] = true;
            }
        }
    }
    for (index, landing) in landings.iter().enumerate() {
        let Some(l) = landing else { continue };
        for (target, key) in l.footprint(width, height) {
            let t = target as usize;
            let Some((w, winning_key)) = won[t] else { continue };
            if w == index as u32 || key >> 24 != winning_key >> 24 {
                continue;
            }
            let d = landings[w as usize].map_or(-1.0, |w| w.distance);
            // Both met no matter: equal keys, the index decides, exactly.
            if d >= 0.0 && l.distance >= 0.0 && (l.distance - d).abs() <= relative * d.max(l.distance) {
                out[t] = true;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::camera::Camera;
    use crate::framed::raycast::RenderSettings;

    fn view(camera: &Camera) -> RaycastParams {
        let settings = RenderSettings::sized(32, 24);
        crate::framed::raycast::params(&crate::data::volume::procedural("bucky", Some(8)).unwrap(), camera, &settings, 16).unwrap()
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
            let pixel = landing.pixel(32, 24);
            assert_eq!(pixel[1] * 32 + pixel[0], index, "distance {distance}");
            // Offset (0.49, 0.27): the splat goes left and up.
            let covered: Vec<u32> = landing.footprint(32, 24).iter().map(|c| c.0).collect();
            assert_eq!(covered, [index, index - 1, index - 32, index - 33]);
            // The views are f32: their axes are orthogonal to about 1e-7.
            let dx = landing.position[0] - (index % 32) as f64 - 16000.0 / 32767.0;
            assert!(dx.abs() < 1e-4, "distance {distance}: lands {dx} px off");
            assert!((landing.distance - distance as f64).abs() < 1e-6 * (distance.abs() as f64).max(1.0) || (distance < 0.0 && landing.distance < 0.0));
            let none = if distance < 0.0 { 0x40 } else { 0 };
            assert_eq!(landing.footprint(32, 24)[0].1 >> 24, none | 5, "matter, then the age order a direct landing");
            assert_eq!(landing.footprint(32, 24)[1].1 >> 24, 0x80 | none | 5, "a splat after every direct landing");
            assert!(warp(&params, &back, 105, index, meta, distance).is_none(), "behind the eye");
        }
        assert!(warp(&params, &params, 105, 3, [100, 0], 1.0).is_none(), "an empty sample lands nowhere");
    }

    #[test]
    fn a_direct_landing_then_matter_then_the_newest_then_nearest_then_lowest_index_wins() {
        // A 5x1 image; landing points in the left halves of their pixels splat leftwards.
        let at = |x: f64, age, distance| Some(Landing { position: [x, 0.2], distance, age });
        let landings = [at(0.25, 3, 1.0), at(0.3, 2, 5.0), at(0.35, 2, 4.0), at(1.25, 0, 1.0), at(1.3, 0, 1.0), None, at(3.6, 9, 1.0), at(4.2, 0, -1.0), at(4.3, 40, 2.0)];
        let won: Vec<Option<u32>> = winners(&landings, 5, 1).iter().map(|w| w.map(|w| w.0)).collect();
        // Pixel 0: direct landings of 0, 1, 2 (newest, then nearest: 2) beat 3's and 4's splats;
        // pixel 1: 3 and 4 alike, the lower index; pixel 2: nothing; pixel 3: 6 (its splat goes
        // right, onto pixel 4); pixel 4: of the direct landings the old one of matter (8) beats
        // the new one that met none (7).
        assert_eq!(won, [Some(2), Some(3), None, Some(6), Some(8)]);
        assert!(landing_key(0, -1.0, false) > landing_key(AGE_KEY_MAX, 1e30, false), "no matter after all matter");
        assert!(landing_key(1000, 0.0, false) == landing_key(AGE_KEY_MAX, 0.0, false), "ages are capped");
        assert!(landing_key(AGE_KEY_MAX, -1.0, false) < landing_key(0, 0.0, true), "a splat after every direct landing");
    }
}
