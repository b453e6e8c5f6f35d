// Which leaf's tile holds a pixel. Expects the `nodes` and `header` blocks of the tree.
#ifndef LEAF_LOOKUP_GLSL
#define LEAF_LOOKUP_GLSL

// The node slot of the leaf holding pixel xy: a walk from the root (the size limits keep the
// tree far shallower than 64 levels).
uint leaf_of(uvec2 xy) {
    uint node = header.root;
    for (uint level = 0u; level < 64u && nodes[node].child0 != NONE; ++level) {
        uvec4 b = nodes[nodes[node].child0].bounds;
        bool first = xy.x >= b.x && xy.y >= b.y && xy.x < b.z && xy.y < b.w;
        node = first ? nodes[node].child0 : nodes[node].child1;
    }
    return node;
}

#endif
