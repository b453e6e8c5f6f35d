#version 460
// upscale: the reconstructed image, made at a smaller size than it is shown at
// (`sampler.image_sample_distance` D > 1: the loop samples and reconstructs an image of about
// 1/D the width and height), interpolated bilinearly to the shown size, as VTK shows the
// coarse image its interactive mode makes. The centre of shown pixel x lies at
// (x + 1/2) w / W - 1/2 in the made image's pixels (w of them across, W shown), clamped to its
// first and last pixel centres. Dispatched only when D > 1. Mirrored by
// `frameless::reference::upscale`.

#define UPSCALE_GROUP 64u
layout(local_size_x = UPSCALE_GROUP) in;

// The made image's colours through its texel view (a gather on a CPU device, where a
// storage-buffer read at a per-lane address is a bounds-checked load per lane).
layout(set = 0, binding = 0) uniform usamplerBuffer made_quads;
layout(std430, set = 0, binding = 1) writeonly buffer Shown { vec4 shown[]; };

layout(push_constant) uniform Push {
    uint width;         // the made image
    uint height;
    uint shown_width;   // the shown image
    uint shown_height;
} push;

vec4 made(uint i) {
    return uintBitsToFloat(texelFetch(made_quads, int(i)));
}

void main() {
    uint pixel = gl_GlobalInvocationID.x;
    if (pixel >= push.shown_width * push.shown_height) return;
    uint y = pixel / push.shown_width;
    uint x = pixel - y * push.shown_width;
    vec2 scale = vec2(float(push.width) / float(push.shown_width), float(push.height) / float(push.shown_height));
    vec2 last = vec2(float(push.width - 1u), float(push.height - 1u));
    vec2 at = clamp((vec2(float(x), float(y)) + 0.5) * scale - 0.5, vec2(0.0), last);
    uvec2 i0 = uvec2(at);
    uvec2 i1 = min(i0 + 1u, uvec2(push.width - 1u, push.height - 1u));
    vec2 f = at - vec2(i0);
    vec4 c00 = made(i0.y * push.width + i0.x);
    vec4 c10 = made(i0.y * push.width + i1.x);
    vec4 c01 = made(i1.y * push.width + i0.x);
    vec4 c11 = made(i1.y * push.width + i1.x);
    vec4 top = c00 + f.x * (c10 - c00);
    vec4 bottom = c01 + f.x * (c11 - c01);
    shown[pixel] = top + f.y * (bottom - top);
}
