#version 460
// check: verifies the 2-d tree's invariants on the device (beyond the thesis; compiled into
// a renderer only when its settings ask for a check every K iterations). Two passes over the
// same bindings:
//   pass 0, one invocation per pixel: walk from the root to the pixel's leaf, checking that
//     every inner node on the way is halved by its children and that they name it as their
//     parent, and count the pixel at the leaf it reaches;
//   pass 1, one invocation per leaf position: the leaf's node names the position back and has
//     no children, its bounds lie in the image, exactly its area of pixels reached it (no gap,
//     no overlap), its area lies in the size limits, its score is finite; position 0 also
//     checks the root.
// Each failing invocation counts one failure and offers (code << CHECK_INDEX_BITS | index) to
// an atomicMin, so the report names the lowest code and index whatever the timing.
// Mirrored by `frameless::reference::check::check_tree`.
#extension GL_GOOGLE_include_directive : require
#include "tree.glsl"

layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 0) readonly buffer Nodes { TreeNode nodes[]; };
layout(std430, set = 0, binding = 1) readonly buffer Leaves { uint leaves[]; };
layout(std430, set = 0, binding = 2) readonly buffer Header { TreeHeader header; };
layout(std430, set = 0, binding = 3) readonly buffer LeafScore { float leaf_score[]; };
// Pixels that reached each leaf position (zeroed before pass 0).
layout(std430, set = 0, binding = 4) buffer Reached { uint reached[]; };
// [0]: failures counted; [1]: the lowest failure word (0xFFFFFFFF: none).
layout(std430, set = 0, binding = 5) buffer Result { uint failures; uint first; } result;

layout(push_constant) uniform Push {
    uint width;
    uint height;
    uint leaf_count;
    uint pass_index;
    uint min_area;
    uint max_area;
} push;

void fail(uint code, uint index) {
    atomicAdd(result.failures, 1u);
    uint limit = (1u << CHECK_INDEX_BITS) - 1u;
    atomicMin(result.first, (code << CHECK_INDEX_BITS) | min(index, limit));
}

void walk(uint pixel) {
    uint pool = 2u * push.leaf_count - 1u;
    uint x = pixel % push.width;
    uint y = pixel / push.width;
    uint slot = header.root;
    // A broken root is reported once, by pass 1.
    if (slot >= pool) return;
    for (uint steps = 0u; steps <= pool; ++steps) {
        TreeNode n = nodes[slot];
        if (n.child0 == NONE) {
            if (n.leaf_pos >= push.leaf_count || leaves[n.leaf_pos] != slot) {
                fail(CHECK_UNLISTED, slot);
            } else {
                atomicAdd(reached[n.leaf_pos], 1u);
            }
            return;
        }
        uvec4 first;
        uvec4 second;
        if (!split_bounds(n.bounds, first, second) || n.child0 >= pool || n.child1 >= pool
            || nodes[n.child0].parent != slot || nodes[n.child1].parent != slot
            || nodes[n.child0].bounds != first || nodes[n.child1].bounds != second) {
            fail(CHECK_CHILD, slot);
            return;
        }
        bool in_first = x >= first.x && x < first.z && y >= first.y && y < first.w;
        slot = in_first ? n.child0 : n.child1;
    }
    fail(CHECK_CYCLE, pixel);
}

void check_leaf(uint position) {
    uint pool = 2u * push.leaf_count - 1u;
    if (position == 0u) {
        uint root = header.root;
        if (root >= pool || nodes[root].parent != NONE || nodes[root].bounds != uvec4(0u, 0u, push.width, push.height)) {
            fail(CHECK_ROOT, 0u);
        }
    }
    uint slot = leaves[position];
    if (slot >= pool) {
        fail(CHECK_LEAF_SLOT, position);
        return;
    }
    TreeNode n = nodes[slot];
    if (n.leaf_pos != position || n.child0 != NONE || n.child1 != NONE) {
        fail(CHECK_LEAF_LINK, position);
        return;
    }
    uvec4 b = n.bounds;
    if (b.x >= b.z || b.y >= b.w || b.z > push.width || b.w > push.height) {
        fail(CHECK_BOUNDS, position);
        return;
    }
    uint area = node_area(n);
    if (reached[position] != area) {
        fail(CHECK_COVER, position);
        return;
    }
    if (area < push.min_area || area > push.max_area) {
        fail(CHECK_AREA, position);
        return;
    }
    float score = leaf_score[position];
    if (isnan(score) || isinf(score)) {
        fail(CHECK_SCORE, position);
    }
}

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (push.pass_index == 0u) {
        if (i < push.width * push.height) walk(i);
    } else if (i < push.leaf_count) {
        check_leaf(i);
    }
}
