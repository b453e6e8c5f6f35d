#version 460
// seed: the deep buffer seeded from a framed image, so that a frameless renderer taking over
// from framed rendering starts from what the screen shows instead of from its own older
// samples (issue 43 item 4: switching must not flash). Each made pixel gets one new sample:
// the framed image's shown pixel under its centre (the same pixel where the sizes agree),
// at the centre offset, stamped with `iteration`; with DEPTH > 1 in the next layer of its
// ring (the older samples stay as older layers). Only the auto strategy dispatches it, when it
// switches from framed to frameless. Mirrored by `frameless::reference::seed::seed`.
#extension GL_GOOGLE_include_directive : require
#include "deep_buffer.glsl"

#define SEED_GROUP 64u
layout(local_size_x = SEED_GROUP) in;

layout(constant_id = 0) const uint DEPTH = 1u;
layout(constant_id = 1) const bool HALF_COLOUR = false;

layout(std430, set = 0, binding = 0) readonly buffer Framed { vec4 framed[]; };
// f32 colours as four words a sample, or f16 as two words of packed halves.
layout(std430, set = 0, binding = 1) writeonly buffer DeepColour { uint deep_words[]; };
layout(std430, set = 0, binding = 2) writeonly buffer DeepMeta { uvec2 deep_meta[]; };
layout(std430, set = 0, binding = 3) buffer Ring { uint ring[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    uint shown_width;
    uint shown_height;
    uint iteration;
} push;

void main() {
    uint pixels = push.width * push.height;
    uint pixel = gl_GlobalInvocationID.x;
    if (pixel >= pixels) return;
    uint y = pixel / push.width;
    uint x = pixel - y * push.width;
    // The shown pixel under the made pixel's centre, in integers (the reference's exactly).
    uint sx = min(((2u * x + 1u) * push.shown_width) / (2u * push.width), push.shown_width - 1u);
    uint sy = min(((2u * y + 1u) * push.shown_height) / (2u * push.height), push.shown_height - 1u);
    vec4 colour = framed[sy * push.shown_width + sx];
    uint layer = 0u;
    if (DEPTH > 1u) {
        layer = (ring[pixel] + 1u) % DEPTH;
        ring[pixel] = layer;
    }
    uint index = layer * pixels + pixel;
    if (HALF_COLOUR) {
        deep_words[2u * index] = packHalf2x16(colour.rg);
        deep_words[2u * index + 1u] = packHalf2x16(colour.ba);
    } else {
        uvec4 bits = floatBitsToUint(colour);
        deep_words[4u * index] = bits.x;
        deep_words[4u * index + 1u] = bits.y;
        deep_words[4u * index + 2u] = bits.z;
        deep_words[4u * index + 3u] = bits.w;
    }
    deep_meta[index] = uvec2(push.iteration, pack_offset(vec2(0.5)));
}
