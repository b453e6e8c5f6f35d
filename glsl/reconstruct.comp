#version 460
// reconstruct (thesis chapter 4): turns the deep buffer into the displayed image, one
// invocation per pixel. The filter is a specialization constant, so each filter is its own
// pipeline and a scene pays only for the one it names:
//   0 raw             newest sample per pixel (4.1.2)
//   1 gauss           static Gaussian over the newest samples, radius <= 3 (4.1.3); separable:
//                     the `gauss_rows` pass (5) first filters each row into `rows`, and this
//                     pass filters those along the columns
//   2 adaptive_gauss  Gaussian of size sqrt(1/R) - 1 from the leaf's sampling rate R (4.1.4)
//   3 dayal           space-time Gaussian over the deep buffer shaped by 1/R and the
//                     gradients, with age weights (4.1.1, Dayal et al. 2005)
//   4 age             spot filter by age signature (4.2)
//   5 pull_push       pull-push interpolation (Gortler et al. 1996) of the newest samples,
//                     weighted 1 for the current view and almost 0 when stale (beyond the
//                     thesis): the `pull` passes (7 from the image's samples, 8 above) build
//                     a pyramid above the image, each level from 2x2 texels of the one
//                     below, the `push` passes (9) blend each
//                     level with the bilinear colours of the one above from the top down, and
//                     this pass blends the image with level 1
//   6 gauss_rows      the row pass of gauss
// Staleness: a sample taken at or after `epoch` (the last camera change) shows the current
// scene and counts as age 0; the adaptive filters leave a pixel whose newest sample is current
// as it is, so they switch themselves off on a converged static scene. While the camera
// moves, every sample older than this iteration is stale and the filters act as the thesis'.
// Weights are accumulated in log space with a running maximum (`Accumulator`), so they never
// all underflow: any pixel with a valid sample in reach gets a finite colour, and a pixel
// with none shows the background. Mirrored by `frameless::reference::reconstruct`.
#extension GL_GOOGLE_include_directive : require
#include "deep_buffer.glsl"
#include "tree.glsl"

layout(constant_id = 0) const uint DEPTH = 1u;
layout(constant_id = 1) const uint FILTER = 0u;
// Dayal's age weighting (WEIGHTING_*: e^(-3.47 a), 2^(-a), 2^(-d), newest weighs 1, equal).
layout(constant_id = 2) const uint WEIGHTING = 0u;
// Dayal's "tube": a 2-d Gaussian on the newest layer plus older samples at the pixel only.
layout(constant_id = 3) const bool TUBE = false;
// Deep-buffer colours as f16 instead of f32.
layout(constant_id = 4) const bool HALF_COLOUR = false;

#define RECONSTRUCT_GROUP 64u
layout(local_size_x = RECONSTRUCT_GROUP) in;

// The deep buffer, read as words through texel views (deep_colour.glsl).
layout(set = 0, binding = 0) uniform usamplerBuffer deep_colour_quads;
layout(set = 0, binding = 1) uniform usamplerBuffer deep_meta_pairs;
layout(set = 0, binding = 2) uniform usamplerBuffer deep_ring_words;
// PixelGradient: interface.glsl.
layout(std430, set = 0, binding = 3) readonly buffer Gradients { PixelGradient gradients[]; };
layout(std430, set = 0, binding = 4) readonly buffer Nodes { TreeNode nodes[]; };
// The node slot of each pixel's leaf (the `leaf_map` stage; read by the adaptive filters only).
layout(std430, set = 0, binding = 5) readonly buffer LeafMap { uint leaf_map[]; };
layout(std430, set = 0, binding = 6) readonly buffer LeafSamples { uint leaf_samples[]; };
layout(std430, set = 0, binding = 7) writeonly buffer Image { vec4 image[]; };
layout(set = 0, binding = 8) uniform usamplerBuffer deep_colour_half_words;
// gauss: per pixel the row pass' accumulator, (sum) and (weight, top log weight, 0, 0).
layout(std430, set = 0, binding = 9) buffer GaussRows { vec4 rows[]; };
// pull_push: the pyramid's levels 1 .. top one after another (`pyramid_levels`), a colour and
// a weight a texel; written as storage, read through texel views, the colours four words a
// texel (a gather on a CPU device, where a storage read is a bounds-checked load per lane).
layout(std430, set = 0, binding = 10) writeonly buffer PyramidColour { vec4 pyramid_colour[]; };
layout(std430, set = 0, binding = 11) writeonly buffer PyramidWeight { float pyramid_weight[]; };
layout(set = 0, binding = 12) uniform usamplerBuffer pyramid_colour_quads;
layout(set = 0, binding = 13) uniform usamplerBuffer pyramid_weight_words;

layout(push_constant) uniform Push {
    vec4 background;
    uint width;
    uint height;
    uint iteration;
    uint epoch;
    float sigma;    // gauss
    uint radius;    // gauss
    uint age_k;     // age: newer neighbours needed
    uint level;     // pull_push: the pyramid level a pass writes
    float stale_scale;  // pull_push: a stale sample of age a weighs 1 / (1 + (stale_scale a^2)^2)
} push;

#include "deep_colour.glsl"
#include "filter.glsl"

vec4 raw(uint pixel) {
    return newest_or_background(pixel);
}

// Gaussian over the newest samples of the (2r+1)^2 neighbourhood, at pixel-centre distances.
vec4 gaussian(uvec2 xy, uint r, float sigma) {
    Accumulator acc = accumulator();
    int ir = int(r);
    for (int dy = -ir; dy <= ir; ++dy) {
        for (int dx = -ir; dx <= ir; ++dx) {
            ivec2 q = ivec2(xy) + ivec2(dx, dy);
            if (!inside(q)) continue;
            uint index = sample_index(uint(q.y) * push.width + uint(q.x), 0u);
            if (!is_valid(index)) continue;
            add(acc, load_colour(index), -float(dx * dx + dy * dy) / (2.0 * sigma * sigma));
        }
    }
    return resolve(acc, xy.y * push.width + xy.x);
}

// The static Gaussian, separable because its weight is e^(-dx^2/2s^2) e^(-dy^2/2s^2): the
// row pass keeps, per pixel, the log-space accumulator of its row's newest valid samples;
// the column pass merges the accumulators of the column, each shifted by its row's log
// weight. The result is the 2-d filter's (`gaussian`) up to rounding, underflow included.
void gauss_rows(uvec2 xy, uint r, float sigma) {
    Accumulator acc = accumulator();
    int ir = int(r);
    for (int dx = -ir; dx <= ir; ++dx) {
        ivec2 q = ivec2(xy) + ivec2(dx, 0);
        if (!inside(q)) continue;
        uint index = sample_index(xy.y * push.width + uint(q.x), 0u);
        if (!is_valid(index)) continue;
        add(acc, load_colour(index), -float(dx * dx) / (2.0 * sigma * sigma));
    }
    uint pixel = xy.y * push.width + xy.x;
    rows[2u * pixel] = acc.sum;
    rows[2u * pixel + 1u] = vec4(acc.weight, acc.top, 0.0, 0.0);
}

vec4 gauss_columns(uvec2 xy, uint r, float sigma) {
    Accumulator acc = accumulator();
    int ir = int(r);
    for (int dy = -ir; dy <= ir; ++dy) {
        ivec2 q = ivec2(xy) + ivec2(0, dy);
        if (!inside(q)) continue;
        uint p = uint(q.y) * push.width + xy.x;
        vec4 row = rows[2u * p + 1u];
        if (row.x > 0.0) merge(acc, rows[2u * p], row.x, row.y - float(dy * dy) / (2.0 * sigma * sigma));
    }
    return resolve(acc, xy.y * push.width + xy.x);
}

vec4 adaptive_gauss(uvec2 xy) {
    uint pixel = xy.y * push.width + xy.x;
    if (is_current(pixel)) return raw(pixel);
    uint r = adaptive_radius(leaf_rate(pixel));
    return r == 0u ? raw(pixel) : gaussian(xy, r, adaptive_sigma(r));
}

// Log weight of a sample `age` iterations older than the pixel's newest sample (negative for
// a newer neighbour), d steps into the deep buffer. Ages relative to the pixel are exact
// integers, so large absolute ages lose nothing to f32 rounding; the normalized mean is the
// same as with absolute ages.
float age_log_weight(int age, uint d) {
    switch (WEIGHTING) {
        case WEIGHTING_EXP: return -3.47 * float(age);
        case WEIGHTING_POW2_AGE: return -LN2 * float(age);
        case WEIGHTING_POW2_DEPTH: return -LN2 * float(d);
        case WEIGHTING_NEWEST_ONE: return d == 0u ? 0.0 : -3.47 * float(age);
        default: return 0.0;
    }
}

vec4 dayal(uvec2 xy) {
    uint pixel = xy.y * push.width + xy.x;
    uint newest = sample_index(pixel, 0u);
    if (!is_valid(newest)) return gaussian(xy, MAX_RADIUS, adaptive_sigma(MAX_RADIUS));
    // Box volume 1/R in pixel-iterations; its shape from the gradients of the newest sample.
    vec3 g = gradients[pixel].g.xyz;
    DayalBox box = dayal_box(leaf_rate(pixel), 0.5 * (g.x + g.y), g.z, DEPTH);
    uint r = is_current(pixel) ? 0u : box.radius;
    uint base = effective_age(newest);
    float sigma = adaptive_sigma(r);
    Accumulator acc = accumulator();
    int ir = int(r);
    for (int dy = -ir; dy <= ir; ++dy) {
        for (int dx = -ir; dx <= ir; ++dx) {
            ivec2 q = ivec2(xy) + ivec2(dx, dy);
            if (!inside(q)) continue;
            uint p = uint(q.y) * push.width + uint(q.x);
            uint layers = (TUBE && (dx != 0 || dy != 0)) ? 1u : box.layers;
            for (uint d = 0u; d < layers; ++d) {
                uint index = sample_index(p, d);
                if (!is_valid(index)) break;
                vec2 at = vec2(dx, dy) + unpack_offset(load_meta(index).y) - 0.5;
                float spatial = r == 0u ? 0.0 : -dot(at, at) / (2.0 * sigma * sigma);
                add(acc, load_colour(index), spatial + age_log_weight(int(effective_age(index) - base), d));
            }
        }
    }
    return resolve(acc, pixel);
}

// A pixel with at least k newer neighbours (of 8) is a spot: replace it by a 3x3 Gaussian
// (sigma 1) of its newer neighbours. Every other pixel is exactly its raw value. The weights
// are constants (no underflow), and every pixel does the same work whether or not the scene
// moves, which keeps the filter's time independent of motion.
vec4 age_filter(uvec2 xy) {
    const float EDGE = 0.60653066;     // e^(-1/2)
    const float DIAGONAL = 0.36787944; // e^(-1)
    uint pixel = xy.y * push.width + xy.x;
    uint centre = sample_index(pixel, 0u);
    uint own = is_valid(centre) ? effective_age(centre) : NEVER;
    uint newer = 0u;
    vec4 sum = vec4(0.0);
    float weight = 0.0;
    for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
            ivec2 q = ivec2(xy) + ivec2(dx, dy);
            if ((dx == 0 && dy == 0) || !inside(q)) continue;
            uint index = sample_index(uint(q.y) * push.width + uint(q.x), 0u);
            bool is_newer = is_valid(index) && effective_age(index) < own;
            float w = is_newer ? (dx == 0 || dy == 0 ? EDGE : DIAGONAL) : 0.0;
            newer += is_newer ? 1u : 0u;
            sum += w * load_colour(index);
            weight += w;
        }
    }
    return newer >= max(push.age_k, 1u) ? sum / weight : raw(pixel);
}

// The size of pyramid level `level` (0 the image): each level halves the one below, rounding
// up (`reconstruct::pyramid_levels`).
uvec2 level_size(uint level) {
    uvec2 size = uvec2(push.width, push.height);
    for (uint l = 0u; l < level; ++l) size = (size + 1u) >> 1u;
    return size;
}

// Where level `level` >= 1 starts in the pyramid's arrays.
uint level_start(uint level) {
    uvec2 size = uvec2(push.width, push.height);
    uint start = 0u;
    for (uint l = 1u; l < level; ++l) {
        size = (size + 1u) >> 1u;
        start += size.x * size.y;
    }
    return start;
}

vec4 pyramid_colour_at(uint i) {
    return uintBitsToFloat(texelFetch(pyramid_colour_quads, int(i)));
}

float pyramid_weight_at(uint i) {
    return uintBitsToFloat(texelFetch(pyramid_weight_words, int(i)).r);
}

// A pixel's newest sample (`colour`) and its pull_push weight: 1 where it shows the current
// view, 1 / (1 + (stale_scale age^2)^2) where stale (`FilterFrame::stale_scale`), 0 without one.
float pull_push_sample(uint pixel, out vec4 colour) {
    uint index = sample_index(pixel, 0u);
    colour = vec4(0.0);
    if (!is_valid(index)) return 0.0;
    colour = load_colour(index);
    uint age = effective_age(index);
    if (age == 0u) return 1.0;
    // At x >= 2^12 the weight (below 2^-24) is 0: what f32 cannot tell from nothing beside a
    // current sample's 1; also where the square overflows.
    float x = push.stale_scale * float(age) * float(age);
    return x < float(PULL_PUSH_STALE_CUTOFF) ? 1.0 / (1.0 + x * x) : 0.0;
}

// Texel `texel` of level `level` >= 1: the weighted mean of its 2x2 texels below, its weight
// their sum clamped to 1 (the background where they have none).
void pull(uint level, uint texel) {
    uvec2 size = level_size(level);
    uvec2 fine = level_size(level - 1u);
    uint fine_start = level_start(level - 1u);
    uvec2 xy = uvec2(texel % size.x, texel / size.x);
    vec4 sum = vec4(0.0);
    float weight = 0.0;
    for (uint dy = 0u; dy < 2u; ++dy) {
        for (uint dx = 0u; dx < 2u; ++dx) {
            uvec2 q = 2u * xy + uvec2(dx, dy);
            if (q.x >= fine.x || q.y >= fine.y) continue;
            uint i = q.y * fine.x + q.x;
            vec4 c;
            float w;
            if (FILTER == FILTER_PULL_IMAGE) {
                w = pull_push_sample(i, c);
            } else {
                c = pyramid_colour_at(fine_start + i);
                w = pyramid_weight_at(fine_start + i);
            }
            sum += w * c;
            weight += w;
        }
    }
    uint at = level_start(level) + texel;
    pyramid_colour[at] = weight > 0.0 ? sum / weight : background_colour();
    pyramid_weight[at] = min(weight, 1.0);
}

// The bilinear colour of level `level` + 1's final colours at texel xy of `level`: its centre
// lies at xy / 2 - 1/4 there, the texels clamped at the edges.
vec4 from_above(uint level, uvec2 xy) {
    uvec2 size = level_size(level + 1u);
    uint start = level_start(level + 1u);
    vec2 at = vec2(xy) * 0.5 - 0.25;
    vec2 base = floor(at);
    vec2 f = at - base;
    ivec2 i0 = clamp(ivec2(base), ivec2(0), ivec2(size) - 1);
    ivec2 i1 = clamp(ivec2(base) + 1, ivec2(0), ivec2(size) - 1);
    vec4 c00 = pyramid_colour_at(start + uint(i0.y) * size.x + uint(i0.x));
    vec4 c10 = pyramid_colour_at(start + uint(i0.y) * size.x + uint(i1.x));
    vec4 c01 = pyramid_colour_at(start + uint(i1.y) * size.x + uint(i0.x));
    vec4 c11 = pyramid_colour_at(start + uint(i1.y) * size.x + uint(i1.x));
    vec4 top = c00 + f.x * (c10 - c00);
    vec4 bottom = c01 + f.x * (c11 - c01);
    return top + f.y * (bottom - top);
}

// Texel `texel` of level `level` (1 <= level < top) gets its final colour, w c + (1 - w) times
// the colour from above.
void push_level(uint level, uint texel) {
    uvec2 size = level_size(level);
    uint at = level_start(level) + texel;
    float w = pyramid_weight_at(at);
    vec4 from = from_above(level, uvec2(texel % size.x, texel / size.x));
    pyramid_colour[at] = w * pyramid_colour_at(at) + (1.0 - w) * from;
}

// The image's 2x2 pixels below texel `texel` of level 1, each w c + (1 - w) times the
// bilinear colour of level 1 (`from_above`, whose texels for the four pixels are the 3x3
// around this one: read once for the block, 9 texels for 4 pixels instead of 16).
void pull_push_block(uint texel) {
    uvec2 size = level_size(1u);
    if (texel >= size.x * size.y) return;
    if (push.width == 1u && push.height == 1u) {
        // A 1x1 image has no pyramid above it.
        vec4 c;
        float w = pull_push_sample(0u, c);
        image[0] = w > 0.0 ? c : background_colour();
        return;
    }
    ivec2 t = ivec2(texel % size.x, texel / size.x);
    ivec3 xs = ivec3(max(t.x - 1, 0), t.x, min(t.x + 1, int(size.x) - 1));
    ivec3 ys = ivec3(max(t.y - 1, 0), t.y, min(t.y + 1, int(size.y) - 1));
    vec4 n[3][3];
    for (int j = 0; j < 3; ++j) {
        for (int i = 0; i < 3; ++i) n[j][i] = pyramid_colour_at(uint(ys[j]) * size.x + uint(xs[i]));
    }
    for (int dy = 0; dy < 2; ++dy) {
        for (int dx = 0; dx < 2; ++dx) {
            uvec2 xy = uvec2(2 * t + ivec2(dx, dy));
            if (xy.x >= push.width || xy.y >= push.height) continue;
            // Pixel 2t + d lies at t + d/2 - 1/4 on level 1: between texels t - 1 + d and
            // t + d, a quarter of the way from the second for d = 0, from the first for d = 1.
            float fx = dx == 0 ? 0.75 : 0.25;
            float fy = dy == 0 ? 0.75 : 0.25;
            vec4 top = n[dy][dx] + fx * (n[dy][dx + 1] - n[dy][dx]);
            vec4 bottom = n[dy + 1][dx] + fx * (n[dy + 1][dx + 1] - n[dy + 1][dx]);
            vec4 from = top + fy * (bottom - top);
            uint pixel = xy.y * push.width + xy.x;
            vec4 c;
            float w = pull_push_sample(pixel, c);
            image[pixel] = w >= 1.0 ? c : w * c + (1.0 - w) * from;
        }
    }
}

void main() {
    if (FILTER == FILTER_PULL_PUSH) {
        pull_push_block(gl_GlobalInvocationID.x);
        return;
    }
    if (FILTER == FILTER_PULL_IMAGE || FILTER == FILTER_PULL || FILTER == FILTER_PUSH) {
        uvec2 size = level_size(push.level);
        uint texel = gl_GlobalInvocationID.x;
        if (texel >= size.x * size.y) return;
        if (FILTER == FILTER_PUSH) push_level(push.level, texel); else pull(push.level, texel);
        return;
    }
    uint pixel = gl_GlobalInvocationID.x;
    if (pixel >= push.width * push.height) return;
    uvec2 xy = uvec2(pixel % push.width, pixel / push.width);
    if (FILTER == FILTER_GAUSS_ROWS) {
        gauss_rows(xy, min(push.radius, MAX_RADIUS), push.sigma);
        return;
    }
    vec4 colour;
    switch (FILTER) {
        case FILTER_GAUSS: colour = gauss_columns(xy, min(push.radius, MAX_RADIUS), push.sigma); break;
        case FILTER_ADAPTIVE_GAUSS: colour = adaptive_gauss(xy); break;
        case FILTER_DAYAL: colour = dayal(xy); break;
        case FILTER_AGE: colour = age_filter(xy); break;
        default: colour = raw(pixel); break;
    }
    image[pixel] = colour;
}
