//! Sort-first frameless rendering: the ranks share the 2-d tree's leaves and rank 0 shows the
//! image. Every iteration:
//!
//! ```text
//! rank 0: Message (cuts, tree state) -> every rank: sample_share (its leaves) -> rank 0: gather -> reconstruct .. split_merge
//! ```
//!
//! - **Ownership** (`Balance`): the leaves in depth-first order (`TreeState::leaves_depth_first`:
//!   neighbours on screen, a run of them a union of subtrees) are cut into one run a rank.
//! - **Sampling**: every rank holds the whole volume and the tree rank 0 sent, and samples only
//!   its leaves (`FramelessRenderer::sample_share`): each sample keeps the index, pixel and
//!   offset the single renderer gives it, so the ranks together take exactly its samples.
//! - **Display**: rank 0 writes the others' samples into its deep buffer (`gather`), merges the
//!   leaves' feedback (hit states by maximum, sample counts by sum: a leaf is sampled by one
//!   rank) and runs the rest of the loop, `reconstruct` to `split_merge`, on the whole image;
//!   its image is the single renderer's for the same samples, bit for bit.
//! - **Balance**: every `every` iterations the cuts move so that each rank's measured `sample`
//!   time, shared out over its leaves, evens out.
//!
//! Rank 0 rather than each rank reconstructs: a filter reads samples across tile borders (and
//! pull_push across the whole image), so a rank making only its tiles' pixels would need its
//! neighbours' samples anyway; and moving leaves between ranks then costs nothing (no deep
//! buffer moves). What it costs: rank 0's image stages are not divided (`docs/scaling.md`).

use crate::data::camera::Camera;
use crate::data::transfer::TransferFunction;
use crate::data::volume::Volume;
use crate::frameless::gather::ListedSample;
use crate::frameless::tree::TreeState;
use crate::frameless::{FramelessRenderer, FramelessSettings, Taken};
use crate::gpu::{Context, StageTimes};
use crate::Error;

/// Iterations between two moves of the cuts, unless asked otherwise.
pub const DEFAULT_BALANCE_EVERY: u32 = 8;

/// Which rank samples which leaves: the leaves in depth-first order cut into runs, rank r
/// owning positions `cuts[r] .. cuts[r + 1]` of that order; the cuts moved by measured cost.
#[derive(Clone, Debug, PartialEq)]
pub struct Balance {
    cuts: Vec<u32>,
    every: u32,
    /// Each rank's `sample` ms since the cuts last moved, and the iterations counted.
    sample_ms: Vec<f64>,
    counted: u32,
}

impl Balance {
    /// Equal runs of `leaves` for `ranks` ranks (at least one leaf each), moved every `every`
    /// iterations (0: never).
    pub fn new(ranks: u32, leaves: u32, every: u32) -> Result<Balance, String> {
        if ranks == 0 || ranks > leaves {
            return Err(format!("{ranks} ranks cannot share {leaves} leaves: use 1 .. {leaves} ranks (or more leaves)"));
        }
        let cuts = (0..=ranks).map(|r| (r as u64 * leaves as u64 / ranks as u64) as u32).collect();
        Ok(Balance { cuts, every, sample_ms: vec![0.0; ranks as usize], counted: 0 })
    }

    /// Ranks.
    pub fn ranks(&self) -> u32 {
        self.cuts.len() as u32 - 1
    }

    /// Where the runs start in depth-first order, and the leaves' count at the end.
    pub fn cuts(&self) -> &[u32] {
        &self.cuts
    }

    /// The balance with these `cuts` (what rank 0 sent); an error unless they rise from 0 to
    /// the leaves of `self`.
    pub fn with_cuts(&self, cuts: &[u32]) -> Result<Balance, String> {
        let ok = cuts.len() == self.cuts.len() && cuts.first() == Some(&0) && cuts.last() == self.cuts.last() && cuts.windows(2).all(|w| w[0] < w[1]);
        if !ok {
            return Err(format!("cuts {cuts:?} do not divide {} leaves among {} ranks", self.cuts.last().copied().unwrap_or(0), self.ranks()));
        }
        Ok(Balance { cuts: cuts.to_vec(), ..self.clone() })
    }

    /// Per leaf position, 1 where `rank` samples it, for the leaves in depth-first order `order`.
    pub fn owned(&self, order: &[u32], rank: u32) -> Vec<u32> {
        let mut owned = vec![0u32; order.len()];
        let (from, to) = (self.cuts[rank as usize] as usize, self.cuts[rank as usize + 1] as usize);
        for &position in &order[from.min(order.len())..to.min(order.len())] {
            owned[position as usize] = 1;
        }
        owned
    }

    /// Counts one iteration's `sample` ms of every rank (by rank); every `every` iterations the
    /// cuts move: each rank's time shared equally among its leaves is a cost per leaf, and the
    /// new runs hold equal sums of it (each at least one leaf). Returns whether they moved.
    pub fn measured(&mut self, sample_ms: &[f64]) -> bool {
        for (sum, ms) in self.sample_ms.iter_mut().zip(sample_ms) {
            *sum += ms.max(0.0);
        }
        self.counted += 1;
        if self.every == 0 || self.counted < self.every {
            return false;
        }
        let ranks = self.ranks() as usize;
        let leaves = *self.cuts.last().unwrap_or(&0) as usize;
        // Cost per leaf of each rank's run; a rank that measured nothing counts as the cheapest
        // measured (never zero: every leaf weighs something).
        let per_leaf: Vec<f64> = (0..ranks).map(|r| self.sample_ms[r] / (self.cuts[r + 1] - self.cuts[r]).max(1) as f64).collect();
        let floor = per_leaf.iter().copied().filter(|c| *c > 0.0).fold(f64::INFINITY, f64::min);
        let floor = if floor.is_finite() { floor } else { 1.0 };
        let weight = |j: usize| -> f64 {
            let r = self.cuts.partition_point(|&c| c as usize <= j) - 1;
            per_leaf[r].max(floor)
        };
        let total: f64 = (0..leaves).map(weight).sum();
        let mut cuts = vec![0u32; ranks + 1];
        cuts[ranks] = leaves as u32;
        let (mut sum, mut j) = (0.0, 0usize);
        for (k, cut) in cuts.iter_mut().enumerate().take(ranks).skip(1) {
            let target = total * k as f64 / ranks as f64;
            while j < leaves && sum + weight(j) / 2.0 < target {
                sum += weight(j);
                j += 1;
            }
            *cut = j as u32;
        }
        // At least one leaf a run, in order.
        for k in 1..ranks {
            cuts[k] = cuts[k].max(cuts[k - 1] + 1).min((leaves - (ranks - k)) as u32);
        }
        let moved = cuts != self.cuts;
        self.cuts = cuts;
        self.sample_ms.iter_mut().for_each(|s| *s = 0.0);
        self.counted = 0;
        moved
    }
}

/// What rank 0 sends every rank before an iteration: the cuts and the tree after its update.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    /// `Balance::cuts`.
    pub cuts: Vec<u32>,
    /// What `sample` reads of the tree.
    pub tree: TreeState,
}

impl Message {
    /// Bytes of the message for `ranks` ranks over `leaves` leaves (the same on every rank).
    pub fn bytes_for(ranks: u32, leaves: u32) -> usize {
        (ranks as usize + 1) * 4 + TreeState::bytes_for(leaves)
    }

    /// The message as bytes: the cuts, then the tree state.
    pub fn to_bytes(&self) -> Vec<u8> {
        [bytemuck::cast_slice(&self.cuts), self.tree.to_bytes().as_slice()].concat()
    }

    /// The message of `ranks` ranks over `leaves` leaves from `to_bytes`' bytes.
    pub fn from_bytes(bytes: &[u8], ranks: u32, leaves: u32) -> Result<Message, String> {
        if bytes.len() != Message::bytes_for(ranks, leaves) {
            return Err(format!("a message of {} bytes, not {}", bytes.len(), Message::bytes_for(ranks, leaves)));
        }
        let (cuts, tree) = bytes.split_at((ranks as usize + 1) * 4);
        Ok(Message { cuts: bytemuck::pod_collect_to_vec(cuts), tree: TreeState::from_bytes(tree, leaves)? })
    }
}

/// Rank 0's message for the coming iteration.
pub fn message(display: &FramelessRenderer, balance: &Balance) -> Result<Message, Error> {
    Ok(Message { cuts: balance.cuts().to_vec(), tree: display.tree_state()? })
}

/// One rank's share of an iteration: the tree and cuts of `message` (every rank but 0 takes
/// rank 0's tree), then the samples of its run of leaves.
pub fn sample_rank(renderer: &mut FramelessRenderer, balance: &Balance, message: &Message, rank: u32, camera: &Camera) -> Result<Taken, Error> {
    if rank != 0 {
        renderer.set_tree_state(&message.tree)?;
    }
    let order = message.tree.leaves_depth_first().map_err(|e| Error::Settings(format!("the tree rank 0 sent: {e}")))?;
    let owned = balance.with_cuts(&message.cuts).map_err(Error::Settings)?.owned(&order, rank);
    renderer.sample_share(camera, &owned)
}

/// The leaves' feedback of every rank's share merged: hit states by maximum (a leaf's state
/// only rises in an iteration, and only its own rank's samples raise it), sample counts by sum.
pub fn merge_leaves(shares: &[&[u32]], maximum: bool) -> Vec<u32> {
    let mut merged = shares.first().map_or_else(Vec::new, |s| s.to_vec());
    for share in shares.iter().skip(1) {
        for (m, v) in merged.iter_mut().zip(share.iter()) {
            *m = if maximum { (*m).max(*v) } else { m.wrapping_add(*v) };
        }
    }
    merged
}

/// Rank 0 ends the iteration: the other ranks' samples (`others`) gathered, the leaves'
/// feedback merged from every rank's (`leaf_states`, `leaf_samples`, rank 0's among them).
pub fn display_rank(display: &mut FramelessRenderer, others: &[ListedSample], leaf_states: &[&[u32]], leaf_samples: &[&[u32]]) -> Result<StageTimes, Error> {
    display.finish_share(others, &merge_leaves(leaf_states, true), &merge_leaves(leaf_samples, false))
}

/// What one rank did in one iteration.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RankIteration {
    /// Leaves it sampled.
    pub leaves: u32,
    /// Samples it stored.
    pub samples: u32,
    /// Its `sample` stage's GPU time, ms.
    pub sample_ms: f64,
    /// Host time of its share (rank 0's tree taken, its samples' submission, the list and the
    /// leaves' feedback in host memory), ms.
    pub host_ms: f64,
}

/// One iteration of `InProcess`: rank 0's image stages and host times, each rank's share.
#[derive(Clone, Debug, Default)]
pub struct Iteration {
    /// Rank 0's image stages (`gather` to `split_merge`), GPU time.
    pub image: StageTimes,
    /// Host time of rank 0's message (its tree read back), ms.
    pub message_ms: f64,
    /// Host time of rank 0's end of the iteration (the others' samples and the leaves'
    /// feedback uploaded, the image stages' submission), ms.
    pub display_ms: f64,
    /// Bytes of the message.
    pub message_bytes: usize,
    /// Each rank's share.
    pub ranks: Vec<RankIteration>,
}

/// Every rank of a sort-first run in one process (tests, and the single machine): one
/// renderer a rank on one device, the messages passed in memory.
pub struct InProcess {
    renderers: Vec<FramelessRenderer>,
    balance: Balance,
}

impl InProcess {
    /// `ranks` renderers of `volume` through `tf` with `settings` on `ctx`, their cuts moved
    /// every `every` iterations.
    pub fn new(ctx: &Context, volume: &Volume, tf: &TransferFunction, settings: &FramelessSettings, ranks: u32, every: u32) -> Result<InProcess, Error> {
        let balance = Balance::new(ranks, settings.sampler.leaves, every).map_err(Error::Settings)?;
        let renderers = (0..ranks).map(|_| FramelessRenderer::new_shared(ctx, volume.clone(), tf, settings.clone())).collect::<Result<_, _>>()?;
        Ok(InProcess { renderers, balance })
    }

    /// One iteration for `camera`, every rank's share in turn.
    pub fn iterate(&mut self, camera: &Camera) -> Result<Iteration, Error> {
        let started = std::time::Instant::now();
        let message = message(&self.renderers[0], &self.balance)?;
        let message_ms = started.elapsed().as_secs_f64() * 1e3;
        let mut taken = Vec::with_capacity(self.renderers.len());
        let mut host_ms = Vec::with_capacity(self.renderers.len());
        for (rank, renderer) in self.renderers.iter_mut().enumerate() {
            let started = std::time::Instant::now();
            taken.push(sample_rank(renderer, &self.balance, &message, rank as u32, camera)?);
            host_ms.push(started.elapsed().as_secs_f64() * 1e3);
        }
        for renderer in self.renderers.iter_mut().skip(1) {
            renderer.skip_image()?;
        }
        let others: Vec<ListedSample> = taken.iter().skip(1).flat_map(|t| t.listed.iter().copied()).collect();
        let states: Vec<&[u32]> = taken.iter().map(|t| t.leaf_state.as_slice()).collect();
        let counts: Vec<&[u32]> = taken.iter().map(|t| t.leaf_samples.as_slice()).collect();
        let started = std::time::Instant::now();
        let image = display_rank(&mut self.renderers[0], &others, &states, &counts)?;
        let display_ms = started.elapsed().as_secs_f64() * 1e3;
        let ranks: Vec<RankIteration> = taken
            .iter()
            .zip(host_ms)
            .enumerate()
            .map(|(r, (t, host_ms))| RankIteration { leaves: message.cuts[r + 1] - message.cuts[r], samples: t.listed.len() as u32, sample_ms: t.times.ms("sample"), host_ms })
            .collect();
        self.balance.measured(&ranks.iter().map(|r| r.sample_ms).collect::<Vec<_>>());
        Ok(Iteration { image, message_ms, display_ms, message_bytes: Message::bytes_for(self.balance.ranks(), message.tree.leaves.len() as u32), ranks })
    }

    /// Rank 0's renderer: the displayed image, the tree.
    pub fn display(&self) -> &FramelessRenderer {
        &self.renderers[0]
    }

    /// The cuts now.
    pub fn balance(&self) -> &Balance {
        &self.balance
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cuts_start_equal_and_move_toward_the_cheaper_rank() {
        let mut b = Balance::new(2, 8, 2).unwrap();
        assert_eq!(b.cuts(), &[0, 4, 8]);
        assert!(Balance::new(3, 2, 1).is_err() && Balance::new(0, 2, 1).is_err());
        // Rank 0's leaves cost three times rank 1's: its run shrinks.
        assert!(!b.measured(&[3.0, 1.0]));
        assert!(b.measured(&[3.0, 1.0]));
        assert_eq!(b.cuts(), &[0, 3, 8]);
        // Balanced: the cuts stay.
        let mut even = Balance::new(4, 16, 1).unwrap();
        assert!(!even.measured(&[1.0, 1.0, 1.0, 1.0]));
        // Never an empty run, even where one rank is far dearer.
        let mut steep = Balance::new(4, 8, 1).unwrap();
        steep.measured(&[1000.0, 1.0, 1.0, 1.0]);
        assert!(steep.cuts().windows(2).all(|w| w[0] < w[1]), "{:?}", steep.cuts());
        assert_eq!(steep.cuts()[0], 0);
        assert_eq!(steep.cuts()[4], 8);
        // No time measured at all: equal weights.
        let mut idle = Balance::new(2, 8, 1).unwrap();
        idle.measured(&[0.0, 0.0]);
        assert_eq!(idle.cuts(), &[0, 4, 8]);
    }

    #[test]
    fn every_leaf_is_owned_by_exactly_one_rank() {
        let b = Balance::new(3, 7, 0).unwrap();
        let order = [6, 0, 5, 1, 4, 2, 3];
        let masks: Vec<Vec<u32>> = (0..3).map(|r| b.owned(&order, r)).collect();
        for p in 0..7 {
            assert_eq!(masks.iter().map(|m| m[p]).sum::<u32>(), 1, "leaf {p}");
        }
        assert_eq!(masks[0], vec![1, 0, 0, 0, 0, 0, 1]);
        assert!(b.with_cuts(&[0, 3, 3, 7]).is_err() && b.with_cuts(&[0, 2, 5, 7]).is_ok() && b.with_cuts(&[0, 2, 5]).is_err());
    }

    #[test]
    fn feedback_merges_by_maximum_and_sum_and_messages_round_trip() {
        assert_eq!(merge_leaves(&[&[0, 2, 1], &[1, 0, 1]], true), vec![1, 2, 1]);
        assert_eq!(merge_leaves(&[&[0, 2, 1], &[1, 0, 1]], false), vec![1, 2, 2]);
        let tree = crate::frameless::tree::Tree::build(16, 8, 5).unwrap();
        let state = TreeState { nodes: tree.nodes.clone(), leaves: tree.leaves.clone(), header: crate::types::TreeHeader { root: tree.root, ..Default::default() }, leaf_state: tree.leaf_state.clone() };
        let m = Message { cuts: vec![0, 2, 5], tree: state };
        let bytes = m.to_bytes();
        assert_eq!(bytes.len(), Message::bytes_for(2, 5));
        assert_eq!(Message::from_bytes(&bytes, 2, 5).unwrap(), m);
        assert!(Message::from_bytes(&bytes[1..], 2, 5).is_err());
        // Depth first: every leaf once, and its tiles cover the image.
        let order = m.tree.leaves_depth_first().unwrap();
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(sorted, vec![0, 1, 2, 3, 4]);
        let area: u32 = order.iter().map(|&p| crate::frameless::tree::area(m.tree.nodes[m.tree.leaves[p as usize] as usize].bounds)).sum();
        assert_eq!(area, 16 * 8);
        // A node pointing at itself is refused, not followed forever.
        let mut broken = m.tree.clone();
        broken.nodes[broken.header.root as usize].child0 = broken.header.root;
        assert!(broken.leaves_depth_first().is_err());
    }
}
