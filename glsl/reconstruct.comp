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
//   5 gauss_rows      the row pass of gauss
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
// Dayal's age weighting: 0 e^(-3.47 a), 1 2^(-a), 2 2^(-d), 3 newest weighs 1, 4 equal.
layout(constant_id = 2) const uint WEIGHTING = 0u;
// Dayal's "tube": a 2-d Gaussian on the newest layer plus older samples at the pixel only.
layout(constant_id = 3) const bool TUBE = false;
// Deep-buffer colours as f16 instead of f32.
layout(constant_id = 4) const bool HALF_COLOUR = false;

#define RECONSTRUCT_GROUP 64u
layout(local_size_x = RECONSTRUCT_GROUP) in;

// The deep buffer, read as words through texel views (deep_colour.glsl).
layout(set = 0, binding = 0) uniform usamplerBuffer deep_colour_words;
layout(set = 0, binding = 1) uniform usamplerBuffer deep_meta_words;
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

layout(push_constant) uniform Push {
    vec4 background;
    uint width;
    uint height;
    uint iteration;
    uint epoch;
    float sigma;    // gauss
    uint radius;    // gauss
    uint age_k;     // age: newer neighbours needed
    uint pad;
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
        case 0u: return -3.47 * float(age);
        case 1u: return -LN2 * float(age);
        case 2u: return -LN2 * float(d);
        case 3u: return d == 0u ? 0.0 : -3.47 * float(age);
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

void main() {
    uint pixel = gl_GlobalInvocationID.x;
    if (pixel >= push.width * push.height) return;
    uvec2 xy = uvec2(pixel % push.width, pixel / push.width);
    if (FILTER == 5u) {
        gauss_rows(xy, min(push.radius, MAX_RADIUS), push.sigma);
        return;
    }
    vec4 colour;
    switch (FILTER) {
        case 1u: colour = gauss_columns(xy, min(push.radius, MAX_RADIUS), push.sigma); break;
        case 2u: colour = adaptive_gauss(xy); break;
        case 3u: colour = dayal(xy); break;
        case 4u: colour = age_filter(xy); break;
        default: colour = raw(pixel); break;
    }
    image[pixel] = colour;
}
