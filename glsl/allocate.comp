#version 460
// allocate (sampler.allocation = "score", beyond the thesis): how many of the next
// iteration's runs (the subgroup-wide blocks of coherent sampling) each leaf gets. A quarter
// of them (ALLOCATION_FLOOR_PERCENT) are spread evenly, so that leaves with a low score or
// none still notice change; the rest follow the leaves' scores from the last `assess`. Run
// r belongs to the leaf l with run_start[l] <= r < run_start[l + 1], where run_start[l] is
// floor(runs x S_l + phase), S_l the leaves' shares before l: systematic rounding, so each
// leaf gets the floor or the ceiling of its share, the phase (moving with the iteration)
// deciding which, and the starts add up to exactly `runs`. One workgroup: each invocation
// sums a contiguous chunk of leaves in order, so that the float sums have one order, which
// `reference::allocate` follows. Scores that are not positive (NaN among them) weigh 0.
#extension GL_GOOGLE_include_directive : require
#include "interface.glsl"

layout(local_size_x = ALLOCATE_GROUP) in;

layout(std430, set = 0, binding = 0) readonly buffer Scores { float leaf_score[]; };
layout(std430, set = 0, binding = 1) writeonly buffer RunStart { uint run_start[]; };

layout(push_constant) uniform Push {
    uint leaf_count;
    uint runs;
    float phase;
} push;

shared float partial[ALLOCATE_GROUP];

float weight(uint leaf) {
    float score = leaf_score[leaf];
    return score > 0.0 ? min(score, 1e30) : 0.0;
}

void main() {
    uint t = gl_LocalInvocationIndex;
    uint n = push.leaf_count;
    uint chunk = (n + ALLOCATE_GROUP - 1u) / ALLOCATE_GROUP;
    uint first = min(t * chunk, n);
    uint last = min(first + chunk, n);
    float sum = 0.0;
    for (uint leaf = first; leaf < last; ++leaf) sum += weight(leaf);
    partial[t] = sum;
    barrier();
    // The chunks' sums in chunk order: the total, and what comes before this chunk.
    float before = 0.0;
    float total = 0.0;
    for (uint j = 0u; j < ALLOCATE_GROUP; ++j) {
        if (j == t) before = total;
        total += partial[j];
    }
    float floor_share = float(ALLOCATION_FLOOR_PERCENT) / 100.0;
    float even = total > 0.0 ? floor_share / float(n) : 1.0 / float(n);
    float scale = total > 0.0 ? (1.0 - floor_share) / total : 0.0;
    float runs = float(push.runs);
    float cumulative = before;
    for (uint leaf = first; leaf < last; ++leaf) {
        precise float share = float(leaf) * even + cumulative * scale;
        precise float start = runs * share + push.phase;
        run_start[leaf] = min(uint(start), push.runs);
        cumulative += weight(leaf);
    }
    if (t == 0u) run_start[n] = push.runs;
}
