#version 460
// assess: per-leaf luminance variance (thesis 2.4.2: the variance of the RGB vector, the sum
// of the channels' variances) of the reconstructed image, one subgroup per leaf (its active
// lanes striding over the tile, a subgroup reduction, no barrier: a workgroup barrier splits a
// kernel into coroutines on CPU devices). Sums are taken of differences from a pivot pixel, so a tile of values
// 1000 +- 1e-3 keeps its variance in f32 where E[x^2] - E[x]^2 would cancel to noise.
// Big tiles are estimated from every stride-th pixel, the phase rotating each iteration.
// Writes the sort keys (order-preserving bits of the score) and values (leaf positions).
// The order of the sort input rotates each iteration; see `tie_rotation`.
// With TEMPORAL (beyond the thesis, after Dayal et al.'s temporal gradients) the score adds
// push.temporal x the mean squared temporal gradient g_t of the evaluated pixels (from the
// `gradients` stage: the luminance change per iteration at each pixel's newest sample) to
// the variance before weighting, so that tiles whose content changes, the band a moving
// silhouette sweeps over among them, keep samples even where the image is flat.
// With COVERED (sampler.ratio_of = "covered") it also adds up the area of every leaf whose
// hit state is not a miss (covered[0]): the pixels the next iteration's ratio applies to.
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#include "tree.glsl"

#extension GL_KHR_shader_subgroup_ballot : require

#define ASSESS_GROUP 64u
#define ASSESS_BLOCK 256u
layout(local_size_x = ASSESS_GROUP) in;

// 0: plain variance, 1: weighted by tile area (thesis 3.2.2), 2: weighted except miss leaves (3.3.3).
layout(constant_id = 0) const uint SCORE_MODE = 1u;
layout(constant_id = 1) const bool TEMPORAL = false;
layout(constant_id = 2) const bool COVERED = false;
// Streamed bricks (STREAMED): a leaf that `sample` marked pending this iteration (one of its
// samples took a missing brick's mean) scores at least what the most varied tile of its area
// could (a variance of 1/4 per channel), so that the sampler returns there until the brick
// arrives; a bound, not an infinity, so that sums of scores stay finite.
layout(constant_id = 3) const bool STREAMED = false;

// PixelGradient: interface.glsl.

layout(std430, set = 0, binding = 0) readonly buffer Nodes { TreeNode nodes[]; };
layout(std430, set = 0, binding = 1) readonly buffer Leaves { uint leaves[]; };
layout(std430, set = 0, binding = 2) readonly buffer LeafState { uint leaf_state[]; };
// The reconstructed image (vec4 per pixel) read as words through a texel view: on a CPU
// device a texel fetch is a gather, a storage-buffer read a bounds-checked load per lane.
layout(set = 0, binding = 3) uniform usamplerBuffer image_quads;
layout(std430, set = 0, binding = 4) writeonly buffer LeafScore { float leaf_score[]; };
layout(std430, set = 0, binding = 5) writeonly buffer Keys { uint keys[]; };
layout(std430, set = 0, binding = 6) writeonly buffer Values { uint values[]; };
layout(std430, set = 0, binding = 7) readonly buffer Gradients { PixelGradient gradients[]; };
layout(std430, set = 0, binding = 8) buffer Covered { uint covered[]; };
layout(std430, set = 0, binding = 9) readonly buffer LeafPending { uint leaf_pending[]; };

layout(push_constant) uniform Push {
    uint leaf_count;
    uint width;
    uint iteration;
    uint budget;      // most pixels evaluated per leaf and iteration; 0 = all
    uint rotation;    // leaf position p goes to sort input (p + rotation) % leaf_count
    float temporal;   // weight of the temporal term (read only with TEMPORAL)
} push;

vec3 image_rgb(uint pixel) {
    return uintBitsToFloat(texelFetch(image_quads, int(pixel)).rgb);
}

uint ordered_key(float value) {
    uint bits = floatBitsToUint(value);
    return (bits & 0x80000000u) != 0u ? ~bits : (bits | 0x80000000u);
}

void main() {
    // The lanes this subgroup really runs (a partial subgroup runs fewer than
    // gl_SubgroupSize) and this lane's rank among them.
    uvec4 ballot = subgroupBallot(true);
    uint lanes = subgroupBallotBitCount(ballot);
    uint lane = subgroupBallotExclusiveBitCount(ballot);
    uint first_position = gl_WorkGroupID.x * gl_NumSubgroups + gl_SubgroupID;
    for (uint position = first_position; position < push.leaf_count; position += gl_NumWorkGroups.x * gl_NumSubgroups) {
        TreeNode node = nodes[leaves[position]];
        uint w = node.bounds.z - node.bounds.x;
        uint area = node_area(node);
        uint stride = (push.budget == 0u || area <= push.budget) ? 1u : (area + push.budget - 1u) / push.budget;
        uint phase = push.iteration % stride;
        uint evaluated = (area - phase + stride - 1u) / stride;
        uint pivot_index = (node.bounds.y + phase / w) * push.width + node.bounds.x + phase % w;
        vec3 pivot = image_rgb(pivot_index);
        // The tile's pixels k * stride + phase, a lane taking every `lanes`-th, in blocks of
        // ASSESS_BLOCK a lane: a block's sums fold into the totals (an f32 sum of n terms drifts
        // by up to n ulps; blocked, by about ASSESS_BLOCK + n / ASSESS_BLOCK), and no loop runs
        // more than 65535 times, where llvmpipe's loop limiter would end it (a million-pixel
        // tile on 8 lanes is 125,000 pixels a lane).
        vec3 sum = vec3(0.0);
        vec3 square = vec3(0.0);
        float change = 0.0;
        // Walked without a division in the loop (an integer division is scalarized on CPU
        // devices): each lane starts at its first pixel and steps `lanes` * stride pixels, as
        // (dx, dy) with a carry.
        uint first = lane * stride + phase;
        uint x = first % w;
        uint y = first / w;
        uint step = lanes * stride;
        uint dx = step % w;
        uint dy = step / w;
        for (uint block = lane; block < evaluated; block += lanes * ASSESS_BLOCK) {
            uint end = min(evaluated, block + lanes * ASSESS_BLOCK);
            vec3 block_sum = vec3(0.0);
            vec3 block_square = vec3(0.0);
            float block_change = 0.0;
            for (uint k = block; k < end; k += lanes) {
                uint pixel = (node.bounds.y + y) * push.width + node.bounds.x + x;
                x += dx;
                y += dy;
                if (x >= w) {
                    x -= w;
                    y += 1u;
                }
                vec3 d = image_rgb(pixel) - pivot;
                block_sum += d;
                block_square += d * d;
                if (TEMPORAL) {
                    float gt = gradients[pixel].g.z;
                    block_change += gt * gt;
                }
            }
            sum += block_sum;
            square += block_square;
            change += block_change;
        }
        sum = subgroupAdd(sum);
        square = subgroupAdd(square);
        if (TEMPORAL) change = subgroupAdd(change);
        if (subgroupElect()) {
            float n = float(max(evaluated, 1u));
            vec3 mean = sum / n;
            vec3 variance = max(square / n - mean * mean, vec3(0.0));
            float score = variance.r + variance.g + variance.b;
            if (TEMPORAL) score += push.temporal * (change / n);
            if (STREAMED && leaf_pending[position] == push.iteration + 1u) score = max(score, float(PENDING_SCORE_QUARTERS) / 4.0);
            bool weighted = SCORE_MODE == SCORE_WEIGHTED || (SCORE_MODE == SCORE_WEIGHTED_HIT && leaf_state[position] != LEAF_MISS);
            if (COVERED && leaf_state[position] != LEAF_MISS) atomicAdd(covered[0], area);
            if (weighted) score *= float(area);
            leaf_score[position] = score;
            // Rotating where each leaf enters the stable sort rotates which of many equal
            // scores (the empty background) rank lowest, so every such leaf gets its turn.
            uint slot = (position + push.rotation) % push.leaf_count;
            keys[slot] = ordered_key(score);
            values[slot] = position;
        }
    }
}
