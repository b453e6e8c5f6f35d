// The coherence counters, one layout for what `sample` counts of the subgroups the device ran
// and what `model_warps` counts of modelled warps (`frameless::sample::CoherenceStats` mirrors
// it). Include with COHERENCE_BINDING defined; 64-bit sums as low and high words.
layout(std430, set = 0, binding = COHERENCE_BINDING) buffer Coherence {
    uint steps_low;       // steps taken by all lanes
    uint steps_high;
    uint slots_low;       // sum over warps of (most steps of a lane) x warp width
    uint slots_high;
    uint subgroups;       // warps that marched at least one step
    uint histogram[UTILISATION_BINS]; // those warps by utilisation, bins of 1/20
    uint spread_low;      // sum over live lanes of the L1 pixel distance to their warp's
    uint spread_high;     //   centroid (integer, floored): how far apart a warp's rays start
    uint lanes_low;       // live lanes counted in spread
    uint lanes_high;
} coherence;

// 64-bit atomic adds from 32-bit atomics: the add that wraps the low word carries.
void add_steps(uint value) {
    uint before = atomicAdd(coherence.steps_low, value);
    if (before + value < before) atomicAdd(coherence.steps_high, 1u);
}

void add_slots(uint value) {
    uint before = atomicAdd(coherence.slots_low, value);
    if (before + value < before) atomicAdd(coherence.slots_high, 1u);
}

void add_spread(uint value, uint lanes) {
    uint before = atomicAdd(coherence.spread_low, value);
    if (before + value < before) atomicAdd(coherence.spread_high, 1u);
    before = atomicAdd(coherence.lanes_low, lanes);
    if (before + lanes < before) atomicAdd(coherence.lanes_high, 1u);
}

// One warp of `width` lanes whose lanes took `sum` steps, the slowest `most`: the SIMD
// model's cost, most x width lane slots (the lanes a partial warp did not launch included),
// and its utilisation's bin. A warp that marched no step is not counted.
void count_warp(uint sum, uint most, uint width) {
    if (most == 0u) return;
    uint slots = most * width;
    add_steps(sum);
    add_slots(slots);
    atomicAdd(coherence.subgroups, 1u);
    // Integer bins, so that the CPU reference finds the same (float only for sums that would
    // overflow 32 bits times 20).
    uint bin = sum < (1u << 27) ? sum * UTILISATION_BINS / slots : uint(float(sum) / float(slots) * float(UTILISATION_BINS));
    atomicAdd(coherence.histogram[min(bin, UTILISATION_BINS - 1u)], 1u);
}
