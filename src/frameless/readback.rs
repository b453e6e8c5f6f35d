//! What a frameless renderer holds, read back for output, reports and tests (never inside the
//! loop): the image, the tree, the deep buffer, the counters, the health of what it keeps.

use super::FramelessRenderer;
use crate::frameless::gradients::PixelGradient;
use crate::frameless::model_warps::ModelWarps;
use crate::frameless::sample::CoherenceStats;
use crate::frameless::tree::Tree;
use crate::Error;

/// NaN or infinite values in what the loop keeps (`FramelessRenderer::health`): pixels of
/// the image, deep-buffer samples (any layer), pixel gradients and leaf scores.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Health {
    /// Pixels of the image.
    pub nan_pixels: u64,
    /// Deep-buffer samples, any layer.
    pub nan_samples: u64,
    /// Pixel gradients.
    pub nan_gradients: u64,
    /// Leaf scores.
    pub nan_scores: u64,
}

impl Health {
    /// Whether nothing is NaN or infinite.
    pub fn is_clean(&self) -> bool {
        *self == Health::default()
    }
}

impl FramelessRenderer {
    /// The image as shown (a readback: for output, never inside the loop): the reconstructed
    /// one, upscaled where it is made smaller (`shown_size`).
    pub fn image(&self) -> Result<Vec<[f32; 4]>, Error> {
        let (width, height) = self.shown_size();
        let buffer = self.upscale.as_ref().map_or(&self.image, |u| &u.shown);
        Ok(bytemuck::pod_collect_to_vec(&buffer.download(&self.ctx)?[..width as usize * height as usize * 16]))
    }

    /// The reconstructed image at the size the loop makes it (`settings().raycast`; a
    /// readback, for tests).
    pub fn made_image(&self) -> Result<Vec<[f32; 4]>, Error> {
        let pixels = self.settings.pixels() as usize;
        Ok(bytemuck::pod_collect_to_vec(&self.image.download(&self.ctx)?[..pixels * 16]))
    }

    /// The size `image` has: the settings' image size as given, before `made` (where the
    /// loop's image is made smaller, `settings()` holds the made size).
    pub fn shown_size(&self) -> (u32, u32) {
        self.upscale.as_ref().map_or((self.settings.image.width, self.settings.image.height), |u| u.shown_size())
    }

    /// What the viewer's `display` stage reads: the image of the last iteration and the
    /// deep buffer and tree behind it. Where the image is made smaller than it is shown
    /// (`upscale`), the shown image, unless `overlay` draws the tiles or the ages, which are of
    /// the made image's pixels: then the made one (scaled by `display`, nearest).
    pub fn display_inputs(&self, overlay: u32) -> crate::frameless::display::DisplayInputs<'_> {
        let per_pixel = overlay & (crate::frameless::display::TILES_BY_STATE | crate::frameless::display::TILES_BY_SCORE | crate::frameless::display::AGE_HEAT) != 0;
        let (image, (width, height)) = match &self.upscale {
            Some(upscale) if !per_pixel => (&upscale.shown, upscale.shown_size()),
            _ => (&self.image, (self.settings.image.width, self.settings.image.height)),
        };
        crate::frameless::display::DisplayInputs {
            image,
            deep_meta: &self.deep.meta,
            ring: &self.deep.ring,
            nodes: &self.tree.nodes,
            header: &self.tree.header,
            leaf_state: &self.tree.leaf_state,
            leaf_rank: &self.tree.leaf_rank,
            width,
            height,
            depth: self.settings.sampler.depth,
            leaf_count: self.settings.sampler.leaves,
            iteration: self.iteration.wrapping_sub(1),
            background: self.settings.image.background.0.map(|c| c as f32),
        }
    }

    /// The tree as it is on the GPU now (a readback).
    pub fn tree(&self) -> Result<Tree, Error> {
        Ok(self.tree.download(&self.ctx, self.settings.image.width, self.settings.image.height)?.0)
    }

    /// The tree as it is on the GPU now and the merge-and-split pairs carried out since it was
    /// built, by the loop and by predictive tiling (wrapping; a readback).
    pub fn tree_and_pairs_made(&self) -> Result<(Tree, u32), Error> {
        let (tree, header) = self.tree.download(&self.ctx, self.settings.image.width, self.settings.image.height)?;
        Ok((tree, header.pairs_made))
    }

    /// How the device lays the sampling kernel's workgroups out in subgroups (probed).
    pub fn subgroup_layout(&self) -> &crate::measure::subgroups::SubgroupLayout {
        &self.sample.layout
    }

    /// The sampler's SIMD utilisation in the last iteration (a readback; `None` unless
    /// `coherence` is on).
    pub fn coherence(&self) -> Result<Option<CoherenceStats>, Error> {
        if !self.settings.sampler.count_steps {
            return Ok(None);
        }
        let words: Vec<u32> = bytemuck::pod_collect_to_vec(&self.coherence.download(&self.ctx)?[..CoherenceStats::BYTES as usize]);
        Ok(Some(CoherenceStats::from_words(&words)))
    }

    /// The sampler's SIMD utilisation in the last iteration as warps of `sampler.model_lanes`
    /// lanes would see it (a readback; `None` unless warps are modelled).
    pub fn modelled_warps(&self) -> Result<Option<CoherenceStats>, Error> {
        Ok(match &self.model_warps {
            Some(model) => Some(model.download(&self.ctx)?),
            None => None,
        })
    }

    /// The memory coherence of the last iteration's rays as warps of `sampler.model_lanes`
    /// lanes would see it (a readback; `None` unless `sampler.model_lines` and the last
    /// iteration replayed, every `sampler.model_lines_every`).
    pub fn modelled_lines(&self) -> Result<Option<crate::frameless::model_lines::LineStats>, Error> {
        Ok(match &self.model_lines {
            Some(model) if self.settings.replays_lines(self.iteration.wrapping_sub(1)) => Some(model.download(&self.ctx)?),
            _ => None,
        })
    }

    /// Keeps the first replaying workgroup's first `rounds` rounds of the `model_lines` stage
    /// from the next iteration on (`model_lines_trace`; tests). Where lines are not modelled, an
    /// error naming the setting.
    pub fn trace_model_lines(&mut self, rounds: u32) -> Result<(), Error> {
        if !self.settings.sampler.model_lines {
            return Err(Error::Settings("sampler.model_lines: a trace of the modelled lines needs them modelled".into()));
        }
        let variant = self.settings.sample_variant(&self.inputs.volume_gpu);
        self.model_lines = Some(crate::frameless::model_lines::ModelLines::new(&self.ctx, &variant, self.settings.sampler.model_lanes, self.settings.image.width, rounds)?);
        Ok(())
    }

    /// The traced rounds of the last iteration and the reads a round (`trace_model_lines`).
    pub fn model_lines_trace(&self) -> Result<Option<(Vec<u32>, u32)>, Error> {
        Ok(match &self.model_lines {
            Some(model) => Some(model.download_trace(&self.ctx)?),
            None => None,
        })
    }

    /// The `model_warps` stage, where warps are modelled (what the sampler wrote for it: tests).
    pub fn model_warps(&self) -> Option<&ModelWarps> {
        self.model_warps.as_ref()
    }

    /// Per-leaf sample counts of the last iteration (zeros unless `sample_counts`).
    pub fn leaf_samples(&self) -> Result<Vec<u32>, Error> {
        Ok(bytemuck::pod_collect_to_vec(&self.leaf_samples.download(&self.ctx)?[..self.settings.sampler.leaves as usize * 4]))
    }

    /// The deep buffer's meta words (iteration, packed offset) of every layer (a readback).
    pub fn deep_meta(&self) -> Result<Vec<[u32; 2]>, Error> {
        let n = (self.deep.pixels * self.deep.depth) as usize;
        Ok(bytemuck::pod_collect_to_vec(&self.deep.meta.download(&self.ctx)?[..n * 8]))
    }

    /// The deep buffer's colours of every layer (a readback; f16 colours widened).
    pub fn deep_colour(&self) -> Result<Vec<[f32; 4]>, Error> {
        let n = (self.deep.pixels * self.deep.depth) as usize;
        let bytes = self.deep.colour.download(&self.ctx)?;
        if self.deep.half {
            let halves: Vec<u16> = bytemuck::pod_collect_to_vec(&bytes[..n * 8]);
            return Ok(halves.chunks_exact(4).map(|h| [0, 1, 2, 3].map(|c| crate::frameless::deep_buffer::f16_to_f32(h[c]))).collect());
        }
        Ok(bytemuck::pod_collect_to_vec(&bytes[..n * 16]))
    }

    /// The `gradients` stage's record of every pixel (a readback; zeros unless gradients
    /// are on).
    pub fn deep_gradient(&self) -> Result<Vec<PixelGradient>, Error> {
        let n = self.deep.pixels as usize;
        if !self.settings.wants_gradients() {
            return Ok(vec![PixelGradient::default(); n]);
        }
        Ok(bytemuck::pod_collect_to_vec(&self.deep.gradient.download(&self.ctx)?[..n * PixelGradient::BYTES as usize]))
    }

    /// The newest layer of every pixel (all 0 at depth 1; a readback).
    pub fn deep_ring(&self) -> Result<Vec<u32>, Error> {
        if self.deep.depth == 1 {
            return Ok(vec![0; self.deep.pixels as usize]);
        }
        Ok(bytemuck::pod_collect_to_vec(&self.deep.ring.download(&self.ctx)?[..self.deep.pixels as usize * 4]))
    }

    /// Every sample's distance from the eye (a readback; zeros unless reprojecting).
    pub fn deep_distance(&self) -> Result<Vec<f32>, Error> {
        let n = (self.deep.pixels * self.deep.depth) as usize;
        if !self.settings.wants_warp() {
            return Ok(vec![0.0; n]);
        }
        Ok(bytemuck::pod_collect_to_vec(&self.deep.distance.download(&self.ctx)?[..n * 4]))
    }

    /// The leaves' scores of the last `assess` (a readback; by leaf position).
    pub fn leaf_scores(&self) -> Result<Vec<f32>, Error> {
        Ok(bytemuck::pod_collect_to_vec(&self.tree.leaf_score.download(&self.ctx)?[..self.settings.sampler.leaves as usize * 4]))
    }

    /// Counts the NaN or infinite values in everything the loop keeps (a readback of the
    /// image, the deep buffer, the gradients and the tree's scores: for tests and reports).
    pub fn health(&self) -> Result<Health, Error> {
        let bad4 = |values: &[[f32; 4]]| values.iter().filter(|v| v.iter().any(|c| !c.is_finite())).count() as u64;
        Ok(Health {
            nan_pixels: bad4(&self.image()?),
            nan_samples: bad4(&self.deep_colour()?),
            nan_gradients: self.deep_gradient()?.iter().filter(|g| g.g.iter().any(|c| !c.is_finite())).count() as u64,
            nan_scores: if self.settings.uses_tree() { self.leaf_scores()?.iter().filter(|s| !s.is_finite()).count() as u64 } else { 0 },
        })
    }
}
