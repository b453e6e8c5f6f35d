#version 460
// display: the reconstructed image scaled (nearest, aspect kept, letterboxed) into the
// window's pixels, packed to 8 bits in the swapchain's byte order, with the viewer's
// optional overlays: the 2-d tree's tile boundaries coloured by hit state or by the rank of
// their score, a heat map of each pixel's newest-sample age, and the patient axes (R, A, S)
// of a volume whose file states its orientation. Display only: nothing here
// feeds back into sampling. Mirrored by `frameless::reference::display`.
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

// Overlay bits: TILES_BY_STATE, TILES_BY_SCORE, AGE_HEAT, ANATOMY_AXES (interface.glsl).

vec3 unpack_rgb(uint rgb) {
    return vec3(uvec3(rgb >> 16u, rgb >> 8u, rgb) & 0xFFu) / 255.0;
}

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
    // The anatomy axes farthest first (`AnatomyAxes`): (end x, end y, letter x, letter y).
    ivec4 axis_0;
    ivec4 axis_1;
    ivec4 axis_2;
    // (origin x, origin y, which axis each is as 2 bits, farthest first: 0 R, 1 A, 2 S).
    ivec4 axes_origin;
} push;

#include "leaf_lookup.glsl"

vec3 heat(float t) {
    t = clamp(t, 0.0, 1.0);
    return clamp(vec3(1.5 - abs(4.0 * t - 3.0), 1.5 - abs(4.0 * t - 2.0), 1.5 - abs(4.0 * t - 1.0)), 0.0, 1.0);
}

// The colour of window pixel p drawn over `rgb` by the anatomy axes: each a line 1.5 pixels
// either side of the segment from the origin to its end, and its letter (5 x 6, doubled);
// integer arithmetic (every product below 2^31 within the 64-pixel box tested first), so
// that the reference draws the same pixels.
vec3 anatomy_axes(ivec2 p, vec3 rgb) {
    ivec2 origin = push.axes_origin.xy;
    ivec2 q = p - origin;
    if (abs(q.x) > 64 || abs(q.y) > 64) return rgb;
    for (uint slot = 0u; slot < 3u; slot++) {
        ivec4 axis = slot == 0u ? push.axis_0 : slot == 1u ? push.axis_1 : push.axis_2;
        uint which = (uint(push.axes_origin.z) >> (2u * slot)) & 3u;
        vec3 colour = unpack_rgb(which == 0u ? AXIS_R_RGB : which == 1u ? AXIS_A_RGB : AXIS_S_RGB);
        ivec2 e = axis.xy - origin;
        int along = e.x * q.x + e.y * q.y;
        int across = e.x * q.y - e.y * q.x;
        int length2 = e.x * e.x + e.y * e.y;
        if (along >= 0 && along <= length2 && 4 * across * across <= 9 * length2) rgb = colour;
        ivec2 g = (p - axis.zw) >> 1;
        if (all(greaterThanEqual(p, axis.zw)) && g.x < 5 && g.y < 6) {
            uint glyph = which == 0u ? GLYPH_R : which == 1u ? GLYPH_A : GLYPH_S;
            if (((glyph >> uint(g.y * 5 + g.x)) & 1u) != 0u) rgb = colour;
        }
    }
    return rgb;
}

void main() {
    uint o = gl_GlobalInvocationID.x;
    if (o >= push.out_width * push.out_height) return;
    uvec2 out_xy = uvec2(o % push.out_width, o / push.out_width);
    // The largest scale num/den at which the whole image fits, centred; integer arithmetic,
    // so that the CPU reference maps every window pixel to the same image pixel.
    bool by_width = push.out_width * push.height <= push.out_height * push.width;
    uint num = by_width ? push.out_width : push.out_height;
    uint den = by_width ? push.width : push.height;
    uvec2 shown = uvec2(push.width, push.height) * num / den;
    ivec2 at = ivec2(out_xy) - ivec2((uvec2(push.out_width, push.out_height) - shown) / 2u);
    vec3 rgb = push.background.rgb * 0.5;
    if (all(greaterThanEqual(at, ivec2(0))) && all(lessThan(at, ivec2(shown)))) {
        uvec2 xy = min(uvec2(at) * den / num, uvec2(push.width - 1u, push.height - 1u));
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
            // A tile's left and top edges: the first window pixel that shows its first column
            // or row.
            uvec2 before = uvec2(max(at - 1, ivec2(0))) * den / num;
            bool left = xy.x == leaf.bounds.x && (at.x == 0 || before.x != xy.x);
            bool top = xy.y == leaf.bounds.y && (at.y == 0 || before.y != xy.y);
            if (left || top) {
                if ((push.overlay & TILES_BY_SCORE) != 0u) {
                    rgb = heat(float(leaf_rank[leaf.leaf_pos]) / float(max(push.leaf_count - 1u, 1u)));
                } else {
                    uint state = leaf_state[leaf.leaf_pos];
                    rgb = unpack_rgb(state == LEAF_HIT ? TILE_HIT_RGB : state == LEAF_MISS ? TILE_MISS_RGB : TILE_UNDEFINED_RGB);
                }
            }
        }
    }
    if ((push.overlay & ANATOMY_AXES) != 0u) rgb = anatomy_axes(ivec2(out_xy), rgb);
    uvec3 q = uvec3(clamp(rgb, 0.0, 1.0) * 255.0 + 0.5);
    pixels[o] = push.bgra != 0u ? (q.b | (q.g << 8u) | (q.r << 16u) | (255u << 24u)) : (q.r | (q.g << 8u) | (q.b << 16u) | (255u << 24u));
}
