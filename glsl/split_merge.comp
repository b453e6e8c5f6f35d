#version 460
// split_merge (thesis 3.2.1): min(merges, splits) pairs, each O(1). A merge copies the parent
// into the right sibling's slot (the sibling's leaf position now holds the parent's tile),
// freeing the left leaf's slot and the parent's old slot; the paired split puts its two
// children in exactly those slots and at the split leaf's and the merged left leaf's
// positions. The leaf count stays L and no pair touches another pair's nodes.
#extension GL_GOOGLE_include_directive : require
#include "tree.glsl"

#define SPLIT_MERGE_GROUP 64u
layout(local_size_x = SPLIT_MERGE_GROUP) in;

layout(std430, set = 0, binding = 0) buffer Nodes { TreeNode nodes[]; };
layout(std430, set = 0, binding = 1) buffer Leaves { uint leaves[]; };
layout(std430, set = 0, binding = 2) buffer Header { TreeHeader header; };
layout(std430, set = 0, binding = 3) readonly buffer MergeList { uint merge_list[]; };
layout(std430, set = 0, binding = 4) readonly buffer SplitList { uint split_list[]; };
layout(std430, set = 0, binding = 5) writeonly buffer LeafState { uint leaf_state[]; };

void main() {
    uint pairs = min(header.merge_count, header.split_count);
    if (gl_LocalInvocationIndex == 0u) header.pairs_made += pairs;
    for (uint k = gl_LocalInvocationIndex; k < pairs; k += SPLIT_MERGE_GROUP) {
        // Merge: the left leaf l and its sibling s become their parent, stored in s's slot.
        uint left_position = merge_list[k];
        uint left = leaves[left_position];
        uint parent_slot = nodes[left].parent;
        TreeNode parent = nodes[parent_slot];
        uint sibling = parent.child1;
        uint sibling_position = nodes[sibling].leaf_pos;
        nodes[sibling] = TreeNode(parent.bounds, parent.parent, NONE, NONE, sibling_position);
        uint grandparent = parent.parent;
        if (grandparent == NONE) header.root = sibling;
        else if (nodes[grandparent].child0 == parent_slot) nodes[grandparent].child0 = sibling;
        else nodes[grandparent].child1 = sibling;
        leaf_state[sibling_position] = LEAF_UNDEFINED;

        // Split: the leaf n gets children in the freed slots `left` and `parent_slot`.
        uint split_position = split_list[k];
        uint node = leaves[split_position];
        uvec4 first, second;
        split_bounds(nodes[node].bounds, first, second);
        nodes[left] = TreeNode(first, node, NONE, NONE, split_position);
        nodes[parent_slot] = TreeNode(second, node, NONE, NONE, left_position);
        nodes[node].child0 = left;
        nodes[node].child1 = parent_slot;
        nodes[node].leaf_pos = NONE;
        leaves[split_position] = left;
        leaves[left_position] = parent_slot;
        leaf_state[split_position] = LEAF_UNDEFINED;
        leaf_state[left_position] = LEAF_UNDEFINED;
    }
}
