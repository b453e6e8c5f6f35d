#version 460
// reproject (beyond the thesis; issue 18): when the camera changes, the deep buffer's samples
// move with it instead of waiting to be replaced. Each sample is forward-warped: the point its
// ray showed (the ray through its pixel and sub-pixel offset in the previous view, at its
// distance from the eye; a direction where it met no matter) is projected into the current
// view, and lands at a pixel and offset there. A sample covers the 2x2 pixels nearest its
// landing point (its bilinear footprint): the pixel it lands in directly, the three beside it
// as a splat, so that the gaps forward warping leaves where the image stretches are filled.
// Per pixel a direct landing beats a splat, then matter beats a ray that met none, then the
// newest sample wins, of equally new ones the nearest, of equally near ones the lowest index;
// it becomes the pixel's only sample (layer 0). A pixel nothing covers is a hole: no valid
// sample, which the filters already treat as empty. The samples keep their iterations, so the
// filters see them as stale (older than the camera change) and the sampler replaces them.
//
// Two passes, one pipeline each (PASS):
//   0 claim   per sample: warps it, keeps its landing point and distance in `landing`, and
//             keeps per pixel it covers the smallest claim, its key (splat, no matter, age,
//             distance) in the high 32 bits and its index in the low: one 64-bit atomicMin
//             elects the winner of the key's order and, of equal keys, the lowest index
//   1 gather  per pixel: writes the elected sample, with its offset from the pixel (clamped
//             onto it for a splat), into `landed`
// The host then copies `landed` into layer 0 and marks the older layers empty. Mirrored by
// `frameless::reference::reproject`.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_shader_atomic_int64 : require
#include "deep_buffer.glsl"

layout(constant_id = 0) const uint PASS = 0u;
layout(constant_id = 1) const bool HALF_COLOUR = false;
// The most views the samples may have been taken in (`sampler.reproject_every`): 1 warps every
// sample from the one previous view.
layout(constant_id = 2) const uint WARP_SPAN = 1u;

// One invocation per pixel and layer (claim) or pixel (gather), in rows of 64: the
// pixel follows from the invocation's x and y without an integer division (scalarized on
// CPU devices), and neighbouring invocations warp neighbouring samples.
layout(local_size_x = 64) in;

// The warps into the current view: view[j - 1] from the view of j iterations ago, for the
// samples of that iteration, view[span - 1] also for all older ones (they were warped into it
// when it was current). A uniform block: with WARP_SPAN 1 one scalar load a field on a CPU
// device. The deep buffer is read as words through texel views (deep_colour.glsl).
layout(std140, set = 0, binding = 0) uniform Warp { WarpParams view[MAX_WARP_SPAN]; };
#define DEEP_NO_RING
layout(set = 0, binding = 1) uniform usamplerBuffer deep_meta_pairs;
layout(set = 0, binding = 2) uniform usamplerBuffer deep_distance_words;
// Per pixel, the smallest claim of a sample covering it (all ones: none), claimed as 64-bit
// words and read by gather as two-word texels (low word, the index, first).
layout(std430, set = 0, binding = 3) buffer Claim { uint64_t claim[]; };
layout(set = 0, binding = 12) uniform usamplerBuffer claim_pairs;
// Per sample that landed: the landing point's x and y, its distance from the current eye
// (floats) and its key; written by claim, read by gather (for the winners) as four-word
// texels, so that a winner is warped once.
layout(std430, set = 0, binding = 10) writeonly buffer Landing { uvec4 landing[]; };
layout(set = 0, binding = 11) uniform usamplerBuffer landing_quads;
layout(set = 0, binding = 4) uniform usamplerBuffer deep_colour_quads;
layout(set = 0, binding = 5) uniform usamplerBuffer deep_colour_half_words;
layout(std430, set = 0, binding = 6) writeonly buffer LandedColour { vec4 landed_colour[]; };
layout(std430, set = 0, binding = 7) writeonly buffer LandedColourHalf { uvec2 landed_colour_half[]; };
layout(std430, set = 0, binding = 8) writeonly buffer LandedMeta { uvec2 landed_meta[]; };
layout(std430, set = 0, binding = 9) writeonly buffer LandedDistance { float landed_distance[]; };

#include "deep_colour.glsl"

layout(push_constant) uniform Push {
    uint iteration;
    // Iterations since the last warp (1 ..= WARP_SPAN): how many views the samples are in.
    uint span;
} push;

// Ages above this all order alike (a key has 6 bits for them).
const uint AGE_KEY_MAX = 63u;

// Where sample `index`, of the pixel at `xy` with meta words `meta`, lands in the current
// view: its image position (pixels from the top-left corner) and distance from the current eye
// (negative: no matter). False for an empty sample and for one that lands behind the eye or
// outside the image.
bool warp(uint index, uvec2 xy, uvec2 meta, out vec2 p, out float distance) {
    if ((meta.y & SAMPLE_VALID) == 0u) return false;
    // The view the sample was taken in, or last warped into.
    uint j = WARP_SPAN == 1u ? 0u : clamp(sample_age(push.iteration, meta.x), 1u, push.span) - 1u;
    vec2 position = vec2(xy) + unpack_offset(meta.y);
    vec3 dir = view[j].o.xyz + position.x * view[j].a.xyz + position.y * view[j].b.xyz;
    vec3 towards = view[j].e0.xyz + position.x * view[j].e1.xyz + position.y * view[j].e2.xyz;
    float d = uintBitsToFloat(deep_word(deep_distance_words, index));
    float scale = d * inversesqrt(dot(dir, dir));
    vec3 q = d < 0.0 ? towards : view[j].c.xyz + scale * towards;
    // Negated comparisons: NaN lands nowhere.
    if (!(q.z > 0.0)) return false;
    p = q.xy / q.z;
    uvec2 image = view[0].image.xy;
    if (!(p.x >= 0.0 && p.x < float(image.x) && p.y >= 0.0 && p.y < float(image.y))) return false;
    distance = d < 0.0 ? -1.0 : length(view[j].delta.xyz + scale * dir);
    return true;
}

// The pixel a landing point lies in.
uvec2 landing_pixel(vec2 p) {
    return min(uvec2(p), uvec2(view[0].image.x - 1u, view[0].image.y - 1u));
}

// Corner k (0..3) of the 2x2 footprint of landing point p: k = 0 the pixel it lies in, bit 0
// the column beside it nearer p, bit 1 the row. False where that lies outside the image.
bool footprint(vec2 p, uint k, out uvec2 q) {
    uvec2 own = landing_pixel(p);
    ivec2 side = ivec2(p.x - float(own.x) < 0.5 ? -1 : 1, p.y - float(own.y) < 0.5 ? -1 : 1);
    ivec2 c = ivec2(own) + ivec2((k & 1u) != 0u ? side.x : 0, (k & 2u) != 0u ? side.y : 0);
    if (c.x < 0 || c.y < 0 || c.x >= int(view[0].image.x) || c.y >= int(view[0].image.y)) return false;
    q = uvec2(c);
    return true;
}

// The order of samples covering one pixel: a splat (not the pixel landed in) in bit 31; a
// sample whose ray met no matter in bit 30, so that any sample of matter covers it (the
// volume does not move: matter seen from one view is there in the next, where a ray that
// met none says nothing of the new ray's points; newest first, rays past the volume's edge
// would speckle it with background wherever the camera turns); the age (capped) in the next
// 6 bits; then the distance's top 24 bits (a non-negative float's bits order as its value).
const uint SPLAT = 0x80000000u;
const uint NO_MATTER = 0x40000000u;
uint landing_key(uint iteration, float distance) {
    uint age = min(sample_age(push.iteration, iteration), AGE_KEY_MAX);
    uint near = distance < 0.0 ? (NO_MATTER | 0xFFFFFFu) : floatBitsToUint(distance) >> 7u;
    return (age << 24u) | near;
}

// A claim's words where no sample covers the pixel (a key may be all ones: a splat of no
// matter, very old; its index is not).
const uint NOT_LANDED = 0xFFFFFFFFu;

void main() {
    uvec2 xy = gl_GlobalInvocationID.xy;
    uint width = view[0].image.x;
    if (xy.x >= width || xy.y >= view[0].image.y) return;
    uint pixels = width * view[0].image.y;
    uint pixel = xy.y * width + xy.x;
    if (PASS == REPROJECT_CLAIM) {
        // z: the layer.
        uint i = gl_GlobalInvocationID.z * pixels + pixel;
        uvec2 meta = load_meta(i);
        vec2 p;
        float distance;
        if (!warp(i, xy, meta, p, distance)) return;
        uint key = landing_key(meta.x, distance);
        landing[i] = uvec4(floatBitsToUint(p), floatBitsToUint(distance), key);
        uint64_t claimed = (uint64_t(key) << 32) | uint64_t(i);
        for (uint k = 0u; k < 4u; ++k) {
            uvec2 q;
            if (!footprint(p, k, q)) continue;
            atomicMin(claim[q.y * width + q.x], claimed | (k != 0u ? uint64_t(SPLAT) << 32 : uint64_t(0)));
        }
        return;
    }
    uint i = pixel;
    uvec2 claimed = texelFetch(claim_pairs, int(i)).xy;
    if (claimed == uvec2(NOT_LANDED)) {
        landed_meta[i] = uvec2(0u);
        landed_distance[i] = -1.0;
        if (HALF_COLOUR) landed_colour_half[i] = uvec2(0u);
        else landed_colour[i] = vec4(0.0);
        return;
    }
    // The winner's landing point and distance, and its offset from this pixel (clamped onto
    // it for a splat).
    uint source = claimed.x;
    uvec4 landed = texelFetch(landing_quads, int(source));
    vec2 offset = clamp(uintBitsToFloat(landed.xy) - vec2(xy), 0.0, 1.0);
    landed_meta[i] = uvec2(load_meta(source).x, pack_offset(offset));
    landed_distance[i] = uintBitsToFloat(landed.z);
    if (HALF_COLOUR) landed_colour_half[i] = uvec2(deep_word(deep_colour_half_words, 2u * source), deep_word(deep_colour_half_words, 2u * source + 1u));
    else landed_colour[i] = load_colour(source);
}
