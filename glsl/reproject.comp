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
//   0 claim   per sample: the smallest key (splat, age, distance) of what covers each pixel
//   1 elect   per sample: of the samples with that key, the lowest index
//   2 gather  per pixel: the elected sample, warped, into the `landed` buffers
// The host then copies `landed` into layer 0 and marks the older layers empty. Mirrored by
// `frameless::reference::reproject`.
#extension GL_GOOGLE_include_directive : require
#include "raycast_params.glsl"
#include "deep_buffer.glsl"

layout(constant_id = 0) const uint PASS = 0u;
layout(constant_id = 1) const uint DEPTH = 1u;
layout(constant_id = 2) const bool HALF_COLOUR = false;

#define REPROJECT_GROUP 64u
layout(local_size_x = REPROJECT_GROUP) in;

layout(std430, set = 0, binding = 0) readonly buffer Previous { RaycastParams previous; };
layout(std430, set = 0, binding = 1) readonly buffer Current { RaycastParams current; };
layout(std430, set = 0, binding = 2) readonly buffer DeepMeta { uvec2 deep_meta[]; };
layout(std430, set = 0, binding = 3) readonly buffer DeepDistance { float deep_distance[]; };
layout(std430, set = 0, binding = 4) buffer Claim { uint claim[]; };
layout(std430, set = 0, binding = 5) buffer Winner { uint winner[]; };
layout(std430, set = 0, binding = 6) readonly buffer DeepColour { vec4 deep_colour[]; };
layout(std430, set = 0, binding = 7) readonly buffer DeepColourHalf { uvec2 deep_colour_half[]; };
layout(std430, set = 0, binding = 8) writeonly buffer LandedColour { vec4 landed_colour[]; };
layout(std430, set = 0, binding = 9) writeonly buffer LandedColourHalf { uvec2 landed_colour_half[]; };
layout(std430, set = 0, binding = 10) writeonly buffer LandedMeta { uvec2 landed_meta[]; };
layout(std430, set = 0, binding = 11) writeonly buffer LandedDistance { float landed_distance[]; };

layout(push_constant) uniform Push {
    uint iteration;
} push;

// Ages above this all order alike (a key has 7 bits for them).
const uint AGE_KEY_MAX = 127u;

// Where sample `index` lands in the current view: its image position (pixels from the
// top-left corner) and distance from the current eye (negative: no matter). False for an
// empty sample and for one that lands behind the eye or outside the image.
bool warp(uint index, out vec2 p, out float distance) {
    uvec2 meta = deep_meta[index];
    if ((meta.y & SAMPLE_VALID) == 0u) return false;
    uint width = current.image.x;
    uint height = current.image.y;
    uint pixel = index % (width * height);
    vec2 position = vec2(pixel % width, pixel / width) + unpack_offset(meta.y);
    vec2 ndc = vec2(2.0 * position.x / float(width) - 1.0, 1.0 - 2.0 * position.y / float(height));
    vec3 dir = normalize(previous.forward.xyz + ndc.x * previous.right.xyz + ndc.y * previous.up.xyz);
    float d = deep_distance[index];
    // The shown point relative to the current eye, world units (the eyes' difference from
    // voxel space: the volume's placement cancels).
    vec3 v = d < 0.0 ? dir : (previous.eye_voxel.xyz - current.eye_voxel.xyz) / current.world_to_voxel.xyz + d * dir;
    float z = dot(v, current.forward.xyz);
    // Negated comparisons: NaN lands nowhere.
    if (!(z > 0.0)) return false;
    vec3 right = current.right.xyz;
    vec3 up = current.up.xyz;
    vec2 landed = vec2(dot(v, right) / (z * dot(right, right)), dot(v, up) / (z * dot(up, up)));
    p = vec2((landed.x + 1.0) * 0.5 * float(width), (1.0 - landed.y) * 0.5 * float(height));
    if (!(p.x >= 0.0 && p.x < float(width) && p.y >= 0.0 && p.y < float(height))) return false;
    distance = d < 0.0 ? -1.0 : length(v);
    return true;
}

// The pixel a landing point lies in.
uvec2 landing_pixel(vec2 p) {
    return min(uvec2(p), uvec2(current.image.x - 1u, current.image.y - 1u));
}

// Corner k (0..3) of the 2x2 footprint of landing point p: k = 0 the pixel it lies in, bit 0
// the column beside it nearer p, bit 1 the row. False where that lies outside the image.
bool footprint(vec2 p, uint k, out uvec2 q) {
    uvec2 own = landing_pixel(p);
    ivec2 side = ivec2(p.x - float(own.x) < 0.5 ? -1 : 1, p.y - float(own.y) < 0.5 ? -1 : 1);
    ivec2 c = ivec2(own) + ivec2((k & 1u) != 0u ? side.x : 0, (k & 2u) != 0u ? side.y : 0);
    if (c.x < 0 || c.y < 0 || c.x >= int(current.image.x) || c.y >= int(current.image.y)) return false;
    q = uvec2(c);
    return true;
}

// The order of samples covering one pixel: a splat (not the pixel landed in) in bit 31, the
// age (capped) in the next 7 bits, then the distance's top 24 bits (a non-negative float's
// bits order as its value; no matter last).
uint landing_key(uint index, float distance, bool splat) {
    uint age = min(sample_age(push.iteration, deep_meta[index].x), AGE_KEY_MAX);
    uint near = distance < 0.0 ? 0xFFFFFFu : floatBitsToUint(distance) >> 7u;
    return (splat ? 0x80000000u : 0u) | (age << 24u) | near;
}

void main() {
    uint i = gl_GlobalInvocationID.x;
    uint pixels = current.image.x * current.image.y;
    uint width = current.image.x;
    if (PASS < 2u) {
        if (i >= pixels * DEPTH) return;
        vec2 p;
        float distance;
        if (!warp(i, p, distance)) return;
        for (uint k = 0u; k < 4u; ++k) {
            uvec2 q;
            if (!footprint(p, k, q)) continue;
            uint target = q.y * width + q.x;
            uint key = landing_key(i, distance, k != 0u);
            if (PASS == 0u) {
                atomicMin(claim[target], key);
            } else if (claim[target] == key) {
                atomicMin(winner[target], i);
            }
        }
        return;
    }
    if (i >= pixels) return;
    uint source = winner[i];
    vec2 p;
    float distance;
    if (source == NONE || !warp(source, p, distance)) {
        landed_meta[i] = uvec2(0u);
        landed_distance[i] = -1.0;
        if (HALF_COLOUR) landed_colour_half[i] = uvec2(0u);
        else landed_colour[i] = vec4(0.0);
        return;
    }
    // The landing point's offset from this pixel (clamped onto it for a splat).
    vec2 offset = clamp(p - vec2(i % width, i / width), 0.0, 1.0);
    landed_meta[i] = uvec2(deep_meta[source].x, pack_offset(offset));
    landed_distance[i] = distance;
    if (HALF_COLOUR) landed_colour_half[i] = deep_colour_half[source];
    else landed_colour[i] = deep_colour[source];
}
