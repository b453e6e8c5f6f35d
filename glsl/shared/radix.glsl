// Building blocks of the LSD radix sort (8-bit digits) of `sort_histogram` / `sort_scan` /
// `sort_scatter`.
// Every function here must be called by the whole workgroup in uniform control flow.
// Any subgroup width (1 to 128 lanes) and partial subgroups are allowed: ranks count the
// lanes a ballot sees, and subgroups are taken SORT_MAX_SUBGROUPS at a time. Elements are
// indexed by `workgroup_slot()`, the order in which the ranks are stable.
#ifndef RADIX_GLSL
#define RADIX_GLSL

#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_GOOGLE_include_directive : require
#include "scan.glsl"
#include "interface.glsl"

#define RADIX 256u
// Subgroups ranked per round of `chunk_rank`: every subgroup at 4 lanes and more in one.
#define SORT_MAX_SUBGROUPS 32u
// SORT_GROUP, SORT_CHUNKS and SORT_BLOCK: interface.glsl.
// "No element": invocations past the end carry this digit and are ranked nowhere.
#define NO_DIGIT RADIX
// Per-subgroup digit counts, four 8-bit counts to a word (a count is at most the 128 lanes
// of a chunk, and so is an exclusive prefix over the subgroups of a chunk).
#define SORT_COUNT_WORDS (RADIX / 4u)

shared uint sort_subgroup_counts[SORT_MAX_SUBGROUPS][SORT_COUNT_WORDS];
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
    uint destination = 0u;
    for (uint first = 0u; first < gl_NumSubgroups; first += SORT_MAX_SUBGROUPS) {
        bool mine = gl_SubgroupID >= first && gl_SubgroupID < first + SORT_MAX_SUBGROUPS;
        // Only this round's subgroups' rows are used: only they are cleared.
        uint rounds = min(SORT_MAX_SUBGROUPS, gl_NumSubgroups - first);
        barrier();
        for (uint i = gl_LocalInvocationIndex; i < rounds * SORT_COUNT_WORDS; i += SORT_GROUP) {
            sort_subgroup_counts[i / SORT_COUNT_WORDS][i % SORT_COUNT_WORDS] = 0u;
        }
        barrier();
        if (mine && leader && digit != NO_DIGIT) {
            atomicOr(sort_subgroup_counts[gl_SubgroupID - first][digit / 4u], count << (8u * (digit % 4u)));
        }
        barrier();
        // Each of the first SORT_COUNT_WORDS invocations turns four digits' counts into
        // exclusive prefixes over this round's subgroups (bytewise: no byte exceeds 128).
        uint totals = 0u;
        if (gl_LocalInvocationIndex < SORT_COUNT_WORDS) {
            uint w = gl_LocalInvocationIndex;
            for (uint sg = 0u; sg < rounds; ++sg) {
                uint c = sort_subgroup_counts[sg][w];
                sort_subgroup_counts[sg][w] = totals;
                totals += c;
            }
        }
        barrier();
        if (mine && digit != NO_DIGIT) {
            uint prefix = (sort_subgroup_counts[gl_SubgroupID - first][digit / 4u] >> (8u * (digit % 4u))) & 0xFFu;
            destination = sort_running[digit] + prefix + lane_rank;
        }
        barrier();
        if (gl_LocalInvocationIndex < SORT_COUNT_WORDS) {
            for (uint k = 0u; k < 4u; ++k) sort_running[4u * gl_LocalInvocationIndex + k] += (totals >> (8u * k)) & 0xFFu;
        }
    }
    barrier();
    return destination;
}

uint digit_of(uint key, uint shift) {
    return (key >> shift) & (RADIX - 1u);
}

#endif
