#version 460
// model_lines: the memory coherence of the sampler's rays as a device whose warps have
// `lanes` lanes would see it. The rays of the last `sample` dispatch (their sub-pixel
// positions and steps, `invocations`, written by `sample` with MODEL_WARPS) are marched again
// in lock step, a workgroup of 64 consecutive invocations of one sampling workgroup at a
// time, one march iteration a round (`march_next`, the sampler's own code): in each round,
// each modelled warp's lanes that are still marching read their volume words, texels and
// macro cells, and the kernel counts, per read of the iteration (the same instruction in every
// lane: read `site x 8 + k`), the distinct 64-byte lines its active lanes touch, and the
// distinct macro cells the warp looks up. A lane whose replay takes other steps than it
// recorded is counted in `mismatches` (the self-check: zero where the replay is the
// sampler's march). Mirrored by `frameless::reference::model_lines` (the counting).
#extension GL_GOOGLE_include_directive : require

layout(constant_id = 0) const bool SHADING = false;
layout(constant_id = 1) const bool EMPTY_SPACE_SKIPPING = true;
layout(constant_id = 2) const bool HARDWARE_FILTER = false;
layout(constant_id = 14) const bool VOLUME_BUFFER = false;
layout(constant_id = 15) const uint VOXEL_BYTES = 1u;
layout(constant_id = 16) const bool VOLUME_NEIGHBOURS = false;
layout(constant_id = 18) const bool BRICKED = false;
// Never streamed: a replay must not mark bricks (the host refuses it, and leaves this false;
// a constant all the same, so that the volume's binding group is declared whole).
layout(constant_id = 20) const bool STREAMED = false;
layout(constant_id = 21) const uint ATLAS_PAGES = 1u;
layout(constant_id = 22) const uint ATLAS_PAGE_SLOTS = 1u;
layout(constant_id = 24) const bool LUT_HALF = false;
// The march it replays classifies each sample (`model_lines` refuses a pre-integrated one,
// whose read after a skip is a site this model does not count).
const bool PREINTEGRATED = false;
// Adaptive steps read no site beyond the cell lookup the model counts.
layout(constant_id = 28) const bool ADAPTIVE = false;
// The replayed march is the whole volume's (sort-last parts are not modelled).
const bool CLIPPED = false;

#define MODEL_LINES 1
#define MODEL_GROUP 64u
layout(local_size_x = MODEL_GROUP) in;

// Reads of one site (a trilinear sample: up to 8 words or texels), sites of an iteration (the
// sample, and with shading its gradient's six).
#define SITE_READS 8u
#define SITES 7u
const uint READS = SITE_READS * (SHADING ? SITES : 1u);

// Per read of the round and lane, the line it touched (NONE: the lane did not read it);
// per lane, the macro cell it looked up.
shared uint round_lines[SITE_READS * SITES * MODEL_GROUP];
shared uint round_cells[MODEL_GROUP];
// Whether a lane of the workgroup still marches, by round parity.
shared uint busy[2];

uint model_read_at = 0u;
void model_read(uint line) {
    if (model_read_at < READS) round_lines[model_read_at * MODEL_GROUP + gl_LocalInvocationIndex] = line;
    model_read_at += 1u;
}
#define MODEL_READ(line) model_read(line)
#define MODEL_SITE(site) model_read_at = (site) * SITE_READS
#define MODEL_CELL(index) round_cells[gl_LocalInvocationIndex] = (index)

#include "volume_bindings.glsl"
#include "raycast_common.glsl"
#include "lut.glsl"

// Per invocation of the sampling dispatch: (ray steps, pixel or NONE, the sub-pixel position's
// x and y as float bits).
layout(std430, set = 0, binding = 10) readonly buffer Invocations { uvec4 invocations[]; };
// What the rounds counted (`ModelLinesStats`), 64-bit sums as low and high words.
layout(std430, set = 0, binding = 11) buffer Lines {
    uint lines_low;        // distinct lines over (warp, round, read) with an active lane
    uint lines_high;
    uint requests_low;     // (warp, round, read) with an active lane: the warp's load instructions
    uint requests_high;
    uint cells_low;        // distinct macro cells over (warp, round)
    uint cells_high;
    uint rounds_low;       // (warp, round) with a lane marching: the warp's march iterations
    uint rounds_high;
    uint steps_low;        // the replayed steps of every lane (the recorded ones, where no mismatch)
    uint steps_high;
    uint mismatches;       // lanes whose replay took other steps than they recorded
} stats;

// The first workgroup's rounds as read (tests): per round, per read and then the macro cell,
// per lane, the line (or cell) or NONE.
layout(std430, set = 0, binding = 12) writeonly buffer Trace { uint trace[]; };

layout(push_constant) uniform Push {
    uint invocations;   // of the sampling dispatch (whole workgroups)
    uint group;         // the sampling kernel's workgroup size
    uint lanes;         // the modelled warp width (a power of two up to 64)
    uint width;         // the image's width (pixels to x, y)
    uint trace_rounds;  // rounds of the first workgroup written to `trace` (0: none)
} push;

#include "march.glsl"

// A 64-bit atomic add from 32-bit atomics: the add that wraps the low word carries.
#define ADD64(field, value) { uint before = atomicAdd(stats.field##_low, value); if (before + (value) < before) atomicAdd(stats.field##_high, 1u); }

void main() {
    // This workgroup's 64 invocations: chunk `chunk` of sampling workgroup `group`.
    uint chunks = (push.group + MODEL_GROUP - 1u) / MODEL_GROUP;
    uint group = gl_WorkGroupID.x / chunks;
    uint local = (gl_WorkGroupID.x - group * chunks) * MODEL_GROUP + gl_LocalInvocationIndex;
    bool present = group < push.invocations / push.group && local < push.group;
    uvec4 recorded = present ? invocations[group * push.group + local] : uvec4(0u, NONE, 0u, 0u);
    bool live = recorded.y != NONE;
    March m;
    m.running = false;
    m.steps = 0u;
    if (live) {
        bool hit;
        vec2 xy = vec2(recorded.y % push.width, recorded.y / push.width);
        m = march_begin(xy + uintBitsToFloat(recorded.zw), hit);
    }
    uint me = gl_LocalInvocationIndex;
    // The modelled warp's first lane in this workgroup (warps lie within a sampling workgroup,
    // and 64 is a multiple of their width).
    uint first = me - me % push.lanes;
    uint lines = 0u, requests = 0u, cells = 0u, rounds = 0u;
    if (me == 0u) busy[0] = 0u;
    barrier();
    // Two barriers a round: after the march (its slots written, `busy` set), after the
    // counting (before the next round clears the slots). A lane writes only its own slots.
    for (uint round = 0u;; round++) {
        for (uint r = 0u; r < READS; r++) round_lines[r * MODEL_GROUP + me] = NONE;
        round_cells[me] = NONE;
        if (m.running) {
            march_next(m);
            busy[round & 1u] = 1u;
        }
        barrier();
        if (busy[round & 1u] == 0u) break;
        // The next round's flag, cleared before anyone can set it (after the next barrier).
        if (me == 0u) busy[(round + 1u) & 1u] = 0u;
        if (gl_WorkGroupID.x == 0u && round < push.trace_rounds) {
            for (uint r = 0u; r < READS; r++) trace[(round * (READS + 1u) + r) * MODEL_GROUP + me] = round_lines[r * MODEL_GROUP + me];
            trace[(round * (READS + 1u) + READS) * MODEL_GROUP + me] = round_cells[me];
        }
        // Each lane counts the reads at which it is the first of its warp to touch its line,
        // and the first lane active at a read counts the request.
        for (uint r = 0u; r < READS; r++) {
            uint line = round_lines[r * MODEL_GROUP + me];
            if (line == NONE) continue;
            bool new_line = true, first_active = true;
            for (uint j = first; j < me; j++) {
                uint other = round_lines[r * MODEL_GROUP + j];
                first_active = first_active && other == NONE;
                new_line = new_line && other != line;
            }
            lines += new_line ? 1u : 0u;
            requests += first_active ? 1u : 0u;
        }
        // Its macro cell, where it is the first of its warp to look that cell up.
        uint cell = round_cells[me];
        if (cell != NONE) {
            bool new_cell = true;
            for (uint j = first; j < me; j++) new_cell = new_cell && round_cells[j] != cell;
            cells += new_cell ? 1u : 0u;
        }
        // The warp's round counts once, at its first lane that did an iteration's work (looked
        // up a macro cell, or read the sample's first word: every iteration does one of them).
        bool worked = cell != NONE || round_lines[me] != NONE;
        for (uint j = first; j < me && worked; j++) worked = round_cells[j] == NONE && round_lines[j] == NONE;
        rounds += worked ? 1u : 0u;
        // The next round clears the slots only after everyone has counted.
        barrier();
    }
    if (live && m.steps != recorded.x) atomicAdd(stats.mismatches, 1u);
    if (lines > 0u) ADD64(lines, lines);
    if (requests > 0u) ADD64(requests, requests);
    if (cells > 0u) ADD64(cells, cells);
    if (rounds > 0u) ADD64(rounds, rounds);
    if (m.steps > 0u) ADD64(steps, m.steps);
}
