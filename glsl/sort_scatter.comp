#version 460
// sort_scatter: moves each (key, value) of a block to its stable destination: the block's
// scanned start for its digit plus its rank among earlier elements of the block with that digit.
#extension GL_GOOGLE_include_directive : require
#include "radix.glsl"

layout(local_size_x = SORT_GROUP) in;

layout(std430, set = 0, binding = 0) readonly buffer KeysIn { uint keys_in[]; };
layout(std430, set = 0, binding = 1) readonly buffer ValuesIn { uint values_in[]; };
layout(std430, set = 0, binding = 2) readonly buffer Histogram { uint histogram[]; };
layout(std430, set = 0, binding = 3) writeonly buffer KeysOut { uint keys_out[]; };
layout(std430, set = 0, binding = 4) writeonly buffer ValuesOut { uint values_out[]; };

layout(push_constant) uniform Push { uint count; uint shift; uint blocks; } push;

void main() {
    uint tid = gl_LocalInvocationIndex;
    // Elements are owned in slot order, the order in which `chunk_rank` is stable.
    uint slot = workgroup_slot();
    uint block = gl_WorkGroupID.x;
    for (uint d = tid; d < RADIX; d += SORT_GROUP) sort_running[d] = histogram[d * push.blocks + block];
    barrier();
    for (uint chunk = 0u; chunk < SORT_CHUNKS; ++chunk) {
        uint i = block * SORT_BLOCK + chunk * SORT_GROUP + slot;
        uint key = 0u;
        uint digit = NO_DIGIT;
        if (i < push.count) {
            key = keys_in[i];
            digit = digit_of(key, push.shift);
        }
        uint destination = chunk_rank(digit);
        if (i < push.count) {
            keys_out[destination] = key;
            values_out[destination] = values_in[i];
        }
    }
}
