#version 460
// upscale: the reconstructed image, made at a smaller size than it is shown
// (`sampler.image_sample_distance` D > 1: the loop samples and reconstructs an image of about
// 1/D the width and height), interpolated bilinearly to the shown size, as VTK shows the
// coarse image its interactive mode makes. The centre of shown pixel x lies at
// (x + 1/2) w / W - 1/2 in the made image's pixels (w of them across, W shown), clamped to its
// first and last pixel centres. Dispatched only when D > 1. Mirrored by
// `frameless::reference::upscale`.
// One invocation a made pixel: it fetches the four made pixels of the cell it is the top-left
// corner of once and writes every shown pixel whose position falls in that cell (about D^2 of
// them), where one invocation a shown pixel would fetch the same four for each.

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

// Where shown pixel x's centre lies in the made image along one axis (`scale` = made / shown
// pixels, `last` the made image's last pixel centre).
float position(uint x, float scale, float last) {
    return clamp((float(x) + 0.5) * scale - 0.5, 0.0, last);
}

// The first shown pixel (of `shown`) whose position lies at or past made pixel k, from the
// inverse of `position` and corrected against it, so that each shown pixel has exactly the
// made pixel `uint(position(x))` as its cell.
uint first_at(uint k, float scale, float last, uint shown) {
    if (k == 0u) return 0u;
    uint x = uint(clamp(ceil((float(k) + 0.5) / scale - 0.5), 0.0, float(shown)));
    while (x > 0u && uint(position(x - 1u, scale, last)) >= k) x -= 1u;
    while (x < shown && uint(position(x, scale, last)) < k) x += 1u;
    return x;
}

void main() {
    uint cell = gl_GlobalInvocationID.x;
    if (cell >= push.width * push.height) return;
    uint j = cell / push.width;
    uint i = cell - j * push.width;
    vec2 scale = vec2(float(push.width) / float(push.shown_width), float(push.height) / float(push.shown_height));
    vec2 last = vec2(float(push.width - 1u), float(push.height - 1u));
    uint x_begin = first_at(i, scale.x, last.x, push.shown_width);
    uint x_end = first_at(i + 1u, scale.x, last.x, push.shown_width);
    uint y_begin = first_at(j, scale.y, last.y, push.shown_height);
    uint y_end = first_at(j + 1u, scale.y, last.y, push.shown_height);
    if (x_begin >= x_end || y_begin >= y_end) return;
    uint i1 = min(i + 1u, push.width - 1u);
    uint j1 = min(j + 1u, push.height - 1u);
    vec4 c00 = made(j * push.width + i);
    vec4 c10 = made(j * push.width + i1);
    vec4 c01 = made(j1 * push.width + i);
    vec4 c11 = made(j1 * push.width + i1);
    for (uint y = y_begin; y < y_end; y++) {
        float fy = position(y, scale.y, last.y) - float(j);
        for (uint x = x_begin; x < x_end; x++) {
            float fx = position(x, scale.x, last.x) - float(i);
            vec4 top = c00 + fx * (c10 - c00);
            vec4 bottom = c01 + fx * (c11 - c01);
            shown[y * push.shown_width + x] = top + fy * (bottom - top);
        }
    }
}
