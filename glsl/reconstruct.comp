#version 460
// reconstruct, raw mode (thesis 4.1.2): each pixel shows its newest sample, the background
// where it has none yet.
#extension GL_GOOGLE_include_directive : require
#include "deep_buffer.glsl"

layout(constant_id = 0) const uint DEPTH = 1u;

#define RECONSTRUCT_GROUP 64u
layout(local_size_x = RECONSTRUCT_GROUP) in;

layout(std430, set = 0, binding = 0) readonly buffer DeepColour { vec4 deep_colour[]; };
layout(std430, set = 0, binding = 1) readonly buffer DeepMeta { uvec2 deep_meta[]; };
layout(std430, set = 0, binding = 2) readonly buffer Ring { uint ring[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Image { vec4 image[]; };

layout(push_constant) uniform Push { vec4 background; uint pixels; } push;

void main() {
    uint pixel = gl_GlobalInvocationID.x;
    if (pixel >= push.pixels) return;
    uint layer = DEPTH > 1u ? ring[pixel] : 0u;
    uint index = layer * push.pixels + pixel;
    bool valid = (deep_meta[index].y & SAMPLE_VALID) != 0u;
    image[pixel] = valid ? deep_colour[index] : vec4(push.background.rgb, 0.0);
}
