#version 460
// assess: per-leaf luminance variance (thesis 2.4.2: the variance of the RGB vector, the sum
// of the channels' variances) of the reconstructed image, one workgroup per leaf with subgroup
// reductions. Sums are taken of differences from a pivot pixel, so a tile of values
// 1000 +- 1e-3 keeps its variance in f32 where E[x^2] - E[x]^2 would cancel to noise.
// Big tiles are estimated from every stride-th pixel, the phase rotating each iteration.
// Writes the sort keys (order-preserving bits of the score) and values (leaf positions).
// The order of the sort input rotates each iteration; see `tie_rotation`.
// With TEMPORAL (beyond the thesis, after Dayal et al.'s temporal gradients) the score adds
// push.temporal x the mean squared temporal gradient g_t of the evaluated pixels (from the
// `gradients` stage: the luminance change per iteration at each pixel's newest sample) to
// the variance before weighting, so that tiles whose content changes, the band a moving
// silhouette sweeps over among them, keep samples even where the image is flat.
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#include "tree.glsl"

#define ASSESS_GROUP 64u
#define ASSESS_MAX_SUBGROUPS 64u
layout(local_size_x = ASSESS_GROUP) in;

// 0: plain variance, 1: weighted by tile area (thesis 3.2.2), 2: weighted except miss leaves (3.3.3).
layout(constant_id = 0) const uint SCORE_MODE = 1u;
layout(constant_id = 1) const bool TEMPORAL = false;

// PixelGradient: interface.glsl.

layout(std430, set = 0, binding = 0) readonly buffer Nodes { TreeNode nodes[]; };
layout(std430, set = 0, binding = 1) readonly buffer Leaves { uint leaves[]; };
layout(std430, set = 0, binding = 2) readonly buffer LeafState { uint leaf_state[]; };
// The reconstructed image (vec4 per pixel) read as words through a texel view: on a CPU
// device a texel fetch is a gather, a storage-buffer read a bounds-checked load per lane.
layout(set = 0, binding = 3) uniform usamplerBuffer image_words;
layout(std430, set = 0, binding = 4) writeonly buffer LeafScore { float leaf_score[]; };
layout(std430, set = 0, binding = 5) writeonly buffer Keys { uint keys[]; };
layout(std430, set = 0, binding = 6) writeonly buffer Values { uint values[]; };
layout(std430, set = 0, binding = 7) readonly buffer Gradients { PixelGradient gradients[]; };

layout(push_constant) uniform Push {
    uint leaf_count;
    uint width;
    uint iteration;
    uint budget;      // most pixels evaluated per leaf and iteration; 0 = all
    uint rotation;    // leaf position p goes to sort input (p + rotation) % leaf_count
    float temporal;   // weight of the temporal term (read only with TEMPORAL)
} push;

shared vec4 partial_sum[ASSESS_MAX_SUBGROUPS];
// Per subgroup: the squared differences (xyz) and, with TEMPORAL, the sum of g_t^2 (w).
shared vec4 partial_square[ASSESS_MAX_SUBGROUPS];

vec3 image_rgb(uint pixel) {
    int word = int(4u * pixel);
    return uintBitsToFloat(uvec3(texelFetch(image_words, word).r, texelFetch(image_words, word + 1).r, texelFetch(image_words, word + 2).r));
}

uint ordered_key(float value) {
    uint bits = floatBitsToUint(value);
    return (bits & 0x80000000u) != 0u ? ~bits : (bits | 0x80000000u);
}

void main() {
    uint tid = gl_LocalInvocationIndex;
    for (uint position = gl_WorkGroupID.x; position < push.leaf_count; position += gl_NumWorkGroups.x) {
        TreeNode node = nodes[leaves[position]];
        uint w = node.bounds.z - node.bounds.x;
        uint area = node_area(node);
        uint stride = (push.budget == 0u || area <= push.budget) ? 1u : (area + push.budget - 1u) / push.budget;
        uint phase = push.iteration % stride;
        uint evaluated = (area - phase + stride - 1u) / stride;
        uint pivot_index = (node.bounds.y + phase / w) * push.width + node.bounds.x + phase % w;
        vec3 pivot = image_rgb(pivot_index);
        vec3 sum = vec3(0.0);
        vec3 square = vec3(0.0);
        float change = 0.0;
        // Pixel k * stride + phase of the tile, walked without a division in the loop (an
        // integer division is scalarized on CPU devices): each lane starts at its first pixel
        // and steps ASSESS_GROUP * stride pixels, as (dx, dy) with a carry.
        uint first = tid * stride + phase;
        uint x = first % w;
        uint y = first / w;
        uint step = ASSESS_GROUP * stride;
        uint dx = step % w;
        uint dy = step / w;
        for (uint k = tid; k < evaluated; k += ASSESS_GROUP) {
            uint pixel = (node.bounds.y + y) * push.width + node.bounds.x + x;
            x += dx;
            y += dy;
            if (x >= w) {
                x -= w;
                y += 1u;
            }
            vec3 d = image_rgb(pixel) - pivot;
            sum += d;
            square += d * d;
            if (TEMPORAL) {
                float gt = gradients[pixel].g.z;
                change += gt * gt;
            }
        }
        sum = subgroupAdd(sum);
        square = subgroupAdd(square);
        if (TEMPORAL) change = subgroupAdd(change);
        if (subgroupElect()) {
            partial_sum[gl_SubgroupID] = vec4(sum, 0.0);
            partial_square[gl_SubgroupID] = vec4(square, change);
        }
        barrier();
        if (tid == 0u) {
            vec3 total_sum = vec3(0.0);
            vec4 total_square = vec4(0.0);
            for (uint sg = 0u; sg < gl_NumSubgroups; ++sg) {
                total_sum += partial_sum[sg].xyz;
                total_square += partial_square[sg];
            }
            float n = float(max(evaluated, 1u));
            vec3 mean = total_sum / n;
            vec3 variance = max(total_square.xyz / n - mean * mean, vec3(0.0));
            float score = variance.r + variance.g + variance.b;
            if (TEMPORAL) score += push.temporal * (total_square.w / n);
            bool weighted = SCORE_MODE == 1u || (SCORE_MODE == 2u && leaf_state[position] != LEAF_MISS);
            if (weighted) score *= float(area);
            leaf_score[position] = score;
            // Rotating where each leaf enters the stable sort rotates which of many equal
            // scores (the empty background) rank lowest, so every such leaf gets its turn.
            uint slot = (position + push.rotation) % push.leaf_count;
            keys[slot] = ordered_key(score);
            values[slot] = position;
        }
        barrier();
    }
}
