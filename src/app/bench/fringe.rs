//! The error at the fringe: the band a moving silhouette swept over, found from the framed
//! references of the last iterations (the quality and equal-budget experiments use it).

use crate::measure::quality;

/// The fringe compares the reference with the one this many iterations before.
pub(super) const FRINGE_LAG: u32 = 4;

/// The framed references of the last iterations, by iteration.
pub(super) struct References {
    kept: std::collections::VecDeque<(u32, Vec<[f32; 4]>)>,
    span: u32,
}

impl References {
    /// Keeps the references of the last `span` iterations.
    pub(super) fn new(span: u32) -> References {
        References { kept: std::collections::VecDeque::new(), span }
    }

    pub(super) fn push(&mut self, iteration: u32, image: Vec<[f32; 4]>) {
        self.kept.push_back((iteration, image));
        while self.kept.front().is_some_and(|(i, _)| iteration - i > self.span) {
            self.kept.pop_front();
        }
    }

    pub(super) fn at(&self, iteration: u32) -> &[[f32; 4]] {
        self.kept.iter().find(|(i, _)| *i == iteration).map(|(_, image)| image.as_slice()).unwrap_or(&[])
    }

    pub(super) fn newest(&self) -> &[[f32; 4]] {
        self.kept.back().map(|(_, image)| image.as_slice()).unwrap_or(&[])
    }

    /// The fringe of the newest reference (`quality::fringe` against FRINGE_LAG before).
    pub(super) fn fringe(&self, iteration: u32) -> Option<Vec<bool>> {
        (iteration >= FRINGE_LAG).then(|| quality::fringe(self.at(iteration - FRINGE_LAG), self.newest()))
    }
}

/// Squared error pooled over the fringe pixels of several images.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Pooled {
    sum: f64,
    count: u64,
}

impl Pooled {
    pub(super) fn add(&mut self, image: &[[f32; 4]], reference: &[[f32; 4]], mask: &[bool]) {
        let (sum, count) = quality::masked_squared_error(image, reference, mask);
        self.sum += sum;
        self.count += count;
    }

    pub(super) fn psnr(&self) -> Option<f64> {
        (self.count > 0).then(|| quality::psnr_of_mse(self.sum / self.count as f64))
    }

    pub(super) fn cell(&self) -> String {
        self.psnr().map_or_else(|| "no fringe".into(), |p| format!("{p:.2}"))
    }
}

