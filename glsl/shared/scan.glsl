// Workgroup-wide exclusive prefix sum from subgroup scans; call in uniform control flow.
// Correct for any subgroup width and for partial subgroups (some lanes not launched): each
// subgroup's total is a subgroup reduction written by an elected lane, and the order of the
// sum is the order of `workgroup_slot` (subgroups by gl_SubgroupID, lanes by
// gl_SubgroupInvocationID), which Vulkan does not tie to gl_LocalInvocationIndex.
#ifndef SCAN_GLSL
#define SCAN_GLSL

#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require

// One partial per subgroup: enough for workgroups of up to 128 invocations at any width.
#define SCAN_MAX_SUBGROUPS 128u

shared uint scan_partials[SCAN_MAX_SUBGROUPS];

// Exclusive prefix sum of one value per invocation; `total` gets the workgroup's sum.
uint workgroup_exclusive_add(uint value, out uint total) {
    uint within = subgroupExclusiveAdd(value);
    uint subgroup_total = subgroupAdd(value);
    if (subgroupElect()) scan_partials[gl_SubgroupID] = subgroup_total;
    barrier();
    uint before = 0u;
    total = 0u;
    for (uint sg = 0u; sg < gl_NumSubgroups; ++sg) {
        uint partial = scan_partials[sg];
        if (sg < gl_SubgroupID) before += partial;
        total += partial;
    }
    barrier();
    return before + within;
}

// This invocation's place in [0, workgroup size): subgroups in gl_SubgroupID order, the
// launched lanes of each in gl_SubgroupInvocationID order. Kernels that must keep an order
// (the stable sort) index their elements by it instead of gl_LocalInvocationIndex.
uint workgroup_slot() {
    uint total;
    return workgroup_exclusive_add(1u, total);
}

#endif
