// Building blocks of the LSD radix sort (8-bit digits), shared by the one-workgroup
// `sort_small` kernel and the multi-workgroup `sort_histogram` / `sort_scan` / `sort_scatter`.
// Every function here must be called by the whole workgroup in uniform control flow.
// Needs subgroups of at least SORT_GROUP / SORT_MAX_SUBGROUPS = 8 lanes (the host checks).
#ifndef RADIX_GLSL
#define RADIX_GLSL

#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_GOOGLE_include_directive : require
#include "scan.glsl"

#define RADIX 256u
#define SORT_GROUP 128u
#define SORT_MAX_SUBGROUPS 16u
// Elements one workgroup of the multi-workgroup path owns (SORT_CHUNKS chunks of SORT_GROUP).
#define SORT_CHUNKS 8u
#define SORT_BLOCK (SORT_GROUP * SORT_CHUNKS)
// "No element": invocations past the end carry this digit and are ranked nowhere.
#define NO_DIGIT RADIX

shared uint sort_subgroup_counts[SORT_MAX_SUBGROUPS][RADIX];
shared uint sort_running[RADIX];

// The lanes of this subgroup whose digit equals ours (9 bits: NO_DIGIT matches only itself).
uvec4 digit_match(uint digit) {
    uvec4 same = subgroupBallot(true);
    for (uint bit = 0u; bit < 9u; ++bit) {
        bool set = ((digit >> bit) & 1u) != 0u;
        uvec4 lanes = subgroupBallot(set);
        same &= set ? lanes : ~lanes;
    }
    return same;
}

// Adds each present digit once per subgroup (the lowest matching lane adds the count).
void histogram_add(uint digit) {
    uvec4 same = digit_match(digit);
    if (digit != NO_DIGIT && subgroupBallotFindLSB(same) == gl_SubgroupInvocationID) {
        atomicAdd(sort_running[digit], subgroupBallotBitCount(same));
    }
}

// Stable destination of this invocation's element among the elements of this chunk and of
// the earlier chunks (counted in sort_running) with the same digit. Elements keep their order:
// lanes by lane index, subgroups by subgroup index, chunks in call order.
uint chunk_rank(uint digit) {
    uvec4 same = digit_match(digit);
    uint lane_rank = subgroupBallotExclusiveBitCount(same);
    uint count = subgroupBallotBitCount(same);
    bool leader = subgroupBallotFindLSB(same) == gl_SubgroupInvocationID;
    barrier();
    for (uint i = gl_LocalInvocationIndex; i < SORT_MAX_SUBGROUPS * RADIX; i += SORT_GROUP) {
        sort_subgroup_counts[i / RADIX][i % RADIX] = 0u;
    }
    barrier();
    if (leader && digit != NO_DIGIT) sort_subgroup_counts[gl_SubgroupID][digit] = count;
    barrier();
    for (uint d = gl_LocalInvocationIndex; d < RADIX; d += SORT_GROUP) {
        uint sum = sort_running[d];
        for (uint sg = 0u; sg < gl_NumSubgroups; ++sg) {
            uint c = sort_subgroup_counts[sg][d];
            sort_subgroup_counts[sg][d] = sum;
            sum += c;
        }
        sort_running[d] = sum;
    }
    barrier();
    return digit == NO_DIGIT ? 0u : sort_subgroup_counts[gl_SubgroupID][digit] + lane_rank;
}

uint digit_of(uint key, uint shift) {
    return (key >> shift) & (RADIX - 1u);
}

#endif
