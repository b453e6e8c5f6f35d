#version 460
// leaf_map: paints the node slot of each pixel's leaf into a per-pixel map, gl_NumWorkGroups.y
// workgroups per leaf writing every that-many-th row of its tile (every pixel once, no tree
// walk, no division; the host takes enough rows apart that no invocation loops more than 2^15
// times, under llvmpipe's limit of 65535, even for a tile of the whole image). The per-pixel readers of the
// tree (the adaptive filters' sampling rate R in reconstruct.comp, the hit filter) then look
// a pixel's leaf up with one load instead of a root-to-leaf walk each. Recorded before them
// in each iteration, after the previous iteration's split_merge, so it shows the tree that
// sample used. Mirrored by `frameless::reference::tree::leaf_map`.
#extension GL_GOOGLE_include_directive : require
#include "tree.glsl"

#define LEAF_MAP_GROUP 64u
layout(local_size_x = LEAF_MAP_GROUP) in;

layout(std430, set = 0, binding = 0) readonly buffer Nodes { TreeNode nodes[]; };
layout(std430, set = 0, binding = 1) readonly buffer Leaves { uint leaves[]; };
layout(std430, set = 0, binding = 2) writeonly buffer LeafMap { uint leaf_map[]; };

layout(push_constant) uniform Push {
    uint width;
} push;

void main() {
    uint slot = leaves[gl_WorkGroupID.x];
    uvec4 b = nodes[slot].bounds;
    // Consecutive invocations write consecutive pixels of a row (coalesced within a subgroup).
    for (uint y = b.y + gl_WorkGroupID.y; y < b.w; y += gl_NumWorkGroups.y) {
        for (uint x = b.x + gl_LocalInvocationID.x; x < b.z; x += LEAF_MAP_GROUP) {
            leaf_map[y * push.width + x] = slot;
        }
    }
}
