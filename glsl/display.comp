#version 460
// display: the reconstructed image scaled (nearest, aspect kept, letterboxed) into the
// window's pixels, packed to 8 bits in the swapchain's byte order, with the viewer's
// optional overlays: the 2-d tree's tile boundaries coloured by hit state or by the rank of
// their score, and a heat map of each pixel's newest-sample age. Display only: nothing here
// feeds back into sampling.
#extension GL_GOOGLE_include_directive : require
#include "deep_buffer.glsl"
#include "tree.glsl"

layout(constant_id = 0) const uint DEPTH = 1u;

#define DISPLAY_GROUP 64u
layout(local_size_x = DISPLAY_GROUP) in;

layout(std430, set = 0, binding = 0) readonly buffer Image { vec4 image[]; };
layout(std430, set = 0, binding = 1) readonly buffer DeepMeta { uvec2 deep_meta[]; };
layout(std430, set = 0, binding = 2) readonly buffer Ring { uint ring[]; };
layout(std430, set = 0, binding = 3) readonly buffer Nodes { TreeNode nodes[]; };
layout(std430, set = 0, binding = 4) readonly buffer Header { TreeHeader header; };
layout(std430, set = 0, binding = 5) readonly buffer LeafState { uint leaf_state[]; };
layout(std430, set = 0, binding = 6) readonly buffer LeafRank { uint leaf_rank[]; };
layout(std430, set = 0, binding = 7) writeonly buffer Pixels { uint pixels[]; };

// Overlay bits.
#define TILES_BY_STATE 1u
#define TILES_BY_SCORE 2u
#define AGE_HEAT 4u

layout(push_constant) uniform Push {
    vec4 background;
    uint width;       // the reconstructed image
    uint height;
    uint out_width;   // the window
    uint out_height;
    uint iteration;
    uint overlay;
    uint leaf_count;
    uint bgra;
} push;

#include "leaf_lookup.glsl"

vec3 heat(float t) {
    t = clamp(t, 0.0, 1.0);
    return clamp(vec3(1.5 - abs(4.0 * t - 3.0), 1.5 - abs(4.0 * t - 2.0), 1.5 - abs(4.0 * t - 1.0)), 0.0, 1.0);
}

void main() {
    uint o = gl_GlobalInvocationID.x;
    if (o >= push.out_width * push.out_height) return;
    uvec2 out_xy = uvec2(o % push.out_width, o / push.out_width);
    // The largest scale at which the whole image fits, centred.
    float scale = min(float(push.out_width) / float(push.width), float(push.out_height) / float(push.height));
    vec2 shown = vec2(push.width, push.height) * scale;
    vec2 origin = 0.5 * (vec2(push.out_width, push.out_height) - shown);
    vec2 at = (vec2(out_xy) + 0.5 - origin) / scale;
    vec3 rgb = push.background.rgb * 0.5;
    if (all(greaterThanEqual(at, vec2(0.0))) && all(lessThan(at, vec2(push.width, push.height)))) {
        uvec2 xy = min(uvec2(at), uvec2(push.width - 1u, push.height - 1u));
        uint pixel = xy.y * push.width + xy.x;
        rgb = image[pixel].rgb;
        if ((push.overlay & AGE_HEAT) != 0u) {
            uint layer = DEPTH > 1u ? ring[pixel] : 0u;
            uvec2 meta = deep_meta[layer * push.width * push.height + pixel];
            float age = (meta.y & SAMPLE_VALID) != 0u ? float(sample_age(push.iteration, meta.x)) : 64.0;
            rgb = mix(rgb, heat(log2(1.0 + age) / 6.0), 0.6);
        }
        if ((push.overlay & (TILES_BY_STATE | TILES_BY_SCORE)) != 0u) {
            TreeNode leaf = nodes[leaf_of(xy)];
            // A tile's left and top edges, one window pixel wide.
            uvec2 edge = uvec2((vec2(leaf.bounds.xy) * scale + origin));
            if (out_xy.x == edge.x || out_xy.y == edge.y) {
                if ((push.overlay & TILES_BY_SCORE) != 0u) {
                    rgb = heat(float(leaf_rank[leaf.leaf_pos]) / float(max(push.leaf_count - 1u, 1u)));
                } else {
                    uint state = leaf_state[leaf.leaf_pos];
                    rgb = state == LEAF_HIT ? vec3(0.16, 0.78, 0.24) : state == LEAF_MISS ? vec3(0.78, 0.2, 0.16) : vec3(0.47);
                }
            }
        }
    }
    uvec3 q = uvec3(clamp(rgb, 0.0, 1.0) * 255.0 + 0.5);
    pixels[o] = push.bgra != 0u ? (q.b | (q.g << 8u) | (q.r << 16u) | (255u << 24u)) : (q.r | (q.g << 8u) | (q.b << 16u) | (255u << 24u));
}
