#version 460
// sort_scan: exclusive prefix sum of the whole digit-major histogram in one workgroup;
// each invocation owns a contiguous run, runs are offset by a workgroup scan of their sums.
#extension GL_GOOGLE_include_directive : require
#include "radix.glsl"

layout(local_size_x = SORT_GROUP) in;

layout(std430, set = 0, binding = 0) buffer Histogram { uint histogram[]; };

layout(push_constant) uniform Push { uint entries; } push;

void main() {
    uint run = (push.entries + SORT_GROUP - 1u) / SORT_GROUP;
    // Runs are owned in slot order, the order of `workgroup_exclusive_add`.
    uint first = workgroup_slot() * run;
    uint last = min(first + run, push.entries);
    uint sum = 0u;
    for (uint i = first; i < last; ++i) sum += histogram[i];
    uint total;
    uint offset = workgroup_exclusive_add(sum, total);
    for (uint i = first; i < last; ++i) {
        uint count = histogram[i];
        histogram[i] = offset;
        offset += count;
    }
}
