#version 460
// hit, a subsequent filter (thesis 4.3.1): pixels whose leaf is in the miss state (every ray
// of its tile missed the volume's box) show the background; all others keep what the main
// filter made of them. Conservative: hit and undefined leaves are left untouched. The pixel's
// leaf comes from the `leaf_map` stage's map.
#extension GL_GOOGLE_include_directive : require
#include "tree.glsl"

#define HIT_GROUP 64u
layout(local_size_x = HIT_GROUP) in;

layout(std430, set = 0, binding = 0) readonly buffer Nodes { TreeNode nodes[]; };
layout(std430, set = 0, binding = 1) readonly buffer LeafMap { uint leaf_map[]; };
layout(std430, set = 0, binding = 2) readonly buffer LeafState { uint leaf_state[]; };
layout(std430, set = 0, binding = 3) buffer Image { vec4 image[]; };

layout(push_constant) uniform Push {
    vec4 background;
    uint width;
    uint height;
} push;

void main() {
    uint pixel = gl_GlobalInvocationID.x;
    if (pixel >= push.width * push.height) return;
    uint leaf = nodes[leaf_map[pixel]].leaf_pos;
    if (leaf_state[leaf] == LEAF_MISS) image[pixel] = vec4(push.background.rgb, 0.0);
}
