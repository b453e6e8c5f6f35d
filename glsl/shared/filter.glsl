// Helpers of the reconstruction filters (reconstruct.comp). Expects DEPTH, HALF_COLOUR, the
// deep-buffer reads of deep_colour.glsl, the tree blocks (`nodes`, `leaf_map`,
// `leaf_samples`), and `push`
// with width, height, iteration, epoch and background.
#ifndef FILTER_GLSL
#define FILTER_GLSL

#extension GL_GOOGLE_include_directive : require
#include "interface.glsl"
#define NEVER 0xFFFFFFFFu
#define LN2 0.69314718

bool inside(ivec2 q) {
    return q.x >= 0 && q.y >= 0 && q.x < int(push.width) && q.y < int(push.height);
}

// Index of the d-th newest sample of `pixel` (d = 0 the newest): the ring holds the newest
// layer and older ones precede it.
uint sample_index(uint pixel, uint d) {
    uint newest = DEPTH > 1u ? load_ring(pixel) : 0u;
    return ((newest + DEPTH - d) % DEPTH) * (push.width * push.height) + pixel;
}

bool is_valid(uint index) {
    return (load_meta(index).y & SAMPLE_VALID) != 0u;
}

// Age in iterations, 0 for a sample taken at or after the last camera change (it shows
// the current scene). Wrapping subtraction keeps it right across the counter's wrap.
uint effective_age(uint index) {
    uint age = sample_age(push.iteration, load_meta(index).x);
    return age <= sample_age(push.iteration, push.epoch) ? 0u : age;
}

bool is_current(uint pixel) {
    uint index = sample_index(pixel, 0u);
    return is_valid(index) && effective_age(index) == 0u;
}

vec4 background_colour() {
    return vec4(push.background.rgb, 0.0);
}

vec4 newest_or_background(uint pixel) {
    uint index = sample_index(pixel, 0u);
    return is_valid(index) ? load_colour(index) : background_colour();
}

// Weighted mean with weights exp(log_w), kept relative to the largest log weight so far:
// the largest weight is 1, the sum is at least 1 once anything was added, and no weight
// that matters underflows.
struct Accumulator {
    vec4 sum;
    float weight;
    float top;
};

Accumulator accumulator() {
    return Accumulator(vec4(0.0), 0.0, -1.0e30);
}

// Adds `weight` samples summing to `sum`, each of log weight `log_w`.
void merge(inout Accumulator acc, vec4 sum, float weight, float log_w) {
    if (log_w > acc.top) {
        float rescale = exp(acc.top - log_w);
        acc.sum *= rescale;
        acc.weight *= rescale;
        acc.top = log_w;
    }
    float w = exp(log_w - acc.top);
    acc.sum += w * sum;
    acc.weight += w * weight;
}

void add(inout Accumulator acc, vec4 colour, float log_w) {
    merge(acc, colour, 1.0, log_w);
}

vec4 resolve(Accumulator acc, uint pixel) {
    return acc.weight > 0.0 ? acc.sum / acc.weight : newest_or_background(pixel);
}

// The sampling rate R of the pixel's leaf in the last iteration: samples per pixel of its
// tile (the leaf from the `leaf_map` stage's map).
float leaf_rate(uint pixel) {
    TreeNode leaf = nodes[leaf_map[pixel]];
    return float(leaf_samples[leaf.leaf_pos]) / float(node_area(leaf));
}

// Thesis 4.1.4: kernel size sqrt(1/R) - 1 (0 where R >= 1), capped at 7x7; the radius is
// half the size, rounded.
uint adaptive_radius(float rate) {
    if (!(rate < 1.0)) return 0u;
    float size = rate > 0.0 ? sqrt(1.0 / rate) - 1.0 : 7.0;
    return min(MAX_RADIUS, uint(floor(0.5 * size + 0.5)));
}

float adaptive_sigma(uint r) {
    return 0.5 * float(r) + 0.25;
}

// Dayal et al.'s box: volume 1/R pixel-iterations (at least 1, at most 7x7xDEPTH); the ratio
// of temporal depth to spatial side is spatial / temporal gradient (epsilon one 8-bit step),
// so a fast-changing pixel gets a shallow, wide box and an edge a deep, narrow one.
struct DayalBox {
    uint radius;
    uint layers;
};

DayalBox dayal_box(float rate, float spatial_gradient, float temporal_gradient, uint depth) {
    const float EPSILON = 1.0 / 255.0;
    float volume = rate > 0.0 ? 1.0 / rate : 1.0e30;
    volume = clamp(volume, 1.0, 49.0 * float(depth));
    float aspect = (spatial_gradient + EPSILON) / (temporal_gradient + EPSILON);
    float side = clamp(pow(volume / aspect, 1.0 / 3.0), 1.0, 7.0);
    float layers = clamp(floor(volume / (side * side) + 0.5), 1.0, float(depth));
    return DayalBox(min(MAX_RADIUS, uint(floor(0.5 * (side - 1.0) + 0.5))), uint(layers));
}

#endif
