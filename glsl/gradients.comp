#version 460
// gradients (for Dayal's filter, thesis 2.4.1 and 4.1.1): after `sample`, for every pixel whose
// newest sample was taken in this iteration, the spatial gradients g_x, g_y (mean absolute
// luminance difference to the newest samples of the left/right and upper/lower neighbours,
// the border clamped, a neighbour without a sample counting as equal) and the temporal
// gradient g_t (luminance change since the pixel's previous newest sample, per iteration).
// A pass of its own so that it reads a finished deep buffer: inside `sample` the neighbours
// are being written, and the result would depend on the order invocations run in.
// Mirrored by `frameless::reference::gradients`.
#extension GL_GOOGLE_include_directive : require
#include "deep_buffer.glsl"

layout(constant_id = 0) const uint DEPTH = 1u;
layout(constant_id = 1) const bool HALF_COLOUR = false;

#define GRADIENTS_GROUP 64u
layout(local_size_x = GRADIENTS_GROUP) in;

// PixelGradient: interface.glsl.

// The deep buffer, read as words through texel views (deep_colour.glsl).
layout(set = 0, binding = 0) uniform usamplerBuffer deep_colour_quads;
layout(set = 0, binding = 1) uniform usamplerBuffer deep_meta_pairs;
layout(set = 0, binding = 2) uniform usamplerBuffer deep_ring_words;
layout(std430, set = 0, binding = 3) buffer Gradients { PixelGradient gradients[]; };
layout(set = 0, binding = 4) uniform usamplerBuffer deep_colour_half_words;

layout(push_constant) uniform Push {
    uint width;
    uint height;
    uint iteration;
} push;

#include "deep_colour.glsl"

uint newest_index(uint pixel) {
    return (DEPTH > 1u ? load_ring(pixel) : 0u) * (push.width * push.height) + pixel;
}

// |luminance(newest sample of `pixel`) - here|, 0 where the pixel has none.
float difference(uint pixel, float here) {
    uint index = newest_index(pixel);
    if ((load_meta(index).y & SAMPLE_VALID) == 0u) return 0.0;
    return abs(luminance(load_colour(index).rgb) - here);
}

void main() {
    uint pixel = gl_GlobalInvocationID.x;
    if (pixel >= push.width * push.height) return;
    uint newest = newest_index(pixel);
    uvec2 meta = load_meta(newest);
    if ((meta.y & SAMPLE_VALID) == 0u || meta.x != push.iteration) return;
    float here = luminance(load_colour(newest).rgb);
    uint x = pixel % push.width;
    uint y = pixel / push.width;
    uint left = y * push.width + (x > 0u ? x - 1u : x);
    uint right = y * push.width + min(x + 1u, push.width - 1u);
    uint up = (y > 0u ? y - 1u : y) * push.width + x;
    uint down = min(y + 1u, push.height - 1u) * push.width + x;
    float gx = 0.5 * (difference(left, here) + difference(right, here));
    float gy = 0.5 * (difference(up, here) + difference(down, here));
    PixelGradient before = gradients[pixel];
    float gt = 0.0;
    if (before.history.y != 0u) {
        uint age = max(sample_age(push.iteration, before.history.x), 1u);
        gt = abs(here - before.g.w) / float(age);
    }
    gradients[pixel] = PixelGradient(vec4(gx, gy, gt, here), uvec4(push.iteration, 1u, 0u, 0u));
}
