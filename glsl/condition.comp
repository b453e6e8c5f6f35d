#version 460
// condition (thesis 3.2.3): which leaves merge and which split, at most `ops` pairs. Splits:
// the highest-scored leaves that can be split (both halves at least min_area pixels),
// searched downwards from the top. Merges: the lowest-scored pairs of sibling leaves (parent
// within the size limit), searched upwards, each pair found at its higher-ranked member and
// scored by it. The k-th merge pairs with the k-th split while the split scores strictly
// above twice the merge (the pair's higher score doubled bounds what the two leaves score
// together, so a pair is made only where it pays, and the tree does not churn between equals):
// merge scores rise and split scores fall with k, so the pairs are a prefix and no leaf is
// both merged and split. (The thesis takes its merges from the `ops` lowest
// leaves only: when none of those has a leaf for a sibling, nothing merges, nothing splits,
// and the tree freezes where it stands, as it did after a jump and in static views.)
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
layout(std430, set = 0, binding = 6) coherent buffer MergeList { uint merge_list[]; };
layout(std430, set = 0, binding = 7) coherent buffer SplitList { uint split_list[]; };

layout(push_constant) uniform Push {
    uint leaf_count;
    uint ops;        // 1 .. leaf_count / 2
    uint min_area;
    uint max_area;
} push;

// Whether a split's key outscores a merge's twice over, in integers (so exact on every device,
// whatever it does with denormals): for a non-negative score, one more binary exponent is
// 2^23 more in its key; above a zero merge any normal score pays; keys near the top (infinite,
// NaN) never pay.
bool split_pays(uint split_key, uint merge_key) {
    return merge_key < 0xFF800000u && split_key > merge_key + 0x800000u;
}

void main() {
    uint tid = gl_LocalInvocationIndex;
    uint leaf_count = push.leaf_count;
    uint ops = push.ops;
    for (uint r = tid; r < leaf_count; r += CONDITION_GROUP) leaf_rank[sorted_values[r]] = r;
    memoryBarrierBuffer();
    barrier();
    // No split can beat the lowest key, no merge the highest: the searches stop there.
    uint lowest = sorted_keys[0];
    uint highest = sorted_keys[leaf_count - 1u];
    uint splits = 0u;
    for (uint base = 0u; base < leaf_count && splits < ops && sorted_keys[leaf_count - 1u - base] > lowest; base += CONDITION_GROUP) {
        uint r = base + tid;
        bool split = false;
        uint split_position = 0u;
        if (r < leaf_count) {
            uint high = leaf_count - 1u - r;
            split_position = sorted_values[high];
            uvec4 first, second;
            split = split_bounds(nodes[leaves[split_position]].bounds, first, second)
                && min((first.z - first.x) * (first.w - first.y), (second.z - second.x) * (second.w - second.y)) >= push.min_area;
        }
        uint split_total;
        uint split_offset = workgroup_exclusive_add(split ? 1u : 0u, split_total);
        if (split && splits + split_offset < ops) split_list[splits + split_offset] = split_position;
        splits = min(splits + split_total, ops);
    }
    uint merges = 0u;
    for (uint base = 0u; base < leaf_count && merges < ops && sorted_keys[base] < highest; base += CONDITION_GROUP) {
        uint r = base + tid;
        bool merge = false;
        uint left_position = 0u;
        if (r < leaf_count) {
            uint slot = leaves[sorted_values[r]];
            uint parent_slot = nodes[slot].parent;
            if (parent_slot != NONE) {
                TreeNode parent = nodes[parent_slot];
                uint sibling_slot = parent.child0 == slot ? parent.child1 : parent.child0;
                TreeNode sibling = nodes[sibling_slot];
                left_position = nodes[parent.child0].leaf_pos;
                merge = sibling.child0 == NONE && leaf_rank[sibling.leaf_pos] < r && node_area(parent) <= push.max_area;
            }
        }
        uint merge_total;
        uint merge_offset = workgroup_exclusive_add(merge ? 1u : 0u, merge_total);
        if (merge && merges + merge_offset < ops) merge_list[merges + merge_offset] = left_position;
        merges = min(merges + merge_total, ops);
    }
    memoryBarrierBuffer();
    barrier();
    // The pairs: the prefix where the split outscores the merge twice over (the merge's score
    // is that of its higher member).
    uint pairs = 0u;
    uint candidates = min(merges, splits);
    for (uint base = 0u; base < candidates; base += CONDITION_GROUP) {
        uint k = base + tid;
        bool pair = false;
        if (k < candidates) {
            uint left_position = merge_list[k];
            TreeNode parent = nodes[nodes[leaves[left_position]].parent];
            uint right_position = nodes[parent.child1].leaf_pos;
            uint merge_rank = max(leaf_rank[left_position], leaf_rank[right_position]);
            pair = split_pays(sorted_keys[leaf_rank[split_list[k]]], sorted_keys[merge_rank]);
        }
        uint pair_total;
        workgroup_exclusive_add(pair ? 1u : 0u, pair_total);
        pairs += pair_total;
    }
    if (tid == 0u) {
        header.merge_count = pairs;
        header.split_count = pairs;
    }
}
