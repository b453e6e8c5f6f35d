//! CPU reference of the counting of the `model_lines` stage (`glsl/model_lines.comp`): from
//! the kernel's trace of one replaying workgroup (per round, per read and then the macro cell,
//! per lane, the 64-byte line or cell read, or `NONE`), warps of `lanes` consecutive lanes
//! counted as a device of that width would see them. Integer figures: the stage must equal it
//! exactly.

use std::collections::HashSet;

use crate::frameless::model_lines::{LineStats, MODEL_GROUP};
use crate::shaders::interface::NONE;

/// The figures of warps of `lanes` lanes over `trace`, `reads` reads a round: per warp and
/// round, each read at which a lane is active is a request touching its distinct lines; the
/// distinct macro cells looked up; and the round counts where a lane did an iteration's work (a
/// macro cell looked up or the sample's first read). The steps and mismatches are the
/// kernel's own (not in the trace).
pub fn model_lines(trace: &[u32], reads: u32, lanes: u32) -> LineStats {
    let (group, reads, lanes) = (MODEL_GROUP as usize, reads as usize, lanes as usize);
    let mut stats = LineStats::default();
    for round in trace.chunks_exact((reads + 1) * group) {
        let at = |read: usize, lane: usize| round[read * group + lane];
        for warp in (0..group).step_by(lanes) {
            let warp = warp..warp + lanes;
            for read in 0..reads {
                let lines: HashSet<u32> = warp.clone().map(|lane| at(read, lane)).filter(|&l| l != NONE).collect();
                if !lines.is_empty() {
                    stats.requests += 1;
                    stats.lines += lines.len() as u64;
                }
            }
            let cells: HashSet<u32> = warp.clone().map(|lane| at(reads, lane)).filter(|&c| c != NONE).collect();
            stats.cells += cells.len() as u64;
            if warp.clone().any(|lane| at(reads, lane) != NONE || at(0, lane) != NONE) {
                stats.rounds += 1;
            }
        }
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One round, two reads, warps of 2 over the 64 lanes: lanes 0 and 1 read lines 5 and 5 at
    /// read 0 and 7 and 8 at read 1, lane 2 reads line 9 at read 0 only, lane 3 idles; macro
    /// cells 1, 1, 2. By hand: warp 0 has requests 2, lines 1 + 2, cells 1; warp 1 requests 1
    /// (read 1 has no active lane), lines 1, cells 1; 2 rounds (warps 0 and 1; the others idle).
    #[test]
    fn distinct_lines_per_request_and_cells_per_warp() {
        let (group, reads) = (MODEL_GROUP as usize, 2);
        let mut trace = vec![NONE; (reads + 1) * group];
        let mut set = |read: usize, lane: usize, v: u32| trace[read * group + lane] = v;
        set(0, 0, 5);
        set(0, 1, 5);
        set(1, 0, 7);
        set(1, 1, 8);
        set(0, 2, 9);
        set(2, 0, 1);
        set(2, 1, 1);
        set(2, 2, 2);
        let stats = model_lines(&trace, reads as u32, 2);
        assert_eq!((stats.requests, stats.lines, stats.cells, stats.rounds), (3, 4, 2, 2));
        // One warp of 64: read 0 touches lines 5 and 9, read 1 lines 7 and 8; cells 1 and 2.
        let stats = model_lines(&trace, reads as u32, 64);
        assert_eq!((stats.requests, stats.lines, stats.cells, stats.rounds), (2, 4, 2, 1));
    }
}
