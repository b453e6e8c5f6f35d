#version 460
// reproject (beyond the thesis; issue 18): when the camera changes, the deep buffer's samples
// move with it instead of waiting to be replaced. Each sample is forward-warped: the point its
// ray showed (the ray through its pixel and sub-pixel offset in the previous view, at its
// distance from the eye; a direction where it met no matter) is projected into the current
// view, and lands at a pixel and offset there. A sample covers the 2x2 pixels nearest its
// landing point (its bilinear footprint): the pixel it lands in directly, the three beside it
// as a splat, so that the gaps forward warping leaves where the image stretches are filled.
// Per pixel a direct landing beats a splat, then the newest sample wins, of equally new ones
// the nearest, of equally near ones the lowest index; it becomes the pixel's only sample
// (layer 0). A pixel nothing covers is a hole: no valid sample, which the filters already
// treat as empty. The samples keep their iterations, so the filters see them as stale (older
// than the camera change) and the sampler replaces them.
//
// Three passes, one pipeline each (PASS):
//   0 claim   per sample: warps it once, keeps where it lands (`landing`), and the smallest
//             key (splat, age, distance) of what covers each pixel
//   1 elect   per sample: of the samples with that key, the lowest index
//   2 gather  per pixel: the elected sample, with its offset from the pixel, into `landed`
// The host then copies `landed` into layer 0 and marks the older layers empty. Mirrored by
// `frameless::reference::reproject`.
#extension GL_GOOGLE_include_directive : require
#include "deep_buffer.glsl"

layout(constant_id = 0) const uint PASS = 0u;
layout(constant_id = 1) const bool HALF_COLOUR = false;

// One invocation per pixel and layer (claim, elect) or pixel (gather), in 8x8 tiles: the
// pixel follows from the invocation's x and y without an integer division (scalarized on
// CPU devices), and neighbouring invocations warp neighbouring samples.
layout(local_size_x = 64) in;

// The warp, read by every sample alike: a uniform block (one scalar load a field on a CPU
// device). The deep buffer is read as words through texel views (deep_colour.glsl).
layout(std140, set = 0, binding = 0) uniform Warp { WarpParams view; };
#define DEEP_NO_RING
layout(set = 0, binding = 1) uniform usamplerBuffer deep_meta_words;
layout(set = 0, binding = 2) uniform usamplerBuffer deep_distance_words;
layout(std430, set = 0, binding = 3) buffer Claim { uint claim[]; };
layout(std430, set = 0, binding = 4) buffer Winner { uint winner[]; };
layout(set = 0, binding = 5) uniform usamplerBuffer deep_colour_words;
layout(set = 0, binding = 6) uniform usamplerBuffer deep_colour_half_words;
layout(std430, set = 0, binding = 7) writeonly buffer LandedColour { vec4 landed_colour[]; };
layout(std430, set = 0, binding = 8) writeonly buffer LandedColourHalf { uvec2 landed_colour_half[]; };
layout(std430, set = 0, binding = 9) writeonly buffer LandedMeta { uvec2 landed_meta[]; };
layout(std430, set = 0, binding = 10) writeonly buffer LandedDistance { float landed_distance[]; };
// Per sample, where it lands: position, distance from the new eye, and its key without the
// splat bit (NONE: it lands nowhere).
struct Landing {
    vec2 position;
    float distance;
    uint key;
};
layout(std430, set = 0, binding = 11) buffer Landings { Landing landing[]; };
// What the earlier passes wrote, read by the later ones through texel views of the same
// buffers: the claims (pass 1), the winners and the landings (passes 1 and 2).
layout(set = 0, binding = 12) uniform usamplerBuffer claim_words;
layout(set = 0, binding = 13) uniform usamplerBuffer winner_words;
layout(set = 0, binding = 14) uniform usamplerBuffer landing_words;

#include "deep_colour.glsl"

Landing load_landing(uint i) {
    uint w = 4u * i;
    return Landing(uintBitsToFloat(uvec2(deep_word(landing_words, w), deep_word(landing_words, w + 1u))),
                   uintBitsToFloat(deep_word(landing_words, w + 2u)), deep_word(landing_words, w + 3u));
}

layout(push_constant) uniform Push {
    uint iteration;
} push;

// Ages above this all order alike (a key has 7 bits for them).
const uint AGE_KEY_MAX = 127u;

// Where sample `index`, of the pixel at `xy`, lands in the current view: its image position
// (pixels from the top-left corner) and distance from the current eye (negative: no matter).
// False for an empty sample and for one that lands behind the eye or outside the image.
bool warp(uint index, uvec2 xy, out vec2 p, out float distance) {
    uvec2 meta = load_meta(index);
    if ((meta.y & SAMPLE_VALID) == 0u) return false;
    vec2 position = vec2(xy) + unpack_offset(meta.y);
    vec3 dir = view.o.xyz + position.x * view.a.xyz + position.y * view.b.xyz;
    vec3 towards = view.e0.xyz + position.x * view.e1.xyz + position.y * view.e2.xyz;
    float d = uintBitsToFloat(deep_word(deep_distance_words, index));
    float scale = d * inversesqrt(dot(dir, dir));
    vec3 q = d < 0.0 ? towards : view.c.xyz + scale * towards;
    // Negated comparisons: NaN lands nowhere.
    if (!(q.z > 0.0)) return false;
    p = q.xy / q.z;
    if (!(p.x >= 0.0 && p.x < float(view.image.x) && p.y >= 0.0 && p.y < float(view.image.y))) return false;
    distance = d < 0.0 ? -1.0 : length(view.delta.xyz + scale * dir);
    return true;
}

// The pixel a landing point lies in.
uvec2 landing_pixel(vec2 p) {
    return min(uvec2(p), uvec2(view.image.x - 1u, view.image.y - 1u));
}

// Corner k (0..3) of the 2x2 footprint of landing point p: k = 0 the pixel it lies in, bit 0
// the column beside it nearer p, bit 1 the row. False where that lies outside the image.
bool footprint(vec2 p, uint k, out uvec2 q) {
    uvec2 own = landing_pixel(p);
    ivec2 side = ivec2(p.x - float(own.x) < 0.5 ? -1 : 1, p.y - float(own.y) < 0.5 ? -1 : 1);
    ivec2 c = ivec2(own) + ivec2((k & 1u) != 0u ? side.x : 0, (k & 2u) != 0u ? side.y : 0);
    if (c.x < 0 || c.y < 0 || c.x >= int(view.image.x) || c.y >= int(view.image.y)) return false;
    q = uvec2(c);
    return true;
}

// The order of samples covering one pixel: a splat (not the pixel landed in) in bit 31, the
// age (capped) in the next 7 bits, then the distance's top 24 bits (a non-negative float's
// bits order as its value; no matter last).
const uint SPLAT = 0x80000000u;
uint landing_key(uint index, float distance, bool splat) {
    uint age = min(sample_age(push.iteration, load_meta(index).x), AGE_KEY_MAX);
    uint near = distance < 0.0 ? 0xFFFFFFu : floatBitsToUint(distance) >> 7u;
    return (splat ? SPLAT : 0u) | (age << 24u) | near;
}

void main() {
    uvec2 xy = gl_GlobalInvocationID.xy;
    uint width = view.image.x;
    if (xy.x >= width || xy.y >= view.image.y) return;
    uint pixels = width * view.image.y;
    uint pixel = xy.y * width + xy.x;
    if (PASS < 2u) {
        // z: the layer.
        uint i = gl_GlobalInvocationID.z * pixels + pixel;
        Landing l;
        if (PASS == 0u) {
            if (!warp(i, xy, l.position, l.distance)) {
                landing[i].key = NONE;
                return;
            }
            l.key = landing_key(i, l.distance, false);
            landing[i] = l;
        } else {
            l = load_landing(i);
            if (l.key == NONE) return;
        }
        for (uint k = 0u; k < 4u; ++k) {
            uvec2 q;
            if (!footprint(l.position, k, q)) continue;
            uint target = q.y * width + q.x;
            uint key = l.key | (k != 0u ? SPLAT : 0u);
            if (PASS == 0u) {
                atomicMin(claim[target], key);
            } else if (deep_word(claim_words, target) == key) {
                atomicMin(winner[target], i);
            }
        }
        return;
    }
    uint i = pixel;
    uint source = deep_word(winner_words, i);
    if (source == NONE) {
        landed_meta[i] = uvec2(0u);
        landed_distance[i] = -1.0;
        if (HALF_COLOUR) landed_colour_half[i] = uvec2(0u);
        else landed_colour[i] = vec4(0.0);
        return;
    }
    // The landing point's offset from this pixel (clamped onto it for a splat).
    Landing l = load_landing(source);
    vec2 offset = clamp(l.position - vec2(xy), 0.0, 1.0);
    landed_meta[i] = uvec2(load_meta(source).x, pack_offset(offset));
    landed_distance[i] = l.distance;
    if (HALF_COLOUR) landed_colour_half[i] = uvec2(deep_word(deep_colour_half_words, 2u * source), deep_word(deep_colour_half_words, 2u * source + 1u));
    else landed_colour[i] = load_colour(source);
}
