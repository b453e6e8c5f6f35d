#version 460
// condition (thesis 3.2.3): the `ops` lowest-scored leaves are checked for merging (a left
// child whose sibling is a leaf scoring no more than the ops-th lowest, parent within the size
// limit); for splitting, the `ops` highest-scored leaves that can be split (both halves at
// least min_area pixels, score above the ops-th lowest). A sibling is compared by score, not
// by rank, so among tied scores (the empty background) siblings still merge; and since split
// candidates score strictly above that threshold, no leaf can be both merged and split.
// Candidates are compacted in rank order by a workgroup scan, so the lists, and with them the
// whole tree update, are deterministic.
#extension GL_GOOGLE_include_directive : require
#include "tree.glsl"
#include "scan.glsl"

#define CONDITION_GROUP 128u
layout(local_size_x = CONDITION_GROUP) in;

layout(std430, set = 0, binding = 0) readonly buffer Nodes { TreeNode nodes[]; };
layout(std430, set = 0, binding = 1) readonly buffer Leaves { uint leaves[]; };
layout(std430, set = 0, binding = 2) readonly buffer SortedKeys { uint sorted_keys[]; };
layout(std430, set = 0, binding = 3) readonly buffer SortedValues { uint sorted_values[]; };
layout(std430, set = 0, binding = 4) coherent buffer LeafRank { uint leaf_rank[]; };
layout(std430, set = 0, binding = 5) buffer Header { TreeHeader header; };
layout(std430, set = 0, binding = 6) writeonly buffer MergeList { uint merge_list[]; };
layout(std430, set = 0, binding = 7) writeonly buffer SplitList { uint split_list[]; };

layout(push_constant) uniform Push {
    uint leaf_count;
    uint ops;        // 1 .. leaf_count / 2
    uint min_area;
    uint max_area;
} push;

void main() {
    uint tid = gl_LocalInvocationIndex;
    uint leaf_count = push.leaf_count;
    uint ops = push.ops;
    for (uint r = tid; r < leaf_count; r += CONDITION_GROUP) leaf_rank[sorted_values[r]] = r;
    memoryBarrierBuffer();
    barrier();
    uint merge_threshold = sorted_keys[ops - 1u];
    uint merges = 0u;
    for (uint base = 0u; base < ops; base += CONDITION_GROUP) {
        uint r = base + tid;
        bool merge = false;
        uint merge_position = 0u;
        if (r < ops) {
            merge_position = sorted_values[r];
            uint slot = leaves[merge_position];
            uint parent_slot = nodes[slot].parent;
            if (parent_slot != NONE) {
                TreeNode parent = nodes[parent_slot];
                if (parent.child0 == slot) {
                    TreeNode sibling = nodes[parent.child1];
                    merge = sibling.child0 == NONE && sorted_keys[leaf_rank[sibling.leaf_pos]] <= merge_threshold && node_area(parent) <= push.max_area;
                }
            }
        }
        uint merge_total;
        uint merge_offset = workgroup_exclusive_add(merge ? 1u : 0u, merge_total);
        if (merge) merge_list[merges + merge_offset] = merge_position;
        merges += merge_total;
    }
    // Splits: the `ops` highest-scored leaves that can be split, searched downwards from the
    // top as far as the scores stay above the threshold. (Taking only the `ops` highest, as
    // the thesis does, lets tiles too small to split hold those places for ever and freezes
    // the tree.)
    uint splits = 0u;
    for (uint base = 0u; base < leaf_count - ops && splits < ops; base += CONDITION_GROUP) {
        uint r = base + tid;
        bool split = false;
        uint split_position = 0u;
        if (r < leaf_count - ops) {
            uint high = leaf_count - 1u - r;
            split_position = sorted_values[high];
            uvec4 first, second;
            split = sorted_keys[high] > merge_threshold
                && split_bounds(nodes[leaves[split_position]].bounds, first, second)
                && min((first.z - first.x) * (first.w - first.y), (second.z - second.x) * (second.w - second.y)) >= push.min_area;
        }
        uint split_total;
        uint split_offset = workgroup_exclusive_add(split ? 1u : 0u, split_total);
        if (split && splits + split_offset < ops) split_list[splits + split_offset] = split_position;
        splits = min(splits + split_total, ops);
    }
    if (tid == 0u) {
        header.merge_count = merges;
        header.split_count = splits;
    }
}
