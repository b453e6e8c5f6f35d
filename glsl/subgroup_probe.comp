#version 460
// subgroup_probe: how the device really lays a workgroup out in subgroups. Each invocation
// writes its subgroup, its lane, the subgroup size the shader is told, and how many lanes of
// its subgroup a ballot sees (fewer than the size in a partial subgroup). The host compares
// the advertised width with the delivered one and gives the CPU references the layout.
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_GOOGLE_include_directive : require
#include "interface.glsl"

// The workgroup sizes of the sampling kernel's sweep, so that each can be probed as it runs.
// variants: PROBE_GROUP=32,48,128,256
#ifndef PROBE_GROUP
#define PROBE_GROUP DEFAULT_SAMPLE_GROUP
#endif
layout(local_size_x = PROBE_GROUP) in;

// Per invocation of each workgroup: (gl_SubgroupID, gl_SubgroupInvocationID,
// gl_SubgroupSize, launched lanes of the subgroup); then gl_NumSubgroups per workgroup.
layout(std430, set = 0, binding = 0) writeonly buffer Layout { uvec4 lanes[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Counts { uint subgroups[]; };

void main() {
    uint launched = subgroupBallotBitCount(subgroupBallot(true));
    uint index = gl_WorkGroupID.x * PROBE_GROUP + gl_LocalInvocationIndex;
    lanes[index] = uvec4(gl_SubgroupID, gl_SubgroupInvocationID, gl_SubgroupSize, launched);
    if (gl_LocalInvocationIndex == 0u) subgroups[gl_WorkGroupID.x] = gl_NumSubgroups;
}
