// The 2-d tree that tiles the image (thesis 3.2.1). Nodes live in a pool of 2L - 1 slots;
// the leaf array holds the slot of each of the L leaves. Per-leaf data (score, hit state,
// sample count) is indexed by leaf position. Mirrored by `frameless::types::{TreeNode, TreeHeader}`.
#ifndef TREE_GLSL
#define TREE_GLSL

#extension GL_GOOGLE_include_directive : require
#include "interface.glsl"

struct TreeNode {
    uvec4 bounds;     // x0, y0, x1, y1 (exclusive), pixels
    uint parent;      // NONE at the root
    uint child0;      // NONE at a leaf
    uint child1;
    uint leaf_pos;    // position in the leaf array, NONE for inner nodes
};

struct TreeHeader {
    uint root;
    uint merge_count;
    uint split_count;
    uint pairs_made;  // pairs carried out since the build, wrapping (split_merge counts them)
};

// Leaf states: LEAF_UNDEFINED, LEAF_MISS, LEAF_HIT (interface.glsl).

uint node_area(TreeNode n) {
    return (n.bounds.z - n.bounds.x) * (n.bounds.w - n.bounds.y);
}

// The k-d split rule: halve the longer side (x on ties); a side of 1 pixel cannot be halved.
// Returns false when the node cannot be split.
bool split_bounds(uvec4 b, out uvec4 first, out uvec4 second) {
    uint w = b.z - b.x;
    uint h = b.w - b.y;
    first = b;
    second = b;
    if (w >= h) {
        if (w < 2u) return false;
        uint mid = b.x + w / 2u;
        first.z = mid;
        second.x = mid;
    } else {
        if (h < 2u) return false;
        uint mid = b.y + h / 2u;
        first.w = mid;
        second.y = mid;
    }
    return true;
}

#endif
