//! Reference of the `reconstruct` and `hit` stages: every filter of `glsl/reconstruct.comp`
//! and `glsl/hit.comp` on the same deep buffer and tree. Decisions (filter radius, Dayal's
//! box) are made in f32 exactly as the kernel makes them; weighted means are computed in f64,
//! so the GPU matches within the f32 rounding of its sums (tests state the bound).

use crate::frameless::reconstruct::{AgeWeighting, Filter, FilterFrame, Reconstruction, MAX_RADIUS};
use crate::frameless::tree::{Tree, LEAF_MISS};

/// A valid deep-buffer sample (`SAMPLE_VALID` of `glsl/shared/interface.glsl`).
const VALID: u32 = crate::shaders::interface::SAMPLE_VALID;
const NEVER: u32 = u32::MAX;

/// A deep buffer as the GPU holds it (layer l of pixel p at l * pixels + p).
pub struct DeepSamples<'a> {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Layers.
    pub depth: u32,
    /// Each sample's colour.
    pub colour: &'a [[f32; 4]],
    /// (iteration, valid bit | packed sub-pixel offset)
    pub meta: &'a [[u32; 2]],
    /// Newest layer per pixel (ignored at depth 1).
    pub ring: &'a [u32],
    /// The `gradients` stage's record per pixel; may be empty unless Dayal's filter reads it.
    pub gradient: &'a [crate::frameless::gradients::PixelGradient],
}

/// What the filters read of the tree: the leaf of every pixel, and per leaf its tile area,
/// the samples it got in the last iteration and its hit state.
pub struct LeafInputs {
    /// The leaf position of each pixel.
    pub leaf_of_pixel: Vec<u32>,
    /// Each leaf's tile area in pixels.
    pub area: Vec<u32>,
    /// The samples each leaf got in the last iteration.
    pub samples: Vec<u32>,
    /// Each leaf's hit state.
    pub state: Vec<u32>,
}

impl LeafInputs {
    /// The leaf of each pixel from the `leaf_map` stage's reference.
    pub fn new(tree: &Tree, samples: &[u32]) -> LeafInputs {
        let leaf_of_pixel = super::tree::leaf_map(tree).iter().map(|&slot| tree.nodes[slot as usize].leaf_pos).collect();
        let area = tree.leaves.iter().map(|&slot| crate::frameless::tree::area(tree.nodes[slot as usize].bounds)).collect();
        LeafInputs { leaf_of_pixel, area, samples: samples.to_vec(), state: tree.leaf_state.clone() }
    }

    fn rate(&self, pixel: u32) -> f32 {
        let leaf = self.leaf_of_pixel[pixel as usize] as usize;
        self.samples[leaf] as f32 / self.area[leaf] as f32
    }
}

/// The radius of the adaptive Gaussian for sampling rate `rate` (thesis 4.1.4).
pub fn adaptive_radius(rate: f32) -> u32 {
    if !(rate < 1.0) {
        return 0;
    }
    let size = if rate > 0.0 { (1.0 / rate).sqrt() - 1.0 } else { 7.0 };
    MAX_RADIUS.min((0.5 * size + 0.5).floor() as u32)
}

/// The adaptive Gaussian's sigma for `radius` (as the kernel takes it).
pub fn adaptive_sigma(radius: u32) -> f32 {
    0.5 * radius as f32 + 0.25
}

/// Dayal's box: (radius, layers) for rate R, spatial and temporal gradient.
pub fn dayal_box(rate: f32, spatial: f32, temporal: f32, depth: u32) -> (u32, u32) {
    let epsilon = 1.0f32 / 255.0;
    let volume = (if rate > 0.0 { 1.0 / rate } else { 1.0e30 }).clamp(1.0, 49.0 * depth as f32);
    let aspect = (spatial + epsilon) / (temporal + epsilon);
    let side = (volume / aspect).powf(1.0 / 3.0).clamp(1.0, 7.0);
    let layers = (volume / (side * side) + 0.5).floor().clamp(1.0, depth as f32);
    (MAX_RADIUS.min((0.5 * (side - 1.0) + 0.5).floor() as u32), layers as u32)
}

/// Weighted mean of colours with weights exp(log_w).
#[derive(Default)]
struct Mean {
    terms: Vec<([f32; 4], f64)>,
}

impl Mean {
    fn add(&mut self, colour: [f32; 4], log_w: f64) {
        self.terms.push((colour, log_w));
    }

    fn resolve(&self) -> Option<[f32; 4]> {
        let top = self.terms.iter().map(|t| t.1).fold(f64::NEG_INFINITY, f64::max);
        if self.terms.is_empty() {
            return None;
        }
        let mut sum = [0.0f64; 4];
        let mut weight = 0.0;
        for (c, l) in &self.terms {
            let w = (l - top).exp();
            weight += w;
            for k in 0..4 {
                sum[k] += w * c[k] as f64;
            }
        }
        Some(sum.map(|s| (s / weight) as f32))
    }
}

struct View<'a> {
    deep: &'a DeepSamples<'a>,
    frame: FilterFrame,
}

impl View<'_> {
    fn pixels(&self) -> u32 {
        self.deep.width * self.deep.height
    }

    fn index(&self, pixel: u32, d: u32) -> usize {
        let depth = self.deep.depth;
        let newest = if depth > 1 { self.deep.ring[pixel as usize] } else { 0 };
        (((newest + depth - d) % depth) * self.pixels() + pixel) as usize
    }

    fn valid(&self, index: usize) -> bool {
        self.deep.meta[index][1] & VALID != 0
    }

    fn effective_age(&self, index: usize) -> u32 {
        let age = self.frame.iteration.wrapping_sub(self.deep.meta[index][0]);
        if age <= self.frame.iteration.wrapping_sub(self.frame.epoch) {
            0
        } else {
            age
        }
    }

    fn is_current(&self, pixel: u32) -> bool {
        let i = self.index(pixel, 0);
        self.valid(i) && self.effective_age(i) == 0
    }

    fn background(&self) -> [f32; 4] {
        let [r, g, b] = self.frame.background;
        [r, g, b, 0.0]
    }

    fn raw(&self, pixel: u32) -> [f32; 4] {
        let i = self.index(pixel, 0);
        if self.valid(i) {
            self.deep.colour[i]
        } else {
            self.background()
        }
    }

    fn neighbour(&self, x: u32, y: u32, dx: i32, dy: i32) -> Option<u32> {
        let (qx, qy) = (x as i64 + dx as i64, y as i64 + dy as i64);
        (qx >= 0 && qy >= 0 && qx < self.deep.width as i64 && qy < self.deep.height as i64).then(|| qy as u32 * self.deep.width + qx as u32)
    }

    fn gaussian(&self, x: u32, y: u32, radius: u32, sigma: f32) -> [f32; 4] {
        let r = radius as i32;
        let mut mean = Mean::default();
        for dy in -r..=r {
            for dx in -r..=r {
                let Some(q) = self.neighbour(x, y, dx, dy) else { continue };
                let i = self.index(q, 0);
                if self.valid(i) {
                    mean.add(self.deep.colour[i], -((dx * dx + dy * dy) as f64) / (2.0 * sigma as f64 * sigma as f64));
                }
            }
        }
        mean.resolve().unwrap_or_else(|| self.raw(y * self.deep.width + x))
    }

    /// `age`: iterations older than the pixel's newest sample.
    fn age_log_weight(weighting: AgeWeighting, age: i32, d: u32) -> f64 {
        let ln2 = std::f64::consts::LN_2;
        match weighting {
            AgeWeighting::Exp => -3.47 * age as f64,
            AgeWeighting::Pow2Age => -ln2 * age as f64,
            AgeWeighting::Pow2Depth => -ln2 * d as f64,
            AgeWeighting::NewestOne if d == 0 => 0.0,
            AgeWeighting::NewestOne => -3.47 * age as f64,
            AgeWeighting::Equal => 0.0,
        }
    }

    fn dayal(&self, x: u32, y: u32, leaves: &LeafInputs, weighting: AgeWeighting, tube: bool) -> [f32; 4] {
        let pixel = y * self.deep.width + x;
        let newest = self.index(pixel, 0);
        if !self.valid(newest) {
            return self.gaussian(x, y, MAX_RADIUS, adaptive_sigma(MAX_RADIUS));
        }
        let g = self.deep.gradient[pixel as usize].g;
        let (box_radius, layers) = dayal_box(leaves.rate(pixel), 0.5 * (g[0] + g[1]), g[2], self.deep.depth);
        let radius = if self.is_current(pixel) { 0 } else { box_radius };
        let base = self.effective_age(newest);
        let sigma = adaptive_sigma(radius) as f64;
        let r = radius as i32;
        let mut mean = Mean::default();
        for dy in -r..=r {
            for dx in -r..=r {
                let Some(q) = self.neighbour(x, y, dx, dy) else { continue };
                let reach = if tube && (dx != 0 || dy != 0) { 1 } else { layers };
                for d in 0..reach {
                    let i = self.index(q, d);
                    if !self.valid(i) {
                        break;
                    }
                    let packed = self.deep.meta[i][1];
                    let offset = [(packed & 0x7FFF) as f64 / 32767.0, ((packed >> 15) & 0x7FFF) as f64 / 32767.0];
                    let at = [dx as f64 + offset[0] - 0.5, dy as f64 + offset[1] - 0.5];
                    let spatial = if radius == 0 { 0.0 } else { -(at[0] * at[0] + at[1] * at[1]) / (2.0 * sigma * sigma) };
                    mean.add(self.deep.colour[i], spatial + Self::age_log_weight(weighting, self.effective_age(i).wrapping_sub(base) as i32, d));
                }
            }
        }
        mean.resolve().unwrap_or_else(|| self.raw(pixel))
    }

    fn age(&self, x: u32, y: u32, k: u32) -> [f32; 4] {
        let pixel = y * self.deep.width + x;
        let centre = self.index(pixel, 0);
        let own = if self.valid(centre) { self.effective_age(centre) } else { NEVER };
        let mut newer = 0;
        let (mut sum, mut weight) = ([0.0f64; 4], 0.0);
        for dy in -1i32..=1 {
            for dx in -1i32..=1 {
                if dx == 0 && dy == 0 {
                    continue;
                }
                let Some(q) = self.neighbour(x, y, dx, dy) else { continue };
                let i = self.index(q, 0);
                if self.valid(i) && self.effective_age(i) < own {
                    newer += 1;
                    let w = (-0.5 * (dx * dx + dy * dy) as f64).exp();
                    for (s, c) in sum.iter_mut().zip(self.deep.colour[i]) {
                        *s += w * c as f64;
                    }
                    weight += w;
                }
            }
        }
        if k >= 1 && newer >= k {
            sum.map(|s| (s / weight) as f32)
        } else {
            self.raw(pixel)
        }
    }
}

/// pull_push's pyramid level: a colour and a weight a texel, `width` texels a row.
struct Level {
    width: u32,
    height: u32,
    colour: Vec<[f64; 4]>,
    weight: Vec<f64>,
}

impl Level {
    /// Bilinear interpolation of this level's colours at fine texel (x, y) of the level below:
    /// its centre lies at (x, y) / 2 - 1/4 here, the texels clamped at the edges.
    fn below(&self, x: u32, y: u32) -> [f64; 4] {
        let axis = |v: u32, size: u32| {
            let at = v as f64 * 0.5 - 0.25;
            let base = at.floor();
            let clamp = |i: f64| (i.max(0.0) as u32).min(size - 1);
            (clamp(base), clamp(base + 1.0), at - base)
        };
        let (x0, x1, fx) = axis(x, self.width);
        let (y0, y1, fy) = axis(y, self.height);
        let c = |x: u32, y: u32| self.colour[(y * self.width + x) as usize];
        let lerp = |a: [f64; 4], b: [f64; 4], f: f64| std::array::from_fn(|k| a[k] + f * (b[k] - a[k]));
        lerp(lerp(c(x0, y0), c(x1, y0), fx), lerp(c(x0, y1), c(x1, y1), fx), fy)
    }
}

/// `w c + (1 - w) up`, a texel's own colour where its weight is 1.
fn blend(w: f64, own: [f64; 4], up: [f64; 4]) -> [f64; 4] {
    std::array::from_fn(|k| w * own[k] + (1.0 - w) * up[k])
}

impl View<'_> {
    /// A pixel's newest sample and its pull_push weight: 1 where it shows the current view,
    /// 1 / (1 + x^2), x = stale_scale age^2, where stale (in f32, as the kernel; 0 from
    /// `PULL_PUSH_STALE_CUTOFF`), 0 without one.
    fn pull_push_sample(&self, pixel: u32) -> ([f64; 4], f64) {
        let i = self.index(pixel, 0);
        if !self.valid(i) {
            return ([0.0; 4], 0.0);
        }
        let age = self.effective_age(i);
        let x = self.frame.stale_scale * age as f32 * age as f32;
        let weight = if age == 0 {
            1.0
        } else if x < crate::shaders::interface::PULL_PUSH_STALE_CUTOFF as f32 {
            (1.0 / (1.0 + x * x)) as f64
        } else {
            0.0
        };
        (self.deep.colour[i].map(f64::from), weight)
    }

    /// Pull-push (Gortler et al. 1996): pull each level from 2x2 texels of the one below
    /// (weighted mean, weight the sum clamped to 1), then push from the top down: a texel's
    /// final colour is w c + (1 - w) times the bilinear colour of the level above.
    fn pull_push(&self) -> Vec<[f32; 4]> {
        let (width, height) = (self.deep.width, self.deep.height);
        let image: Vec<([f64; 4], f64)> = (0..self.pixels()).map(|p| self.pull_push_sample(p)).collect();
        let background = self.background().map(f64::from);
        let finish = |c: [f64; 4]| c.map(|v| v as f32);
        if width == 1 && height == 1 {
            let (c, w) = image[0];
            return vec![finish(if w > 0.0 { c } else { background })];
        }
        let mut levels: Vec<Level> = Vec::new();
        for (w, h) in crate::frameless::reconstruct::pyramid_levels(width, height) {
            let (fine_width, fine_height) = levels.last().map_or((width, height), |l| (l.width, l.height));
            let fine = |x: u32, y: u32| match levels.last() {
                None => image[(y * width + x) as usize],
                Some(l) => (l.colour[(y * l.width + x) as usize], l.weight[(y * l.width + x) as usize]),
            };
            let mut level = Level { width: w, height: h, colour: Vec::new(), weight: Vec::new() };
            for y in 0..h {
                for x in 0..w {
                    let (mut sum, mut weight) = ([0.0; 4], 0.0);
                    for (qx, qy) in [(2 * x, 2 * y), (2 * x + 1, 2 * y), (2 * x, 2 * y + 1), (2 * x + 1, 2 * y + 1)] {
                        if qx < fine_width && qy < fine_height {
                            let (c, wq) = fine(qx, qy);
                            for k in 0..4 {
                                sum[k] += wq * c[k];
                            }
                            weight += wq;
                        }
                    }
                    level.colour.push(if weight > 0.0 { sum.map(|v| v / weight) } else { background });
                    level.weight.push(weight.min(1.0));
                }
            }
            levels.push(level);
        }
        for l in (0..levels.len() - 1).rev() {
            let (lower, upper) = levels.split_at_mut(l + 1);
            let (level, above) = (&mut lower[l], &upper[0]);
            for y in 0..level.height {
                for x in 0..level.width {
                    let i = (y * level.width + x) as usize;
                    level.colour[i] = blend(level.weight[i], level.colour[i], above.below(x, y));
                }
            }
        }
        (0..self.pixels())
            .map(|p| {
                let (c, w) = image[p as usize];
                finish(if w >= 1.0 { c } else { blend(w, c, levels[0].below(p % width, p / width)) })
            })
            .collect()
    }
}

/// The image `reconstruction` makes of `deep` (the main filter, then `hit` if asked for).
pub fn reconstruct(reconstruction: &Reconstruction, deep: &DeepSamples, leaves: &LeafInputs, frame: FilterFrame) -> Vec<[f32; 4]> {
    let view = View { deep, frame };
    if reconstruction.filter == Filter::PullPush {
        let mut image = view.pull_push();
        hit_filter(reconstruction, &view, leaves, &mut image);
        return image;
    }
    let mut image: Vec<[f32; 4]> = (0..view.pixels())
        .map(|pixel| {
            let (x, y) = (pixel % deep.width, pixel / deep.width);
            match reconstruction.filter {
                Filter::Raw => view.raw(pixel),
                Filter::Gauss { radius, sigma } => view.gaussian(x, y, radius.min(MAX_RADIUS), sigma),
                Filter::AdaptiveGauss => {
                    let radius = if view.is_current(pixel) { 0 } else { adaptive_radius(leaves.rate(pixel)) };
                    if radius == 0 {
                        view.raw(pixel)
                    } else {
                        view.gaussian(x, y, radius, adaptive_sigma(radius))
                    }
                }
                Filter::Dayal { weighting, tube } => view.dayal(x, y, leaves, weighting, tube),
                Filter::Age { k } => view.age(x, y, k),
                Filter::PullPush => unreachable!("pull_push is made above"),
            }
        })
        .collect();
    hit_filter(reconstruction, &view, leaves, &mut image);
    image
}

/// The subsequent `hit` filter, where asked for: pixels of missed leaves show the background.
fn hit_filter(reconstruction: &Reconstruction, view: &View, leaves: &LeafInputs, image: &mut [[f32; 4]]) {
    if reconstruction.hit {
        for (pixel, colour) in image.iter_mut().enumerate() {
            if leaves.state[leaves.leaf_of_pixel[pixel] as usize] == LEAF_MISS {
                *colour = view.background();
            }
        }
    }
}
