#version 460
// sort_rank: the stable sort of a few (key, value) pairs by counting. Each invocation owns
// one pair and reads every key: its destination is the number of pairs that come before it,
// those with a smaller key and those with an equal key at a smaller index. Quadratic work,
// but no barrier, no subgroup operation and one dispatch of as many workgroups as the input
// fills, where the radix sort takes twelve dispatches (on a CPU device its scans run on one
// thread). The pairs are read from the scratch pairs (the host copies them there first) and
// written to the pairs.
#extension GL_GOOGLE_include_directive : require
#include "interface.glsl"

layout(local_size_x = SORT_RANK_GROUP) in;

layout(set = 0, binding = 0) uniform usamplerBuffer keys_in;
layout(set = 0, binding = 1) uniform usamplerBuffer values_in;
layout(std430, set = 0, binding = 2) writeonly buffer KeysOut { uint keys_out[]; };
layout(std430, set = 0, binding = 3) writeonly buffer ValuesOut { uint values_out[]; };

layout(push_constant) uniform Push { uint count; } push;

void main() {
    uint count = push.count;
    uint i = gl_GlobalInvocationID.x;
    bool live = i < count;
    uint key = texelFetch(keys_in, int(min(i, count - 1u))).r;
    // Pairs before this one: smaller keys anywhere, equal keys at a smaller index. Split at i
    // so that each loop makes one comparison a key: before i a key <= ours comes first, after
    // i only a key < ours does.
    uint before = 0u;
    uint split = min(i, count);
    for (uint j = 0u; j < split; ++j) before += texelFetch(keys_in, int(j)).r <= key ? 1u : 0u;
    for (uint j = split + 1u; j < count; ++j) before += texelFetch(keys_in, int(j)).r < key ? 1u : 0u;
    if (live) {
        keys_out[before] = key;
        values_out[before] = texelFetch(values_in, int(i)).r;
    }
}
