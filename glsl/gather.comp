#version 460
// gather (sort-first, `distributed::sort_first`): the display rank writes the samples the
// other ranks took (their `sample` stage's lists, one after another) into its deep buffer, as
// its own `sample` stage would have stored them: at depth 1 into the pixel's only layer, above
// that into the next layer of the pixel's ring. A pixel's samples of an iteration all come
// from the one rank that owns its tile, so no two ranks' samples meet at a pixel. Mirrored by
// `frameless::reference::gather::gather`.
#extension GL_GOOGLE_include_directive : require
#include "deep_buffer.glsl"

#define GATHER_GROUP 64u
layout(local_size_x = GATHER_GROUP) in;

layout(constant_id = 0) const uint DEPTH = 1u;
layout(constant_id = 1) const bool HALF_COLOUR = false;

// SHARED_SAMPLE_QUADS quads a sample: (pixel, meta.x, meta.y, 0), the colour's f32 bits.
layout(std430, set = 0, binding = 0) readonly buffer Listed { uvec4 listed[]; };
// f32 colours as four words a sample, or f16 as two words of packed halves.
layout(std430, set = 0, binding = 1) writeonly buffer DeepColour { uint deep_words[]; };
layout(std430, set = 0, binding = 2) writeonly buffer DeepMeta { uvec2 deep_meta[]; };
layout(std430, set = 0, binding = 3) buffer Ring { uint ring[]; };

layout(push_constant) uniform Push {
    uint count;
    uint pixels;
} push;

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= push.count) return;
    uvec4 head = listed[SHARED_SAMPLE_QUADS * k];
    vec4 colour = uintBitsToFloat(listed[SHARED_SAMPLE_QUADS * k + 1u]);
    uint pixel = head.x;
    if (pixel >= push.pixels) return;
    uint layer = 0u;
    if (DEPTH > 1u) {
        // Several samples of one pixel (more samples than a tile has pixels) each take a
        // layer of their own, as `sample` claims them.
        uint expected = ring[pixel];
        while (true) {
            uint next = (expected + 1u) % DEPTH;
            uint seen = atomicCompSwap(ring[pixel], expected, next);
            if (seen == expected) { layer = next; break; }
            expected = seen;
        }
    }
    uint index = layer * push.pixels + pixel;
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
    deep_meta[index] = head.yz;
}
