#version 460
// sort_histogram: per workgroup block of SORT_BLOCK keys, the count of each 8-bit digit,
// stored digit-major (histogram[digit * blocks + block]) so one exclusive scan of the whole
// array gives every block's first destination for every digit.
#extension GL_GOOGLE_include_directive : require
#include "radix.glsl"

layout(local_size_x = SORT_GROUP) in;

layout(std430, set = 0, binding = 0) readonly buffer Keys { uint keys[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Histogram { uint histogram[]; };

layout(push_constant) uniform Push { uint count; uint shift; uint blocks; } push;

void main() {
    uint tid = gl_LocalInvocationIndex;
    uint block = gl_WorkGroupID.x;
    for (uint d = tid; d < RADIX; d += SORT_GROUP) sort_running[d] = 0u;
    barrier();
    for (uint chunk = 0u; chunk < SORT_CHUNKS; ++chunk) {
        // Counting does not depend on order: elements by gl_LocalInvocationIndex.
        uint i = block * SORT_BLOCK + chunk * SORT_GROUP + tid;
        histogram_add(i < push.count ? digit_of(keys[i], push.shift) : NO_DIGIT);
    }
    barrier();
    for (uint d = tid; d < RADIX; d += SORT_GROUP) histogram[d * push.blocks + block] = sort_running[d];
}
