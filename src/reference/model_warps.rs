//! CPU reference of the `model_warps` stage (`glsl/model_warps.comp`): warps of `lanes`
//! consecutive local invocations, counted from each invocation's ray steps and pixel. Integer
//! figures: the stage must equal it exactly.

use crate::frameless::sample::CoherenceStats;
use crate::shaders::interface::NONE;

/// The figures of warps of `lanes` lanes over `invocations` ((ray steps, pixel or `NONE`) per
/// invocation of a dispatch in workgroups of `group`), on an image `width` pixels wide: per
/// warp that marched a step, its steps, its slowest lane's steps times `lanes` and its
/// utilisation's bin; per warp with a live lane, the L1 distance of each live lane's pixel from
/// the live lanes' centroid (floored).
pub fn model_warps(invocations: &[[u32; 2]], group: u32, lanes: u32, width: u32) -> CoherenceStats {
    let mut stats = CoherenceStats::default();
    for workgroup in invocations.chunks_exact(group as usize) {
        for warp in workgroup.chunks(lanes as usize) {
            let sum: u32 = warp.iter().map(|l| l[0]).sum();
            let most = warp.iter().map(|l| l[0]).max().unwrap_or(0);
            if most > 0 {
                let slots = most * lanes;
                stats.lane_steps += sum as u64;
                stats.lane_slots += slots as u64;
                stats.subgroups += 1;
                let bin = if sum < 1 << 27 { sum as u64 * stats.histogram.len() as u64 / slots as u64 } else { (sum as f32 / slots as f32 * stats.histogram.len() as f32) as u64 };
                stats.histogram[(bin as usize).min(stats.histogram.len() - 1)] += 1;
            }
            let xy: Vec<(u32, u32)> = warp.iter().filter(|l| l[1] != NONE).map(|l| (l[1] % width, l[1] / width)).collect();
            if xy.is_empty() {
                continue;
            }
            let n = xy.len() as u32;
            let (cx, cy) = (xy.iter().map(|p| p.0).sum::<u32>() / n, xy.iter().map(|p| p.1).sum::<u32>() / n);
            stats.spread += xy.iter().map(|p| (p.0.abs_diff(cx) + p.1.abs_diff(cy)) as u64).sum::<u64>();
            stats.lanes += n as u64;
        }
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_warp_costs_its_slowest_lane_times_its_width_partial_ones_too() {
        // Workgroups of 6, warps of 4: lanes 0-3 and 4-5 (partial) of each group.
        let invocations = [[3, 0], [1, 1], [0, NONE], [2, 9], [5, 10], [0, NONE], [0, NONE], [0, NONE], [0, NONE], [0, NONE], [4, 2], [4, 3]];
        let stats = model_warps(&invocations, 6, 4, 8);
        // Warps: (3,1,0,2) sum 6 most 3; (5,0) sum 5 most 5; (0,0,0,0) none; (4,4) sum 8 most 4.
        assert_eq!(stats.lane_steps, 19);
        assert_eq!(stats.lane_slots, 12 + 20 + 16);
        assert_eq!(stats.subgroups, 3);
        // Utilisations 6/12 and 8/16 in bin 10, 5/20 in bin 5.
        assert_eq!((stats.histogram[10], stats.histogram[5], stats.histogram.iter().sum::<u32>()), (2, 1, 3));
        // Spread: pixels 0 (0,0), 1 (1,0), 9 (1,1): centroid (0,0); 10 (2,1) alone; 2, 3: (2,0).
        assert_eq!(stats.lanes, 3 + 1 + 2);
        assert_eq!(stats.spread, (1 + 2) + 0 + 1);
        // The same lanes as one warp of 8 (the second group's partial warp of 6 over 2 groups).
        assert_eq!(model_warps(&invocations, 6, 8, 8).lane_slots, 5 * 8 + 4 * 8);
    }
}
