#version 460
// model_warps: the sampler's SIMD utilisation as a device whose warps have `lanes` lanes would
// see it, from what every invocation of the last `sample` dispatch did (its ray steps and its
// pixel, `invocations`). A device forms its warps of consecutive local invocation indices, the
// last warp of a workgroup partial where the workgroup is not a multiple of the width; each
// warp runs its march until its slowest lane ends. One invocation a modelled warp, its lanes
// read one after another: the figures do not depend on the subgroups of the device that runs
// this kernel. At the width that device delivers, they are the native counter's, bit for bit
// (tests/frameless_gpu.rs). Mirrored by `frameless::reference::model_warps`.
#extension GL_GOOGLE_include_directive : require
#include "interface.glsl"

#define MODEL_GROUP 64u
layout(local_size_x = MODEL_GROUP) in;

// (ray steps, pixel or NONE, the sub-pixel offset) per invocation of the sampling dispatch.
layout(std430, set = 0, binding = 0) readonly buffer Invocations { uvec4 invocations[]; };
#define COHERENCE_BINDING 1
#include "coherence.glsl"

layout(push_constant) uniform Push {
    uint invocations;   // of the sampling dispatch (whole workgroups)
    uint group;         // the sampling kernel's workgroup size
    uint lanes;         // the modelled warp width
    uint width;         // the image's width (pixels to x, y)
} push;

void main() {
    uint warps_a_group = (push.group + push.lanes - 1u) / push.lanes;
    uint warp = gl_GlobalInvocationID.x;
    uint group = warp / warps_a_group;
    if (group >= push.invocations / push.group) return;
    uint first_local = (warp - group * warps_a_group) * push.lanes;
    uint first = group * push.group + first_local;
    uint count = min(push.lanes, push.group - first_local);
    uint sum = 0u;
    uint most = 0u;
    uint live = 0u;
    uvec2 total = uvec2(0u);
    for (uint k = 0u; k < count; k++) {
        uvec2 lane = invocations[first + k].xy;
        sum += lane.x;
        most = max(most, lane.x);
        if (lane.y != NONE) {
            live++;
            total += uvec2(lane.y % push.width, lane.y / push.width);
        }
    }
    count_warp(sum, most, push.lanes);
    if (live == 0u) return;
    // The spread of the live lanes' pixels around their centroid (floored), L1.
    uvec2 middle = total / live;
    uint spread = 0u;
    for (uint k = 0u; k < count; k++) {
        uint pixel = invocations[first + k].y;
        if (pixel == NONE) continue;
        uvec2 xy = uvec2(pixel % push.width, pixel / push.width);
        uvec2 d = max(xy, middle) - min(xy, middle);
        spread += d.x + d.y;
    }
    add_spread(spread, live);
}
